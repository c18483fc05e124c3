"""The consensus laws for any N (docs/model.md §9.3): the in-degree of the tight formation's graph does not
grow with N (so the paper's per-link gains keep their stability margins), lambda_2 of a bounded-degree G1
on the formation falls as 1/N^2 (the along-track law's slowest mode), and the "+hub" G1 keeps it at 1."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from aircraft import S
from assembly import consensus, graphs, topology
from assembly.scenario import ScenarioError, scenario_from_document
from assembly.scenario.generate import generate
from assembly.shapes import formation_offsets


def _tight_adjacency(n):
    sc = scenario_from_document(tomllib.loads(generate(n, "ring", "v", 0)), Path("g.toml"))
    f = sc.formation
    fr = consensus.track_frame(f.track_point_a_m, f.track_point_b_m)
    T = np.asarray(f.tight_offsets_m)
    X = np.zeros((n, 12))
    X[:, [S.x, S.y, S.h]] = consensus.from_track(T - T.mean(axis=0), fr)
    X[:, S.V] = 150.0
    return sc, topology.adjacency(X, sc.g1_matrix(), sc.topology, variable=True).A


def test_the_tight_formations_in_degree_does_not_grow_with_n():
    deg = {n: _tight_adjacency(n)[1].sum(axis=1).max() for n in (20, 50, 100)}
    assert deg[50] == pytest.approx(deg[20], rel=1e-9) and deg[100] == pytest.approx(deg[20], rel=1e-9)
    assert deg[20] <= 3.0 + 1.0  # G1: 2 nearest + the hub; G2: the few slots within R_c, each weight < 1


@pytest.mark.parametrize("n", [7, 10, 20, 50, 100])
def test_the_hub_keeps_lambda_2_at_one_and_adds_one_in_neighbour(n):
    off = formation_offsets("v", n, 650.0 * np.sqrt(2.0), 100.0)
    base = graphs.g1_edges("nearest:2", n, off)
    hub = graphs.g1_edges("nearest:2+hub", n, off)
    assert set(base) <= set(hub) and set(hub) - set(base) <= {(1, i) for i in range(2, n + 1)}
    assert {i for _, i in hub} == set(range(1, n + 1)) and all((1, i) in hub for i in range(2, n + 1))
    assert graphs.is_strongly_connected(hub, n)
    indeg = np.bincount([i for _, i in hub], minlength=n + 1)[1:]
    assert indeg.max() <= np.bincount([i for _, i in base], minlength=n + 1)[1:].max() + 1
    # every follower hears aircraft 1: L restricted to the followers is (D_f + I) - A_ff with
    # D_f + I diagonally dominant by 1, so every non-zero eigenvalue has a real part >= 1
    assert graphs.algebraic_connectivity(hub, n) >= 1.0 - 1e-9


def test_a_bounded_degree_g1_on_the_formation_loses_connectivity_as_one_over_n_squared():
    lam = {n: graphs.algebraic_connectivity(graphs.g1_edges("nearest:2", n, formation_offsets(
        "v", n, 650.0 * np.sqrt(2.0), 100.0)), n) for n in (20, 40, 80)}
    # doubling N divides lambda_2 by about 4 (a path-like graph: lambda_2 ~ (pi / N)^2)
    assert 3.0 < lam[20] / lam[40] < 5.0 and 3.0 < lam[40] / lam[80] < 5.0


def test_generated_fleets_use_the_hub_and_a_scenario_accepts_it(tmp_path):
    text = generate(20, "ring", "v", 0)
    assert 'g1_edges = "nearest:2+hub"' in text
    sc = scenario_from_document(tomllib.loads(text), tmp_path / "g.toml")
    assert all((1, i) in sc.g1_edges for i in range(2, 21))
    assert 'g1_edges = "paper"' in generate(5, "ring", "v", 0)
    bad = text.replace('"nearest:2+hub"', '"nearest:x+hub"')
    with pytest.raises(ScenarioError, match="g1_edges"):
        scenario_from_document(tomllib.loads(bad), tmp_path / "b.toml")
