"""The one interface both flight-dynamics backends implement.

A backend is chosen once at start-up (:func:`make_fdm`); the simulation loop then calls
only the methods below, so no step contains an ``if fdm == ...`` ladder.

Shapes: N aircraft; states ``(N, 12)`` in ``aircraft.state.STATE_NAMES`` order (SI,
radians, x north / y east / h up); controls ``(N, 4)`` in ``CONTROL_NAMES`` order
(throttle in [0, 1], surfaces in radians).
"""
from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

__all__ = ["FDMError", "TrimError", "FleetFDM", "LinearizableFDM", "IntervalFDM", "IntervalRecord",
           "check_interval", "make_fdm"]


class IntervalRecord(NamedTuple):
    """What :meth:`IntervalFDM.fly_interval` reports of its last control step."""

    t_s: float  # time of the last control step (s)
    X: np.ndarray  # (N, 12) true state at its start
    w1_hat: np.ndarray  # (N, 3) rad/s, the ESO's w1 estimate after it


class FDMError(RuntimeError):
    """A flight-dynamics failure (NaN, ground strike, stall, trim failure).

    Attributes
    ----------
    aircraft : int or None
        1-based aircraft number, as in the paper, or None if not aircraft-specific.
    t_s : float or None
        Simulation time of the failure.
    """

    def __init__(self, message: str, aircraft: int | None = None, t_s: float | None = None):
        super().__init__(message)
        self.aircraft = aircraft
        self.t_s = t_s


class TrimError(FDMError):
    """No trim exists (or none was found) at the requested flight condition."""


@runtime_checkable
class FleetFDM(Protocol):
    """N aircraft stepped in lockstep on one clock.

    Time is ``tick * dt_s`` with an integer tick counter, never a running sum of dt.
    """

    n: int  # number of aircraft
    dt_s: float  # integration step (s), e.g. 1/120

    @property
    def tick(self) -> int:
        """Integer number of FDM steps since the last reset."""

    @property
    def time_s(self) -> float:
        """Simulation time, ``tick * dt_s``."""

    def reset(self, V_mps: np.ndarray, h_m: np.ndarray, psi_rad: np.ndarray,
              x_m: np.ndarray, y_m: np.ndarray, phi_rad: np.ndarray | None = None) -> np.ndarray:
        """Trim each aircraft at its speed, altitude and bank (level flight; a steady
        coordinated turn when bank != 0), place it at (x, y, h) heading psi, zero the
        clock, and return the trim controls, shape (N, 4).

        Raises :class:`TrimError` naming the aircraft and the flight condition if a trim fails.
        """

    def step(self, controls: np.ndarray, n_steps: int = 1) -> None:
        """Hold ``controls`` (N, 4) and advance every aircraft by ``n_steps * dt_s``.

        Surface commands beyond the surface limits are clipped; actuators are rate limited.
        Raises :class:`FDMError` on divergence (NaN, ground, stall), naming aircraft and time.
        """

    def state(self) -> np.ndarray:
        """Current fleet state, (N, 12), SI and radians (a fresh array)."""

    def angular_accel_rps2(self) -> np.ndarray:
        """Body angular accelerations [p_dot, q_dot, r_dot] of the last step, (N, 3)."""

    def thrust_n(self) -> np.ndarray:
        """Engine thrust along the body x axis, (N,), newtons."""

    def surfaces_rad(self) -> np.ndarray:
        """Actual surface positions [elevator, aileron, rudder] after actuators, (N, 3)."""

    def set_disturbance_moment(self, moment_nm: np.ndarray) -> None:
        """Apply an external body-axis moment [L, M, N] (N, 3) in N·m until changed."""

    def set_kinematic_disturbance(self, w1_rps: np.ndarray) -> None:
        """Add w1 (N, 3) rad/s to the Euler-angle rates [phi_dot, theta_dot, psi_dot]
        (the paper's w1, eq. 1) until changed.

        Backends that cannot inject a kinematic disturbance raise NotImplementedError;
        see ``supports_kinematic_disturbance``.
        """

    supports_kinematic_disturbance: bool

    def set_wind(self, velocity_mps: np.ndarray, accel_mps2: np.ndarray, gust_rates_rps: np.ndarray,
                 mean_mps: np.ndarray | None = None) -> None:
        """Fly in wind until changed: W(t) = velocity + accel (t − t_set) (north, east, up;
        (N, 3) m/s and m/s²), with rotational gusts [p_g, q_g, r_g] (N, 3) rad/s (the air's
        rotation: the aerodynamic rates are p − p_g, q − q_g, r − r_g).

        ``mean_mps`` (N, 3), optional: the steady part of ``velocity_mps`` (JSBSim writes it
        to its steady-wind properties and the rest to its gust properties; the analytic
        model only needs the total). :class:`aircraft.wind.WindField` produces all four.
        The state stays air-relative: V, alpha, beta are airspeed quantities; x, y, h move
        with the ground velocity.
        """

    def ground_velocity_mps(self) -> np.ndarray:
        """Velocity over the ground (N, 3) (north, east, up) m/s: air velocity + wind."""


@runtime_checkable
class LinearizableFDM(FleetFDM, Protocol):
    """A :class:`FleetFDM` that can also evaluate its state derivative at a given state.

    Optional extension: :mod:`aircraft.linearize` differentiates
    :meth:`derivative_at` numerically, which works the same way on every backend.
    """

    def derivative_at(self, X: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """State derivative Ẋ (N, 12) of the disturbance-free airframe at state ``X``
        (N, 12) with ``controls`` (N, 4) held, in ``STATE_NAMES`` order and SI units.

        Surfaces sit at their (clipped) commanded angles, no actuator lag; thrust is the
        engine's steady thrust at the commanded throttle and the current V and h
        (quasi-steady engine). The state does not move; the fleet must be
        :meth:`reset` again before it is stepped.
        """


@runtime_checkable
class IntervalFDM(FleetFDM, Protocol):
    """A :class:`FleetFDM` that can also fly a whole guidance interval in one call.

    Optional extension (both backends have it): a simulation loop that finds
    ``fly_interval`` calls it instead of its control steps; the FDM, the inner loop and the
    injector are left exactly as the control-step loop leaves them.
    """

    def fly_interval(self, inner_loop, injector, cmd: np.ndarray, n_control: int, fdm_per_control: int):
        """Fly ``n_control`` control steps of ``fdm_per_control`` FDM steps with ``cmd`` (N, 4)
        held: per step the Section-4 disturbances of ``injector`` (w1 kinematic where the
        backend ``supports_kinematic_disturbance``, else as the equivalent body moment), the
        inner loop on the measured state, the FDM steps. Returns an :class:`IntervalRecord`
        (the last control step's time, the true state at its start, the ESO's w1 estimate
        after it). Raises :class:`FDMError` as :meth:`step`.
        """


def check_interval(fleet, inner_loop, injector, n_control, fdm_per_control) -> tuple[int, int]:
    """The checks of :meth:`IntervalFDM.fly_interval`'s arguments: returns (n_control, fdm_per_control).

    Raises
    ------
    ValueError
        A count below 1, an inner loop or an injector for another number of aircraft, or an
        inner-loop step that is not ``fdm_per_control`` FDM steps.
    """
    n_control, fdm_per_control = int(n_control), int(fdm_per_control)
    if n_control < 1 or fdm_per_control < 1:
        raise ValueError(f"fly_interval n_control = {n_control}, fdm_per_control = {fdm_per_control}; "
                         "expected integers >= 1")
    if inner_loop.n != fleet.n or injector.n != fleet.n:
        raise ValueError(f"fly_interval: inner loop for {inner_loop.n} and injector for {injector.n} "
                         f"aircraft; this fleet has {fleet.n}")
    if abs(inner_loop.dt_s - fdm_per_control * fleet.dt_s) > 1e-12 * inner_loop.dt_s:
        raise ValueError(f"fly_interval: the inner loop's dt_s = {inner_loop.dt_s!r} s is not "
                         f"fdm_per_control * dt_s = {fdm_per_control * fleet.dt_s!r} s")
    return n_control, fdm_per_control


def make_fdm(kind: str, n: int, dt_s: float, aero_scale: float | dict = 1.5,
             origin_rad: tuple[float, float] | None = None, aircraft: str | None = None,
             **options) -> FleetFDM:
    """Build a fleet FDM backend by name: ``"analytic"`` or ``"jsbsim"``.

    Parameters
    ----------
    kind : {"analytic", "jsbsim"}
    n : int
        Number of aircraft.
    dt_s : float
        Integration step (s).
    aero_scale : float or dict
        C_act = k * C_nom; one k for every coefficient, or a dict by axis
        (``drag, side, lift, roll, pitch, yaw``).
    origin_rad : (lat0, lon0), optional
        Geodetic origin of the local frame (rad). Only JSBSim flies on the globe; the analytic
        model is flat and needs none. Default: the backend's.
    aircraft : str, optional
        The one type of the whole fleet, its data-file name in any case (``"a4"``, ``"t38"``):
        the analytic model of ``data/aircraft/<name>.toml``, or the JSBSim model of that name
        (``"T38"``). Default: the backend's (the A4). A fleet of several types:
        :func:`aircraft.mixed_fleet.make_flight`.
    **options
        The backend's own constructor arguments (``method``, ``native_turbulence``, ...).
    """
    if aircraft is not None:
        if not isinstance(aircraft, str):
            raise ValueError(f"make_fdm aircraft = {aircraft!r}; expected a type name such as 'a4'")
        options["aircraft"] = aircraft.lower() if kind == "analytic" else aircraft
    if kind == "analytic":
        from aircraft.analytic_fdm import AnalyticFleet

        return AnalyticFleet(n=n, dt_s=dt_s, aero_scale=aero_scale, **options)
    if kind == "jsbsim":
        from aircraft.jsbsim_fdm import JSBSimFleet

        if origin_rad is not None:
            options["origin"] = tuple(origin_rad)
        return JSBSimFleet(n=n, dt_s=dt_s, aero_scale=aero_scale, **options)
    raise ValueError(f"unknown FDM backend {kind!r}; expected 'analytic' or 'jsbsim'")
