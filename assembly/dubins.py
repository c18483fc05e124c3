"""Dubins paths (Section 3.3): shortest curvature-bounded paths between two poses.

Conventions
-----------
A pose is ``(x, y, psi)``: x north (m), y east (m), heading psi (rad) measured from +x
towards +y, the paper's psi. Motion along a path is ``dx/ds = cos psi, dy/ds = sin psi``.

Seen from above on a map (north up, east right) psi grows clockwise, so:

* ``R`` is a turn to starboard, ``dpsi/ds = +1/R`` (bank phi > 0). An aircraft heading north
  (psi = 0) that turns R moves towards +y (east); the centre of its turn is at
  ``p + R (-sin psi, cos psi)``.
* ``L`` is a turn to port, ``dpsi/ds = -1/R`` (bank phi < 0); centre ``p - R (-sin psi, cos psi)``.
* ``S`` is straight.

(In the mathematician's right-handed (x, y) plane the same paths read with L and R swapped;
the formulas below are written directly in this convention.)

The turning radius comes from speed and bank limit, ``R = V^2 / (g tan phi_max)``
(a level coordinated turn, :func:`turn_radius_m`). Altitude changes linearly with arc length
at a flight-path angle bounded by ``max_climb_angle_rad``; when the horizontal path is too
short for the climb, whole turns are added to the first arc (:func:`plan_path`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simbase.units import G0_MPS2

__all__ = [
    "WORDS", "TURN_SIGN", "TWO_PI", "RADIUS_SPEED_MPS", "RADIUS_MARGIN", "wrap_angle", "turn_radius_m",
    "planning_radius_m", "DubinsPath", "word_segments", "candidate_paths", "shortest_path", "plan_path",
    "Crossing", "path_crossings", "Approach", "closest_approach", "paths_conflict",
]

WORDS: tuple[str, ...] = ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")
TURN_SIGN = {"L": -1.0, "S": 0.0, "R": 1.0}  # dpsi/ds * R for each segment kind
TWO_PI = 2.0 * math.pi
_ANGLE_SNAP_RAD = 1e-10  # an arc within this of 2 pi is a zero arc (round-off of mod)
_TIE_M = 1e-9  # words whose lengths differ by less than this are equally short (first in WORDS wins)

# Choice (the paper gives no radius): plan with R = V^2/(g tan phi_max) at the Table 1 speed,
# 150 m/s, the speed flown during point assembly (30 deg bank: R = 3974 m). Larger radii
# (e.g. sized for V_max = 170 m/s) make the paper's no-crossing allocation infeasible on the
# Table 1 start; the path follower's own bank limit (40 deg) leaves room to fly these arcs
# at up to 170 m/s (36.6 deg) with corrections.
RADIUS_SPEED_MPS = 150.0
RADIUS_MARGIN = 1.0


def wrap_angle(a):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a, dtype=float) + math.pi) % TWO_PI - math.pi


def turn_radius_m(speed_mps: float, bank_limit_rad: float) -> float:
    """Radius of a level coordinated turn, ``R = V^2 / (g tan phi)``, in metres.

    Raises
    ------
    ValueError
        If the speed is not positive or the bank is not in (0, pi/2).
    """
    v, phi = float(speed_mps), float(bank_limit_rad)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"speed_mps = {speed_mps!r}; expected a finite speed > 0 m/s")
    if not math.isfinite(phi) or not 0.0 < phi < math.pi / 2:
        raise ValueError(f"bank_limit_rad = {bank_limit_rad!r}; expected a bank in (0, pi/2) rad")
    return v * v / (G0_MPS2 * math.tan(phi))


def planning_radius_m(bank_limit_rad: float, speed_mps: float = RADIUS_SPEED_MPS,
                      margin: float = RADIUS_MARGIN) -> float:
    """The radius the planner uses: ``margin * turn_radius_m(speed_mps, bank_limit_rad)``."""
    if not math.isfinite(margin) or margin < 1.0:
        raise ValueError(f"margin = {margin!r}; expected a factor >= 1")
    return margin * turn_radius_m(speed_mps, bank_limit_rad)


def _check_pose(pose, name: str) -> tuple[float, float, float]:
    p = np.asarray(pose, dtype=float).reshape(-1)
    if p.shape != (3,):
        raise ValueError(f"{name} = {pose!r}; expected a pose (x_m, y_m, heading_rad)")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} = {pose!r}; expected finite numbers (x_m, y_m, heading_rad), got NaN/inf")
    return float(p[0]), float(p[1]), float(p[2])


def _check_radius(radius_m) -> float:
    r = float(radius_m)
    if not math.isfinite(r) or r <= 0.0:
        raise ValueError(f"radius_m = {radius_m!r}; expected a finite turning radius > 0 m")
    return r


def _advance(x, y, psi, kind: str, length, radius: float):
    """Pose after ``length`` (m, scalar or array) of one segment from (x, y, psi)."""
    sigma = TURN_SIGN[kind]
    if sigma == 0.0:
        return x + length * np.cos(psi), y + length * np.sin(psi), psi + 0.0 * length
    psi1 = psi + sigma * length / radius
    return (x + sigma * radius * (np.sin(psi1) - np.sin(psi)),
            y + sigma * radius * (np.cos(psi) - np.cos(psi1)), psi1)


@dataclass(frozen=True)
class DubinsPath:
    """A Dubins path: three segments of the given kinds flown from ``start``.

    Attributes
    ----------
    start : (x_m, y_m, heading_rad)
    word : str
        One of :data:`WORDS`.
    segment_lengths_m : (3,) tuple of float
        Arc lengths of the three segments (m); the first may include whole added turns.
    radius_m : float
    h_start_m, h_goal_m : float
        Altitudes at the two ends; altitude is linear in arc length.
    loops : int
        Whole turns added to the first arc to make the climb feasible (0 normally).
    """

    start: tuple[float, float, float]
    word: str
    segment_lengths_m: tuple[float, float, float]
    radius_m: float
    h_start_m: float = 0.0
    h_goal_m: float = 0.0
    loops: int = 0

    @property
    def length(self) -> float:
        """Total arc length, m."""
        return float(sum(self.segment_lengths_m))

    @property
    def segments(self) -> tuple[tuple[str, float], ...]:
        """``((kind, length_m), ...)`` with kind in 'L', 'S', 'R'."""
        return tuple(zip(self.word, self.segment_lengths_m))

    @property
    def flight_path_angle_rad(self) -> float:
        """Constant flight-path angle of the altitude profile."""
        if self.length <= 0.0:
            return 0.0
        return math.atan2(self.h_goal_m - self.h_start_m, self.length)

    def _knots(self):
        """Poses at the start of each segment and at the end, (4, 3)."""
        x, y, psi = self.start
        out = [(x, y, psi)]
        for kind, ell in self.segments:
            x, y, psi = _advance(x, y, psi, kind, ell, self.radius_m)
            out.append((float(x), float(y), float(psi)))
        return np.array(out)

    @property
    def end(self) -> tuple[float, float, float]:
        """Pose at the end of the path, heading wrapped to [-pi, pi)."""
        x, y, psi = self._knots()[-1]
        return float(x), float(y), float(wrap_angle(psi))

    def pose_at(self, s_m, extrapolate: bool = False) -> np.ndarray:
        """Pose(s) at arc length(s) ``s_m``.

        Parameters
        ----------
        s_m : float or (M,) array
            Arc length from the start, m. Values are clipped to [0, length] unless
            ``extrapolate`` is true.
        extrapolate : bool
            s > length continues straight along the final heading (the loose formation
            flies on); s < 0 is still clipped to 0.

        Returns
        -------
        (M, 3) array of (x_m, y_m, heading_rad), heading wrapped to [-pi, pi)
            (shape (3,) for a scalar ``s_m``).
        """
        scalar = np.ndim(s_m) == 0
        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        if not np.all(np.isfinite(s)):
            raise ValueError("s_m contains NaN/inf; expected arc lengths in metres")
        total = self.length
        s = np.clip(s, 0.0, None if extrapolate else total)
        knots = self._knots()
        bounds = np.cumsum((0.0,) + self.segment_lengths_m)
        out = np.empty((s.size, 3))
        seg = np.clip(np.searchsorted(bounds, s, side="right") - 1, 0, 2)
        for k, kind in enumerate(self.word):
            sel = seg == k
            if sel.any():
                ds = np.clip(s[sel] - bounds[k], 0.0, self.segment_lengths_m[k])
                x, y, psi = _advance(knots[k, 0], knots[k, 1], knots[k, 2], kind, ds, self.radius_m)
                out[sel] = np.column_stack([x, y, psi])
        beyond = s > total
        if beyond.any():
            xe, ye, pe = knots[-1]
            d = s[beyond] - total
            out[beyond] = np.column_stack([xe + d * math.cos(pe), ye + d * math.sin(pe), np.full(d.size, pe)])
        out[:, 2] = wrap_angle(out[:, 2])
        return out[0] if scalar else out

    def altitude_at(self, s_m) -> np.ndarray:
        """Altitude (m) at arc length(s) ``s_m``; constant beyond the ends."""
        s = np.asarray(s_m, dtype=float)
        if self.length <= 0.0:
            return np.full(s.shape, self.h_goal_m)
        frac = np.clip(s / self.length, 0.0, 1.0)
        return self.h_start_m + (self.h_goal_m - self.h_start_m) * frac

    def curvature_at(self, s_m) -> np.ndarray:
        """Signed curvature (1/m) at arc length(s): +1/R on R arcs, -1/R on L arcs, 0 on S."""
        s = np.clip(np.asarray(s_m, dtype=float), 0.0, self.length)
        bounds = np.cumsum((0.0,) + self.segment_lengths_m)
        seg = np.clip(np.searchsorted(bounds, s, side="right") - 1, 0, 2)
        kappa = np.array([TURN_SIGN[k] / self.radius_m for k in self.word])
        return kappa[seg]

    def arc_lengths(self, step_m: float) -> np.ndarray:
        """Uniform arc lengths from 0 to length inclusive, spacing at most ``step_m``."""
        step = float(step_m)
        if not math.isfinite(step) or step <= 0.0:
            raise ValueError(f"step_m = {step_m!r}; expected a sampling step > 0 m")
        n = max(1, math.ceil(self.length / step))
        return np.linspace(0.0, self.length, n + 1)

    def sample(self, step_m: float) -> np.ndarray:
        """Poses every ``step_m`` or less, both ends included: (M, 3) rows (x_m, y_m, heading_rad)."""
        return self.pose_at(self.arc_lengths(step_m))


def _ang(a: float) -> float:
    """An arc's turning angle in [0, 2 pi), with round-off near 2 pi snapped to 0."""
    a = a % TWO_PI
    return 0.0 if a > TWO_PI - _ANGLE_SNAP_RAD else a


def _centre(x, y, psi, sigma, r):
    return x + sigma * r * (-math.sin(psi)), y + sigma * r * math.cos(psi)


def word_segments(start, goal, radius_m: float, word: str):
    """Segment lengths (m) of the given word from start to goal, or None if infeasible.

    For CCC words the shorter of the two possible middle circles is taken.
    """
    x0, y0, p0 = start
    x1, y1, p1 = goal
    r = radius_m
    s1, s3 = TURN_SIGN[word[0]], TURN_SIGN[word[2]]
    c1 = _centre(x0, y0, p0, s1, r)
    c3 = _centre(x1, y1, p1, s3, r)
    dx, dy = c3[0] - c1[0], c3[1] - c1[1]
    d = math.hypot(dx, dy)
    if word[1] == "S":
        if s1 == s3:  # outer tangent: the straight is parallel to c1 -> c3
            if d < 1e-12 * max(r, 1.0):
                ps, ls = p0, 0.0  # concentric circles: the straight has no direction; pure turn
            else:
                ps, ls = math.atan2(dy, dx), d
        else:  # inner tangent: c3 - c1 = L u(ps) - 2 s1 R n(ps)
            if d < 2.0 * r:
                return None
            ls = math.sqrt(max(d * d - 4.0 * r * r, 0.0))
            ps = math.atan2(dy, dx) + math.atan2(2.0 * s1 * r, ls)
        a1 = _ang(s1 * (ps - p0))
        a3 = _ang(s3 * (p1 - ps))
        return (a1 * r, ls, a3 * r)
    # CCC: the middle circle touches both, its centre 2R from each.
    if d > 4.0 * r:
        return None
    best = None
    half = d / 2.0
    hgt = math.sqrt(max(4.0 * r * r - half * half, 0.0))
    ux, uy = (dx / d, dy / d) if d > 0 else (1.0, 0.0)
    for side in (1.0, -1.0):
        c2 = (c1[0] + ux * half - side * uy * hgt, c1[1] + uy * half + side * ux * hgt)
        w12 = ((c2[0] - c1[0]) / (2 * r), (c2[1] - c1[1]) / (2 * r))
        w23 = ((c3[0] - c2[0]) / (2 * r), (c3[1] - c2[1]) / (2 * r))
        # Heading at the tangency points, from p = c - sigma R n(psi) with n = (-sin, cos):
        # leaving circle 1 at c1 + R w12: n = -s1 w12; leaving circle 2 at c2 + R w23: n = s1 w23.
        q12 = math.atan2(s1 * w12[0], -s1 * w12[1])
        q23 = math.atan2(-s1 * w23[0], s1 * w23[1])
        a1 = _ang(s1 * (q12 - p0))
        a2 = _ang(-s1 * (q23 - q12))
        a3 = _ang(s3 * (p1 - q23))
        seg = (a1 * r, a2 * r, a3 * r)
        if best is None or sum(seg) < sum(best) - _TIE_M:
            best = seg
    return best


def candidate_paths(start, goal, radius_m: float) -> dict[str, DubinsPath | None]:
    """All six words from ``start`` to ``goal``: word -> path (None where infeasible)."""
    st = _check_pose(start, "start")
    gl = _check_pose(goal, "goal")
    r = _check_radius(radius_m)
    out = {}
    for w in WORDS:
        seg = word_segments(st, gl, r, w)
        out[w] = None if seg is None else DubinsPath(st, w, seg, r)
    return out


def shortest_path(start, goal, radius_m: float) -> DubinsPath:
    """The shortest Dubins path from ``start`` to ``goal`` (planar).

    Parameters
    ----------
    start, goal : (x_m, y_m, heading_rad)
        Poses; heading from +x (north) towards +y (east).
    radius_m : float
        Minimum turning radius, > 0.

    Returns
    -------
    DubinsPath
        All six words are evaluated; ties go to the first in :data:`WORDS`.
    """
    best = None
    for path in candidate_paths(start, goal, radius_m).values():
        if path is not None and (best is None or path.length < best.length - _TIE_M):
            best = path
    assert best is not None  # LSL and RSR always exist
    return best


def plan_path(start_m, start_heading_rad: float, goal_m, goal_heading_rad: float,
              radius_m: float, max_climb_angle_rad: float) -> DubinsPath:
    """A 3-D Dubins path: the planar shortest path plus a linear altitude profile.

    Parameters
    ----------
    start_m, goal_m : (3,) arrays (x, y, h), m
    start_heading_rad, goal_heading_rad : float
    radius_m : float
    max_climb_angle_rad : float
        Bound on the flight-path angle, in (0, pi/2). If the planar path is too short for the
        altitude change, whole turns are added to the first arc (which returns to the same
        pose) until ``|dh| <= length * tan(max_climb_angle)``.
    """
    a = np.asarray(start_m, dtype=float).reshape(-1)
    b = np.asarray(goal_m, dtype=float).reshape(-1)
    for name, v in (("start_m", a), ("goal_m", b)):
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} = {v!r}; expected a finite (x, y, h) position in metres")
    g = float(max_climb_angle_rad)
    if not math.isfinite(g) or not 0.0 < g < math.pi / 2:
        raise ValueError(f"max_climb_angle_rad = {max_climb_angle_rad!r}; expected an angle in (0, pi/2)")
    p = shortest_path((a[0], a[1], start_heading_rad), (b[0], b[1], goal_heading_rad), radius_m)
    dh = abs(b[2] - a[2])
    need = dh / math.tan(g)
    loops = 0
    if need > p.length + 1e-9:
        loops = math.ceil((need - p.length) / (TWO_PI * p.radius_m))
    seg = (p.segment_lengths_m[0] + loops * TWO_PI * p.radius_m,) + p.segment_lengths_m[1:]
    return DubinsPath(p.start, p.word, seg, p.radius_m, float(a[2]), float(b[2]), loops)


# ------------------------------------------------------------------ conflicts between paths
def _segments_intersect(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Boolean (Ma-1, Mb-1): does segment i of polyline a properly cross segment j of b."""
    p, r = a[:-1, None, :2], (a[1:] - a[:-1])[:, None, :2]
    q, s = b[None, :-1, :2], (b[1:] - b[:-1])[None, :, :2]
    rxs = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / rxs
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / rxs
    return (np.abs(rxs) > 1e-12) & (t >= 0) & (t < 1) & (u >= 0) & (u < 1)


@dataclass(frozen=True)
class Crossing:
    """Where two planned paths cross in the plane: arc lengths on each and the point."""

    s_a_m: float
    s_b_m: float
    x_m: float
    y_m: float


def path_crossings(path_a: DubinsPath, path_b: DubinsPath, step_m: float = 50.0) -> list[Crossing]:
    """All planar crossings of two paths, found on polylines sampled every ``step_m``.

    The polyline of an arc of radius R deviates from it by at most step^2 / (8 R)
    (0.06 m for 50 m steps on a 5 km radius), so crossings are located to that accuracy.
    """
    sa, sb = path_a.arc_lengths(step_m), path_b.arc_lengths(step_m)
    a, b = path_a.pose_at(sa), path_b.pose_at(sb)
    lo = np.maximum(a[:, :2].min(0), b[:, :2].min(0))
    hi = np.minimum(a[:, :2].max(0), b[:, :2].max(0))
    if np.any(lo > hi):
        return []
    hit = _segments_intersect(a, b)
    out = []
    for i, j in zip(*np.nonzero(hit)):
        r, s, qp = a[i + 1, :2] - a[i, :2], b[j + 1, :2] - b[j, :2], b[j, :2] - a[i, :2]
        rxs = r[0] * s[1] - r[1] * s[0]
        t = (qp[0] * s[1] - qp[1] * s[0]) / rxs
        u = (qp[0] * r[1] - qp[1] * r[0]) / rxs
        pt = a[i, :2] + t * r
        out.append(Crossing(float(sa[i] + t * (sa[i + 1] - sa[i])), float(sb[j] + u * (sb[j + 1] - sb[j])),
                            float(pt[0]), float(pt[1])))
    return out


@dataclass(frozen=True)
class Approach:
    """Closest approach of two aircraft flying their paths at constant speeds."""

    distance_m: float  # 3-D distance at the closest approach
    t_s: float  # time of it from the start of both paths
    position_a_m: tuple[float, float, float]
    position_b_m: tuple[float, float, float]


def closest_approach(path_a: DubinsPath, path_b: DubinsPath, speed_a_mps: float, speed_b_mps: float,
                     dt_s: float = 0.5, horizon_s: float | None = None) -> Approach:
    """Minimum distance at the same time when both fly their paths at constant speeds.

    After its path ends an aircraft flies on straight along its final heading (the loose
    formation flies on at the formation heading). ``horizon_s`` defaults to the later arrival.
    """
    va, vb = float(speed_a_mps), float(speed_b_mps)
    if not (math.isfinite(va) and va > 0 and math.isfinite(vb) and vb > 0):
        raise ValueError(f"speeds = ({speed_a_mps!r}, {speed_b_mps!r}); expected speeds > 0 m/s")
    T = max(path_a.length / va, path_b.length / vb) if horizon_s is None else float(horizon_s)
    t = np.linspace(0.0, T, max(2, math.ceil(T / dt_s) + 1))
    pa = path_a.pose_at(va * t, extrapolate=True)
    pb = path_b.pose_at(vb * t, extrapolate=True)
    ha, hb = path_a.altitude_at(va * t), path_b.altitude_at(vb * t)
    d = np.sqrt((pa[:, 0] - pb[:, 0]) ** 2 + (pa[:, 1] - pb[:, 1]) ** 2 + (ha - hb) ** 2)
    k = int(np.argmin(d))
    return Approach(float(d[k]), float(t[k]), (float(pa[k, 0]), float(pa[k, 1]), float(ha[k])),
                    (float(pb[k, 0]), float(pb[k, 1]), float(hb[k])))


def paths_conflict(path_a: DubinsPath, path_b: DubinsPath, speed_a_mps: float, speed_b_mps: float,
                   min_separation_m: float, step_m: float = 50.0) -> bool:
    """True if the paths cross in the plane AND the aircraft come closer than
    ``min_separation_m`` at the same time when flown at the given speeds."""
    if not path_crossings(path_a, path_b, step_m):
        return False
    return closest_approach(path_a, path_b, speed_a_mps, speed_b_mps).distance_m < float(min_separation_m)
