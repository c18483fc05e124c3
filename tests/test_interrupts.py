"""Ctrl-C and failures at any point of a run: status "interrupted" or "failed", every file
whole and parseable, figures whole or absent, nothing half-written left behind."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from assembly import acmi as acmi_mod
from assembly import figures as figures_mod
from assembly import guidance as guidance_mod
from assembly.figures import FIGURE_FILES
from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"


def check_outputs(out: Path, status: str) -> dict:
    """Every data file parses; every PNG is whole; no temporary file is left; returns the summary."""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == status, summary["reason"]
    traj = pd.read_csv(out / "trajectory.csv")
    assert len(traj) > 0 and traj.notna().any().all()
    pd.read_csv(out / "topology.csv")
    pd.read_csv(out / "events.csv", keep_default_na=False)
    lines = (out / "assembly.acmi").read_text().splitlines()
    assert lines[1] == "FileVersion=2.2"
    last_frame = [ln for ln in lines if ln.startswith("#")][-1]
    assert float(last_frame[1:]) == pytest.approx(traj.t.max(), abs=1e-6)  # the file runs to the last step
    assert lines[-1].startswith("1")  # and ends on that frame's aircraft lines (object ids 0x101...)
    for png in out.glob("*.png"):
        data = png.read_bytes()
        assert data.startswith(PNG) and data[-8:-4] == b"IEND", png.name
    assert not [p for p in os.listdir(out) if p.endswith(".tmp") or p.startswith(".")]
    return summary


def test_ctrl_c_during_the_run_stops_it_cleanly(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--out", str(out),
                             "--no-plots"], cwd=REPO, stderr=subprocess.PIPE, stdout=subprocess.PIPE)
    seen = b""
    deadline = time.monotonic() + 120
    while b"point_assembly" not in seen and time.monotonic() < deadline:  # the loop is flying
        seen += os.read(proc.stderr.fileno(), 256)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert b"Traceback" not in seen + stderr
    summary = check_outputs(out, "interrupted")
    assert "interrupted by the user at t =" in summary["reason"]
    assert 0 < summary["sim_time_s"] < 450.0
    assert b"interrupted" in stdout


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


def _run(sc, out, duration=20.0, plots=True):
    opts = MissionOptions(fdm="analytic", duration_s=duration, seed=sc.seed, plots=plots)
    return Mission(sc, opts).run(out)


def test_ctrl_c_while_figures_are_drawn_leaves_whole_figures_and_says_interrupted(sc, tmp_path, monkeypatch):
    original = figures_mod.save_figure
    calls = []

    def save_then_interrupt(fig, path):
        p = original(fig, path)
        calls.append(path)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives after the second figure
        return p

    monkeypatch.setattr(figures_mod, "save_figure", save_then_interrupt)
    summary = _run(sc, tmp_path)
    assert summary["status"] == "interrupted"
    assert "while the outputs were written" in summary["reason"] and "ended failed" in summary["reason"]
    check_outputs(tmp_path, "interrupted")
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == sorted(FIGURE_FILES[:2])  # those drawn before Ctrl-C, whole; none half-written


def test_ctrl_c_while_the_acmi_is_written_keeps_it_whole(sc, tmp_path, monkeypatch):
    original = acmi_mod.acmi_text

    def text_then_interrupt(*args, **kwargs):
        text = original(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        return text

    monkeypatch.setattr(acmi_mod, "acmi_text", text_then_interrupt)
    summary = _run(sc, tmp_path)
    assert summary["status"] == "interrupted"
    check_outputs(tmp_path, "interrupted")
    assert not list(tmp_path.glob("*.png"))  # no figure is started after Ctrl-C
    assert (tmp_path / "assembly.acmi").read_text().count("\n#") > 100  # every frame


def test_an_unexpected_error_inside_the_run_keeps_the_record_and_says_why(sc, tmp_path, monkeypatch):
    original = guidance_mod.FleetGuidance.step

    def step(self, t, *args, **kwargs):
        if t > 5.0:
            raise ZeroDivisionError("a bug in the guidance")
        return original(self, t, *args, **kwargs)

    monkeypatch.setattr(guidance_mod.FleetGuidance, "step", step)
    summary = _run(sc, tmp_path, plots=False)
    assert summary["status"] == "failed"
    assert "ZeroDivisionError: a bug in the guidance" in summary["reason"]
    assert "Traceback" in summary["traceback"]
    check_outputs(tmp_path, "failed")
    traj = pd.read_csv(tmp_path / "trajectory.csv")
    assert traj.t.max() == pytest.approx(5.0)  # everything up to the failure
    ev = pd.read_csv(tmp_path / "events.csv", keep_default_na=False)
    assert (ev.event == "fault").any()


def test_the_eso_error_of_a_step_interrupted_between_its_samples():
    """Regression: a Ctrl-C between the appends of one ESO sample (time, attitude, estimate)
    made the ESO error's reshape fail while the interrupted run's summary was written. The
    error is formed over the samples all three columns hold."""
    sc = load_scenario("paper")
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=sc.outputs.eso_transient_s + 3.0, seed=1,
                                   plots=False))
    m.run(None)
    whole = m._eso_rms_error()
    m._eso_t.append(99.0)  # the time of a sample whose attitude and estimate never came
    assert whole is not None and m._eso_rms_error() == whole
