"""``python -m assembly.scenario generate|check``: generated scenarios for any N load, keep the
start spacing and envelope they promise, are reproducible per seed; check exits 0 or 2."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from assembly.scenario import load_scenario, scenario_from_document
from assembly.scenario.generate import LAYOUTS, MIN_START_SPACING_M, generate

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("n", [2, 3, 5, 10, 20, 50, 100])
def test_generated_scenarios_load_and_keep_their_promises(n, layout, tmp_path):
    text = generate(n, layout, "v", seed=3)
    sc = scenario_from_document(tomllib.loads(text), tmp_path / "g.toml")
    assert sc.n == n
    p = sc.aircraft.position_m
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(n) * 1e18
    assert d.min() >= MIN_START_SPACING_M
    assert np.all((sc.aircraft.speed_mps >= sc.speeds.V_min_mps)
                  & (sc.aircraft.speed_mps <= sc.speeds.V_max_mps))
    assert np.all(np.abs(p[:, 2] - 3000.0) <= 150.0 + 1e-9)
    tight = sc.formation.tight_offsets_m
    dt = np.linalg.norm(tight[:, None] - tight[None], axis=-1) + np.eye(n) * 1e18
    assert sc.apf.z_min_m < sc.apf.z_max_m < dt.min()
    assert generate(n, layout, "v", seed=3) == text  # reproducible
    assert generate(n, layout, "v", seed=4) != text


@pytest.mark.parametrize("shape", ["echelon", "line_abreast", "diamond", "grid"])
def test_every_formation_shape_generates_a_valid_scenario(shape, tmp_path):
    scenario_from_document(tomllib.loads(generate(12, "ring", shape, seed=1)), tmp_path / "g.toml")


def test_the_cli_writes_a_file_that_check_accepts_and_rejects_a_broken_one(tmp_path):
    out = tmp_path / "ring20.toml"
    run = [sys.executable, "-m", "assembly.scenario"]
    p = subprocess.run(run + ["generate", "--n", "20", "--layout", "ring", "--seed", "2", "--out", str(out)],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0, p.stderr
    assert load_scenario(out).n == 20
    p = subprocess.run(run + ["check", str(out)], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0 and "valid: 20 aircraft" in p.stdout
    out.write_text(out.read_text().replace("V_min_mps = 130.0", "V_min_mps = 180.0"))
    p = subprocess.run(run + ["check", str(out)], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 2 and "V_max_mps" in p.stderr and "Traceback" not in p.stderr
