"""Generated fleets of 10, 20 and 50 aircraft (``paper_like`` and ``ring`` layouts, seeds 0-2) complete
their formation on the analytic backend within the duration the generator writes, with no pair
ever closer than z_min, under the scenario's own avoidance method (``scripts/fleet_matrix.py``
flies each case; slow: minutes per case at N = 50)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "scripts" / "fleet_matrix.py"


def _matrix():
    spec = importlib.util.spec_from_file_location("fleet_matrix", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("layout", ["paper_like", "ring"])
@pytest.mark.parametrize("n", [10, 20, 50])
def test_generated_fleet_completes_without_a_pair_below_z_min(n, layout, seed):
    row = _matrix().run_case(n, layout, seed, "analytic")
    assert row["status"] == "completed", row["reason"]
    assert row["complete_s"] is not None and row["complete_s"] <= row["duration_s"]
    assert row["collisions"] == 0
    assert row["min_separation_m"] > row["z_min_m"]
