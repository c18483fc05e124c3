"""The assembly mission on JSBSim (the ×1.5 A4): the close encounter in a shortened run by
default, the whole paper scenario as a slow test."""
from __future__ import annotations

import pytest

from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario


def test_jsbsim_encounter_of_2_and_3_is_resolved_by_a_g2_link(tmp_path):
    """First 140 s: allocation, Dubins flight, the 2-3 crossing (t ~ 85 s) and all arrivals."""
    sc = load_scenario("paper")
    s = Mission(sc, MissionOptions(fdm="jsbsim", duration_s=140.0, seed=sc.seed, plots=False)).run(tmp_path)
    assert s["status"] == "failed" and "did not complete" in s["reason"]  # 140 s is too short to finish
    assert s["collisions"] == [] and s["min_separation_m"] > sc.apf.z_min_m
    assert s["pair_2_3"]["min_distance_m"] < sc.topology.comm_radius_m
    assert s["pair_2_3"]["max_weight"] > 0.5 and not s["pair_2_3"]["in_g1"]
    assert all(v is not None for v in s["arrival_times_s"].values())


@pytest.mark.slow
def test_jsbsim_paper_scenario_completes(tmp_path):
    sc = load_scenario("paper")
    s = Mission(sc, MissionOptions(fdm="jsbsim", duration_s=sc.duration_s, seed=sc.seed, plots=False)).run(tmp_path)
    assert s["status"] == "completed", s["reason"]
    assert s["collisions"] == []
    assert s["pair_2_3"]["max_weight"] > 0.5
    assert s["final_formation_rms_error_m"] < 20.0 and s["final_speed_spread_mps"] < 1.0
