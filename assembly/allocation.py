"""Position allocation (Section 3.3): which aircraft flies to which assembly point.

``allocate_paper``: the sign-mapping matching-degree allocation with fixed positions,
followed by the Dubins intersection check and re-allocation loop (Steps 1-5).
``allocate_optimal``: the assignment minimising the total (or the largest) Dubins path
length under the same no-crossing rule, for comparison.

The crossing rule (Step 5, "until there is no intersection of Dubins paths at the
non-fixed assembly positions"): the paths of two NON-FIXED aircraft must not cross. Paths
of fixed aircraft are exempt (the paper fixes aircraft 2 and 3; their close encounter is
left to the variable topology and the potential field); ``check_against_fixed=True`` also
forbids crossings between a fixed and a non-fixed aircraft. On the paper's Table 1 start
that stricter rule has no solution: aircraft 1 starts between 2 and 3, whose paths cross,
so every path of aircraft 1 crosses the path of 2 or of 3. Exempt crossings are reported.
Both functions return the assignment and the reason for every change the loop made.

Indices: aircraft and points are 0-based inside arrays; ``fixed`` and every message are
1-based, as in the paper.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from assembly.dubins import Crossing, path_crossings, plan_path

# Choices where Section 3.3 is silent:
SIGN_ZERO = 1  # Lambda(0) (the paper's "x": either 1 or -1)
SIGN_TOL_M = 1.0  # |relative coordinate| <= this counts as 0 (equal altitudes stay equal under round-off)
CROSSING_STEP_M = 50.0  # polyline sampling of the crossing check (error <= step^2/(8R) ~ 0.06 m)
MAX_ENUMERATE = 8  # optimal allocation: exhaustive search up to this many free aircraft
MAX_CHANGES_LISTED = 50


def sign_map(z, tol_m: float = SIGN_TOL_M) -> np.ndarray:
    """The paper's Lambda: 1 for z > 0, -1 for z < 0, SIGN_ZERO for |z| <= tol_m (int array)."""
    z = np.asarray(z, dtype=float)
    return np.where(np.abs(z) <= tol_m, SIGN_ZERO, np.sign(z)).astype(int)


def matching_degree(positions_m: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """Matching-degree matrix Theta (N, N), Steps 1-3 of Section 3.3.

    ``Theta[i, k]`` scores how well the sign of every other aircraft j relative to aircraft i,
    Lambda(p_j - p_i), agrees with the sign of point j relative to point k, Lambda(M_j - M_k),
    axis by axis (x, y, h): the element-by-element comparison of the mapped vector Lambda_i
    (Step 1) with row k of the point mapping matrix Lambda^M (Step 2). Choices: element j of
    one is compared with element j of the other (both are indexed 1..N in the paper); the
    self entries (j = i or j = k) are skipped, and the count of agreements is scaled by
    ``(N - 1) / (number of j compared)`` so that k = i (one fewer skipped entry) is not
    favoured; the maximum is 3 (N - 1).
    """
    p = np.asarray(positions_m, dtype=float)
    m = np.asarray(points_m, dtype=float)
    n = p.shape[0]
    sa = sign_map(p[None, :, :] - p[:, None, :])  # sa[i, j] = Lambda(p_j - p_i), (N, N, 3)
    sm = sign_map(m[None, :, :] - m[:, None, :])  # sm[k, j] = Lambda(M_j - M_k)
    agree = (sa[:, None, :, :] == sm[None, :, :, :]).sum(axis=-1)  # (i, k, j)
    idx = np.arange(n)
    valid = (idx[None, None, :] != idx[:, None, None]) & (idx[None, None, :] != idx[None, :, None])
    count = valid.sum(axis=-1)
    return (agree * valid).sum(axis=-1) * (n - 1) / np.maximum(count, 1)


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
        raise ValueError(f"points_m: {m.shape[0]} assembly points for {n} aircraft; expected one per aircraft")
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


class PathTable:
    """Dubins paths of every aircraft to every point, with cached crossing checks."""

    def __init__(self, positions_m, yaw_rad, points_m, goal_heading_rad, radius_m, max_climb_angle_rad):
        self.n = len(positions_m)
        self.paths = [[plan_path(positions_m[i], yaw_rad[i], points_m[k], goal_heading_rad, radius_m,
                                 max_climb_angle_rad) for k in range(self.n)] for i in range(self.n)]
        self.length = np.array([[pp.length for pp in row] for row in self.paths])
        self._cross: dict = {}

    def crossings(self, i: int, k: int, j: int, l: int) -> list[Crossing]:
        """Crossings of aircraft i's path to point k with aircraft j's path to point l."""
        key = (i, k, j, l)
        if key not in self._cross:
            self._cross[key] = path_crossings(self.paths[i][k], self.paths[j][l], CROSSING_STEP_M)
        return self._cross[key]

    def conflicts(self, assignment, fixed_aircraft, check_against_fixed: bool = False,
                  exempt: bool = False) -> list[tuple[int, int, Crossing]]:
        """Crossing pairs (i, j, first crossing), i < j, among the pairs the rule checks
        (both non-fixed; also fixed/non-fixed if ``check_against_fixed``), or among the
        pairs it exempts if ``exempt``."""
        out = []
        for i in range(self.n):
            for j in range(i + 1, self.n):
                nfix = (i in fixed_aircraft) + (j in fixed_aircraft)
                checked = nfix == 0 or (nfix == 1 and check_against_fixed)
                if checked == exempt:
                    continue
                c = self.crossings(i, int(assignment[i]), j, int(assignment[j]))
                if c:
                    out.append((i, j, c[0]))
        return out


@dataclass(frozen=True)
class AllocationResult:
    """An allocation and how it was reached.

    Attributes
    ----------
    assignment : (N,) int array, 0-based point index of each aircraft
    paths : tuple of DubinsPath, aircraft i's planned path to its point
    changes : tuple of str, the reason for each change made by the re-allocation loop
    conflicts : tuple of (i, j, Crossing), remaining crossings among the checked pairs
    exempt_crossings : tuple of (i, j, Crossing), crossings of exempt pairs (involving a fixed aircraft)
    feasible : bool, no crossing among the checked pairs
    method : str, "paper" or "optimal-sum" / "optimal-max"
    theta : (N, N) array or None, final matching degrees (paper method)
    """

    assignment: np.ndarray
    paths: tuple
    changes: tuple
    conflicts: tuple
    exempt_crossings: tuple
    feasible: bool
    method: str
    theta: np.ndarray | None = None

    def as_dict(self) -> dict[int, int]:
        """{aircraft: point}, both 1-based."""
        return {i + 1: int(k) + 1 for i, k in enumerate(self.assignment)}

    @property
    def lengths_m(self) -> np.ndarray:
        return np.array([p.length for p in self.paths])


def _result(table: PathTable, assign, fixed, changes, method, check_fixed, theta=None) -> AllocationResult:
    assign = np.asarray(assign, dtype=int)
    conf = table.conflicts(assign, set(fixed), check_fixed)
    exempt = table.conflicts(assign, set(fixed), check_fixed, exempt=True)
    return AllocationResult(assign, tuple(table.paths[i][assign[i]] for i in range(table.n)), tuple(changes),
                            tuple(conf), tuple(exempt), not conf, method,
                            None if theta is None else theta.copy())


def _greedy(theta, length, free_aircraft, free_points):
    """Repeatedly give the highest-Theta free (aircraft, point) pair; ties: shorter path,
    then lower aircraft number, then lower point number (deterministic Step 4)."""
    out = {}
    fa, fp = list(free_aircraft), list(free_points)
    while fa:
        cand = [(-theta[i, k], length[i, k], i, k) for i in fa for k in fp]
        _, _, i, k = min(cand)
        out[i] = k
        fa.remove(i)
        fp.remove(k)
    return out


def allocate_paper(positions_m, yaw_rad, points_m, goal_heading_rad: float, radius_m: float,
                   max_climb_angle_rad: float, fixed: dict | None = None,
                   max_iterations: int | None = None, table: PathTable | None = None,
                   check_against_fixed: bool = False) -> AllocationResult:
    """The paper's allocation (Section 3.3, Steps 1-5).

    Parameters
    ----------
    positions_m : (N, 3), yaw_rad : (N,)
        Aircraft positions and headings when the assembly command is confirmed.
    points_m : (N, 3)
        Assembly points (:func:`assembly.formation.assembly_points`).
    goal_heading_rad : float
        Arrival heading at every point (the formation heading).
    radius_m, max_climb_angle_rad : float
        Dubins turning radius and flight-path angle bound.
    fixed : {aircraft: point}, 1-based
        Aircraft whose point is given (Section 4: {2: 2, 3: 3}).

    Returns
    -------
    AllocationResult
        Step 5: while the path of a non-fixed aircraft crosses another planned path, the
        matching degree of that aircraft-point pair is lowered by 1 and Step 4 repeated.
        When both crossing aircraft are free, the one with the lower matching degree
        (then the longer path, then the higher number) is penalised. If no crossing-free
        allocation is found within ``max_iterations`` the one with the fewest crossings
        (then shortest total length) is returned with ``feasible=False``.
    """
    p, y, m, fx = _check_inputs(positions_m, yaw_rad, points_m, fixed)
    n = p.shape[0]
    table = table or PathTable(p, y, m, goal_heading_rad, radius_m, max_climb_angle_rad)
    theta = matching_degree(p, m)
    free_a = [i for i in range(n) if i not in fx]
    free_p = [k for k in range(n) if k not in fx.values()]
    max_it = max_iterations or 20 * max(1, len(free_a)) ** 2
    changes: list[str] = []
    best = None
    seen: dict = {}
    for _ in range(max_it):
        assign = np.empty(n, dtype=int)
        for a, k in fx.items():
            assign[a] = k
        for a, k in _greedy(theta, table.length, free_a, free_p).items():
            assign[a] = k
        conf = table.conflicts(assign, set(fx), check_against_fixed)
        key = (len(conf), float(table.length[np.arange(n), assign].sum()))
        if best is None or key < best[0]:
            best = (key, assign.copy(), theta.copy())
        if not conf:
            return _result(table, assign, fx, changes, "paper", check_against_fixed, theta)
        # Victim of the first crossing: the free aircraft of the pair; of two free ones the
        # lower matching degree (then longer path, then higher number) first, the other one
        # when the same assignment comes back (else the loop can stall on one pair).
        i, j, c = conf[0]
        order = sorted((a for a in (i, j) if a not in fx),
                       key=lambda a: (theta[a, assign[a]], -table.length[a, assign[a]], -a))
        key_a = tuple(int(k) for k in assign)
        seen[key_a] = seen.get(key_a, -1) + 1
        v = order[seen[key_a] % len(order)]
        o = j if v == i else i
        theta[v, assign[v]] -= 1.0
        if len(changes) < MAX_CHANGES_LISTED:
            changes.append(f"aircraft {v + 1} -> point {assign[v] + 1}: its path crosses aircraft {o + 1}'s "
                           f"(to point {assign[o] + 1}) at x = {c.x_m:.0f} m, y = {c.y_m:.0f} m; "
                           f"matching degree Theta[{v + 1},{assign[v] + 1}] lowered to {theta[v, assign[v]]:.0f}")
    changes.append(f"no crossing-free allocation within {max_it} iterations; returning the one with the "
                   f"fewest crossings ({best[0][0]})")
    return _result(table, best[1], fx, changes, "paper", check_against_fixed, best[2])


def allocate_optimal(positions_m, yaw_rad, points_m, goal_heading_rad: float, radius_m: float,
                     max_climb_angle_rad: float, fixed: dict | None = None, objective: str = "sum",
                     table: PathTable | None = None, check_against_fixed: bool = False) -> AllocationResult:
    """The assignment minimising the total ("sum") or largest ("max") Dubins length, with
    no crossing involving a non-fixed aircraft (the paper's rule), for comparison.

    Up to :data:`MAX_ENUMERATE` free aircraft every assignment is ranked by
    (objective, total length, lexicographic order) and the first crossing-free one taken,
    so the result is exact and deterministic. Above that (objective "sum" only),
    ``scipy.optimize.linear_sum_assignment`` is re-solved with the length of each crossing
    pair's longer path doubled until no crossing remains (a heuristic).
    """
    if objective not in ("sum", "max"):
        raise ValueError(f"objective = {objective!r}; expected 'sum' or 'max'")
    p, y, m, fx = _check_inputs(positions_m, yaw_rad, points_m, fixed)
    n = p.shape[0]
    table = table or PathTable(p, y, m, goal_heading_rad, radius_m, max_climb_angle_rad)
    free_a = [i for i in range(n) if i not in fx]
    free_p = [k for k in range(n) if k not in fx.values()]
    L = table.length
    method = f"optimal-{objective}"
    changes: list[str] = []
    base = np.empty(n, dtype=int)
    for a, k in fx.items():
        base[a] = k
    fixed_len = [L[a, k] for a, k in fx.items()]
    if len(free_a) <= MAX_ENUMERATE:
        ranked = []
        for perm in itertools.permutations(free_p):
            lens = [L[a, k] for a, k in zip(free_a, perm)]
            total = sum(lens) + sum(fixed_len)
            obj = total if objective == "sum" else max(lens + fixed_len)
            ranked.append((obj, total, perm))
        ranked.sort()
        for obj, total, perm in ranked:
            assign = base.copy()
            assign[free_a] = perm
            conf = table.conflicts(assign, set(fx), check_against_fixed)
            if not conf:
                return _result(table, assign, fx, changes, method, check_against_fixed)
            i, j, c = conf[0]
            if len(changes) < MAX_CHANGES_LISTED:
                changes.append(f"rejected {_fmt(assign)} ({objective} {obj:.0f} m): aircraft {i + 1}'s and "
                               f"{j + 1}'s paths cross at x = {c.x_m:.0f} m, y = {c.y_m:.0f} m")
        changes.append("every assignment has a crossing; returning the best by the objective")
        assign = base.copy()
        assign[free_a] = ranked[0][2]
        return _result(table, assign, fx, changes, method, check_against_fixed)
    if objective != "sum":
        raise ValueError(f"objective 'max' is solved exactly only up to {MAX_ENUMERATE} free aircraft, got {len(free_a)}")
    cost = L[np.ix_(free_a, free_p)].copy()
    assign = base.copy()
    for _ in range(20 * len(free_a)):
        r, c_idx = linear_sum_assignment(cost)
        assign[np.array(free_a)[r]] = np.array(free_p)[c_idx]
        conf = table.conflicts(assign, set(fx), check_against_fixed)
        if not conf:
            break
        i, j, c = conf[0]
        cands = [a for a in (i, j) if a not in fx]
        v = max(cands, key=lambda a: (L[a, assign[a]], a))
        cost[free_a.index(v), free_p.index(assign[v])] *= 2.0
        if len(changes) < MAX_CHANGES_LISTED:
            changes.append(f"aircraft {i + 1}'s and {j + 1}'s paths cross at x = {c.x_m:.0f} m, y = {c.y_m:.0f} m: "
                           f"cost of aircraft {v + 1} -> point {assign[v] + 1} doubled")
    return _result(table, assign, fx, changes, method, check_against_fixed)


def _fmt(assign) -> str:
    return "{" + ", ".join(f"{i + 1}->{k + 1}" for i, k in enumerate(assign)) + "}"
