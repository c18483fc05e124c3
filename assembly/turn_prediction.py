"""Conflict detection on constant-turn predictions: an aircraft in a turn is predicted on its arc.

The state-based detector (:mod:`assembly.conflict_detection`) predicts every aircraft on a straight
line, the tangent of its path. An aircraft banked at φ in a coordinated turn turns at

    ω = g tan(φ) / V                                   (rad/s, positive to starboard)

and, holding its speed V, flight-path angle γ and bank over the look-ahead, flies the arc

    x(t) = x0 + (V cos γ / ω) (sin(ψ0 + ω t) - sin ψ0)      (north)
    y(t) = y0 + (V cos γ / ω) (cos ψ0 - cos(ψ0 + ω t))      (east)
    h(t) = h0 + V sin γ t                                     (up)

(the straight line where |ω| V is below :data:`STRAIGHT_TURN_RATE_RPS` V). This module samples
every aircraft's arc at ``step_s`` over the look-ahead, from its own state for itself and from the
state packet it holds (``Xh[i, j]``: position, speed, heading, bank, pitch and angle of attack) for
every other, and finds the loss-of-separation interval of each pair on the straight segments between
the samples, each in closed form (:func:`assembly.conflict_detection.loss_interval_scalar`): the
entry is the first segment's entry, the exit the last segment's exit of the first run of segments in
loss of separation. The segments differ from the arcs by at most V² ω² step² / (8 V) = a step² / 8
per aircraft (a = V ω, the centripetal acceleration): 2.1 cm at the 40° bank limit and 150 m/s with
step 0.25 s (the same bound as the separation measurement, docs/model.md §12).

:func:`arc_loss_intervals` is the numpy reference, :func:`arc_loss_intervals_kernel` its numba twin;
``[avoidance] detector = "arcs"`` selects this prediction in the tactical layer (docs/model.md §12).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from aircraft import S
from assembly.conflict_detection import LossIntervals, loss_interval_scalar

__all__ = ["G_MPS2", "STRAIGHT_TURN_RATE_RPS", "turn_rates", "arc_positions", "arc_loss_intervals",
           "arc_loss_intervals_kernel"]

G_MPS2 = 9.80665  # standard gravity
STRAIGHT_TURN_RATE_RPS = 1e-6  # below this turn rate the arc is flown as its straight line
_IX, _IY, _IH, _IV = int(S.x), int(S.y), int(S.h), int(S.V)
_IPHI, _ITHETA, _IALPHA, _IPSI = int(S.phi), int(S.theta), int(S.alpha), int(S.psi)


def turn_rates(X: np.ndarray) -> np.ndarray:
    """(...) rad/s, the coordinated-turn rate g tan(φ) / V of states (..., 12)."""
    return G_MPS2 * np.tan(X[..., _IPHI]) / np.maximum(X[..., _IV], 1.0)


def arc_positions(X: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """(..., K, 3) positions [north, east, up] at the times ``t_s`` (K,) of states (..., 12), each on
    its constant-turn arc (module docstring)."""
    t = np.asarray(t_s, dtype=float)
    V = X[..., _IV][..., None]
    gam = (X[..., _ITHETA] - X[..., _IALPHA])[..., None]
    psi = X[..., _IPSI][..., None]
    w = turn_rates(X)[..., None]
    Vh = V * np.cos(gam)
    straight = np.abs(w) < STRAIGHT_TURN_RATE_RPS
    ws = np.where(straight, 1.0, w)
    x = np.where(straight, Vh * np.cos(psi) * t, Vh / ws * (np.sin(psi + ws * t) - np.sin(psi)))
    y = np.where(straight, Vh * np.sin(psi) * t, Vh / ws * (np.cos(psi) - np.cos(psi + ws * t)))
    h = V * np.sin(gam) * t
    return np.stack([x + X[..., _IX][..., None], y + X[..., _IY][..., None], h + X[..., _IH][..., None]],
                    axis=-1)


def arc_loss_intervals(X: np.ndarray, Xh: np.ndarray, R_m: float, H_m: float, lookahead_s: float,
                       step_s: float, method: str = "numpy") -> LossIntervals:
    """Each aircraft's loss-of-separation interval with every other, on the arcs (module docstring).

    Parameters
    ----------
    X : (N, 12) own states
    Xh : (N, N, 12) the state packets each holds (row i: what i knows of every j)
    R_m, H_m : float, m, the horizontal and vertical standards
    lookahead_s : float, s, the prediction's horizon (> 0)
    step_s : float, s, the sampling of the arcs (> 0); the horizon is a whole number of steps
        (rounded up)
    method : {"numpy", "numba"}

    Returns
    -------
    LossIntervals (N, N): t_in, t_out of the first loss of separation inside the horizon (+inf /
    -inf: none; t_in = 0 for a pair already in it, t_out = +inf for one still in it at the horizon),
    t_cpa and d_cpa of the horizontal closest approach over the sampled horizon; the diagonal none.
    """
    if not (lookahead_s > 0.0 and step_s > 0.0):
        raise ValueError(f"lookahead_s = {lookahead_s!r}, step_s = {step_s!r}; expected both > 0 s")
    k = int(math.ceil(lookahead_s / step_s - 1e-9))
    t = np.arange(k + 1) * step_s
    if method == "numba":
        return LossIntervals(*arc_loss_intervals_kernel(np.ascontiguousarray(X, dtype=float),
                                                        np.ascontiguousarray(Xh, dtype=float),
                                                        float(R_m), float(H_m), t))
    if method != "numpy":
        raise ValueError(f"arc_loss_intervals method = {method!r}; expected 'numpy' or 'numba'")
    n = X.shape[0]
    own = arc_positions(X, t)  # (N, K+1, 3)
    other = arc_positions(Xh, t)  # (N, N, K+1, 3)
    r = other - own[:, None, :, :]
    out = [np.full((n, n), np.inf), np.full((n, n), -np.inf), np.zeros((n, n)), np.full((n, n), np.inf)]
    for i in range(n):
        for j in range(n):
            if i != j:
                for q, val in enumerate(_pair(r[i, j], t, R_m, H_m)):
                    out[q][i, j] = val
    return LossIntervals(*out)


def _pair(r: np.ndarray, t: np.ndarray, R: float, H: float) -> tuple:
    """(t_in, t_out, t_cpa, d_cpa) of one pair's sampled relative positions r (K+1, 3) at t (K+1,)."""
    t_in, t_out, best_t, best_d = math.inf, -math.inf, 0.0, math.inf
    going_on = False  # the loss of separation goes on at the end of the previous segment
    dt = t[1] - t[0]
    for k in range(t.size - 1):
        v = (r[k + 1] - r[k]) / dt
        lo, hi, tc, _ = loss_interval_scalar(r[k, 0], r[k, 1], r[k, 2], v[0], v[1], v[2], R, H)
        tc = min(max(tc, 0.0), dt)
        d = math.hypot(r[k, 0] + v[0] * tc, r[k, 1] + v[1] * tc)
        if d < best_d:
            best_t, best_d = t[k] + tc, d
        lo, hi = max(lo, 0.0), min(hi, dt)
        if lo < hi and (t_in == math.inf or going_on):  # the first loss of separation, or its sequel
            if t_in == math.inf:
                t_in = t[k] + lo
            t_out = t[k] + hi
            going_on = hi >= dt
        else:
            going_on = False
    if t_in < math.inf and t_out >= t[-1]:
        t_out = math.inf
    return t_in, t_out, best_t, best_d


@numba.njit(cache=True)
def _arc_point(x, y, h, V, gam, psi, w, t):
    Vh = V * math.cos(gam)
    if abs(w) < STRAIGHT_TURN_RATE_RPS:
        return x + Vh * math.cos(psi) * t, y + Vh * math.sin(psi) * t, h + V * math.sin(gam) * t
    return (x + Vh / w * (math.sin(psi + w * t) - math.sin(psi)),
            y + Vh / w * (math.cos(psi) - math.cos(psi + w * t)), h + V * math.sin(gam) * t)


@numba.njit(cache=True)
def arc_loss_intervals_kernel(X, Xh, R, H, t):
    """numba twin of :func:`arc_loss_intervals` on the sample times ``t`` (K+1,): (t_in, t_out, t_cpa,
    d_cpa), each (N, N)."""
    n = X.shape[0]
    m = t.shape[0]
    t_in = np.full((n, n), np.inf)
    t_out = np.full((n, n), -np.inf)
    t_cpa = np.zeros((n, n))
    d_cpa = np.full((n, n), np.inf)
    own = np.empty((m, 3))
    oth = np.empty((m, 3))
    dt = t[1] - t[0]
    for i in range(n):
        w = G_MPS2 * math.tan(X[i, _IPHI]) / max(X[i, _IV], 1.0)
        for k in range(m):
            own[k, 0], own[k, 1], own[k, 2] = _arc_point(X[i, _IX], X[i, _IY], X[i, _IH], X[i, _IV],
                                                         X[i, _ITHETA] - X[i, _IALPHA], X[i, _IPSI], w, t[k])
        for j in range(n):
            if i == j:
                continue
            b = Xh[i, j]
            wj = G_MPS2 * math.tan(b[_IPHI]) / max(b[_IV], 1.0)
            for k in range(m):
                oth[k, 0], oth[k, 1], oth[k, 2] = _arc_point(b[_IX], b[_IY], b[_IH], b[_IV],
                                                             b[_ITHETA] - b[_IALPHA], b[_IPSI], wj, t[k])
            a_in, a_out, best_t, best_d = np.inf, -np.inf, 0.0, np.inf
            going_on = False
            for k in range(m - 1):
                rx, ry, rz = oth[k, 0] - own[k, 0], oth[k, 1] - own[k, 1], oth[k, 2] - own[k, 2]
                vx = (oth[k + 1, 0] - own[k + 1, 0] - rx) / dt
                vy = (oth[k + 1, 1] - own[k + 1, 1] - ry) / dt
                vz = (oth[k + 1, 2] - own[k + 1, 2] - rz) / dt
                lo, hi, tc, _ = loss_interval_scalar(rx, ry, rz, vx, vy, vz, R, H)
                tc = min(max(tc, 0.0), dt)
                d = math.hypot(rx + vx * tc, ry + vy * tc)
                if d < best_d:
                    best_t, best_d = t[k] + tc, d
                lo, hi = max(lo, 0.0), min(hi, dt)
                if lo < hi and (a_in == np.inf or going_on):
                    if a_in == np.inf:
                        a_in = t[k] + lo
                    a_out = t[k] + hi
                    going_on = hi >= dt
                else:
                    going_on = False
            if a_in < np.inf and a_out >= t[m - 1]:
                a_out = np.inf
            t_in[i, j], t_out[i, j], t_cpa[i, j], d_cpa[i, j] = a_in, a_out, best_t, best_d
    return t_in, t_out, t_cpa, d_cpa
