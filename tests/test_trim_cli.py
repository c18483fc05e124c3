"""``python -m aircraft.trim``: JSON shape and content, sweep outputs, exit-2 errors."""
import json
import subprocess
import sys

import numpy as np
import pytest

from aircraft.linearize import MODE_NAMES
from aircraft.trim import UsageError, analyse, main, parse_speeds

TRIM_KEYS = {"speed_mps", "altitude_m", "alpha_rad", "throttle", "elevator_rad", "aileron_rad",
             "rudder_rad"}


def _run(*args):
    return subprocess.run([sys.executable, "-m", "aircraft.trim", *args], capture_output=True,
                          text=True, timeout=120)


def _check_shape(doc, speed):
    assert TRIM_KEYS <= set(doc["trim"])
    assert doc["trim"]["speed_mps"] == speed and doc["trim"]["altitude_m"] == 3000.0
    assert set(doc["modes"]) == set(MODE_NAMES)
    for m in doc["modes"].values():
        re, im = m["eigenvalue"]
        assert im >= 0.0
        assert m["wn_rad_s"] == pytest.approx(np.hypot(re, im), rel=1e-12)
        assert m["zeta"] == pytest.approx(-re / np.hypot(re, im), rel=1e-12)
    for name in ("short_period", "phugoid", "dutch_roll"):
        assert doc["modes"][name]["eigenvalue"][1] > 0.0
    for name in ("roll", "spiral"):
        assert doc["modes"][name]["eigenvalue"][1] == 0.0


def test_parse_speeds_grid_includes_end_and_rejects_bad_syntax():
    assert parse_speeds("150") == [150.0]
    assert parse_speeds("130:170:10") == [130.0, 140.0, 150.0, 160.0, 170.0]
    assert parse_speeds("130:135:2") == [130.0, 132.0, 134.0]
    for bad in ("130:170", "170:130:10", "130:170:0", "a:b:c", "", "0", "-5", "1:2:3:4"):
        with pytest.raises(UsageError, match="--speed"):
            parse_speeds(bad)


def test_cli_json_analytic_prints_only_json_matching_analyse():
    r = _run("--fdm", "analytic", "--speed", "150", "--altitude", "3000", "--scale", "1.5", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)  # the whole stdout is one JSON document
    _check_shape(doc, 150.0)
    ref = analyse("analytic", [150.0], 3000.0, 1.5)[0]
    assert doc["trim"] == pytest.approx(ref["trim"])
    assert doc["modes"]["short_period"]["wn_rad_s"] == pytest.approx(ref["modes"]["short_period"]["wn_rad_s"])
    # the analytic trim at x1.5 (docs/jsbsim.md: throttle 0.517, alpha 1.33 deg on the JSBSim A4)
    assert doc["trim"]["throttle"] == pytest.approx(0.517, abs=0.005)
    assert np.degrees(doc["trim"]["alpha_rad"]) == pytest.approx(1.33, abs=0.05)


def test_cli_json_jsbsim_has_fglinearization_cross_check(tmp_path):
    r = _run("--fdm", "jsbsim", "--speed", "150", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    _check_shape(doc, 150.0)
    fg = doc["fg_linearization"]
    assert set(fg["modes"]) == set(MODE_NAMES)
    assert max(fg["wn_rel_diff"].values()) < 0.05
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["poles_jsbsim_150mps.png", "trim_jsbsim_150mps.json"]
    assert json.loads((tmp_path / "trim_jsbsim_150mps.json").read_text()) == doc


def test_sweep_writes_json_list_and_plot_reproducibly(tmp_path, capsys):
    out1, out2 = tmp_path / "a", tmp_path / "b"
    for out in (out1, out2):
        assert main(["--fdm", "analytic", "--speed", "130:170:20", "--bank", "30",
                     "--out", str(out), "--json"]) == 0
    docs = json.loads(capsys.readouterr().out.split("\n]\n")[0] + "\n]")
    assert [d["trim"]["speed_mps"] for d in docs] == [130.0, 150.0, 170.0]
    for d in docs:
        _check_shape(d, d["trim"]["speed_mps"])
        assert d["bank_rad"] == pytest.approx(np.radians(30.0))
        assert abs(d["trim"]["aileron_rad"]) > 0.0  # a turn trim, not level flight
    # the short period speeds up with airspeed
    wn = [d["modes"]["short_period"]["wn_rad_s"] for d in docs]
    assert wn[0] < wn[1] < wn[2]
    for name in ("trim_sweep_analytic.json", "modes_vs_speed_analytic.png"):
        assert (out1 / name).read_bytes() == (out2 / name).read_bytes()
        assert (out1 / name).stat().st_size > 1000
    assert not [p for p in out1.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("args, needle", [
    (["--fdm", "xplane"], "unknown backend"),
    (["--scale", "0"], "--scale"),
    (["--scale", "-1.5"], "--scale"),
    (["--speed", "130:170"], "start:stop:step"),
    (["--speed", "170:130:10"], "start <= stop"),
    (["--speed", "40"], "V = 40"),
    (["--fdm", "jsbsim", "--speed", "40"], "V = 40 m/s"),
    (["--speed", "400"], "V = 400"),
    (["--bank", "89"], "--bank"),
    (["--no-such-option"], "unrecognized"),
])
def test_bad_input_one_line_on_stderr_exit_2(args, needle, capsys):
    assert main(args) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in cap.err


def test_bad_input_through_the_real_entry_point():
    r = _run("--fdm", "jsbsim", "--speed", "40", "--scale", "1.5")
    assert r.returncode == 2
    assert r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1
    assert "trim failed" in r.stderr and "V = 40 m/s" in r.stderr and "h = 3000 m" in r.stderr
