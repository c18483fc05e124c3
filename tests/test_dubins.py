"""Dubins paths: conventions, closed forms, a second implementation, feasibility."""
import math

import numpy as np
import pytest

from assembly.dubins import (
    DubinsPath,
    candidate_paths,
    closest_approach,
    path_crossings,
    plan_path,
    shortest_path,
    turn_radius_m,
    wrap_angle,
)

TAU = 2 * math.pi


# ---------------------------------------------------------------- a second implementation
def _mod(a):
    return a % TAU


def walker_lengths(start, goal, r):
    """Lengths of the six words by the classic closed forms (Shkel & Lumelsky; A. Walker's
    dubins.c), written in the right-handed (x, y, theta) plane where 'L' means theta
    increasing. Our psi is that theta with x north, y east, so their L is our R."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / r
    th = math.atan2(dy, dx) if d > 0 else 0.0
    a, b = _mod(start[2] - th), _mod(goal[2] - th)
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    out = {}
    p2 = 2 + d * d - 2 * math.cos(a - b) + 2 * d * (sa - sb)
    if p2 >= 0:
        t1 = math.atan2(cb - ca, d + sa - sb)
        out["LSL"] = _mod(t1 - a) + math.sqrt(p2) + _mod(b - t1)
    p2 = 2 + d * d - 2 * math.cos(a - b) + 2 * d * (sb - sa)
    if p2 >= 0:
        t1 = math.atan2(ca - cb, d - sa + sb)
        out["RSR"] = _mod(a - t1) + math.sqrt(p2) + _mod(t1 - b)
    p2 = -2 + d * d + 2 * math.cos(a - b) + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        t2 = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out["LSR"] = _mod(t2 - a) + p + _mod(t2 - _mod(b))
    p2 = d * d - 2 + 2 * math.cos(a - b) - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        t2 = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out["RSL"] = _mod(a - t2) + p + _mod(b - t2)
    tmp = (6 - d * d + 2 * math.cos(a - b) + 2 * d * (sa - sb)) / 8
    if abs(tmp) <= 1:
        phi = math.atan2(ca - cb, d - sa + sb)
        p = _mod(TAU - math.acos(tmp))
        t = _mod(a - phi + _mod(p / 2))
        out["RLR"] = t + p + _mod(a - b - t + _mod(p))
    tmp = (6 - d * d + 2 * math.cos(a - b) + 2 * d * (sb - sa)) / 8
    if abs(tmp) <= 1:
        phi = math.atan2(ca - cb, d + sa - sb)
        p = _mod(TAU - math.acos(tmp))
        t = _mod(-a - phi + p / 2)
        out["LRL"] = t + p + _mod(_mod(b) - a - t + _mod(p))
    swap = {"L": "R", "R": "L", "S": "S"}
    return {"".join(swap[c] for c in w): v * r for w, v in out.items()}


def _first_turn(path):
    """Kind of the first segment of non-zero length (ties between words may put a zero arc first)."""
    return next(k for k, ell in path.segments if ell > 1e-9)


def _random_poses(rng, n, scale):
    return [((*rng.uniform(-scale, scale, 2), rng.uniform(-4, 4)),
             (*rng.uniform(-scale, scale, 2), rng.uniform(-4, 4)))
            for _ in range(n)]


# ------------------------------------------------------------------------- conventions
def test_right_turn_from_north_moves_east_and_increases_heading():
    p = DubinsPath((0.0, 0.0, 0.0), "RSR", (500.0, 0.0, 0.0), 1000.0)
    x, y, psi = p.pose_at(500.0)
    assert y > 0 and psi > 0 and x > 0
    assert y == pytest.approx(1000.0 * (1 - math.cos(0.5)), rel=1e-12)
    q = DubinsPath((0.0, 0.0, 0.0), "LSL", (500.0, 0.0, 0.0), 1000.0)
    assert q.pose_at(500.0)[1] < 0 and q.pose_at(500.0)[2] < 0


def test_goal_to_the_east_behind_starts_with_a_right_turn():
    r = 1000.0
    p = shortest_path((0, 0, 0), (0, 2 * r, math.pi), r)  # a U-turn to starboard
    assert _first_turn(p) == "R" and p.length == pytest.approx(math.pi * r, rel=1e-12)


def test_turn_radius_from_bank_limit():
    assert turn_radius_m(150.0, math.radians(30)) == pytest.approx(
        150 ** 2 / (9.80665 * math.tan(math.radians(30))))


# ---------------------------------------------------------------------- closed forms
def test_straight_line():
    p = shortest_path((10.0, 20.0, 0.3), (10 + 5000 * math.cos(0.3), 20 + 5000 * math.sin(0.3), 0.3), 800.0)
    assert p.length == pytest.approx(5000.0, abs=1e-6)
    assert p.segment_lengths_m[0] == pytest.approx(0, abs=1e-6)
    assert p.segment_lengths_m[2] == pytest.approx(0, abs=1e-6)


def test_pure_quarter_turn():
    r = 1000.0
    p = shortest_path((0, 0, 0), (r, r, math.pi / 2), r)
    assert p.length == pytest.approx(math.pi * r / 2, rel=1e-12)
    assert _first_turn(p) == "R"
    assert max(ell for _, ell in p.segments) == pytest.approx(math.pi * r / 2)


@pytest.mark.parametrize("alpha,straight", [(0.4, 2000.0), (1.2, 500.0), (2.5, 3000.0)])
def test_rsl_closed_form(alpha, straight):
    """R arc alpha, straight, L arc alpha: the inner tangent is unique, so RSL must be exactly this."""
    r = 700.0
    fwd = 2 * r * math.sin(alpha) + straight * math.cos(alpha)
    lat = 2 * r * (1 - math.cos(alpha)) + straight * math.sin(alpha)
    cands = candidate_paths((0, 0, 0), (fwd, lat, 0.0), r)
    assert cands["RSL"].length == pytest.approx(2 * r * alpha + straight, rel=1e-10)
    best = shortest_path((0, 0, 0), (fwd, lat, 0.0), r)
    assert best.length <= 2 * r * alpha + straight + 1e-9


def test_ccc_closed_form():
    """R 0.5 rad, L 4.0 rad, R 0.5 rad (middle arc > pi): RLR reproduces it exactly."""
    r = 1000.0
    p = DubinsPath((0, 0, 0), "RLR", (0.5 * r, 4.0 * r, 0.5 * r), r)
    goal = p.end
    c = candidate_paths((0, 0, 0), goal, r)["RLR"]
    assert c.length == pytest.approx(5.0 * r, rel=1e-10)
    assert shortest_path((0, 0, 0), goal, r).length <= 5.0 * r + 1e-9


def test_goal_close_ahead_reversed_is_a_ccc_no_longer_than_handbuilt_alternatives():
    r = 1000.0
    p = shortest_path((0, 0, 0), (100.0, 0.0, math.pi), r)
    # a hand-built feasible alternative: the RSR path (always exists) is no shorter
    assert p.length <= candidate_paths((0, 0, 0), (100.0, 0.0, math.pi), r)["RSR"].length + 1e-9
    assert p.length == pytest.approx(min(walker_lengths((0, 0, 0), (100.0, 0.0, math.pi), r).values()),
                                     rel=1e-10)
    assert p.word in ("RLR", "LRL")


def test_degenerate_cases():
    r = 500.0
    assert shortest_path((1.0, 2.0, 0.7), (1.0, 2.0, 0.7), r).length == pytest.approx(0.0, abs=1e-9)
    same_place_turned = shortest_path((0, 0, 0), (0, 0, math.pi / 2), r)
    assert same_place_turned.length == pytest.approx(
        min(walker_lengths((0, 0, 0), (0, 0, math.pi / 2), r).values()))
    inside = shortest_path((0, 0, 0), (10.0, 300.0, 0.0), r)  # goal inside the right turning circle
    assert np.allclose(inside.end[:2], (10.0, 300.0), atol=1e-6)


# ----------------------------------------------------- the property test, thousands of poses
def test_random_poses_feasible_exact_ends_and_shortest():
    rng = np.random.default_rng(12345)
    r = 1000.0
    for start, goal in _random_poses(rng, 2500, 4000.0):
        p = shortest_path(start, goal, r)
        ref = walker_lengths(start, goal, r)
        assert p.length == pytest.approx(min(ref.values()), abs=1e-6 * r)
        cands = candidate_paths(start, goal, r)
        for w in ("LSL", "RSR", "LSR", "RSL"):  # CSC words are unique: equal lengths word by word
            assert (cands[w] is None) == (w not in ref)
            if cands[w] is not None:
                assert cands[w].length == pytest.approx(ref[w], abs=1e-6 * r)
        assert all(c is None or c.length >= p.length - 1e-9 for c in cands.values())
        assert p.length >= math.hypot(goal[0] - start[0], goal[1] - start[1]) - 1e-9
    # feasibility on a subset (sampling is the slow part)
    for start, goal in _random_poses(rng, 300, 4000.0):
        p = shortest_path(start, goal, r)
        step = 5.0
        xy = p.sample(step)
        assert np.allclose(xy[0], start[:2] + (wrap_angle(start[2]),), atol=1e-9)
        assert np.allclose(xy[-1, :2], goal[:2], atol=1e-6)
        assert abs(wrap_angle(xy[-1, 2] - goal[2])) < 1e-9
        ds = p.length / (xy.shape[0] - 1)
        dpsi = np.abs(wrap_angle(np.diff(xy[:, 2])))
        assert dpsi.max() <= ds / r * (1 + 1e-9) + 1e-12  # curvature <= 1/R, heading continuous
        chord = np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1]))
        assert chord.max() <= ds + 1e-9
        # the motion follows the heading: chord direction is the mean heading of its ends
        chord_dir = np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))
        mean_head = xy[:-1, 2] + 0.5 * wrap_angle(np.diff(xy[:, 2]))
        ok = chord > 1e-6
        # exact inside a segment; at a segment boundary off by at most ds / (2 R)
        assert np.abs(wrap_angle(chord_dir - mean_head))[ok].max() < ds / (2 * r)


def test_every_word_ends_at_the_goal():
    rng = np.random.default_rng(7)
    for start, goal in _random_poses(rng, 400, 3000.0):
        for w, c in candidate_paths(start, goal, 900.0).items():
            if c is not None:
                e = c.end
                assert math.hypot(e[0] - goal[0], e[1] - goal[1]) < 1e-6, w
                assert abs(wrap_angle(e[2] - goal[2])) < 1e-9, w


# --------------------------------------------------------------------- altitude and conflicts
def test_climb_bounded_and_loops_added_when_needed():
    r = 1000.0
    gmax = math.radians(5)
    p = plan_path([0, 0, 1000], 0.0, [8000, 0, 1300], 0.0, r, gmax)
    assert p.loops == 0 and abs(p.flight_path_angle_rad) <= gmax
    assert p.altitude_at(p.length) == pytest.approx(1300.0) and p.altitude_at(0.0) == pytest.approx(1000.0)
    steep = plan_path([0, 0, 1000], 0.0, [3000, 0, 2000], 0.0, r, gmax)
    assert steep.loops >= 1 and abs(steep.flight_path_angle_rad) <= gmax + 1e-12
    assert math.tan(gmax) * (steep.length - 2 * math.pi * r) < 1000.0  # one loop fewer would be too steep
    assert np.allclose(steep.end[:2], (3000.0, 0.0), atol=1e-6)


def test_crossing_of_two_straight_paths_and_head_on_approach():
    a = shortest_path((0.0, -1000.0, math.pi / 4), (2000.0, 1000.0, math.pi / 4), 500.0)
    b = shortest_path((0.0, 1000.0, -math.pi / 4), (2000.0, -1000.0, -math.pi / 4), 500.0)
    c = path_crossings(a, b)
    assert len(c) == 1
    assert c[0].x_m == pytest.approx(1000.0, abs=0.1) and c[0].y_m == pytest.approx(0.0, abs=0.1)
    ap = closest_approach(a, b, 100.0, 100.0, dt_s=0.01)
    assert ap.distance_m < 1.0 and ap.t_s == pytest.approx(1000 * math.sqrt(2) / 100.0, abs=0.02)
    far = shortest_path((0.0, 5000.0, 0.0), (3000.0, 5000.0, 0.0), 500.0)
    assert path_crossings(a, far) == []


@pytest.mark.parametrize("bad", [(0.0, float("nan"), 0.0), (0.0, 0.0), (1.0, 2.0, float("inf"))])
def test_bad_pose_raises(bad):
    with pytest.raises(ValueError, match="start"):
        shortest_path(bad, (1.0, 1.0, 0.0), 100.0)


@pytest.mark.parametrize("radius", [0.0, -5.0, float("nan")])
def test_bad_radius_raises(radius):
    with pytest.raises(ValueError, match="radius_m"):
        shortest_path((0, 0, 0), (1000, 0, 0), radius)
