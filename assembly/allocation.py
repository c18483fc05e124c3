"""Position allocation (Section 3.3): which aircraft flies to which assembly point, for any N.

``allocate_paper``: the sign-mapping matching-degree allocation with fixed positions,
followed by the Dubins intersection check and re-allocation loop (Steps 1-5).
``allocate_optimal``: the assignment minimising the total ("sum") or the largest ("max")
Dubins path length under the same no-crossing rule, for comparison.

The crossing rule (Step 5, "until there is no intersection of Dubins paths at the
non-fixed assembly positions"): the paths of two NON-FIXED aircraft must not cross. Paths
of fixed aircraft are exempt (the paper fixes aircraft 2 and 3; their close encounter is
left to the variable topology and the potential field); ``check_against_fixed=True`` also
forbids crossings between a fixed and a non-fixed aircraft. On the paper's Table 1 start
that stricter rule has no solution: aircraft 1 starts between 2 and 3, whose paths cross,
so every path of aircraft 1 crosses the path of 2 or of 3. Exempt crossings are reported.

Cost at large N (all polynomial):

* the N^2 Dubins paths are planned in one call (:mod:`assembly.dubins_table`, bit-identical
  to :func:`assembly.dubins.plan_path`); a :class:`~assembly.dubins.DubinsPath` object is
  built only for the pairs that are looked at;
* the matching degree is three integer matrix products (:func:`matching_degree`);
* Step 4 sorts all (aircraft, point) pairs once and scans them; each Step-5 penalty moves
  one pair in the sorted order (:class:`assembly.assignment.GreedyOrder`);
* crossings (:class:`PathTable`) are tested on the same 50 m polylines as
  :func:`assembly.dubins.path_crossings`, by a chunked bounding-box kernel
  (:mod:`assembly.crossings`); every tested pair is cached, paths whose boxes do not overlap
  are never tested, and from one iteration to the next only the pairs involving an
  aircraft whose point changed are looked at again;
* the loops are bounded by ``AllocationParams.max_iterations`` (K) and end with a stated
  outcome (:attr:`AllocationResult.outcome`).

How the no-crossing rule combines with the optimal objectives (``allocate_optimal``):
first the exact optimum of the objective is computed (``linear_sum_assignment`` for "sum";
for "max" an exact bottleneck assignment, ties by total length; fixed aircraft honoured).
If it has no checked crossing it is returned: it is then also the best crossing-free
assignment. Otherwise, with at most ``AllocationParams.exhaustive_max_free`` free aircraft,
every assignment of the free aircraft is ranked by (objective, total length, lexicographic
order) and the first crossing-free one is taken: the exact crossing-free optimum, the same
result as the previous enumeration (tested); if none exists, outcome "no-crossing-free",
the assignment with the fewest crossings is returned (then by objective, total, order; the
previous enumeration returned the objective's optimum). With more free aircraft a bounded
repair loop runs: the first
crossing pair's free aircraft with the longer path loses its current point, and the exact
optimum over the remaining pairs is recomputed, until no crossing remains, no perfect
matching is left ("exhausted"), or K iterations ("iteration-limit"); the assignment with
the fewest crossings (then the best objective, then the shortest total) is returned. The
repaired assignment is crossing-free but not necessarily the crossing-free optimum.

Indices: aircraft and points are 0-based inside arrays; ``fixed`` and every message are
1-based, as in the paper.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from assembly.assignment import GreedyOrder, bottleneck_assignment, min_sum_assignment
from assembly.crossings import Polyline, boxes_overlap, crossing_at, first_crossing, polyline
from assembly.dubins import Crossing, DubinsPath, path_crossings
from assembly.dubins_table import dubins_table
from simbase.schema import FieldError, Section, param

__all__ = ["allocate", "SIGN_ZERO", "SIGN_TOL_M", "CROSSING_STEP_M", "MAX_CHANGES_LISTED", "OUTCOMES",
           "AllocationParams", "sign_map", "matching_degree", "PathTable", "AllocationResult",
           "allocate_paper", "allocate_optimal"]

# Choices where Section 3.3 is silent:
SIGN_ZERO = 1  # Lambda(0) (the paper's "x": either 1 or -1)
SIGN_TOL_M = 1.0  # |relative coordinate| <= this counts as 0 (equal altitudes stay equal under round-off)
CROSSING_STEP_M = 50.0  # polyline sampling of the crossing check (error <= step^2/(8R) ~ 0.06 m)
MAX_CHANGES_LISTED = 50

OUTCOMES = ("crossing-free", "no-crossing-free", "exhausted", "iteration-limit")


def _parse_fixed(value):
    """``{aircraft = point}`` with 1-based numbers (checked against N by the scenario loader)."""
    if not isinstance(value, dict):
        raise ValueError("a table aircraft = point, e.g. { 2 = 2, 3 = 3 }")
    out = {}
    for k, v in value.items():
        if isinstance(k, (int, np.integer)) and not isinstance(k, bool):
            a = int(k)
        elif isinstance(k, str) and k.isdigit():
            a = int(k)
        else:
            raise FieldError(f".{k}", v, "an aircraft number (1..N) as the key")
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise FieldError(f".{k}", v, "a point number (an integer in 1..N)")
        out[a] = int(v)
    if len(set(out.values())) != len(out):
        raise ValueError("distinct points (two aircraft are fixed to the same point)")
    return out


def _parse_sign_zero(value):
    if isinstance(value, bool) or value not in (1, -1):
        raise ValueError("1 or -1")
    return int(value)


@dataclass(frozen=True)
class AllocationParams(Section):
    """``[allocation]``: which aircraft flies to which assembly point (Section 3.3), and the
    bounds of the algorithms (choices: the paper gives none)."""

    method: str = param("paper", "paper (sign-mapping matching degree, Steps 1-5) or optimal (shortest "
                        "Dubins paths)", choices=("paper", "optimal"), source="paper")
    objective: str = param("sum", "optimal method: minimise the total (sum) or the largest (max) path length",
                           choices=("sum", "max"))
    fixed: dict = param({}, "aircraft given a fixed point, { aircraft = point } (Section 4 fixes 2 and 3)",
                        kind="custom", parse=_parse_fixed, type_text="table", default_text="{}")
    sign_zero: int = param(
        SIGN_ZERO, "the sign map's Lambda(0) (the paper's \"either 1 or -1\")", kind="custom",
        parse=_parse_sign_zero, type_text="1 or -1", default_text="1")
    sign_tolerance_m: float = param(SIGN_TOL_M, "|relative coordinate| at or below this counts as 0 for the "
                                    "sign map (equal altitudes stay equal under round-off)", unit="m", lo=0.0)
    check_against_fixed: bool = param(False, "also forbid crossings between a fixed and a free aircraft "
                                      "(infeasible on Table 1)")
    crossing_step_m: float = param(CROSSING_STEP_M, "polyline sampling of the path crossing check", unit="m",
                                   lo=0.0, hi=1000.0, lo_open=True)
    iterations_per_free_squared: int = param(
        20, "Step 5 runs at most K = min(this F^2, max_iterations) greedy "
        "allocations for F free aircraft", unit="1", lo=1, hi=10**6)
    max_iterations: int = param(1000, "the cap on K (about 1 s of Step 5 at N = 100)", unit="1", lo=1,
                                hi=10**7)
    max_repair_iterations: int = param(
        200, "optimal method above exhaustive_max_free: re-solves of the repair "
        "loop", unit="1", lo=1, hi=10**6)
    exhaustive_max_free: int = param(8, "optimal method with crossings: up to this many free aircraft every "
                                     "assignment is ranked (exact)", unit="1", lo=0, hi=9)
    chunk_segments: int = param(32, "polyline segments per bounding box of the crossing pre-filter (speed "
                                "only)", unit="1", lo=1, hi=10**4)
    max_changes_listed: int = param(MAX_CHANGES_LISTED, "at most this many changes are described in the "
                                    "allocation events", unit="1", lo=0, hi=10**5)
    kernels: str = param("numba", "implementation of the Dubins table, greedy scan and crossing test (speed "
                         "only)", choices=("numba", "numpy"))


def sign_map(z, tol_m: float = SIGN_TOL_M, zero: int = SIGN_ZERO) -> np.ndarray:
    """The paper's Lambda: 1 for z > 0, -1 for z < 0, ``zero`` for |z| <= tol_m (int array)."""
    z = np.asarray(z, dtype=float)
    return np.where(np.abs(z) <= tol_m, zero, np.sign(z)).astype(int)


def matching_degree(positions_m: np.ndarray, points_m: np.ndarray, tol_m: float = SIGN_TOL_M,
                    zero: int = SIGN_ZERO) -> np.ndarray:
    """Matching-degree matrix Theta (N, N), Steps 1-3 of Section 3.3.

    ``Theta[i, k]`` scores how well the sign of every other aircraft j relative to aircraft i,
    Lambda(p_j - p_i), agrees with the sign of point j relative to point k, Lambda(M_j - M_k),
    axis by axis (x, y, h): the element-by-element comparison of the mapped vector Lambda_i
    (Step 1) with row k of the point mapping matrix Lambda^M (Step 2). Choices: element j of
    one is compared with element j of the other (both are indexed 1..N in the paper); the
    self entries (j = i or j = k) are skipped, and the count of agreements is scaled by
    ``(N - 1) / (number of j compared)`` so that k = i (one fewer skipped entry) is not
    favoured; the maximum is 3 (N - 1).

    Computation, O(N^3) in three integer matrix products and O(N^2) memory: the signs are
    +-1, so "agree" is ``(1 + sa sm) / 2`` and the agreements over all j and axes are
    ``(3 N + sum_axis Sa_axis Sm_axis^T) / 2``; the j = i and j = k terms are then removed.
    """
    p = np.asarray(positions_m, dtype=float)
    m = np.asarray(points_m, dtype=float)
    n = p.shape[0]
    sa = sign_map(p[None, :, :] - p[:, None, :], tol_m, zero).astype(np.int64)  # sa[i, j] = Lambda(p_j - p_i)
    sm = sign_map(m[None, :, :] - m[:, None, :], tol_m, zero).astype(np.int64)  # sm[k, j] = Lambda(M_j - M_k)
    full = (3 * n + np.tensordot(sa, sm, axes=([1, 2], [1, 2]))) // 2  # sum_j agree(i, k, j)
    idx = np.arange(n)
    at_i = (sm.transpose(1, 0, 2) == sa[idx, idx][:, None, :]).sum(axis=-1)  # agree(i, k, j = i)
    at_k = (sa == sm[idx, idx][None, :, :]).sum(axis=-1)  # agree(i, k, j = k)
    raw = full - at_i - at_k
    raw[idx, idx] += at_i[idx, idx]  # j = i = k was removed twice
    count = np.full((n, n), n - 2)
    count[idx, idx] = n - 1
    return raw * (n - 1) / np.maximum(count, 1)


def _check_inputs(positions_m, yaw_rad, points_m, fixed):
    p = np.asarray(positions_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions_m: shape {p.shape}; expected (N, 3) x, y, h in metres")
    n = p.shape[0]
    y = np.asarray(yaw_rad, dtype=float).reshape(-1)
    m = np.asarray(points_m, dtype=float)
    if y.shape != (n,):
        raise ValueError(f"yaw_rad: shape {y.shape}; expected ({n},) for {n} aircraft")
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"points_m: shape {m.shape}; expected (N, 3)")
    if m.shape[0] != n:
        raise ValueError(f"points_m: {m.shape[0]} assembly points for {n} aircraft; "
                         f"expected one per aircraft")
    for name, a in (("positions_m", p), ("yaw_rad", y), ("points_m", m)):
        if not np.all(np.isfinite(a)):
            i = int(np.argwhere(~np.isfinite(a.reshape(n, -1)))[0, 0])
            raise ValueError(f"{name}: entry for aircraft/point {i + 1} is NaN/inf; expected finite numbers")
    fx = {}
    for a, k in dict(fixed or {}).items():
        if not (1 <= int(a) <= n and 1 <= int(k) <= n):
            raise ValueError(f"fixed: {a} -> {k}; expected aircraft and point numbers in 1..{n}")
        fx[int(a) - 1] = int(k) - 1
    if len(set(fx.values())) != len(fx):
        raise ValueError(f"fixed: {dict(fixed)}; two aircraft are fixed to the same point")
    return p, y, m, fx


class _PathGrid:
    """``grid[i][k]``: aircraft i's path to point k, built on first access."""

    def __init__(self, table: "PathTable"):
        self._t = table

    def __len__(self):
        return self._t.n

    def __getitem__(self, i):
        i = int(i)
        if not 0 <= i < self._t.n:
            raise IndexError(f"aircraft index {i} outside 0..{self._t.n - 1}")
        return _PathRow(self._t, i)


class _PathRow:
    def __init__(self, table, i):
        self._t, self._i = table, i

    def __len__(self):
        return self._t.n

    def __getitem__(self, k):
        return self._t.path(self._i, int(k))


class PathTable:
    """Dubins paths of every aircraft to every point, with cached, incremental crossing checks.

    Attributes
    ----------
    n : int
    length : (N, N) array, path length (m) of aircraft i to point k
    paths : ``paths[i][k]`` -> DubinsPath (built on first access)
    dubins : :class:`assembly.dubins_table.DubinsTable`
    pair_tests : int, number of polyline pairs handed to the crossing test so far (pairs whose
        path boxes do not overlap are rejected before, in :meth:`crossing_pairs`)
    """

    def __init__(self, positions_m, yaw_rad, points_m, goal_heading_rad, radius_m, max_climb_angle_rad,
                 params: AllocationParams | None = None):
        self.params = params or AllocationParams()
        self.dubins = dubins_table(positions_m, yaw_rad, points_m, goal_heading_rad, radius_m,
                                   max_climb_angle_rad, method=self.params.kernels)
        self.n = self.dubins.length_m.shape[0]
        self.length = self.dubins.length_m
        self.paths = _PathGrid(self)
        self._path: dict = {}
        self._poly: dict = {}
        self._first: dict = {}
        self._all: dict = {}
        self._assign: np.ndarray | None = None
        self._boxes: np.ndarray | None = None
        self._cross = np.zeros((self.n, self.n), bool)  # [i, j], i < j: the pair crosses (current assignment)
        self._pairs: dict = {}  # (i, j) -> first Crossing, for the True entries of _cross
        self.pair_tests = 0

    def path(self, i: int, k: int) -> DubinsPath:
        """Aircraft i's path to point k (0-based)."""
        key = (i, k)
        if key not in self._path:
            self._path[key] = self.dubins.path(i, k)
        return self._path[key]

    def polyline(self, i: int, k: int) -> Polyline:
        """Aircraft i's path to point k sampled for the crossing test."""
        key = (i, k)
        if key not in self._poly:
            self._poly[key] = polyline(self.path(i, k), self.params.crossing_step_m,
                                       self.params.chunk_segments)
        return self._poly[key]

    def first_crossing(self, i: int, k: int, j: int, l: int) -> Crossing | None:
        """First crossing (in the order of ``path_crossings(path_ik, path_jl)``) or None; cached."""
        key = (i, k, j, l)
        if key not in self._first:
            a, b = self.polyline(i, k), self.polyline(j, l)
            self.pair_tests += 1
            ij = first_crossing(a, b, method=self.params.kernels)
            self._first[key] = None if ij is None else crossing_at(a, b, ij)
        return self._first[key]

    def crossings(self, i: int, k: int, j: int, l: int) -> list[Crossing]:
        """All crossings of aircraft i's path to point k with aircraft j's path to point l."""
        key = (i, k, j, l)
        if key not in self._all:
            self._all[key] = path_crossings(self.path(i, k), self.path(j, l), self.params.crossing_step_m)
        return self._all[key]

    def _update(self, assignment) -> None:
        """Bring the crossing state to ``assignment``. Incremental: only pairs involving an
        aircraft whose point differs from the previous assignment are looked at, and only
        those whose path boxes overlap are tested."""
        a = np.asarray(assignment, dtype=np.int64)
        n = self.n
        if a.shape != (n,):
            raise ValueError(f"assignment: shape {a.shape}; expected ({n},)")
        if self._assign is None:
            changed = np.arange(n)
            self._boxes = np.array([self.polyline(i, int(a[i])).box_m for i in range(n)]).reshape(n, 4)
        else:
            changed = np.nonzero(a != self._assign)[0]
            if changed.size == 0:
                return
            for c in changed.tolist():
                for j in np.nonzero(self._cross[c])[0].tolist():
                    del self._pairs[(c, j)]
                for i in np.nonzero(self._cross[:, c])[0].tolist():
                    del self._pairs[(i, c)]
                self._cross[c, :] = False
                self._cross[:, c] = False
                self._boxes[c] = self.polyline(c, int(a[c])).box_m
        done = np.zeros(n, bool)
        for c in changed.tolist():
            done[c] = True
            cand = np.nonzero(boxes_overlap(self._boxes[c], self._boxes) & ~done)[0]
            for j in cand.tolist():
                i0, j0 = (c, j) if c < j else (j, c)
                cr = self.first_crossing(i0, int(a[i0]), j0, int(a[j0]))
                if cr is not None:
                    self._pairs[(i0, j0)] = cr
                    self._cross[i0, j0] = True
        self._assign = a.copy()

    def crossing_pairs(self, assignment) -> dict[tuple[int, int], Crossing]:
        """{(i, j): first crossing} for every crossing pair i < j of the assignment."""
        self._update(assignment)
        return dict(self._pairs)

    def checked_pairs(self, fixed_aircraft, check_against_fixed: bool = False) -> np.ndarray:
        """(N, N) bool, [i, j] for i < j: the no-crossing rule checks this pair (both non-fixed;
        also fixed/non-fixed if ``check_against_fixed``)."""
        fx = np.zeros(self.n, bool)
        fx[list(fixed_aircraft)] = True
        nfix = fx[:, None].astype(int) + fx[None, :]
        ok = (nfix == 0) | ((nfix == 1) & bool(check_against_fixed))
        return np.triu(ok, 1)

    def conflict_summary(self, assignment, checked: np.ndarray) -> tuple[int, tuple | None]:
        """(number of crossing pairs where ``checked``, the first one as (i, j, Crossing) or None)."""
        self._update(assignment)
        hit = self._cross & checked
        count = int(hit.sum())
        if count == 0:
            return 0, None
        i, j = divmod(int(np.argmax(hit.ravel())), self.n)  # row-major: lowest i, then j
        return count, (i, j, self._pairs[(i, j)])

    def conflicts(self, assignment, fixed_aircraft, check_against_fixed: bool = False,
                  exempt: bool = False) -> list[tuple[int, int, Crossing]]:
        """Crossing pairs (i, j, first crossing), i < j in order, among the pairs the rule checks
        (both non-fixed; also fixed/non-fixed if ``check_against_fixed``), or among the
        pairs it exempts if ``exempt``."""
        self._update(assignment)
        checked = self.checked_pairs(fixed_aircraft, check_against_fixed)
        sel = self._cross & (np.triu(~checked, 1) if exempt else checked)
        return [(i, j, self._pairs[(i, j)]) for i, j in zip(*(v.tolist() for v in np.nonzero(sel)))]


@dataclass(frozen=True)
class AllocationResult:
    """An allocation and how it was reached.

    Attributes
    ----------
    assignment : (N,) int array, 0-based point index of each aircraft
    paths : tuple of DubinsPath, aircraft i's planned path to its point
    changes : tuple of str, the reason for each change made by the re-allocation loop (at
        most ``AllocationParams.max_changes_listed``), then the outcome if not crossing-free
    conflicts : tuple of (i, j, Crossing), remaining crossings among the checked pairs
    exempt_crossings : tuple of (i, j, Crossing), crossings of exempt pairs (involving a fixed aircraft)
    feasible : bool, no crossing among the checked pairs
    method : str, "paper" or "optimal-sum" / "optimal-max"
    theta : (N, N) array or None, final matching degrees (paper method)
    outcome : str, one of :data:`OUTCOMES`: "crossing-free"; "no-crossing-free" (the
        exhaustive search proved that none exists); "exhausted" (repair loop: no perfect
        matching left); "iteration-limit" (K iterations without a crossing-free allocation)
    iterations : int, allocations evaluated by the loop (paper: greedy runs; optimal: solves
        or, for the exhaustive search, ranked assignments examined)
    """

    assignment: np.ndarray
    paths: tuple
    changes: tuple
    conflicts: tuple
    exempt_crossings: tuple
    feasible: bool
    method: str
    theta: np.ndarray | None = None
    outcome: str = "crossing-free"
    iterations: int = 0

    def as_dict(self) -> dict[int, int]:
        """{aircraft: point}, both 1-based."""
        return {i + 1: int(k) + 1 for i, k in enumerate(self.assignment)}

    @property
    def lengths_m(self) -> np.ndarray:
        return np.array([p.length for p in self.paths])


def _result(table: PathTable, assign, fixed, changes, method, check_fixed, outcome, iterations,
            theta=None) -> AllocationResult:
    assign = np.asarray(assign, dtype=int)
    conf = table.conflicts(assign, set(fixed), check_fixed)
    exempt = table.conflicts(assign, set(fixed), check_fixed, exempt=True)
    paths = tuple(table.path(i, int(assign[i])) for i in range(table.n))
    return AllocationResult(assign, paths, tuple(changes), tuple(conf), tuple(exempt), not conf, method,
                            None if theta is None else theta.copy(), outcome, int(iterations))


def _setup(positions_m, yaw_rad, points_m, goal_heading_rad, radius_m, max_climb_angle_rad, fixed, table,
           params):
    p, y, m, fx = _check_inputs(positions_m, yaw_rad, points_m, fixed)
    params = params or (table.params if table is not None else AllocationParams())
    if table is None:
        table = PathTable(p, y, m, goal_heading_rad, radius_m, max_climb_angle_rad, params)
    elif table.n != p.shape[0]:
        raise ValueError(f"table: {table.n} aircraft; expected {p.shape[0]}")
    n = p.shape[0]
    free_a = np.array([i for i in range(n) if i not in fx], dtype=np.int64)
    free_p = np.array([k for k in range(n) if k not in fx.values()], dtype=np.int64)
    base = np.full(n, -1, dtype=np.int64)
    for a, k in fx.items():
        base[a] = k
    return p, m, fx, table, params, free_a, free_p, base


def allocate_paper(positions_m, yaw_rad, points_m, goal_heading_rad: float, radius_m: float,
                   max_climb_angle_rad: float, fixed: dict | None = None,
                   max_iterations: int | None = None, table: PathTable | None = None,
                   check_against_fixed: bool = False,
                   params: AllocationParams | None = None) -> AllocationResult:
    """The paper's allocation (Section 3.3, Steps 1-5).

    Parameters
    ----------
    positions_m, yaw_rad : (N, 3) and (N,)
        Aircraft positions and headings when the assembly command is confirmed.
    points_m : (N, 3)
        Assembly points (:func:`assembly.formation.assembly_points`).
    goal_heading_rad : float
        Arrival heading at every point (the formation heading).
    radius_m, max_climb_angle_rad : float
        Dubins turning radius and flight-path angle bound.
    fixed : {aircraft: point}, 1-based
        Aircraft whose point is given (Section 4: {2: 2, 3: 3}).
    max_iterations : int, optional
        K, the number of greedy allocations; default
        ``min(params.iterations_per_free_squared * F^2, params.max_iterations)``.
    table : PathTable, optional
        Precomputed paths for these inputs (shared between methods).
    check_against_fixed : bool
        Also forbid crossings between a fixed and a non-fixed aircraft.
    params : AllocationParams, optional
        Defaults to ``table.params`` when a table is given (the table's crossing step and
        chunk size are those it was built with), else ``AllocationParams()``.

    Returns
    -------
    AllocationResult
        Step 4: the free (aircraft, point) pair of highest matching degree is taken, ties to
        the shorter path, then the lower aircraft and point number, until every aircraft has
        a point. Step 5: while the path of a non-fixed aircraft crosses another checked
        path, the matching degree of that aircraft-point pair is lowered by 1 and Step 4
        repeated. When both crossing aircraft are free, the one with the lower matching
        degree (then the longer path, then the higher number) is penalised, the other one
        when the same assignment comes back. Outcome "crossing-free", or after K greedy
        runs "iteration-limit": the allocation with the fewest crossings (then the shortest
        total length) met on the way, ``feasible=False``.
    """
    p, m, fx, table, params, free_a, free_p, base = _setup(positions_m, yaw_rad, points_m, goal_heading_rad,
                                                          radius_m, max_climb_angle_rad, fixed, table, params)
    n = p.shape[0]
    if max_iterations is None:
        max_it = min(params.iterations_per_free_squared * max(1, free_a.size) ** 2, params.max_iterations)
    else:
        max_it = _check_iterations(max_iterations)
    theta = matching_degree(p, m, params.sign_tolerance_m, params.sign_zero)
    length = table.length
    greedy = GreedyOrder(theta[np.ix_(free_a, free_p)], length[np.ix_(free_a, free_p)])
    row_of = {int(a): r for r, a in enumerate(free_a)}
    col_of = {int(k): c for c, k in enumerate(free_p)}
    changes: list[str] = []
    best = None
    seen: dict = {}
    checked = table.checked_pairs(fx, check_against_fixed)
    for it in range(max_it):
        assign = base.copy()
        if free_a.size:
            assign[free_a] = free_p[greedy.assignment(params.kernels)]
        count, first = table.conflict_summary(assign, checked)
        key = (count, float(length[np.arange(n), assign].sum()))
        if best is None or key < best[0]:
            best = (key, assign.copy(), theta.copy())
        if not count:
            return _result(table, assign, fx, changes, "paper", check_against_fixed, "crossing-free", it + 1,
                           theta)
        # Victim of the first crossing: the free aircraft of the pair; of two free ones the
        # lower matching degree (then longer path, then higher number) first, the other one
        # when the same assignment comes back (else the loop can stall on one pair).
        i, j, c = first
        order = sorted((a for a in (i, j) if a not in fx),
                       key=lambda a: (theta[a, assign[a]], -length[a, assign[a]], -a))
        key_a = tuple(assign.tolist())
        seen[key_a] = seen.get(key_a, -1) + 1
        v = order[seen[key_a] % len(order)]
        o = j if v == i else i
        theta[v, assign[v]] -= 1.0
        greedy.set_score(row_of[v], col_of[int(assign[v])], theta[v, assign[v]])
        if len(changes) < params.max_changes_listed:
            changes.append(f"aircraft {v + 1} -> point {assign[v] + 1}: its path crosses aircraft {o + 1}'s "
                           f"(to point {assign[o] + 1}) at x = {c.x_m:.0f} m, y = {c.y_m:.0f} m; "
                           f"matching degree Theta[{v + 1},{assign[v] + 1}] lowered to "
                           f"{theta[v, assign[v]]:.0f}")
    changes.append(f"no crossing-free allocation within {max_it} iterations; returning the one with the "
                   f"fewest crossings ({best[0][0]})")
    return _result(table, best[1], fx, changes, "paper", check_against_fixed, "iteration-limit", max_it,
                   best[2])


def _check_iterations(v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"max_iterations = {v!r}; expected an integer >= 1")
    return int(v)


def _solve(objective, cost, allowed, floor, lower_bound=-np.inf):
    """Exact optimum over the allowed pairs: (columns of the free rows, bottleneck of the free
    part or -inf for "sum"), or None if no perfect matching is left."""
    if objective == "sum":
        cols = min_sum_assignment(cost, allowed)
        return None if cols is None else (cols, -np.inf)
    return bottleneck_assignment(cost, allowed, floor=floor, lower_bound=lower_bound)


def allocate_optimal(positions_m, yaw_rad, points_m, goal_heading_rad: float, radius_m: float,
                     max_climb_angle_rad: float, fixed: dict | None = None, objective: str = "sum",
                     table: PathTable | None = None, check_against_fixed: bool = False,
                     params: AllocationParams | None = None,
                     max_iterations: int | None = None) -> AllocationResult:
    """The assignment minimising the total ("sum") or largest ("max") Dubins length, with
    no crossing involving a non-fixed aircraft (the paper's rule), for comparison.

    Parameters are those of :func:`allocate_paper`, plus ``objective``; ``max_iterations``
    here bounds the repair loop (default ``params.max_repair_iterations``). The objective
    counts the fixed aircraft's paths (their lengths enter the total and the maximum).

    Returns
    -------
    AllocationResult
        The exact optimum of the objective if it is crossing-free; else the exact
        crossing-free optimum (at most ``params.exhaustive_max_free`` free aircraft) or the
        result of the bounded repair loop (see the module docstring), with its outcome.
    """
    if objective not in ("sum", "max"):
        raise ValueError(f"objective = {objective!r}; expected 'sum' or 'max'")
    p, m, fx, table, params, free_a, free_p, base = _setup(positions_m, yaw_rad, points_m, goal_heading_rad,
                                                          radius_m, max_climb_angle_rad, fixed, table, params)
    max_it = params.max_repair_iterations if max_iterations is None else _check_iterations(max_iterations)
    L = table.length
    method = f"optimal-{objective}"
    fixed_len = [float(L[a, k]) for a, k in fx.items()]
    floor = max(fixed_len) if fixed_len else -np.inf
    cost = L[np.ix_(free_a, free_p)]

    def full(cols):
        a = base.copy()
        a[free_a] = free_p[cols]
        return a

    def value(a):
        lens = L[free_a, a[free_a]].tolist()
        total = sum(lens) + sum(fixed_len)
        return (total if objective == "sum" else max(lens + fixed_len)), total

    cols, bneck = _solve(objective, cost, None, floor)
    assign = full(cols)
    checked = table.checked_pairs(fx, check_against_fixed)
    count, first = table.conflict_summary(assign, checked)
    if not count:
        return _result(table, assign, fx, [], method, check_against_fixed, "crossing-free", 1)
    if free_a.size <= params.exhaustive_max_free:
        return _exhaustive(table, base, free_a, free_p, fx, fixed_len, objective, check_against_fixed, params)
    changes: list[str] = []
    allowed = np.ones(cost.shape, bool)
    col_of = {int(k): c for c, k in enumerate(free_p)}
    row_of = {int(a): r for r, a in enumerate(free_a)}
    best = None
    outcome = "iteration-limit"
    it = 0
    while True:
        it += 1
        obj, total = value(assign)
        key = (count, obj, total)
        if best is None or key < best[0]:
            best = (key, assign.copy())
        if not count:
            return _result(table, assign, fx, changes, method, check_against_fixed, "crossing-free", it)
        if it >= max_it:
            break
        i, j, c = first
        v = max((a for a in (i, j) if a not in fx), key=lambda a: (L[a, assign[a]], a))
        allowed[row_of[v], col_of[int(assign[v])]] = False
        if len(changes) < params.max_changes_listed:
            changes.append(f"aircraft {i + 1}'s and {j + 1}'s paths cross at x = {c.x_m:.0f} m, "
                           f"y = {c.y_m:.0f} m: aircraft {v + 1} -> point {assign[v] + 1} excluded")
        sol = _solve(objective, cost, allowed, floor, bneck)  # excluding pairs cannot lower the bottleneck
        if sol is None:
            outcome = "exhausted"
            break
        cols, bneck = sol
        assign = full(cols)
        count, first = table.conflict_summary(assign, checked)
    why = (f"within {max_it} iterations" if outcome == "iteration-limit"
           else f"after {it} iterations: no assignment left on the pairs not excluded")
    changes.append(f"no crossing-free allocation {why}; returning the one with the fewest crossings "
                   f"({best[0][0]}), then the best {objective}")
    return _result(table, best[1], fx, changes, method, check_against_fixed, outcome, it)


def _exhaustive(table, base, free_a, free_p, fx, fixed_len, objective, check_fixed, params):
    """Rank every assignment of the free aircraft by (objective, total, lexicographic order)
    and return the first crossing-free one (the exact crossing-free optimum)."""
    n, nf = table.n, free_a.size
    L = table.length
    perms = np.array(list(itertools.permutations(free_p.tolist())), dtype=np.int64).reshape(-1, nf)
    lens = L[free_a[None, :], perms]
    total = np.zeros(perms.shape[0])
    for c in range(nf):  # the order of the previous enumeration's sum(lens) + sum(fixed_len)
        total = total + lens[:, c]
    total = total + sum(fixed_len)
    obj = total if objective == "sum" else np.maximum(lens.max(axis=1), max(fixed_len, default=-np.inf))
    order = np.lexsort((np.arange(perms.shape[0]), total, obj))
    # crossings of every checked aircraft pair for every pair of candidate points
    cand = {int(a): (free_p if a not in fx else np.array([fx[a]])) for a in range(n)}
    pos = np.zeros(n, dtype=np.int64)
    pos[free_p] = np.arange(nf)
    crossings = np.zeros(perms.shape[0], dtype=np.int64)
    fixed_set = set(fx)
    for i, j in itertools.combinations(range(n), 2):
        nfix = (i in fixed_set) + (j in fixed_set)
        if not (nfix == 0 or (nfix == 1 and check_fixed)):
            continue
        x = np.zeros((n, n), bool)
        for k in cand[i].tolist():
            for l in cand[j].tolist():
                if k != l:
                    x[k, l] = table.first_crossing(i, k, j, l) is not None
        col = np.searchsorted(free_a, [i, j])
        ki = perms[:, col[0]] if i not in fixed_set else np.full(perms.shape[0], fx.get(i))
        kj = perms[:, col[1]] if j not in fixed_set else np.full(perms.shape[0], fx.get(j))
        crossings += x[ki, kj]
    ranked_ok = crossings[order] == 0
    changes: list[str] = []
    method = f"optimal-{objective}"
    first = int(np.argmax(ranked_ok)) if ranked_ok.any() else None
    for r in range(min(first if first is not None else order.size, params.max_changes_listed)):
        a = base.copy()
        a[free_a] = perms[order[r]]
        i, j, c = table.conflicts(a, fixed_set, check_fixed)[0]
        changes.append(f"rejected {_fmt(a)} ({objective} {obj[order[r]]:.0f} m): aircraft {i + 1}'s and "
                       f"{j + 1}'s paths cross at x = {c.x_m:.0f} m, y = {c.y_m:.0f} m")
    a = base.copy()
    if first is None:
        fewest = int(np.lexsort((np.arange(perms.shape[0]), total, obj, crossings))[0])
        changes.append(f"every assignment has a crossing; returning the one with the fewest crossings "
                       f"({crossings[fewest]}), then the best {objective}")
        a[free_a] = perms[fewest]
        return _result(table, a, fx, changes, method, check_fixed, "no-crossing-free", order.size)
    a[free_a] = perms[order[first]]
    return _result(table, a, fx, changes, method, check_fixed, "crossing-free", first + 1)


def allocate(positions_m, yaw_rad, points_m, goal_heading_rad: float, radius_m: float,
             max_climb_angle_rad: float, params: AllocationParams,
             table: "PathTable | None" = None) -> AllocationResult:
    """The allocation ``params`` asks for (``[allocation]``: method, objective, fixed aircraft,
    the crossing rule and the bounds), through :func:`allocate_paper` or :func:`allocate_optimal`."""
    if params.method == "paper":
        return allocate_paper(positions_m, yaw_rad, points_m, goal_heading_rad, radius_m, max_climb_angle_rad,
                              dict(params.fixed), table=table, check_against_fixed=params.check_against_fixed,
                              params=params)
    return allocate_optimal(positions_m, yaw_rad, points_m, goal_heading_rad, radius_m, max_climb_angle_rad,
                            dict(params.fixed), objective=params.objective, table=table,
                            check_against_fixed=params.check_against_fixed, params=params)


def _fmt(assign) -> str:
    return "{" + ", ".join(f"{i + 1}->{k + 1}" for i, k in enumerate(assign)) + "}"
