"""Path following: Dubins paths -> inner-loop commands (heading / bank, flight path / altitude).

The lateral law is the vector-field path follower of Nelson, Barber, McLain & Beard
(IEEE T-RO 2007) with curvature feed-forward: with the signed cross-track error e (m,
positive when the aircraft is to the RIGHT of the path, i.e. starboard of its tangent),

    psi_c   = psi_path - chi_inf * (2/pi) * atan(k_e * e)        (heading command)
    psidot  = V * kappa_path + k_psi * wrap(psi_c - psi)          (desired turn rate)
    phi_c   = atan(V * psidot / g), clipped to +-bank_limit       (coordinated-turn bank)

kappa_path = +1/R on R arcs (psi increasing, bank > 0), -1/R on L arcs. Linearised about the
path, e'' + k_psi e' + k_psi chi_inf (2/pi) k_e V e = 0: with the defaults (k_psi = 0.5 1/s,
chi_inf = 60 deg, k_e = 2e-3 1/m) the natural frequency is 0.32 rad/s with damping 0.79 at
150 m/s (0.29 / 0.85 at 130, 0.34 / 0.74 at 170 m/s). Vertical: flight-path angle command
``gamma_c = gamma_path + (h_path - h) / (V tau_h)``, clipped.

Per-step cost: the paths are sampled once (:func:`build_tracks`) into padded (N, M) arrays;
each call searches a window of samples around the previous arc length, all aircraft at once,
in one numba kernel (:func:`follow_kernel`, the twin of :func:`follow`'s numpy code).
Past its end a path continues straight along its final heading (the loose formation flies on).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numba
import numpy as np

from assembly.dubins import DubinsPath, wrap_angle
from assembly.scalar_math import clip as _clip
from assembly.scalar_math import wrap as _wrap
from simbase.schema import Section, param
from simbase.units import DEG_TO_RAD, G0_MPS2

__all__ = [
    "PathFollowerGains", "FleetTracks", "build_tracks", "FollowCommand", "follow", "follow_kernel",
    "remaining_length_m", "arrival_time_s", "speed_for_arrival",
]

_FAR_M = 1.0e6  # length of the straight continuation appended after each path


@dataclass(frozen=True)
class PathFollowerGains(Section):
    """Gains of the vector-field path follower (choices; see the module docstring)."""

    cross_track_gain_per_m: float = param(2.0e-3, "k_e: cross-track gain of the vector field", unit="1/m",
                                          lo=0.0, lo_open=True)
    approach_angle_rad: float = param(60.0 * DEG_TO_RAD, "chi_inf: heading offset far from the path",
                                      unit="rad", file_unit="deg", lo=0.0, hi=math.pi / 2, lo_open=True)
    heading_gain_per_s: float = param(0.5, "k_psi: heading-error gain of the turn-rate command", unit="1/s",
                                      lo=0.0, lo_open=True)
    altitude_time_constant_s: float = param(10.0, "tau_h: altitude error to flight-path angle", unit="s",
                                            lo=0.0, lo_open=True)
    bank_limit_rad: float = param(40.0 * DEG_TO_RAD, "bank command limit (170 m/s on a 150 m/s Dubins arc "
                                  "needs 36.6 deg)", unit="rad", file_unit="deg", lo=0.0, hi=80 * DEG_TO_RAD,
                                  lo_open=True)
    climb_limit_rad: float = param(5.0 * DEG_TO_RAD, "flight-path command bound", unit="rad", file_unit="deg",
                                   lo=0.0, hi=30 * DEG_TO_RAD, lo_open=True)
    sample_step_m: float = param(20.0, "sampling of the paths for the follower", unit="m", lo=0.0, hi=500.0,
                                 lo_open=True)
    search_window_m: float = param(1500.0, "nearest-point search ahead of the previous arc length", unit="m",
                                   lo=0.0, lo_open=True)


@dataclass(frozen=True)
class FleetTracks:
    """Sampled paths of N aircraft, padded to a common width M (see :func:`build_tracks`).

    ``x, y, h, psi, s`` are (N, M): sample positions (m), heading (rad), arc length (m).
    Column ``n_valid[i]`` onwards holds a point far along the final heading (the straight
    continuation). ``kappa`` (N, M) is the signed curvature of the segment starting at each
    sample (0 on the continuation) and ``gamma`` (N, M) its flight-path angle (rad).
    ``length_m``, ``ds_m``, ``gamma_rad`` (the paths' own constant slopes) are (N,).
    """

    x: np.ndarray
    y: np.ndarray
    h: np.ndarray
    psi: np.ndarray
    s: np.ndarray
    kappa: np.ndarray
    gamma: np.ndarray
    n_valid: np.ndarray
    length_m: np.ndarray
    ds_m: np.ndarray
    gamma_rad: np.ndarray

    @property
    def n(self) -> int:
        return int(self.x.shape[0])

    @functools.cached_property
    def packed(self) -> np.ndarray:
        """(7, N, M) C-contiguous stack of x, y, h, psi, s, kappa, gamma: one argument for the kernel."""
        return np.ascontiguousarray(np.stack([self.x, self.y, self.h, self.psi, self.s, self.kappa,
                                              self.gamma]))

    @functools.cached_property
    def min_ds_m(self) -> float:
        """The finest sample spacing over the fleet, m."""
        return float(self.ds_m.min())

    def window_samples(self, search_window_m: float) -> int:
        """Samples in ``search_window_m`` at the finest sampling, ``ceil(window / min ds)``."""
        return int(math.ceil(search_window_m / self.min_ds_m))


def build_tracks(paths: Sequence[DubinsPath], step_m: float = 20.0, altitude_profiles=None) -> FleetTracks:
    """Sample each aircraft's path every ``step_m`` (or less) into padded arrays.

    ``altitude_profiles`` optionally gives, per aircraft, a function of the arc length (m) that
    returns the altitude to fly (m) instead of the path's own linear profile (the transit
    layers of :mod:`assembly.deconfliction`); the flight-path feed-forward of each sample is
    then the profile's slope.
    """
    if len(paths) == 0:
        raise ValueError("paths: empty; expected one DubinsPath per aircraft")
    cols = []
    for i, p in enumerate(paths):
        s = p.arc_lengths(step_m)
        pose = p.pose_at(s)
        mid = np.append(0.5 * (s[1:] + s[:-1]), p.length)
        kap = p.curvature_at(mid)
        kap[-1] = 0.0
        fn = None if altitude_profiles is None else altitude_profiles[i]
        if fn is None:
            h, gam = p.altitude_at(s), np.full(s.size, p.flight_path_angle_rad)
        else:
            h = np.asarray(fn(s), dtype=float)
            gam = (np.append(np.arctan2(np.diff(h), np.maximum(np.diff(s), 1e-9)), 0.0) if s.size > 1
                   else np.zeros(1))
        cols.append((s, pose, h, kap, gam, p))
    m = max(c[0].size for c in cols) + 1
    n = len(paths)
    out = {k: np.empty((n, m)) for k in ("x", "y", "h", "psi", "s", "kappa", "gamma")}
    nv, L, ds, gam_path = np.empty(n, int), np.empty(n), np.empty(n), np.empty(n)
    for i, (s, pose, h, kap, gam, p) in enumerate(cols):
        k = s.size
        xe, ye, pe = pose[-1]
        out["x"][i, :k], out["y"][i, :k], out["psi"][i, :k] = pose[:, 0], pose[:, 1], pose[:, 2]
        out["h"][i, :k], out["s"][i, :k], out["kappa"][i, :k], out["gamma"][i, :k] = h, s, kap, gam
        out["x"][i, k:], out["y"][i, k:] = xe + _FAR_M * math.cos(pe), ye + _FAR_M * math.sin(pe)
        out["psi"][i, k:], out["h"][i, k:] = pe, h[-1]
        out["s"][i, k:], out["kappa"][i, k:] = p.length + _FAR_M, 0.0
        out["gamma"][i, k - 1:] = 0.0  # the straight continuation is level, at the point's altitude
        nv[i], L[i] = k, p.length
        ds[i] = s[1] - s[0] if k > 1 else step_m
        gam_path[i] = p.flight_path_angle_rad
    return FleetTracks(n_valid=nv, length_m=L, ds_m=np.maximum(ds, 1e-9), gamma_rad=gam_path, **out)


class FollowCommand(NamedTuple):
    """Commands and path-relative state, each (N,)."""

    bank_rad: np.ndarray  # phi_c, coordinated-turn bank command (clipped)
    heading_rad: np.ndarray  # psi_c, vector-field heading command
    flight_path_rad: np.ndarray  # gamma_c (add trim alpha for a pitch command)
    altitude_m: np.ndarray  # h on the path at the nearest point
    cross_track_m: np.ndarray  # e, > 0 right of the path
    s_m: np.ndarray  # arc length of the nearest point (pass back as s_prev_m)
    remaining_m: np.ndarray  # length left to the assembly point, >= 0


def follow(tracks: FleetTracks, positions_m: np.ndarray, heading_rad: np.ndarray, speed_mps: np.ndarray,
           gains: PathFollowerGains, s_prev_m: np.ndarray | None = None,
           method: str = "numba") -> FollowCommand:
    """One guidance step of the path follower for all aircraft.

    Parameters
    ----------
    tracks : FleetTracks, from :func:`build_tracks`
    positions_m : (N, 3) x, y, h (m)
    heading_rad : (N,) psi
    speed_mps : (N,) V (> 0)
    gains : PathFollowerGains
    s_prev_m : (N,) array, optional
        Arc lengths returned by the previous call. The nearest point is then searched from
        ``search_window_m / 4`` behind to ``search_window_m`` ahead of it, which keeps the
        follower on the right branch where a path passes near itself. None: whole path.
    method : {"numba", "numpy"}
        :func:`follow_kernel` or the numpy code of this function (its reference).
    """
    p = np.ascontiguousarray(positions_m, dtype=float)
    psi = np.ascontiguousarray(heading_rad, dtype=float)
    if method == "numba":
        windowed = s_prev_m is not None
        s_prev = np.ascontiguousarray(s_prev_m, dtype=float) if windowed else np.zeros(tracks.n)
        o = follow_kernel(tracks.packed, tracks.n_valid, tracks.ds_m, tracks.length_m, p, psi,
                          np.ascontiguousarray(speed_mps, dtype=float), s_prev, windowed,
                          tracks.window_samples(gains.search_window_m), gains.cross_track_gain_per_m,
                          gains.approach_angle_rad, gains.heading_gain_per_s, gains.bank_limit_rad,
                          gains.altitude_time_constant_s, gains.climb_limit_rad)
        return FollowCommand(*o)
    if method != "numpy":
        raise ValueError(f"follow method = {method!r}; expected 'numba' or 'numpy'")
    V = np.maximum(np.asarray(speed_mps, dtype=float), 1.0)
    N = tracks.n
    rows = np.arange(N)
    nmax = tracks.n_valid - 1
    if s_prev_m is None:
        idx = np.minimum(np.arange(int(tracks.n_valid.max()))[None, :], nmax[:, None])
    else:
        w = tracks.window_samples(gains.search_window_m)
        j0 = np.clip(np.rint(np.asarray(s_prev_m, dtype=float) / tracks.ds_m), 0, nmax).astype(int)
        idx = np.clip(j0[:, None] + np.arange(-(w // 4), w + 1)[None, :], 0, nmax[:, None])
    r2 = rows[:, None]
    d2 = (tracks.x[r2, idx] - p[:, 0:1]) ** 2 + (tracks.y[r2, idx] - p[:, 1:2]) ** 2
    jn = idx[rows, np.argmin(d2, axis=1)]
    # project onto the two polyline segments around the nearest sample; keep the closer
    ja = np.stack([np.maximum(jn - 1, 0), jn], axis=1)  # (N, 2)
    jb = ja + 1
    ax, ay = tracks.x[r2, ja], tracks.y[r2, ja]
    bx, by = tracks.x[r2, jb], tracks.y[r2, jb]
    ux, uy = bx - ax, by - ay
    t = np.clip(((p[:, 0:1] - ax) * ux + (p[:, 1:2] - ay) * uy) / np.maximum(ux * ux + uy * uy, 1e-12),
                0.0, 1.0)
    qx, qy = ax + t * ux, ay + t * uy
    pick = np.argmin((p[:, 0:1] - qx) ** 2 + (p[:, 1:2] - qy) ** 2, axis=1)
    a, b, tt = ja[rows, pick], jb[rows, pick], t[rows, pick]
    qx, qy = qx[rows, pick], qy[rows, pick]
    psa = tracks.psi[rows, a]
    psi_q = psa + tt * wrap_angle(tracks.psi[rows, b] - psa)
    s_q = tracks.s[rows, a] + tt * (tracks.s[rows, b] - tracks.s[rows, a])
    h_q = tracks.h[rows, a] + tt * (tracks.h[rows, b] - tracks.h[rows, a])
    kap = tracks.kappa[rows, a]
    gam_q = tracks.gamma[rows, a]
    e = -(p[:, 0] - qx) * np.sin(psi_q) + (p[:, 1] - qy) * np.cos(psi_q)
    psi_c = psi_q - gains.approach_angle_rad * (2.0 / math.pi) * np.arctan(gains.cross_track_gain_per_m * e)
    psidot = V * kap + gains.heading_gain_per_s * wrap_angle(psi_c - psi)
    bank = np.clip(np.arctan(V * psidot / G0_MPS2), -gains.bank_limit_rad, gains.bank_limit_rad)
    gam = np.clip(gam_q + (h_q - p[:, 2]) / (V * gains.altitude_time_constant_s),
                  -gains.climb_limit_rad, gains.climb_limit_rad)
    return FollowCommand(bank, wrap_angle(psi_c), gam, h_q, e, s_q, np.maximum(tracks.length_m - s_q, 0.0))


@numba.njit(cache=True)
def follow_kernel(T, n_valid, ds, length, p, psi, V_in, s_prev, windowed, w, k_e, chi_inf, k_psi,
                  bank_lim, tau, climb_lim):
    """numba twin of :func:`follow`: returns (7, N) rows bank, psi_c, gamma_c, h_q, e, s_q, remaining.

    ``T`` is :attr:`FleetTracks.packed` (x, y, h, psi, s, kappa, gamma); the nearest sample is searched
    in ``[j0 - w // 4, j0 + w]`` around ``j0 = round(s_prev / ds)`` when ``windowed``, else
    over the whole path.
    """
    n = p.shape[0]
    out = np.empty((7, n))
    for i in range(n):
        nmax = n_valid[i] - 1
        if windowed:
            j0 = int(min(max(np.rint(s_prev[i] / ds[i]), 0.0), float(nmax)))
            lo, hi = j0 - w // 4, j0 + w
        else:
            lo, hi = 0, nmax
        px, py = p[i, 0], p[i, 1]
        best = np.inf
        jn = 0
        first = True
        for jj in range(lo, hi + 1):
            j = 0 if jj < 0 else (nmax if jj > nmax else jj)
            dx = T[0, i, j] - px
            dy = T[1, i, j] - py
            d2 = dx * dx + dy * dy
            if first or d2 < best:
                best, jn, first = d2, j, False
        # the two segments around jn; keep the closer projection (the first on a tie)
        bq, ba, bt, bx, by = np.inf, 0, 0.0, 0.0, 0.0
        for c in range(2):
            a = (jn - 1 if jn - 1 > 0 else 0) if c == 0 else jn
            b = a + 1
            ax, ay = T[0, i, a], T[1, i, a]
            ux, uy = T[0, i, b] - ax, T[1, i, b] - ay
            den = ux * ux + uy * uy
            den = den if den >= 1e-12 else 1e-12
            t = _clip(((px - ax) * ux + (py - ay) * uy) / den, 0.0, 1.0)
            qx, qy = ax + t * ux, ay + t * uy
            dq = (px - qx) * (px - qx) + (py - qy) * (py - qy)
            if c == 0 or dq < bq:
                bq, ba, bt, bx, by = dq, a, t, qx, qy
        a, b, tt = ba, ba + 1, bt
        psa = T[3, i, a]
        psi_q = psa + tt * _wrap(T[3, i, b] - psa)
        s_q = T[4, i, a] + tt * (T[4, i, b] - T[4, i, a])
        h_q = T[2, i, a] + tt * (T[2, i, b] - T[2, i, a])
        kap = T[5, i, a]
        V = V_in[i] if V_in[i] >= 1.0 else 1.0
        e = -(px - bx) * math.sin(psi_q) + (py - by) * math.cos(psi_q)
        psi_c = psi_q - chi_inf * (2.0 / math.pi) * math.atan(k_e * e)
        psidot = V * kap + k_psi * _wrap(psi_c - psi[i])
        out[0, i] = _clip(math.atan(V * psidot / G0_MPS2), -bank_lim, bank_lim)
        out[1, i] = _wrap(psi_c)
        out[2, i] = _clip(T[6, i, a] + (h_q - p[i, 2]) / (V * tau), -climb_lim, climb_lim)
        out[3, i] = h_q
        out[4, i] = e
        out[5, i] = s_q
        r = length[i] - s_q
        out[6, i] = r if r >= 0.0 else 0.0
    return out


def remaining_length_m(tracks: FleetTracks, s_m) -> np.ndarray:
    """Path length left to each aircraft's assembly point (m, >= 0) at arc lengths ``s_m``."""
    return np.maximum(tracks.length_m - np.asarray(s_m, dtype=float), 0.0)


def arrival_time_s(tracks: FleetTracks, s_m, speed_mps) -> np.ndarray:
    """Predicted time to each assembly point flying the rest of the path at ``speed_mps``."""
    return remaining_length_m(tracks, s_m) / np.maximum(np.asarray(speed_mps, dtype=float), 1e-9)


def speed_for_arrival(remaining_m, time_to_go_s: float, v_min_mps: float, v_max_mps: float) -> np.ndarray:
    """Speed that arrives in ``time_to_go_s`` (common arrival), clipped to [v_min, v_max]."""
    return np.clip(np.asarray(remaining_m, dtype=float) / max(float(time_to_go_s), 1e-9),
                   v_min_mps, v_max_mps)
