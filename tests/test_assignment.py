"""Assignment solvers: greedy (paper's Step 4) against the repeated-minimum definition,
minimum-sum and exact bottleneck against brute force (N <= 7) and, at N = 50, against an
independent perfect-matching test with linear_sum_assignment on 0/1 costs."""
import itertools

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from assembly.assignment import (
    GreedyOrder,
    bottleneck_assignment,
    greedy_assignment,
    has_perfect_matching,
    min_sum_assignment,
)


def _greedy_definition(score, cost):
    """Repeatedly take the remaining pair minimising (-score, cost, row, column)."""
    n = score.shape[0]
    rows, cols, out = set(range(n)), set(range(n)), np.full(n, -1)
    while rows:
        _, _, r, k = min((-score[r, k], cost[r, k], r, k) for r in rows for k in cols)
        out[r] = k
        rows.remove(r)
        cols.remove(k)
    return out


def _perms(n, fixed, allowed):
    for perm in itertools.permutations(range(n)):
        if all(perm[r] == c for r, c in fixed.items()) and all(allowed[r, perm[r]] for r in range(n)):
            yield np.array(perm)


def _instance(rng, n, integer):
    cost = rng.integers(1, 6, (n, n)).astype(float) if integer else rng.uniform(1000.0, 30000.0, (n, n))
    fixed = {}
    if n >= 3 and rng.random() < 0.5:
        rows = rng.choice(n, 2, replace=False)
        cols = rng.choice(n, 2, replace=False)
        fixed = {int(rows[0]): int(cols[0]), int(rows[1]): int(cols[1])}
    allowed = rng.random((n, n)) > 0.2 if rng.random() < 0.5 else np.ones((n, n), bool)
    for r, c in fixed.items():
        allowed[r, c] = True
    return cost, fixed, allowed


@pytest.mark.parametrize("method", ["numpy", "numba"])
def test_greedy_is_the_repeated_minimum(method):
    rng = np.random.default_rng(1)
    for n in list(range(1, 9)) + [15, 30]:
        for _ in range(5):
            score = rng.integers(0, 4, (n, n)).astype(float)  # many ties on score ...
            cost = rng.integers(0, 3, (n, n)).astype(float)  # ... and on cost: row/column order decides
            got = greedy_assignment(score, cost, method=method)
            assert np.array_equal(got, _greedy_definition(score, cost))


def test_min_sum_against_brute_force():
    rng = np.random.default_rng(2)
    for trial in range(60):
        n = 1 + trial % 7
        cost, fixed, allowed = _instance(rng, n, integer=False)
        got = min_sum_assignment(cost, allowed, fixed)
        cands = list(_perms(n, fixed, allowed))
        if not cands:
            assert got is None
            continue
        best = min(cost[np.arange(n), p].sum() for p in cands)
        assert all(got[r] == c for r, c in fixed.items()) and all(allowed[np.arange(n), got])
        assert cost[np.arange(n), got].sum() == pytest.approx(best, rel=1e-12)


@pytest.mark.parametrize("integer", [False, True])
def test_bottleneck_against_brute_force(integer):
    rng = np.random.default_rng(3 + integer)
    for trial in range(80):
        n = 1 + trial % 7
        cost, fixed, allowed = _instance(rng, n, integer)
        floor = float(rng.choice([-np.inf, np.median(cost)]))
        got = bottleneck_assignment(cost, allowed, fixed, floor=floor)
        cands = list(_perms(n, fixed, allowed))
        if not cands:
            assert got is None
            continue
        cols, b = got
        assert sorted(cols.tolist()) == list(range(n))
        assert all(cols[r] == c for r, c in fixed.items()) and all(allowed[np.arange(n), cols])
        ref_b = min(cost[np.arange(n), p].max() for p in cands)
        assert b == ref_b
        rows = np.arange(n)

        def obj(p, cost=cost, rows=rows, floor=floor):
            return max(floor, cost[rows, p].max()), cost[rows, p].sum()

        ref = min(obj(p) for p in cands)
        assert obj(cols)[0] == ref[0] and obj(cols)[1] == pytest.approx(ref[1], rel=1e-12)
        # the warm start from any value not above the bottleneck gives the same answer
        warm = bottleneck_assignment(cost, allowed, fixed, floor=floor, lower_bound=ref_b)
        assert warm[1] == b and obj(warm[0])[1] == pytest.approx(ref[1], rel=1e-12)


def _perfect_on(mask):
    """Independent perfect-matching test: a 0/1 linear assignment costs 0 iff one exists."""
    r, c = linear_sum_assignment(np.where(mask, 0.0, 1.0))
    return np.where(mask, 0.0, 1.0)[r, c].sum() == 0.0


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_bottleneck_at_n50_against_an_independent_matching_check(seed):
    rng = np.random.default_rng(seed)
    n = 50
    base = rng.uniform(0.0, 1.0, (n, 2)) * 40000.0
    pts = rng.uniform(0.0, 1.0, (n, 2)) * 40000.0
    cost = np.linalg.norm(base[:, None] - pts[None], axis=-1) + 1000.0
    allowed = rng.random((n, n)) > 0.3
    for alw in (None, allowed):
        cols, b = bottleneck_assignment(cost, alw)
        ok = np.ones((n, n), bool) if alw is None else alw
        assert np.all(ok[np.arange(n), cols]) and sorted(cols.tolist()) == list(range(n))
        assert cost[np.arange(n), cols].max() == b
        assert _perfect_on(ok & (cost <= b))
        assert not _perfect_on(ok & (cost < b))
        assert has_perfect_matching(ok & (cost <= b)) and not has_perfect_matching(ok & (cost < b))
        # tie-break: no assignment within the bottleneck has a smaller total
        r, c = linear_sum_assignment(np.where(ok & (cost <= b), cost, 1e12))
        assert cost[np.arange(n), cols].sum() == pytest.approx(cost[r, c].sum(), rel=1e-12)


def test_no_perfect_matching_and_bad_input():
    cost = np.ones((3, 3))
    allowed = np.ones((3, 3), bool)
    allowed[:, 1] = False
    assert bottleneck_assignment(cost, allowed) is None and min_sum_assignment(cost, allowed) is None
    assert bottleneck_assignment(np.zeros((0, 0)))[0].shape == (0,)
    with pytest.raises(ValueError, match="square"):
        min_sum_assignment(np.ones((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        bottleneck_assignment(np.array([[1.0, np.inf], [1.0, 1.0]]))
    with pytest.raises(ValueError, match="fixed"):
        min_sum_assignment(cost, fixed={0: 5})
    with pytest.raises(ValueError, match="method"):
        greedy_assignment(cost, cost, method="gpu")


@pytest.mark.parametrize("method", ["numpy", "numba"])
def test_greedy_order_follows_score_changes(method):
    rng = np.random.default_rng(8)
    for n in (1, 2, 5, 12):
        score = rng.integers(0, 4, (n, n)).astype(float) * 1.25
        cost = rng.integers(0, 3, (n, n)).astype(float)
        g = GreedyOrder(score, cost)
        for _ in range(40):  # lowered, raised, and set to values equal to other pairs' scores
            r, k = rng.integers(0, n, 2)
            score[r, k] = score[r, k] - 1.25 if rng.random() < 0.7 else float(rng.choice(score.ravel()))
            g.set_score(r, k, score[r, k])
            assert np.array_equal(g.order, np.lexsort((cost.ravel(), -score.ravel())))
            assert np.array_equal(g.assignment(method), _greedy_definition(score, cost))
