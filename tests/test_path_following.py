"""Path following: exact on the path, signs, and bounded error on arcs at 130-170 m/s."""
import math

import numpy as np
import pytest

from assembly.dubins import DubinsPath, plan_path, planning_radius_m
from assembly.path_following import (
    PathFollowerGains,
    arrival_time_s,
    build_tracks,
    follow,
    remaining_length_m,
    speed_for_arrival,
)

G = 9.80665
R = planning_radius_m(math.radians(30))  # the planner's radius (150 m/s, 30 deg)
GAINS = PathFollowerGains()


def test_on_an_arc_commands_the_coordinated_turn_bank():
    p = DubinsPath((0.0, 0.0, 0.0), "RSL", (3000.0, 1000.0, 2000.0), R, 3000.0, 3000.0)
    tr = build_tracks([p, p], GAINS.sample_step_m)
    poses = p.pose_at(np.array([1000.0, 5000.0]))  # on the R arc, on the L arc
    pos = np.column_stack([poses[:, :2], [3000.0, 3000.0]])
    c = follow(tr, pos, poses[:, 2], np.array([150.0, 150.0]), GAINS)
    phi = math.atan(150.0 ** 2 / (G * R))
    assert np.allclose(c.bank_rad, [phi, -phi], atol=1e-3)  # R arc: bank > 0; L arc: bank < 0
    assert np.allclose(c.cross_track_m, 0.0, atol=0.02)  # polyline sagitta 20^2/(8R) = 0.013 m
    assert np.allclose(c.s_m, [1000.0, 5000.0], atol=0.5)
    assert np.allclose(c.remaining_m, p.length - c.s_m)


def test_cross_track_sign_and_correction_direction():
    p = DubinsPath((0.0, 0.0, 0.0), "LSL", (0.0, 10000.0, 0.0), R, 3000.0, 3000.0)  # straight north
    tr = build_tracks([p, p], 20.0)
    pos = np.array([[2000.0, 300.0, 3000.0], [2000.0, -300.0, 3000.0]])  # east (right) / west (left)
    c = follow(tr, pos, np.zeros(2), np.full(2, 150.0), GAINS)
    assert c.cross_track_m[0] == pytest.approx(300.0) and c.cross_track_m[1] == pytest.approx(-300.0)
    assert c.heading_rad[0] < 0 < c.heading_rad[1]  # steer back towards the path
    assert c.bank_rad[0] < 0 < c.bank_rad[1]


def test_altitude_command_climbs_towards_the_path():
    p = plan_path([0, 0, 3000.0], 0.0, [20000.0, 0, 3500.0], 0.0, R, math.radians(5))
    tr = build_tracks([p], 20.0)
    c = follow(tr, np.array([[10000.0, 0.0, 3100.0]]), np.zeros(1), np.full(1, 150.0), GAINS)
    assert c.altitude_m[0] == pytest.approx(3250.0, abs=1.0)
    g_path = p.flight_path_angle_rad
    assert c.flight_path_rad[0] == pytest.approx(min(g_path + 150.0 / (150.0 * 10.0), GAINS.climb_limit_rad))


def _simulate(path, speeds, offset_m, heading_err, t_end, dt=0.02, guidance_every=5, tau_bank=0.5):
    """Point-mass coordinated-turn aircraft with a first-order bank lag; guidance at 10 Hz."""
    n = len(speeds)
    tr = build_tracks([path] * n, GAINS.sample_step_m)
    x0, y0, p0 = path.start
    pos = np.tile([x0 - offset_m * math.sin(p0), y0 + offset_m * math.cos(p0), path.h_start_m], (n, 1))
    psi = np.full(n, p0 + heading_err)
    phi = np.zeros(n)
    s = None
    ts, es = [], []
    for k in range(int(t_end / dt)):
        if k % guidance_every == 0:
            cmd = follow(tr, pos, psi, speeds, GAINS, s)
            s = cmd.s_m
            ts.append(k * dt)
            es.append(cmd.cross_track_m.copy())
        phi += (cmd.bank_rad - phi) / tau_bank * dt
        psi += G * np.tan(phi) / speeds * dt
        pos[:, 0] += speeds * np.cos(psi) * dt
        pos[:, 1] += speeds * np.sin(psi) * dt
    return np.array(ts), np.array(es), s, tr


def test_bounded_cross_track_on_arcs_of_the_planning_radius_130_to_170():
    """Two long arcs of radius R joined by a straight: 130, 150 and 170 m/s at once."""
    path = plan_path([0, 0, 3000.0], 0.0, [-2000.0, 3 * R, 3000.0], math.pi, R, math.radians(5))
    assert path.word == "RSR" and path.segment_lengths_m[0] > 0.5 * math.pi * R
    speeds = np.array([130.0, 150.0, 170.0])
    ts, es, s, tr = _simulate(path, speeds, offset_m=-300.0, heading_err=0.3, t_end=path.length / 130.0)
    settled = ts > 40.0
    assert np.abs(es[settled]).max() < 15.0  # measured 3.6 / 4.3 / 8.0 m (the arc-straight switches)
    assert np.all(np.abs(es[0]) == pytest.approx(300.0, abs=1.0))
    assert np.all(s >= 0.99 * path.length)  # each reached the end of the path
    assert np.all(np.abs(es[-1]) < 2.0)


def test_remaining_length_and_arrival_time():
    p = DubinsPath((0.0, 0.0, 0.0), "RSR", (1000.0, 2000.0, 500.0), R)
    q = DubinsPath((0.0, 0.0, 0.0), "LSL", (0.0, 1000.0, 0.0), R)
    tr = build_tracks([p, q], 20.0)
    s = np.array([1500.0, 2500.0])
    assert np.allclose(remaining_length_m(tr, s), [p.length - 1500.0, 0.0])
    assert np.allclose(arrival_time_s(tr, s, np.array([150.0, 150.0])), [(p.length - 1500.0) / 150.0, 0.0])
    assert np.allclose(speed_for_arrival([1300.0, 1900.0, 1000.0], 10.0, 130.0, 170.0), [130.0, 170.0, 130.0])
    # past its end a path continues straight along the final heading
    c = follow(tr, np.array([[0, 0, 0], [1500.0, 50.0, 0.0]]), np.zeros(2), np.full(2, 150.0), GAINS)
    assert c.s_m[1] == pytest.approx(1500.0, abs=1e-6) and c.cross_track_m[1] == pytest.approx(50.0)


def test_bad_gains():
    with pytest.raises(ValueError, match="heading_gain_per_s"):
        PathFollowerGains(heading_gain_per_s=0.0)
