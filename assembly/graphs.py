"""The fixed communication graph G1 for any number of aircraft (Section 3.1).

Edges are 1-based directed ``(from, to)`` pairs, as in a scenario file: ``(j, i)`` means
aircraft i receives from aircraft j (``A[i-1, j-1] = 1`` in :mod:`assembly.topology`). The
Laplacian is ``L = D_in - A`` with ``D_in = diag(sum_j A[i, j])``, so that the consensus
protocol reads ``xdot = -L x``.

:func:`g1_edges` builds G1 by kind:

* ``"ring"``: the directed ring 1 -> 2 -> ... -> N -> 1.
* ``"chain_ring"``: the bidirectional chain 1 <-> 2 <-> ... <-> N closed by N <-> 1 (for
  N = 2 the single pair 1 <-> 2): the undirected cycle.
* ``"nearest:K"``: each slot receives from its K nearest slots of the formation (3-D
  distance between the offsets; distances equal to within :data:`DISTANCE_TIE_M` count as
  equal and go to the lower slot number). If that graph is not strongly connected, its
  strongly connected components C_1, ..., C_m are ordered by their lowest slot number and
  closed into a ring: for each a, one edge from the slot of C_a to the slot of C_(a+1)
  (C_(m+1) = C_1) that are nearest to each other (ties to the lower numbers). A ring of
  strongly connected components is strongly connected, so one pass suffices.
* ``"paper"``: the paper scenario's ring 1 -> 2 -> 4 -> 5 -> 3 -> 1, generalised: from the
  leader down the left side of the V (the even slots 2, 4, 6, ... in increasing order), then
  back up the right side (the odd slots in decreasing order) to the leader. Aircraft 2 and
  3, the first pair of wingmen, are not linked (for N >= 4), as in Section 4. This follows
  the slot numbering of :func:`assembly.shapes.formation_offsets` ("v", "line_abreast").
* ``"KIND+hub"`` (e.g. ``"nearest:2+hub"``): the graph of KIND plus the directed star from
  aircraft 1 to every other aircraft (aircraft 1 broadcasts to the fleet). Every aircraft
  then hears one common node, so lambda_2 stays at about 1 for any N: the disagreement
  with aircraft 1 decays at least as fast as under the edge 1 -> i alone. A graph of bounded
  degree on the formation's lattice instead has lambda_2 ~ 1 / N^2 (``nearest:2`` on a V:
  0.17, 0.032, 0.0044 at N = 10, 20, 50), so its slowest consensus mode slows with N^2.
* a sequence of ``(from, to)`` pairs: an explicit edge list, validated and returned.

Algebraic connectivity of a digraph (:func:`algebraic_connectivity`): the smallest real
part of the eigenvalues of L other than its zero eigenvalue. For a strongly connected G1
zero is a simple eigenvalue and every other one has a positive real part (Olfati-Saber &
Murray, IEEE TAC 49(9), 2004), and this number is the decay rate of the slowest mode of
``xdot = -L x``. For an undirected graph it is Fiedler's lambda_2. Closed forms (tested): a
directed ring has the eigenvalues ``1 - exp(2 pi i k / N)``, so lambda_2 = 1 - cos(2 pi / N);
a bidirectional ring has lambda_2 = 2 - 2 cos(2 pi / N) (N >= 3).
:func:`symmetrised_connectivity` is lambda_2 of the symmetric part ``(L + L^T) / 2`` (for a
balanced digraph, half the Laplacian of its mirror graph, which bounds the disagreement's
decay rate from below).

Losing a node (:func:`bypass_repair`, the bypass rule of the project's loss handling,
docs/interpretation.md): when aircraft k leaves the fleet its edges go with it; if
the rest is not strongly connected, every predecessor j of k (edge j -> k) is linked to
every successor i of k (edge k -> i), i != j. Any directed path of G1 through k, ... j ->
k -> i ..., is then replaced by ... j -> i ..., so the survivors of a strongly connected G1
stay strongly connected (every walk between two survivors survives with each visit to k
short-cut); the tests check it for every single loss of every generated family.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["G1_KINDS", "HUB_SUFFIX", "DISTANCE_TIE_M", "g1_edges", "adjacency_from_edges", "laplacian",
           "strong_components", "is_strongly_connected", "algebraic_connectivity", "symmetrised_connectivity",
           "G1Repair", "bypass_repair", "matrix_algebraic_connectivity"]

G1_KINDS: tuple[str, ...] = ("ring", "chain_ring", "nearest:K", "paper")  # each also as "KIND+hub"
HUB_SUFFIX = "+hub"  # "KIND+hub": KIND plus the star 1 -> every other aircraft
DISTANCE_TIE_M = 1e-6  # "nearest:K": slot distances equal to within this are ties (lattice formations)


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n = {n!r}; expected a number of aircraft >= 1")
    return int(n)


def _check_edges(edges, n: int) -> tuple[tuple[int, int], ...]:
    out = []
    seen = set()
    for e in edges:
        if len(e) != 2:
            raise ValueError(f"g1 edge {e!r}; expected a (from, to) pair")
        if any(isinstance(v, bool) or not float(v).is_integer() for v in e):
            raise ValueError(f"g1 edge {tuple(e)!r}; expected integer aircraft numbers")
        j, i = int(e[0]), int(e[1])
        if not (1 <= j <= n and 1 <= i <= n) or i == j:
            raise ValueError(f"g1 edge {tuple(e)!r}; expected two distinct aircraft numbers in 1..{n}")
        if (j, i) in seen:
            raise ValueError(f"g1 edge {(j, i)!r} is listed twice")
        seen.add((j, i))
        out.append((j, i))
    return tuple(out)


def adjacency_from_edges(edges, n: int) -> np.ndarray:
    """(N, N) adjacency, ``A[to-1, from-1] = 1`` (i receives from j)."""
    n = _check_n(n)
    A = np.zeros((n, n))
    for j, i in _check_edges(edges, n):
        A[i - 1, j - 1] = 1.0
    return A


def laplacian(edges, n: int) -> np.ndarray:
    """In-degree Laplacian ``L = D_in - A`` (rows sum to zero)."""
    A = adjacency_from_edges(edges, n)
    return np.diag(A.sum(axis=1)) - A


def strong_components(edges, n: int) -> list[list[int]]:
    """Strongly connected components (1-based slot lists), ordered by their lowest slot."""
    A = adjacency_from_edges(edges, n)
    _, labels = connected_components(csr_matrix(A), directed=True, connection="strong")
    groups: dict[int, list[int]] = {}
    for k, c in enumerate(labels.tolist()):
        groups.setdefault(c, []).append(k + 1)
    return sorted(groups.values(), key=lambda g: g[0])


def is_strongly_connected(edges, n: int) -> bool:
    """True if every aircraft can reach every other along the directed edges."""
    return len(strong_components(edges, n)) == 1


def algebraic_connectivity(edges, n: int) -> float:
    """Smallest real part of the eigenvalues of L other than its (one) zero eigenvalue.

    The eigenvalue nearest to zero is taken as the zero eigenvalue; 0.0 for N = 1.
    """
    n = _check_n(n)
    if n == 1:
        return 0.0
    ev = np.linalg.eigvals(laplacian(edges, n))
    rest = np.delete(ev, int(np.argmin(np.abs(ev))))
    return float(rest.real.min())


def symmetrised_connectivity(edges, n: int) -> float:
    """Second-smallest eigenvalue of the symmetric part ``(L + L^T) / 2``; 0.0 for N = 1."""
    n = _check_n(n)
    if n == 1:
        return 0.0
    L = laplacian(edges, n)
    return float(np.linalg.eigvalsh(0.5 * (L + L.T))[1])


def _ring(order) -> list[tuple[int, int]]:
    order = list(order)
    if len(order) < 2:
        return []
    return [(order[k], order[(k + 1) % len(order)]) for k in range(len(order))]


def _nearest(n: int, k: int, offsets_m) -> tuple[tuple[int, int], ...]:
    off = np.asarray(offsets_m, dtype=float)
    if off.shape != (n, 3) or not np.all(np.isfinite(off)):
        raise ValueError(f"offsets_m: shape {off.shape}; expected finite ({n}, 3) formation offsets "
                         f"for 'nearest:K'")
    if not 1 <= k <= n - 1:
        raise ValueError(f"nearest:{k}: expected K in 1..{n - 1} for {n} aircraft")
    d = np.linalg.norm(off[:, None, :] - off[None, :, :], axis=-1)
    key = np.round(d / DISTANCE_TIE_M)
    np.fill_diagonal(key, np.inf)
    edges = set()
    slots = np.arange(n)
    for i in range(n):
        nearest = np.lexsort((slots, key[i]))[:k]  # by distance, ties to the lower slot
        edges.update((int(j) + 1, i + 1) for j in nearest)
    comps = strong_components(sorted(edges), n)
    if len(comps) > 1:
        for a in range(len(comps)):
            src, dst = np.array(comps[a]) - 1, np.array(comps[(a + 1) % len(comps)]) - 1
            sub = key[np.ix_(src, dst)]
            u, v = np.unravel_index(int(np.argmin(sub)), sub.shape)  # first minimum: lowest (u, v)
            edges.add((int(src[u]) + 1, int(dst[v]) + 1))
    return tuple(sorted(edges, key=lambda e: (e[1], e[0])))


def g1_edges(kind, n: int, offsets_m=None) -> tuple[tuple[int, int], ...]:
    """G1 as 1-based directed ``(from, to)`` edges (see the module docstring).

    Parameters
    ----------
    kind : "ring", "chain_ring", "nearest:K" (K an integer in 1..N-1), "paper", any of them
        followed by "+hub", or a sequence of (from, to) pairs
    n : int, number of aircraft, >= 1
    offsets_m : (N, 3) array, the formation offsets; required by "nearest:K"

    Returns
    -------
    tuple of (from, to) int pairs, no duplicates, no self-loops (empty for N = 1)
    """
    n = _check_n(n)
    if not isinstance(kind, str):
        return _check_edges(kind, n)
    if kind.endswith(HUB_SUFFIX):
        base = g1_edges(kind[:-len(HUB_SUFFIX)], n, offsets_m)
        edges = set(base) | {(1, i) for i in range(2, n + 1)}
        return tuple(sorted(edges, key=lambda e: (e[1], e[0])))
    if kind == "ring":
        return tuple(_ring(range(1, n + 1)))
    if kind == "chain_ring":
        if n == 2:
            return ((1, 2), (2, 1))
        return tuple(e for a, b in _ring(range(1, n + 1)) for e in ((a, b), (b, a)))
    if kind == "paper":
        left = list(range(2, n + 1, 2))
        right = list(range(3, n + 1, 2))[::-1]
        return tuple(_ring([1] + left + right))
    if kind.startswith("nearest:"):
        tail = kind[len("nearest:"):]
        if not tail.isdigit():
            raise ValueError(f"g1 kind {kind!r}; expected 'nearest:K' with K a positive integer")
        if offsets_m is None:
            raise ValueError(f"g1 kind {kind!r} needs the formation offsets (offsets_m)")
        return _nearest(n, int(tail), offsets_m)
    raise ValueError(f"g1 kind {kind!r}; expected one of ring, chain_ring, nearest:K, paper, or an edge list")


class G1Repair(NamedTuple):
    """The result of :func:`bypass_repair` on an (N, N) G1 adjacency (``A[i, j]``: i receives from j).

    ``A`` (N, N): the repaired adjacency (the lost rows and columns zero); ``added``: the bypass
    edges as 1-based ``(from, to)`` pairs (empty when the survivors stayed strongly connected);
    ``strongly_connected``: of the survivors' subgraph; ``lambda2_before`` / ``lambda2_after``:
    :func:`algebraic_connectivity` of the graph before the loss (over the aircraft still in it)
    and of the survivors' repaired subgraph.
    """

    A: np.ndarray
    added: tuple
    strongly_connected: bool
    lambda2_before: float
    lambda2_after: float


def matrix_algebraic_connectivity(A: np.ndarray, members=None) -> float:
    """:func:`algebraic_connectivity` of the subgraph of adjacency ``A`` (``A[i, j]``: i receives
    from j) on the 0-based ``members`` (all when None); 0.0 for one node."""
    A = np.asarray(A, dtype=float)
    idx = np.arange(A.shape[0]) if members is None else np.asarray(members, dtype=int)
    sub = (A[np.ix_(idx, idx)] != 0).astype(float)
    np.fill_diagonal(sub, 0.0)
    edges = [(int(j) + 1, int(i) + 1) for i, j in zip(*np.nonzero(sub))]
    return algebraic_connectivity(edges, idx.size)


def bypass_repair(A: np.ndarray, lost, members=None) -> G1Repair:
    """G1 without the aircraft ``lost``, with bypass edges where the rest falls apart.

    Parameters
    ----------
    A : (N, N) adjacency, nonzero where i receives from j (the diagonal is ignored)
    lost : iterable of 0-based aircraft leaving now (removed one at a time, in order)
    members : iterable of 0-based aircraft in the graph before this loss (None: all N);
        aircraft outside it are already gone and stay disconnected

    Returns
    -------
    G1Repair. For each lost k in turn: its edges are dropped; if the remaining members are not
    strongly connected, each predecessor j of k (A[k, j] != 0) gets an edge to each successor i
    of k (A[i, k] != 0), i != j, that it did not have (the module docstring).
    """
    G = (np.asarray(A) != 0).astype(float)
    n = G.shape[0]
    if G.shape != (n, n):
        raise ValueError(f"bypass_repair A: shape {G.shape}; expected a square adjacency")
    np.fill_diagonal(G, 0.0)
    alive = np.zeros(n, dtype=bool)
    alive[np.arange(n) if members is None else np.asarray(list(members), dtype=int)] = True
    before = matrix_algebraic_connectivity(G, np.flatnonzero(alive))
    added = []
    for k in lost:
        k = int(k)
        if not 0 <= k < n or not alive[k]:
            raise ValueError(f"bypass_repair: aircraft index {k} is not a member of the graph")
        pred = [j for j in np.flatnonzero(G[k]) if alive[j]]
        succ = [i for i in np.flatnonzero(G[:, k]) if alive[i]]
        G[k, :] = 0.0
        G[:, k] = 0.0
        alive[k] = False
        rest = np.flatnonzero(alive)
        if rest.size > 1 and not _strong(G, rest):
            for j in pred:
                for i in succ:
                    if i != j and G[i, j] == 0.0:
                        G[i, j] = 1.0
                        added.append((int(j) + 1, int(i) + 1))
    rest = np.flatnonzero(alive)
    return G1Repair(G, tuple(added), bool(rest.size <= 1 or _strong(G, rest)), before,
                    matrix_algebraic_connectivity(G, rest))


def _strong(G: np.ndarray, idx: np.ndarray) -> bool:
    """The subgraph of G on ``idx`` is strongly connected."""
    sub = G[np.ix_(idx, idx)]
    n_comp, _ = connected_components(csr_matrix(sub), directed=True, connection="strong")
    return n_comp == 1
