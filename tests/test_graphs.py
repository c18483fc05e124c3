"""G1 for any N: strong connectivity and lambda_2 > 0 for every kind at N = 2..100, the
closed-form spectra of the directed and bidirectional rings, the paper's ring at N = 5,
the nearest-K rule, and the consensus decay rate equal to lambda_2."""
import math

import numpy as np
import pytest
from scipy.linalg import expm

from assembly.graphs import (
    adjacency_from_edges,
    algebraic_connectivity,
    g1_edges,
    is_strongly_connected,
    laplacian,
    strong_components,
    symmetrised_connectivity,
)
from assembly.shapes import SHAPES, formation_offsets

NS = range(2, 101)


@pytest.mark.parametrize("kind", ["ring", "chain_ring", "paper"])
def test_ring_kinds_strongly_connected_with_positive_lambda2(kind):
    for n in NS:
        e = g1_edges(kind, n)
        assert is_strongly_connected(e, n) and len(set(e)) == len(e)
        assert algebraic_connectivity(e, n) > 0


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("k", [1, 2, 3])
def test_nearest_k_strongly_connected_for_every_shape(shape, k):
    for n in NS:
        if k > n - 1:
            continue
        off = formation_offsets(shape, n, 1000.0, 100.0)
        e = g1_edges(f"nearest:{k}", n, off)
        assert is_strongly_connected(e, n)
        indeg = adjacency_from_edges(e, n).sum(axis=1)
        assert np.all(indeg >= k)  # every slot receives from its K nearest (plus ring-closing edges)
        if n % 9 == 2:  # lambda_2 on a subset (the eigenvalues cost most of the time)
            assert algebraic_connectivity(e, n) > 0


def test_directed_ring_spectrum_closed_form():
    for n in (2, 3, 5, 17, 64, 100):
        for kind in ("ring", "paper"):  # the paper's ring is a Hamiltonian cycle: the same spectrum
            ev = np.linalg.eigvals(laplacian(g1_edges(kind, n), n))
            ref = 1.0 - np.exp(2j * math.pi * np.arange(n) / n)
            # every closed-form eigenvalue is matched by a computed one
            assert np.abs(ev[:, None] - ref[None, :]).min(axis=0).max() < 1e-9
            lam2 = algebraic_connectivity(g1_edges(kind, n), n)
            assert lam2 == pytest.approx(1.0 - math.cos(2 * math.pi / n), rel=1e-9, abs=1e-12)
            # the symmetric part of a directed ring is half a bidirectional ring
            sym = symmetrised_connectivity(g1_edges(kind, n), n)
            assert sym == pytest.approx(1.0 - math.cos(2 * math.pi / n), rel=1e-9)


def test_bidirectional_ring_lambda2_closed_form():
    for n in range(3, 101):
        e = g1_edges("chain_ring", n)
        ref = 2.0 - 2.0 * math.cos(2 * math.pi / n)
        assert algebraic_connectivity(e, n) == pytest.approx(ref, rel=1e-9)
        assert symmetrised_connectivity(e, n) == pytest.approx(ref, rel=1e-9)
        assert len(e) == 2 * n
    assert algebraic_connectivity(g1_edges("chain_ring", 2), 2) == pytest.approx(2.0)  # one undirected edge


def test_paper_kind_is_the_scenario_ring_at_n5_and_goes_down_left_up_right():
    assert g1_edges("paper", 5) == ((1, 2), (2, 4), (4, 5), (5, 3), (3, 1))  # the paper scenario's ring
    e = g1_edges("paper", 8)
    assert e == ((1, 2), (2, 4), (4, 6), (6, 8), (8, 7), (7, 5), (5, 3), (3, 1))
    for n in range(4, 101):
        pairs = {frozenset(p) for p in g1_edges("paper", n)}
        assert frozenset((2, 3)) not in pairs  # the first two wingmen are not linked (Section 4)


def test_nearest_k_rule_and_ring_closing():
    off = formation_offsets("line_abreast", 5, 1000.0)  # slots at y = 0, -1, +1, -2, +2 km
    e = set(g1_edges("nearest:1", 5, off))
    # 1 hears 2 (tie with 3, lower number); 2 and 3 hear 1; 4 hears 2; 5 hears 3
    # components {1, 2}, {3}, {4}, {5} closed into a ring by their nearest slots: 1 -> 3 (already
    # there), 3 -> 4, 4 -> 5, 5 -> 1
    assert e == {(2, 1), (1, 2), (1, 3), (2, 4), (3, 5)} | {(3, 4), (4, 5), (5, 1)}
    assert is_strongly_connected(sorted(e), 5)
    two = formation_offsets("echelon", 6, 500.0)
    assert strong_components(g1_edges("nearest:1", 6, two), 6) == [[1, 2, 3, 4, 5, 6]]


def test_consensus_decays_at_lambda2():
    n = 12
    e = g1_edges("paper", n)
    L = laplacian(e, n)
    lam2 = algebraic_connectivity(e, n)
    x0 = np.random.default_rng(3).normal(size=n)
    # the disagreement's envelope shrinks as exp(-lambda_2 t): compare two late times
    t1, t2 = 40.0, 80.0
    d1 = np.ptp(expm(-L * t1) @ x0)
    d2 = np.ptp(expm(-L * t2) @ x0)
    assert math.log(d1 / d2) / (t2 - t1) == pytest.approx(lam2, rel=0.05)


@pytest.mark.parametrize("kind,n,kw,match", [
    ("star", 5, {}, "g1 kind"), ("nearest:x", 5, {}, "nearest:K"), ("nearest:2", 5, {}, "offsets_m"),
    ("nearest:5", 5, {"offsets_m": np.zeros((5, 3)) + np.arange(5)[:, None]}, "K in 1..4"),
    ([(1, 1)], 3, {}, "distinct"), ([(1, 4)], 3, {}, "1..3"), ([(1, 2), (1, 2)], 3, {}, "twice"),
    ("ring", 0, {}, "n = 0"),
])
def test_bad_arguments(kind, n, kw, match):
    with pytest.raises(ValueError, match=match):
        g1_edges(kind, n, **kw)


def test_explicit_edges_pass_through():
    assert g1_edges([(1, 2), (2, 1)], 2) == ((1, 2), (2, 1))
    assert not is_strongly_connected(g1_edges([(1, 2), (2, 3)], 3), 3)
