"""Mixed fleets in scenarios (docs/aircraft.md "Mixed fleets"): ``[aircraft] model`` per aircraft.

* the key takes one type or one per aircraft; a wrong length, an unknown type, speeds outside the
  types' common envelope and types without one are one-line errors (exit 2 from the command line);
* each aircraft plans its Dubins turns at its own type's radius: a table with a radius per start
  is the per-radius tables, row for row;
* ``data/scenarios/mixed.toml`` (two A4s, two F-4Ns, a T-38) completes with no pair within the
  collision radius, its ACMI file naming each aircraft's type (analytic here, JSBSim in the slow suite).
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from aircraft.params import Envelope
from assembly import run_mission
from assembly.dubins_table import dubins_table
from assembly.scenario import ScenarioError, load_scenario

MIX = ["a4", "f4n", "a4", "f4n", "t38"]


def test_the_model_key_takes_one_type_or_one_per_aircraft():
    sc = load_scenario("paper", overrides={"aircraft.model": MIX})
    assert sc.aircraft.models == tuple(MIX) and sc.aircraft.types == ("a4", "f4n", "t38")
    one = load_scenario("paper", overrides={"aircraft.model": ["t38"] * 5})
    assert one.aircraft.model == "t38" and one.aircraft.types == ("t38",)


@pytest.mark.parametrize("value, expected", [
    (["a4", "t38"], r"\[aircraft\] model = \[.*\]: expected one type for the fleet or 5 entries"),
    (["a4", "t38", "a4", "x99", "a4"], r"\[aircraft\] model\[3\] = \"x99\": expected one of 'a4'"),
    ("f22", r"\[aircraft\] model = \"f22\": expected one of"),
])
def test_bad_model_values_are_one_line_errors(value, expected):
    with pytest.raises(ScenarioError, match=expected) as exc:
        load_scenario("paper", overrides={"aircraft.model": value})
    assert "\n" not in str(exc.value)


def test_speeds_outside_the_common_envelope_name_every_type():
    with pytest.raises(ScenarioError, match=r"\[speeds\] V_min_mps = 100: expected a speed inside the "
                                            r"common envelope \[110, 190\] m/s of the fleet's types "
                                            r"\(a4 \[110, 190\] m/s, .*; f80c \[80, 200\] m/s"):
        load_scenario("paper", overrides={"aircraft.model": ["a4", "f80c", "a4", "a4", "a4"],
                                          "speeds.V_min_mps": 100.0})


def test_types_without_a_common_envelope_are_refused_with_one_line(monkeypatch):
    import assembly.scenario as scen
    from aircraft import load_aircraft

    real = load_aircraft

    class Slow:  # a type whose data cover only 60-100 m/s: nothing in common with the A4's 110-190
        envelope = Envelope((60.0, 100.0), (2000.0, 4000.0))

    monkeypatch.setattr(scen, "load_aircraft", lambda m: Slow if m == "t38" else real(m))
    with pytest.raises(ScenarioError, match=r"\[aircraft\] model = .*: expected types with a common envelope "
                                            r"of speeds and altitudes \(the data cover a4 \[110, 190\] m/s, "
                                            r"\[2000, 4000\] m; t38 \[60, 100\] m/s") as exc:
        load_scenario("paper", overrides={"aircraft.model": ["a4", "t38", "a4", "a4", "a4"]})
    assert "\n" not in str(exc.value)


def test_a_bad_model_exits_2_from_the_command_line():
    proc = subprocess.run([sys.executable, "-m", "assembly.scenario", "check", "data/scenarios/mixed.toml"],
                          capture_output=True, text=True, cwd=_repo())
    assert proc.returncode == 0 and "aircraft: 2 a4, 2 f4n, 1 t38" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--scenario", "mixed",
                           "--set", 'aircraft.model=["a4", "t38"]', "--no-plots", "--quiet"],
                          capture_output=True, text=True, cwd=_repo())
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "5 entries, one per aircraft" in proc.stderr


def test_a_radius_per_start_is_the_tables_of_each_radius_row_for_row():
    rng = np.random.default_rng(11)
    starts = np.column_stack([rng.uniform(-9000, 9000, (6, 2)), np.full(6, 3000.0)])
    goals = np.column_stack([rng.uniform(-2000, 2000, (6, 2)), rng.uniform(2900, 3100, 6)])
    yaw = rng.uniform(-np.pi, np.pi, 6)
    radius = np.array([3973.0, 5104.0, 3973.0, 3460.0, 5104.0, 3973.0])
    mixed = dubins_table(starts, yaw, goals, 0.2, radius, np.radians(5.0))
    for i in range(6):
        alone = dubins_table(starts[i:i + 1], yaw[i:i + 1], goals, 0.2, float(radius[i]), np.radians(5.0))
        assert np.array_equal(mixed.length_m[i], alone.length_m[0])
        assert np.array_equal(mixed.word[i], alone.word[0])
        assert mixed.path(i, 3).radius_m == radius[i]


def _repo():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]


def _check_mixed(run, models):
    s = run.summary
    assert run.status == "completed", s.get("reason")
    assert s["safety"]["collision"]["events"] == 0
    assert s["safety"]["min_distance_m"] > s["safety"]["collision_radius_m"]
    acmi = (run.out_dir / "assembly.acmi").read_text()
    names = {"a4": "A-4", "f4n": "F-4", "t38": "T-38"}
    for i, m in enumerate(models):
        assert f",Name={names[m]},Type=Air+FixedWing,Pilot=U{i + 1}," in acmi


def test_the_mixed_scenario_completes_without_a_collision(tmp_path):
    _check_mixed(run_mission("mixed", fdm="analytic", out_dir=tmp_path), MIX)


@pytest.mark.slow
def test_the_mixed_scenario_completes_without_a_collision_on_jsbsim(tmp_path):
    _check_mixed(run_mission("mixed", fdm="jsbsim", out_dir=tmp_path), MIX)
