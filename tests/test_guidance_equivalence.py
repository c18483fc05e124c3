"""Every numba kernel of the guidance layer against its numpy reference, at rtol 1e-12.

The project's rule for fast paths: the numpy code of ``name`` is the specification and
``name_kernel`` its numba twin, selected with ``method=``. The two must agree to 1e-12
relative (they may differ in the last bits: numba's transcendental functions and its order
of summation are not numpy's) over the envelope the mission uses; bit-identity is required
only of the same path run twice (reproducibility). A mission flown on either path must give
the same flight to within a stated tolerance.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from assembly import allocation, apf, consensus, dubins, formation, guidance, topology
from assembly import kinematic_fleet as kf
from assembly import path_following as pf
from assembly import topology_field as tfm
from assembly.guidance import FleetGuidance
from assembly.mission import Mission, MissionOptions
from assembly.phases import Phase
from assembly.scenario import load_scenario

RTOL, ATOL = 1e-12, 1e-12  # atol for entries that are exactly 0 on one path
SIZES = pytest.mark.parametrize("n", [1, 2, 5, 9, 100])


def close(a, b, rtol=RTOL, atol=ATOL) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=atol, equal_nan=True)


def random_fleet(rng, n, spread_m=1500.0):
    X = rng.normal(size=(n, 12)) * 0.1
    X[:, 0] = rng.uniform(120, 180, n)
    X[:, 8] = rng.uniform(-4, 4, n)
    X[:, 9:12] = rng.normal(size=(n, 3)) * spread_m + [0.0, 0.0, 3000.0]
    return X


def random_beliefs(rng, X):
    """Beliefs off the truth by a few metres and degrees; the own row exact."""
    n = X.shape[0]
    Xh = topology.perfect_beliefs(X) + rng.normal(size=(n, n, 12)) * np.r_[[1, 0.01, 0.01, .01, .01, .01,
                                                                           .02, .02, .05, 30, 30, 10]]
    Xh[np.arange(n), np.arange(n)] = X
    return Xh


@SIZES
def test_follow_kernel_matches_follow(paper, n):
    sc = paper
    rng = np.random.default_rng(n)
    start = np.column_stack([rng.uniform(-20000, 0, n), rng.uniform(-5000, 5000, n),
                             rng.uniform(2500, 3500, n)])
    pts = np.column_stack([rng.uniform(5000, 9000, n), rng.uniform(-3000, 3000, n), np.full(n, 3000.0)])
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    paths = [dubins.plan_path(start[i], rng.uniform(-3, 3), pts[i], 0.3, R, sc.dubins.max_climb_angle_rad)
             for i in range(n)]
    tr = pf.build_tracks(paths, sc.path_following.sample_step_m)
    rows = np.arange(n)
    for trial in range(30):
        s = rng.uniform(0, 1.2, n) * tr.length_m
        k = np.minimum((s / tr.ds_m).astype(int), tr.n_valid - 1)
        pos = np.column_stack([tr.x[rows, k] + rng.normal(0, 300, n), tr.y[rows, k] + rng.normal(0, 300, n),
                               tr.h[rows, k] + rng.normal(0, 50, n)])
        psi, V = rng.uniform(-4, 4, n), rng.uniform(0.5, 200, n)
        sp = None if trial % 5 == 0 else s + rng.normal(0, 100, n)  # both the windowed and the full search
        a = pf.follow(tr, pos, psi, V, sc.path_following, sp, method="numba")
        b = pf.follow(tr, pos, psi, V, sc.path_following, sp, method="numpy")
        assert all(close(x, y) for x, y in zip(a, b))


@SIZES
def test_tight_commands_kernel_matches_tight_commands(paper, n):
    sc = paper
    rng = np.random.default_rng(100 + n)
    frame = consensus.track_frame(sc.formation.track_point_a_m, sc.formation.track_point_b_m)
    for form in ("slot", "formation_centre"):
        limits = sc.guidance.replace(track_error_form=form)
        for _ in range(20):
            X = random_fleet(rng, n)
            A = rng.uniform(0, 1, (n, n)) * (rng.uniform(size=(n, n)) < 0.5)
            off, th0 = rng.normal(size=(n, 3)) * 500, rng.normal(size=n) * 0.05
            for Xh in (None, random_beliefs(rng, X)):
                a, b = (consensus.tight_commands(X, A, off, frame, th0, 150.0, sc.gains, limits, Xh=Xh,
                                                 method=m) for m in ("numba", "numpy"))
                assert close(a, b)


@SIZES
def test_arrival_topology_and_field_kernels_match_their_references(paper, n):
    sc = paper
    rng = np.random.default_rng(200 + n)
    for _ in range(20):
        L, en = rng.uniform(-10, 20000, n), rng.uniform(size=n) < 0.7
        (va, ta), (vb, tb) = (consensus.coordinated_arrival_speed(L, en, 130.0, 170.0, method=m)
                              for m in ("numba", "numpy"))
        assert close(va, vb) and close(ta, tb)
        X = random_fleet(rng, n, spread_m=800.0)
        Xh = random_beliefs(rng, X)
        g1 = rng.uniform(size=(n, n)) < 0.2
        heard = rng.uniform(size=(n, n)) < 0.9
        for variable in (True, False):
            for beliefs, h in ((None, None), (Xh, heard)):
                ta_, tb_ = (topology.adjacency(X, g1, sc.topology, variable, Xh=beliefs, heard=h, method=m)
                            for m in ("numba", "numpy"))
                assert all(close(getattr(ta_, k), getattr(tb_, k)) for k in ("A1", "A2", "A", "distances_m"))
                Fa, Fb = (apf.repulsive_force(X, ta_.A, sc.apf, Xh=beliefs, method=m)
                          for m in ("numba", "numpy"))
                assert close(Fa, Fb, rtol=1e-11)  # sums of pair forces up to 1e4 m/s
        prev_links, prev_active = rng.uniform(size=(n, n)) < 0.5, rng.uniform(size=n) < 0.5
        la, lb = (topology.link_state(ta_.A2, 0.5, Fa, prev_links, prev_active, method=m)
                  for m in ("numba", "numpy"))
        assert all(np.array_equal(x, y) for x, y in zip(la, lb))
        # fed back its own result, nothing has changed; one flipped entry is a change
        for m in ("numba", "numpy"):
            assert topology.link_state(ta_.A2, 0.5, Fa, la[0], la[1], method=m)[2:] == (False, False)
            flipped = la[1].copy()
            flipped[-1] = not flipped[-1]
            assert topology.link_state(ta_.A2, 0.5, Fa, la[0], flipped, method=m)[2:] == (False, True)


@SIZES
def test_topology_and_field_in_one_call_matches_the_three_references(paper, n):
    """adjacency + repulsion (mask A) + link state fused: equal to the three numpy references, and the
    same as calling the three numba kernels one by one (the mission's piecewise path)."""
    sc = paper
    rng = np.random.default_rng(70 + n)
    X = random_fleet(rng, n, spread_m=700.0)
    g1 = rng.uniform(size=(n, n)) < 0.3
    prev_links, prev_active = rng.uniform(size=(n, n)) < 0.5, rng.uniform(size=n) < 0.5
    for variable in (True, False):
        pk = tfm.pack_field_params(sc.topology, sc.apf, variable, 0.5)
        for Xh, heard in ((topology.perfect_beliefs(X), np.ones((n, n), dtype=bool)),
                          (random_beliefs(rng, X), rng.uniform(size=(n, n)) < 0.9)):
            a, b = (tfm.topology_and_field(X, Xh, g1, heard, pk, prev_links, prev_active, sc.topology, sc.apf,
                                           method=m) for m in ("numba", "numpy"))
            for k in ("A1", "A2", "A", "distances_m"):
                assert close(getattr(a.topo, k), getattr(b.topo, k)), k
            assert close(a.F, b.F, rtol=1e-11)  # sums of pair forces up to 1e4 m/s
            assert np.array_equal(a.linked, b.linked) and np.array_equal(a.active, b.active)
            assert (a.links_changed, a.field_changed) == (b.links_changed, b.field_changed)
            topo = topology.adjacency(X, g1, sc.topology, variable, Xh=Xh, heard=heard)
            F = apf.repulsive_force(X, topo.A, sc.apf, Xh=Xh)
            assert np.array_equal(topo.A, a.topo.A) and np.array_equal(F, a.F)
        if n > 1 and variable:
            assert np.any(a.topo.A2 > 0) and np.any(a.F != 0)  # the draw exercises G2 and the field


@SIZES
def test_track_formation_rms_kernel_matches_its_reference(paper, n):
    rng = np.random.default_rng(50 + n)
    frame = consensus.track_frame([0.0, 0.0, 3000.0], [8000.0, 3000.0, 3400.0])
    P = rng.normal(size=(n, 3)) * 900.0 + [4000.0, 1500.0, 3200.0]
    off = rng.normal(size=(n, 3)) * 600.0
    a, b = (consensus.track_formation_rms(P, frame, off, method=m) for m in ("numba", "numpy"))
    assert close(a, b)
    # the error is about the formation's centre: moving the whole fleet changes nothing
    assert close(consensus.track_formation_rms(P + [250.0, -40.0, 12.0], frame, off), a, rtol=1e-9)


# The whole guidance step: the numba path forms the commands in one fused call
# (assembly.guidance_kernel), the numpy path piece by piece on the references.
STEP_VARIANTS = {
    "paper": {},
    "paper_laws": {"guidance.arrival_speed": "paper", "guidance.accompany_lateral": "wings_level",
                   "guidance.track_error_form": "formation_centre", "guidance.standby_field": True},
    "imperfect_beliefs": {},
    # the tactical layer: its resolution computed first and handed to the fused call
    "layered": {"avoidance.method": "layered"},
    "layered_intent": {"avoidance.method": "layered", "avoidance.detector": "intent"},
    "layered_cpa": {"avoidance.method": "layered", "avoidance.detector": "cpa",
                    "avoidance.resolution_owns_vertical": False},
}


@pytest.mark.parametrize("variant", sorted(STEP_VARIANTS))
def test_the_fused_guidance_step_matches_the_piecewise_references_in_every_phase(variant):
    """A kinematic paper mission (STANDBY to COMPLETE) flown on the numba guidance, with a numpy
    guidance fed the same states in lockstep: the same events at every step, commands at 1e-12."""
    sc = load_scenario("paper", STEP_VARIANTS[variant])
    f = sc.formation
    pts = formation.assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad)
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    al = allocation.allocate_paper(sc.aircraft.position_m, sc.aircraft.yaw_rad, pts, f.heading_rad, R,
                                   sc.dubins.max_climb_angle_rad, fixed=sc.allocation.fixed)
    gs = {m: FleetGuidance(sc, method=m) for m in ("numba", "numpy")}
    if sc.avoidance.detector in ("arcs", "intent"):
        # the arcs' and intents' numpy reference is a Python loop over pairs and chords (minutes for a
        # mission); its agreement with the kernel is tests/test_avoidance.py's and tests/test_intent.py's:
        # here the piecewise step detects on the kernel, and the fused resolution is what is compared
        gs["numpy"].tactical.method = "numba"
    X = kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps)
    p = kf.KinematicParams(bank_limit_rad=np.radians(35.0))
    G1, n, rng = sc.g1_matrix(), sc.n, np.random.default_rng(7)
    seen, resolutions = set(), 0
    for k in range(int(600.0 / 0.1)):
        t = 0.1 * k
        if k == 10:
            ev = [g.start_assembly(t, al.paths, al.assignment) for g in gs.values()]
            assert ev[0] == ev[1]
        Xh = heard = None
        if variant == "imperfect_beliefs":
            Xh = random_beliefs(rng, X)
            heard = rng.uniform(size=(n, n)) < 0.8
        topo = topology.adjacency(X, G1, sc.topology, Xh=Xh, heard=heard)
        F = apf.repulsive_force(X, topo.A, sc.apf, Xh=Xh)
        out = {m: g.step(t, X, topo.A, F, Xh=Xh, heard=heard) for m, g in gs.items()}
        a, b = out["numba"], out["numpy"]
        assert a.events == b.events, t
        resolutions += sum(e[2] == "resolution_start" for e in a.events)
        assert close(a.cmd, b.cmd, rtol=1e-12, atol=1e-9), (t, a.cmd - b.cmd)
        assert close(a.T_star_s, b.T_star_s) and np.array_equal(a.V_h_mps, b.V_h_mps)
        assert close(a.remaining_m, b.remaining_m)
        assert np.array_equal(gs["numba"].phase, gs["numpy"].phase)
        seen.update(int(q) for q in gs["numba"].phase)
        X = kf.step(X, a.cmd, 0.1, p)
        if gs["numba"].machine.fleet_phase == Phase.COMPLETE:
            break
    if variant != "imperfect_beliefs":  # the noisy beliefs need not settle the formation in 600 s
        assert seen == {int(q) for q in Phase}, seen
    if variant.startswith("layered"):  # the paper's 2-3 encounter is resolved, on both paths alike
        assert resolutions > 0


@SIZES
def test_blend_phase_laws_and_finish_kernels_match_their_references(n):
    rng = np.random.default_rng(300 + n)
    for _ in range(40):
        V, psi, gam = rng.uniform(0.5, 200, n), rng.uniform(-9, 9, n), rng.uniform(-0.3, 0.3, n)
        F = rng.normal(size=(n, 3)) * rng.choice([0.1, 10.0, 1e4], size=(n, 1))
        F[rng.uniform(size=n) < 0.4] = 0.0  # aircraft the field does not reach
        gain, cap = rng.choice([0.0, 2.0]), rng.choice([0.9, np.inf])
        a, b = (guidance.blend_field(V, psi, gam, F, gain, cap, method=m) for m in ("numba", "numpy"))
        assert all(close(x, y) for x, y in zip(a, b))
        X = random_fleet(rng, n)
        ph = rng.integers(0, 6, n)
        args = (ph, True, rng.uniform(130, 170, n), rng.uniform(-3, 3, n), rng.uniform(2900, 3100, n), X,
                0.087, 10.0, rng.normal(size=n) * 0.3, rng.uniform(-3, 3, n), rng.normal(size=n) * 0.05,
                rng.uniform(130, 170, n), rng.uniform(130, 170, n), rng.normal(size=(n, 4)),
                rng.normal(size=n) * 0.05, F)
        for wings_level in (False, True):
            for standby_field in (False, True):
                la, lb = (guidance.phase_laws(*args, wings_level, standby_field, method=m)
                          for m in ("numba", "numpy"))
                assert all(close(x, y) for x, y in zip(la, lb))
        law, Fm = la
        V0 = rng.uniform(130, 170, n)
        for prev in (None, V0):
            ca, cb = (guidance.finish_commands(
                a[0], a[1], a[2], Fm, law, args[14], 130.0, 170.0, 0.17, prev, 0.1,
                method=m) for m in ("numba", "numpy"))
            assert close(ca, cb)


def test_the_same_path_twice_gives_the_same_bits(paper, tmp_path):
    opt = MissionOptions(fdm="analytic", duration_s=60.0, seed=1, plots=False)
    for sub in ("a", "b"):
        Mission(paper, opt).run(tmp_path / sub)
    for name in ("trajectory.csv", "topology.csv", "events.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_a_mission_on_the_numpy_references_flies_the_same_flight(paper, tmp_path):
    """340 s of the paper mission (assembly, the 2-3 encounter, holding, accompanying, tight,
    complete) with every guidance kernel replaced by its numpy reference: the same events at
    the same guidance steps, and positions within 0.1 m (the paths differ only in last bits)."""
    runs = {}
    for method in ("numba", "numpy"):
        opt = MissionOptions(fdm="analytic", duration_s=340.0, seed=1, plots=False, method=method)
        Mission(paper, opt).run(tmp_path / method)
        runs[method] = (pd.read_csv(tmp_path / method / "trajectory.csv"),
                        pd.read_csv(tmp_path / method / "events.csv", keep_default_na=False))
    (ta, ea), (tb, eb) = runs["numba"], runs["numpy"]
    for c in ("x", "y", "h"):
        assert np.abs(ta[c] - tb[c]).max() < 0.1, c
    for c in ("V", "phi", "theta"):
        assert np.abs(ta[c] - tb[c]).max() < 1e-3, c
    assert list(ea.event) == list(eb.event) and list(ea.t) == list(eb.t)
    assert "TIGHT" in set(ea.detail) and "complete" in set(ea.event) and "apf_on" in set(ea.event)
