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

**On the plan** (``detector = "intent"``, :func:`plan_loss_intervals`). An aircraft that states
its intent (:mod:`assembly.onboard.intent`: its path segment and planned altitude, carried in
its messages) is predicted on it, from the position and speed its state packet reports:

* on a turn of centre c, radius R and direction k (+1 starboard): the tangent heading at its
  position, ψ_t = bearing(c) - k 90°, turning at ω = k V cos γ / R until the heading reaches the
  segment's exit heading (that of the tangent at its end point), then straight on;
* on a straight segment: along the segment's direction;
* vertically: towards its planned altitude at V sin(planned climb), then level at it.

A stated segment the aircraft is not on (farther than ``track_tolerance_m`` off the circle
or the line, or a heading more than ``heading_tolerance_rad`` off its tangent: it has left its
path, e.g. in a lateral resolution) is not used; such an aircraft, and one that states no
intent, is predicted on its bank's arc, as above. An aircraft just past its segment's end
(its exit heading less than ``heading_tolerance_rad`` behind) flies straight on.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from aircraft import S
from assembly.conflict_detection import LossIntervals, loss_interval_scalar
from assembly.onboard.intent import INTENT
from simbase.angles import wrap_pi, wrap_pi_scalar

__all__ = ["G_MPS2", "STRAIGHT_TURN_RATE_RPS", "turn_rates", "arc_positions", "arc_sample_times",
           "arc_loss_intervals", "arc_loss_intervals_kernel", "plan_positions", "plan_loss_intervals",
           "plan_loss_intervals_kernel"]

G_MPS2 = 9.80665  # standard gravity
STRAIGHT_TURN_RATE_RPS = 1e-6  # below this turn rate the arc is flown as its straight line
_IX, _IY, _IH, _IV = int(S.x), int(S.y), int(S.h), int(S.V)
_IPHI, _ITHETA, _IALPHA, _IPSI = int(S.phi), int(S.theta), int(S.alpha), int(S.psi)
_KIND, _CEN, _RAD, _END = (INTENT.segment_kind, INTENT.segment_centre_m, INTENT.segment_radius_m,
                           INTENT.segment_end_m)
_HPLAN, _CLIMB = INTENT.planned_altitude_m, INTENT.planned_climb_rad
_INTENT_SIZE = INTENT.size
_HALF_PI, _TWO_PI = 0.5 * math.pi, 2.0 * math.pi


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


def arc_sample_times(lookahead_s: float, step_s: float) -> np.ndarray:
    """(K + 1,) s: the sample times 0, step, ..., K step of the arcs, the horizon rounded up to a whole
    number of steps (both > 0, else ValueError)."""
    if not (lookahead_s > 0.0 and step_s > 0.0):
        raise ValueError(f"lookahead_s = {lookahead_s!r}, step_s = {step_s!r}; expected both > 0 s")
    k = int(math.ceil(lookahead_s / step_s - 1e-9))
    return np.arange(k + 1) * step_s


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
    t = arc_sample_times(lookahead_s, step_s)
    if method == "numba":
        return LossIntervals(*arc_loss_intervals_kernel(np.ascontiguousarray(X, dtype=float),
                                                        np.ascontiguousarray(Xh, dtype=float),
                                                        float(R_m), float(H_m), t))
    if method != "numpy":
        raise ValueError(f"arc_loss_intervals method = {method!r}; expected 'numpy' or 'numba'")
    return _sampled_intervals(arc_positions(X, t), arc_positions(Xh, t), t, R_m, H_m)


def _sampled_intervals(own: np.ndarray, other: np.ndarray, t: np.ndarray, R: float,
                       H: float) -> LossIntervals:
    """LossIntervals (N, N) of the sampled own positions (N, K+1, 3) against the others' (N, N, K+1, 3)."""
    n = own.shape[0]
    r = other - own[:, None, :, :]
    out = [np.full((n, n), np.inf), np.full((n, n), -np.inf), np.zeros((n, n)), np.full((n, n), np.inf)]
    for i in range(n):
        for j in range(n):
            if i != j:
                for q, val in enumerate(_pair(r[i, j], t, R, H)):
                    out[q][i, j] = val
    return LossIntervals(*out)


def _plan_track(b: np.ndarray, q: np.ndarray, t: np.ndarray, heading_tol: float, track_tol: float):
    """One aircraft's predicted positions (K+1, 3) at t on its intent ``q`` from its state ``b``
    (module docstring), or None where the intent is not used (the caller predicts its arc)."""
    kind = q[_KIND]
    if not np.isfinite(kind):
        return None
    x, y, h, V, psi = b[_IX], b[_IY], b[_IH], b[_IV], b[_IPSI]
    gam = b[_ITHETA] - b[_IALPHA]
    Vh = V * math.cos(gam)
    out = np.empty((t.size, 3))
    if kind == 0.0:
        sx, sy, ex, ey = q[_CEN], q[_CEN + 1], q[_END], q[_END + 1]
        L = math.hypot(ex - sx, ey - sy)
        if not L > 0.0:
            return None
        ux, uy = (ex - sx) / L, (ey - sy) / L
        if (abs((y - sy) * ux - (x - sx) * uy) > track_tol
                or abs(wrap_pi(psi - math.atan2(uy, ux))) > heading_tol):
            return None
        out[:, 0], out[:, 1] = x + Vh * ux * t, y + Vh * uy * t
    else:
        cx, cy, R, ex, ey = q[_CEN], q[_CEN + 1], q[_RAD], q[_END], q[_END + 1]
        psi_t = math.atan2(cy - y, cx - x) - kind * _HALF_PI
        if abs(math.hypot(x - cx, y - cy) - R) > track_tol or abs(wrap_pi(psi - psi_t)) > heading_tol:
            return None
        w = kind * Vh / R
        psi_e = math.atan2(cy - ey, cx - ex) - kind * _HALF_PI
        d = (kind * (psi_e - psi_t)) % _TWO_PI
        if d > _TWO_PI - heading_tol:  # just past the end
            d = 0.0
        t_end = d / abs(w)
        on = t <= t_end
        te = np.minimum(t, t_end)
        xa = x + Vh / w * (np.sin(psi_t + w * te) - math.sin(psi_t))
        ya = y + Vh / w * (math.cos(psi_t) - np.cos(psi_t + w * te))
        after = np.where(on, 0.0, t - t_end)
        out[:, 0] = xa + Vh * math.cos(psi_e) * after
        out[:, 1] = ya + Vh * math.sin(psi_e) * after
    hp, cl = q[_HPLAN], q[_CLIMB]
    if np.isfinite(hp) and np.isfinite(cl):
        vs = V * math.sin(cl) * t
        out[:, 2] = h + np.clip(hp - h, -vs, vs)
    else:
        out[:, 2] = h + V * math.sin(gam) * t
    return out


def plan_positions(X: np.ndarray, intent: np.ndarray, t_s: np.ndarray, heading_tolerance_rad: float,
                   track_tolerance_m: float) -> np.ndarray:
    """Predicted positions on the stated intent, or on the bank's arc (module docstring).

    Parameters
    ----------
    X : (..., 12) states
    intent : (..., INTENT.size) each one's intent (NaN kind: none)
    t_s : (K+1,) s, the prediction times
    heading_tolerance_rad : float, rad
    track_tolerance_m : float, m

    Returns
    -------
    (..., K+1, 3) positions [north, east, up], m
    """
    X = np.asarray(X, dtype=float)
    flat_X = X.reshape(-1, X.shape[-1])
    flat_I = np.asarray(intent, dtype=float).reshape(-1, INTENT.size)
    t = np.asarray(t_s, dtype=float)
    out = arc_positions(flat_X, t)
    for k in range(flat_X.shape[0]):
        track = _plan_track(flat_X[k], flat_I[k], t, heading_tolerance_rad, track_tolerance_m)
        if track is not None:
            out[k] = track
    return out.reshape(X.shape[:-1] + (t.size, 3))


def plan_loss_intervals(X: np.ndarray, Xh: np.ndarray, intent: np.ndarray, R_m: float, H_m: float,
                        lookahead_s: float, step_s: float, heading_tolerance_rad: float,
                        track_tolerance_m: float, method: str = "numpy") -> LossIntervals:
    """:func:`arc_loss_intervals` with every aircraft predicted on its stated intent where it is used.

    Parameters
    ----------
    X : (N, 12) own states
    Xh : (N, N, 12) the state packets each holds
    intent : (N, N, INTENT.size), row i: what aircraft i knows of every intent (the diagonal its own)
    R_m, H_m : float, m, the horizontal and vertical standards
    lookahead_s : float, s, the horizon (> 0)
    step_s : float, s, the sampling (> 0)
    heading_tolerance_rad : float, rad, the largest heading error an intent is used with
    track_tolerance_m : float, m, the largest distance off the stated segment an intent is used at
    method : {"numpy", "numba"}

    Returns
    -------
    LossIntervals (N, N), as :func:`arc_loss_intervals`
    """
    t = arc_sample_times(lookahead_s, step_s)
    if method == "numba":
        return LossIntervals(*plan_loss_intervals_kernel(
            np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(Xh, dtype=float),
            np.ascontiguousarray(intent, dtype=float), float(R_m), float(H_m), t,
            float(heading_tolerance_rad), float(track_tolerance_m)))
    if method != "numpy":
        raise ValueError(f"plan_loss_intervals method = {method!r}; expected 'numpy' or 'numba'")
    d = np.arange(X.shape[0])
    own = plan_positions(X, intent[d, d], t, heading_tolerance_rad, track_tolerance_m)
    other = plan_positions(Xh, intent, t, heading_tolerance_rad, track_tolerance_m)
    return _sampled_intervals(own, other, t, R_m, H_m)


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
def _arc_track(b, t, out):
    """The bank's arc of one state b (12,) at the times t into out (K+1, 3)."""
    w = G_MPS2 * math.tan(b[_IPHI]) / max(b[_IV], 1.0)
    for k in range(t.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = _arc_point(b[_IX], b[_IY], b[_IH], b[_IV], b[_ITHETA] - b[_IALPHA],
                                                     b[_IPSI], w, t[k])


@numba.njit(cache=True)
def _plan_track_kernel(b, q, t, heading_tol, track_tol, out):
    """numba twin of :func:`_plan_track` into out (K+1, 3); the bank's arc where the intent is not used."""
    kind = q[_KIND]
    if not np.isfinite(kind):
        _arc_track(b, t, out)
        return
    x, y, h, V, psi = b[_IX], b[_IY], b[_IH], b[_IV], b[_IPSI]
    gam = b[_ITHETA] - b[_IALPHA]
    Vh = V * math.cos(gam)
    m = t.shape[0]
    if kind == 0.0:
        sx, sy, ex, ey = q[_CEN], q[_CEN + 1], q[_END], q[_END + 1]
        L = math.hypot(ex - sx, ey - sy)
        if not L > 0.0:
            _arc_track(b, t, out)
            return
        ux, uy = (ex - sx) / L, (ey - sy) / L
        if (abs((y - sy) * ux - (x - sx) * uy) > track_tol
                or abs(wrap_pi_scalar(psi - math.atan2(uy, ux))) > heading_tol):
            _arc_track(b, t, out)
            return
        for k in range(m):
            out[k, 0], out[k, 1] = x + Vh * ux * t[k], y + Vh * uy * t[k]
    else:
        cx, cy, R, ex, ey = q[_CEN], q[_CEN + 1], q[_RAD], q[_END], q[_END + 1]
        psi_t = math.atan2(cy - y, cx - x) - kind * _HALF_PI
        if abs(math.hypot(x - cx, y - cy) - R) > track_tol or abs(wrap_pi_scalar(psi - psi_t)) > heading_tol:
            _arc_track(b, t, out)
            return
        w = kind * Vh / R
        psi_e = math.atan2(cy - ey, cx - ex) - kind * _HALF_PI
        d = (kind * (psi_e - psi_t)) % _TWO_PI
        if d > _TWO_PI - heading_tol:  # just past the end
            d = 0.0
        t_end = d / abs(w)
        for k in range(m):
            te = min(t[k], t_end)
            after = 0.0 if t[k] <= t_end else t[k] - t_end
            xa = x + Vh / w * (math.sin(psi_t + w * te) - math.sin(psi_t))
            ya = y + Vh / w * (math.cos(psi_t) - math.cos(psi_t + w * te))
            out[k, 0] = xa + Vh * math.cos(psi_e) * after
            out[k, 1] = ya + Vh * math.sin(psi_e) * after
    hp, cl = q[_HPLAN], q[_CLIMB]
    if np.isfinite(hp) and np.isfinite(cl):
        for k in range(m):
            vs = V * math.sin(cl) * t[k]
            out[k, 2] = h + min(max(hp - h, -vs), vs)
    else:
        for k in range(m):
            out[k, 2] = h + V * math.sin(gam) * t[k]


@numba.njit(cache=True)
def _pair_kernel(own, oth, t, R, H):
    """numba twin of :func:`_pair` on the two aircraft's sampled positions (K+1, 3):
    (t_in, t_out, t_cpa, d_cpa)."""
    m = t.shape[0]
    dt = t[1] - t[0]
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
    return a_in, a_out, best_t, best_d


@numba.njit(cache=True)
def plan_loss_intervals_kernel(X, Xh, intent, R, H, t, heading_tol, track_tol):
    """numba twin of :func:`plan_loss_intervals` on the sample times ``t`` (K+1,): (t_in, t_out, t_cpa,
    d_cpa), each (N, N)."""
    n = X.shape[0]
    m = t.shape[0]
    t_in = np.full((n, n), np.inf)
    t_out = np.full((n, n), -np.inf)
    t_cpa = np.zeros((n, n))
    d_cpa = np.full((n, n), np.inf)
    own = np.empty((m, 3))
    oth = np.empty((m, 3))
    for i in range(n):
        _plan_track_kernel(X[i], intent[i, i], t, heading_tol, track_tol, own)
        for j in range(n):
            if i == j:
                continue
            _plan_track_kernel(Xh[i, j], intent[i, j], t, heading_tol, track_tol, oth)
            t_in[i, j], t_out[i, j], t_cpa[i, j], d_cpa[i, j] = _pair_kernel(own, oth, t, R, H)
    return t_in, t_out, t_cpa, d_cpa


@numba.njit(cache=True)
def arc_loss_intervals_kernel(X, Xh, R, H, t):
    """numba twin of :func:`arc_loss_intervals` on the sample times ``t`` (K+1,): (t_in, t_out, t_cpa,
    d_cpa), each (N, N); :func:`plan_loss_intervals_kernel` with no intent stated."""
    n = X.shape[0]
    return plan_loss_intervals_kernel(X, Xh, np.full((n, n, _INTENT_SIZE), np.nan), R, H, t, 0.0, 0.0)
