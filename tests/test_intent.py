"""Flight intent (assembly.onboard.intent) and the prediction on it (``[avoidance] detector = "intent"``).

* Closed form: an aircraft on its Dubins path, predicted from its stated segment, is where the path
  puts it (``DubinsPath.pose_at``) over the whole horizon, through the end of its turn; the bank's
  arc of the same state is hundreds of metres off. On a linear altitude profile the predicted
  altitude is the profile's.
* A stated segment the aircraft is not on (off the circle, or heading away) is not used: the
  prediction is then the bank's arc, exactly.
* The numba twins against the numpy references (the own intent, the intervals).
* The roll-out encounter: an aircraft about to end its turn onto a straight line that crosses
  another's track loses separation with it (a fine sampling of the true paths says so); the
  prediction on the intent sees it, the bank's arc (still turning) does not.
* The intent travels in the messages: over a lossy, delayed network, every intent an aircraft
  holds of another is the one that aircraft stated at the report's stamp, and some are old.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft import S
from assembly.avoidance import detect
from assembly.dubins import shortest_path
from assembly.mission import Mission, MissionOptions
from assembly.onboard.coordination import COORD
from assembly.onboard.intent import INTENT, SEGMENT, own_intent, segment_table
from assembly.scenario import load_scenario
from assembly.topology import perfect_beliefs
from assembly.turn_prediction import arc_positions, plan_loss_intervals, plan_positions

HTOL, TTOL = math.radians(20.0), 100.0  # the [avoidance] defaults


def _state_on(path, s_m, V, h=3000.0, phi=0.0, gamma=0.0):
    x, y, psi = path.pose_at(s_m)
    b = np.zeros(12)
    b[S.x], b[S.y], b[S.h], b[S.V], b[S.psi], b[S.phi], b[S.theta] = x, y, h, V, psi, phi, gamma
    return b


def _intent_on(path, s_m, V, T):
    tab = segment_table([path])
    s = np.linspace(0.0, path.length + 1e5, 50)
    return own_intent(tab, np.array([s_m]), s[None], np.full((1, s.size), 3000.0), np.array([V * T]),
                      np.array([True]), np.array([np.nan]), 0.14, method="numpy")[0]


def test_the_segment_table_is_the_path():
    """Every segment's end point is the path's pose at its end; the turn centres are R from both ends."""
    p = shortest_path((0.0, 0.0, 0.0), (3000.0, 2500.0, math.pi), 700.0)
    tab = segment_table([p])[0]
    rows = tab[np.isfinite(tab[:, SEGMENT.s_start_m])]
    assert rows[-1, SEGMENT.s_end_m] == math.inf and rows[-1, SEGMENT.kind] == 0.0
    for r in rows[:-1]:
        e = p.pose_at(r[SEGMENT.s_end_m])
        np.testing.assert_allclose(r[SEGMENT.end_m:SEGMENT.end_m + 2], e[:2], atol=1e-9)
        if r[SEGMENT.kind] != 0.0:
            c = r[SEGMENT.centre_m:SEGMENT.centre_m + 2]
            for s in (r[SEGMENT.s_start_m], r[SEGMENT.s_end_m]):
                assert math.hypot(*(p.pose_at(s)[:2] - c)) == pytest.approx(700.0, rel=1e-12)


@pytest.mark.parametrize("goal", [(3000.0, 2500.0, math.pi), (2500.0, -3000.0, 0.5), (-3000.0, 5000.0, -2.0)])
def test_an_aircraft_on_its_path_is_predicted_on_it_through_the_end_of_its_turn(goal):
    p = shortest_path((0.0, 0.0, 0.3), goal, 700.0)
    first = p.segment_lengths_m[0]
    V, T = 150.0, 20.0
    s0 = max(first - 0.5 * V * T, 0.0)  # the first turn ends in the middle of the horizon
    # ... and the path is straight after it to the horizon
    assert p.word[1] == "S" and first + p.segment_lengths_m[1] > s0 + V * T
    b, q = _state_on(p, s0, V), _intent_on(p, s0, V, T)
    t = np.linspace(0.0, T, 81)
    pred = plan_positions(b[None], q[None], t, HTOL, TTOL)[0]
    true = p.pose_at(s0 + V * t)
    np.testing.assert_allclose(pred[:, :2], true[:, :2], atol=1e-6)
    np.testing.assert_allclose(pred[:, 2], 3000.0, atol=1e-9)
    arc = arc_positions(b[None], t)[0]  # wings level: the tangent
    assert np.hypot(*(arc[:, :2] - true[:, :2]).T).max() > 100.0


def test_on_a_linear_climb_the_predicted_altitude_is_the_profile():
    p = shortest_path((0.0, 0.0, 0.0), (6000.0, 0.0, 0.0), 700.0)  # straight
    V, T, slope = 150.0, 20.0, 0.05
    gam = math.atan(slope)
    tab = segment_table([p])
    s = np.linspace(0.0, p.length, 300)
    h = 2900.0 + slope * s
    s0 = 1000.0
    q = own_intent(tab, np.array([s0]), s[None], h[None], np.array([V * T]), np.array([True]),
                   np.array([np.nan]), 0.14, method="numpy")[0]
    assert q[INTENT.planned_altitude_m] == pytest.approx(2900.0 + slope * (s0 + V * T))
    assert q[INTENT.planned_climb_rad] == pytest.approx(gam)
    b = _state_on(p, s0, V, h=2900.0 + slope * s0, gamma=gam)
    t = np.linspace(0.0, T, 41)
    pred = plan_positions(b[None], q[None], t, HTOL, TTOL)[0]
    np.testing.assert_allclose(pred[:, 2], 2900.0 + slope * (s0 + V * math.cos(gam) * t), atol=1e-6)
    # a resolution's target: towards it at the resolution's angle, then level
    q2 = own_intent(tab, np.array([s0]), s[None], h[None], np.array([V * T]), np.array([True]),
                    np.array([3100.0]), 0.14, method="numpy")[0]
    z = plan_positions(b[None], q2[None], t, HTOL, TTOL)[0][:, 2]
    h0 = b[S.h]
    np.testing.assert_allclose(z, np.minimum(h0 + V * math.sin(0.14) * t, 3100.0), atol=1e-9)


@pytest.mark.parametrize("off", ["track", "heading"])
def test_an_aircraft_off_its_stated_segment_is_predicted_on_its_bank(off):
    p = shortest_path((0.0, 0.0, 0.3), (3000.0, 2500.0, math.pi), 700.0)
    V, T = 150.0, 20.0
    s0 = 0.3 * p.segment_lengths_m[0]
    b, q = _state_on(p, s0, V, phi=math.radians(25.0)), _intent_on(p, s0, V, T)
    if off == "track":
        b[S.x] += 1.5 * TTOL * math.cos(b[S.psi] + math.pi / 2)
        b[S.y] += 1.5 * TTOL * math.sin(b[S.psi] + math.pi / 2)
    else:
        b[S.psi] += 1.5 * HTOL
    t = np.linspace(0.0, T, 41)
    pred = plan_positions(b[None], q[None], t, HTOL, TTOL)[0]
    arc = arc_positions(b[None], t)[0]
    np.testing.assert_array_equal(pred[:, :2], arc[:, :2])


def _random_case(rng, n):
    X = np.zeros((n, 12))
    I = np.full((n, n, INTENT.size), np.nan)
    paths = []
    for i in range(n):
        start = (*rng.uniform(-3000, 3000, 2), rng.uniform(-math.pi, math.pi))
        goal = (*rng.uniform(-3000, 3000, 2), rng.uniform(-math.pi, math.pi))
        p = shortest_path(start, goal, rng.uniform(500, 900))
        paths.append(p)
        s0 = rng.uniform(0.0, p.length)
        X[i] = _state_on(p, s0, rng.uniform(130, 170), h=3000 + rng.uniform(-200, 200),
                         phi=rng.uniform(-0.5, 0.5), gamma=rng.uniform(-0.05, 0.05))
        I[:, i] = _intent_on(p, s0, X[i, S.V], 20.0)
        I[:, i, INTENT.planned_altitude_m] = 3000 + rng.uniform(-300, 300)
    Xh = perfect_beliefs(X) + rng.normal(size=(n, n, 12)) * np.r_[[0.5, 0, 0, 0, 0, 0, 0.01, 0.005, 0.02,
                                                                    20, 20, 5]]
    Xh[np.arange(n), np.arange(n)] = X
    I[rng.uniform(size=(n, n)) < 0.2] = np.nan  # intents not (yet) heard
    return X, Xh, I, paths


def test_the_compiled_intent_pieces_match_their_numpy_references():
    rng = np.random.default_rng(41)
    hits = 0
    for _ in range(40):
        n = int(rng.integers(2, 8))
        X, Xh, I, paths = _random_case(rng, n)
        a = plan_loss_intervals(X, Xh, I, 300.0, 300.0, 20.6, 0.25, HTOL, TTOL, method="numba")
        b = plan_loss_intervals(X, Xh, I, 300.0, 300.0, 20.6, 0.25, HTOL, TTOL, method="numpy")
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9)
        hits += int(np.isfinite(a.t_in_s).sum())
        tab = segment_table(paths)
        s_now = np.array([rng.uniform(0, p.length * 1.2) for p in paths])
        ts = np.tile(np.linspace(0.0, 9000.0, 200), (n, 1))
        th = 3000.0 + rng.uniform(-1, 1, (n, 1)) * ts / 50.0
        args = (tab, s_now, ts, th, rng.uniform(2000, 4000, n), rng.uniform(size=n) < 0.8,
                np.where(rng.uniform(size=n) < 0.3, 3100.0, np.nan), 0.14)
        np.testing.assert_allclose(own_intent(*args, method="numba"), own_intent(*args, method="numpy"),
                                   rtol=1e-12, atol=1e-9)
    assert hits > 10


def test_the_roll_out_conflict_is_seen_on_the_intent_and_missed_on_the_bank():
    """A is 10 s from the end of a starboard turn onto a straight line north; B flies west across
    that line. Flown as planned they pass within the standard; on A's bank, still turning, they
    would not."""
    R_turn, V = 700.0, 150.0
    path = shortest_path((0.0, 0.0, -math.pi / 2), (6000.0, 1400.0, 0.0), R_turn)  # R then straight north
    assert path.word[0] == "R" and path.segment_lengths_m[1] > 3000.0
    s0 = path.segment_lengths_m[0] - 10.0 * V
    A = _state_on(path, s0, V, phi=math.atan(V * V / (9.80665 * R_turn)))
    t_meet = 18.0
    meet = path.pose_at(s0 + V * t_meet)[:2]
    B = np.zeros(12)
    B[S.x], B[S.y], B[S.h], B[S.V], B[S.psi] = meet[0], meet[1] + V * t_meet, 3000.0, V, -math.pi / 2
    X = np.array([A, B])
    I = np.full((2, 2, INTENT.size), np.nan)
    I[:, 0] = _intent_on(path, s0, V, 20.6)
    t = np.linspace(0.0, 20.6, 2061)  # the truth: A on its path, B straight
    a_true = path.pose_at(s0 + V * t)[:, :2]
    b_true = np.column_stack([np.full(t.size, meet[0]), meet[1] + V * (t_meet - t)])
    assert np.hypot(*(a_true - b_true).T).min() < 300.0
    known = np.ones((2, 2), dtype=bool)
    on_plan = detect(X, perfect_beliefs(X), known, 300.0, 300.0, 20.6, "intent", 0.25, intent=I,
                     heading_tolerance_rad=HTOL, track_tolerance_m=TTOL)
    on_bank = detect(X, perfect_beliefs(X), known, 300.0, 300.0, 20.6, "arcs", 0.25)
    assert on_plan.conflict[0, 1] and on_plan.conflict[1, 0]
    assert not on_bank.conflict[0, 1] and not on_bank.conflict[1, 0]


def test_the_intent_travels_in_the_messages_with_their_loss_and_latency():
    """The paper's geometry, 20 % loss and 0.3 s latency: every intent aircraft i holds of j is
    the one j wrote at that entry's stamp, and many are a step or more old."""
    sc = load_scenario("paper", {"avoidance.method": "layered", "avoidance.detector": "intent",
                                 "comms.loss_probability": 0.2, "comms.latency_s": 0.3})
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=40.0, plots=False))
    m.start()
    sl = slice(COORD.segment_kind, COORD.segment_kind + INTENT.size)
    said: dict[tuple[int, float], np.ndarray] = {}
    checked = old = 0
    t = m.fdm.time_s
    while t < 40.0:
        step = m.begin_step(t)
        T = m.guidance.machine.table
        for j in range(m.n):
            said[(j, float(T[j, j, COORD.stamp_s]))] = T[j, j, sl].copy()
        for i in range(m.n):
            for j in range(m.n):
                stamp = float(T[i, j, COORD.stamp_s])
                if i != j and np.isfinite(stamp) and np.isfinite(T[i, j, COORD.segment_kind]):
                    np.testing.assert_array_equal(T[i, j, sl], said[(j, stamp)])
                    checked += 1
                    old += stamp < T[j, j, COORD.stamp_s]
        m.finish_step(step)
        t = m.fdm.time_s
    assert checked > 1000 and old > 100


def test_the_intent_tolerances_reach_the_tactical_prediction(monkeypatch):
    """``[avoidance] intent_heading_tolerance_deg`` and ``intent_track_tolerance_m`` are the tolerances
    the tactical layer predicts on the intents with."""
    import assembly.avoidance as av

    seen = []
    real = av.plan_loss_intervals

    def spy(*args, **kwargs):
        seen.append(args[-2:])
        return real(*args, **kwargs)

    monkeypatch.setattr(av, "plan_loss_intervals", spy)
    sc = load_scenario("paper", {"avoidance.method": "layered", "avoidance.detector": "intent",
                                 "avoidance.intent_heading_tolerance_deg": 12.0,
                                 "avoidance.intent_track_tolerance_m": 55.0})
    p = sc.avoidance.resolved(sc.apf.z_min_m, sc.topology.comm_radius_m, 130.0, 170.0)
    X = np.array([_state_on(shortest_path((0.0, 0.0, 0.0), (5000.0, 0.0, 0.0), 700.0), 0.0, 150.0)] * 2)
    X[1, S.x] += 2000.0
    av.TacticalAvoidance(2, p, method="numpy").step(0.0, X, perfect_beliefs(X), np.ones((2, 2), dtype=bool))
    assert len(seen) == 2 and all(a == pytest.approx(math.radians(12.0), rel=1e-12) and b == 55.0
                                  for a, b in seen)
