"""State-based conflict detection on straight-line motion: the loss-of-separation intervals.

Two aircraft are in loss of separation (LoS) when they are closer than the horizontal standard
R horizontally *and* closer than the vertical standard H vertically, at the same time. With the
relative position r = p_j - p_i and velocity v = v_j - v_i held constant (x north, y east,
h up), each condition holds on one open time interval, found exactly:

* horizontal: |r_xy + v_xy t| < R  <=>  a t^2 + 2 b t + c < 0 with a = |v_xy|^2, b = r_xy . v_xy,
  c = |r_xy|^2 - R^2, so t in ((-b - sqrt(b^2 - a c)) / a, (-b + sqrt(b^2 - a c)) / a) when the
  discriminant is positive (a = 0: always if c < 0, never otherwise);
* vertical: |r_h + v_h t| < H  <=>  t between (-H - r_h) / v_h and (H - r_h) / v_h (v_h = 0:
  always if |r_h| < H, never otherwise).

The loss of separation is the overlap [t_in, t_out] of the two intervals. A *conflict* within a
look-ahead T is a loss of separation that has begun or begins before T and has not ended:
t_in < t_out, t_out > 0 and t_in < T. This is the state-based definition of the open air-traffic
simulators (e.g. BlueSky's ``StateBased`` detection): the separation is tested over the whole
interval, not only at the instant of closest approach, and it is the *entry* into the loss, not
the closest approach, that must fall inside the look-ahead.

The closest approach is horizontal, as in that definition: t_cpa = -b / a (not clipped; a
diverging pair has t_cpa < 0), d_cpa = |r_xy + v_xy t_cpa|.

:func:`loss_intervals` is the numpy reference, :func:`loss_intervals_kernel` its numba twin for
the fleet's (N, N) pairs (``method=``).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = ["LossIntervals", "loss_intervals", "loss_interval_scalar", "loss_intervals_kernel", "conflicts"]


class LossIntervals(NamedTuple):
    """Per pair (any shape): the loss-of-separation interval and the horizontal closest approach."""

    t_in_s: np.ndarray  # start of the loss of separation (-inf: since ever; +inf: none)
    t_out_s: np.ndarray  # its end (+inf: never ends; -inf: none)
    t_cpa_s: np.ndarray  # time of the horizontal closest approach (0 for no relative motion)
    d_cpa_m: np.ndarray  # horizontal distance then


def loss_intervals(r, v, R_m: float, H_m: float, method: str = "numpy") -> LossIntervals:
    """The loss-of-separation interval of straight-line relative motions (module docstring).

    Parameters
    ----------
    r : (..., 3) relative position p_j - p_i, m (x north, y east, h up)
    v : (..., 3) relative velocity, m/s
    R_m : float, the horizontal standard, m (> 0)
    H_m : float, the vertical standard, m (> 0)
    method : {"numpy", "numba"}; "numba" takes (N, N, 3) arrays

    Returns
    -------
    LossIntervals of arrays of shape (...); where the two intervals do not overlap, t_in = +inf and
    t_out = -inf.
    """
    if method == "numba":
        r = np.ascontiguousarray(r, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        if r.ndim != 3:
            raise ValueError(f"loss_intervals method='numba': expected (N, N, 3) arrays, got {r.shape}")
        return LossIntervals(*loss_intervals_kernel(r, v, float(R_m), float(H_m)))
    if method != "numpy":
        raise ValueError(f"loss_intervals method = {method!r}; expected 'numpy' or 'numba'")
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    a = v[..., 0] ** 2 + v[..., 1] ** 2
    b = r[..., 0] * v[..., 0] + r[..., 1] * v[..., 1]
    c = r[..., 0] ** 2 + r[..., 1] ** 2 - R_m * R_m
    moving = a > 0.0
    a_s = np.where(moving, a, 1.0)
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    h_in = np.where(moving, np.where(disc > 0.0, (-b - root) / a_s, np.inf),
                    np.where(c < 0.0, -np.inf, np.inf))
    h_out = np.where(moving, np.where(disc > 0.0, (-b + root) / a_s, -np.inf),
                     np.where(c < 0.0, np.inf, -np.inf))
    vz, rz = v[..., 2], r[..., 2]
    climbing = vz != 0.0
    vz_s = np.where(climbing, vz, 1.0)
    t1, t2 = (-H_m - rz) / vz_s, (H_m - rz) / vz_s
    inside = np.abs(rz) < H_m
    v_in = np.where(climbing, np.minimum(t1, t2), np.where(inside, -np.inf, np.inf))
    v_out = np.where(climbing, np.maximum(t1, t2), np.where(inside, np.inf, -np.inf))
    t_in, t_out = np.maximum(h_in, v_in), np.minimum(h_out, v_out)
    none = ~(t_in < t_out)
    t_cpa = np.where(moving, -b / a_s, 0.0)
    d_cpa = np.hypot(r[..., 0] + v[..., 0] * t_cpa, r[..., 1] + v[..., 1] * t_cpa)
    return LossIntervals(np.where(none, np.inf, t_in), np.where(none, -np.inf, t_out), t_cpa, d_cpa)


@numba.njit(cache=True)
def loss_interval_scalar(rx, ry, rz, vx, vy, vz, R, H):
    """One pair of :func:`loss_intervals` (scalars, compiled): (t_in, t_out, t_cpa, d_cpa)."""
    a = vx * vx + vy * vy
    b = rx * vx + ry * vy
    c = rx * rx + ry * ry - R * R
    if a > 0.0:
        disc = b * b - a * c
        if disc > 0.0:
            root = math.sqrt(disc)
            h_in, h_out = (-b - root) / a, (-b + root) / a
        else:
            h_in, h_out = np.inf, -np.inf
        tc = -b / a
    else:
        h_in, h_out = (-np.inf, np.inf) if c < 0.0 else (np.inf, -np.inf)
        tc = 0.0
    if vz != 0.0:
        t1, t2 = (-H - rz) / vz, (H - rz) / vz
        v_in, v_out = min(t1, t2), max(t1, t2)
    elif abs(rz) < H:
        v_in, v_out = -np.inf, np.inf
    else:
        v_in, v_out = np.inf, -np.inf
    lo, hi = max(h_in, v_in), min(h_out, v_out)
    if not lo < hi:
        lo, hi = np.inf, -np.inf
    return lo, hi, tc, math.hypot(rx + vx * tc, ry + vy * tc)


@numba.njit(cache=True)
def loss_intervals_kernel(r, v, R, H):
    """numba twin of :func:`loss_intervals` for (N, N, 3) arrays: (t_in, t_out, t_cpa, d_cpa) (N, N)."""
    n, m = r.shape[0], r.shape[1]
    t_in = np.empty((n, m))
    t_out = np.empty((n, m))
    t_cpa = np.empty((n, m))
    d_cpa = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            t_in[i, j], t_out[i, j], t_cpa[i, j], d_cpa[i, j] = loss_interval_scalar(
                r[i, j, 0], r[i, j, 1], r[i, j, 2], v[i, j, 0], v[i, j, 1], v[i, j, 2], R, H)
    return t_in, t_out, t_cpa, d_cpa


def conflicts(intervals: LossIntervals, lookahead_s: float) -> np.ndarray:
    """Bool array: a loss of separation that has begun or begins within the look-ahead and has not
    ended (t_in < t_out, t_out > 0, t_in < lookahead)."""
    t_in, t_out = intervals.t_in_s, intervals.t_out_s
    return (t_in < t_out) & (t_out > 0.0) & (t_in < lookahead_s)
