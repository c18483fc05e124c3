"""Dubins paths from every aircraft to every assembly point at once (Section 3.3).

The allocation needs the path length of every (aircraft, point) pair: N^2 paths, 10 000 at
N = 100. :func:`assembly.dubins.plan_path` plans one pair in about 50 us of Python; this
module plans the whole table in one call and returns arrays, from which a
:class:`~assembly.dubins.DubinsPath` is built only for the pairs that are needed.

Two implementations, selected with ``method``:

* ``"numpy"``: the six words evaluated for all pairs with array operations (readable
  reference). numpy's ``arctan2`` and ``hypot`` round differently from the C library in
  the last bit, so it agrees with :func:`~assembly.dubins.plan_path` to round-off
  (relative 1e-12), not bit for bit.
* ``"numba"`` (default): :func:`dubins_table_kernel`, the scalar algorithm of
  :func:`assembly.dubins.word_segments`, :func:`~assembly.dubins.shortest_path` and
  :func:`~assembly.dubins.plan_path` written out operation for operation. The centre
  distances are taken with Python's own ``math.hypot`` (CPython's correctly rounded
  algorithm, which numba's ``hypot`` does not reproduce in about 0.6 % of the cases), so
  every word, segment length and loop count is bit-identical to ``plan_path`` (tested).

Conventions are those of :mod:`assembly.dubins`: x north, y east, heading psi from north
towards east; ``R`` turns to starboard (dpsi/ds = +1/R), ``L`` to port.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from assembly.dubins import _ANGLE_SNAP_RAD, _TIE_M, TWO_PI, WORDS, DubinsPath

__all__ = ["DubinsTable", "dubins_table", "dubins_table_kernel", "centre_differences_kernel"]

# Turn sign (dpsi/ds * R) of the first and last arc of each word, in WORDS order
# ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL"), and the index of its (first, last) circle
# pair in the centre-difference arrays: 0 = (L, L), 1 = (L, R), 2 = (R, L), 3 = (R, R).
_S1 = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, -1.0])
_S3 = np.array([-1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
_COMBO = np.array([0, 1, 2, 3, 3, 0])
_COMBO_SIGNS = ((-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0))
_CLIMB_TOL_M = 1e-9  # plan_path's tolerance before whole turns are added for the climb


@dataclass(frozen=True)
class DubinsTable:
    """Shortest 3-D Dubins paths of every start to every goal.

    Attributes
    ----------
    word : (N, M) int array, index into :data:`assembly.dubins.WORDS`
    segments_m : (N, M, 3) float array, the three segment lengths (m), whole climb turns
        included in the first
    loops : (N, M) int array, whole turns added to the first arc for the climb
    length_m : (N, M) float array, total length (m), ``sum(segments_m)`` in plan_path's order
    starts_m : (N, 3), start_heading_rad : (N,), goals_m : (M, 3), goal_heading_rad : (M,)
    radius_m : float, or (N,) one per start (a mixed fleet: docs/model.md §8.4)
    """

    word: np.ndarray
    segments_m: np.ndarray
    loops: np.ndarray
    length_m: np.ndarray
    starts_m: np.ndarray
    start_heading_rad: np.ndarray
    goals_m: np.ndarray
    goal_heading_rad: np.ndarray
    radius_m: float | np.ndarray

    def path(self, i: int, k: int) -> DubinsPath:
        """The :class:`DubinsPath` from start i to goal k (0-based), as ``plan_path`` builds it."""
        s = self.segments_m[i, k]
        start = (float(self.starts_m[i, 0]), float(self.starts_m[i, 1]), float(self.start_heading_rad[i]))
        r = float(self.radius_m[i]) if np.ndim(self.radius_m) else self.radius_m
        return DubinsPath(start, WORDS[int(self.word[i, k])], (float(s[0]), float(s[1]), float(s[2])), r,
                          float(self.starts_m[i, 2]), float(self.goals_m[k, 2]), int(self.loops[i, k]))


def _check(starts_m, start_heading_rad, goals_m, goal_heading_rad, radius_m, max_climb_angle_rad):
    a = np.ascontiguousarray(starts_m, dtype=float)
    b = np.ascontiguousarray(goals_m, dtype=float)
    for name, v in (("starts_m", a), ("goals_m", b)):
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: shape {v.shape}; expected finite (N, 3) (x, y, h) positions in metres")
    ha = np.ascontiguousarray(np.broadcast_to(np.asarray(start_heading_rad, dtype=float), (a.shape[0],)))
    hb = np.ascontiguousarray(np.broadcast_to(np.asarray(goal_heading_rad, dtype=float), (b.shape[0],)))
    for name, v in (("start_heading_rad", ha), ("goal_heading_rad", hb)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: NaN/inf; expected finite headings in radians")
    if np.ndim(radius_m):
        r = np.asarray(radius_m, dtype=float)
        if r.shape != (a.shape[0],) or not np.all(np.isfinite(r) & (r > 0.0)):
            raise ValueError(f"radius_m: shape {r.shape} {r.tolist()[:6]}; expected one finite radius > 0 m "
                             f"or {a.shape[0]}, one per start")
    else:
        r = float(radius_m)
        if not math.isfinite(r) or r <= 0.0:
            raise ValueError(f"radius_m = {radius_m!r}; expected a finite turning radius > 0 m")
    g = float(max_climb_angle_rad)
    if not math.isfinite(g) or not 0.0 < g < math.pi / 2:
        raise ValueError(f"max_climb_angle_rad = {max_climb_angle_rad!r}; expected an angle in (0, pi/2)")
    return a, ha, b, hb, r, g


def dubins_table(starts_m, start_heading_rad, goals_m, goal_heading_rad, radius_m: float,
                 max_climb_angle_rad: float, method: str = "numba") -> DubinsTable:
    """Plan the shortest 3-D Dubins path from every start to every goal.

    Parameters
    ----------
    starts_m : (N, 3) array, start positions (x, y, h), m
    start_heading_rad : (N,) array or float, start headings
    goals_m : (M, 3) array, goal positions, m
    goal_heading_rad : (M,) array or float, arrival headings (the formation heading)
    radius_m : float, turning radius, > 0; or (N,), one per start (each start's rows planned at its own)
    max_climb_angle_rad : float, flight-path angle bound in (0, pi/2); whole turns are added
        to the first arc when the planar path is too short for the climb (as ``plan_path``)
    method : "numba" (bit-identical to ``plan_path``) or "numpy" (round-off level)

    Returns
    -------
    DubinsTable
    """
    a, ha, b, hb, r, g = _check(starts_m, start_heading_rad, goals_m, goal_heading_rad, radius_m,
                                max_climb_angle_rad)
    if np.ndim(r):  # a radius per start (a mixed fleet): the rows of each radius as one table
        if method not in ("numba", "numpy"):
            raise ValueError(f"method = {method!r}; expected 'numba' or 'numpy'")
        n = a.shape[0]
        out = None
        for radius in np.unique(r):
            rows = np.flatnonzero(r == radius)
            t = dubins_table(a[rows], ha[rows], b, hb, float(radius), g, method=method)
            parts = (t.word, t.segments_m, t.loops, t.length_m)
            if out is None:
                out = [np.empty((n,) + p.shape[1:], dtype=p.dtype) for p in parts]
            for o, p in zip(out, parts):
                o[rows] = p
        word, seg, loops, length = out
        r = r.copy()
        r.setflags(write=False)
        return DubinsTable(word, seg, loops, length, a, ha, b, hb, r)
    if method == "numba":
        dx, dy = centre_differences_kernel(a, ha, b, hb, r)
        d = np.fromiter(map(math.hypot, dx.ravel().tolist(), dy.ravel().tolist()), dtype=float,
                        count=dx.size).reshape(dx.shape)
        word, seg, loops, length = dubins_table_kernel(a, ha, b, hb, r, g, dx, dy, d)
    elif method == "numpy":
        word, seg, loops, length = _table_numpy(a, ha, b, hb, r, g)
    else:
        raise ValueError(f"method = {method!r}; expected 'numba' or 'numpy'")
    return DubinsTable(word, seg, loops, length, a, ha, b, hb, r)


# ------------------------------------------------------------------------------ numpy
def _ang(a):
    """Turning angle in [0, 2 pi), round-off near 2 pi snapped to 0 (assembly.dubins._ang)."""
    a = np.mod(a, TWO_PI)
    return np.where(a > TWO_PI - _ANGLE_SNAP_RAD, 0.0, a)


def _table_numpy(a, ha, b, hb, r, g):
    n, m = a.shape[0], b.shape[0]
    p0, p1 = ha[:, None], hb[None, :]
    segs = np.full((6, n, m, 3), np.nan)
    for w, word in enumerate(WORDS):
        s1, s3 = _S1[w], _S3[w]
        c1x, c1y = a[:, 0, None] + s1 * r * (-np.sin(p0)), a[:, 1, None] + s1 * r * np.cos(p0)
        c3x, c3y = b[None, :, 0] + s3 * r * (-np.sin(p1)), b[None, :, 1] + s3 * r * np.cos(p1)
        dx, dy = c3x - c1x, c3y - c1y
        d = np.hypot(dx, dy)
        if word[1] == "S":
            if s1 == s3:  # outer tangent; concentric circles: a pure turn
                conc = d < 1e-12 * max(r, 1.0)
                ps = np.where(conc, p0, np.arctan2(dy, dx))
                ls = np.where(conc, 0.0, d)
                ok = np.ones((n, m), bool)
            else:  # inner tangent, exists for d >= 2 R
                ok = d >= 2.0 * r
                ls = np.sqrt(np.maximum(d * d - 4.0 * r * r, 0.0))
                ps = np.arctan2(dy, dx) + np.arctan2(2.0 * s1 * r, ls)
            a1, a3 = _ang(s1 * (ps - p0)), _ang(s3 * (p1 - ps))
            seg = np.stack([a1 * r, ls, a3 * r], axis=-1)
        else:  # CCC: the middle circle, 2 R from both, on the side giving the shorter path
            ok = d <= 4.0 * r
            half = d / 2.0
            hgt = np.sqrt(np.maximum(4.0 * r * r - half * half, 0.0))
            pos = d > 0
            ux = np.where(pos, dx / np.where(pos, d, 1.0), 1.0)
            uy = np.where(pos, dy / np.where(pos, d, 1.0), 0.0)
            seg = None
            for side in (1.0, -1.0):
                c2x, c2y = c1x + ux * half - side * uy * hgt, c1y + uy * half + side * ux * hgt
                w12x, w12y = (c2x - c1x) / (2 * r), (c2y - c1y) / (2 * r)
                w23x, w23y = (c3x - c2x) / (2 * r), (c3y - c2y) / (2 * r)
                q12 = np.arctan2(s1 * w12x, -s1 * w12y)
                q23 = np.arctan2(-s1 * w23x, s1 * w23y)
                cand = np.stack([_ang(s1 * (q12 - p0)) * r, _ang(-s1 * (q23 - q12)) * r,
                                 _ang(s3 * (p1 - q23)) * r], axis=-1)
                if seg is None:
                    seg = cand
                else:
                    better = cand.sum(-1) < seg.sum(-1) - _TIE_M
                    seg = np.where(better[..., None], cand, seg)
        segs[w] = np.where(ok[..., None], seg, np.nan)
    total = segs.sum(-1)  # NaN where infeasible
    word = np.zeros((n, m), dtype=np.int64)
    best = total[0]  # LSL always exists
    for w in range(1, 6):
        better = np.isfinite(total[w]) & (total[w] < best - _TIE_M)
        word = np.where(better, w, word)
        best = np.where(better, total[w], best)
    seg = np.take_along_axis(segs, word[None, ..., None], axis=0)[0]
    dh = np.abs(b[None, :, 2] - a[:, None, 2])
    need = dh / math.tan(g)
    short = need > best + _CLIMB_TOL_M
    loops = np.where(short, np.ceil((need - best) / (TWO_PI * r)), 0.0).astype(np.int64)
    seg[..., 0] = seg[..., 0] + loops * TWO_PI * r
    return word, seg, loops, seg.sum(-1)


# ------------------------------------------------------------------------------ numba
@numba.njit(cache=True)
def centre_differences_kernel(a, ha, b, hb, r):
    """Centre of goal circle minus centre of start circle, (N, M, 4) each for dx and dy,
    for the (first, last) circle pairs (L, L), (L, R), (R, L), (R, R)."""
    n, m = a.shape[0], b.shape[0]
    dx = np.empty((n, m, 4))
    dy = np.empty((n, m, 4))
    for i in range(n):
        for k in range(m):
            for c in range(4):
                s1 = -1.0 if c < 2 else 1.0
                s3 = -1.0 if c % 2 == 0 else 1.0
                c1x = a[i, 0] + s1 * r * (-math.sin(ha[i]))
                c1y = a[i, 1] + s1 * r * math.cos(ha[i])
                c3x = b[k, 0] + s3 * r * (-math.sin(hb[k]))
                c3y = b[k, 1] + s3 * r * math.cos(hb[k])
                dx[i, k, c] = c3x - c1x
                dy[i, k, c] = c3y - c1y
    return dx, dy


@numba.njit(cache=True)
def _ang_scalar(a):
    a = a % TWO_PI
    return 0.0 if a > TWO_PI - _ANGLE_SNAP_RAD else a


@numba.njit(cache=True)
def _word_kernel(w, x0, y0, p0, x1, y1, p1, r, dx, dy, d, out):
    """Segments of word w into out[0:3]; False if infeasible (assembly.dubins.word_segments)."""
    s1 = -1.0 if (w == 0 or w == 1 or w == 5) else 1.0
    s3 = -1.0 if (w == 0 or w == 2 or w == 5) else 1.0
    if w < 4:
        if s1 == s3:
            if d < 1e-12 * max(r, 1.0):
                ps, ls = p0, 0.0
            else:
                ps, ls = math.atan2(dy, dx), d
        else:
            if d < 2.0 * r:
                return False
            ls = math.sqrt(max(d * d - 4.0 * r * r, 0.0))
            ps = math.atan2(dy, dx) + math.atan2(2.0 * s1 * r, ls)
        out[0] = _ang_scalar(s1 * (ps - p0)) * r
        out[1] = ls
        out[2] = _ang_scalar(s3 * (p1 - ps)) * r
        return True
    if d > 4.0 * r:
        return False
    c1x = x0 + s1 * r * (-math.sin(p0))
    c1y = y0 + s1 * r * math.cos(p0)
    c3x = x1 + s3 * r * (-math.sin(p1))
    c3y = y1 + s3 * r * math.cos(p1)
    half = d / 2.0
    hgt = math.sqrt(max(4.0 * r * r - half * half, 0.0))
    if d > 0:
        ux, uy = dx / d, dy / d
    else:
        ux, uy = 1.0, 0.0
    found = False
    b0 = b1 = b2 = 0.0
    for side in (1.0, -1.0):
        c2x = c1x + ux * half - side * uy * hgt
        c2y = c1y + uy * half + side * ux * hgt
        w12x, w12y = (c2x - c1x) / (2 * r), (c2y - c1y) / (2 * r)
        w23x, w23y = (c3x - c2x) / (2 * r), (c3y - c2y) / (2 * r)
        q12 = math.atan2(s1 * w12x, -s1 * w12y)
        q23 = math.atan2(-s1 * w23x, s1 * w23y)
        e0 = _ang_scalar(s1 * (q12 - p0)) * r
        e1 = _ang_scalar(-s1 * (q23 - q12)) * r
        e2 = _ang_scalar(s3 * (p1 - q23)) * r
        if not found or 0.0 + e0 + e1 + e2 < 0.0 + b0 + b1 + b2 - _TIE_M:
            b0, b1, b2 = e0, e1, e2
            found = True
    out[0], out[1], out[2] = b0, b1, b2
    return True


@numba.njit(cache=True)
def dubins_table_kernel(a, ha, b, hb, r, g, dx, dy, d):
    """Word, segments, loops and length of every pair (the scalar plan_path, bit for bit).

    ``dx, dy, d`` are the (N, M, 4) centre differences and distances of
    :func:`centre_differences_kernel` (``d`` from Python's ``math.hypot``); word w uses the
    circle pair ``_COMBO[w]``.
    """
    n, m = a.shape[0], b.shape[0]
    word = np.zeros((n, m), dtype=np.int64)
    seg = np.zeros((n, m, 3))
    loops = np.zeros((n, m), dtype=np.int64)
    length = np.zeros((n, m))
    tan_g = math.tan(g)
    cur = np.empty(3)
    best = np.empty(3)
    for i in range(n):
        for k in range(m):
            have = False
            bw = 0
            for w in range(6):
                c = 0 if (w == 0 or w == 5) else (1 if w == 1 else (2 if w == 2 else 3))
                if not _word_kernel(w, a[i, 0], a[i, 1], ha[i], b[k, 0], b[k, 1], hb[k], r,
                                    dx[i, k, c], dy[i, k, c], d[i, k, c], cur):
                    continue
                if not have or 0.0 + cur[0] + cur[1] + cur[2] < 0.0 + best[0] + best[1] + best[2] - _TIE_M:
                    best[0] = cur[0]  # not best[:] = cur: numba's slice assignment compiles its error
                    best[1] = cur[1]  # messages' string code, a quarter of this kernel's compile time
                    best[2] = cur[2]
                    bw = w
                    have = True
            total = 0.0 + best[0] + best[1] + best[2]
            dh = abs(b[k, 2] - a[i, 2])
            need = dh / tan_g
            lp = 0
            if need > total + _CLIMB_TOL_M:
                lp = math.ceil((need - total) / (TWO_PI * r))
            s0 = best[0] + lp * TWO_PI * r
            word[i, k] = bw
            seg[i, k, 0] = s0
            seg[i, k, 1] = best[1]
            seg[i, k, 2] = best[2]
            loops[i, k] = lp
            length[i, k] = 0.0 + s0 + best[1] + best[2]
    return word, seg, loops, length
