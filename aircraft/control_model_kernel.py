"""numba twin of the engine-map inverse the speed controller uses (throttle for a thrust).

:func:`aircraft.engine.throttle_for_thrust` is the numpy reference; :func:`throttle_for_thrust_kernel`
repeats its arithmetic in the same order on the packed parameter array of
:func:`aircraft.analytic_kernel.pack_params` (the engine map and its grids live there), so
the two agree to rounding (tested to 1e-12 in ``tests/test_control_model_kernel.py``). The model
terms themselves (``rate_model``, ``speed_terms``, ``thrust_limits_n``) come from
:func:`aircraft.analytic_kernel.model_terms_kernel`.
"""
from __future__ import annotations

import numba
import numpy as np

from aircraft.analytic_kernel import (I_N_ALT, I_N_SPD, I_N_THR, I_OFF_ALT, I_OFF_SPD, I_OFF_THR,
                                      I_OFF_THRUST, I_THR_MAX, I_THR_MIN)
from aircraft.analytic_kernel import _bracket  # engine._bracket on the packed grids (same arithmetic)


@numba.njit(cache=True)
def throttle_for_thrust_kernel(thrust_n, V_mps, h_m, pk, out):
    """Throttle (N,) into ``out`` whose steady thrust is ``thrust_n``: twin of
    :func:`aircraft.engine.throttle_for_thrust`.

    Parameters
    ----------
    thrust_n, V_mps, h_m : ndarray (N,)
        Thrust demand (N), true airspeed (m/s), altitude (m).
    pk : ndarray
        :func:`aircraft.analytic_kernel.pack_params` output (the aero scale does not matter).
    out : ndarray (N,)
        Throttle in [throttle_min, throttle_max]; demands outside [T_min, T_max] give the limits.
    """
    n_thr = int(pk[I_N_THR])
    n_spd = int(pk[I_N_SPD])
    off_t = int(pk[I_OFF_THRUST])
    off_g = int(pk[I_OFF_THR])
    for i in range(out.shape[0]):
        ih, wh = _bracket(pk, int(pk[I_OFF_ALT]), int(pk[I_N_ALT]), h_m[i])
        iv, wv = _bracket(pk, int(pk[I_OFF_SPD]), n_spd, V_mps[i])
        b00 = off_t + (ih * n_spd + iv) * n_thr
        b01 = off_t + (ih * n_spd + iv + 1) * n_thr
        b10 = off_t + ((ih + 1) * n_spd + iv) * n_thr
        b11 = off_t + ((ih + 1) * n_spd + iv + 1) * n_thr
        Td = thrust_n[i]
        # Segment: number of breakpoints whose thrust is <= the demand, minus one (clipped).
        cnt = 0
        for k in range(n_thr):
            c = ((1 - wh) * ((1 - wv) * pk[b00 + k] + wv * pk[b01 + k])
                 + wh * ((1 - wv) * pk[b10 + k] + wv * pk[b11 + k]))
            if c <= Td:
                cnt += 1
        k = min(max(cnt - 1, 0), n_thr - 2)
        T0 = ((1 - wh) * ((1 - wv) * pk[b00 + k] + wv * pk[b01 + k])
              + wh * ((1 - wv) * pk[b10 + k] + wv * pk[b11 + k]))
        T1 = ((1 - wh) * ((1 - wv) * pk[b00 + k + 1] + wv * pk[b01 + k + 1])
              + wh * ((1 - wv) * pk[b10 + k + 1] + wv * pk[b11 + k + 1]))
        g0 = pk[off_g + k]
        g1 = pk[off_g + k + 1]
        thr = g0 + (Td - T0) / (T1 - T0) * (g1 - g0)
        out[i] = min(max(thr, pk[I_THR_MIN]), pk[I_THR_MAX])


def throttle_for_thrust_packed(thrust_n, V_mps, h_m, pk) -> np.ndarray:
    """Allocating wrapper of :func:`throttle_for_thrust_kernel` (broadcasts like the reference)."""
    Td, V, h = np.broadcast_arrays(np.atleast_1d(np.asarray(thrust_n, dtype=float)),
                                   np.atleast_1d(np.asarray(V_mps, dtype=float)),
                                   np.atleast_1d(np.asarray(h_m, dtype=float)))
    out = np.empty(Td.shape[0])
    throttle_for_thrust_kernel(np.ascontiguousarray(Td), np.ascontiguousarray(V),
                               np.ascontiguousarray(h), pk, out)
    return out


__all__ = ["throttle_for_thrust_kernel", "throttle_for_thrust_packed"]
