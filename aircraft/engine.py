"""Steady-state engine thrust map (the JSBSim J52's, measured) and its inverse.

Both backends use it: the analytic model as its engine, the speed controller (both
backends) to turn a thrust demand into a throttle command. Trilinear interpolation in
(altitude, speed, throttle), clamped at the table edges; vectorised over N.
"""
from __future__ import annotations

import numpy as np

from aircraft.params import AircraftParams

__all__ = ["thrust_curves_n", "thrust_n", "thrust_limits_n", "throttle_for_thrust"]


def _bracket(grid: np.ndarray, x: np.ndarray):
    """Lower index (N,) and weight (N,) of ``x`` in the increasing ``grid`` (clamped)."""
    xc = np.clip(x, grid[0], grid[-1])
    i = np.clip(np.searchsorted(grid, xc, side="right") - 1, 0, grid.size - 2)
    w = (xc - grid[i]) / (grid[i + 1] - grid[i])
    return i, w


def thrust_curves_n(V_mps, h_m, params: AircraftParams) -> np.ndarray:
    """Thrust at every throttle breakpoint for each aircraft's (V, h), shape (N, n_throttle)."""
    e = params.engine
    V = np.atleast_1d(np.asarray(V_mps, dtype=float))
    h = np.atleast_1d(np.asarray(h_m, dtype=float))
    V, h = np.broadcast_arrays(V, h)
    ih, wh = _bracket(e.altitude_table_m, h)
    iv, wv = _bracket(e.speed_table_mps, V)
    T = e.thrust_table_n
    wh, wv = wh[:, None], wv[:, None]
    return ((1 - wh) * ((1 - wv) * T[ih, iv] + wv * T[ih, iv + 1])
            + wh * ((1 - wv) * T[ih + 1, iv] + wv * T[ih + 1, iv + 1]))


def thrust_n(throttle, V_mps, h_m, params: AircraftParams) -> np.ndarray:
    """Steady (spooled-up) thrust (N,), newtons, at ``throttle`` in [0, 1] (clipped)."""
    e = params.engine
    thr, V, h = np.broadcast_arrays(np.atleast_1d(np.asarray(throttle, dtype=float)),
                                    np.atleast_1d(np.asarray(V_mps, dtype=float)),
                                    np.atleast_1d(np.asarray(h_m, dtype=float)))
    curves = thrust_curves_n(V, h, params)
    it, wt = _bracket(e.throttle_table, np.clip(thr, e.throttle_min, e.throttle_max))
    rows = np.arange(curves.shape[0])
    return (1 - wt) * curves[rows, it] + wt * curves[rows, it + 1]


def thrust_limits_n(V_mps, h_m, params: AircraftParams) -> tuple[np.ndarray, np.ndarray]:
    """(T_min, T_max) (N,) each: thrust at ``throttle_min`` and ``throttle_max``."""
    e = params.engine
    V = np.atleast_1d(np.asarray(V_mps, dtype=float))
    return (thrust_n(np.full(V.shape, e.throttle_min), V_mps, h_m, params),
            thrust_n(np.full(V.shape, e.throttle_max), V_mps, h_m, params))


def throttle_for_thrust(thrust, V_mps, h_m, params: AircraftParams) -> np.ndarray:
    """Throttle (N,) in [throttle_min, throttle_max] whose steady thrust is ``thrust`` (N).

    Exact inverse of :func:`thrust_n` inside the limits (the map increases with throttle);
    demands outside [T_min, T_max] give the throttle limits.
    """
    e = params.engine
    Td, V, h = np.broadcast_arrays(np.atleast_1d(np.asarray(thrust, dtype=float)),
                                   np.atleast_1d(np.asarray(V_mps, dtype=float)),
                                   np.atleast_1d(np.asarray(h_m, dtype=float)))
    curves = thrust_curves_n(V, h, params)
    n = curves.shape[0]
    # Segment index: number of breakpoints whose thrust is <= the demand, minus one.
    k = np.clip(np.sum(curves <= Td[:, None], axis=1) - 1, 0, curves.shape[1] - 2)
    rows = np.arange(n)
    T0, T1 = curves[rows, k], curves[rows, k + 1]
    thr = e.throttle_table[k] + (Td - T0) / (T1 - T0) * (e.throttle_table[k + 1] - e.throttle_table[k])
    return np.clip(thr, e.throttle_min, e.throttle_max)
