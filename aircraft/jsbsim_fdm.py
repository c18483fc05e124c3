"""JSBSim backend of :class:`aircraft.fdm.FleetFDM`: N perturbed instances of one type in lockstep.

The type is the A4 by default, or any of :data:`aircraft.jet_types.SUPPORTED_MODELS`
(``aircraft=``; docs/aircraft.md): every type is built by :mod:`aircraft.jsbsim_model` with the
same five changes, so the same properties drive it.

This is the only module (with :mod:`aircraft.jsbsim_model`) that imports jsbsim at run time
and handles feet, pounds and degrees. Everything that crosses its
public API is SI and radians in the shared local frame of :mod:`simbase.geodesy`.

Wind (:meth:`JSBSimFleet.set_wind`): the steady part goes to ``atmosphere/wind-*-fps``, the
rest (gusts, turbulence) to ``atmosphere/gust-*-fps``, ramped at every FDM step along the
given rate, with JSBSim's own turbulence off (``atmosphere/turb-type`` = 0); the rotational
gusts go to the A4's aerodynamic rates through ``aero/gust/[pqr]-rad_sec``
(:mod:`aircraft.jsbsim_model`, change (e)). Or JSBSim's native MIL-F-8785C turbulence
(``native_turbulence``), seeded per instance. Every property is looked up before it is first
written (JSBSim silently creates a misspelt name, which then does nothing) and read back
once after (a read-only property ignores the write): :func:`checked_set`.

Speed: property nodes are looked up once (``get_property_manager().get_node``) and their
bound getters/setters kept in flat lists. Per step there is one batched write (the four
commands of every instance, with the disturbance moment of :meth:`JSBSimFleet.set_disturbance_moment`
when it changed: one pass over one flat setter list) and one batched read (12 getter calls
per instance, then :func:`state_from_raw_kernel` converts and checks the fleet in one numba
call; :func:`state_from_raw` is its numpy reference, ``JSBSimFleet(method="numpy")``).
"""
from __future__ import annotations

import math
import operator
import os
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Mapping

import jsbsim
import numba
import numpy as np

from aircraft.fdm import FDMError, IntervalRecord, TrimError, check_interval
from aircraft.jet_types import SUPPORTED_MODELS, jet_type
from aircraft.jsbsim_model import (
    CMD_PROPERTY,
    DISTURBANCE_MOMENTS,
    GUST_RATE_PROPERTY,
    POS_PROPERTY,
    SCALE_PROPERTY,
    aero_function_axes,
    built_model,
    disturbance_property,
    pos_properties,
    surface_limits,
    thrust_properties,
)
from aircraft.measured_control import measured_control_step
from aircraft.state import COL_ALPHA, COL_H, COL_PSI, COL_Y, N_CONTROL, N_STATE, C, S, check_dt
from simbase.angles import wrap_pi, wrap_pi_scalar
from simbase.geodesy import LocalFrame
from simbase.units import (
    DEG_TO_RAD,
    FT_TO_M,
    LBF_TO_N,
    LBFFT_TO_NM,
    M_TO_FT,
    RAD_TO_DEG,
    SLUG_TO_KG,
    SLUGFT2_TO_KGM2,
)

__all__ = [
    "SUPPORTED_AIRCRAFT", "AERO_SCALE_AXES", "DEFAULT_ORIGIN_RAD", "ALPHA_STALL_RAD", "TRIM_MODE_FULL",
    "TRIM_MODE_TURN", "METHODS", "state_from_raw", "state_from_raw_kernel", "checked_set", "parse_aero_scale",
    "stock_trim", "FG_STATE_NAMES", "FG_INPUT_NAMES", "JSBSimFleet",
]

SUPPORTED_AIRCRAFT: tuple[str, ...] = SUPPORTED_MODELS  # "A4" first (the default)
AERO_SCALE_AXES: tuple[str, ...] = tuple(SCALE_PROPERTY)  # drag, side, lift, roll, pitch, yaw

# Choice (the paper gives no location): shared-frame origin 40° N, 0° E at sea level.
DEFAULT_ORIGIN_RAD: tuple[float, float] = (40.0 * DEG_TO_RAD, 0.0)
# Choice: |alpha| beyond 20° counts as stall (the A4 CL table peaks at 0.26 rad ≈ 15°).
ALPHA_STALL_RAD = 20.0 * DEG_TO_RAD
TRIM_MODE_FULL = 1  # jsbsim FGTrim modes (docs/jsbsim.md §4)
TRIM_MODE_TURN = 5
_LOG_KEEP = 20  # JSBSim error messages kept for error reports

# State read, in the order of the raw columns (converted in JSBSimFleet._read_state).
_STATE_PROPS: tuple[str, ...] = (
    "velocities/vt-fps",  # V, true airspeed
    "aero/alpha-rad",
    "aero/beta-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",  # [0, 2π): unwrapped against the previous read
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-ft",
)
_ACCEL_PROPS = ("accelerations/pdot-rad_sec2", "accelerations/qdot-rad_sec2",
                "accelerations/rdot-rad_sec2")
_CMD_PROPS = ("fcs/throttle-cmd-norm", CMD_PROPERTY["elevator"], CMD_PROPERTY["aileron"],
              CMD_PROPERTY["rudder"])
_MOMENT_PROPS = tuple(disturbance_property(name) for name in DISTURBANCE_MOMENTS)
_NORM_CMD_PROPS = ("fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm", "fcs/aileron-cmd-norm",
                   "fcs/roll-trim-cmd-norm", "fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm")
# Read by JSBSimFleet.derivative_at: body accelerations (ft/s²), body angular accelerations,
# Euler-angle rates (rad/s), north/east/up velocities (ft/s).
_DERIV_PROPS = ("accelerations/udot-ft_sec2", "accelerations/vdot-ft_sec2",
                "accelerations/wdot-ft_sec2", *_ACCEL_PROPS, "velocities/phidot-rad_sec",
                "velocities/thetadot-rad_sec", "velocities/psidot-rad_sec",
                "velocities/v-north-fps", "velocities/v-east-fps", "velocities/h-dot-fps")
# Wind inputs (ft/s, north-east-DOWN) and the ground velocity read (ft/s, north, east, up).
_WIND_PROPS = ("atmosphere/wind-north-fps", "atmosphere/wind-east-fps", "atmosphere/wind-down-fps")
_GUST_PROPS = ("atmosphere/gust-north-fps", "atmosphere/gust-east-fps", "atmosphere/gust-down-fps")
_GUST_RATE_PROPS = tuple(GUST_RATE_PROPERTY[a] for a in "pqr")
_GROUND_VEL_PROPS = ("velocities/v-north-fps", "velocities/v-east-fps", "velocities/h-dot-fps")
_TURB_TYPE_PROP = "atmosphere/turb-type"
_TURB_OFF = 0.0  # atmosphere/turb-type 0: JSBSim's own turbulence off
_SEED_PROPS = ("simulation/randomseed", "atmosphere/randomseed")
_NEU_TO_NED = np.array([1.0, 1.0, -1.0])
_WRAP_COLS = [S.psi, S.y]  # raw columns unwrapped in _read_state: psi, longitude
_CALL = operator.call  # map(_CALL, getters) calls each bound getter (no Python loop body)
METHODS = ("numba", "numpy")


def state_from_raw(raw, gain, offset, psi_prev, lon0_rad, alpha_stall_rad, X_out) -> int:
    """Fleet state (SI, shared frame) from the raw JSBSim reads, and the FDM checks.

    ``raw`` (N, 12): the ``_STATE_PROPS`` values (ft, rad, geodetic rad). psi ([0, 2π) in
    JSBSim) is unwrapped about ``psi_prev`` (N,) (the previous read; updated in place) and
    the longitude about ``lon0_rad``; then every column is affine, X = raw gain + offset
    (ft → m, latitude/longitude → north/east metres of the frame), into ``X_out`` (N, 12).

    Returns the index of the first aircraft whose state is non-finite, below sea level or
    past ``alpha_stall_rad``, or -1. Numpy reference of :func:`state_from_raw_kernel`.
    """
    ref = np.empty((raw.shape[0], 2))
    ref[:, 0] = psi_prev
    ref[:, 1] = lon0_rad
    r = raw.copy()
    r[:, _WRAP_COLS] = ref + wrap_pi(r[:, _WRAP_COLS] - ref)
    X_out[...] = r * gain + offset
    psi_prev[...] = X_out[:, S.psi]
    bad = (~np.isfinite(X_out).all(axis=1) | (X_out[:, S.h] < 0.0)
           | (np.abs(X_out[:, S.alpha]) > alpha_stall_rad))
    return int(np.argmax(bad)) if bad.any() else -1


@numba.njit(cache=True)
def state_from_raw_kernel(raw, gain, offset, psi_prev, lon0_rad, alpha_stall_rad, X_out):
    """numba twin of :func:`state_from_raw` (same arguments, same arithmetic)."""
    first_bad = -1
    for i in range(raw.shape[0]):
        ok = True
        for j in range(N_STATE):
            v = raw[i, j]
            if j == COL_PSI or j == COL_Y:
                ref = psi_prev[i] if j == COL_PSI else lon0_rad
                v = ref + wrap_pi_scalar(v - ref)
            x = v * gain[j] + offset[j]
            X_out[i, j] = x
            if not math.isfinite(x):
                ok = False
        psi_prev[i] = X_out[i, COL_PSI]
        if first_bad < 0 and not (ok and not X_out[i, COL_H] < 0.0
                                  and not abs(X_out[i, COL_ALPHA]) > alpha_stall_rad):
            first_bad = i
    return first_bad


def _sum_of(nodes) -> Callable[[], float]:
    """A getter of the sum of several property nodes (the thrust of all engines)."""
    getters = tuple(nd.get_double_value for nd in nodes)
    return lambda: math.fsum(g() for g in getters)


def _finite_controls(U: np.ndarray) -> list:
    """The (N, 4) controls as rows of Python floats (what the pybind setters take cheapest), or a
    ValueError naming the first non-finite entry."""
    rows = U.tolist()
    if not math.isfinite(sum(map(sum, rows))):  # NaN/inf anywhere makes the sum non-finite
        i, j = np.argwhere(~np.isfinite(U))[0]
        raise ValueError(f"controls: aircraft {i + 1} column {j} is {U[i, j]!r}; expected finite")
    return rows


class _KeepErrorsLogger(jsbsim.FGLogger):
    """Swallow JSBSim console messages; keep the last few of level ERROR or worse so a
    failure report can say why (e.g. "wdot doesn't appear to be trimmable")."""

    def __init__(self):
        super().__init__()
        self.errors: deque[str] = deque(maxlen=_LOG_KEEP)
        self._level = jsbsim.LogLevel.BULK

    def set_level(self, level):
        self._level = level

    def message(self, message):
        if self._level >= jsbsim.LogLevel.ERROR and message.strip():
            self.errors.append(message.strip())

    def flush(self):
        pass

    def file_location(self, filename, line):
        pass

    def format(self, fmt):
        pass


def _silence_jsbsim() -> None:
    """Silence JSBSim's console (call before creating an FGFDMExec): JSBSIM_DEBUG=0 hides
    the start-up banner, the logger swallows trim and run-time messages (docs/jsbsim.md §6)."""
    os.environ["JSBSIM_DEBUG"] = "0"
    if not isinstance(jsbsim.get_logger(), _KeepErrorsLogger):
        jsbsim.set_logger(_KeepErrorsLogger())


def checked_set(fdm, name: str, value: float) -> None:
    """Write a JSBSim property that must already exist, and read it back.

    Raises
    ------
    FDMError
        ``name`` does not exist (a misspelt name would be silently created by a plain
        ``fdm[name] = value`` and do nothing), or it does not read back ``value`` (a
        read-only or overridden property).
    """
    node = fdm.get_property_manager().get_node(name)
    if node is None:
        raise FDMError(f"JSBSim property {name!r} does not exist; writing it would create a new, "
                       "unused property (misspelt name?)")
    node.set_double_value(float(value))
    back = node.get_double_value()
    if not (back == float(value) or abs(back - float(value)) <= 1e-9 * max(1.0, abs(float(value)))):
        raise FDMError(f"JSBSim property {name!r} reads back {back!r} after writing {float(value)!r}; "
                       "expected a writable property")


def _recent_jsbsim_errors() -> str:
    lg = jsbsim.get_logger()
    errors = getattr(lg, "errors", None)
    if not errors:
        return ""
    text = "; ".join(errors)
    errors.clear()
    return f" (JSBSim: {text})"


def parse_aero_scale(aero_scale: float | Mapping[str, float]) -> dict[str, float]:
    """Return ``{axis: k}`` for the six axes from one k or a partial dict (missing axes: 1).

    Raises
    ------
    ValueError
        A k that is not a finite number > 0, or an unknown axis name.
    """
    if isinstance(aero_scale, Mapping):
        unknown = set(aero_scale) - set(AERO_SCALE_AXES)
        if unknown:
            raise ValueError(f"aero_scale axes {sorted(unknown)} unknown; expected a subset of "
                             f"{list(AERO_SCALE_AXES)}")
        scale = {axis: aero_scale.get(axis, 1.0) for axis in AERO_SCALE_AXES}
    else:
        scale = {axis: aero_scale for axis in AERO_SCALE_AXES}
    out = {}
    for axis, k in scale.items():
        try:
            kf = float(k)
        except (TypeError, ValueError):
            raise ValueError(f"aero_scale[{axis!r}] = {k!r}; expected a number > 0") from None
        if not math.isfinite(kf) or kf <= 0.0:
            raise ValueError(f"aero_scale[{axis!r}] = {k!r}; expected a finite scale factor "
                             "k > 0 (C_act = k * C_nom)")
        out[axis] = kf
    return out


def _fleet_vector(value, n: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    try:
        a = np.broadcast_to(a, (n,)).copy()
    except ValueError:
        raise ValueError(f"{name} has shape {a.shape}; expected a scalar or ({n},)") from None
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{name}: aircraft {i + 1} has {a[i]!r}; expected a finite number")
    return a


def _air_start_and_trim(fdm, V_mps, h_m, psi_rad, phi_rad, lat_rad, lon_rad) -> None:
    """Air start one instance (ic/* in ft and rad; docs/jsbsim.md §6), engine running,
    gear up, then FGTrim FULL (level) or TURN (bank != 0). Raises jsbsim.TrimFailureError."""
    _recent_jsbsim_errors()  # drop stale messages so a failure report shows this trim's
    fdm["ic/h-sl-ft"] = float(h_m) * M_TO_FT
    fdm["ic/vt-fps"] = float(V_mps) * M_TO_FT
    fdm["ic/psi-true-rad"] = float(psi_rad)
    fdm["ic/phi-rad"] = float(phi_rad)
    fdm["ic/gamma-rad"] = 0.0
    fdm["ic/lat-geod-rad"] = float(lat_rad)
    fdm["ic/long-gc-rad"] = float(lon_rad)
    fdm.run_ic()
    fdm.get_propulsion().init_running(-1)
    fdm["gear/gear-cmd-norm"] = 0.0
    fdm.do_trim(TRIM_MODE_TURN if phi_rad != 0.0 else TRIM_MODE_FULL)


def stock_trim(V_mps: float, h_m: float, phi_rad: float = 0.0, psi_rad: float = 0.0,
               origin: tuple[float, ...] = DEFAULT_ORIGIN_RAD, model: str = "A4") -> dict[str, float]:
    """Trim the unmodified stock model (``load_model(model)``, default the A4) at the origin
    of the frame.

    The reference for "with k = 1 the perturbed copy trims exactly as the stock A4". The
    surface angles are the stock ``fcs/*-pos-rad`` properties (0 for a type whose stock FCS
    writes only normalised positions, the T38).
    Returns ``throttle``, ``elevator_rad``, ``aileron_rad``, ``rudder_rad``, ``alpha_rad``,
    ``theta_rad``, ``phi_rad``. Raises :class:`TrimError` if FGTrim fails.
    """
    _silence_jsbsim()
    frame = LocalFrame(*(float(v) for v in origin))
    fdm = jsbsim.FGFDMExec(str(Path(jsbsim.get_default_root_dir())))
    fdm.load_model(jet_type(model).model)
    try:
        _air_start_and_trim(fdm, V_mps, h_m, psi_rad, phi_rad, frame.lat0_rad, frame.lon0_rad)
    except jsbsim.TrimFailureError:
        raise TrimError(f"stock {model} trim failed at V = {V_mps:g} m/s, h = {h_m:g} m, bank = "
                        f"{phi_rad:g} rad{_recent_jsbsim_errors()}") from None
    return {"throttle": fdm["fcs/throttle-cmd-norm"],
            "elevator_rad": fdm[POS_PROPERTY["elevator"]],
            "aileron_rad": fdm[POS_PROPERTY["aileron"]],
            "rudder_rad": fdm[POS_PROPERTY["rudder"]],
            "alpha_rad": fdm["aero/alpha-rad"], "theta_rad": fdm["attitude/theta-rad"],
            "phi_rad": fdm["attitude/phi-rad"]}


# jsbsim.FGLinearization's state and input names, and where they go in ours.
FG_STATE_NAMES: tuple[str, ...] = ("Vt", "Alpha", "Theta", "Q", "Beta", "Phi", "P", "Psi", "R",
                                   "Latitude", "Longitude", "Alt")
_FG_TO_STATE = {"Vt": S.V, "Alpha": S.alpha, "Theta": S.theta, "Q": S.q, "Beta": S.beta,
                "Phi": S.phi, "P": S.p, "Psi": S.psi, "R": S.r, "Latitude": S.x,
                "Longitude": S.y, "Alt": S.h}
FG_INPUT_NAMES: tuple[str, ...] = ("ThtlCmd", "DaCmd", "DeCmd", "DrCmd")
_FG_TO_CONTROL = {"ThtlCmd": C.throttle, "DaCmd": C.aileron, "DeCmd": C.elevator,
                  "DrCmd": C.rudder}


class JSBSimFleet:
    """N perturbed JSBSim A4 instances on one integer clock (:class:`~aircraft.fdm.FleetFDM`).

    Parameters
    ----------
    n : int
        Number of aircraft (>= 1).
    dt_s : float
        FDM step (s); default 1/120.
    aero_scale : float or dict
        C_act = k · C_nom for every coefficient, or per axis
        (``drag, side, lift, roll, pitch, yaw``; missing axes are 1).
    origin : (lat0_rad, lon0_rad) or (lat0_rad, lon0_rad, h0_m)
        Origin of the shared local frame; default :data:`DEFAULT_ORIGIN_RAD`.
    cache_dir : Path, optional
        Cache for the built model (see :func:`aircraft.jsbsim_model.build_perturbed_a4`).
    aircraft : str
        The JSBSim type, one of :data:`SUPPORTED_AIRCRAFT` (case-insensitive); default ``"A4"``.
    native_turbulence : aircraft.wind.JSBSimTurbulence, optional
        JSBSim's own MIL-F-8785C turbulence (``WindParams.jsbsim_turbulence``), one seed per
        instance, switched on after every trim; None (default): turbulence off
        (``atmosphere/turb-type`` = 0), any turbulence comes from :meth:`set_wind`.
    method : {"numba", "numpy"}
        The state conversion of every read: :func:`state_from_raw_kernel` (default) or its
        numpy reference :func:`state_from_raw`.
    """

    supports_kinematic_disturbance = False

    def __init__(self, n: int, dt_s: float = 1.0 / 120.0, aero_scale: float | dict = 1.5,
                 origin: tuple[float, ...] = DEFAULT_ORIGIN_RAD, cache_dir: Path | str | None = None,
                 aircraft: str = "A4", native_turbulence=None, method: str = "numba"):
        if str(aircraft).upper() not in {m.upper() for m in SUPPORTED_AIRCRAFT}:
            raise ValueError(f"unknown JSBSim aircraft {aircraft!r}; supported: {list(SUPPORTED_AIRCRAFT)}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n = {n!r}; expected an integer number of aircraft >= 1")
        if method not in METHODS:
            raise ValueError(f"JSBSimFleet method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        self.n = int(n)
        self.dt_s = check_dt(dt_s)
        self.aero_scale = parse_aero_scale(aero_scale)
        try:
            self.frame = LocalFrame(*(float(v) for v in origin))
        except TypeError:
            raise ValueError(f"origin = {origin!r}; expected (lat0_rad, lon0_rad[, h0_m])") from None
        self.aircraft = jet_type(aircraft).model
        if native_turbulence is not None:
            seeds = getattr(native_turbulence, "seeds", None)
            if seeds is None or not callable(getattr(native_turbulence, "properties", None)):
                raise ValueError(f"native_turbulence = {native_turbulence!r}; expected an "
                                 "aircraft.wind.JSBSimTurbulence")
            if len(seeds) != self.n:
                raise ValueError(f"native_turbulence has {len(seeds)} seeds; this fleet has {self.n} "
                                 "aircraft (expected one seed per instance)")
        self.native_turbulence = native_turbulence
        _silence_jsbsim()
        self._model = built_model(cache_dir, self.aircraft)
        pos = pos_properties(self.aircraft)
        self._surface_props = (pos["elevator"], pos["aileron"], pos["rudder"])
        self._thrust_props = thrust_properties(self._model.aircraft_dir / self._model.name /
                                               f"{self._model.name}.xml")
        self._tick = 0
        self._trimmed = False
        self._fresh = False
        self._X = np.full((self.n, N_STATE), np.nan)
        self._psi_prev = np.zeros(self.n)
        self._first_bad = -1  # first aircraft failing the checks of the last read
        self._raw = np.empty((self.n, N_STATE))  # the raw reads (JSBSim units), row per instance
        self._raw_flat = self._raw.reshape(-1)  # a view: the getters' order
        # raw JSBSim column -> SI shared-frame column, X = raw * gain + offset (after unwraps)
        north, east = self.frame.north_m_per_rad, self.frame.east_m_per_rad
        gain = np.ones(N_STATE)
        offset = np.zeros(N_STATE)
        gain[S.V] = gain[S.h] = FT_TO_M
        gain[S.x], offset[S.x] = north, -self.frame.lat0_rad * north  # raw column: latitude
        gain[S.y], offset[S.y] = east, -self.frame.lon0_rad * east  # raw column: longitude
        self._state_gain, self._state_offset = gain, offset
        self._build_instances()

    # -- construction ---------------------------------------------------------------
    def _build_instances(self) -> None:
        """(Re)create the N FGFDMExec instances and cache their property nodes.

        A fresh instance per reset makes every run reproducible bit for bit (JSBSim #329:
        reset without re-trim drifts; ``load_model`` twice on one instance fails).
        """
        m = self._model
        self._fdms = []
        for i in range(self.n):
            fdm = jsbsim.FGFDMExec(str(Path(jsbsim.get_default_root_dir())))
            self._seed(fdm, i)  # before load_model (and again after every trim)
            ok = fdm.load_model_with_paths(m.name, str(m.aircraft_dir), str(m.engine_dir),
                                           str(m.systems_dir))
            if not ok:
                raise FDMError(f"JSBSim could not load {m.aircraft_dir / m.name}"
                               f"{_recent_jsbsim_errors()}", aircraft=i + 1)
            fdm.set_dt(self.dt_s)
            for axis, k in self.aero_scale.items():
                fdm[SCALE_PROPERTY[axis]] = k
            checked_set(fdm, _TURB_TYPE_PROP, _TURB_OFF)  # trim in still air; see reset()
            for name in _WIND_PROPS + _GUST_PROPS + _GUST_RATE_PROPS:
                checked_set(fdm, name, 0.0)
            self._fdms.append(fdm)
        pm = [f.get_property_manager() for f in self._fdms]

        def nodes(names):
            out = []
            for p in pm:
                row = []
                for name in names:
                    node = p.get_node(name)
                    if node is None:
                        raise FDMError(f"JSBSim property {name!r} missing in {m.aircraft_dir}")
                    row.append(node)
                out.append(row)
            return out

        self._get_state = [[nd.get_double_value for nd in row] for row in nodes(_STATE_PROPS)]
        self._flat_state_getters = [g for row in self._get_state for g in row]
        self._get_accel = [[nd.get_double_value for nd in row] for row in nodes(_ACCEL_PROPS)]
        self._get_surf = [[nd.get_double_value for nd in row] for row in nodes(self._surface_props)]
        self._flat_surf_getters = [g for row in self._get_surf for g in row]
        # One getter per engine; the A4's one engine is read as before (no sum).
        self._get_thrust = [row[0].get_double_value if len(row) == 1 else _sum_of(row)
                            for row in nodes(self._thrust_props)]
        self._set_cmd = [[nd.set_double_value for nd in row] for row in nodes(_CMD_PROPS)]
        self._set_moment = [[nd.set_double_value for nd in row] for row in nodes(_MOMENT_PROPS)]
        # Per instance: the four command setters and the three moment setters (batched writes).
        self._set_inputs = [(*cmd, *mom) for cmd, mom in zip(self._set_cmd, self._set_moment)]
        self._moment_rows = [[0.0, 0.0, 0.0] for _ in range(self.n)]  # set_disturbance_moment's, N·m
        self._moment_pending = False  # ... not yet written to the instances
        self._set_wind = [[nd.set_double_value for nd in row] for row in nodes(_WIND_PROPS)]
        self._set_gust = [[nd.set_double_value for nd in row] for row in nodes(_GUST_PROPS)]
        self._set_gust_rate = [[nd.set_double_value for nd in row] for row in nodes(_GUST_RATE_PROPS)]
        self._get_ground_vel = [[nd.get_double_value for nd in row] for row in nodes(_GROUND_VEL_PROPS)]
        self._runs = [f.run for f in self._fdms]
        self._zero_wind()
        self._fresh = True

    def _seed(self, fdm, i: int) -> None:
        """Seed instance i's generators (native turbulence only; JSBSim starts at seed 0)."""
        if self.native_turbulence is not None:
            for name in _SEED_PROPS:
                checked_set(fdm, name, float(self.native_turbulence.seeds[i]))

    def _zero_wind(self) -> None:
        self._gust0_fps = np.zeros((self.n, 3))  # gust part (NED, ft/s) at the time it was set
        self._wind_acc_fps2 = np.zeros((self.n, 3))
        self._wind_t0_s = 0.0
        self._wind_ramp = False

    # -- clock ------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        """Integer number of FDM steps since the last reset."""
        return self._tick

    @property
    def time_s(self) -> float:
        """Simulation time ``tick * dt_s`` (s)."""
        return self._tick * self.dt_s

    # -- reset / trim -----------------------------------------------------------------
    def _condition(self, i: int, V, h, phi) -> str:
        k = self.aero_scale
        ks = f"{k['drag']:g}" if len(set(k.values())) == 1 else str(k)
        return (f"V = {V[i]:g} m/s, h = {h[i]:g} m, bank = {phi[i]:g} rad "
                f"({phi[i] * RAD_TO_DEG:.1f} deg), aero scale k = {ks}")

    def reset(self, V_mps, h_m, psi_rad, x_m, y_m, phi_rad=None) -> np.ndarray:
        """Air-start and trim every aircraft; return the trim controls.

        Parameters
        ----------
        V_mps, h_m, psi_rad, x_m, y_m : float or (N,) array
            True airspeed (m/s), altitude above sea level (m), heading (rad), position in
            the shared frame (m, x north, y east).
        phi_rad : float or (N,) array, optional
            Bank angle (rad); nonzero → a steady coordinated turn (FGTrim TURN), else level
            flight (FGTrim FULL).

        Returns
        -------
        (N, 4) array
            Trim [throttle, elevator, aileron, rudder] (1, rad, rad, rad).

        Raises
        ------
        TrimError
            FGTrim failed, or the trim lies past stall; names the aircraft and condition.
        """
        n = self.n
        V = _fleet_vector(V_mps, n, "V_mps")
        h = _fleet_vector(h_m, n, "h_m")
        psi = _fleet_vector(psi_rad, n, "psi_rad")
        x = _fleet_vector(x_m, n, "x_m")
        y = _fleet_vector(y_m, n, "y_m")
        phi = _fleet_vector(0.0 if phi_rad is None else phi_rad, n, "phi_rad")
        for name, a, lo in (("V_mps", V, 0.0), ("h_m", h, 0.0)):
            if np.any(a <= lo):
                i = int(np.argmax(a <= lo))
                raise ValueError(f"{name}: aircraft {i + 1} has {a[i]!r}; expected a value > {lo}")
        if not self._fresh:
            self._build_instances()
        self._flush_moment()
        self._fresh = False
        self._trimmed = False
        lat, lon, _ = self.frame.to_geodetic(x, y, h)
        controls = np.empty((n, N_CONTROL))
        for i, fdm in enumerate(self._fdms):
            try:
                _air_start_and_trim(fdm, V[i], h[i], psi[i], phi[i], lat[i], lon[i])
            except jsbsim.TrimFailureError:
                raise TrimError(f"aircraft {i + 1}: JSBSim {self.aircraft} trim failed at "
                                f"{self._condition(i, V, h, phi)}{_recent_jsbsim_errors()}; "
                                "expected a speed, altitude and bank at which the aircraft "
                                "can hold steady flight", aircraft=i + 1, t_s=0.0) from None
            alpha = fdm["aero/alpha-rad"]
            if abs(alpha) > ALPHA_STALL_RAD:
                raise TrimError(f"aircraft {i + 1}: JSBSim {self.aircraft} trims at alpha = "
                                f"{alpha:.3f} rad, past the stall limit {ALPHA_STALL_RAD:.3f} rad, "
                                f"at {self._condition(i, V, h, phi)}", aircraft=i + 1, t_s=0.0)
            controls[i, 0] = fdm["fcs/throttle-cmd-norm"]
            controls[i, 1:] = [g() for g in self._get_surf[i]]
            # Hand the trim over from the norm path (used by FGTrim) to the radian commands.
            for name in _NORM_CMD_PROPS:
                fdm[name] = 0.0
            for setter, u in zip(self._set_cmd[i], controls[i]):
                setter(float(u))
        self._zero_wind()
        if self.native_turbulence is not None:
            for i, fdm in enumerate(self._fdms):
                self._seed(fdm, i)
                for name, value in self.native_turbulence.properties().items():
                    checked_set(fdm, name, value)
        # One run() after trim before any throttle change (docs/jsbsim.md §2: else the first step
        # jumps); the clock then starts at zero.
        self._psi_prev = psi.copy()
        for i, run in enumerate(self._runs):
            if not run():
                raise FDMError(f"aircraft {i + 1}: JSBSim run() failed right after trim", i + 1, 0.0)
        self._tick = 0
        self._trimmed = True
        self._read_state()
        self._check(0.0)
        return controls

    # -- stepping ---------------------------------------------------------------------
    def step(self, controls: np.ndarray, n_steps: int = 1) -> None:
        """Hold ``controls`` (N, 4) and advance every instance ``n_steps`` FDM steps.

        Throttle is clipped to [0, 1]; surface commands (rad) are clipped by the model's
        direct channels and rate limited by its actuators.

        Raises
        ------
        FDMError
            ``run()`` failed, or the state is NaN, below sea level or past stall; names the
            aircraft (1-based) and the time.
        """
        if not self._trimmed:
            raise FDMError("JSBSimFleet.step called before reset() (or after a failure)")
        U = np.asarray(controls, dtype=float)
        if U.shape != (self.n, N_CONTROL):
            raise ValueError(f"controls must have shape ({self.n}, {N_CONTROL}), got {U.shape}")
        rows = _finite_controls(U)
        if n_steps.__class__ is not int:
            if isinstance(n_steps, bool) or int(n_steps) != n_steps:
                raise ValueError(f"n_steps = {n_steps!r}; expected an integer >= 1")
            n_steps = int(n_steps)
        if n_steps < 1:
            raise ValueError(f"n_steps = {n_steps!r}; expected an integer >= 1")
        self._advance(rows, n_steps)

    def _advance(self, rows: list, n_steps: int) -> None:
        """:meth:`step` after its checks: ``rows`` the controls as lists of floats."""
        self._write_inputs(rows)
        runs = self._runs
        ramp = self._wind_ramp
        for k in range(n_steps):
            if ramp:
                self._write_gusts(self.time_s + k * self.dt_s)
            for i, run in enumerate(runs):
                if not run():
                    self._tick += k
                    self._trimmed = False
                    raise FDMError(f"aircraft {i + 1}: JSBSim run() returned False at "
                                   f"t = {self.time_s:.3f} s{_recent_jsbsim_errors()}",
                                   aircraft=i + 1, t_s=self.time_s)
        self._tick += n_steps
        self._read_state()
        self._check(self.time_s)

    def fly_interval(self, inner_loop, injector, cmd: np.ndarray, n_control: int,
                     fdm_per_control: int) -> IntervalRecord:
        """Fly ``n_control`` control steps of ``fdm_per_control`` FDM steps each with ``cmd`` held.

        Each control step at t = tick dt: the Section-4 disturbances of ``injector`` (the
        rate-sensor error on the measured p, q, r; w1 as its equivalent body moment, written with
        the step's commands: JSBSim has no kinematic disturbance), ``inner_loop.update`` on the
        measured state (both in one call, :func:`aircraft.measured_control.measured_control_step`)
        and :meth:`step` with its controls. This is the mission's step-by-step control loop
        without the Python between its calls; the fleet, the inner loop and the injector are
        left as that loop leaves them, and a failing step raises what :meth:`step` raises.

        Parameters
        ----------
        inner_loop : InnerLoop (reset, N aircraft)
        injector : DisturbanceInjector (N aircraft)
        cmd : (N, 4) [V_cmd, phi_cmd, theta_cmd, psi_cmd]; not checked: the caller's guidance makes it
        n_control, fdm_per_control : int >= 1

        Returns
        -------
        IntervalRecord of the last control step: its time, the true state at its start and the
        ESO's w1 estimate after it.
        """
        n_control, fdm_per_control = check_interval(self, inner_loop, injector, n_control, fdm_per_control)
        if not self._trimmed:
            raise FDMError("JSBSimFleet.fly_interval called before reset() (or after a failure)")
        cmd = np.ascontiguousarray(cmd, dtype=float)
        X_meas = np.empty((self.n, N_STATE))
        U = np.empty((self.n, N_CONTROL))
        for _ in range(n_control):  # n_control >= 1 (check_interval): t and X_last are set
            t = self.time_s
            X_last = self._X.copy()  # the state at the step's start (the reads refill self._X)
            measured_control_step(inner_loop, injector, t, X_last, cmd, X_meas, U)
            self._moment_rows = injector.moment_nm.tolist()
            self._moment_pending = True
            self._advance(_finite_controls(U), fdm_per_control)
        return IntervalRecord(t, X_last, inner_loop.w1_hat)

    def _write_inputs(self, rows: list) -> None:
        """One batched write: the four commands of every instance (``rows``, U.tolist(); the
        throttle clipped to [0, 1]), and the disturbance moment too if it changed since it
        was last written. Plain Python floats for the pybind setters (cheaper than numpy
        scalars); one pass over the instances."""
        if self._moment_pending:
            k = LBFFT_TO_NM
            for (s_thr, s_el, s_ail, s_rud, s_l, s_m, s_n), (thr, el, ail, rud), (ml, mm, mn) in zip(
                    self._set_inputs, rows, self._moment_rows):
                s_thr(0.0 if thr < 0.0 else (1.0 if thr > 1.0 else thr))  # throttle in [0, 1]
                s_el(el)
                s_ail(ail)
                s_rud(rud)
                s_l(ml / k)  # N·m -> lbf·ft
                s_m(mm / k)
                s_n(mn / k)
            self._moment_pending = False
        else:
            for (s_thr, s_el, s_ail, s_rud), (thr, el, ail, rud) in zip(self._set_cmd, rows):
                s_thr(0.0 if thr < 0.0 else (1.0 if thr > 1.0 else thr))
                s_el(el)
                s_ail(ail)
                s_rud(rud)

    def _flush_moment(self) -> None:
        """Write a disturbance moment not yet written (before any run() outside :meth:`step`)."""
        if self._moment_pending:
            k = LBFFT_TO_NM
            for setters, row in zip(self._set_moment, self._moment_rows):
                for setter, v in zip(setters, row):
                    setter(v / k)
            self._moment_pending = False

    def _read_state(self) -> int:
        """One batched read of the 12 cached nodes of every instance, converted at once
        (:func:`state_from_raw_kernel`, or :func:`state_from_raw` with ``method="numpy"``).

        All conversions are affine per column (ft → m, geodetic → shared frame, see
        :class:`~simbase.geodesy.LocalFrame`) except two angle unwraps: psi ([0, 2π) in
        JSBSim) is made continuous about the previous read, longitude is wrapped about lon0.
        Returns the first aircraft failing the FDM checks, or -1 (:meth:`_check` reports it).
        """
        raw = self._raw
        self._raw_flat[:] = list(map(_CALL, self._flat_state_getters))
        convert = state_from_raw_kernel if self.method == "numba" else state_from_raw
        self._first_bad = convert(raw, self._state_gain, self._state_offset, self._psi_prev,
                                  self.frame.lon0_rad, ALPHA_STALL_RAD, self._X)
        return self._first_bad

    def _check(self, t_s: float) -> None:
        X = self._X
        if self._first_bad < 0:  # the read's own checks (state_from_raw)
            return
        bad = ~np.isfinite(X).all(axis=1)
        low = X[:, S.h] < 0.0
        stall = np.abs(X[:, S.alpha]) > ALPHA_STALL_RAD
        self._trimmed = False
        i = int(np.argmax(bad | low | stall))
        if bad[i]:
            why = "state is NaN/infinite"
        elif low[i]:
            why = f"altitude {X[i, S.h]:.1f} m is below sea level (crash)"
        else:
            why = (f"angle of attack {X[i, S.alpha]:.3f} rad is past the stall limit "
                   f"±{ALPHA_STALL_RAD:.3f} rad ({ALPHA_STALL_RAD * RAD_TO_DEG:.0f} deg)")
        raise FDMError(f"aircraft {i + 1}: {why} at t = {t_s:.3f} s", aircraft=i + 1, t_s=t_s)

    # -- reads --------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """Fleet state (N, 12), SI and radians in the shared local frame (a fresh array).

        Columns: V true airspeed, alpha, beta, p, q, r, phi, theta, psi (continuous, not
        wrapped), x north, y east, h above sea level.
        """
        return self._X.copy()

    def angular_accel_rps2(self) -> np.ndarray:
        """Body angular accelerations [p_dot, q_dot, r_dot] of the last step, (N, 3) rad/s²."""
        return np.array([[g() for g in row] for row in self._get_accel])

    def thrust_n(self) -> np.ndarray:
        """Engine thrust along body x, (N,) N."""
        return np.array([g() for g in self._get_thrust]) * LBF_TO_N

    def surfaces_rad(self) -> np.ndarray:
        """Surface positions after the actuators [elevator, left aileron, rudder], (N, 3) rad."""
        return np.array(list(map(_CALL, self._flat_surf_getters))).reshape(self.n, 3)

    def inertia_kgm2(self) -> np.ndarray:
        """Current body-axis inertia tensors (N, 3, 3), kg m²: [[Ixx, -Ixy, -Ixz], ...] with the
        products of inertia Ixy = ∫xy dm, Ixz = ∫xz dm, Iyz = ∫yz dm.

        JSBSim's properties are not alike (its FGMassBalance class): ``inertia/ixy-slugs_ft2`` and
        ``inertia/iyz-slugs_ft2`` are the products (-J12, -J23), but ``inertia/ixz-slugs_ft2`` is
        the element J13 = -Ixz itself, so it goes into the tensor as it is.
        """
        out = np.empty((self.n, 3, 3))
        for i, f in enumerate(self._fdms):
            ixx, iyy, izz = (f[f"inertia/i{a}{a}-slugs_ft2"] for a in "xyz")
            ixy, j13, iyz = (f[f"inertia/i{a}-slugs_ft2"] for a in ("xy", "xz", "yz"))
            out[i] = [[ixx, -ixy, j13], [-ixy, iyy, -iyz], [j13, -iyz, izz]]
        return out * SLUGFT2_TO_KGM2

    def mass_kg(self) -> np.ndarray:
        """Current mass of each aircraft (fuel burns), (N,) kg."""
        return np.array([f["inertia/mass-slugs"] for f in self._fdms]) * SLUG_TO_KG

    def evaluate_frozen(self, X: np.ndarray, surfaces_rad: np.ndarray, n_eval: int = 3) -> None:
        """Place every aircraft at state ``X`` (N, 12) with surface commands (N, 3) rad and
        evaluate the model with integration suspended (the state does not move).

        Afterwards :meth:`aero_coefficients`, :meth:`aero_loads` and
        :meth:`angular_accel_rps2` refer to that frozen state. The engine is off and the
        gear is (almost) up; ``n_eval`` evaluations let lagged terms (``aero/cl-squared``)
        settle. The fleet must be :meth:`reset` before it is stepped again.
        """
        X = np.asarray(X, dtype=float)
        Us = np.asarray(surfaces_rad, dtype=float)
        if X.shape != (self.n, N_STATE) or Us.shape != (self.n, 3):
            raise ValueError(f"X and surfaces_rad must have shapes ({self.n}, {N_STATE}) and "
                             f"({self.n}, 3), got {X.shape} and {Us.shape}")
        if not self._fresh:
            self._build_instances()
        self._flush_moment()
        self._fresh = False
        self._trimmed = False
        lat, lon, _ = self.frame.to_geodetic(X[:, S.x], X[:, S.y], X[:, S.h])
        for i, fdm in enumerate(self._fdms):
            self._place(fdm, X[i], lat[i], lon[i])
            for setter, u in zip(self._set_cmd[i][1:], Us[i]):
                setter(float(u))
            fdm.run_ic()
            fdm.suspend_integration()
            for _ in range(n_eval):
                fdm.run()
        self._psi_prev = X[:, S.psi].copy()
        self._read_state()

    def aero_coefficients(self) -> dict[str, np.ndarray]:
        """Value of every aerodynamic function (``aero/coefficient/*``) per aircraft:
        {name: (N,)} in N (drag, side, lift axes) or N·m (roll, pitch, yaw axes)."""
        axes = aero_function_axes(self._model.aircraft_dir / self._model.name /
                                  f"{self._model.name}.xml")
        out = {}
        for name, axis in axes.items():
            unit = LBF_TO_N if axis in ("drag", "side", "lift") else LBFFT_TO_NM
            out[name] = np.array([f[name] for f in self._fdms]) * unit
        return out

    def aero_loads(self) -> np.ndarray:
        """Total aerodynamic loads (N, 6): wind-axis forces [fwx, fwy, fwz] (N) and body
        moments about the CG [l, m, n] (N·m), as JSBSim reports them."""
        f_names = ("forces/fwx-aero-lbs", "forces/fwy-aero-lbs", "forces/fwz-aero-lbs")
        m_names = ("moments/l-aero-lbsft", "moments/m-aero-lbsft", "moments/n-aero-lbsft")
        F = np.array([[f[p] for p in f_names] for f in self._fdms]) * LBF_TO_N
        M = np.array([[f[p] for p in m_names] for f in self._fdms]) * LBFFT_TO_NM
        return np.hstack([F, M])

    def exec_instance(self, i: int):
        """The ``jsbsim.FGFDMExec`` of aircraft ``i`` (0-based), e.g. for
        ``jsbsim.FGLinearization``; its units are JSBSim's own (ft, lbf, deg)."""
        return self._fdms[i]

    @staticmethod
    def _place(fdm, x: np.ndarray, lat_rad: float, lon_rad: float) -> None:
        """Write one aircraft's state x (12,) (SI, shared frame) as JSBSim initial conditions."""
        ic = {"ic/vt-fps": x[S.V] * M_TO_FT, "ic/alpha-rad": x[S.alpha], "ic/beta-rad": x[S.beta],
              "ic/p-rad_sec": x[S.p], "ic/q-rad_sec": x[S.q], "ic/r-rad_sec": x[S.r],
              "ic/phi-rad": x[S.phi], "ic/theta-rad": x[S.theta], "ic/psi-true-rad": x[S.psi],
              "ic/lat-geod-rad": lat_rad, "ic/long-gc-rad": lon_rad, "ic/h-sl-ft": x[S.h] * M_TO_FT,
              "gear/gear-cmd-norm": 0.0}
        for name, v in ic.items():
            fdm[name] = float(v)

    def fg_linearization(self, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``jsbsim.FGLinearization`` of aircraft ``i`` (0-based) of this trimmed fleet, converted to
        SI/radian (A (12, 12), B (12, 4)) in ``STATE_NAMES`` / ``CONTROL_NAMES`` order.

        Conversions: Vt and Alt ft → m; latitude/longitude rad → m of the fleet's shared frame
        (x north, y east); the norm commands DaCmd, DeCmd, DrCmd → radians with the surface
        travel of the direct channels (the norm path is an ``aerosurface_scale``: +1 → upper
        limit, −1 → lower limit, so a central difference sees the mean of the two slopes).
        Call right after ``reset`` (FGLinearization needs the trimmed instance).

        The trimmed state is first written into the instance's initial conditions: FGTrim
        leaves ``ic/*`` at the air-start values (α = θ = 0), and FGLinearization's first
        evaluation, rebuilt from them, was then off by 7e-7 ft/s² in V̇. Its 4-point
        difference with a 1e-4 ft/s step turned that into X_V = -0.0242 /s instead of
        -0.0195 /s, and the phugoid damping into 0.127 instead of 0.102.
        """
        x = self.state()[i]
        lat, lon, _ = self.frame.to_geodetic(x[S.x:S.x + 1], x[S.y:S.y + 1], x[S.h:S.h + 1])
        self._place(self._fdms[i], x, float(lat[0]), float(lon[0]))
        lin = jsbsim.FGLinearization(self.exec_instance(i))
        A_fg, B_fg, _, _ = (np.asarray(m, dtype=float) for m in lin.state_space)
        names = tuple(lin.x_names)
        if names != FG_STATE_NAMES:
            raise ValueError(f"FGLinearization states {names}; expected {FG_STATE_NAMES}")
        u_names = tuple(lin.u_names)
        if u_names != FG_INPUT_NAMES:
            raise ValueError(f"FGLinearization inputs {u_names}; expected {FG_INPUT_NAMES}")
        lim = surface_limits(self.aircraft)  # the limits the direct channels were built with
        rad_per_norm = {"ThtlCmd": 1.0, "DaCmd": lim.aileron_max_rad,
                        "DeCmd": 0.5 * (lim.elevator_max_rad - lim.elevator_min_rad),
                        "DrCmd": lim.rudder_max_rad}
        unit = {"Vt": FT_TO_M, "Alt": FT_TO_M, "Latitude": self.frame.north_m_per_rad,
                "Longitude": self.frame.east_m_per_rad}
        perm = [int(_FG_TO_STATE[nm]) for nm in names]
        scale = np.array([unit.get(nm, 1.0) for nm in names])
        # x_SI = T x_fg with T = diag(scale): A_SI = T A T⁻¹, B_SI = T B D⁻¹ (D: rad per norm).
        A_s = scale[:, None] * A_fg / scale[None, :]
        B_s = scale[:, None] * B_fg / np.array([rad_per_norm[nm] for nm in u_names])[None, :]
        A = np.zeros((N_STATE, N_STATE))
        B = np.zeros((N_STATE, N_CONTROL))
        A[np.ix_(perm, perm)] = A_s
        B[perm, :] = 0.0
        cols = [int(_FG_TO_CONTROL[nm]) for nm in u_names]
        B[np.ix_(perm, cols)] = B_s
        return A, B

    def derivative_at(self, X: np.ndarray, controls: np.ndarray, n_eval: int = 2) -> np.ndarray:
        """State derivative Ẋ (N, 12) at state ``X`` (N, 12) with ``controls`` (N, 4) held
        (:class:`~aircraft.fdm.LinearizableFDM`; used by :mod:`aircraft.linearize`).

        Each instance is placed at ``X`` (``ic/*``, ``run_ic``), its engine put in its
        running state at the commanded throttle, and evaluated ``n_eval`` times with
        integration suspended (``aero/alphadot`` feeds Cmα̇ from the previous evaluation,
        so it needs a second pass). JSBSim's body accelerations u̇, v̇, ẇ are turned into
        the paper's wind-axis V̇, α̇, β̇ (eq. 1); ṗ, q̇, ṙ, the Euler-angle rates and the
        north/east/up velocities are JSBSim's own. Surfaces reach their commanded angle
        at once (actuators bypass their rate limit during ``run_ic``); with integration
        suspended the turbine sits at its steady thrust for the throttle. The fleet must
        be :meth:`reset` before it is stepped again.
        """
        X = np.asarray(X, dtype=float)
        U = np.asarray(controls, dtype=float)
        if X.shape != (self.n, N_STATE) or U.shape != (self.n, N_CONTROL):
            raise ValueError(f"X and controls must have shapes ({self.n}, {N_STATE}) and "
                             f"({self.n}, {N_CONTROL}), got {X.shape} and {U.shape}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
            raise ValueError("derivative_at: X or controls contain NaN/inf; expected finite values")
        self._flush_moment()
        self._fresh = False
        self._trimmed = False
        lat, lon, _ = self.frame.to_geodetic(X[:, S.x], X[:, S.y], X[:, S.h])
        raw = np.empty((self.n, len(_DERIV_PROPS)))
        for i, fdm in enumerate(self._fdms):
            self._place(fdm, X[i], lat[i], lon[i])
            for name in _NORM_CMD_PROPS:
                fdm[name] = 0.0
            self._set_cmd[i][0](float(np.clip(U[i, 0], 0.0, 1.0)))
            for setter, u in zip(self._set_cmd[i][1:], U[i, 1:]):
                setter(float(u))
            fdm.run_ic()
            # init_running resumes integration itself, so it comes before the suspend.
            fdm.get_propulsion().init_running(-1)
            fdm.suspend_integration()
            for _ in range(n_eval):
                fdm.run()
            raw[i] = [fdm[name] for name in _DERIV_PROPS]
        self._psi_prev = X[:, S.psi].copy()
        self._read_state()
        V, alpha, beta = X[:, S.V], X[:, S.alpha], X[:, S.beta]
        u = V * np.cos(alpha) * np.cos(beta)
        v = V * np.sin(beta)
        w = V * np.sin(alpha) * np.cos(beta)
        ud, vd, wd = (raw[:, k] * FT_TO_M for k in range(3))
        Vd = (u * ud + v * vd + w * wd) / V
        Xd = np.empty((self.n, N_STATE))
        Xd[:, S.V] = Vd
        Xd[:, S.alpha] = (u * wd - w * ud) / (u * u + w * w)
        Xd[:, S.beta] = (vd * V - v * Vd) / (V * V * np.cos(beta))
        Xd[:, S.p:S.r + 1] = raw[:, 3:6]
        Xd[:, S.phi:S.psi + 1] = raw[:, 6:9]
        # Shared-frame rates: north, east, up (the frame's metric differs from the local
        # one by (R + h0) / (R + h) ~ 1e-4 % at 3 km; neglected).
        Xd[:, S.x:S.h + 1] = raw[:, 9:12] * FT_TO_M
        return Xd

    # -- disturbances -------------------------------------------------------------------
    def set_disturbance_moment(self, moment_nm: np.ndarray) -> None:
        """Apply an external body-axis moment [L, M, N] (N, 3) N·m until changed."""
        M = np.asarray(moment_nm, dtype=float)
        if M.shape != (self.n, 3):
            raise ValueError(f"moment_nm must have shape ({self.n}, 3), got {M.shape}")
        rows = M.tolist()
        if not math.isfinite(sum(map(sum, rows))):  # NaN/inf anywhere makes the sum non-finite
            raise ValueError("moment_nm contains NaN or infinite values; expected finite N·m")
        # Kept in N·m and written (in lbf·ft) with the next step's commands in one batched
        # write, or before any other run().
        self._moment_rows = rows
        self._moment_pending = True

    def set_wind(self, velocity_mps: np.ndarray, accel_mps2: np.ndarray, gust_rates_rps: np.ndarray,
                 mean_mps: np.ndarray | None = None) -> None:
        """Fly in the wind W(t) = velocity + accel (t − now) (north, east, up; (N, 3) m/s,
        m/s²) with rotational gusts [p_g, q_g, r_g] (N, 3) rad/s, until changed.

        ``mean_mps`` (N, 3) goes to ``atmosphere/wind-*-fps`` (held; JSBSim also aligns its
        native turbulence with it), the rest of the wind to ``atmosphere/gust-*-fps``,
        re-written before every FDM step along ``accel_mps2``; the gust rates go to
        ``aero/gust/[pqr]-rad_sec`` (the A4's damping terms read p − p_g, q − q_g, r − r_g).
        """
        arrays = []
        for name, a in (("velocity_mps", velocity_mps), ("accel_mps2", accel_mps2),
                        ("gust_rates_rps", gust_rates_rps), ("mean_mps", mean_mps)):
            if a is None:
                arrays.append(np.zeros((self.n, 3)))
                continue
            a = np.asarray(a, dtype=float)
            if a.shape != (self.n, 3):
                raise ValueError(f"{name} must have shape ({self.n}, 3), got {a.shape}")
            if not math.isfinite(a.sum()):
                raise ValueError(f"{name} contains NaN or infinite values; expected finite numbers")
            arrays.append(a)
        W, A, R, M = arrays
        mean_fps = (M * _NEU_TO_NED * M_TO_FT).tolist()
        for setters, m in zip(self._set_wind, mean_fps):
            for setter, v in zip(setters, m):
                setter(v)
        for setters, r in zip(self._set_gust_rate, R.tolist()):
            for setter, v in zip(setters, r):
                setter(v)
        self._gust0_fps = (W - M) * _NEU_TO_NED * M_TO_FT
        self._wind_acc_fps2 = A * _NEU_TO_NED * M_TO_FT
        self._wind_t0_s = self.time_s
        self._wind_ramp = bool(np.any(self._wind_acc_fps2 != 0.0))
        self._write_gusts(self.time_s)

    def _write_gusts(self, t_s: float) -> None:
        """Write the gust part of the wind at time t_s to every instance."""
        g = (self._gust0_fps + self._wind_acc_fps2 * (t_s - self._wind_t0_s)).tolist()
        for setters, row in zip(self._set_gust, g):
            for setter, v in zip(setters, row):
                setter(v)

    def wind_mps(self) -> np.ndarray:
        """JSBSim's total wind (N, 3) (north, east, up) m/s (steady, gusts and its own
        turbulence), ``atmosphere/total-wind-*-fps``."""
        names = ("atmosphere/total-wind-north-fps", "atmosphere/total-wind-east-fps",
                 "atmosphere/total-wind-down-fps")
        return np.array([[f[nm] for nm in names] for f in self._fdms]) * _NEU_TO_NED * FT_TO_M

    def turbulence_mps(self) -> np.ndarray:
        """JSBSim's own turbulence (N, 3) (north, east, up) m/s, ``atmosphere/turb-*-fps``."""
        names = ("atmosphere/turb-north-fps", "atmosphere/turb-east-fps", "atmosphere/turb-down-fps")
        return np.array([[f[nm] for nm in names] for f in self._fdms]) * _NEU_TO_NED * FT_TO_M

    def ground_velocity_mps(self) -> np.ndarray:
        """Velocity over the ground (N, 3) (north, east, up) m/s (``velocities/v-north-fps``,
        ``v-east-fps``, ``h-dot-fps``)."""
        return np.array([[g() for g in row] for row in self._get_ground_vel]) * FT_TO_M

    def set_kinematic_disturbance(self, w1_rps: np.ndarray) -> None:
        """Not available on JSBSim: see ``supports_kinematic_disturbance``."""
        raise NotImplementedError(
            "JSBSimFleet cannot add w1 to the Euler-angle rates: JSBSim integrates its own "
            "attitude quaternion from the body rates, so there is no kinematic equation to "
            "perturb; apply the disturbance as a moment (set_disturbance_moment) instead")
