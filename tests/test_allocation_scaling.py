"""Position allocation for any N (Section 3.3): the fast implementation against
straightforward references (the matching degree's triple loop, Step 4 by repeated minimum,
Step 5 with ``path_crossings``, the optimal allocation by full enumeration), the paper
scenario's allocation, fixed aircraft, and the stated outcome of every bounded loop,
including on a fleet built to have no crossing-free allocation."""
import functools
import itertools
import math

import numpy as np
import pytest

from assembly.allocation import (
    AllocationParams,
    PathTable,
    allocate_optimal,
    allocate_paper,
    matching_degree,
    sign_map,
)
from assembly.dubins import path_crossings, planning_radius_m
from assembly.formation import PAPER_LOOSE_OFFSETS_M, PAPER_REFERENCE_POINT_M, assembly_points
from assembly.shapes import formation_offsets

POS = np.array([[-9000, -500, 3000], [-10000, 1000, 3000], [-10000, -1000, 3000],
                [7000, 6000, 3000], [7000, -6000, 3000]], float)
YAW = np.radians([100.0, 45.0, -45.0, 150.0, -150.0])
PTS = assembly_points(PAPER_REFERENCE_POINT_M, PAPER_LOOSE_OFFSETS_M, 0.0, 5)
R = planning_radius_m(math.radians(30))
CLIMB = math.radians(5)
SMALL_R = 2000.0


# ------------------------------------------------------------------ straightforward references
def _matching_degree_loops(p, m):
    n = p.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            js = [j for j in range(n) if j != i and j != k]
            agree = sum(int(np.sum(sign_map(p[j] - p[i]) == sign_map(m[j] - m[k]))) for j in js)
            out[i, k] = agree * (n - 1) / max(len(js), 1)
    return out


class _Reference:
    """Paths from the table (bit-identical to plan_path, tested elsewhere), crossings from path_crossings."""

    def __init__(self, table, fixed, check_fixed, fast=False):
        """``fast``: first crossings from the table's kernel (equal to path_crossings' first, tested
        in test_crossings.py) instead of path_crossings, for the enumeration's many pairs."""
        self.t, self.fx, self.cf = table, {a - 1: k - 1 for a, k in fixed.items()}, check_fixed
        if fast:
            self.cross = lambda i, k, j, l: [c] if (c := table.first_crossing(i, k, j, l)) else []
        else:
            self.cross = functools.lru_cache(maxsize=None)(
                lambda i, k, j, l: tuple(path_crossings(table.paths[i][k], table.paths[j][l], 50.0)))

    def conflicts(self, a):
        out = []
        for i, j in itertools.combinations(range(self.t.n), 2):
            nfix = (i in self.fx) + (j in self.fx)
            if nfix == 0 or (nfix == 1 and self.cf):
                c = self.cross(i, int(a[i]), j, int(a[j]))
                if c:
                    out.append((i, j, c[0]))
        return out

    def paper(self, p, m, max_it):
        n, L = self.t.n, self.t.length
        theta = _matching_degree_loops(p, m)
        fa = [i for i in range(n) if i not in self.fx]
        fp = [k for k in range(n) if k not in self.fx.values()]
        best, seen = None, {}
        for _ in range(max_it):
            a = np.empty(n, int)
            for i, k in self.fx.items():
                a[i] = k
            ra, rp = list(fa), list(fp)
            while ra:
                _, _, i, k = min((-theta[i, k], L[i, k], i, k) for i in ra for k in rp)
                a[i] = k
                ra.remove(i)
                rp.remove(k)
            conf = self.conflicts(a)
            key = (len(conf), float(L[np.arange(n), a].sum()))
            if best is None or key < best[0]:
                best = (key, a.copy())
            if not conf:
                return a, True
            i, j, _ = conf[0]
            order = sorted((v for v in (i, j) if v not in self.fx),
                           key=lambda v: (theta[v, a[v]], -L[v, a[v]], -v))
            seen[tuple(a)] = seen.get(tuple(a), -1) + 1
            v = order[seen[tuple(a)] % len(order)]
            theta[v, a[v]] -= 1.0
        return best[1], False

    def optimal(self, objective):
        """Every assignment ranked by (objective, total, lexicographic); the first crossing-free one."""
        n, L = self.t.n, self.t.length
        fa = [i for i in range(n) if i not in self.fx]
        fp = [k for k in range(n) if k not in self.fx.values()]
        ranked = []
        for perm in itertools.permutations(fp):
            a = np.empty(n, int)
            for i, k in self.fx.items():
                a[i] = k
            a[fa] = perm
            lens = L[np.arange(n), a]
            ranked.append(((lens.sum() if objective == "sum" else lens.max()), perm, a))
        ranked.sort(key=lambda r: (r[0], r[1]))
        for obj, _, a in ranked:
            if not self.conflicts(a):
                return a, obj
        return None, None


def _random_instance(rng, n):
    pos = np.column_stack([rng.uniform(-9000, 1000, (n, 2)), 3000 + rng.uniform(-300, 300, n)])
    yaw = rng.uniform(-math.pi / 2, math.pi / 2, n)
    pts = assembly_points([5000.0, 0.0, 3000.0], formation_offsets("v", n, 1200.0), 0.0, n)
    fixed = {}
    if n >= 3 and rng.random() < 0.5:
        a = rng.choice(n, 2, replace=False) + 1
        k = rng.choice(n, 2, replace=False) + 1
        fixed = {int(a[0]): int(k[0]), int(a[1]): int(k[1])}
    return pos, yaw, pts, fixed


# ------------------------------------------------------------------------------------- tests
def test_matching_degree_equals_the_triple_loop():
    rng = np.random.default_rng(21)
    for n in (1, 2, 3, 6, 11):
        for _ in range(3):
            p = rng.uniform(-5000, 5000, (n, 3))
            m = rng.uniform(-5000, 5000, (n, 3))
            m[:, 2] = 3000.0  # equal altitudes: Lambda(0) = SIGN_ZERO
            p[: n // 2, 2] = p[0, 2] + 0.5  # within the zero tolerance
            assert np.array_equal(matching_degree(p, m), _matching_degree_loops(p, m))


def test_paper_scenario_allocation_unchanged():
    table = PathTable(POS, YAW, PTS, 0.0, R, CLIMB)
    res = allocate_paper(POS, YAW, PTS, 0.0, R, CLIMB, {2: 2, 3: 3}, table=table)
    assert res.as_dict() == {1: 1, 2: 2, 3: 3, 4: 5, 5: 4}
    assert res.outcome == "crossing-free" and res.feasible
    ref = _Reference(table, {2: 2, 3: 3}, False)
    for objective in ("sum", "max"):
        a, _ = ref.optimal(objective)
        opt = allocate_optimal(POS, YAW, PTS, 0.0, R, CLIMB, {2: 2, 3: 3}, objective=objective, table=table)
        assert np.array_equal(opt.assignment, a) and opt.outcome == "crossing-free"


def test_paper_loop_equals_the_reference_loop():
    rng = np.random.default_rng(22)
    changed = 0
    for trial in range(14):
        n = 2 + trial % 5
        pos, yaw, pts, fixed = _random_instance(rng, n)
        table = PathTable(pos, yaw, pts, 0.0, SMALL_R, CLIMB)
        k = 20 * max(1, n - len(fixed)) ** 2  # the default K below the cap
        res = allocate_paper(pos, yaw, pts, 0.0, SMALL_R, CLIMB, fixed, table=table)
        a, ok = _Reference(table, fixed, False).paper(pos, pts, k)
        assert np.array_equal(res.assignment, a) and res.feasible == ok
        assert res.outcome == ("crossing-free" if ok else "iteration-limit")
        assert ok or res.iterations == k
        assert all(res.assignment[f - 1] == p - 1 for f, p in fixed.items())
        changed += res.iterations > 1
    assert changed >= 3  # Step 5 re-allocations are exercised


@pytest.mark.parametrize("objective", ["sum", "max"])
def test_optimal_equals_full_enumeration_up_to_7(objective):
    """The exact crossing-free optimum (N <= 8 free: same as the previous enumeration)."""
    rng = np.random.default_rng(23 if objective == "sum" else 24)
    searched = 0
    for trial in range(16):
        n = 2 + trial % 6
        pos, yaw, pts, fixed = _random_instance(rng, n)
        table = PathTable(pos, yaw, pts, 0.0, SMALL_R, CLIMB)
        res = allocate_optimal(pos, yaw, pts, 0.0, SMALL_R, CLIMB, fixed, objective=objective, table=table)
        assert all(res.assignment[f - 1] == p - 1 for f, p in fixed.items())
        fresh = PathTable(pos, yaw, pts, 0.0, SMALL_R, CLIMB)
        a, obj = _Reference(fresh, fixed, False, fast=True).optimal(objective)
        if a is None:
            assert res.outcome == "no-crossing-free" and not res.feasible
            continue
        assert res.feasible and res.outcome == "crossing-free"
        lens = res.lengths_m
        assert (lens.sum() if objective == "sum" else lens.max()) == pytest.approx(obj, rel=1e-12)
        assert np.array_equal(res.assignment, a)
        searched += res.iterations > 1
    assert searched >= 2  # the optimum crossed and the ranked search decided


def test_incremental_crossing_state_matches_a_fresh_table():
    rng = np.random.default_rng(25)
    n = 9
    pos, yaw, pts, _ = _random_instance(rng, n)
    table = PathTable(pos, yaw, pts, 0.0, SMALL_R, CLIMB)
    ref = _Reference(table, {}, False)
    a = rng.permutation(n)
    for _ in range(12):
        i, j = rng.choice(n, 2, replace=False)
        a[[i, j]] = a[[j, i]]  # a few aircraft change point at each step
        got = table.conflicts(a, set())
        fresh = PathTable(pos, yaw, pts, 0.0, SMALL_R, CLIMB).conflicts(a, set())
        assert got == fresh == ref.conflicts(a)


def _no_crossing_free_fleet(n):
    """Aircraft 1 and 2 start 20 m apart on crossing headings: their paths cross whatever their points."""
    k = np.arange(n)
    pos = np.column_stack([-30000.0 - (k // 4) * 7000.0, (k % 4 - 1.5) * 7000.0, np.full(n, 3000.0)])
    pos[0, :2], pos[1, :2] = (-20000.0, -10.0), (-20000.0, 10.0)
    yaw = np.zeros(n)
    yaw[0], yaw[1] = math.pi / 4, -math.pi / 4
    pts = assembly_points([5000.0, 0.0, 3000.0], formation_offsets("v", n, 1500.0 * math.sqrt(2)), 0.0, n)
    return pos, yaw, pts


@pytest.mark.parametrize("n", [5, 12])
def test_bounded_loops_state_their_outcome_without_a_crossing_free_allocation(n):
    pos, yaw, pts = _no_crossing_free_fleet(n)
    table = PathTable(pos, yaw, pts, 0.0, R, CLIMB)
    for k, l in itertools.permutations(range(n), 2):  # the construction works: every pair of points crosses
        assert table.first_crossing(0, k, 1, l) is not None
    res = allocate_paper(pos, yaw, pts, 0.0, R, CLIMB, table=table)
    k = min(20 * n ** 2, AllocationParams().max_iterations)  # the default K (capped at N = 12)
    assert res.outcome == "iteration-limit" and not res.feasible and res.iterations == k
    assert res.changes[-1] == (f"no crossing-free allocation within {k} iterations; returning the one "
                               f"with the fewest crossings ({len(res.conflicts)})")
    assert len(res.changes) == AllocationParams().max_changes_listed + 1
    for objective in ("sum", "max"):
        opt = allocate_optimal(pos, yaw, pts, 0.0, R, CLIMB, objective=objective, table=table,
                               max_iterations=40)
        assert not opt.feasible and sorted(opt.assignment.tolist()) == list(range(n))
        assert (0, 1) in [(i, j) for i, j, _ in opt.conflicts]
        if n <= AllocationParams().exhaustive_max_free:
            assert opt.outcome == "no-crossing-free" and opt.iterations == math.factorial(n)
            assert len(opt.conflicts) == 1  # the unavoidable pair only (the fewest crossings)
        else:
            assert opt.outcome in ("exhausted", "iteration-limit") and opt.iterations <= 40
            assert opt.changes[-1].startswith("no crossing-free allocation")


def test_fixed_assignments_honoured_at_n40_by_every_method():
    rng = np.random.default_rng(26)
    n = 40
    pos = np.column_stack([-40000.0 + rng.uniform(-8000, 8000, n), rng.uniform(-20000, 20000, n),
                           3000 + rng.uniform(-200, 200, n)])
    yaw = rng.uniform(-0.5, 0.5, n)
    pts = assembly_points([5000.0, 0.0, 3000.0], formation_offsets("v", n, 1500.0 * math.sqrt(2)), 0.0, n)
    fixed = {2: 2, 3: 3, 17: 30, 40: 1}
    table = PathTable(pos, yaw, pts, 0.0, R, CLIMB)
    results = [allocate_paper(pos, yaw, pts, 0.0, R, CLIMB, fixed, table=table, max_iterations=20)]
    results += [allocate_optimal(pos, yaw, pts, 0.0, R, CLIMB, fixed, objective=o, table=table,
                                 max_iterations=20) for o in ("sum", "max")]
    for res in results:
        assert sorted(res.assignment.tolist()) == list(range(n))
        assert all(res.as_dict()[a] == p for a, p in fixed.items())
        assert res.outcome in ("crossing-free", "exhausted", "iteration-limit")
        assert res.feasible == (res.outcome == "crossing-free") == (not res.conflicts)
        # reported crossings are real and the exempt ones involve a fixed aircraft
        for i, j, c in res.conflicts[:2] + res.exempt_crossings[:2]:
            assert path_crossings(res.paths[i], res.paths[j])[0] == c
        assert all((i + 1 in fixed) or (j + 1 in fixed) for i, j, _ in res.exempt_crossings)


def test_allocation_params_validation():
    with pytest.raises(ValueError, match="max_iterations"):
        AllocationParams(max_iterations=0)
    with pytest.raises(ValueError, match="iterations_per_free_squared"):
        AllocationParams(iterations_per_free_squared=1.5)
    with pytest.raises(ValueError, match="max_repair_iterations"):
        AllocationParams(max_repair_iterations=False)
    with pytest.raises(ValueError, match="exhaustive_max_free"):
        AllocationParams(exhaustive_max_free=12)
    with pytest.raises(ValueError, match="crossing_step_m"):
        AllocationParams(crossing_step_m=True)
    with pytest.raises(ValueError, match="kernels"):
        AllocationParams(kernels="gpu")
    with pytest.raises(ValueError, match="max_iterations"):
        allocate_paper(POS, YAW, PTS, 0.0, R, CLIMB, max_iterations=0)


def test_numpy_kernels_give_the_same_paper_allocation():
    params = AllocationParams(kernels="numpy")
    res = allocate_paper(POS, YAW, PTS, 0.0, R, CLIMB, {2: 2, 3: 3}, params=params)
    assert res.as_dict() == {1: 1, 2: 2, 3: 3, 4: 5, 5: 4}
