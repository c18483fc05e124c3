"""The speed a type's engine allows (aircraft/speed_authority.py) and the inner-loop check's
speed allowance built on it (aircraft/inner_loop_check.py, docs/model.md "Inner-loop gains per type").

* the level-flight acceleration limits equal the analytic model's own V̇ at the trim state with
  the throttle at a stop, to the thrust line's cos α (a second implementation: eq. (1));
* the shortest time of a step lies between |ΔV| / max|a| and |ΔV| / min|a| and adds up over
  consecutive steps;
* a step past the type's top level speed is refused with the speed named;
* the check's allowances: zero for the A4, t_type − t_A4 on each speed step of another type,
  and the judged speed window moves by exactly the allowance.
"""
import math

import numpy as np
import pytest

from aircraft import inner_loop_check as check
from aircraft.analytic_trim import trim
from aircraft.dynamics import derivatives
from aircraft.engine import thrust_limits_n
from aircraft.inner_loop import N_FLAGS, InnerLoopGains
from aircraft.params import load_aircraft
from aircraft.speed_authority import (
    SpeedAuthorityError,
    level_acceleration_limits_mps2,
    shortest_speed_change_s,
)
from aircraft.state import S

H_M = 3000.0
K = 1.5


@pytest.mark.parametrize("model", ["a4", "t38"])
def test_limits_are_the_models_own_acceleration_at_a_throttle_stop(model):
    p = load_aircraft(model)
    speeds = np.array([140.0, 170.0])
    a_max, a_min = level_acceleration_limits_mps2(p, speeds, H_M, K)
    for V, up, down in zip(speeds, a_max, a_min):
        tp = trim(p, V, H_M, scale=K)
        X = tp.state()[None, :]
        surf = np.array([[tp.elevator_rad, tp.aileron_rad, tp.rudder_rad]])
        lo, hi = (float(t[0]) for t in thrust_limits_n(V, H_M, p))
        for T, a in ((hi, up), (lo, down)):
            Vdot = derivatives(0.0, X, np.array([T]), surf, p, K)[0, S.V]
            # thrust along body x, velocity at alpha: V̇ = (T - T_trim) cos(alpha) / m
            assert Vdot == pytest.approx(a * math.cos(tp.alpha_rad), rel=1e-6)
            assert abs(math.cos(tp.alpha_rad) - 1.0) < 0.01  # the approximation the module states
    assert np.all(a_max > 0) and np.all(a_min < 0)


def test_step_time_is_bounded_by_the_extreme_accelerations_and_adds_up():
    p = load_aircraft("a4")
    grid = np.arange(130.0, 171.0, 1.0)
    a_max, a_min = level_acceleration_limits_mps2(p, grid, H_M, K)
    up = shortest_speed_change_s(p, 130.0, 170.0, H_M, K)
    assert 40.0 / a_max.max() <= up <= 40.0 / a_max.min()
    down = shortest_speed_change_s(p, 150.0, 130.0, H_M, K)
    sub = (grid >= 130.0) & (grid <= 150.0)
    assert 20.0 / np.abs(a_min[sub]).max() <= down <= 20.0 / np.abs(a_min[sub]).min()
    parts = (shortest_speed_change_s(p, 130.0, 150.0, H_M, K)
             + shortest_speed_change_s(p, 150.0, 170.0, H_M, K))
    assert parts == pytest.approx(up, rel=1e-12)
    assert shortest_speed_change_s(p, 150.0, 150.0, H_M, K) == 0.0


def test_a_step_past_the_top_level_speed_is_refused_naming_the_speed():
    p = load_aircraft("f80c")  # the least powerful type: no level trim above about 181 m/s at k = 1.5
    with pytest.raises(SpeedAuthorityError, match=r"f80c has no level trim at 18\d\.\d m/s"):
        shortest_speed_change_s(p, 140.0, 200.0, H_M, K)


def test_the_a4_gets_no_allowance_and_another_type_its_extra_time():
    a4 = load_aircraft("a4")
    assert check.speed_step_allowances_s(a4, check.COMMAND_TIMELINE, H_M, K) == (0.0,) * len(
        check.COMMAND_TIMELINE)
    t38 = load_aircraft("t38")
    tl = check.timeline_for(170.0)
    got = check.speed_step_allowances_s(t38, tl, H_M, K)
    for k, d in enumerate(got):
        if k == 0 or tl[k][1] == tl[k - 1][1]:
            assert d == 0.0
            continue
        want = (shortest_speed_change_s(t38, tl[k - 1][1], tl[k][1], H_M, K)
                - shortest_speed_change_s(a4, check.COMMAND_TIMELINE[k - 1][1], check.COMMAND_TIMELINE[k][1],
                                          H_M, K))
        assert d == max(0.0, want)
    assert got[-1] > 1.0  # the T38's +40 m/s step needs longer than the A4's (docs/model.md)


def test_stretch_keeps_each_window_its_length_plus_its_allowance():
    tl = check.COMMAND_TIMELINE
    allow = [0.0] * len(tl)
    allow[-2], allow[-1] = 2.0, 5.0
    out = check.stretch_timeline(tl, allow)
    starts, new = np.array([r[0] for r in tl]), np.array([r[0] for r in out])
    assert np.array_equal(new[:-1], starts[:-1])  # rows up to the first allowance's own keep their start
    assert new[-1] == starts[-1] + 2.0
    assert [r[1:] for r in out] == [r[1:] for r in tl]


def _record(V, t, timeline, allowances):
    n = t.size
    X = np.zeros((n, 12))
    X[:, S.V] = V
    cmd = check.command_sequence(t, 0.0, 0.0, timeline)
    X[:, S.phi], X[:, S.theta] = cmd[:, 1], cmd[:, 2]
    X[:, S.psi] = np.nan_to_num(cmd[:, 3])
    return {"t": t, "X": X, "cmd": cmd, "u": np.zeros((n, 4)), "status": "ok", "dt_control_s": t[1] - t[0],
            "timeline": timeline, "gains": InnerLoopGains(), "flags": np.zeros((n, N_FLAGS)),
            "speed_allowances_s": allowances}


def test_the_speed_window_opens_exactly_the_allowance_later():
    # a step 150 -> 130 m/s at 10 s that the airframe makes in 15 + 4 s: a ramp reaching 130 at 29 s
    timeline = ((0.0, 150.0, 0.0, 0.0, None), (10.0, 130.0, 0.0, 0.0, None))
    t = np.arange(0.0, 40.0, 0.01)
    V = np.where(t < 10.0, 150.0, np.maximum(130.0, 150.0 - 20.0 * (t - 10.0) / 19.0))
    late = check.settled_errors(_record(V, t, timeline, (0.0, 0.0)))["speed_error_mps"]
    assert late == pytest.approx(20.0 * 4.0 / 19.0, abs=0.02)  # judged at 25 s, 4 s before arrival
    given = check.settled_errors(_record(V, t, timeline, (0.0, 4.0)))["speed_error_mps"]
    assert given == pytest.approx(0.0, abs=1e-9)  # judged from 29 s: arrived
