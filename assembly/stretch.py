"""Path stretching for time-coordinated arrival: detour paths through a waypoint (docs/model.md §8.6).

The time-coordinated arrival law of docs/model.md §9.1 gives every aircraft the common
time-to-go ``T* = max(L_max / V_max, min(L_max / V_plan, L_min / V_min))`` and the speed
``V_i = clip(L_i / T*, V_min, V_max)``. It coordinates the arrivals only while every path
can be flown in one window, ``L_min / V_min >= L_max / V_max``; a fleet whose paths differ
by more than ``V_max / V_min`` (1.31 for the A4's 130-170 m/s) arrives spread out, the
nearest aircraft flying on at V_min long before the farthest arrive. Generated fleets of
20 or 50 aircraft have length ratios of 3 and more.

Stretching at planning time removes the limit. With ``V_plan = (V_min + V_max) / 2`` every
path shorter than the target

    L_target = min( L_max,  (1 + margin) L_max V_min / V_plan )

is replaced by a :class:`DetourPath`: the shortest Dubins path from the start to a waypoint W
and the shortest Dubins path from W to the assembly point, through W at the heading that makes
the sum shortest. Then ``L_min / V_min >= (1 + margin) L_max / V_plan > L_max / V_plan``, so
T* = L_max / V_plan, and every aircraft flies ``L_i / T*`` in ``[(1 + margin) V_min, V_plan]``:
constant-speed arrivals coincide, and the margin is the speed left to slow down.

W is searched on a square grid about the original path's middle point M (W = M gives back the
original length, a sub-path of a shortest Dubins path being shortest). A turn radius of 4 km
against paths of 10-40 km makes the length jump by whole turns where W comes abeam of either
end, so no single line of waypoints reaches every target; the grid does. Of the grid points
whose length lies in [L_target, L_max], those nearest the target are refined by bisection on
the segment M -> W to the target length; the one whose path crosses the fewest other paths
in the plane (the allocation's no-crossing rule, Section 3.3 of the paper) is taken, ties to
the one on its target, then to the waypoint nearest M. The paths are stretched shortest first,
each checked against the others as stretched so far.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from assembly.crossings import first_crossing, polyline
from assembly.dubins import DubinsPath, shortest_path
from assembly.dubins_table import dubins_table

__all__ = ["STRETCH_METHODS", "DetourPath", "detour_path", "stretch_target_m", "StretchResult",
           "stretch_paths"]

STRETCH_METHODS = ("none", "detour")


@dataclass(frozen=True)
class DetourPath:
    """Two planar Dubins paths flown one after the other, with one linear altitude profile.

    Same interface as :class:`assembly.dubins.DubinsPath` (``length``, ``start``, ``end``,
    ``pose_at``, ``altitude_at``, ``curvature_at``, ``arc_lengths``, ``sample``,
    ``flight_path_angle_rad``, ``h_start_m``, ``h_goal_m``, ``word``, ``segment_lengths_m``,
    ``radius_m``, ``loops``), so the path follower, the crossing check and the strategic
    prediction take either.

    Attributes
    ----------
    first : DubinsPath, start -> waypoint W (planar: its altitudes are not used)
    second : DubinsPath, W -> goal (planar); ``second.start`` is W with its heading
    h_start_m, h_goal_m : float, altitudes at the ends (m); linear in the total arc length
    detour_m : float, distance of W from the original path's middle point, m
    """

    first: DubinsPath
    second: DubinsPath
    h_start_m: float
    h_goal_m: float
    detour_m: float = 0.0

    @property
    def length(self) -> float:
        """Total arc length, m."""
        return self.first.length + self.second.length

    @property
    def start(self) -> tuple[float, float, float]:
        """Start pose (x_m, y_m, heading_rad)."""
        return self.first.start

    @property
    def end(self) -> tuple[float, float, float]:
        """End pose, heading wrapped to [-pi, pi)."""
        return self.second.end

    @property
    def waypoint(self) -> tuple[float, float, float]:
        """The pose W at which the two paths meet."""
        return self.second.start

    @property
    def word(self) -> str:
        """The two words, ``"LSR+RSL"``."""
        return f"{self.first.word}+{self.second.word}"

    @property
    def segment_lengths_m(self) -> tuple[float, ...]:
        """The six segment lengths (m), first path's then second's."""
        return tuple(self.first.segment_lengths_m) + tuple(self.second.segment_lengths_m)

    @property
    def radius_m(self) -> float:
        """Turning radius (m), the same on both paths."""
        return self.first.radius_m

    @property
    def loops(self) -> int:
        """Whole turns added for the climb (0: the detour is longer than the original path)."""
        return self.first.loops + self.second.loops

    @property
    def flight_path_angle_rad(self) -> float:
        """Constant flight-path angle of the altitude profile, rad."""
        return math.atan2(self.h_goal_m - self.h_start_m, self.length) if self.length > 0.0 else 0.0

    def pose_at(self, s_m, extrapolate: bool = False) -> np.ndarray:
        """Pose(s) (x_m, y_m, heading_rad) at arc length(s) ``s_m``: (M, 3), or (3,) for a scalar.

        As :meth:`assembly.dubins.DubinsPath.pose_at`: clipped to [0, length], or beyond the
        end straight on along the final heading if ``extrapolate``.
        """
        scalar = np.ndim(s_m) == 0
        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        if not np.all(np.isfinite(s)):
            raise ValueError("s_m contains NaN/inf; expected arc lengths in metres")
        s = np.clip(s, 0.0, None if extrapolate else self.length)
        L1 = self.first.length
        out = np.empty((s.size, 3))
        on1 = s <= L1
        if on1.any():
            out[on1] = self.first.pose_at(s[on1])
        if (~on1).any():
            out[~on1] = self.second.pose_at(s[~on1] - L1, extrapolate=extrapolate)
        return out[0] if scalar else out

    def altitude_at(self, s_m) -> np.ndarray:
        """Altitude (m) at arc length(s) ``s_m``.

        Linear from h_start_m to h_goal_m; constant beyond the ends.
        """
        s = np.asarray(s_m, dtype=float)
        if self.length <= 0.0:
            return np.full(s.shape, self.h_goal_m)
        return self.h_start_m + (self.h_goal_m - self.h_start_m) * np.clip(s / self.length, 0.0, 1.0)

    def curvature_at(self, s_m) -> np.ndarray:
        """Signed curvature (1/m) at arc length(s): +1/R on R arcs, -1/R on L arcs, 0 on S."""
        s = np.clip(np.asarray(s_m, dtype=float), 0.0, self.length)
        L1 = self.first.length
        return np.where(s <= L1, self.first.curvature_at(np.minimum(s, L1)),
                        self.second.curvature_at(np.maximum(s - L1, 0.0)))

    def arc_lengths(self, step_m: float) -> np.ndarray:
        """Uniform arc lengths from 0 to length inclusive, spacing at most ``step_m`` (m)."""
        step = float(step_m)
        if not math.isfinite(step) or step <= 0.0:
            raise ValueError(f"step_m = {step_m!r}; expected a sampling step > 0 m")
        return np.linspace(0.0, self.length, max(1, math.ceil(self.length / step)) + 1)

    def sample(self, step_m: float) -> np.ndarray:
        """Poses every ``step_m`` or less, both ends included: (M, 3) rows (x_m, y_m, heading_rad)."""
        return self.pose_at(self.arc_lengths(step_m))


def detour_path(path: DubinsPath, waypoint_xy_m, heading_rad: float) -> DetourPath:
    """The detour of ``path`` through the waypoint W = ``waypoint_xy_m`` (x, y), m, flown through W
    at ``heading_rad``.

    Both legs are planar shortest Dubins paths of the path's radius; the altitude runs linearly
    from ``path.h_start_m`` to ``path.h_goal_m`` over the whole length. ``detour_m`` of the
    result is W's distance from the path's point at its mid arc length.
    """
    wx, wy = (float(v) for v in np.asarray(waypoint_xy_m, dtype=float).reshape(2))
    w = (wx, wy, float(heading_rad))
    sx, sy, spsi = path.start
    gx, gy, gpsi = path.end
    r = path.radius_m
    first = shortest_path((sx, sy, spsi), w, r)
    second = shortest_path(w, (gx, gy, gpsi), r)
    mx, my, _ = np.asarray(path.pose_at(0.5 * path.length)).reshape(-1)
    return DetourPath(first, second, float(path.h_start_m), float(path.h_goal_m),
                      math.hypot(wx - mx, wy - my))


def stretch_target_m(lengths_m: np.ndarray, V_min: float, V_max: float, margin: float) -> float:
    """The length every path must reach, ``min(L_max, (1 + margin) L_max V_min / V_plan)`` (m),
    V_plan = (V_min + V_max) / 2 (the planning speed of docs/model.md §9.1)."""
    L_max = float(np.max(lengths_m))
    v_plan = 0.5 * (V_min + V_max)
    return min(L_max, (1.0 + float(margin)) * L_max * V_min / v_plan)


def _through(path: DubinsPath, W_xy: np.ndarray, headings_rad: np.ndarray) -> np.ndarray:
    """Lengths (P, H) of the detours through the waypoints ``W_xy`` (P, 2) at every heading
    ``headings_rad`` (H,): the shortest Dubins length start -> W plus W -> goal (the numba table of
    :func:`assembly.dubins_table.dubins_table`, bit-identical to :func:`assembly.dubins.shortest_path`)."""
    npt, nh = W_xy.shape[0], headings_rad.size
    W = np.column_stack([np.repeat(W_xy[:, 0], nh), np.repeat(W_xy[:, 1], nh), np.zeros(npt * nh)])
    hw = np.tile(headings_rad, npt)
    sx, sy, spsi = path.start
    gx, gy, gpsi = path.end
    r, flat = path.radius_m, 0.25 * math.pi  # planar legs (equal altitudes): the climb bound never binds
    first = dubins_table(np.array([[sx, sy, 0.0]]), np.array([spsi]), W, hw, r, flat).length_m[0]
    second = dubins_table(W, hw, np.array([[gx, gy, 0.0]]), np.array([gpsi]), r, flat).length_m[:, 0]
    return (first + second).reshape(npt, nh)


def _shortest_through(path, W_xy, heads):
    """For each waypoint (P, 2): the shortest detour's length (P,) and its heading at W (P,)."""
    Lw = _through(path, W_xy, heads)
    k = np.argmin(Lw, axis=1)
    return Lw[np.arange(W_xy.shape[0]), k], heads[k]


class _WaypointGrid:
    """The waypoints searched for one path and the shortest detour's length through each.

    Waypoints W: on the line through the path's middle point M along its normal, every
    ``step_m`` out to ``reach_m``; and, computed only when asked for (:meth:`square`), on the
    square grid of twice that spacing and that extent about M. Through each W the heading of the shortest
    detour on a grid of ``heading_step_rad`` that includes the path's heading at M (W = M gives
    the original length: a sub-path of a shortest Dubins path is shortest).
    """

    def __init__(self, path: DubinsPath, reach_m: float, step_m: float, heading_step_rad: float):
        self.path = path
        mx, my, psi = (float(v) for v in np.asarray(path.pose_at(0.5 * path.length)).reshape(-1))
        self.M = np.array([mx, my])
        nh = max(1, int(round(2.0 * math.pi / heading_step_rad)))
        self.heads = psi + 2.0 * math.pi * np.arange(nh) / nh
        self.ticks = np.arange(-math.ceil(reach_m / step_m), math.ceil(reach_m / step_m) + 1) * step_m
        self.line_W = self.M + self.ticks[:, None] * np.array([-math.sin(psi), math.cos(psi)])
        self.line_L = _shortest_through(path, self.line_W, self.heads)[0]
        self._square = None

    def square(self):
        """(W (P, 2), L (P,)) on the square grid."""
        if self._square is None:
            t = self.ticks[::2]  # twice the line's spacing: the square is for the rare path the line misses
            gx, gy = np.meshgrid(t, t, indexing="ij")
            W = self.M + np.column_stack([gx.ravel(), gy.ravel()])
            self._square = (W, _shortest_through(self.path, W, self.heads)[0])
        return self._square

    def inside(self, target_m: float, upper_m: float):
        """Waypoints (K, 2) and lengths (K,) in [target_m, upper_m]: the line's, or else the square's."""
        k = np.flatnonzero((self.line_L >= target_m) & (self.line_L <= upper_m))
        if k.size:
            return self.line_W[k], self.line_L[k]
        W, L = self.square()
        k = np.flatnonzero((L >= target_m) & (L <= upper_m))
        return W[k], L[k]

    def detours(self, target_m: float, upper_m: float, tolerance_m: float, shortlist: int) -> list:
        """Up to ``shortlist`` detours of length in [target_m, upper_m], nearest the target first.

        For each waypoint W in the window the segment M -> W is bisected for the length target_m
        to ``tolerance_m``; where the length jumps across the window on the way (the shortest word
        changes), the grid point is kept.
        """
        W, L = self.inside(target_m, upper_m)
        order = np.argsort(np.abs(L - target_m) + 1e-9 * np.hypot(*(W - self.M).T), kind="stable")[:shortlist]
        out = []
        for k in order:
            a, b = 0.0, 1.0  # W(lam) = M + lam (W_k - M): L(0) = L0 < target <= L(1)
            (Lb,), (hb,) = _shortest_through(self.path, W[k:k + 1], self.heads)
            top = hb
            while Lb - target_m > tolerance_m and b - a > 1e-9:
                lam = 0.5 * (a + b)
                (Lm,), (hm,) = _shortest_through(self.path, (self.M + lam * (W[k] - self.M))[None, :],
                                                 self.heads)
                if Lm >= target_m:
                    b, Lb, hb = lam, Lm, hm
                else:
                    a = lam
            if Lb > upper_m:  # a jump over the window: keep the grid point
                b, hb = 1.0, top
            out.append(detour_path(self.path, self.M + b * (W[k] - self.M), hb))
        return out


class StretchResult(NamedTuple):
    """The outcome of :func:`stretch_paths`."""

    paths: tuple  # (N,) the paths to fly: the originals, or DetourPath where stretched
    target_m: float  # L_target, m
    stretched: np.ndarray  # (N,) bool
    crossings_added: int  # crossings of the stretched paths with others that the originals did not have


def stretch_paths(paths: Sequence[DubinsPath], V_min: float, V_max: float, margin: float,
                  grid_step_m: float = 1000.0, tolerance_m: float = 0.1,
                  heading_step_rad: float = math.radians(10.0), shortlist: int = 8, max_raise: float = 0.5,
                  raise_step: float = 0.05, crossing_step_m: float = 50.0) -> StretchResult:
    """Stretch every path shorter than the target (module docstring).

    The window is [L_target, L_max]. Where a path has no detour in it (a short path next to its
    point: lengths between about L0 + 4 km and L0 + 2 pi R are out of reach with R = 4 km,
    whatever the waypoint), the window's top is raised by ``raise_step`` L_max at a time, up to
    ``max_raise`` L_max, with L_target = (1 + margin) top V_min / V_plan: the fleet arrives later,
    all together. Without a raise that fits everyone, the smallest one that fits the most is taken
    and the rest keep their paths.

    Parameters
    ----------
    paths : N planned paths (DubinsPath)
    V_min, V_max : float, the commanded speed envelope, m/s
    margin : float, >= 0, the target's margin above L_max V_min / V_plan
    grid_step_m : float, > 0, spacing of the grid of waypoints, m
    tolerance_m : float, > 0, the bisection stops when the length is within this of the target, m
    heading_step_rad : float, > 0, grid of the heading through the waypoint, rad
    shortlist : int, >= 1, detours per path whose crossings are counted (those nearest the target)
    max_raise, raise_step : float, >= 0 and > 0, the raise of the window's top, fractions of L_max
    crossing_step_m : float, > 0, polyline sampling of the crossing count, m

    Returns
    -------
    StretchResult
    """
    for name, v in (("grid_step_m", grid_step_m), ("tolerance_m", tolerance_m),
                    ("crossing_step_m", crossing_step_m), ("heading_step_rad", heading_step_rad),
                    ("raise_step", raise_step)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"stretch_paths: {name} = {v!r}; expected a number > 0")
    for name, v in (("margin", margin), ("max_raise", max_raise)):
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"stretch_paths: {name} = {v!r}; expected a number >= 0")
    if not 0.0 < V_min < V_max:
        raise ValueError(f"stretch_paths: V_min = {V_min!r}, V_max = {V_max!r}; expected 0 < V_min < V_max")
    out = list(paths)
    n = len(out)
    L = np.array([p.length for p in out])
    L_max = float(L.max())
    target = stretch_target_m(L, V_min, V_max, margin)
    stretched = np.zeros(n, dtype=bool)
    if not (L < target).any():
        return StretchResult(tuple(out), target, stretched, 0)
    tops = L_max * (1.0 + raise_step * np.arange(int(math.floor(max_raise / raise_step + 1e-9)) + 1))
    reach = (0.5 * stretch_target_m(np.array([tops[-1]]), V_min, V_max, margin)
             + 2.0 * max(p.radius_m for p in out))  # the largest radius of a mixed fleet (docs/model.md §8.4)
    grids: dict[int, _WaypointGrid] = {}

    def grid(i):
        if i not in grids:
            grids[i] = _WaypointGrid(out[i], reach, grid_step_m, heading_step_rad)
        return grids[i]

    best_fit = None
    for top in tops:  # the smallest window that fits every path, or the one that fits the most
        tgt = stretch_target_m(np.array([top]), V_min, V_max, margin)
        need = np.flatnonzero(L < tgt)
        misfit = sum(grid(i).inside(tgt, top)[1].size == 0 for i in need)
        if best_fit is None or misfit < best_fit[0]:
            best_fit = (misfit, top, tgt)
        if misfit == 0:
            break
    _, upper, target = best_fit
    need = np.flatnonzero(L < target)
    lines = [polyline(p, crossing_step_m) for p in out]

    def crossings(k, line):
        return sum(first_crossing(line, lines[j]) is not None for j in range(n) if j != k)

    added = 0
    for k in need[np.argsort(L[need], kind="stable")]:  # the shortest (the most extra length) first
        base = crossings(k, lines[k])
        best = None
        for p in grid(k).detours(target, upper, tolerance_m, int(shortlist)):
            line = polyline(p, crossing_step_m)
            key = (crossings(k, line), abs(p.length - target) > tolerance_m, p.detour_m)
            if best is None or key < best[0]:
                best = (key, p, line)
        if best is None:
            continue  # no detour in the window: the path is kept (reported by ``stretched``)
        (cross, _, _), p, line = best
        out[k], lines[k], stretched[k] = p, line, True
        added += max(0, cross - base)
    return StretchResult(tuple(out), target, stretched, added)
