"""The assembly mission end to end on the analytic backend (Sections 2.1, 3.4, 3.5, 4).

One full paper run is shared by the tests below (session fixture); each test asserts one
property the paper claims for it, at the bound the issue sets.
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from aircraft.fdm import make_fdm
from assembly.mission import Mission, MissionOptions
from assembly.recorder import TRAJECTORY_COLUMNS
from assembly.run import main
from assembly.scenario import load_scenario


def test_paper_scenario_completes(paper_run):
    sc, mission, s, out = paper_run
    assert s["status"] == "completed", s["reason"]
    ps = s["phase_start_s"]
    assert ps["point_assembly"] < ps["accompanying"] < ps["tight"] < ps["complete"] <= s["sim_time_s"]
    assert all(v is not None for v in s["arrival_times_s"].values())
    assert sorted(s["assignment"].values()) == list(range(1, sc.n + 1))
    assert s["assignment"]["2"] == 2 and s["assignment"]["3"] == 3


def test_no_pair_ever_closer_than_z_min(paper_run):
    sc, mission, s, out = paper_run
    assert s["collisions"] == []
    assert s["min_separation_m"] > sc.apf.z_min_m
    # brute force over the written trajectory (a second implementation of the summary): the
    # straight segments between the recorded steps, sampled densely around the sampled minimum
    df = pd.read_csv(out / "trajectory.csv")
    P = df[["x", "y", "h"]].to_numpy().reshape(-1, sc.n, 3)
    d = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=-1) + np.eye(sc.n) * 1e9
    k, i, j = np.unravel_index(np.argmin(d), d.shape)
    u = np.linspace(0.0, 1.0, 10001)[:, None]
    dense = min(np.linalg.norm((P[a, j] - P[a, i]) + u * ((P[a + 1, j] - P[a + 1, i]) - (P[a, j] - P[a, i])),
                               axis=1).min() for a in (max(k - 1, 0), min(k, len(P) - 2)))
    assert s["min_separation_m"] <= d.min() + 1e-6  # never above the sampled minimum
    assert s["min_separation_m"] == pytest.approx(dense, abs=1e-3)


def test_aircraft_2_and_3_meet_and_get_a_g2_link(paper_run):
    sc, mission, s, out = paper_run
    p23 = s["pair_2_3"]
    assert not p23["in_g1"]
    assert p23["min_distance_m"] < sc.topology.comm_radius_m
    assert p23["max_weight"] > 0.5
    ev = pd.read_csv(out / "events.csv", keep_default_na=False)
    made = ev[(ev.event == "link_made") & ev.detail.str.startswith("U2-U3")]
    assert len(made) >= 1


def test_final_tight_formation(paper_run):
    sc, mission, s, out = paper_run
    assert s["final_formation_rms_error_m"] < 20.0
    assert s["final_speed_spread_mps"] < 1.0


def test_no_surface_or_throttle_stuck_at_a_limit_in_the_tight_phase(paper_run):
    sc, mission, s, out = paper_run
    df = pd.read_csv(out / "trajectory.csv")
    dt = 1.0 / sc.rates.guidance_hz
    lim = mission.params.limits
    tight = df[df.phase.isin(["TIGHT", "COMPLETE"])]
    for col, lo, hi in (("elevator", lim.elevator_min_rad, lim.elevator_max_rad),
                        ("aileron", -lim.aileron_max_rad, lim.aileron_max_rad),
                        ("rudder", -lim.rudder_max_rad, lim.rudder_max_rad),
                        ("throttle", 0.0, 1.0)):
        at = (tight[col] <= lo + 1e-6) | (tight[col] >= hi - 1e-6)
        seconds = at.groupby(tight.aircraft).sum() * dt
        assert seconds.max() <= 3.0, (col, seconds.to_dict())


def test_output_contract(paper_run):
    sc, mission, s, out = paper_run
    df = pd.read_csv(out / "trajectory.csv")
    assert list(df.columns) == list(TRAJECTORY_COLUMNS)
    assert set(df.aircraft) == set(range(1, sc.n + 1))
    topo = pd.read_csv(out / "topology.csv")
    assert list(topo.columns) == ["t", "i", "j", "distance", "weight", "in_g1"]
    # sparse log: exactly the ordered pairs in G1 or within R_c, at every step (checked from the states)
    P = df[["x", "y", "h"]].to_numpy().reshape(-1, sc.n, 3)
    d = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=-1)
    want = (sc.g1_matrix()[None] != 0) | (d <= sc.topology.comm_radius_m)
    want &= ~np.eye(sc.n, dtype=bool)[None]
    assert len(topo) == int(want.sum())
    k = np.searchsorted(np.unique(df.t), topo.t)
    assert want[k, topo.i - 1, topo.j - 1].all()
    np.testing.assert_allclose(topo.distance, d[k, topo.i - 1, topo.j - 1], rtol=1e-8)
    summary = json.loads((out / "summary.json").read_text())
    for key in ("status", "fdm", "scenario", "seed", "sim_time_s", "wall_time_s", "assignment",
                "arrival_times_s", "phase_start_s", "min_separation_m", "min_separation_pair",
                "min_separation_t", "pair_min_separation_m", "collisions", "final_formation_rms_error_m",
                "final_speed_spread_mps", "final_attitude_spread_rad", "eso_rms_error"):
        assert key in summary, key
    assert set(summary["pair_min_separation_m"]) == {f"{i}-{j}" for i in range(1, 6) for j in range(i + 1, 6)}
    acmi = (out / "assembly.acmi").read_text().splitlines()
    assert acmi[0].lstrip("\ufeff") == "FileType=text/acmi/tacview" and acmi[1] == "FileVersion=2.2"
    ev = pd.read_csv(out / "events.csv", keep_default_na=False)
    for name in ("command_sent", "ack_received", "ids_assigned", "allocation", "phase", "link_made"):
        assert (ev.event == name).any(), name


def test_static_topology_brings_2_and_3_closer(paper_run, tmp_path):
    """The paper's ablation: with G1 only, 2 and 3 cannot see each other, so nothing repels them."""
    sc, mission, s, out = paper_run
    static = Mission(sc, MissionOptions(fdm="analytic", duration_s=120.0, seed=sc.seed, topology="static",
                                        plots=False)).run(tmp_path)
    assert static["pair_2_3"]["min_distance_m"] < s["pair_2_3"]["min_distance_m"]
    assert static["pair_2_3"]["max_weight"] == 0.0


def test_same_seed_gives_identical_files(tmp_path):
    sc = load_scenario("paper")
    runs = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        Mission(sc, MissionOptions(fdm="analytic", duration_s=40.0, seed=7, plots=False)).run(out)
        runs.append(out)
    assert (runs[0] / "trajectory.csv").read_bytes() == (runs[1] / "trajectory.csv").read_bytes()
    assert (runs[0] / "events.csv").read_bytes() == (runs[1] / "events.csv").read_bytes()
    a, b = (json.loads((r / "summary.json").read_text()) for r in runs)
    for d in (a, b):
        for key in ("wall_time_s", "realtime_factor", "out_dir"):
            d.pop(key)
    assert a == b


class _Departing:
    """An analytic fleet that receives a 2 MN·m pitching moment on aircraft 4 from t = 20 s:
    a real departure (stall or dive), which the FDM must report and the mission survive.

    The faults are injected in ``step``, so the fleet hides the analytic backend's
    ``fly_interval`` (the mission then flies control step by control step)."""

    fly_interval = None

    def __init__(self, *args, **kw):
        self._fdm = make_fdm(*args, **kw)

    def __getattr__(self, name):
        return getattr(self._fdm, name)

    def set_disturbance_moment(self, M):
        self._fdm.set_disturbance_moment(M)

    def step(self, controls, n_steps=1):
        if self._fdm.time_s >= 20.0:
            M = np.zeros((self._fdm.n, 3))
            M[3, 1] = 2.0e6
            self._fdm.set_disturbance_moment(M)
        self._fdm.step(controls, n_steps)


def test_a_diverging_run_ends_diverged_with_valid_files(tmp_path):
    sc = load_scenario("paper")
    s = Mission(sc, MissionOptions(fdm="analytic", duration_s=60.0, seed=1, plots=False),
                fdm_factory=_Departing).run(tmp_path)
    assert s["status"] == "diverged"
    assert s["diverged_aircraft"] == 4
    assert 20.0 <= s["diverged_t_s"] < 30.0
    df = pd.read_csv(tmp_path / "trajectory.csv")
    assert df.t.max() <= s["diverged_t_s"] and len(df) % sc.n == 0
    assert np.isfinite(df[["x", "y", "h", "V", "alpha", "theta"]].to_numpy()).all()
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "diverged"
    ev = pd.read_csv(tmp_path / "events.csv", keep_default_na=False)
    assert (ev.event == "fault").any()


class _CtrlC(_Departing):
    """A fleet whose user presses Ctrl-C at t = 10 s."""

    def step(self, controls, n_steps=1):
        if self._fdm.time_s >= 10.0:
            raise KeyboardInterrupt
        self._fdm.step(controls, n_steps)


def test_ctrl_c_keeps_what_was_recorded(tmp_path):
    sc = load_scenario("paper")
    s = Mission(sc, MissionOptions(fdm="analytic", duration_s=60.0, seed=1, plots=False),
                fdm_factory=_CtrlC).run(tmp_path)
    assert s["status"] == "interrupted" and "10.0" in s["reason"]
    df = pd.read_csv(tmp_path / "trajectory.csv")
    assert 9.5 <= df.t.max() <= 10.0 and len(df) == sc.n * df.t.nunique()


@pytest.mark.parametrize("argv, text", [
    (["--scenario", "nope"], "nope"),
    (["--duration", "-5"], "--duration"),
    (["--seed", "-1"], "--seed"),
])
def test_cli_user_errors_exit_2_with_one_line(capsys, argv, text):
    assert main(["--fdm", "analytic", "--quiet", "--no-plots"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0] and "Traceback" not in err[0]


def test_cli_bad_scenario_value_names_file_and_key(tmp_path, capsys):
    from assembly.scenario import SCENARIO_DIR

    p = tmp_path / "bad.toml"
    p.write_text((SCENARIO_DIR / "paper.toml").read_text().replace("fdm_hz = 120", "fdm_hz = 100"))
    assert main(["--fdm", "analytic", "--scenario", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "control_hz" in err


class _Untrimmable(_Departing):
    """A fleet whose trim fails (as JSBSim's does outside the envelope)."""

    def reset(self, *args, **kw):
        from aircraft.fdm import TrimError

        raise TrimError("aircraft 3: no trim at V = 150 m/s, h = 3000 m (forced)", aircraft=3)


def test_a_trim_failure_ends_failed_and_names_the_aircraft(tmp_path):
    sc = load_scenario("paper")
    s = Mission(sc, MissionOptions(fdm="analytic", duration_s=10.0, seed=1, plots=False),
                fdm_factory=_Untrimmable).run(tmp_path)
    assert s["status"] == "failed" and "aircraft 3" in s["reason"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    ev = pd.read_csv(tmp_path / "events.csv", keep_default_na=False)
    assert list(ev.event) == ["fault"] and list(ev.aircraft) == [3]
