"""numba twins of :mod:`aircraft.engine`: the thrust map, its limits and its inverse.

Each ``name_kernel`` repeats the arithmetic of the numpy function ``name`` of
:mod:`aircraft.engine` in the same order, on the packed parameters of
:func:`aircraft.packed_params.pack_params` (the engine map and its grids live there), so
the two agree to rounding (the thrust map is bit-identical; tested in
``tests/test_engine_kernel.py``). Outputs are preallocated and written in place.
"""
from __future__ import annotations

import numba

from aircraft.packed_params import (
    I_N_ALT,
    I_N_SPD,
    I_N_THR,
    I_OFF_ALT,
    I_OFF_SPD,
    I_OFF_THR,
    I_OFF_THRUST,
    I_THR_MAX,
    I_THR_MIN,
)
from simbase.angles import clip_scalar


@numba.njit(cache=True)
def _bracket(pk, off, n, x):
    """engine._bracket: lower index and weight of x in the grid, clamped at the edges."""
    xc = clip_scalar(x, pk[off], pk[off + n - 1])
    i = 0  # searchsorted(grid, xc, 'right') - 1, clipped to [0, n - 2]
    for j in range(1, n - 1):
        if pk[off + j] <= xc:
            i = j
    w = (xc - pk[off + i]) / (pk[off + i + 1] - pk[off + i])
    return i, w


@numba.njit(cache=True)
def _curve_base(V, h, pk):
    """engine.thrust_curves_n's bracketing: the four (altitude, speed) rows and weights."""
    n_thr = int(pk[I_N_THR])
    n_spd = int(pk[I_N_SPD])
    off_t = int(pk[I_OFF_THRUST])
    ih, wh = _bracket(pk, int(pk[I_OFF_ALT]), int(pk[I_N_ALT]), h)
    iv, wv = _bracket(pk, int(pk[I_OFF_SPD]), n_spd, V)
    b00 = off_t + (ih * n_spd + iv) * n_thr
    b01 = off_t + (ih * n_spd + iv + 1) * n_thr
    b10 = off_t + ((ih + 1) * n_spd + iv) * n_thr
    b11 = off_t + ((ih + 1) * n_spd + iv + 1) * n_thr
    return b00, b01, b10, b11, wh, wv


@numba.njit(cache=True)
def _curve(pk, b00, b01, b10, b11, wh, wv, k):
    """Thrust at throttle breakpoint k of the (V, h) curve (engine.thrust_curves_n)."""
    return ((1 - wh) * ((1 - wv) * pk[b00 + k] + wv * pk[b01 + k])
            + wh * ((1 - wv) * pk[b10 + k] + wv * pk[b11 + k]))


@numba.njit(cache=True)
def thrust_one(throttle, V, h, pk):
    """engine.thrust_n for one aircraft: steady thrust (N) at throttle, V (m/s), h (m)."""
    b00, b01, b10, b11, wh, wv = _curve_base(V, h, pk)
    thr = clip_scalar(throttle, pk[I_THR_MIN], pk[I_THR_MAX])
    it, wt = _bracket(pk, int(pk[I_OFF_THR]), int(pk[I_N_THR]), thr)
    c0 = _curve(pk, b00, b01, b10, b11, wh, wv, it)
    c1 = _curve(pk, b00, b01, b10, b11, wh, wv, it + 1)
    return (1 - wt) * c0 + wt * c1


@numba.njit(cache=True)
def throttle_one(thrust, V, h, pk):
    """engine.throttle_for_thrust for one aircraft: throttle whose steady thrust is ``thrust``."""
    n_thr = int(pk[I_N_THR])
    off_g = int(pk[I_OFF_THR])
    b00, b01, b10, b11, wh, wv = _curve_base(V, h, pk)
    # Segment: number of breakpoints whose thrust is <= the demand, minus one (clipped).
    cnt = 0
    for k in range(n_thr):
        if _curve(pk, b00, b01, b10, b11, wh, wv, k) <= thrust:
            cnt += 1
    k = clip_scalar(cnt - 1, 0, n_thr - 2)
    T0 = _curve(pk, b00, b01, b10, b11, wh, wv, k)
    T1 = _curve(pk, b00, b01, b10, b11, wh, wv, k + 1)
    g0 = pk[off_g + k]
    g1 = pk[off_g + k + 1]
    thr = g0 + (thrust - T0) / (T1 - T0) * (g1 - g0)
    return clip_scalar(thr, pk[I_THR_MIN], pk[I_THR_MAX])


@numba.njit(cache=True)
def thrust_n_kernel(throttle, V_mps, h_m, pk, out):
    """Steady thrust (N,) N into ``out``: twin of :func:`aircraft.engine.thrust_n`."""
    for i in range(out.shape[0]):
        out[i] = thrust_one(throttle[i], V_mps[i], h_m[i], pk)


@numba.njit(cache=True)
def thrust_limits_n_kernel(V_mps, h_m, pk, thrust_min_out, thrust_max_out):
    """(T_min, T_max) (N,) each into the outputs: twin of :func:`aircraft.engine.thrust_limits_n`."""
    for i in range(V_mps.shape[0]):
        thrust_min_out[i] = thrust_one(pk[I_THR_MIN], V_mps[i], h_m[i], pk)
        thrust_max_out[i] = thrust_one(pk[I_THR_MAX], V_mps[i], h_m[i], pk)


@numba.njit(cache=True)
def throttle_for_thrust_kernel(thrust_n, V_mps, h_m, pk, out):
    """Throttle (N,) into ``out`` whose steady thrust is ``thrust_n``: twin of
    :func:`aircraft.engine.throttle_for_thrust` (demands outside [T_min, T_max] give the
    throttle limits; the aero scale packed in ``pk`` does not matter)."""
    for i in range(out.shape[0]):
        out[i] = throttle_one(thrust_n[i], V_mps[i], h_m[i], pk)


__all__ = ["thrust_n_kernel", "thrust_limits_n_kernel", "throttle_for_thrust_kernel", "thrust_one",
           "throttle_one"]
