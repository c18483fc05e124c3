"""Regression: dispersed draws that collided under the layered method (tests/cases/*.toml).

* ``three_way_crossing.toml``: U3 and U4 passed 141 m apart at 82.8 s while both resolved against
  U5; the closest-approach detector saw the U3-U4 conflict 7.1 s ahead, too late.
* ``field_squeeze.toml``: with the interval detector, U3 and U4 passed 147 m apart at 85.3 s:
  U3, resolving upwards against U4, was pushed down by the potential field of U2 above it.

Both now keep every pair above the collision radius through the encounter (the first 120 s), on
the analytic backend in the default suite and on JSBSim in the slow one. Switching
``[avoidance] resolution_owns_vertical`` off brings the second collision back: the key is what
fixed it.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from assembly.results import run_mission

CASES = Path(__file__).parent / "cases"


def _fly(name: str, fdm: str = "analytic", **overrides):
    return run_mission(CASES / f"{name}.toml", fdm=fdm, duration_s=120.0, overrides=overrides or None).summary


@pytest.mark.parametrize("name", ["three_way_crossing", "field_squeeze"])
def test_the_draws_that_collided_keep_every_pair_apart(name):
    s = _fly(name)
    assert s["collisions"] == [] and s["safety"]["collision"]["events"] == 0
    assert s["min_separation_m"] > s["safety"]["collision_radius_m"]


def test_the_field_pushing_a_resolving_aircraft_vertically_is_what_collided():
    s = _fly("field_squeeze", **{"avoidance.resolution_owns_vertical": False})
    assert [c["pair"] for c in s["collisions"]] == ["3-4"]
    assert 80.0 < s["collisions"][0]["min_t_s"] < 90.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["three_way_crossing", "field_squeeze"])
def test_the_draws_that_collided_keep_every_pair_apart_on_jsbsim(name):
    s = _fly(name, fdm="jsbsim")
    assert s["collisions"] == [] and s["min_separation_m"] > s["safety"]["collision_radius_m"]


@pytest.mark.parametrize("duration_s, says", [
    (60.0, r"fleet phase POINT_ASSEMBLY: not arrived U1, U2, U3, U4, U5\)"),
    (190.0, r"fleet phase TIGHT: slot errors U\d \d+ m, U\d \d+ m, U\d \d+ m \(complete below 20 m\)"),
])
def test_a_run_that_does_not_complete_says_what_holds_it_back(duration_s, says):
    s = run_mission("paper", fdm="analytic", duration_s=duration_s).summary
    assert s["status"] == "failed"
    assert re.search(says, s["reason"]), s["reason"]


def test_a_run_ended_inside_the_completion_hold_says_so():
    """Regression: a run ended while the completion test held but not yet for complete_hold_s said only
    "(fleet phase TIGHT)". The paper run completes at t_c; ended 3 s before, its slot errors and speed
    spread already pass (they must have held for the 10 s hold before t_c)."""
    t_c = run_mission("paper", fdm="analytic", overrides={"scenario.end_after_complete_s": 0.5}
                      ).summary["phase_start_s"]["complete"]
    s = run_mission("paper", fdm="analytic", duration_s=t_c - 3.0).summary
    assert s["status"] == "failed"
    assert re.search(r"fleet phase TIGHT: slot errors below 20 m and speed spread \d\.\d\d m/s now, not yet "
                     r"held 10 s in every aircraft's own view\)", s["reason"]), s["reason"]


def test_a_run_can_end_a_set_time_after_the_fleet_completes():
    """[scenario] end_after_complete_s: the same flight up to then, bit for bit, ended there."""
    full = run_mission("paper", fdm="analytic")
    short = run_mission("paper", fdm="analytic", overrides={"scenario.end_after_complete_s": 5.0})
    s, f = short.summary, full.summary
    assert s["status"] == "completed" and f["sim_time_s"] == 450.0
    t_complete = f["phase_start_s"]["complete"]
    assert s["sim_time_s"] == pytest.approx(t_complete + 5.0 + 0.1, abs=1e-6)  # the step after t + 5 s
    for key in ("phase_start_s", "arrival_times_s", "assignment"):
        assert s[key] == f[key]
    n = len(short.trajectory)
    assert short.trajectory.equals(full.trajectory.iloc[:n])


def test_a_lateral_resolution_that_would_close_the_miss_is_not_flown():
    """tests/cases/starboard_closes.toml: a crossing pair 3.2 s from a 172 m miss at the start; both
    turning starboard closed it to 141 m. The turn is flown only where it widens the predicted
    miss, and the pair stays apart."""
    s = run_mission(CASES / "starboard_closes.toml", fdm="analytic", duration_s=20.0).summary
    assert s["collisions"] == [] and s["min_separation_m"] > s["safety"]["collision_radius_m"]
    assert s["pair_min_separation_m"]["1-3"] == s["min_separation_m"]


@pytest.mark.parametrize("basis, predicts", [("timing", False), ("space", True)])
def test_the_space_basis_predicts_the_crossing_the_timing_missed(basis, predicts):
    """three_way_crossing.toml: the strategic layer predicted U3-U5, U2-U5 and U4-U5 on the planned
    timing, not U3-U4, whose paths cross near x = 125 m, y = -538 m; the speed laws then changed the
    timing. With ``strategic_basis = "space"`` the crossing itself is a conflict, whenever flown."""
    r = run_mission(CASES / "three_way_crossing.toml", fdm="analytic", duration_s=6.0,  # allocation at 3.6 s
                    overrides={"avoidance.strategic_basis": basis})
    ev = r.events
    predicted = ev[ev["event"] == "conflict_predicted"]
    pairs = {(int(a), d.split()[1]) for a, d in zip(predicted["aircraft"], predicted["detail"])}
    assert ((3, "U4") in pairs) is predicts, sorted(pairs)
    assert {(3, "U5"), (4, "U5")} <= pairs  # both bases find the pairs the plan's timing brings together
