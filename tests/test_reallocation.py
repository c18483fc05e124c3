"""Re-allocation of the en-route survivors (assembly.reallocation): the hysteresis (the new plan is
taken exactly when its gain exceeds both the metres and the fraction thresholds), the fixed
points of [allocation] fixed (a fixed aircraft keeps its point even when a swap would shorten
its path), the renumbering of the fixed aircraft into the sub-problem, the slot rule, and the
decision's lengths against the Dubins planner (a second computation)."""
import math

import numpy as np
import pytest

from assembly.allocation import AllocationParams
from assembly.dubins import plan_path, planning_radius_m
from assembly.reallocation import fixed_for, reallocate_en_route, survivor_slots

R = planning_radius_m(math.radians(30.0), 150.0)
CLIMB = math.radians(5.0)


def _crossed(n_far: float = 30000.0):
    """Three aircraft flying north abreast, 3 km apart, each holding the point ahead of the
    aircraft on the other side (the outer two swapped), and what is left of those paths."""
    pos = np.array([[0.0, -3000.0, 3000.0], [0.0, 0.0, 3000.0], [0.0, 3000.0, 3000.0]])
    yaw = np.zeros(3)
    points = np.array([[n_far, 3000.0, 3000.0], [n_far, 0.0, 3000.0], [n_far, -3000.0, 3000.0]])
    remaining = np.array([plan_path(p, y, q, 0.0, R, CLIMB).length for p, y, q in zip(pos, yaw, points)])
    return pos, yaw, points, np.array([4, 0, 3]), remaining


@pytest.mark.parametrize("method", ["paper", "optimal"])
def test_the_hysteresis_decides_exactly_at_the_gain(method):
    pos, yaw, pts, ids, rem = _crossed()
    params = AllocationParams(method=method)
    d0 = reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, 0.0, 0.0)
    assert d0.reassigned and d0.gain_m > 100.0  # straightening the swap shortens the paths
    # the new lengths are the Dubins planner's, from where the aircraft are to their new points
    new_pts = {int(k): pts[list(ids).index(int(k))] for k in ids}
    L = [plan_path(p, y, new_pts[int(k)], 0.0, R, CLIMB).length for p, y, k in zip(pos, yaw, d0.assignment)]
    assert d0.new_m == pytest.approx(sum(L), rel=1e-9)
    assert d0.present_m == pytest.approx(rem.sum(), rel=1e-12)
    g = d0.gain_m
    assert reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, g - 1.0,
                               0.0).reassigned
    kept = reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, g + 1.0, 0.0)
    assert not kept.reassigned and np.array_equal(kept.assignment, ids)  # everyone keeps the point it holds
    f = g / d0.present_m
    assert reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, 0.0,
                               f * 0.999).reassigned
    assert not reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, 0.0,
                                   f * 1.001).reassigned
    # both thresholds must be passed: the metres alone or the fraction alone is not enough
    assert not reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, g - 1.0,
                                   f * 1.001).reassigned


@pytest.mark.parametrize("method", ["paper", "optimal"])
def test_a_fixed_aircraft_keeps_its_fixed_point(method):
    pos, yaw, pts, ids, rem = _crossed()
    free = reallocate_en_route(
        [3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, AllocationParams(method=method),
        0.0, 0.0)
    assert free.reassigned and free.assignment[0] != ids[0]  # without the rule, aircraft 4 would move
    # aircraft 4 (0-based 3) is fixed to point 5 (0-based 4), the point it holds now
    params = AllocationParams(method=method, fixed={4: 5})
    d = reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, rem, 0.0, R, CLIMB, params, 0.0, 0.0)
    assert d.assignment[0] == 4
    assert sorted(d.assignment.tolist()) == sorted(ids.tolist())  # the same points, each once


def test_fixed_aircraft_are_renumbered_into_the_sub_problem():
    # fleet fixed {2: 2, 3: 3}; en route: aircraft 3 and 5 (0-based 2, 4) holding points 3 and 4
    assert fixed_for({2: 2, 3: 3}, [2, 4], [2, 3]) == {1: 1}  # aircraft 3 -> point 3 is sub-aircraft 1 -> 1
    assert fixed_for({2: 2, 3: 3}, [4, 2], [3, 2]) == {2: 2}
    assert fixed_for({2: 2, 3: 3}, [0, 4], [0, 4]) == {}  # neither fixed aircraft is en route


def test_nobody_en_route_and_the_slot_rule():
    d = reallocate_en_route(
        [], np.zeros((0, 3)), [], np.zeros((0, 3)), [], [], 0.0, R, CLIMB, AllocationParams(),
        0.0, 0.0)
    assert not d.reassigned and d.result is None
    a = np.array([0, 1, 2, 4, 3])
    survivors = np.array([True, True, False, True, True])
    np.testing.assert_array_equal(survivor_slots(a, survivors), a)  # "remove": every survivor keeps its slot
    with pytest.raises(ValueError, match="rule"):
        survivor_slots(a, survivors, "shuffle")


def test_a_longer_new_plan_is_reported_as_lengthening():
    """Regression: a new plan longer than the paths held was reported as "would shorten by -N m"."""
    pos, yaw, pts, ids, rem = _crossed()
    d = reallocate_en_route([3, 0, 4], pos, yaw, pts, ids, 0.4 * rem, 0.0, R, CLIMB, AllocationParams(), 0.0,
                            0.0)
    assert d.gain_m < 0.0 and not d.reassigned
    assert f"would lengthen by {-d.gain_m:.0f} m" in d.reason and "shorten by -" not in d.reason
