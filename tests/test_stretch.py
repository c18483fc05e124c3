"""Path stretching for time-coordinated arrival (assembly.stretch, docs/model.md §8.6) and the
compression time rule (assembly.consensus.compression_time_s, §9.4).

The detour path is checked against the geometry it must have (its ends, continuity of position
and heading at the waypoint, dx/ds = (cos psi, sin psi) and dpsi/ds = curvature by finite
differences, a linear altitude), d = 0 against the original length (a sub-path of a shortest
Dubins path is shortest), and the stretch against its target. The arrival test derives the
spread of the predicted arrivals in closed form (below) and checks it on generated fleets, before
(where it fails) and after stretching.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from assembly import consensus
from assembly.deconfliction import predict_positions
from assembly.dubins import plan_path, planning_radius_m
from assembly.formation import assembly_points
from assembly.scenario import load_scenario, scenario_from_document
from assembly.scenario.generate import generate
from assembly.stretch import DetourPath, detour_path, stretch_paths, stretch_target_m

R = planning_radius_m(math.radians(30.0), 150.0)
CLIMB = math.radians(5.0)


def _path(start, psi0, goal, psi1):
    return plan_path(np.asarray(start, float), psi0, np.asarray(goal, float), psi1, R, CLIMB)


@pytest.mark.parametrize("d", [3000.0, -3000.0, 9000.0, -14000.0])
def test_detour_path_is_a_continuous_curvature_bounded_path_between_the_right_poses(d):
    base = _path([0.0, 0.0, 2900.0], 0.4, [15000.0, 6000.0, 3100.0], 0.0)
    xm, ym, pm = base.pose_at(0.5 * base.length)
    W = (xm - d * math.sin(pm), ym + d * math.cos(pm))  # on the path's normal at its middle
    p = detour_path(base, W, pm + 0.3)
    L = p.length
    assert L == pytest.approx(p.first.length + p.second.length, abs=1e-9)
    np.testing.assert_allclose(p.pose_at(0.0), base.pose_at(0.0), atol=1e-9)
    end = p.pose_at(L)
    np.testing.assert_allclose(end[:2], [15000.0, 6000.0], atol=1e-6)
    assert abs(consensus.wrap_pi(end[2] - 0.0)) < 1e-9
    assert p.altitude_at(0.0) == pytest.approx(2900.0) and p.altitude_at(L) == pytest.approx(3100.0)
    # W: the pose the two legs meet at, |d| from the original path's middle
    np.testing.assert_allclose(p.waypoint, [W[0], W[1], pm + 0.3], atol=1e-9)
    np.testing.assert_allclose(p.pose_at(p.first.length), p.waypoint, atol=1e-6)
    assert p.detour_m == pytest.approx(abs(d))
    # continuity of position and heading across W
    s1, eps = p.first.length, 1e-3
    a, b = p.pose_at(s1 - eps), p.pose_at(s1 + eps)
    assert np.hypot(*(b[:2] - a[:2])) <= 2 * eps * 1.0001
    assert abs(consensus.wrap_pi(b[2] - a[2])) <= 2 * eps / R * 1.0001
    # finite differences: motion along the heading, heading rate = curvature in {-1/R, 0, 1/R}
    s = np.linspace(0.0, L, 4001)
    q = p.pose_at(s)
    ds = np.diff(s)
    mid = 0.5 * (s[1:] + s[:-1])
    qm = p.pose_at(mid)
    # on an arc the chord has the mid heading exactly and the length 2 R sin(ds / 2R) (3e-7 short);
    # a step across a segment boundary is off by at most ds / R
    err = np.hypot(np.diff(q[:, 0]) / ds - np.cos(qm[:, 2]), np.diff(q[:, 1]) / ds - np.sin(qm[:, 2]))
    assert np.all(err < ds / R) and np.mean(err < 1e-6) > 0.99
    kappa = p.curvature_at(mid)
    assert set(np.round(kappa * R, 9)) <= {-1.0, 0.0, 1.0}
    smooth = np.abs(consensus.wrap_pi(np.diff(q[:, 2])) / ds - kappa) < 1e-6
    assert smooth.mean() > 0.99  # all but the few steps straddling a segment boundary
    # the altitude is linear in the arc length: a constant flight-path angle
    np.testing.assert_allclose(np.diff(p.altitude_at(s)) / ds, math.tan(p.flight_path_angle_rad), atol=1e-9)
    # beyond the end it flies on straight along the final heading
    far = p.pose_at(L + 500.0, extrapolate=True)
    np.testing.assert_allclose(far[:2], end[:2] + 500.0 * np.array([math.cos(end[2]), math.sin(end[2])]),
                               atol=1e-6)


def test_a_waypoint_on_the_path_gives_back_the_shortest_length():
    for start, psi0, goal in (([0.0, 0.0, 3000.0], 0.4, [15000.0, 6000.0, 3000.0]),
                              ([-9000.0, -500.0, 3000.0], math.radians(100.0), [6800.0, 0.0, 3000.0]),
                              ([7000.0, 6000.0, 3000.0], math.radians(150.0), [3800.0, 3000.0, 3000.0])):
        base = _path(start, psi0, goal, 0.0)
        xm, ym, pm = base.pose_at(0.5 * base.length)
        assert detour_path(base, (xm, ym), pm).length == pytest.approx(base.length, abs=1e-6)


def test_a_stretched_path_reaches_its_target_length_within_the_tolerance():
    paths = [_path([0.0, 0.0, 3000.0], 0.0, [20000.0, 0.0, 3000.0], 0.0),
             _path([0.0, 5000.0, 3000.0], 0.0, [45000.0, 5000.0, 3000.0], 0.0)]
    st = stretch_paths(paths, 130.0, 170.0, 0.05, tolerance_m=0.1)
    target = 1.05 * 45000.0 * 130.0 / 150.0
    assert st.target_m == pytest.approx(target)
    assert st.stretched.tolist() == [True, False]
    p = st.paths[0]
    assert isinstance(p, DetourPath)
    assert target <= p.length <= target + 0.1
    assert st.paths[1] is paths[1]


def test_the_target_is_capped_at_the_longest_path():
    assert stretch_target_m(np.array([10.0, 20.0]), 130.0, 170.0, 0.0) == pytest.approx(20.0 * 130.0 / 150.0)
    assert stretch_target_m(np.array([10.0, 20.0]), 130.0, 170.0, 0.5) == 20.0


def _fleet_paths(n, layout, seed):
    sc = scenario_from_document(tomllib.loads(generate(n, layout, "v", seed)), Path("g.toml"))
    f = sc.formation
    pts = assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad, n)
    pos, yaw = sc.aircraft.position_m, sc.aircraft.yaw_rad
    # nearest-first greedy pairing: the spread of lengths of a real allocation, without its cost
    free, paths = list(range(n)), [None] * n
    for i in np.argsort(-np.min(np.linalg.norm(pos[:, None, :2] - pts[None, :, :2], axis=-1), axis=1)):
        k = min(free, key=lambda k: np.linalg.norm(pos[i, :2] - pts[k, :2]))
        free.remove(k)
        paths[i] = plan_path(pos[i], yaw[i], pts[k], f.heading_rad, R, CLIMB)
    return sc, paths


def _arrivals(paths, v0, V_min, V_max):
    """Closed form of the predicted arrival: from v0 the speed goes to V_i at a = 1 m/s^2, then
    stays; the distance at t >= |V_i - v0| / a is V_i t - sgn(V_i - v0) (V_i - v0)^2 / (2 a), so
    t_i = L_i / V_i + (V_i - v0) |V_i - v0| / (2 a V_i)."""
    L = np.array([p.length for p in paths])
    V, T = consensus.coordinated_arrival_speed(L, np.ones(len(paths), bool), V_min, V_max, method="numpy")
    dv = V - v0
    return L / V + dv * np.abs(dv) / (2.0 * V), T, V


@pytest.mark.parametrize("n,layout", [(10, "ring"), (20, "ring"), (20, "paper_like")])
def test_stretching_coordinates_the_predicted_arrivals(n, layout):
    """After stretching every L_i lies in [(1 + m) L_max V_min / V_plan, L_max], so T* = L_max / V_plan
    and V_i = L_i / T* in [(1 + m) V_min, V_plan] is not clipped: at constant speed all arrive at
    T*. From a start speed v0 in [V_min, V_max] at a = 1 m/s^2 each arrival moves by
    (V_i - v0)|V_i - v0| / (2 a V_i), at most (V_max - V_min)^2 / (2 a (1 + m) V_min) either way:
    the spread is below B = (V_max - V_min)^2 / (a (1 + m) V_min) = 11.7 s for the A4's envelope."""
    sc, paths = _fleet_paths(n, layout, 0)
    V_min, V_max, m = sc.speeds.V_min_mps, sc.speeds.V_max_mps, 0.05
    v0 = sc.aircraft.speed_mps
    bound = (V_max - V_min) ** 2 / (1.0 * (1.0 + m) * V_min)
    t0, _, _ = _arrivals(paths, v0, V_min, V_max)
    assert np.ptp(t0) > bound  # the shortest paths: the law cannot coordinate them
    st = stretch_paths(paths, V_min, V_max, m)
    L = np.array([p.length for p in st.paths])
    assert st.stretched.any()
    top = st.target_m * 0.5 * (V_min + V_max) / ((1 + m) * V_min)  # the window's top, L_max raised or not
    assert np.all(L >= st.target_m) and np.all(L <= top + 1e-6)
    assert top <= 1.5 * max(p.length for p in paths) + 1e-6
    t, T, V = _arrivals(st.paths, v0, V_min, V_max)
    assert T == pytest.approx(L.max() / (0.5 * (V_min + V_max)))
    assert np.all((V >= (1 + m) * V_min - 1e-9) & (V <= 0.5 * (V_min + V_max) + 1e-9))
    assert np.ptp(t) < bound
    # the strategic prediction flies the same law: each aircraft is at its point at t_i
    order = np.argsort(t)
    P = predict_positions(st.paths, v0, V_min, V_max, sc.formation.heading_rad, t[order])
    ends = np.array([p.pose_at(p.length)[:2] for p in st.paths])
    got = P[np.arange(n), np.argsort(order), :2]  # aircraft i at its own t_i
    assert np.max(np.linalg.norm(got - ends, axis=1)) < 1.0


def test_compression_time_rule_keeps_the_slots_within_the_aircraft_authority():
    sc = scenario_from_document(tomllib.loads(generate(20, "ring", "v", 0)), Path("g.toml"))
    f, g, sp = sc.formation, sc.guidance, sc.speeds
    T = sc.compression_time_s
    assert f.compression_rule == "speed_authority" and T > f.compression_time_s
    lo, ti = np.asarray(f.loose_offsets_m), np.asarray(f.tight_offsets_m)
    t = np.linspace(0.0, T, 2001)
    o = np.array([consensus.compressed_offsets(lo, ti, tk, T) for tk in t])
    o -= o.mean(axis=1, keepdims=True)
    rate = np.abs(np.diff(o, axis=0) / np.diff(t)[:, None, None]).max(axis=(0, 1))  # peak per axis, m/s
    V_h = 0.5 * (sp.V_min_mps + sp.V_max_mps)
    authority = np.array([0.5 * (sp.V_max_mps - sp.V_min_mps), V_h * math.sin(g.heading_deviation_limit_rad),
                          V_h * math.sin(g.pitch_deviation_limit_rad)])
    share = rate / authority
    assert np.all(share <= f.compression_speed_fraction + 1e-3)
    assert share.max() == pytest.approx(f.compression_speed_fraction, rel=2e-3)  # the binding axis


def test_the_paper_scenarios_keep_the_paper_paths_and_compression():
    for name in ("paper", "paper_strict"):
        sc = load_scenario(name)
        assert sc.dubins.stretch == "none"
        assert sc.formation.compression_rule == "fixed" and sc.compression_time_s == 120.0
    # the rule itself leaves the paper's 120 s unchanged (its along-track share is 0.64)
    sc = load_scenario("paper")
    f, g, sp = sc.formation, sc.guidance, sc.speeds
    assert consensus.compression_time_s(
        f.loose_offsets_m, f.tight_offsets_m, 120.0, sp.V_min_mps, sp.V_max_mps,
        g.heading_deviation_limit_rad, g.pitch_deviation_limit_rad, 0.65) == 120.0


def test_the_mission_flies_the_stretched_paths():
    from assembly.mission import Mission, MissionOptions

    sc = scenario_from_document(tomllib.loads(generate(10, "ring", "v", 0)), Path("g.toml"))
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=5.0, plots=False))
    s = m.run(None)
    assert s["status"] == "failed" and m.stretch is not None and m.stretch.stretched.any()
    L0 = np.array([p.length for p in m.allocation.paths])
    L = np.array([p.length for p in m.paths])
    np.testing.assert_array_equal(m.stretch.stretched, L0 < m.stretch.target_m)
    assert all(isinstance(p, DetourPath) == bool(k) for p, k in zip(m.paths, m.stretch.stretched))
    np.testing.assert_allclose(m.guidance.tracks.length_m, L)  # the follower's tracks are the stretched paths
    assert np.all(L >= m.stretch.target_m)
    assert L.max() <= (1.0 + sc.dubins.stretch_max_raise) * L0.max() + 1e-6
    stretched = sorted(e[1] for e in m.recorder.events if e[2] == "path_stretched")
    assert stretched == [int(i) + 1 for i in np.flatnonzero(m.stretch.stretched)]
