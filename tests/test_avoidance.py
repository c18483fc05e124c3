"""The layered method's building blocks (assembly.deconfliction, assembly.avoidance).

What each check verifies:

* ``closest_approach`` against the closed form of two straight-line motions, and against a
  brute-force minimum over sampled times;
* ``layered_altitude``: leaves and rejoins the path's end altitudes at the flight-path bound,
  never beyond the layer;
* ``assign_layers``: a proper colouring (no conflicting pair shares a layer) where enough
  layers are allowed; the envelope bound on the colours is respected;
* ``plan_layers``: two planned paths that meet in space and time are predicted, and the layers
  resolve them (re-checked on the layered altitudes); the layers stay inside the altitude range;
* ``TacticalAvoidance``: a pair splits vertically (the higher one climbs; equal altitudes: the
  lower number climbs), three converging at one altitude spread to three altitudes with the
  middle one holding, a resolution is kept while the pair converges and ends ``clear_hold_s``
  after it diverges.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft import S
from assembly.avoidance import TacticalAvoidance, closest_approach, detect
from assembly.deconfliction import (
    Conflict,
    assign_layers,
    find_conflicts,
    find_crossings,
    layer_offset,
    layered_altitude,
    plan_layers,
    predict_positions,
)
from assembly.dubins import plan_path
from assembly.scenario import AvoidanceParams
from assembly.topology import perfect_beliefs


def _state(x, y, h, V, psi, gamma=0.0):
    s = np.zeros(12)
    s[S.x], s[S.y], s[S.h], s[S.V], s[S.psi], s[S.theta] = x, y, h, V, psi, gamma
    return s


def test_closest_approach_matches_the_closed_form_and_a_sampled_minimum():
    rng = np.random.default_rng(7)
    X = np.array([_state(*rng.uniform(-3000, 3000, 2), 3000 + rng.uniform(-200, 200), rng.uniform(130, 170),
                         rng.uniform(-math.pi, math.pi), rng.uniform(-0.1, 0.1)) for _ in range(6)])
    Xh = np.broadcast_to(X, (6, 6, 12)).copy()
    t, d_h, d_z = closest_approach(X, Xh)
    ts = np.linspace(0.0, 200.0, 200001)
    for i in range(6):
        for j in range(6):
            if i == j:
                assert np.isinf(t[i, j])
                continue
            pi = X[i, [S.x, S.y, S.h]]
            pj = X[j, [S.x, S.y, S.h]]

            def vel(s):
                g = s[S.theta] - s[S.alpha]
                return s[S.V] * np.array([math.cos(g) * math.cos(s[S.psi]), math.cos(g) * math.sin(s[S.psi]),
                                          math.sin(g)])
            r, v = pj - pi, vel(X[j]) - vel(X[i])
            t_cf = max(0.0, -float(r @ v) / float(v @ v))
            assert t[i, j] == pytest.approx(t_cf, rel=1e-12, abs=1e-12)
            c = r + v * t_cf
            assert d_h[i, j] == pytest.approx(math.hypot(c[0], c[1]), rel=1e-12)
            assert d_z[i, j] == pytest.approx(c[2], abs=1e-9)
            d = np.linalg.norm(r[None, :] + v[None, :] * ts[:, None], axis=1)
            if t_cf < 200.0:
                assert math.hypot(d_h[i, j], d_z[i, j]) == pytest.approx(d.min(), abs=1e-3)


def test_layered_altitude_climbs_and_descends_at_the_bound():
    k = math.radians(5.0)
    s = np.linspace(0.0, 20000.0, 2001)
    h = layered_altitude(s, 20000.0, 3000.0, 3100.0, 3360.0, k)
    assert h[0] == pytest.approx(3000.0) and h[-1] == pytest.approx(3100.0)
    assert h.max() == pytest.approx(3360.0)
    slope = np.diff(h) / np.diff(s)
    assert np.all(np.abs(slope) <= math.tan(k) + 1e-12)
    low = layered_altitude(s, 20000.0, 3000.0, 3000.0, 2640.0, k)
    assert low.min() == pytest.approx(2640.0) and low[0] == low[-1] == pytest.approx(3000.0)
    short = layered_altitude(s[:11], 100.0, 3000.0, 3000.0, 3360.0, k)  # too short to reach the layer
    assert short.max() < 3360.0 and short.max() == pytest.approx(3000.0 + 50.0 * math.tan(k))
    assert [layer_offset(c) for c in range(5)] == [0, 1, -1, 2, -2]


def test_assign_layers_is_a_proper_colouring_within_the_allowed_layers():
    rng = np.random.default_rng(3)
    n = 12
    pairs = {tuple(sorted(rng.choice(n, 2, replace=False))) for _ in range(30)}
    conflicts = [Conflict(int(i), int(j), float(k), 0.0, 0.0) for k, (i, j) in enumerate(sorted(pairs))]
    c = assign_layers(conflicts, n)
    assert all(c[i] != c[j] for i, j in pairs)
    capped = assign_layers(conflicts, n, max_colour=np.ones(n, dtype=int))
    assert capped.max() <= 1


def _crossing_paths():
    """Two 3-D Dubins paths crossing at 90 degrees at the origin at the same time."""
    R = 3974.0
    a = plan_path(
        (-8000.0, -8000.0, 3000.0), math.radians(45.0), (8000.0, 8000.0, 3000.0), math.radians(45.0),
        R, math.radians(5.0))
    b = plan_path(
        (-8000.0, 8000.0, 3000.0), math.radians(-45.0), (8000.0, -8000.0, 3000.0), math.radians(-45.0),
        R, math.radians(5.0))
    return [a, b]


def test_plan_layers_predicts_and_resolves_a_crossing():
    paths = _crossing_paths()
    t = np.arange(0.0, 200.0, 0.5)
    P = predict_positions(paths, np.array([150.0, 150.0]), 130.0, 170.0, 0.0, t)
    assert np.linalg.norm(P[0] - P[1], axis=1).min() < 60.0  # a collision course (sampled every 0.5 s)
    plan = plan_layers(
        paths, np.array([150.0, 150.0]), 130.0, 170.0, 0.0, 300.0, 300.0, math.radians(5.0), 200.0,
        layer_spacing_m=360.0, altitude_range_m=(2000.0, 4000.0))
    assert len(plan.predicted) == 1 and plan.remaining == []
    assert sorted(plan.layers_m.tolist()) == [0.0, 360.0]
    # the re-check on the layered altitudes: vertically separated wherever horizontally close
    k = int(np.flatnonzero(plan.layers_m)[0])

    def alt(i, s):
        p = paths[i]
        off = plan.layers_m[i]
        return layered_altitude(s, p.length, p.h_start_m, p.h_goal_m, p.h_goal_m + off, math.radians(5.0))
    P2 = predict_positions(paths, np.array([150.0, 150.0]), 130.0, 170.0, 0.0, t, altitude_fn=alt)
    assert find_conflicts(P2, t, 300.0, 300.0) == []
    assert P2[k, :, 2].max() == pytest.approx(3360.0)
    # no room for a layer: the conflict stays, reported
    boxed = plan_layers(
        paths, np.array([150.0, 150.0]), 130.0, 170.0, 0.0, 300.0, 300.0, math.radians(5.0), 200.0,
        layer_spacing_m=360.0, altitude_range_m=(2900.0, 3100.0))
    assert np.all(boxed.layers_m == 0.0) and len(boxed.remaining) == 1


def _params(**kw):
    return AvoidanceParams(**kw).resolved(150.0, 1800.0, 130.0, 170.0)


def test_a_pair_splits_vertically_and_the_resolution_ends_after_divergence():
    p = _params()
    tac = TacticalAvoidance(2, p)
    known = np.ones((2, 2), dtype=bool)
    # head-on, 3 km apart, aircraft 2 is 20 m higher: it climbs, aircraft 1 descends
    X = np.array([_state(-1500.0, 0.0, 3000.0, 150.0, 0.0), _state(1500.0, 0.0, 3020.0, 150.0, math.pi)])
    res = tac.step(0.0, X, np.broadcast_to(X, (2, 2, 12)).copy(), known)
    assert res.active.all()
    assert res.climb_rad[0] < 0.0 < res.climb_rad[1]
    assert tac.target_h_m[1] - tac.target_h_m[0] == pytest.approx(p.resolution_spread_m)
    assert p.resolution_spread_m == pytest.approx(1.2 * p.vertical_separation_m)  # the default margin
    assert res.sense.tolist() == [-1.0, 1.0]  # below and above the pair's mean
    # equal altitudes: the lower number climbs
    tac2 = TacticalAvoidance(2, p)
    Xe = X.copy()
    Xe[1, S.h] = 3000.0
    r2 = tac2.step(0.0, Xe, np.broadcast_to(Xe, (2, 2, 12)).copy(), known)
    assert r2.climb_rad[0] > 0.0 > r2.climb_rad[1]
    # once at the target altitudes the climb stops but the resolution holds while converging
    Xs = X.copy()
    Xs[0, S.h], Xs[1, S.h] = tac.target_h_m
    r3 = tac.step(1.0, Xs, np.broadcast_to(Xs, (2, 2, 12)).copy(), known)
    assert r3.active.all() and np.all(r3.climb_rad == 0.0)
    # past each other (diverging): ends clear_hold_s later
    Xd = Xs.copy()
    Xd[0, S.x], Xd[1, S.x] = 500.0, -500.0
    r4 = tac.step(2.0, Xd, np.broadcast_to(Xd, (2, 2, 12)).copy(), known)
    assert r4.active.all()
    r5 = tac.step(2.0 + p.clear_hold_s, Xd, np.broadcast_to(Xd, (2, 2, 12)).copy(), known)
    assert not r5.active.any()
    assert [e[2] for e in r5.events] == ["resolution_end", "resolution_end"]
    assert tac.resolutions == 2


def test_three_converging_spread_with_the_middle_holding():
    p = _params()
    tac = TacticalAvoidance(3, p)
    X = np.array([_state(-1000.0 * math.cos(a), -1000.0 * math.sin(a), 3000.0, 150.0, a)
                  for a in (math.radians(-60.0), 0.0, math.radians(60.0))])
    res = tac.step(0.0, X, np.broadcast_to(X, (3, 3, 12)).copy(), np.ones((3, 3), dtype=bool))
    assert res.active.all()
    order = np.argsort(tac.target_h_m)
    assert order.tolist() == [2, 1, 0]  # equal altitudes: the lower number above
    assert np.diff(np.sort(tac.target_h_m)) == pytest.approx([p.resolution_spread_m] * 2)
    assert tac.target_h_m[1] == pytest.approx(3000.0) and res.climb_rad[1] == 0.0
    assert res.sense.tolist() == [1.0, 0.0, -1.0]  # 1 above, 3 below; the field may not move 2 vertically


def test_aircraft_not_known_are_not_resolved_against():
    tac = TacticalAvoidance(2, _params())
    X = np.array([_state(-1500.0, 0.0, 3000.0, 150.0, 0.0), _state(1500.0, 0.0, 3000.0, 150.0, math.pi)])
    res = tac.step(0.0, X, np.broadcast_to(X, (2, 2, 12)).copy(), np.eye(2, dtype=bool))
    assert not res.active.any()


@pytest.mark.parametrize("detector, resolves", [("cpa", False), ("intervals", True)])
def test_a_slow_overtake_is_resolved_by_the_interval_detector_only(detector, resolves):
    """10 m/s of closing speed from 495 m behind, same altitude: the separation standard (300 m) is lost
    at 19.5 s, inside the 20.6 s horizon, but the closest approach is 49.5 s away. The state-based
    detector starts a resolution; the closest-approach test does not (assembly.conflict_detection)."""
    from assembly import kinematic_fleet as kf
    from assembly.topology import perfect_beliefs

    p = AvoidanceParams(detector=detector).resolved(150.0, 1800.0, 130.0, 170.0)
    assert p.lookahead_s == pytest.approx(20.6, abs=0.1)
    X = kf.initial_state(np.array([[0.0, 0.0, 3000.0], [495.0, 0.0, 3000.0]]), np.zeros(2),
                         np.array([150.0, 140.0]))
    res = TacticalAvoidance(2, p).step(0.0, X, perfect_beliefs(X), np.ones((2, 2), dtype=bool))
    assert bool(res.active[0]) is resolves and bool(res.active[1]) is resolves


def _straight(x0, y0, heading_deg, length_m, h_m=3000.0):
    a = math.radians(heading_deg)
    end = (x0 + length_m * math.cos(a), y0 + length_m * math.sin(a), h_m)
    return plan_path((x0, y0, h_m), a, end, a, 3974.0, math.radians(5.0))


@pytest.mark.parametrize("offset_m, dz_m, conflict", [(250.0, 0.0, True), (350.0, 0.0, False),
                                                     (0.0, 290.0, True), (0.0, 310.0, False)])
def test_find_crossings_on_parallel_paths_is_the_separation_standard(offset_m, dz_m, conflict):
    """Two parallel straight paths offset_m apart and dz_m apart vertically, flown at any times: a
    conflict exactly when both distances are inside the standard (300 m x 300 m)."""
    paths = [_straight(0.0, 0.0, 0.0, 10000.0), _straight(2000.0, offset_m, 0.0, 10000.0, 3000.0 + dz_m)]
    found = find_crossings(paths, 50.0, 300.0, 300.0, np.array([150.0, 150.0]))
    assert bool(found) is conflict
    if conflict:
        assert found[0].horizontal_m == pytest.approx(offset_m, abs=1e-6)
        assert found[0].vertical_m == pytest.approx(dz_m, abs=1e-6)


def test_the_space_basis_layers_a_crossing_the_planned_timing_misses():
    """Two equal-length paths that cross at the origin 47 s apart in planned time (a at 11.3 km of its
    path, b at 4.2 km): the 4-D (timing) prediction has no conflict; the space basis finds the
    crossing and puts the two on different layers, which then separate the crossing at any timing."""
    a = _straight(-8000.0, -8000.0, 45.0, 22627.4)
    b = _straight(-3000.0, 3000.0, -45.0, 22627.4)
    args = (np.array([150.0, 150.0]), 130.0, 170.0, 0.0, 300.0, 300.0, math.radians(5.0), 250.0)
    kw = dict(layer_spacing_m=360.0, altitude_range_m=(2000.0, 4000.0))
    timing = plan_layers([a, b], *args, **kw)
    space = plan_layers([a, b], *args, **kw, basis="space")
    assert timing.predicted == [] and np.all(timing.layers_m == 0.0)
    assert [(c.i, c.j) for c in space.predicted] == [(0, 1)] and space.predicted[0].horizontal_m < 100.0
    assert sorted(space.layers_m.tolist()) == [0.0, 360.0] and space.remaining == []
    with pytest.raises(ValueError, match="basis"):
        plan_layers([a, b], *args, **kw, basis="both")


@pytest.mark.parametrize("detector", ["cpa", "intervals", "arcs"])
def test_the_compiled_detection_matches_its_numpy_reference(detector):
    """``detect`` method="numba" (one compiled call per guidance step) against the numpy reference on
    random fleets of 2-9 aircraft packed within a few separation standards, with noisy beliefs and
    partial knowledge: the same conflicts and threats, times and distances at 1e-9."""
    rng = np.random.default_rng(23)
    hits = 0
    for _ in range(60):
        n = int(rng.integers(2, 10))
        X = np.zeros((n, 12))
        X[:, int(S.V)] = rng.uniform(120.0, 180.0, n)
        X[:, int(S.psi)] = rng.uniform(-np.pi, np.pi, n)
        X[:, int(S.phi)] = rng.uniform(-0.6, 0.6, n)
        X[:, int(S.theta)] = rng.uniform(-0.1, 0.15, n)
        X[:, int(S.alpha)] = rng.uniform(0.0, 0.08, n)
        X[:, [int(S.x), int(S.y)]] = rng.uniform(-2500.0, 2500.0, (n, 2))
        X[:, int(S.h)] = 3000.0 + rng.uniform(-300.0, 300.0, n)
        Xh = perfect_beliefs(X) + rng.normal(size=(n, n, 12)) * 0.01
        Xh[np.arange(n), np.arange(n)] = X
        known = rng.uniform(size=(n, n)) < 0.8
        args = (X, Xh, known, 300.0, 300.0, 25.0, detector, 0.25)
        a, b = detect(*args, method="numba"), detect(*args, method="numpy")
        for name in ("close", "conflict"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        for name in ("t_act_s", "d_h_m", "d_z_m"):
            assert np.allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-9), name
        hits += int(a.conflict.sum())
    assert hits > 20  # the draws hold conflicts to agree on
