"""Variable topology (Section 3.1): weights, G1 checks, Laplacians, consensus rate."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from assembly.graphs import adjacency_from_edges, g1_edges, is_strongly_connected, strong_components
from assembly.topology import TopologyParams, adjacency, link_weight

from conftest import fleet_at

DEFAULT_G1_EDGES = g1_edges("paper", 5)

P = TopologyParams()
METHODS = pytest.mark.parametrize("method", ["numpy", "numba"])


def test_weight_function_values_of_the_paper():
    assert link_weight(0.0, P) == pytest.approx(1 / (1 + math.exp(-9)), rel=1e-12)
    assert link_weight(0.0, P) > 0.9998
    assert link_weight(0.6 * P.comm_radius_m, P) == pytest.approx(0.5, abs=1e-12)
    assert link_weight(P.comm_radius_m, P) == pytest.approx(0.0025, abs=1e-4)
    z = np.linspace(0, 3000, 301)
    assert np.all(np.diff(link_weight(z, P)) < 0)


def test_edge_convention_and_default_ring_is_strongly_connected():
    assert DEFAULT_G1_EDGES == ((1, 2), (2, 4), (4, 5), (5, 3), (3, 1))
    A1 = adjacency_from_edges(DEFAULT_G1_EDGES, 5)
    assert A1[1, 0] == 1 and A1[0, 1] == 0  # edge 1 -> 2: aircraft 2 receives from 1
    assert A1[1, 2] == 0 and A1[2, 1] == 0  # 2 and 3 not linked
    assert is_strongly_connected(DEFAULT_G1_EDGES, 5)
    assert A1.sum() == 5


def test_a_chain_is_not_strongly_connected():
    chain = [(1, 2), (2, 3), (3, 4), (4, 5)]  # 5 cannot reach 1
    assert not is_strongly_connected(chain, 5) and len(strong_components(chain, 5)) == 5


@METHODS
def test_adjacency_rules_and_laplacian_rows(method):
    rng = np.random.default_rng(3)
    pos = rng.uniform(-2500, 2500, (12, 3))
    g1 = np.zeros((12, 12))
    for k in range(12):
        g1[(k + 1) % 12, k] = 1
    topo = adjacency(fleet_at(pos), g1, P, method=method)
    z = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    off = ~np.eye(12, dtype=bool)
    within = (z <= P.comm_radius_m) & off & (g1 == 0)
    assert np.allclose(topo.A2[within], link_weight(z[within], P))
    assert np.all(topo.A2[~within] == 0)
    assert np.all(topo.A2[g1 == 1] == 0)
    assert np.allclose(topo.A, topo.A1 + topo.A2)
    assert np.allclose(topo.L.sum(axis=1), 0.0, atol=1e-12)
    assert np.allclose(topo.L, topo.L1 + topo.L2)
    assert np.allclose(np.diag(topo.D), topo.A.sum(axis=1))
    assert np.all(np.diag(topo.A) == 0)
    static = adjacency(fleet_at(pos), g1, P, variable=False, method=method)
    assert np.all(static.A2 == 0) and np.allclose(static.A, g1)


@METHODS
def test_variable_link_forms_between_2_and_3_when_close(method):
    A1 = adjacency_from_edges(DEFAULT_G1_EDGES, 5)
    pos = fleet_at(np.array([[0, 0, 0], [5000, 500, 0], [5000, -500, 0], [20000, 0, 0], [-20000, 0, 0]],
                            float))
    topo = adjacency(pos, A1, P, method=method)
    w = link_weight(1000.0, P)
    assert topo.A2[1, 2] == pytest.approx(w) and topo.A2[2, 1] == pytest.approx(w)
    assert adjacency(pos, A1, P, variable=False, method=method).A[1, 2] == 0


@METHODS
def test_each_aircraft_weighs_links_by_what_it_knows(method):
    A1 = adjacency_from_edges(DEFAULT_G1_EDGES, 5)
    X = fleet_at(np.array([[0, 0, 0], [5000, 500, 0], [5000, -500, 0], [20000, 0, 0], [-20000, 0, 0]], float))
    Xh = np.stack([X] * 5)
    Xh[1, 2, 10] = 500.0 + 1500.0  # aircraft 2 believes 3 is 1500 m from it (it is 1000 m)
    heard = np.ones((5, 5), bool)
    heard[0, 1] = False  # aircraft 1 has not heard 2 (a G1 link: 2 -> 1 is not in the ring; 3 -> 1 is)
    heard[0, 2] = False
    topo = adjacency(X, A1, P, Xh=Xh, heard=heard, method=method)
    assert topo.A2[1, 2] == pytest.approx(link_weight(1500.0, P))
    assert topo.A2[2, 1] == pytest.approx(link_weight(1000.0, P))  # 3 knows the truth
    assert topo.A[0, 2] == 0.0 and A1[0, 2] == 1.0  # the G1 edge 3 -> 1 carries nothing unheard


def test_consensus_converges_at_the_algebraic_connectivity_rate():
    rng = np.random.default_rng(11)
    n = 8
    pos = rng.uniform(-1500, 1500, (n, 3))
    ring = np.zeros((n, n))
    for k in range(n):  # undirected ring: both directions
        ring[(k + 1) % n, k] = ring[k, (k + 1) % n] = 1
    topo = adjacency(fleet_at(pos), ring, P)
    L = topo.L
    assert np.allclose(L, L.T)
    lam2 = float(np.sort(np.linalg.eigvalsh(L))[1])  # L is symmetric here
    assert lam2 > 0
    x0 = rng.normal(size=n)
    e0 = np.linalg.norm(x0 - x0.mean())
    ts = np.linspace(0, 30, 61)
    errs = np.array([np.linalg.norm(expm(-L * t) @ x0 - x0.mean()) for t in ts])
    assert np.all(errs <= np.exp(-lam2 * ts) * e0 * (1 + 1e-9) + 1e-12)  # bound
    x_end = expm(-L * ts[-1]) @ x0
    assert np.allclose(x_end.mean(), x0.mean())  # the average is conserved (symmetric L)
    late = errs > 1e-9
    slope = np.polyfit(ts[late][-20:], np.log(errs[late][-20:]), 1)[0]
    assert slope == pytest.approx(-lam2, rel=0.05)  # the rate is lambda_2, not faster


def test_bad_params():
    with pytest.raises(ValueError, match="comm_radius_m"):
        TopologyParams(comm_radius_m=0.0)
    with pytest.raises(ValueError, match="g1"):
        adjacency(np.zeros((3, 12)), np.zeros((4, 4)), P)
    with pytest.raises(ValueError, match="X"):
        adjacency(np.zeros((3, 3)), np.zeros((3, 3)), P)
