"""G1 repair after a loss (assembly.graphs.bypass_repair): for every generated G1 family
(paper, ring, chain_ring, nearest:K) at N = 3..20 and every single lost node, the survivors'
graph is strongly connected, checked by an independent breadth-first search; bypass edges are
added only where the rest falls apart, and only between predecessors and successors of the
lost node; repeated losses down to two survivors stay connected; lambda_2 has the closed form
of a directed ring before and after a ring loses a node."""
import math
from collections import deque

import numpy as np
import pytest

from assembly.graphs import adjacency_from_edges, bypass_repair, g1_edges
from assembly.shapes import formation_offsets

NS = range(3, 21)


def _reaches_all(A: np.ndarray, nodes: list[int], start: int, reverse: bool) -> bool:
    """Breadth-first search over the edges j -> i (A[i, j] != 0), or against them."""
    seen = {start}
    todo = deque([start])
    while todo:
        u = todo.popleft()
        nxt = [i for i in nodes if (A[u, i] if reverse else A[i, u]) and i not in seen]
        seen.update(nxt)
        todo.extend(nxt)
    return seen == set(nodes)


def strongly_connected_bfs(A: np.ndarray, nodes: list[int]) -> bool:
    """Every node reaches, and is reached from, the first one (an implementation independent of scipy)."""
    return len(nodes) <= 1 or (_reaches_all(A, nodes, nodes[0], False)
                               and _reaches_all(A, nodes, nodes[0], True))


def _families(n: int):
    off = formation_offsets("v", n, 1000.0, 100.0)
    out = {"paper": g1_edges("paper", n), "ring": g1_edges("ring", n),
           "chain_ring": g1_edges("chain_ring", n)}
    for k in (1, 2, 3):
        if k <= n - 1:
            out[f"nearest:{k}"] = g1_edges(f"nearest:{k}", n, off)
    return out


@pytest.mark.parametrize("n", NS)
def test_every_single_loss_of_every_family_leaves_the_survivors_strongly_connected(n):
    for kind, edges in _families(n).items():
        A = adjacency_from_edges(edges, n)
        for k in range(n):
            rep = bypass_repair(A, [k])
            rest = [i for i in range(n) if i != k]
            assert rep.strongly_connected, (kind, n, k)
            assert strongly_connected_bfs(rep.A, rest), (kind, n, k)
            assert not rep.A[k].any() and not rep.A[:, k].any()  # the lost node keeps no edge
            assert rep.lambda2_after > 0.0, (kind, n, k)
            without = A.copy()
            without[k, :] = 0.0
            without[:, k] = 0.0
            if strongly_connected_bfs(without, rest):
                assert rep.added == (), (kind, n, k)  # nothing added where nothing fell apart
            pred = set(np.flatnonzero(A[k]) + 1)
            succ = set(np.flatnonzero(A[:, k]) + 1)
            for a, b in rep.added:  # bypass edges: predecessor -> successor, new, no self-loop
                assert a in pred and b in succ and a != b and A[b - 1, a - 1] == 0.0, (kind, n, k, (a, b))


def test_a_directed_ring_gets_exactly_the_bypass_edge_and_the_ring_lambda2():
    n = 7
    A = adjacency_from_edges(g1_edges("ring", n), n)
    rep = bypass_repair(A, [3])  # aircraft 4 of 1 -> 2 -> ... -> 7 -> 1
    assert rep.added == ((3, 5),)
    assert rep.lambda2_before == pytest.approx(1.0 - math.cos(2.0 * math.pi / n), abs=1e-12)
    assert rep.lambda2_after == pytest.approx(1.0 - math.cos(2.0 * math.pi / (n - 1)), abs=1e-12)


def test_the_paper_ring_loses_aircraft_2_and_links_1_to_4():
    A = adjacency_from_edges(g1_edges("paper", 5), 5)  # 1 -> 2 -> 4 -> 5 -> 3 -> 1
    rep = bypass_repair(A, [1])
    assert rep.added == ((1, 4),)
    assert rep.A[3, 0] == 1.0 and strongly_connected_bfs(rep.A, [0, 2, 3, 4])


@pytest.mark.parametrize("kind", ["paper", "ring", "chain_ring", "nearest:2"])
def test_losses_one_after_another_down_to_two_survivors(kind):
    rng = np.random.default_rng(11)
    for n in (5, 9, 14):
        edges = _families(n)[kind]
        A = adjacency_from_edges(edges, n)
        members = list(range(n))
        for k in rng.permutation(n)[: n - 2]:
            rep = bypass_repair(A, [int(k)], members=members)
            members.remove(int(k))
            assert rep.strongly_connected and strongly_connected_bfs(rep.A, members), (kind, n, members)
            A = rep.A


def test_a_node_that_is_not_a_member_is_refused():
    A = adjacency_from_edges(g1_edges("ring", 4), 4)
    with pytest.raises(ValueError, match="not a member"):
        bypass_repair(A, [2], members=[0, 1, 3])
