"""Losing an aircraft mid-mission, end to end (assembly.loss in the mission loop).

* A lost aircraft on the paper scenario (analytic): it is detected within the heartbeat bound,
  the loss is broadcast, G1 is repaired by the bypass rule, the survivors complete their
  formation without a pair closer than z_min; the record keeps N aircraft with the lost one NaN
  and REMOVED from its fault on, it is in no logged pair afterwards, and the replay marks it
  destroyed and removes it.
* A radio failure: the silent aircraft keeps its last commands, is detected by time-out and,
  with the sensed field, avoided (no pair below z_min although it flies through the formation);
  with the paper's communicated field it is invisible once its messages time out, and it comes
  closer than z_min unless ``[loss] silent_avoidance_s`` keeps its dead-reckoned position in
  the field (slow: these are what happens, measured).
* An engine failure: throttle 0, the glide, the report in the heartbeats, the exit below the
  aircraft data's altitude envelope (slow).
* The paper scenario with one lost aircraft (1..5) at each of five times spread over the phases:
  the survivors complete their formation, no pair below z_min, in all 25 runs (slow), and one
  such run on JSBSim (slow).
"""
from __future__ import annotations

import csv

import numpy as np
import pytest

from aircraft import S
from assembly.heartbeat import detection_latency_bound
from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario

LOSS_TIMES_S = (40.0, 100.0, 130.0, 200.0, 350.0)  # point assembly (before and after the 2-3 encounter),
#   holding, tight (compressing), complete: the phases of the paper run (docs/results.md)
BIG_DURATION_S = 600.0  # room to re-form after a loss at 350 s


def fly(aircraft, t_s, kind="lost", duration_s=450.0, fdm="analytic", out=None, **over):
    sc = load_scenario("paper", {"faults[0].aircraft": aircraft, "faults[0].t_s": t_s, "faults[0].kind": kind,
                                 "scenario.duration_s": duration_s, **over})
    m = Mission(sc, MissionOptions(fdm=fdm, duration_s=duration_s, seed=1, plots=False))
    return sc, m, m.run(out)


def present_min_separation(m, t0: float = -np.inf) -> float:
    """The smallest distance between two aircraft both still in the simulation (from t0 on), from
    the record (NaN rows are aircraft no longer there): a second computation of the pair safety."""
    P = m.recorder.X[m.recorder.t_s >= t0 - 1e-9][:, :, [S.x, S.y, S.h]]
    d = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=-1)
    iu, ju = np.triu_indices(P.shape[1], 1)
    return float(np.nanmin(d[:, iu, ju]))


def events(m, name):
    return [e for e in m.recorder.events if e[2] == name]


def test_a_lost_aircraft_end_to_end(tmp_path):
    sc, m, s = fly(4, 150.0, out=tmp_path)
    p, dt = sc.loss, sc.rates.guidance_dt_s
    assert s["status"] == "completed", s["reason"]
    assert s["lost_aircraft"] == [4] and s["survivors"] == [1, 2, 3, 5]
    lat = s["detection_latency_s"]["4"]
    assert p.heartbeat_timeout_s - p.heartbeat_period_s < lat <= detection_latency_bound(
        "lost", p.heartbeat_period_s, p.heartbeat_timeout_s, dt, sc.comms.max_delay_s) + 1e-9
    (lost,), (det,), (rep,), (real,) = (events(m, k) for k in (
        "aircraft_lost", "loss_detected", "g1_repaired",
        "reallocation"))
    assert lost[0] == pytest.approx(150.0) and det[0] == pytest.approx(150.0 + lat) and det[1] == 4
    assert det[0] <= rep[0] == real[0] == s["reallocation_t_s"][0]  # after the notice was acknowledged
    # the paper's ring 1 -> 2 -> 4 -> 5 -> 3 -> 1 without 4: its predecessor 2 links to its successor 5
    assert s["g1_repairs"][0]["bypass_edges"] == [[2, 5]] and m.g1[4, 1] == 1.0 and not m.g1[3].any()
    # the survivors' formation; the pair safety counts only aircraft still in the simulation
    assert s["collisions"] == [] and present_min_separation(m) > sc.apf.z_min_m
    sampled = present_min_separation(m)
    # continuous between the steps: at most the sampled minimum, less by at most the half-step
    # sagitta of the fastest relative pass, (V_rel dt / 2)^2 / (2 d), V_rel <= 2 V_max
    sag = (2.0 * sc.speeds.V_max_mps * sc.rates.guidance_dt_s / 2.0) ** 2 / (2.0 * sampled)
    assert sampled - sag <= s["min_separation_m"] <= sampled + 1e-6
    assert s["min_separation_after_loss_m"] == pytest.approx(present_min_separation(m, 150.0))
    assert "4" not in s["min_separation_after_loss_pair"].split("-")
    assert s["final_formation_rms_error_m"] < sc.phases.complete_position_error_m
    assert s["time_to_reform_s"] == pytest.approx(s["phase_start_s"]["complete"] - 150.0)
    # N = 5 in every output; aircraft 4 is NaN and REMOVED from its fault on
    t = m.recorder.t_s
    X4 = m.recorder.X[:, 3]
    assert np.isfinite(X4[t < 150.0 - 1e-9]).all() and np.isnan(X4[t >= 150.0 - 1e-9]).all()
    with open(tmp_path / "trajectory.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["aircraft"] == "4"]
    assert {r["phase"] for r in rows if float(r["t"]) >= 150.0} == {"REMOVED"}
    with open(tmp_path / "topology.csv") as f:
        late = [r for r in csv.DictReader(f) if float(r["t"]) >= 150.0 and "4" in (r["i"], r["j"])]
    assert late == []  # no link to an aircraft that is not there
    acmi = (tmp_path / "assembly.acmi").read_text().splitlines()
    k = acmi.index("0,Event=Destroyed|104|U4 destroyed")
    assert acmi[k + 1] == "-104" and not any(ln.startswith("104,") for ln in acmi[k:])


def test_a_radio_failure_is_detected_and_the_silent_aircraft_avoided():
    # aircraft 4 is 3.9 km behind at 170 m/s when its radio fails at 200 s: on its last commands it
    # flies on straight through the survivors' formation
    sc, m, s = fly(4, 200.0, kind="radio", **{"comms.field_information": "sensed"})
    p, dt = sc.loss, sc.rates.guidance_dt_s
    assert s["lost_aircraft"] == [4] and s["survivors"] == [1, 2, 3, 5]
    lat = s["detection_latency_s"]["4"]
    assert p.heartbeat_timeout_s - p.heartbeat_period_s < lat <= p.heartbeat_timeout_s + dt + 1e-9
    t = m.recorder.t_s
    after = t >= 200.0 - 1e-9
    cmd4 = m.recorder.cmd[after, 3]
    assert np.all(cmd4[:, :3] == cmd4[0, :3]) and np.isfinite(cmd4[:, :3]).all()  # its last commands, held
    assert np.isfinite(m.recorder.X[:, 3]).all()  # still in the simulation
    close = min(v for k, v in s["pair_min_separation_m"].items() if "4" in k)
    assert close < sc.apf.z_max_m  # it did come through the formation's field ...
    assert s["collisions"] == [] and present_min_separation(m) > sc.apf.z_min_m  # ... and was avoided
    assert s["status"] == "completed", s["reason"]


@pytest.mark.slow
def test_with_communicated_information_a_silent_aircraft_is_avoided_only_by_its_dead_reckoning():
    _, _, s0 = fly(4, 200.0, kind="radio")
    sc, _, s1 = fly(4, 200.0, kind="radio", **{"loss.silent_avoidance_s": 120.0})
    z_min = sc.apf.z_min_m
    assert s0["min_separation_m"] < z_min and s0["collisions"]  # invisible after the time-out
    assert s1["collisions"] == [] and s1["min_separation_m"] > z_min  # avoided at its dead-reckoned position


@pytest.mark.slow
def test_an_engine_failure_glides_away_and_leaves():
    sc, m, s = fly(4, 200.0, kind="engine")
    p, dt = sc.loss, sc.rates.guidance_dt_s
    assert s["status"] == "completed", s["reason"]
    assert s["detection_latency_s"]["4"] <= detection_latency_bound("engine", p.heartbeat_period_s,
                                                                    p.heartbeat_timeout_s, dt, 0.0) + 1e-9
    t = m.recorder.t_s
    (removed,) = events(m, "aircraft_removed")
    glide = (t >= 200.0) & (t < removed[0])
    assert np.all(m.recorder.controls[glide, 3, 0] == 0.0)  # throttle 0
    h, V = m.recorder.X[glide, 3, S.h], m.recorder.X[glide, 3, S.V]
    # no thrust: the energy height h + V^2 / 2g only falls (drag), step by step; the glide first
    # trades speed for height (pitch for speed), then, near the glide speed, descends to the exit
    assert np.all(np.diff(h + V**2 / (2.0 * 9.80665)) < 0.0)
    near = np.flatnonzero(V <= sc.speeds.V_min_mps + 2.0)[0]
    assert h[-1] < 2000.0 + 20.0 and np.all(np.diff(h[near:]) < 0.0)
    assert np.all(np.abs(m.recorder.X[glide, 3, S.phi]) < np.radians(5.0))  # wings level
    assert np.isnan(m.recorder.X[t >= removed[0], 3]).all()
    assert s["collisions"] == [] and present_min_separation(m) > sc.apf.z_min_m


@pytest.mark.slow
@pytest.mark.parametrize("t_s", LOSS_TIMES_S)
@pytest.mark.parametrize("aircraft", [1, 2, 3, 4, 5])
def test_the_survivors_complete_their_formation_after_any_single_loss(aircraft, t_s):
    sc, m, s = fly(aircraft, t_s, duration_s=BIG_DURATION_S)
    assert s["status"] == "completed", s["reason"]
    assert s["survivors"] == [a for a in range(1, 6) if a != aircraft]
    # the survivors' formation, after the loss
    assert s["phase_start_s"]["complete"] > s["reallocation_t_s"][0]
    assert s["collisions"] == [] and present_min_separation(m) > sc.apf.z_min_m
    assert s["final_formation_rms_error_m"] < sc.phases.complete_position_error_m


@pytest.mark.slow
def test_a_loss_on_jsbsim():
    sc, m, s = fly(4, 150.0, fdm="jsbsim")
    assert s["status"] == "completed", s["reason"]
    assert s["lost_aircraft"] == [4] and s["survivors"] == [1, 2, 3, 5]
    assert s["collisions"] == [] and present_min_separation(m) > sc.apf.z_min_m
    assert s["final_formation_rms_error_m"] < sc.phases.complete_position_error_m
