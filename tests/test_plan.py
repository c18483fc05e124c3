"""``assembly.plan``: the Figure 4 outputs for the Table 1 start."""
import csv
import json

import numpy as np
import pytest

from assembly import plan as plan_mod
from assembly.scenario import load_scenario


def stand_in_scenario():
    """The paper scenario (Table 1): what the planner reads."""
    return load_scenario("paper")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    sc = stand_in_scenario()
    d1, d2 = tmp_path_factory.mktemp("p1"), tmp_path_factory.mktemp("p2")
    planned = plan_mod.plan(sc)
    plan_mod.write_outputs(planned, d1, sc)
    plan_mod.write_outputs(plan_mod.plan(sc), d2, sc)
    return d1, d2, sc


def test_files_json_and_csv_agree(outputs):
    d, _, sc = outputs
    doc = json.loads((d / "plan.json").read_text())
    for method in ("paper", "optimal"):
        assert (d / f"plan_{method}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        a = doc["allocations"][method]
        assert a["assignment"]["2"] == 2 and a["assignment"]["3"] == 3
        assert sorted(a["assignment"].values()) == [1, 2, 3, 4, 5] and a["feasible"]
        for row in a["aircraft"]:
            assert row["arrival_s"] == pytest.approx(row["length_m"] / 150.0, abs=1e-3)
            assert row["word"] in ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")
        fp = a["fixed_pairs"][0]
        assert fp["aircraft"] == [2, 3] and fp["paths_cross"]
        assert fp["closest_approach"]["distance_m"] < 1800.0
        with open(d / f"paths_{method}.csv") as fh:
            rows = list(csv.DictReader(fh))
        pts = np.array(doc["assembly_points_m"])
        for i in range(5):
            mine = [r for r in rows if int(r["aircraft"]) == i + 1]
            first, last = mine[0], mine[-1]
            assert np.allclose([float(first["x_m"]), float(first["y_m"])], sc.aircraft.position_m[i, :2],
                               atol=1e-3)
            k = a["assignment"][str(i + 1)] - 1
            assert np.allclose([float(last["x_m"]), float(last["y_m"]), float(last["h_m"])], pts[k],
                               atol=1e-3)
            assert float(last["s_m"]) == pytest.approx(a["aircraft"][i]["length_m"], abs=1e-3)


def test_outputs_are_reproducible(outputs):
    d1, d2, _ = outputs
    for f in sorted(p.name for p in d1.iterdir()):
        assert (d1 / f).read_bytes() == (d2 / f).read_bytes(), f
    assert not [p for p in d1.iterdir() if p.name.endswith(".tmp")]


def test_cli_user_error_exits_2_with_one_line(tmp_path, capsys):
    rc = plan_mod.main(["--scenario", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "missing.toml" in err
