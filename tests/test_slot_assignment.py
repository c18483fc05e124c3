"""Tight slots re-assigned by position (assembly.slot_assignment, [formation] tight_slots).

The assignment is checked against brute force over every permutation, for its invariance to
where the formation is, and on the harsh-start draw that deadlocks with the allocated slots
(tests/cases/slot_deadlock.toml): with slots by position it completes.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from assembly.consensus import from_track, track_frame
from assembly.results import run_mission
from assembly.slot_assignment import assign_slots

FRAME = track_frame([5000.0, 0.0, 3000.0], [95000.0, 0.0, 3000.0])
SLOTS = np.array([[0.0, 0.0, 0.0], [-650.0, -650.0, 100.0], [-650.0, 650.0, 100.0], [-1300.0, -1300.0, 100.0],
                  [-1300.0, 1300.0, 100.0]])
CASES = Path(__file__).parent / "cases"


def _cost(q, o, perm):
    q = q - q.mean(axis=0)
    o = o - o.mean(axis=0)
    return float(np.sum((q - o[perm]) ** 2))


def test_the_assignment_is_the_brute_force_optimum_on_random_fleets():
    rng = np.random.default_rng(11)
    for _ in range(40):
        q = rng.normal(0.0, [900.0, 900.0, 60.0], size=(5, 3))
        perm = assign_slots(from_track(q, FRAME), SLOTS, FRAME)
        best = min(itertools.permutations(range(5)), key=lambda p: _cost(q, SLOTS, list(p)))
        assert _cost(q, SLOTS, perm) == pytest.approx(_cost(q, SLOTS, list(best)), rel=1e-12)


def test_aircraft_near_their_slots_keep_them_wherever_the_formation_is():
    rng = np.random.default_rng(3)
    for shift in ([0.0, 0.0, 0.0], [40000.0, -700.0, 250.0]):
        q = SLOTS + np.asarray(shift) + rng.normal(0.0, 50.0, SLOTS.shape)
        assert assign_slots(from_track(q, FRAME), SLOTS, FRAME).tolist() == [0, 1, 2, 3, 4]


def test_two_aircraft_at_each_others_slots_swap():
    q = SLOTS.copy()
    q[[2, 4]] = q[[4, 2]]
    perm = assign_slots(from_track(q + [20000.0, 0.0, 3000.0], FRAME), SLOTS, FRAME)
    assert perm.tolist() == [0, 1, 4, 3, 2]


@pytest.mark.parametrize("slots, completes", [("allocated", False), ("positions", True)])
def test_the_harsh_draw_that_deadlocks_completes_with_slots_by_position(slots, completes):
    s = run_mission(CASES / "slot_deadlock.toml", fdm="analytic", duration_s=450.0,
                    overrides={"formation.tight_slots": slots}).summary
    assert (s["status"] == "completed") is completes, s["reason"]
    assert s["collisions"] == []
    if not completes:
        assert "slot errors U1" in s["reason"]
        assert "the formation laws and the field hold each other" in s["reason"]


@pytest.mark.parametrize("tight_range_m, completes", [(None, False), (600.0, True)])
def test_the_field_deadlock_draw_completes_when_the_tight_field_has_a_shorter_range(tight_range_m, completes):
    """tests/cases/field_deadlock.toml: the neighbours' field, about z_max apart in the tight
    formation, holds U3 and U1 a few hundred metres off their slots; within 600 m only, it does not."""
    s = run_mission(CASES / "field_deadlock.toml", fdm="analytic",
                    overrides=None if tight_range_m is None else {"apf.tight_range_m": tight_range_m}).summary
    assert (s["status"] == "completed") is completes, s["reason"]
    assert s["collisions"] == [] and s["min_separation_m"] > s["safety"]["collision_radius_m"]
    if not completes:
        assert "the formation laws and the field hold each other" in s["reason"]
