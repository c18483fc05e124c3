"""Crafted encounters (assembly.scenario.encounters) under both avoidance methods.

What each check verifies:

* the construction: the planned Dubins paths of every encounter meet in space and time (the
  4-D prediction of :mod:`assembly.deconfliction` brings the pair within 50 m), at the stated
  crossing angle (the turning encounter: at half its turn, while aircraft 1 turns);
* ``paper``: each encounter's minimum separation is the one recorded in
  ``tests/reference/encounters.json`` (within 2 m), and where it is below z_min the record
  says the paper's method collides there;
* ``layered``: every pair at every step stays >= 2 z_min (the target of docs/results.md
  "Safe assembly"); with the strategic layer off, the tactical layer alone keeps every pair >= z_min
  and resolves each conflict once per aircraft (no oscillation), within the inner loop's bank
  limit and the aircraft's speed envelope, and returns to the path's altitude;
* a slow test flies the 90 degree crossing on JSBSim.
"""
from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from assembly.deconfliction import predict_positions
from assembly.plan import plan
from assembly.results import run_mission
from assembly.scenario import scenario_from_document
from assembly.scenario.encounters import encounter, encounter_geometry

REFERENCE = Path(__file__).parent / "reference" / "encounters.json"
CASES = [("crossing", 30), ("crossing", 60), ("crossing", 90), ("crossing", 120), ("crossing", 150),
         ("head_on", None), ("overtaking", None), ("convergence3", 120), ("turning", 90)]
IDS = [k if a is None else f"{k}_{a}" for k, a in CASES]


def _scenario(kind, angle, method):
    return scenario_from_document(tomllib.loads(encounter(kind, angle, method)),
                                  f"encounter_{kind}_{angle}.toml")


_RUNS: dict = {}


def _run(kind, angle, method, **overrides):
    key = (kind, angle, method, tuple(sorted(overrides.items())))
    if key not in _RUNS:
        _RUNS[key] = run_mission(_scenario(kind, angle, method), "analytic", overrides=overrides or None)
    return _RUNS[key]


@pytest.mark.parametrize("kind, angle", CASES, ids=IDS)
def test_planned_paths_meet_in_space_and_time(kind, angle):
    sc = _scenario(kind, angle, "paper")
    res = plan(sc)["results"]["paper"]
    t = np.arange(0.0, sc.duration_s, 0.1)
    P = predict_positions(
        res.paths, np.asarray(sc.aircraft.speed_mps), sc.speeds.V_min_mps, sc.speeds.V_max_mps,
        sc.formation.heading_rad, t)
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if kind == "convergence3" or (i, j) == (0, 1):
                d = np.linalg.norm(P[i] - P[j], axis=1)
                assert d.min() < 50.0, f"U{i + 1}-U{j + 1} pass {d.min():.0f} m apart: not an encounter"
    if kind in ("crossing", "head_on", "turning"):
        _, headings, _, _ = encounter_geometry(kind, None if angle is None else math.radians(angle))
        expected = 180.0 if angle is None else angle
        if kind == "turning":  # aircraft 1 is half-way through its turn at the crossing
            assert math.degrees(headings[1] - headings[0]) == pytest.approx(expected, abs=1e-9)
            expected = 0.5 * angle
        else:
            assert math.degrees(headings[0] - headings[1]) == pytest.approx(expected, abs=1e-9)
        k = int(np.argmin(np.linalg.norm(P[0] - P[1], axis=1)))
        v = np.diff(P[:, k - 1:k + 1, :2], axis=1)[:, 0]
        between = math.degrees(math.acos(np.dot(v[0], v[1]) / np.linalg.norm(v[0]) / np.linalg.norm(v[1])))
        assert between == pytest.approx(expected, abs=1.0)


def _reference():
    return json.loads(REFERENCE.read_text()) if REFERENCE.is_file() else None


@pytest.mark.parametrize("kind, angle", CASES, ids=IDS)
def test_paper_method_reproduces_its_known_minimum(kind, angle, update_reference):
    r = _run(kind, angle, "paper")
    s = r.summary
    key = IDS[CASES.index((kind, angle))]
    z_min = _scenario(kind, angle, "paper").apf.z_min_m
    got = {"min_separation_m": round(float(s["min_separation_m"]), 1),
           "collides": bool(s["min_separation_m"] < z_min)}
    if update_reference:
        ref = _reference() or {}
        ref[key] = got
        REFERENCE.write_text(json.dumps(dict(sorted(ref.items())), indent=1) + "\n")
    ref = _reference()
    assert ref is not None and key in ref, (
        f"{REFERENCE} lacks {key}: run python -m pytest --update-reference once")
    assert got["min_separation_m"] == pytest.approx(ref[key]["min_separation_m"], abs=2.0)
    assert got["collides"] == ref[key]["collides"], (
        f"{key}: the paper's method {'now collides' if got['collides'] else 'no longer collides'}")


@pytest.mark.parametrize("kind, angle", CASES, ids=IDS)
def test_layered_keeps_twice_z_min(kind, angle):
    r = _run(kind, angle, "layered")
    z_min = _scenario(kind, angle, "layered").apf.z_min_m
    assert r.summary["min_separation_m"] >= 2.0 * z_min, r.summary["pair_min_separation_m"]
    assert r.summary["collisions"] == []


@pytest.mark.parametrize("kind, angle", CASES, ids=IDS)
def test_tactical_layer_alone(kind, angle):
    sc = _scenario(kind, angle, "layered")
    r = _run(kind, angle, "layered", **{"avoidance.strategic": False})
    s, tr, ev = r.summary, r.trajectory, r.events
    assert s["min_separation_m"] >= sc.apf.z_min_m, s["pair_min_separation_m"]
    # every aircraft resolves once and ends its resolution (no oscillation)
    assert s["avoidance"]["resolutions_tactical"] == sc.n
    starts = ev[ev.event == "resolution_start"].aircraft.tolist()
    ends = ev[ev.event == "resolution_end"].aircraft.tolist()
    assert sorted(starts) == sorted(ends) == list(range(1, sc.n + 1))
    # flown through the inner loop within the aircraft's limits
    assert np.abs(tr.phi).max() <= sc.inner_loop.bank_limit_rad + math.radians(1.0)
    assert tr.V.min() >= sc.speeds.V_min_mps - 5.0 and tr.V.max() <= sc.speeds.V_max_mps + 5.0
    # returning to the path's altitude after the resolution: by the end at most half as far from
    # it as when the resolution ended (how fast is the phase law's: in ACCOMPANYING the paper's
    # K_h = 0.001 altitude term is slow)
    h0 = sc.aircraft.position_m[0][2]
    for a in range(1, sc.n + 1):
        t_end = ev[(ev.event == "resolution_end") & (ev.aircraft == a)].t.max()
        mine = tr[tr.aircraft == a]
        at_end = abs(mine[np.isclose(mine.t, t_end)].h.iloc[0] - h0)
        assert abs(mine.h.iloc[-1] - h0) < 0.5 * at_end, (a, at_end)


@pytest.mark.slow
def test_crossing_90_on_jsbsim():
    sc = _scenario("crossing", 90, "layered")
    r = run_mission(sc, "jsbsim")
    assert r.summary["min_separation_m"] >= 2.0 * sc.apf.z_min_m
    p = run_mission(_scenario("crossing", 90, "paper"), "jsbsim")
    assert p.summary["min_separation_m"] < r.summary["min_separation_m"]
