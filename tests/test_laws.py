"""Bring your own guidance (``[guidance] law``, docs/laws.md): a user's law per aircraft.

* the example law (examples/leader_follower.py) flies the paper scenario to a completed formation
  on the analytic backend, and the commands it returns are the ones the inner loop gets and the
  trajectory records; it flies on JSBSim too;
* a law reads its neighbours' coordination entries at least the network latency old, and the
  other laws' payloads one guidance step older still;
* a law that raises, returns NaN, too few values or a bank beyond the limit ends the run
  "failed" with a one-line reason naming the aircraft and the time, every output written;
* bad law strings, modules, classes and parameters are one-line ScenarioErrors (exit 2);
* the default is "paper" (the golden references: tests/test_reference.py, unchanged).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from assembly.scenario import ScenarioError, load_scenario

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = "examples.leader_follower:LeaderFollower"
CASES = "tests/law_cases.py"
OUTPUTS = ("trajectory.csv", "topology.csv", "events.csv", "summary.json", "assembly.acmi")


def _mission(overrides: dict, duration_s: float, fdm: str = "analytic"):
    from assembly.mission import Mission, MissionOptions

    sc = load_scenario("paper", overrides)
    return Mission(sc, MissionOptions(fdm=fdm, duration_s=duration_s, seed=sc.seed, plots=False))


def _capture_intervals(mission) -> dict:
    """Wrap the FDM's whole-interval call: {t: the (N, 4) commands handed to the inner loop}."""
    got = {}
    fly = mission.fdm.fly_interval

    def spy(inner, injector, cmd, *args):
        got[round(mission.fdm.time_s, 6)] = np.array(cmd, dtype=float)
        return fly(inner, injector, cmd, *args)

    mission.fdm.fly_interval = spy
    return got


@pytest.fixture(scope="module")
def example_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("leader_follower")
    m = _mission({"guidance.law": f"{CASES}:RecordingLeaderFollower"}, 450.0)
    sent = _capture_intervals(m)
    return m, m.run(out), out, sent


def test_the_example_law_flies_the_paper_scenario_to_a_formation(example_run):
    m, s, out, _ = example_run
    assert s["status"] == "completed", s["reason"]
    assert s["guidance_law"] == {"law": f"{CASES}:RecordingLeaderFollower", "params": {}}
    assert s["avoidance"] == {"method": "law"}
    assert s["collisions"] == [] and s["min_separation_m"] > 150.0
    assert s["final_formation_rms_error_m"] < 20.0 and s["final_speed_spread_mps"] < 1.0
    assert all(v is not None for v in s["arrival_times_s"].values())
    assert all((out / f).is_file() for f in OUTPUTS)


def test_the_laws_commands_reach_the_inner_loop_and_the_record(example_run):
    import pandas as pd

    m, _, out, sent = example_run
    tr = pd.read_csv(out / "trajectory.csv")
    for t in (1.0, 60.0, 200.0, 400.0):  # STANDBY, en route (bank only: psi_cmd NaN), slot keeping
        returned = np.array([law.returned[t] for law in m.laws.laws])
        assert np.array_equal(sent[t], returned, equal_nan=True)  # handed to the inner loop as returned
        rec = tr[np.isclose(tr.t, t)].sort_values("aircraft")[["V_cmd", "phi_cmd", "theta_cmd", "psi_cmd"]]
        assert np.allclose(rec.to_numpy(), returned, rtol=1e-9, atol=0.0, equal_nan=True)
    assert np.isnan(sent[60.0][:, 3]).all() and np.isfinite(sent[400.0]).all()


def test_the_example_law_flies_on_jsbsim(tmp_path):
    m = _mission({"guidance.law": f"{CASES}:RecordingLeaderFollower"}, 5.0, fdm="jsbsim")
    s = m.run(tmp_path)
    assert "law_failure" not in s and s["reason"].startswith("the formation did not complete"), s["reason"]
    import pandas as pd

    tr = pd.read_csv(tmp_path / "trajectory.csv")
    rec = tr[np.isclose(tr.t, 4.0)].sort_values("aircraft")[["V_cmd", "phi_cmd", "theta_cmd", "psi_cmd"]]
    returned = np.array([law.returned[4.0] for law in m.laws.laws])
    assert np.allclose(rec.to_numpy(), returned, rtol=1e-9, atol=0.0, equal_nan=True)


@pytest.mark.parametrize("latency_s", [0.0, 0.5])
def test_a_law_reads_entries_at_least_the_latency_old(latency_s):
    m = _mission({"guidance.law": f"{CASES}:Level", "comms.latency_s": latency_s}, 12.0)
    s = m.run(None)
    assert "law_failure" not in s, s["reason"]
    dt = m.sc.rates.guidance_dt_s
    for law in m.laws.laws:
        ages = np.array([a for _, a in law.entry_ages])
        assert ages.size and ages.min() >= latency_s - 1e-9  # the coordination entries
        assert ages.min() <= latency_s + 1e-9  # ... and no older than it on a lossless link
        pay = np.array([a for _, a in law.payload_ages])  # payloads: sent in the next packet
        assert pay.size and pay.min() >= latency_s + dt - 1e-9
        senders = {k for _, k, _ in law.payloads}
        assert senders == set(range(m.n)) - {law.i}
        assert all(v == k + 1.0 for _, k, v in law.payloads)  # what each sent (its number)


@pytest.mark.parametrize("case, what", [
    ("Raises", "step raised ValueError: the law gave up"),
    ("ReturnsNaN", "V_cmd = nan m/s: expected a speed in [V_min, V_max] = [130, 170] m/s"),
    ("OverBanks", "phi_cmd = "),
    ("ThreeValues", "returned 3 values"),
])
def test_a_failing_law_ends_the_run_failed_with_every_output(tmp_path, case, what):
    from assembly import run_mission

    law = f"{CASES}:{case}"
    r = run_mission("paper", fdm="analytic", duration_s=20.0, out_dir=tmp_path,
                    overrides={"guidance.law": law, "guidance.params": {"fail_at_s": 3.0}})
    s = json.loads((tmp_path / "summary.json").read_text())
    assert r.status == s["status"] == "failed"
    assert s["reason"].startswith(f"guidance law {law}: U2 at t = 3.00 s: "), s["reason"]
    assert what in s["reason"], s["reason"]
    assert "\n" not in s["reason"]
    assert s["law_failure"]["aircraft"] == 2 and s["law_failure"]["t_s"] == pytest.approx(3.0)
    assert ("law_traceback" in s) == (case == "Raises")
    assert all((tmp_path / f).is_file() for f in OUTPUTS)
    assert r.trajectory.t.max() == pytest.approx(2.9)  # every step before the failure was recorded
    ev = r.events
    assert ((ev.event == "fault") & (ev.aircraft == 2)).sum() == 1


def test_a_failing_law_exits_1_from_the_command_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--duration", "6", "--no-plots",
         "--quiet", "--out", str(tmp_path), "--set", f"guidance.law={CASES}:Raises",
         "--set", "guidance.params.fail_at_s=3"],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert all((tmp_path / f).is_file() for f in OUTPUTS)


@pytest.mark.parametrize("law, expected", [
    ("paper2", "expected \"paper\", \"package.module:Class\" or \"path/to/file.py:Class\""),
    ("examples.leader_follower", "expected \"paper\", \"package.module:Class\""),
    ("no_such_module_for_laws:Law", "expected an importable module"),
    ("examples.leader_follower:Follower", "expected a class Follower in examples.leader_follower (it has: "
                                          "LeaderFollower)"),
    ("math:pi", "expected a class; math:pi is a float"),
    (f"{CASES}:NoStep", "expected a class with a method step(t_s, own, inbox); NoStep has none"),
    (f"{CASES}:StepTakesTime", "expected a method step(self, t_s, own, inbox)"),
    ("examples/no_such_file.py:Law", "expected an existing Python file"),
])
def test_bad_law_strings_are_one_line_scenario_errors(law, expected):
    with pytest.raises(ScenarioError) as e:
        load_scenario("paper", {"guidance.law": law})
    msg = str(e.value)
    assert "\n" not in msg and "[guidance] law = " in msg and law in msg and "paper.toml" in msg, msg
    assert expected in msg, msg


def test_a_module_that_does_not_import_is_a_scenario_error(tmp_path):
    bad = tmp_path / "broken_law.py"
    bad.write_text("import math\nraise RuntimeError('cannot start\\nsecond line')\n")
    with pytest.raises(ScenarioError, match=r"expected a module that imports; .*broken_law.py raised "
                                            r"RuntimeError: cannot start$"):
        load_scenario("paper", {"guidance.law": f"{bad}:Law"})
    syntax = tmp_path / "syntax_law.py"
    syntax.write_text("def step(:\n")
    with pytest.raises(ScenarioError, match="raised SyntaxError"):
        load_scenario("paper", {"guidance.law": f"{syntax}:Law"})


def test_bad_parameters_and_combinations_are_scenario_errors():
    with pytest.raises(ScenarioError, match=r'\[guidance\] params = \{ k = 1 \}: expected no parameters with '
                                            r'law = "paper"'):
        load_scenario("paper", {"guidance.params.k": 1})
    with pytest.raises(ScenarioError, match=r"\[guidance\] params = 3: expected a table"):
        load_scenario("paper", {"guidance.law": EXAMPLE, "guidance.params": 3})
    with pytest.raises(ScenarioError, match=r'\[guidance\] law = .*expected "paper" in a scenario with '
                                            r"\[\[faults\]\]"):
        load_scenario("paper", {"guidance.law": EXAMPLE, "faults[0].aircraft": 2, "faults[0].t_s": 50.0})
    sc = load_scenario("paper", {"guidance.law": f"{CASES}:PicksParams", "guidance.params.gain": 2.0})
    assert sc.guidance.params == {"gain": 2.0}  # set entry by entry without a [guidance.params] table
    from assembly.mission import Mission, MissionOptions

    with pytest.raises(ScenarioError, match=r"\[guidance\] params = \{ gain = 2 \}: expected parameters "
                                            r".*PicksParams accepts; PicksParams\(0, 5, context, params\) "
                                            r"raised TypeError: unknown parameters \['gain'\]"):
        Mission(sc, MissionOptions(fdm="analytic", duration_s=1.0, plots=False))


def test_a_bad_law_exits_2_with_one_line(tmp_path, capsys):
    from assembly.run import main

    out = tmp_path / "out"
    assert main(["--fdm", "analytic", "--out", str(out),
                 "--set", "guidance.law=no_such_module_for_laws:X"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "[guidance] law" in err and "Traceback" not in err
    assert main(["--fdm", "analytic", "--out", str(out), "--set", f"guidance.law={CASES}:PicksParams",
                 "--set", "guidance.params.gain=1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown parameters" in err


def test_the_law_string_forms_name_one_class(tmp_path, monkeypatch):
    from assembly.law_loader import load_law_class

    monkeypatch.chdir(tmp_path)  # a path relative to neither the current folder: the repository's
    by_path = load_law_class("examples/leader_follower.py:LeaderFollower")
    assert by_path is load_law_class(f"{REPO / 'examples' / 'leader_follower.py'}:LeaderFollower")
    assert by_path.__name__ == "LeaderFollower" and load_law_class(EXAMPLE).__name__ == "LeaderFollower"
    (tmp_path / "mine.py").write_text("class Mine:\n    def __init__(self, index, n, context, params):\n"
                                      "        pass\n\n    def step(self, t_s, own, inbox):\n"
                                      "        return (150.0, 0.0, 0.05, float('nan'))\n")
    mine = load_law_class("mine.py:Mine")  # relative to the current folder first
    assert mine.__name__ == "Mine" and load_law_class("paper") is None


def test_the_default_law_is_the_papers():
    from assembly.mission import Mission, MissionOptions

    sc = load_scenario("paper")
    assert sc.guidance.law == "paper" and sc.guidance.params == {}
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=1.0, plots=False))
    assert m.laws is None and m.guidance.tactical is None


def test_a_campaign_compares_the_laws_on_the_same_draws():
    from assembly.campaign.spec import load_campaign

    spec = load_campaign("laws")
    assert {v.name: v.overrides for v in spec.variants} == {
        "paper": {"guidance.law": "paper"}, "leader_follower": {"guidance.law": EXAMPLE}}
    assert spec.runs == 20 and spec.settings.backend == "analytic"


def test_the_commands_contract():
    from assembly.onboard.law import PITCH_LIMIT_RAD, command_problem

    ok, why = command_problem((150.0, 0.1, 0.05, math.nan), 130.0, 170.0, 0.6)
    assert why == "" and np.isnan(ok[3])
    for cmd, text in (((171.0, 0, 0, 0), "V_cmd = 171"), ((150.0, -0.7, 0, 0), "phi_cmd = -0.7"),
                      ((150.0, 0, PITCH_LIMIT_RAD + 0.01, 0), "theta_cmd"),
                      ((150.0, 0, 0, math.inf), "psi_cmd"),
                      ((150.0, 0, math.nan, 0), "theta_cmd = nan"), ("fast", "returned 'fast'"),
                      (None, "returned 1 values")):
        c, why = command_problem(cmd, 130.0, 170.0, 0.6)
        assert c is None and text in why, (cmd, why)
