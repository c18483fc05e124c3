"""What a new user reads: the progress bar's columns, the help texts, colours, report headers, the
summary screen and ``scenario check``.

Each test names the confusion it removes: the real-time factor had no label, ``--g1``'s help named
an old default, colours repeated beyond ten aircraft, a shipped campaign's description gave a run
count that ``--runs`` overrides, the summary screen showed none of the conditions and listed a
lost aircraft's arrival as any other, and ``scenario check`` said "valid" without naming a fault.
"""
from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from assembly.figures import _color
from assembly.run import ProgressBar
from assembly.scenario.generate import LARGE_FLEET_G1, PAPER_G1_MAX_N, generate

REPO = Path(__file__).resolve().parents[1]


def test_the_progress_bar_labels_the_real_time_factor():
    out = io.StringIO()
    bar = ProgressBar(100.0, stream=out)
    bar(100.0, "tight")
    line = out.getvalue()
    assert re.search(r"\d+x real time\s+tight", line), line


def test_g1_help_names_the_default_the_generator_uses():
    text = subprocess.run([sys.executable, "-m", "assembly.scenario", "generate", "--help"], cwd=REPO,
                          capture_output=True, text=True, check=True).stdout
    assert LARGE_FLEET_G1 in " ".join(text.split())
    for n, expected in ((PAPER_G1_MAX_N, "paper"), (PAPER_G1_MAX_N + 1, LARGE_FLEET_G1)):
        line = next(x for x in generate(n).splitlines() if x.startswith("g1_edges"))
        assert line.split("#")[0].strip() == f'g1_edges = "{expected}"'


def test_no_colour_repeats_within_a_fleet():
    for n in (5, 10, 11, 30, 200):
        cols = [to_rgba(_color(i, n)) for i in range(n)]
        assert len(set(cols)) == n, n
    assert [_color(i, 5) for i in range(5)] == [_color(i) for i in range(5)]  # small fleets: unchanged
    rgb = np.array([to_rgba(_color(i, 30))[:3] for i in range(30)])
    assert np.min(np.linalg.norm(np.diff(rgb, axis=0), axis=1)) > 0.01  # neighbours distinguishable


def test_shipped_campaign_descriptions_give_no_run_count():
    for spec in sorted((REPO / "data" / "campaigns").glob("*.toml")):
        desc = tomllib.loads(spec.read_text())["campaign"].get("description", "")
        assert not re.search(r"\b\d+\s+(\w+\s+)?runs?\b", desc), (spec.name, desc)


def _summary(**extra):
    base = {"status": "completed", "reason": "", "fdm": "analytic", "scenario": "paper", "seed": 1,
            "sim_time_s": 450.0, "wall_time_s": 2.0, "realtime_factor": 225.0,
            "arrival_times_s": {"1": 136.4, "2": 119.6, "3": 123.8, "4": 135.1, "5": 135.1},
            "phase_start_s": {"tight": 164.0}, "out_dir": "runs/x"}
    return base | extra


def test_the_summary_screen_names_the_conditions_only_when_present():
    from assembly.run import summary_screen

    plain = summary_screen(_summary(wind={"steady_wind_mps": [0, 0, 0], "severity": "none", "gusts": 0}))
    assert "network" not in plain and "faults" not in plain and "U4 135.1," in plain
    s = summary_screen(_summary(
        wind={"steady_wind_mps": [0.0, 10.0, 0.0], "severity": "moderate", "source": "project", "gusts": 1},
        network={"sent": 1000, "lost": 200, "link_timeouts": 3, "aoi_mean_s": 0.3, "aoi_max_s": 1.2},
        faults=[{"aircraft": 4, "kind": "lost", "t_s": 150.0, "detected_t_s": 151.6,
                 "detection_latency_s": 1.6}],
        survivors=[1, 2, 3, 5], time_to_reform_s=173.5))
    lines = {ln.split()[0]: ln for ln in s.splitlines()}
    assert "moderate turbulence" in lines["wind"] and "0, 10, 0 m/s" in lines["wind"]
    assert "200 of 1000 messages lost (20.0 %)" in lines["network"] and "3 link time-outs" in lines["network"]
    assert "U4 lost at 150.0 s" in lines["faults"] and "1.6 s later" in lines["faults"]
    assert "U1 U2 U3 U5: re-formed 173.5 s" in lines["survivors"]
    assert "U4 135.1 (lost at 150.0 s)" in lines["arrivals"]  # the lost aircraft is marked


def test_scenario_check_lists_what_the_scenario_switches_on(tmp_path):
    from assembly.scenario import load_scenario
    from assembly.scenario.conditions import conditions

    assert conditions(load_scenario("paper")) == []
    assert conditions(load_scenario("paper_turbulence")) == [
        "wind: steady 0, 10, 0 m/s (north, east, up); moderate turbulence (project, independent)"]
    sc = load_scenario("paper", {"faults[0].aircraft": 4, "faults[0].t_s": 150.0,
                                 "comms.loss_probability": 0.2, "comms.latency_s": 0.3,
                                 "navigation.speed_noise_mps": 0.5})
    lines = conditions(sc)
    assert lines[0].startswith("network: bernoulli loss 0.2, latency 0.3 s")
    assert lines[1].startswith("navigation noise:") and lines[2] == "fault: U4 lost at 150 s"
    text = (REPO / "data" / "scenarios" / "paper.toml").read_text()
    f = tmp_path / "lost.toml"
    f.write_text(text + "\n[[faults]]\naircraft = 2\nt_s = 80.0\nkind = \"radio\"\n")
    out = subprocess.run([sys.executable, "-m", "assembly.scenario", "check", str(f)], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout
    assert ": valid: 5 aircraft" in out and "  fault: U2 radio at 80 s" in out


def test_turbulence_on_the_paper_scenario_completes_and_says_what_it_changed(tmp_path, capsys):
    """``--turbulence moderate`` on paper.toml used to end "failed" in ACCOMPANYING (the paper's
    instantaneous 1 m/s settle test cannot hold in turbulence). It now brings the turbulence
    scenario's phase tests and duration, says so, and completes."""
    from assembly.run import TURBULENCE_MIN_DURATION_S, main

    code = main(["--fdm", "analytic", "--turbulence", "moderate", "--no-plots", "--out", str(tmp_path / "r"),
                 "--quiet"])
    err = capsys.readouterr().err
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert code == 0 and s["status"] == "completed", s["reason"]
    assert "speed_average_s = 20" in err and f"lasts {TURBULENCE_MIN_DURATION_S:g} s" in err
    assert s["sim_time_s"] == TURBULENCE_MIN_DURATION_S and s["wind"]["severity"] == "moderate"


@pytest.mark.slow
def test_turbulence_on_the_paper_scenario_completes_on_jsbsim(tmp_path):
    from assembly.run import main

    code = main(["--fdm", "jsbsim", "--turbulence", "moderate", "--no-plots", "--quiet",
                 "--out", str(tmp_path / "r")])
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert code == 0 and s["status"] == "completed", s["reason"]
