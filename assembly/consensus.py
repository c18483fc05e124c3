"""Consensus guidance laws of the accompanying and tight-formation phases (Sections 3.4, 3.5).

Pure, vectorised functions of fleet arrays (docs/model.md §9). Conventions:

* ``A`` is the (N, N) adjacency with ``A[i, j]`` the weight with which aircraft i uses
  aircraft j's information (the paper's a_ji), so ``sum_j A[i, j] (z_i - z_j)`` is the
  i-th entry of the graph Laplacian ``L z = (diag(A 1) - A) z``.
* What aircraft i knows of j is ``Xh[i, j]`` (N, N, 12) (:func:`assembly.topology.perfect_beliefs`
  for a perfect network); every neighbour term reads ``sum_j A[i, j] (z_i - z_hat_ij)``
  with i's own, true value z_i.
* The TRACK frame of the segment A -> B: x along-track (horizontal unit vector from A to
  B), y cross-track to the right of x, h up; origin at A.
* Formation offsets are (forward, right, up) in the track frame, relative to any common
  origin (only differences and the centred offsets are used).
* Commands are the inner loop's (N, 4) ``[V_cmd, phi_cmd, theta_cmd, psi_cmd]``; the inner
  loop adds K_psi_phi * wrap(psi_cmd - psi) to phi_cmd, so the roll law of Section 3.5,
  phi_ig = K_psi_phi (psi_ig - psi_i) - sum a K_phi (phi_i - phi_j), is sent as
  psi_cmd = psi_ig and phi_cmd = -sum a K_phi (phi_i - phi_j).

Fast paths follow the project's rule: the numpy code of ``name`` is the reference and
``name_kernel`` its numba twin, chosen with ``method="numpy" | "numba"`` and tested equal
to rtol 1e-12.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from aircraft import S
from simbase.angles import clip_scalar as _clip
from simbase.angles import wrap_pi
from simbase.angles import wrap_pi_scalar as _wrap

__all__ = [
    "wrap_pi", "laplacian_apply", "angle_laplacian_apply", "reference_speed", "accompany_speed",
    "coordinated_arrival_speed", "coordinated_arrival_speed_kernel", "coordinated_arrival_speed_seen",
    "reference_speeds", "TrackFrame", "track_frame", "to_track",
    "from_track", "slot_errors", "track_errors", "tight_commands", "tight_commands_kernel", "smoothstep",
    "compressed_offsets", "compression_time_s", "formation_error", "formation_rms", "track_formation_rms",
    "track_formation_rms_kernel", "speed_spread",
    "TRACK_ERROR_FORMS",
]

SUB_SCHEDULE_WEIGHTS = {2: 1.0 / 6.0, 3: 1.0 / 4.0, 4: 1.0 / 3.0}  # Section 3.4: V_h weight on V_max
ALL_ARRIVED_WEIGHT = 0.5  # Section 3.4: all arrived -> V_h = (V_max + V_min) / 2
TRACK_ERROR_FORMS = ("slot", "formation_centre")  # how Delta_d of Section 3.5 is measured

# state columns as plain ints (numba compile-time constants)
_IV, _IPHI, _ITHETA, _IPSI = int(S.V), int(S.phi), int(S.theta), int(S.psi)
_IX, _IY, _IH = int(S.x), int(S.y), int(S.h)


def laplacian_apply(A: np.ndarray, z: np.ndarray, z_hat: np.ndarray | None = None) -> np.ndarray:
    """``sum_j A[i, j] (z_i - z_hat_ij)`` for every i.

    Parameters
    ----------
    A : (N, N) adjacency, ``A[i, j]`` = weight with which i uses j.
    z : (N,) or (N, k), each aircraft's own value
    z_hat : (N, N) or (N, N, k), optional
        What i knows of j's value; None: ``z_hat[i, j] = z[j]`` (a perfect network).

    Returns
    -------
    Same shape as ``z``.
    """
    A = np.asarray(A, dtype=float)
    z = np.asarray(z, dtype=float)
    if z_hat is None:
        deg = A.sum(axis=1)
        return (deg * z - A @ z) if z.ndim == 1 else (deg[:, None] * z - A @ z)
    z_hat = np.asarray(z_hat, dtype=float)
    d = z[:, None] - z_hat if z.ndim == 1 else z[:, None, :] - z_hat
    return np.einsum("ij,ij...->i...", A, d)


def angle_laplacian_apply(A: np.ndarray, ang: np.ndarray, ang_hat: np.ndarray | None = None) -> np.ndarray:
    """``sum_j A[i, j] wrap(ang_i - ang_hat_ij)`` (N,), for headings that cross +-pi."""
    ang = np.asarray(ang, dtype=float)
    other = ang[None, :] if ang_hat is None else np.asarray(ang_hat, dtype=float)
    return np.sum(np.asarray(A, dtype=float) * wrap_pi(ang[:, None] - other), axis=1)


# ------------------------------------------------------------------ Section 3.4: speed
def reference_speed(n_arrived: int, n: int, V_min: float, V_max: float) -> float:
    """The accompanying reference speed V_h by the number of arrivals (Section 3.4).

    2 -> V_max/6 + 5 V_min/6; 3 -> V_max/4 + 3 V_min/4; 4 -> V_max/3 + 2 V_min/3;
    all N -> (V_max + V_min)/2. Choices: 0 or 1 arrival -> V_min (a lone early arrival
    waits at the lowest speed); for N > 5, 4 < k < N interpolates the weight linearly from
    1/3 (k = 4) to 1/2 (k = N); when N <= 4 "all" wins over the table.

    Returns
    -------
    float, m/s
    """
    k, n = int(n_arrived), int(n)
    if n < 1 or k < 0 or k > n:
        raise ValueError(f"reference_speed: n_arrived = {n_arrived} must be in 0..n = {n}")
    if not V_min < V_max:
        raise ValueError(f"reference_speed: V_min = {V_min} must be below V_max = {V_max}")
    if k >= n:
        w = ALL_ARRIVED_WEIGHT
    elif k < 2:
        w = 0.0
    elif k in SUB_SCHEDULE_WEIGHTS:
        w = SUB_SCHEDULE_WEIGHTS[k]
    else:
        w4 = SUB_SCHEDULE_WEIGHTS[4]
        w = w4 + (ALL_ARRIVED_WEIGHT - w4) * (k - 4) / (n - 4)
    return w * V_max + (1.0 - w) * V_min


def reference_speeds(n_arrived_seen: np.ndarray, n: int, V_min: float, V_max: float) -> np.ndarray:
    """:func:`reference_speed` for each aircraft, by the arrivals it knows of: (N,) m/s.

    Parameters
    ----------
    n_arrived_seen : (N,) int, the members each aircraft knows to have arrived (0..n)
    n : int, the number of members
    V_min, V_max : float, m/s
    """
    table = np.array([reference_speed(k, n, V_min, V_max) for k in range(int(n) + 1)])
    return table[np.asarray(n_arrived_seen, dtype=np.int64)]


def accompany_speed(V: np.ndarray, arrived: np.ndarray, A: np.ndarray, V_h, K_V: float,
                    V_hat: np.ndarray | None = None) -> np.ndarray:
    """Loose-formation speed consensus V_ig2 = V_h - sum_{j in N_to} a_ji K_V (V_i - V_j).

    Only arrived neighbours j count (N_to, Section 3.4): those aircraft i knows to have arrived.
    Computed for every i; the caller uses it for the arrived ones.

    Parameters
    ----------
    V : (N,) own airspeeds, m/s
    arrived : (N,) bool (arrivals every aircraft knows) or (N, N) bool (``[i, j]``: i knows that j
        has arrived)
    A : (N, N) adjacency
    V_h : float or (N,), m/s, the reference speed (each aircraft's own)
    K_V : float, 1 (m/s per m/s)
    V_hat : (N, N), optional, what i knows of j's speed (None: the true speeds)

    Returns
    -------
    (N,) m/s (not clipped)
    """
    V = np.asarray(V, dtype=float)
    arr = np.asarray(arrived, dtype=bool)
    A = np.asarray(A, dtype=float) * (arr[None, :] if arr.ndim == 1 else arr)
    return V_h - K_V * laplacian_apply(A, V, V_hat)


def coordinated_arrival_speed(remaining_m: np.ndarray, en_route: np.ndarray, V_min: float, V_max: float,
                              planning_speed_mps: float | None = None, method: str = "numba"):
    """Time-coordinated arrival (abstract: "speed consensus protocol ... time-coordinated arrival").

    Choice (the project's; this function is the law on one view of every en-route aircraft's
    remaining path length, :func:`coordinated_arrival_speed_seen` each aircraft's on its own):
    the common arrival time-to-go is

        T* = max( L_max / V_max, min( L_max / V_plan, L_min / V_min ) )

    over the en-route aircraft, with V_plan = (V_min + V_max)/2: the latest aircraft flies
    the middle of the envelope, unless then the nearest one could not wait even at V_min
    (T* is shortened to L_min / V_min), but never below what the latest can reach at V_max.
    When the window is empty (L_max / V_max > L_min / V_min) the nearest aircraft arrive
    early by the least possible time. Each en-route aircraft flies
    V_i = clip(L_i / T*, V_min, V_max).

    Parameters
    ----------
    remaining_m : (N,) remaining path length L_i, m
    en_route : (N,) bool
    V_min, V_max : float, the speed envelope, m/s
    planning_speed_mps : float, optional, V_plan (default (V_min + V_max)/2)
    method : {"numba", "numpy"}

    Returns
    -------
    V (N,) m/s (V_plan where not en route), T_star_s float (0 when nobody is en route)
    """
    v_plan = 0.5 * (V_min + V_max) if planning_speed_mps is None else float(planning_speed_mps)
    if method == "numba":
        V, T = coordinated_arrival_speed_kernel(np.ascontiguousarray(remaining_m, dtype=float),
                                                np.ascontiguousarray(en_route, dtype=np.bool_),
                                                float(V_min), float(V_max), v_plan)
        return V, float(T)
    if method != "numpy":
        raise ValueError(f"coordinated_arrival_speed method = {method!r}; expected 'numba' or 'numpy'")
    L = np.maximum(np.asarray(remaining_m, dtype=float), 0.0)
    en = np.asarray(en_route, dtype=bool)
    if not en.any():
        return np.full(L.shape, v_plan), 0.0
    L_max, L_min = float(np.max(L[en])), float(np.min(L[en]))
    T = max(L_max / V_max, min(L_max / v_plan, L_min / V_min))
    if T <= 0.0:
        return np.full(L.shape, v_plan), 0.0
    return np.where(en, np.clip(L / T, V_min, V_max), v_plan), T


@numba.njit(cache=True)
def coordinated_arrival_speed_kernel(L_raw, en, V_min, V_max, v_plan):
    """numba twin of :func:`coordinated_arrival_speed`: (V (N,), T*)."""
    n = L_raw.shape[0]
    out = np.full(n, v_plan)
    any_en = False
    L_max, L_min = 0.0, 0.0
    for i in range(n):
        if en[i]:
            x = L_raw[i] if L_raw[i] > 0.0 else 0.0
            if not any_en:
                L_max, L_min, any_en = x, x, True
            else:
                L_max = x if x > L_max else L_max
                L_min = x if x < L_min else L_min
    if not any_en:
        return out, 0.0
    T = max(L_max / V_max, min(L_max / v_plan, L_min / V_min))
    if T <= 0.0:
        return out, 0.0
    for i in range(n):
        if en[i]:
            x = L_raw[i] if L_raw[i] > 0.0 else 0.0
            out[i] = _clip(x / T, V_min, V_max)
    return out, T


def coordinated_arrival_speed_seen(remaining_seen_m: np.ndarray, en_route_seen: np.ndarray, V_min: float,
                                   V_max: float, same_rows: bool = False, method: str = "numba"):
    """The time-coordinated arrival of :func:`coordinated_arrival_speed`, each aircraft on what it knows.

    Row i is aircraft i's view: the remaining path lengths it has heard (its own on the
    diagonal) and which aircraft it knows to be en route. It takes T*_i from its row and flies
    V_i = clip(L_ii / T*_i, V_min, V_max). The rows are a max/min consensus by flooding: they
    agree once every report has reached everyone, and over a perfect network they are the
    centralised law's.

    Parameters
    ----------
    remaining_seen_m : (N, N) m, ``[i, k]`` what i knows of k's remaining path
    en_route_seen : (N, N) bool, ``[i, k]`` i knows k to be en route
    V_min, V_max : float, m/s
    same_rows : bool, every row is the same (a perfect network): computed once
    method : {"numba", "numpy"}

    Returns
    -------
    V (N,) m/s (V_plan where the aircraft itself is not en route), T_star_s (N,) s (0 where
    nobody is en route in the aircraft's view)
    """
    L = np.ascontiguousarray(remaining_seen_m, dtype=float)
    en = np.ascontiguousarray(en_route_seen, dtype=np.bool_)
    n = L.shape[0]
    if same_rows:
        v, t = coordinated_arrival_speed(L[0], en[0], V_min, V_max, method=method)
        return np.array(v, dtype=float), np.full(n, t)
    V, T = np.empty(n), np.empty(n)
    for i in range(n):
        v, t = coordinated_arrival_speed(L[i], en[i], V_min, V_max, method=method)
        V[i], T[i] = v[i], t
    return V, T


# ------------------------------------------------------------------ track frame
class TrackFrame(NamedTuple):
    """Track frame of the segment A -> B (Section 3.5)."""

    origin_m: np.ndarray  # (3,) A
    e_x: np.ndarray  # (2,) horizontal unit vector A -> B in (north, east)
    e_y: np.ndarray  # (2,) horizontal unit vector to the right of e_x
    psi_l_rad: float  # track heading, atan2(l_yBA, l_xBA)
    theta_l_rad: float  # climb angle, atan(l_hBA / l_xBA) with l_xBA the horizontal length


def track_frame(track_a, track_b) -> TrackFrame:
    """Build the track frame; A and B must differ horizontally."""
    a = np.asarray(track_a, dtype=float).reshape(3)
    b = np.asarray(track_b, dtype=float).reshape(3)
    d = b - a
    horiz = math.hypot(d[0], d[1])
    if not horiz > 1e-9:
        raise ValueError(f"track points A = {a.tolist()} and B = {b.tolist()} must differ horizontally")
    e_x = d[:2] / horiz
    e_y = np.array([-e_x[1], e_x[0]])  # right of e_x with x north, y east (heading +90 deg)
    return TrackFrame(a, e_x, e_y, math.atan2(d[1], d[0]), math.atan(d[2] / horiz))


def to_track(P: np.ndarray, frame: TrackFrame) -> np.ndarray:
    """Positions (..., 3) [x north, y east, h up] -> (..., 3) [along, right, up] relative to A."""
    r = np.asarray(P, dtype=float) - frame.origin_m
    return np.stack([r[..., 0] * frame.e_x[0] + r[..., 1] * frame.e_x[1],
                     r[..., 0] * frame.e_y[0] + r[..., 1] * frame.e_y[1], r[..., 2]], axis=-1)


def from_track(Q: np.ndarray, frame: TrackFrame) -> np.ndarray:
    """Inverse of :func:`to_track`."""
    Q = np.asarray(Q, dtype=float)
    xy = Q[:, :1] * frame.e_x + Q[:, 1:2] * frame.e_y
    return np.column_stack([xy, Q[:, 2]]) + frame.origin_m


def slot_errors(X: np.ndarray, offsets: np.ndarray, frame: TrackFrame) -> np.ndarray:
    """xi_i = track position of U_i minus its centred desired offset, (N, 3) m.

    Then l_ij - l_ij^d = xi_i - xi_j for every axis (forward offset is along-track), and
    xi is the "slot" of each aircraft: where the formation centre is according to U_i.
    """
    off = np.asarray(offsets, dtype=float)
    q = to_track(np.asarray(X)[:, S.x:S.h + 1], frame)
    return q - (off - off.mean(axis=0))


def track_errors(xi: np.ndarray, frame: TrackFrame) -> np.ndarray:
    """Delta_d: cross-track (right) and height error of slot positions from the line A -> B, (..., 2) m.

    Height of the line at along-track s: h_A + s tan(theta_l). Positive = right / above.
    """
    xi = np.asarray(xi, dtype=float)
    return np.stack([xi[..., 1], xi[..., 2] - xi[..., 0] * math.tan(frame.theta_l_rad)], axis=-1)


# ------------------------------------------------------------------ Section 3.5: tight
def tight_commands(X: np.ndarray, A: np.ndarray, offsets: np.ndarray, frame: TrackFrame,
                   theta_trim: np.ndarray, V_h, gains, limits, Xh: np.ndarray | None = None,
                   heard: np.ndarray | None = None, method: str = "numba") -> np.ndarray:
    """Virtual-centre consensus commands of the tight formation (Section 3.5).

        theta_ig = theta_i0 + theta_l + theta_d - sum a K_h (l_hij - l_hij^d)
                   - sum a K_theta (theta_i - theta_j)
        psi_ig   = psi_l + psi_d - sum a K_y (l_yij - l_yij^d) - sum a K_psi (psi_i - psi_j)
        phi_ig   = K_psi_phi (psi_ig - psi_i) - sum a K_phi (phi_i - phi_j)   (K_psi_phi term: inner loop)
        V_ig     = V_h - sum a K_x (l_xij - l_xij^d) - sum a K_V (V_i - V_j)

    theta_d = -K_dd Delta_d_h, psi_d = -K_dd Delta_d_y with Delta_d in units of
    ``limits.track_error_unit_m``, each saturated at ``limits.track_correction_limit_rad``
    (signs chosen so they correct: above the line -> pitch down, right of it -> turn left).
    Delta_d is the track error of the aircraft's own slot (``limits.track_error_form =
    "slot"``) or of the formation centre as it knows it, the mean of its own slot and of the
    slots of the aircraft it hears (``"formation_centre"``, the paper's text). psi_ig - psi_l and
    theta_ig - theta_i0 - theta_l are clipped at ``limits.heading_deviation_limit_rad`` and
    ``limits.pitch_deviation_limit_rad``.

    Parameters
    ----------
    X : (N, 12) fleet state (``aircraft.state.S`` columns)
    A : (N, N) adjacency, ``A[i, j]`` weight with which i uses j
    offsets : (N, 3) desired (forward, right, up) offsets in the track frame, m, or (N, N, 3): row
        i the formation's offsets as aircraft i knows them (its own compression clock); each row
        is centred on its mean
    frame : TrackFrame of the track A -> B
    theta_trim : (N,) trim pitch theta_i0, rad
    V_h : float or (N,), formation reference speed (each aircraft's own), m/s
    gains : object with K_V, K_theta, K_h, K_y, K_x, K_dd, K_psi, K_phi (``Scenario.gains``)
    limits : object with track_error_unit_m, track_error_form, track_correction_limit_rad,
        heading_deviation_limit_rad, pitch_deviation_limit_rad (``Scenario.guidance``)
    Xh : (N, N, 12), optional, what i knows of j (None: the true states)
    heard : (N, N) bool, optional, the links that carry information (None: all; the diagonal counts
        as heard); only used for the formation centre
    method : {"numba", "numpy"}

    Returns
    -------
    cmd (N, 4): [V_cmd m/s (not clipped), phi_cmd rad, theta_cmd rad, psi_cmd rad in [-pi, pi)]
    """
    from assembly.topology import perfect_beliefs

    X = np.ascontiguousarray(X, dtype=float)
    A = np.ascontiguousarray(A, dtype=float)
    n = X.shape[0]
    off = np.asarray(offsets, dtype=float)
    if off.ndim == 2:
        off = np.broadcast_to(off, (n, n, 3))
    oc = np.ascontiguousarray(off - off.mean(axis=1, keepdims=True))  # oc[i, j]: j's slot as i knows it
    V_h = np.ascontiguousarray(np.broadcast_to(np.asarray(V_h, dtype=float), (n,)))
    Xh = perfect_beliefs(X) if Xh is None else np.ascontiguousarray(Xh, dtype=float)
    known = np.ones((n, n), dtype=np.bool_) if heard is None else np.array(heard, dtype=np.bool_)
    np.fill_diagonal(known, True)
    if limits.track_error_form not in TRACK_ERROR_FORMS:
        raise ValueError(f"track_error_form = {limits.track_error_form!r}; "
                         f"expected one of {TRACK_ERROR_FORMS}")
    centre = limits.track_error_form == "formation_centre"
    g = gains
    if method == "numba":
        return tight_commands_kernel(
            X, Xh, A, known, oc, frame.origin_m, frame.e_x, frame.psi_l_rad,
            frame.theta_l_rad, np.ascontiguousarray(theta_trim, dtype=float), V_h, g.K_dd, g.K_y,
            g.K_psi, g.K_h, g.K_theta, g.K_phi, g.K_x, g.K_V, limits.track_error_unit_m,
            centre, limits.track_correction_limit_rad, limits.heading_deviation_limit_rad,
            limits.pitch_deviation_limit_rad)
    if method != "numpy":
        raise ValueError(f"tight_commands method = {method!r}; expected 'numba' or 'numpy'")
    d = np.arange(n)
    xi = to_track(X[:, S.x:S.h + 1], frame) - oc[d, d]  # own slots
    xi_hat = to_track(Xh[:, :, S.x:S.h + 1], frame) - oc  # slots as i knows them
    Lxi = laplacian_apply(A, xi, xi_hat)  # sum_j a (l_ij - l_ij^d), per axis
    ref = (np.einsum("ij,ijk->ik", known, xi_hat) / known.sum(axis=1)[:, None]) if centre else xi
    dd = track_errors(ref, frame) / limits.track_error_unit_m
    c = limits.track_correction_limit_rad
    psi_d = -np.clip(g.K_dd * dd[:, 0], -c, c)
    theta_d = -np.clip(g.K_dd * dd[:, 1], -c, c)
    hmax, pmax = limits.heading_deviation_limit_rad, limits.pitch_deviation_limit_rad
    dpsi = psi_d - g.K_y * Lxi[:, 1] - g.K_psi * angle_laplacian_apply(A, X[:, S.psi], Xh[:, :, S.psi])
    psi_cmd = wrap_pi(frame.psi_l_rad + np.clip(dpsi, -hmax, hmax))
    dth = theta_d - g.K_h * Lxi[:, 2] - g.K_theta * laplacian_apply(A, X[:, S.theta], Xh[:, :, S.theta])
    theta_cmd = np.asarray(theta_trim, dtype=float) + frame.theta_l_rad + np.clip(dth, -pmax, pmax)
    phi_cmd = -g.K_phi * laplacian_apply(A, X[:, S.phi], Xh[:, :, S.phi])
    V_cmd = V_h - g.K_x * Lxi[:, 0] - g.K_V * laplacian_apply(A, X[:, S.V], Xh[:, :, S.V])
    return np.column_stack([V_cmd, phi_cmd, theta_cmd, psi_cmd])


@numba.njit(cache=True)
def _track_slot(x, y, h, origin, e_x, oc):
    """(along, right, up) of a position minus a centred offset (one slot)."""
    rx, ry = x - origin[0], y - origin[1]
    return (rx * e_x[0] + ry * e_x[1] - oc[0], rx * -e_x[1] + ry * e_x[0] - oc[1], h - origin[2] - oc[2])


@numba.njit(cache=True)
def tight_commands_kernel(X, Xh, A, known, oc, origin, e_x, psi_l, theta_l, th0, V_h, K_dd, K_y, K_psi, K_h,
                          K_theta, K_phi, K_x, K_V, unit, centre, lim_d, lim_psi, lim_th):
    """numba twin of :func:`tight_commands` (``oc`` (N, N, 3): centred offsets, row i as i knows them;
    ``V_h`` (N,); ``centre``: Delta_d of the formation centre instead of the own slot)."""
    n = X.shape[0]
    out = np.empty((n, 4))
    tan_l = math.tan(theta_l)
    for i in range(n):
        s0, s1, s2 = _track_slot(X[i, _IX], X[i, _IY], X[i, _IH], origin, e_x, oc[i, i])
        L0 = L1 = L2 = Lpsi = Lth = Lphi = LV = 0.0
        c0 = c1 = c2 = 0.0
        m = 0
        for j in range(n):
            h0, h1, h2 = _track_slot(Xh[i, j, _IX], Xh[i, j, _IY], Xh[i, j, _IH], origin, e_x, oc[i, j])
            if known[i, j]:
                c0 += h0
                c1 += h1
                c2 += h2
                m += 1
            a = A[i, j]
            if a == 0.0:
                continue
            L0 += a * (s0 - h0)
            L1 += a * (s1 - h1)
            L2 += a * (s2 - h2)
            Lpsi += a * _wrap(X[i, _IPSI] - Xh[i, j, _IPSI])
            Lth += a * (X[i, _ITHETA] - Xh[i, j, _ITHETA])
            Lphi += a * (X[i, _IPHI] - Xh[i, j, _IPHI])
            LV += a * (X[i, _IV] - Xh[i, j, _IV])
        if centre:
            r0, r1, r2 = c0 / m, c1 / m, c2 / m
        else:
            r0, r1, r2 = s0, s1, s2
        psi_d = -_clip(K_dd * (r1 / unit), -lim_d, lim_d)
        theta_d = -_clip(K_dd * ((r2 - r0 * tan_l) / unit), -lim_d, lim_d)
        dpsi = psi_d - K_y * L1 - K_psi * Lpsi
        out[i, 3] = _wrap(psi_l + _clip(dpsi, -lim_psi, lim_psi))
        dth = theta_d - K_h * L2 - K_theta * Lth
        out[i, 2] = th0[i] + theta_l + _clip(dth, -lim_th, lim_th)
        out[i, 1] = -K_phi * Lphi
        out[i, 0] = V_h[i] - K_x * L0 - K_V * LV
    return out


def smoothstep(s):
    """3 s^2 - 2 s^3 on s clipped to [0, 1]: 0 -> 0, 1 -> 1, zero slope at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def compressed_offsets(loose: np.ndarray, tight: np.ndarray, t_since_start_s: float,
                       duration_s: float) -> np.ndarray:
    """Time-based formation compression (Section 3.5): loose -> tight offsets over ``duration_s``.

    Choice: the blend weight is smoothstep(t / duration) (no jump in the desired offsets'
    rate at either end). Exactly ``tight`` for t >= duration, exactly ``loose`` for t <= 0.

    Returns
    -------
    (N, 3) m
    """
    if not duration_s > 0:
        raise ValueError(f"compression duration_s = {duration_s!r}; expected > 0 s")
    w = float(smoothstep(float(t_since_start_s) / float(duration_s)))
    if w >= 1.0:
        return np.array(tight, dtype=float)
    return (1.0 - w) * np.asarray(loose, dtype=float) + w * np.asarray(tight, dtype=float)


SMOOTHSTEP_PEAK_SLOPE = 1.5  # max of d/ds (3 s^2 - 2 s^3), at s = 1/2


def compression_time_s(loose: np.ndarray, tight: np.ndarray, base_time_s: float, V_min: float, V_max: float,
                       heading_limit_rad: float, pitch_limit_rad: float, fraction: float) -> float:
    """The compression time of a fleet: the base time, or longer where the formation's own
    aircraft could not follow the moving slots (docs/model.md §9.4).

    The centred desired offsets move by d_i = (o_i^tight - mean) - (o_i^loose - mean); under
    the smoothstep blend over T_c they move at most ``1.5 |d_i| / T_c`` per axis. What an
    aircraft of the formation can add to the formation's motion, about V_h = (V_min + V_max)/2
    (all arrived, Section 3.4), is (V_max - V_min)/2 along the track (the speed envelope),
    V_h sin(heading_limit) across it and V_h sin(pitch_limit) vertically (the tight law's
    deviation clips). The rule keeps every peak rate within ``fraction`` of that:

        T_c = max( base_time_s,  max over axes of 1.5 max_i |d_i,axis| / (fraction a_axis) )

    Parameters
    ----------
    loose, tight : (N, 3) (forward, right, up) offsets, m
    base_time_s : float, the scenario's compression time, s
    V_min, V_max : float, speed envelope, m/s
    heading_limit_rad, pitch_limit_rad : float, the tight law's deviation clips, rad
    fraction : float in (0, 1], the share of each axis' authority the compression may use

    Returns
    -------
    float, s
    """
    lo = np.asarray(loose, dtype=float)
    ti = np.asarray(tight, dtype=float)
    d = np.abs((ti - ti.mean(axis=0)) - (lo - lo.mean(axis=0))).max(axis=0)
    V_h = 0.5 * (V_min + V_max)
    quarter = 0.5 * math.pi  # a clip beyond 90 deg gives no more cross-track speed than 90 deg
    authority = np.array([0.5 * (V_max - V_min), V_h * math.sin(min(heading_limit_rad, quarter)),
                          V_h * math.sin(min(pitch_limit_rad, quarter))])
    need = SMOOTHSTEP_PEAK_SLOPE * d / (float(fraction) * authority)
    return max(float(base_time_s), float(need.max()))


def formation_rms(q: np.ndarray, offsets: np.ndarray) -> float:
    """RMS formation error from track-frame positions q (N, 3) against ``offsets`` (N, 3), m:
    sqrt(mean_i |e_i|^2) with e_i = (q_i - mean q) - (o_i - mean o)."""
    off = np.asarray(offsets, dtype=float)
    xi = np.asarray(q, dtype=float) - (off - off.mean(axis=0))
    e = xi - xi.mean(axis=0)
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def track_formation_rms(P: np.ndarray, frame: TrackFrame, offsets: np.ndarray,
                        method: str = "numba") -> float:
    """:func:`formation_rms` of positions P (N, 3) [x north, y east, h up] in the track frame, m.

    ``method="numpy"`` is ``formation_rms(to_track(P, frame), offsets)`` (the reference);
    ``"numba"`` is :func:`track_formation_rms_kernel`, one pass without the intermediate arrays.
    """
    if method == "numba":
        return float(track_formation_rms_kernel(np.ascontiguousarray(P, dtype=float), frame.origin_m,
                                                frame.e_x, np.ascontiguousarray(offsets, dtype=float)))
    if method != "numpy":
        raise ValueError(f"track_formation_rms method = {method!r}; expected 'numba' or 'numpy'")
    return formation_rms(to_track(P, frame), offsets)


@numba.njit(cache=True)
def track_formation_rms_kernel(P, origin, e_x, off):
    """numba twin of :func:`track_formation_rms`."""
    n = P.shape[0]
    xi = np.empty((n, 3))
    mo = np.zeros(3)
    for i in range(n):
        for k in range(3):
            mo[k] += off[i, k]
    for k in range(3):
        mo[k] /= n
    mx = np.zeros(3)
    for i in range(n):
        rx, ry = P[i, 0] - origin[0], P[i, 1] - origin[1]
        xi[i, 0] = rx * e_x[0] + ry * e_x[1] - (off[i, 0] - mo[0])
        xi[i, 1] = rx * -e_x[1] + ry * e_x[0] - (off[i, 1] - mo[1])
        xi[i, 2] = P[i, 2] - origin[2] - (off[i, 2] - mo[2])
        for k in range(3):
            mx[k] += xi[i, k]
    for k in range(3):
        mx[k] /= n
    s = 0.0
    for i in range(n):
        for k in range(3):
            e = xi[i, k] - mx[k]
            s += e * e
    return math.sqrt(s / n)


def formation_error(X: np.ndarray, offsets: np.ndarray, track_a, track_b):
    """Formation position error against ``offsets`` in the track frame, about the formation centre.

    e_i = (q_i - mean q) - (o_i - mean o) with q the track-frame positions.

    Returns
    -------
    rms_m : float, sqrt(mean_i |e_i|^2)
    errors_m : (N, 3) per-aircraft (along, right, up) errors
    """
    frame = track_frame(track_a, track_b)
    xi = slot_errors(np.asarray(X, dtype=float), offsets, frame)
    e = xi - xi.mean(axis=0)
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1)))), e


def speed_spread(V: np.ndarray) -> float:
    """max(V) - min(V), m/s."""
    V = np.asarray(V, dtype=float)
    return float(V.max() - V.min())
