"""The fast guidance layer against its numpy reference implementations, bit for bit.

Every fast function keeps a ``*_reference`` twin (the original numpy code): the follower,
the tight laws, the coordinated arrival, the topology and the potential field, and
``FleetGuidance.step_reference``. A mission flown with the references must write the same
trajectory.csv and events.csv, byte for byte, as one flown with the fast path.
"""
from __future__ import annotations

import numpy as np
import pytest

from assembly import apf, consensus, dubins, topology
from assembly import path_following as pf
from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario


def same(a, b) -> bool:
    """Bitwise equality of float arrays (NaN == NaN, -0 != +0)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


@pytest.mark.parametrize("n", [1, 5, 9, 100])
def test_follow_matches_reference(sc, n):
    rng = np.random.default_rng(n)
    start = np.column_stack([rng.uniform(-20000, 0, n), rng.uniform(-5000, 5000, n), rng.uniform(2500, 3500, n)])
    pts = np.column_stack([rng.uniform(5000, 9000, n), rng.uniform(-3000, 3000, n), np.full(n, 3000.0)])
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad)
    paths = [dubins.plan_path(start[i], rng.uniform(-3, 3), pts[i], 0.3, R, sc.dubins.max_climb_angle_rad)
             for i in range(n)]
    tr = pf.build_tracks(paths, sc.path_following.sample_step_m)
    rows = np.arange(n)
    for _ in range(30):
        s = rng.uniform(0, 1.2, n) * tr.length_m
        k = np.minimum((s / tr.ds_m).astype(int), tr.n_valid - 1)
        pos = np.column_stack([tr.x[rows, k] + rng.normal(0, 300, n), tr.y[rows, k] + rng.normal(0, 300, n),
                               tr.h[rows, k] + rng.normal(0, 50, n)])
        psi, V, sp = rng.uniform(-4, 4, n), rng.uniform(0.5, 200, n), s + rng.normal(0, 100, n)
        a = pf.follow(tr, pos, psi, V, sc.path_following, sp)
        b = pf.follow_reference(tr, pos, psi, V, sc.path_following, sp)
        assert all(same(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("n", [1, 2, 5, 9, 100, 300])
def test_tight_arrival_topology_apf_match_reference(sc, n):
    rng = np.random.default_rng(100 + n)
    f = sc.formation
    for _ in range(20):
        X = rng.normal(size=(n, 12))
        X[:, 0] = rng.uniform(120, 180, n)
        X[:, 8] = rng.uniform(-4, 4, n)
        X[:, 9:12] = rng.normal(size=(n, 3)) * 1500
        A = rng.uniform(0, 1, (n, n)) * (rng.uniform(size=(n, n)) < 0.5)
        off, th0 = rng.normal(size=(n, 3)) * 500, rng.normal(size=n) * 0.05
        assert same(consensus.tight_commands(X, A, off, f.track_point_a_m, f.track_point_b_m, th0, 150.0, sc.gains),
                    consensus.tight_commands_reference(X, A, off, f.track_point_a_m, f.track_point_b_m, th0, 150.0,
                                                       sc.gains))
        L, en = rng.uniform(-10, 20000, n), rng.uniform(size=n) < 0.7
        (va, ta), (vb, tb) = (consensus.coordinated_arrival_speed(L, en, 130.0, 170.0),
                              consensus.coordinated_arrival_speed_reference(L, en, 130.0, 170.0))
        assert same(va, vb) and ta == tb
        q = consensus.to_track(X[:, 9:12], consensus.track_frame(f.track_point_a_m, f.track_point_b_m))
        assert consensus.formation_rms_kernel(q, off) == consensus.formation_error(
            X, off, f.track_point_a_m, f.track_point_b_m)[0]
        assert same(consensus.row_sums(A), A.sum(axis=1))
        P = X[:, 9:12] * 0.5
        g1 = rng.uniform(size=(n, n)) < 0.2
        for variable in (True, False):
            ta_, tb_ = topology.adjacency(P, g1, sc.topology, variable), \
                topology.adjacency_reference(P, g1, sc.topology, variable)
            assert all(same(getattr(ta_, k), getattr(tb_, k)) for k in ("A1", "A2", "A", "distances_m", "D", "L"))
        assert same(apf.repulsive_force(P, ta_.A, sc.apf, ta_.distances_m),
                    apf.repulsive_force_reference(P, ta_.A, sc.apf, ta_.distances_m))


class ReferenceMission(Mission):
    """The mission with every guidance function replaced by its numpy reference."""

    def _guidance_step(self, t):
        orig = (topology.adjacency, apf.repulsive_force, self.guidance.step)
        topology.adjacency = topology.adjacency_reference
        apf.repulsive_force = apf.repulsive_force_reference
        self.guidance.step = self.guidance.step_reference
        try:
            return super()._guidance_step(t)
        finally:
            topology.adjacency, apf.repulsive_force = orig[0], orig[1]
            del self.guidance.step


def _strip(kw):
    kw.pop("check", None)
    return kw


def test_mission_outputs_identical_to_reference(sc, tmp_path, monkeypatch):
    """200 s of the paper mission (assembly, holding, accompanying, tight): same bytes."""
    opt = MissionOptions(fdm="analytic", duration_s=200.0, seed=1, plots=False)
    Mission(sc, opt).run(tmp_path / "fast")
    # the references take no check= argument: drop it
    ref_adj = topology.adjacency_reference
    monkeypatch.setattr(topology, "adjacency_reference",
                        lambda *a, **kw: ref_adj(*a, **_strip(kw)))
    m = ReferenceMission(sc, opt)
    ref = m.guidance.step_reference
    m.guidance.step_reference = lambda *a, **kw: ref(*a, **_strip(kw))
    m.run(tmp_path / "ref")
    for name in ("trajectory.csv", "events.csv"):
        assert (tmp_path / "fast" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes(), name
    assert "TIGHT" in (tmp_path / "ref" / "events.csv").read_text()
