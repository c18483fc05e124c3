"""Scenario loading: the paper's file loads with Table 1/2 values; every kind of bad input
is a ScenarioError that names the file and the key."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from assembly.scenario import SCENARIO_DIR, ScenarioError, load_scenario

PAPER = SCENARIO_DIR / "paper.toml"


def test_paper_scenario_has_table_1_and_table_2():
    sc = load_scenario("paper")
    assert sc.n == 5
    np.testing.assert_array_equal(sc.aircraft.position_m[1], [-10000.0, 1000.0, 3000.0])
    np.testing.assert_allclose(np.degrees(sc.aircraft.yaw_rad), [100, 45, -45, 150, -150])
    np.testing.assert_array_equal(sc.aircraft.speed_mps, 150.0)
    np.testing.assert_array_equal(sc.formation.reference_point_m, [5000.0, 0.0, 3000.0])
    assert (sc.speeds.V_min_mps, sc.speeds.V_max_mps) == (130.0, 170.0)
    assert sc.gains.K_V == 0.2 and sc.gains.K_psi_phi == 3.0 and sc.gains.K_phi == 0.5
    assert sc.allocation.fixed == {2: 2, 3: 3}
    assert sc.rates.fdm_per_control * sc.rates.control_hz == sc.rates.fdm_hz
    assert math.isclose(sc.dubins.bank_limit_rad, math.radians(30.0))


def test_g1_default_ring_does_not_link_2_and_3():
    A1 = load_scenario("paper").g1_matrix()
    assert A1[1, 2] == 0 and A1[2, 1] == 0
    assert A1.sum() == 5 and np.all(A1.sum(axis=0) == 1) and np.all(A1.sum(axis=1) == 1)


def _variant(tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    text = PAPER.read_text()
    assert old in text, old
    p = tmp_path / "variant.toml"
    p.write_text(text.replace(old, new, count))
    return p


@pytest.mark.parametrize("old, new, key", [
    ("seed = 1", "seed = 1\nbogus = 3", "bogus"),
    ("speed_mps = [150.0, 150.0, 150.0, 150.0, 150.0]", "speed_mps = [150.0, 150.0, 150.0, 150.0]",
     "speed_mps"),
    ("speed_mps = [150.0, 150.0, 150.0, 150.0, 150.0]", "speed_mps = [150.0, 150.0, 150.0, 150.0, 190.0]",
     "speed_mps"),
    ("reference_point_m = [5000.0, 0.0, 3000.0]", "reference_point_m = [5000.0, nan, 3000.0]",
     "reference_point_m"),
    ("control_hz = 40", "control_hz = 50", "control_hz"),
    ("[-10000.0, -1000.0, 3000.0]", "[-10000.0, 1010.0, 3000.0]", "position_m"),
    ("g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3], [3, 1]]", "g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3]]",
     "g1_edges"),
    ("K_V = 0.2", "K_V = -0.2", "K_V"),
    ("method = \"paper\"", "method = \"greedy\"", "method"),
    ("[phases]", "[phasez]", "phasez"),
])
def test_bad_values_name_the_file_and_key(tmp_path, old, new, key):
    p = _variant(tmp_path, old, new)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(p) in msg and key in msg


def test_unknown_scenario_name_lists_the_available_ones():
    with pytest.raises(ScenarioError, match=re.escape("available by name: ") + ".*paper"):
        load_scenario("no-such-scenario")


def test_bad_toml_syntax_is_a_scenario_error(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[scenario\nname = 1\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
