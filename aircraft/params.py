"""Aircraft parameters (mass, inertia, geometry, aerodynamics, engine, surface limits).

The numbers live in ``data/aircraft/<name>.toml`` (generated from the JSBSim models by
``python -m aircraft.extract MODEL``; the A4's by its wrapper ``scripts/extract_a4_data.py``;
docs/aircraft.md); :func:`load_aircraft` reads and validates them.
All values are SI and radians. Body axes: x forward, y right, z down, origin at the CG.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = [
    "DATA_DIR", "AIRCRAFT_DIR", "SurfaceLimits", "AeroDerivatives", "EngineParams", "Envelope",
    "AircraftParams", "available_aircraft", "load_aircraft", "common_envelope",
]

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
AIRCRAFT_DIR = DATA_DIR / "aircraft"


def _frozen_array(values: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    a = np.array(values, dtype=float)
    if shape is not None and a.shape != shape:
        raise ValueError(f"expected shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SurfaceLimits:
    """Control-surface travel and rate limits (radians, rad/s).

    The travel limits are the JSBSim A4's (``fcs`` aerosurface_scale ranges); the rate
    limit is the project's choice (60 deg/s on all three surfaces).
    """

    elevator_min_rad: float = -0.35
    elevator_max_rad: float = 0.30
    aileron_max_rad: float = 0.35
    rudder_max_rad: float = 0.35
    surface_rate_rps: float = 1.0472  # project choice: 60 deg/s actuator rate, all surfaces

    @property
    def lower_rad(self) -> np.ndarray:
        """Lower travel limits [elevator, aileron, rudder], (3,) rad."""
        return np.array([self.elevator_min_rad, -self.aileron_max_rad, -self.rudder_max_rad])

    @property
    def upper_rad(self) -> np.ndarray:
        """Upper travel limits [elevator, aileron, rudder], (3,) rad."""
        return np.array([self.elevator_max_rad, self.aileron_max_rad, self.rudder_max_rad])

    def clip(self, surfaces_rad: np.ndarray) -> np.ndarray:
        """Clip surface positions ``(N, 3)`` [elevator, aileron, rudder] to the travel limits."""
        return np.clip(np.asarray(surfaces_rad, dtype=float), self.lower_rad, self.upper_rad)


@dataclass(frozen=True)
class AeroDerivatives:
    """Non-dimensional aerodynamic model of the airframe (nominal, k = 1).

    Force coefficients are in wind axes (drag, side, lift: JSBSim's DRAG/SIDE/LIFT), moment
    coefficients in body axes about the aerodynamic reference point. Rates are
    non-dimensionalised as p̂ = p b / (2V), q̂ = q c̄ / (2V), r̂ = r b / (2V), α̇̂ = α̇ c̄ / (2V).

    CL = CL(α) + CL_q q̂ + CL_de δe
    CD = CD0(α) + CD_induced_k CL² + CD_beta_abs |β| + CD_de_abs |δe|
    CY = CY_beta β + CY_p p̂ + CY_r r̂ + CY_da δa + CY_dr δr
    Cl = Cl_beta β + Cl_p p̂ + Cl_r r̂ + (Cl_da + Cl_da_mach M) δa + Cl_dr δr [+ Cl_beta_alpha α β]
    Cm = Cm0 + Cm_alpha α + Cm_q q̂ + Cm_adot α̇̂ + (Cm_de + Cm_de_mach M) δe
    Cn = Cn_beta β + Cn_p p̂ + Cn_r r̂ + Cn_da δa + Cn_dr δr

    CL(α) and CD0(α) are piecewise-linear tables on ``alpha_table_rad`` (clamped outside).

    Optional terms (absent from a data file: 0, and then not evaluated at all, so a file
    without them gives the same numbers bit for bit): ``Cl_beta_alpha``, the change of Clβ
    with α (the T38's Clβ is a table linear in α; docs/aircraft.md).
    """

    alpha_table_rad: np.ndarray
    CL_alpha_table: np.ndarray
    CD0_alpha_table: np.ndarray
    CL_q: float
    CL_de: float
    CD_induced_k: float
    CD_beta_abs: float
    CD_de_abs: float
    CY_beta: float
    CY_p: float
    CY_r: float
    CY_da: float
    CY_dr: float
    Cl_beta: float
    Cl_p: float
    Cl_r: float
    Cl_da: float
    Cl_da_mach: float
    Cl_dr: float
    Cm0: float
    Cm_alpha: float
    Cm_q: float
    Cm_adot: float
    Cm_de: float
    Cm_de_mach: float
    Cn_beta: float
    Cn_p: float
    Cn_r: float
    Cn_da: float
    Cn_dr: float
    aero_ref_offset_m: np.ndarray  # (3,) body axes, CG -> aerodynamic reference point
    alpha_max_rad: float  # validity/stall limit of the tables (FDMError beyond it)
    Cl_beta_alpha: float = 0.0  # optional: dClβ/dα (1/rad²), the term Cl_beta_alpha α β


@dataclass(frozen=True)
class EngineParams:
    """Steady-state thrust map of the engine and its spool lag.

    ``thrust_table_n[i, j, k]`` is the thrust (N) at altitude ``altitude_table_m[i]``,
    true airspeed ``speed_table_mps[j]`` and throttle ``throttle_table[k]``; trilinear
    interpolation, clamped at the table edges.
    """

    throttle_table: np.ndarray
    speed_table_mps: np.ndarray
    altitude_table_m: np.ndarray
    thrust_table_n: np.ndarray
    spool_tau_s: float
    thrust_offset_m: np.ndarray  # (3,) body axes, CG -> thrust point (thrust along body x)
    throttle_min: float = 0.0
    throttle_max: float = 1.0


@dataclass(frozen=True)
class Envelope:
    """The flight envelope the aircraft data cover: (lowest, highest) true airspeed and altitude,
    and (when the data file states them, its ``[envelope]`` table) the trim speeds and altitude
    the derivatives were read at (docs/aircraft.md)."""

    speed_range_mps: tuple[float, float]
    altitude_range_m: tuple[float, float]
    trim_speeds_mps: tuple[float, ...] | None = None
    trim_altitude_m: float | None = None


@dataclass(frozen=True)
class AircraftParams:
    """Everything the analytic model needs about one aircraft type (SI, radians)."""

    name: str
    mass_kg: float
    Ixx_kgm2: float
    Iyy_kgm2: float
    Izz_kgm2: float
    Ixz_kgm2: float
    wing_area_m2: float
    span_m: float
    chord_m: float
    aero: AeroDerivatives
    engine: EngineParams
    limits: SurfaceLimits = field(default_factory=SurfaceLimits)
    declared_envelope: Envelope | None = None  # the file's [envelope] table, if it has one

    @property
    def envelope(self) -> "Envelope":
        """Where the data are valid: the speeds and altitudes the engine map was measured at.

        Outside it the thrust map is clamped at its edges, so the analytic model and every
        controller's nominal model (both backends) would fly on extrapolated data. A file with
        an ``[envelope]`` table (every type but the A4) states it, with its trim speeds.
        """
        if self.declared_envelope is not None:
            return self.declared_envelope
        e = self.engine
        return Envelope((float(e.speed_table_mps[0]), float(e.speed_table_mps[-1])),
                        (float(e.altitude_table_m[0]), float(e.altitude_table_m[-1])))

    @property
    def inertia_kgm2(self) -> np.ndarray:
        """Body-axis inertia tensor (3, 3), kg m² (Ixz enters with a minus sign)."""
        return np.array([
            [self.Ixx_kgm2, 0.0, -self.Ixz_kgm2],
            [0.0, self.Iyy_kgm2, 0.0],
            [-self.Ixz_kgm2, 0.0, self.Izz_kgm2],
        ])

    @property
    def c(self) -> np.ndarray:
        """Stevens & Lewis inertia constants c1..c9 (eq. 1), shape (9,), index 0 = c1."""
        Ixx, Iyy, Izz, Ixz = self.Ixx_kgm2, self.Iyy_kgm2, self.Izz_kgm2, self.Ixz_kgm2
        gam = Ixx * Izz - Ixz**2
        return np.array([
            ((Iyy - Izz) * Izz - Ixz**2) / gam,
            (Ixx - Iyy + Izz) * Ixz / gam,
            Izz / gam,
            Ixz / gam,
            (Izz - Ixx) / Iyy,
            Ixz / Iyy,
            1.0 / Iyy,
            (Ixx * (Ixx - Iyy) + Ixz**2) / gam,
            Ixx / gam,
        ])


# ---------------------------------------------------------------------------------------
# Loading and validation
# ---------------------------------------------------------------------------------------

_POSITIVE = {"mass_kg", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2", "wing_area_m2", "span_m",
             "chord_m", "spool_tau_s", "alpha_max_rad"}
_VECTOR3 = {"aero_ref_offset_m", "thrust_offset_m"}
_OPTIONAL_AERO = {"Cl_beta_alpha"}  # AeroDerivatives fields with a default (absent: 0)


def common_envelope(envelopes, field: str = "speed_range_mps") -> tuple[float, float]:
    """The intersection (lo, hi) of the types' ``Envelope.<field>`` ranges (lo >= hi: none in common).

    Parameters
    ----------
    envelopes : iterable of Envelope
    field : {"speed_range_mps", "altitude_range_m"}
    """
    r = [getattr(e, field) for e in envelopes]
    return max(a for a, _ in r), min(b for _, b in r)


def available_aircraft() -> list[str]:
    """Names of the aircraft with a data file in ``data/aircraft``."""
    return sorted(p.stem for p in AIRCRAFT_DIR.glob("*.toml"))


def _get(table: Mapping[str, Any], key: str, where: str, src: Path) -> Any:
    if key not in table:
        raise ValueError(f"{src}: missing key '{where}{key}'")
    return table[key]


def _number(table: Mapping[str, Any], key: str, where: str, src: Path) -> float:
    v = _get(table, key, where, src)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{src}: key '{where}{key}' = {v!r}; expected a number")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{src}: key '{where}{key}' = {v!r}; expected a finite number")
    if key in _POSITIVE and v <= 0.0:
        raise ValueError(f"{src}: key '{where}{key}' = {v!r}; expected a value > 0")
    return v


def _array(table: Mapping[str, Any], key: str, where: str, src: Path,
           shape: tuple[int, ...] | None = None) -> np.ndarray:
    v = _get(table, key, where, src)
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{src}: key '{where}{key}' = {v!r}; expected a numeric array") from exc
    if shape is not None and a.shape != shape:
        raise ValueError(f"{src}: key '{where}{key}' has shape {a.shape}; expected {shape}")
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)].ravel()[0]
        raise ValueError(f"{src}: key '{where}{key}' contains {bad!r}; expected finite numbers")
    a.setflags(write=False)
    return a


def _increasing(a: np.ndarray, key: str, src: Path) -> None:
    if a.ndim != 1 or a.size < 2 or np.any(np.diff(a) <= 0):
        raise ValueError(f"{src}: key '{key}' = {a.tolist()}; expected >= 2 strictly increasing values")


def _parse(doc: Mapping[str, Any], src: Path) -> AircraftParams:
    name = _get(doc, "name", "", src)
    mass = _get(doc, "mass", "", src)
    geo = _get(doc, "geometry", "", src)
    aero_t = _get(doc, "aero", "", src)
    eng_t = _get(doc, "engine", "", src)
    lim_t = doc.get("limits", {})

    scalars = {}
    for k in ("mass_kg", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2", "Ixz_kgm2"):
        scalars[k] = _number(mass, k, "mass.", src)
    for k in ("wing_area_m2", "span_m", "chord_m"):
        scalars[k] = _number(geo, k, "geometry.", src)
    # A physical inertia tensor satisfies the triangle inequalities and Ixx Izz > Ixz².
    Ixx, Iyy, Izz, Ixz = (scalars[k] for k in ("Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2", "Ixz_kgm2"))
    if Ixx * Izz - Ixz**2 <= 0.0:
        raise ValueError(f"{src}: mass.Ixz_kgm2 = {Ixz!r} makes the inertia tensor singular "
                         f"(need Ixx*Izz > Ixz**2)")

    aero_kw: dict[str, Any] = {}
    for f in fields(AeroDerivatives):
        if f.name in ("alpha_table_rad", "CL_alpha_table", "CD0_alpha_table"):
            aero_kw[f.name] = _array(aero_t, f.name, "aero.", src)
        elif f.name in _VECTOR3:
            aero_kw[f.name] = _array(aero_t, f.name, "aero.", src, (3,))
        elif f.name in _OPTIONAL_AERO and f.name not in aero_t:
            continue  # the dataclass default (0: the term is not evaluated)
        else:
            aero_kw[f.name] = _number(aero_t, f.name, "aero.", src)
    _increasing(aero_kw["alpha_table_rad"], "aero.alpha_table_rad", src)
    for k in ("CL_alpha_table", "CD0_alpha_table"):
        if aero_kw[k].shape != aero_kw["alpha_table_rad"].shape:
            raise ValueError(f"{src}: key 'aero.{k}' has {aero_kw[k].size} values; expected "
                             f"{aero_kw['alpha_table_rad'].size} (one per aero.alpha_table_rad)")

    eng_kw: dict[str, Any] = {}
    for k in ("throttle_table", "speed_table_mps", "altitude_table_m"):
        eng_kw[k] = _array(eng_t, k, "engine.", src)
        _increasing(eng_kw[k], "engine." + k, src)
    shape = (eng_kw["altitude_table_m"].size, eng_kw["speed_table_mps"].size,
             eng_kw["throttle_table"].size)
    eng_kw["thrust_table_n"] = _array(eng_t, "thrust_table_n", "engine.", src, shape)
    if np.any(np.diff(eng_kw["thrust_table_n"], axis=2) <= 0):
        raise ValueError(f"{src}: key 'engine.thrust_table_n' must increase with throttle")
    eng_kw["spool_tau_s"] = _number(eng_t, "spool_tau_s", "engine.", src)
    eng_kw["thrust_offset_m"] = _array(eng_t, "thrust_offset_m", "engine.", src, (3,))
    for k in ("throttle_min", "throttle_max"):
        if k in eng_t:
            eng_kw[k] = _number(eng_t, k, "engine.", src)

    lim_kw = {}
    for f in fields(SurfaceLimits):
        if f.name in lim_t:
            lim_kw[f.name] = _number(lim_t, f.name, "limits.", src)
    limits = SurfaceLimits(**lim_kw)
    if np.any(limits.lower_rad >= limits.upper_rad) or limits.surface_rate_rps <= 0:
        raise ValueError(f"{src}: [limits] {lim_kw}; expected min < max and a rate > 0")

    engine = EngineParams(**eng_kw)
    envelope = _parse_envelope(doc["envelope"], engine, src) if "envelope" in doc else None
    return AircraftParams(name=str(name), **scalars, aero=AeroDerivatives(**aero_kw),
                          engine=engine, limits=limits, declared_envelope=envelope)


def _parse_envelope(env_t: Mapping[str, Any], engine: EngineParams, src: Path) -> Envelope:
    """The ``[envelope]`` table: ranges inside the thrust map's, three increasing trim speeds
    inside the speed range, the trim altitude inside the altitude range."""
    speed = _array(env_t, "speed_range_mps", "envelope.", src, (2,))
    alt = _array(env_t, "altitude_range_m", "envelope.", src, (2,))
    trims = _array(env_t, "trim_speeds_mps", "envelope.", src, (3,))
    h_trim = _number(env_t, "trim_altitude_m", "envelope.", src)
    for key, rng, table in (("speed_range_mps", speed, engine.speed_table_mps),
                            ("altitude_range_m", alt, engine.altitude_table_m)):
        _increasing(rng, "envelope." + key, src)
        if rng[0] < table[0] or rng[1] > table[-1]:
            raise ValueError(f"{src}: key 'envelope.{key}' = {rng.tolist()} reaches outside the thrust "
                             f"map ({table[0]:g}..{table[-1]:g}); expected a range the data cover")
    _increasing(trims, "envelope.trim_speeds_mps", src)
    if speed[0] <= 0 or trims[0] < speed[0] or trims[-1] > speed[1]:
        raise ValueError(f"{src}: key 'envelope.trim_speeds_mps' = {trims.tolist()}; expected speeds "
                         f"> 0 inside speed_range_mps {speed.tolist()}")
    if not alt[0] <= h_trim <= alt[1]:
        raise ValueError(f"{src}: key 'envelope.trim_altitude_m' = {h_trim!r}; expected a value inside "
                         f"altitude_range_m {alt.tolist()}")
    return Envelope((float(speed[0]), float(speed[1])), (float(alt[0]), float(alt[1])),
                    tuple(float(v) for v in trims), h_trim)


def load_aircraft(name: str = "a4", path: str | Path | None = None) -> AircraftParams:
    """Read and validate ``data/aircraft/<name>.toml`` (or the file at ``path``).

    Raises
    ------
    ValueError
        Unknown aircraft name (the message lists the available ones), unreadable TOML,
        missing key, non-numeric / NaN / infinite value, non-positive mass, inertia or
        geometry; the message names the file, the key and the value.
    """
    if path is None:
        src = AIRCRAFT_DIR / f"{name}.toml"
        if not src.is_file():
            raise ValueError(f"unknown aircraft {name!r}; available: {available_aircraft()} "
                             f"(files in {AIRCRAFT_DIR})")
    else:
        src = Path(path)
        if not src.is_file():
            raise ValueError(f"aircraft data file {str(src)!r} does not exist")
    try:
        with src.open("rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{src}: not valid TOML ({exc})") from exc
    return _parse(doc, src)
