"""The speed changes a type's own engine allows in level flight.

A speed step is thrust- or drag-limited: at full throttle an aircraft gains speed no faster than
``(T_max(V) - D(V)) / m``, and at idle it loses it no faster than ``(D(V) - T_min(V)) / m``,
where the drag ``D(V)`` is the thrust of the level trim at ``V`` (with the aerodynamic scale the
flight sees, C_act = 1.5 C_nom in the paper's Section 4). The shortest time of a step from
``V0`` to ``V1`` is the integral of ``dV / |a(V)|``. The inner-loop check uses it to give every
type the same slack over its own physics that the A4 has over its own
(:mod:`aircraft.inner_loop_check`, docs/model.md "Inner-loop gains per type").

What it leaves out, for every type alike: the engine's spool lag (the step begins at the trim
thrust, not at full thrust), the thrust line's inclination to the flight path (cos α ≈ 1 at
the trims) and the induced drag of the pitch-up or pitch-down while the speed changes. It is a
bound of the airframe, not a prediction of the controller.
"""
from __future__ import annotations

import math

import numpy as np

from aircraft.analytic_trim import trim
from aircraft.engine import thrust_limits_n
from aircraft.fdm import TrimError
from aircraft.params import AircraftParams

__all__ = ["LEVEL_TRIM_STEP_MPS", "SpeedAuthorityError", "level_acceleration_limits_mps2",
           "shortest_speed_change_s"]

LEVEL_TRIM_STEP_MPS = 1.0  # choice: speed spacing of the level trims the integral runs over


class SpeedAuthorityError(ValueError):
    """The type cannot make the speed step: no level trim, or no spare thrust, somewhere on it."""


def level_acceleration_limits_mps2(params: AircraftParams, speeds_mps, altitude_m: float,
                                   aero_scale=1.0) -> tuple[np.ndarray, np.ndarray]:
    """Full-throttle acceleration and idle deceleration in level flight at each speed.

    Parameters
    ----------
    params : AircraftParams
    speeds_mps : array_like (K,), true airspeeds, m/s
    altitude_m : float, m
    aero_scale : float or mapping, the aerodynamic scale of :func:`aircraft.analytic_trim.trim`

    Returns
    -------
    a_max, a_min : ndarray (K,), m/s²
        ``(T_max - T_trim) / m`` and ``(T_min - T_trim) / m`` (the second is negative where idle
        thrust is below the drag).

    Raises
    ------
    SpeedAuthorityError
        The type does not trim level at one of the speeds (the message names it).
    """
    V = np.atleast_1d(np.asarray(speeds_mps, dtype=float))
    a_max = np.empty(V.size)
    a_min = np.empty(V.size)
    for k, v in enumerate(V):
        try:
            tp = trim(params, float(v), float(altitude_m), scale=aero_scale)
        except TrimError as exc:
            raise SpeedAuthorityError(f"{params.name} has no level trim at {v:.1f} m/s, "
                                      f"{altitude_m:.0f} m, aero scale {aero_scale}: {exc}") from exc
        lo, hi = (float(t[0]) for t in thrust_limits_n(v, altitude_m, params))
        a_max[k] = (hi - tp.thrust_n) / params.mass_kg
        a_min[k] = (lo - tp.thrust_n) / params.mass_kg
    return a_max, a_min


def shortest_speed_change_s(params: AircraftParams, v_from_mps: float, v_to_mps: float, altitude_m: float,
                            aero_scale=1.0, step_mps: float = LEVEL_TRIM_STEP_MPS) -> float:
    """The shortest time (s) the type's engine allows for a level speed change ``v_from -> v_to``.

    ∫ dV / |a(V)| with ``a`` the full-throttle acceleration (speeding up) or the idle deceleration
    (slowing down) of :func:`level_acceleration_limits_mps2`, on level trims every ``step_mps``
    (at least two), by the trapezoidal rule on 1 / |a|. Zero for ``v_from == v_to``.

    Raises
    ------
    SpeedAuthorityError
        No level trim on the way, or no spare thrust (``a`` of the wrong sign) at one of the speeds:
        the step cannot be made.
    """
    v0, v1 = float(v_from_mps), float(v_to_mps)
    if v0 == v1:
        return 0.0
    n = max(2, int(math.ceil(abs(v1 - v0) / float(step_mps))) + 1)
    grid = np.linspace(v0, v1, n)
    a_max, a_min = level_acceleration_limits_mps2(params, grid, altitude_m, aero_scale)
    a = a_max if v1 > v0 else -a_min
    if np.any(a <= 0.0):
        k = int(np.argmax(a <= 0.0))
        what = "full throttle does not exceed the drag" if v1 > v0 else "idle thrust is not below the drag"
        raise SpeedAuthorityError(f"{params.name} cannot change speed from {v0:.1f} to {v1:.1f} m/s at "
                                  f"{altitude_m:.0f} m, aero scale {aero_scale}: at {grid[k]:.1f} m/s {what}")
    return float(np.trapezoid(1.0 / a, grid) * math.copysign(1.0, v1 - v0))
