"""Assignment solvers on a square cost matrix, for the position allocation (Section 3.3).

Rows are aircraft, columns assembly points, 0-based. ``allowed`` (a boolean matrix of the
same shape, default all True) removes (row, column) pairs; ``fixed`` ({row: column})
imposes pairs. Every solver returns a full assignment ``cols`` (row r -> column cols[r])
or None when no perfect matching exists on the allowed pairs.

* :func:`greedy_assignment`: Step 4 of the paper made deterministic: repeatedly give the
  pair with the highest score, ties to the lower cost, then the lower row, then the lower
  column. All pairs are sorted once by (-score, cost, row, column) and scanned; a pair is
  taken when its row and column are both still free (the same choice as re-taking the
  minimum over the remaining pairs, since removing pairs keeps the order of the others).
  ``method="numpy"`` scans in Python, ``"numba"`` in :func:`greedy_scan_kernel`.
  :class:`GreedyOrder` keeps the sorted pairs while single scores change (the paper's
  Step 5 lowers one matching degree per iteration): each change moves one pair by binary
  search, O(N^2) memory moves instead of an O(N^2 log N) sort.
* :func:`min_sum_assignment`: minimum total cost, ``scipy.optimize.linear_sum_assignment``.
* :func:`bottleneck_assignment`: minimum largest cost, exact: binary search over the sorted
  distinct allowed costs, a perfect matching on the pairs costing at most the threshold
  being decided by ``scipy.sparse.csgraph.maximum_bipartite_matching``; among the
  bottleneck-optimal assignments the one of least total cost (``linear_sum_assignment`` on
  the pairs within the bottleneck).
"""
from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

__all__ = ["greedy_assignment", "greedy_scan_kernel", "GreedyOrder", "min_sum_assignment",
           "bottleneck_assignment", "has_perfect_matching"]


def _square(cost, name="cost") -> np.ndarray:
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f"{name}: shape {c.shape}; expected a square (N, N) matrix")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name}: NaN/inf entries; expected finite costs (use allowed= to remove pairs)")
    return c


def _mask(allowed, fixed, n) -> np.ndarray:
    ok = np.ones((n, n), bool) if allowed is None else np.array(allowed, dtype=bool, copy=True)
    if ok.shape != (n, n):
        raise ValueError(f"allowed: shape {ok.shape}; expected ({n}, {n})")
    for r, c in dict(fixed or {}).items():
        r, c = int(r), int(c)
        if not (0 <= r < n and 0 <= c < n):
            raise ValueError(f"fixed: {r} -> {c}; expected 0-based row and column indices in 0..{n - 1}")
        keep = ok[r, c]
        ok[r, :] = False
        ok[:, c] = False
        ok[r, c] = keep
    return ok


def greedy_assignment(score, cost, method: str = "numba") -> np.ndarray:
    """Greedy maximum-score assignment (paper's Step 4), ties by (cost, row, column).

    Parameters
    ----------
    score, cost : (N, N) arrays
    method : "numba" or "numpy"

    Returns
    -------
    (N,) int array, the column of each row
    """
    s, c = _square(score, "score"), _square(cost)
    if s.shape != c.shape:
        raise ValueError(f"score {s.shape} and cost {c.shape}: expected the same shape")
    n = s.shape[0]
    order = np.lexsort((c.ravel(), -s.ravel()))  # stable: ties keep row-major (row, column) order
    return _scan(order, n, method)


def _scan(order, n, method):
    if method == "numba":
        return greedy_scan_kernel(order, n)
    if method != "numpy":
        raise ValueError(f"method = {method!r}; expected 'numba' or 'numpy'")
    out = np.full(n, -1, dtype=np.int64)
    col_used = np.zeros(n, bool)
    left = n
    for idx in order.tolist():
        r, k = divmod(idx, n)
        if out[r] < 0 and not col_used[k]:
            out[r] = k
            col_used[k] = True
            left -= 1
            if left == 0:
                break
    return out


class GreedyOrder:
    """The pairs of (N, N) ``score`` and ``cost`` sorted by (-score, cost, row, column), kept
    sorted while single scores change; :meth:`assignment` is then :func:`greedy_assignment`."""

    def __init__(self, score, cost):
        s, c = _square(score, "score"), _square(cost)
        if s.shape != c.shape:
            raise ValueError(f"score {s.shape} and cost {c.shape}: expected the same shape")
        self.n = s.shape[0]
        self._neg = -s.ravel()
        self._cost = c.ravel().copy()
        self.order = np.lexsort((self._cost, self._neg))

    def set_score(self, row: int, col: int, score: float) -> None:
        """Give pair (row, col) a new score and move it to its place in the order."""
        idx = int(row) * self.n + int(col)
        order = np.delete(self.order, int(np.flatnonzero(self.order == idx)[0]))
        self._neg[idx] = -float(score)
        neg, cost = self._neg[order], self._cost[order]
        lo = int(np.searchsorted(neg, self._neg[idx], "left"))
        hi = int(np.searchsorted(neg, self._neg[idx], "right"))
        lo, hi = (lo + int(np.searchsorted(cost[lo:hi], self._cost[idx], "left")),
                  lo + int(np.searchsorted(cost[lo:hi], self._cost[idx], "right")))
        pos = lo + int(np.searchsorted(order[lo:hi], idx))
        self.order = np.insert(order, pos, idx)

    def assignment(self, method: str = "numba") -> np.ndarray:
        """(N,) column of each row, as :func:`greedy_assignment` on the current scores."""
        return _scan(self.order, self.n, method)


@numba.njit(cache=True)
def greedy_scan_kernel(order, n):
    """Scan flattened pair indices in ``order``; take a pair whose row and column are free."""
    out = np.full(n, -1, dtype=np.int64)
    col_used = np.zeros(n, dtype=np.bool_)
    left = n
    for t in range(order.shape[0]):
        if left == 0:
            break
        r = order[t] // n
        k = order[t] % n
        if out[r] < 0 and not col_used[k]:
            out[r] = k
            col_used[k] = True
            left -= 1
    return out


def has_perfect_matching(mask) -> bool:
    """Whether the bipartite graph with (N, N) boolean adjacency ``mask`` has a perfect matching."""
    m = np.asarray(mask, dtype=bool)
    n = m.shape[0]
    if n == 0:
        return True
    rows, cols = np.nonzero(m)  # row-major: already the CSR order
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    graph = csr_matrix((np.ones(cols.size, dtype=np.int8), cols.astype(np.int32), indptr), shape=m.shape)
    match = maximum_bipartite_matching(graph, perm_type="column")
    return bool(np.all(match >= 0))


def min_sum_assignment(cost, allowed=None, fixed=None) -> np.ndarray | None:
    """Minimum-total-cost assignment on the allowed pairs (``linear_sum_assignment``), or None.

    Parameters
    ----------
    cost : (N, N) array of finite costs
    allowed : (N, N) bool array, optional
    fixed : {row: column}, optional, 0-based pairs imposed
    """
    c = _square(cost)
    n = c.shape[0]
    ok = _mask(allowed, fixed, n)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if not has_perfect_matching(ok):
        return None
    from scipy.optimize import linear_sum_assignment  # scipy.optimize: 0.3 s to import, only when used

    rows, cols = linear_sum_assignment(np.where(ok, c, np.inf))
    out = np.empty(n, dtype=np.int64)
    out[rows] = cols
    return out


def bottleneck_assignment(cost, allowed=None, fixed=None, floor: float = -np.inf,
                          lower_bound: float = -np.inf):
    """Exact bottleneck assignment: minimise the largest cost, then the total.

    Parameters
    ----------
    cost : (N, N) array of finite costs
    allowed : (N, N) bool array, optional
    fixed : {row: column}, optional, 0-based pairs imposed (their costs count in the maximum)
    floor : float
        A cost already incurred elsewhere (e.g. the longest path of aircraft outside the
        matrix): the objective is ``max(floor, largest cost)``, so every assignment whose
        largest cost is at most ``floor`` is bottleneck-optimal and the total decides.
    lower_bound : float
        A value known not to exceed the bottleneck (e.g. the bottleneck before pairs were
        removed from ``allowed``: removing pairs cannot lower it). The search starts there
        and gallops upwards (1, 2, 4, ... values) before bisecting, so a bottleneck that did
        not move costs one or two matchings. A wrong bound gives a wrong answer.

    Returns
    -------
    (cols, bottleneck) or None
        ``cols`` (N,) int array; ``bottleneck`` the least possible largest cost over the
        allowed pairs, ignoring ``floor`` (-inf for N = 0): the largest cost of ``cols``
        itself unless ``floor`` is higher. None if no perfect matching exists on the
        allowed pairs.
    """
    c = _square(cost)
    n = c.shape[0]
    ok = _mask(allowed, fixed, n)
    if n == 0:
        return np.zeros(0, dtype=np.int64), -np.inf
    if not has_perfect_matching(ok):
        return None
    big = np.where(ok, c, np.inf)
    values = np.unique(c[ok])  # sorted distinct allowed costs
    # the bottleneck is at least every row's and every column's cheapest allowed pair
    lower = max(big.min(axis=1).max(), big.min(axis=0).max(), float(lower_bound))
    lo, hi = int(np.searchsorted(values, lower)), values.size - 1  # values[hi] is feasible
    step = 1
    while lo < hi:  # gallop: values[lo - 1] is known infeasible (or below the bound)
        probe = min(lo + step - 1, hi)
        if has_perfect_matching(ok & (c <= values[probe])):
            hi = probe
            break
        lo = probe + 1
        step *= 2
    while lo < hi:
        mid = (lo + hi) // 2
        if has_perfect_matching(ok & (c <= values[mid])):
            hi = mid
        else:
            lo = mid + 1
    b = float(values[lo])
    limit = max(b, float(floor))
    from scipy.optimize import linear_sum_assignment  # scipy.optimize: 0.3 s to import, only when used

    rows, cols = linear_sum_assignment(np.where(ok & (c <= limit), c, np.inf))
    out = np.empty(n, dtype=np.int64)
    out[rows] = cols
    return out, b
