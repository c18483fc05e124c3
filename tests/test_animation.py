"""The assembly as a moving picture (assembly.animation, python -m assembly.replay, --animate).

* A 30 s paper run (analytic) rendered at 1 s per frame: a valid GIF with the frames of the
  frame-step rule (every 10th record step and the last), of the stated size and frame
  duration; the first frame's clock reads 0 s, each frame's clock its own time; consecutive
  frames differ inside the plan view (the aircraft move).
* The links drawn follow the run's own ``link_made`` / ``link_lost`` events (the same
  threshold), and the G1 pairs drawn are the scenario's G1 edges.
* A run that loses U4 at 15 s: no lost marker before the loss, one X at U4's last recorded
  position from then on; the marker's pixels are dark, and the same frame drawn without the
  loss event is not dark there.
* ``python -m assembly.replay``: a missing folder, a missing or garbled trajectory.csv, a bad
  ``--fps``, ``--frame-step`` or ``--out`` exit 2 with one line naming the file or flag and what
  was expected, without a traceback; a good folder gets RUN_DIR/assembly.gif.
* ``python -m assembly.run --animate`` writes assembly.gif beside the run's files; without the
  flag neither assembly.animation nor matplotlib is imported.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from assembly import replay
from assembly.animation import (
    AnimationError,
    animate_run,
    frame_indices,
    link_threshold,
    read_run,
)
from assembly.results import run_mission

REPO = Path(__file__).resolve().parents[1]
DURATION_S = 30.0  # a short paper run: the U1-U2 G2 link is made at 8.8 s and lost at 18 s
LOSS_T_S = 15.0


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("anim_paper")
    run_mission("paper", fdm="analytic", duration_s=DURATION_S, out_dir=out)
    return out


@pytest.fixture(scope="module")
def loss_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("anim_loss")
    run_mission("paper", fdm="analytic", duration_s=DURATION_S, out_dir=out,
                overrides={"faults[0].aircraft": 4, "faults[0].t_s": LOSS_T_S, "faults[0].kind": "lost",
                           "scenario.duration_s": DURATION_S})
    return out


@pytest.fixture(scope="module")
def short_gif(short_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("anim_gif") / "a.gif"
    return animate_run(short_run, out, frame_step_s=1.0, fps=20.0)


def frames_rgb(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")).astype(int) for f in ImageSequence.Iterator(im)]


def record_times(run: Path) -> np.ndarray:
    with open(run / "trajectory.csv", newline="") as fh:
        return np.unique([float(r["t"]) for r in csv.DictReader(fh)])


# ---------------------------------------------------------------------------- frames
def test_the_gif_has_the_frames_of_the_frame_step_rule(short_run, short_gif):
    t = record_times(short_run)
    T = t.size
    assert T == 300  # 30 s at 10 Hz
    step = 10  # 1 s at 0.1 s
    expected = list(range(0, T, step)) + ([T - 1] if (T - 1) % step else [])
    assert len(expected) == 31 and frame_indices(T, step) == expected
    assert short_gif.frame_indices == tuple(expected) and short_gif.frame_step_s == pytest.approx(1.0)
    assert short_gif.frame_times_s == pytest.approx([*range(30), 29.9])
    with Image.open(short_gif.path) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(expected) == short_gif.n_frames
        assert im.size == short_gif.image_size_px == (640, 360)
        assert im.info["duration"] == 50  # 20 fps
    assert short_gif.path.stat().st_size < 1_000_000


def test_the_first_frame_reads_0_s_and_the_aircraft_move(short_gif):
    assert short_gif.frame_times_s[0] == 0.0 and short_gif.clock_texts[0] == "t = 0.0 s"
    assert short_gif.clock_texts == tuple(f"t = {t:.1f} s" for t in short_gif.frame_times_s)
    assert short_gif.fleet_phases[0] == "STANDBY" and short_gif.fleet_phases[-1] == "POINT_ASSEMBLY"
    frames = frames_rgb(short_gif.path)
    w, h = short_gif.image_size_px
    plan = (slice(int(0.13 * h), int(0.89 * h)), slice(int(0.075 * w), int(0.515 * w)))  # the plan axes
    for a, b in zip(frames, frames[1:]):
        assert (a[plan] != b[plan]).any(axis=-1).sum() > 50


def test_the_links_follow_the_link_events_and_g1(short_run, short_gif, paper):
    rec = read_run(short_run)
    assert short_gif.link_weight == paper.outputs.link_event_weight == 0.5
    assert short_gif.link_weight_source == "scenario paper"
    changes = sorted((t, ev, detail.split()[0]) for t, _, ev, detail in rec.events
                     if ev in ("link_made", "link_lost"))
    assert ("link_made" in {c[1] for c in changes}) and ("link_lost" in {c[1] for c in changes})

    def expected(t):
        on = set()
        for te, ev, pair in changes:
            if te <= t + 1e-9:
                i, j = sorted(int(p[1:]) for p in pair.split("-"))
                (on.add if ev == "link_made" else on.discard)(f"{i}-{j}")
        return on

    drawn = [set(x) for x in short_gif.links]
    assert drawn == [expected(t) for t in short_gif.frame_times_s]
    assert any(drawn) and not all(drawn)
    g1 = {f"{min(a, b)}-{max(a, b)}" for a, b in paper.g1_edges}
    assert all(set(x) == g1 for x in short_gif.g1_links)


def test_link_threshold_sources(tmp_path):
    assert link_threshold({"scenario": "paper"}) == (0.5, "scenario paper")
    assert link_threshold({"scenario": "paper", "link_event_weight": 0.3}) == (0.3, "summary.json")
    assert link_threshold({"scenario": "no_such_scenario"}) == (0.5, "default")
    assert link_threshold({}, 0.7) == (0.7, "argument")
    with pytest.raises(AnimationError, match="link_weight"):
        link_threshold({}, 1.5)


# ---------------------------------------------------------------------------- losses
def test_the_lost_aircraft_is_marked_where_it_was_lost(loss_run, tmp_path):
    rec = read_run(loss_run)
    lost = [e for e in rec.events if e[2] == "aircraft_lost"]
    assert [(e[0], e[1]) for e in lost] == [(LOSS_T_S, 4)]
    with open(loss_run / "trajectory.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["aircraft"] == "4"]
    finite = [r for r in rows if float(r["t"]) <= LOSS_T_S + 1e-9 and math.isfinite(float(r["x"]))]
    assert any(not math.isfinite(float(r["x"])) for r in rows)  # removed: NaN rows from the loss on
    east, north = float(finite[-1]["y"]), float(finite[-1]["x"])

    res = animate_run(loss_run, tmp_path / "loss.gif", frame_step_s=5.0)
    for t, marks in zip(res.frame_times_s, res.lost_markers):
        if t < LOSS_T_S:
            assert marks == ()
        else:
            ((a, e, n),) = marks
            assert a == 4 and e == pytest.approx(east) and n == pytest.approx(north)
    k = res.frame_times_s.index(20.0)
    ((_, col, row),) = res.lost_marker_pixels[k]
    w, h = res.image_size_px
    assert 0 < col < w and 0 < row < h

    def dark_near(frame):
        r, c = int(round(row)), int(round(col))
        patch = frame[r - 3:r + 4, c - 3:c + 4]
        return int((patch.max(axis=-1) < 80).sum())

    with_x = frames_rgb(res.path)[k]
    rec_no_event = dataclasses.replace(rec, events=[e for e in rec.events if e[2] != "aircraft_lost"])
    res0 = animate_run(rec_no_event, tmp_path / "no_x.gif", frame_step_s=5.0)
    assert res0.lost_markers[k] == ()
    without_x = frames_rgb(res0.path)[k]
    assert dark_near(with_x) >= 8 and dark_near(without_x) == 0


# ---------------------------------------------------------------------------- command lines
def _replay(capsys, *argv):
    code = replay.main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, err


def _copy_run(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for name in ("trajectory.csv", "topology.csv", "events.csv", "summary.json"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


def _garble_x(path: Path) -> None:
    lines = path.read_text().splitlines()
    cols = lines[4].split(",")
    cols[3] = "north"
    lines[4] = ",".join(cols)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("case", ["no-folder", "no-trajectory", "garbled-trajectory", "binary-trajectory",
                                  "fps-zero", "fps-text", "frame-step-negative", "frame-step-too-short",
                                  "out-png", "out-no-folder"])
def test_replay_bad_inputs_exit_2_with_one_line(case, short_run, tmp_path, capsys):
    run = _copy_run(short_run, tmp_path / "run")
    argv, names = [run, "--animate"], []
    if case == "no-folder":
        argv[0] = tmp_path / "missing"
        names = [str(tmp_path / "missing"), "no such folder", "expected a run folder"]
    elif case == "no-trajectory":
        (run / "trajectory.csv").unlink()
        names = [str(run / "trajectory.csv"), "not found", "expected"]
    elif case == "garbled-trajectory":
        _garble_x(run / "trajectory.csv")
        names = [str(run / "trajectory.csv"), "column x = 'north'", "expected a number"]
    elif case == "binary-trajectory":
        (run / "trajectory.csv").write_bytes(bytes(range(256)) * 20)
        names = [str(run / "trajectory.csv"), "expected"]
    elif case == "fps-zero":
        argv += ["--fps", "0"]
        names = ["--fps 0", "expected frames per second"]
    elif case == "fps-text":
        argv += ["--fps", "fast"]
        names = ["--fps fast", "expected frames per second"]
    elif case == "frame-step-negative":
        argv += ["--frame-step=-2"]
        names = ["--frame-step -2", "expected a simulated time > 0 s"]
    elif case == "frame-step-too-short":
        argv += ["--frame-step", "0.01"]
        names = ["--frame-step 0.01", "expected at least 0.1 s"]
    elif case == "out-png":
        argv += ["--out", tmp_path / "a.png"]
        names = ["--out", "a.png", "expected a file name ending in .gif"]
    elif case == "out-no-folder":
        argv += ["--out", tmp_path / "nowhere" / "a.gif"]
        names = ["--out", "does not exist", "expected an existing folder"]
    code, err = _replay(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for name in names:
        assert name in lines[0], (name, lines[0])
    assert "Traceback" not in err
    assert not (run / "assembly.gif").exists()


def test_replay_without_animate_is_a_usage_error(short_run, capsys):
    code, err = _replay(capsys, short_run)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--animate" in err


def test_python_m_assembly_replay_writes_run_dir_assembly_gif(short_run, tmp_path):
    run = _copy_run(short_run, tmp_path / "run")
    proc = subprocess.run([sys.executable, "-m", "assembly.replay", str(run), "--animate",
                           "--frame-step", "10", "--fps", "5"], cwd=REPO, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    with Image.open(run / "assembly.gif") as im:
        assert im.n_frames == 4  # 0, 10, 20 s and the last record, 29.9 s
        assert im.info["duration"] == 200
    assert "4 frames" in proc.stdout
    bad = subprocess.run([sys.executable, "-m", "assembly.replay", str(tmp_path / "nope"), "--animate"],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr


def test_assembly_run_animate_writes_the_gif(tmp_path, capsys):
    from assembly.run import main

    out = tmp_path / "run"
    code = main(["--fdm", "analytic", "--duration", "5", "--out", str(out), "--no-plots", "--quiet",
                 "--animate"])
    summary = (out / "summary.json").read_text()
    assert code == (0 if '"status": "completed"' in summary else 1)
    with Image.open(out / "assembly.gif") as im:
        assert im.n_frames == len(record_times(out))  # 5 s / 225 is below one record step: every step


def test_assembly_run_without_animate_imports_no_matplotlib(tmp_path):
    code = ("import sys\nfrom assembly.run import main\n"
            f"main(['--fdm', 'analytic', '--duration', '2', '--out', {str(tmp_path / 'r')!r}, '--no-plots', "
            "'--quiet'])\nprint('assembly.animation' in sys.modules, 'matplotlib' in sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.stdout.split() == ["False", "False"], proc.stdout + proc.stderr
    assert not (tmp_path / "r" / "assembly.gif").exists()
