"""Campaign specs, draws and statistics, without running a mission.

Verifies: the shipped specs say what they are documented to say; every malformed spec, unknown
dotted key or bad distribution parameter raises ONE line naming the key (and exits 2 through
the real process, without a traceback); run r's seeds and draws depend only on (seed, r), are
the same under every variant, do not depend on the other dispersions, follow their
distributions (Kolmogorov-Smirnov against the stated law), and are redrawn until the scenario
is valid; the resolved scenario files load to exactly the drawn values; the Clopper-Pearson
interval has its defining tail probabilities; the group statistics count what they define.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from assembly.campaign import draws
from assembly.campaign.plan import build_plan
from assembly.campaign.spec import CampaignError, load_campaign
from assembly.campaign.stats import clopper_pearson, group_statistics, paired
from assembly.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
PAPER = load_scenario("paper")

HEAD = """[campaign]
scenario = "paper"
runs = 4
seed = 11
duration_s = 40.0
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_dispersed_spec_is_the_documented_one():
    spec = load_campaign("dispersed")
    assert (spec.runs, spec.settings.backend, spec.duration_s) == (200, "analytic", PAPER.duration_s)
    d = {x.name: x.distribution for x in spec.dispersions}
    assert {k: (v.dist, v.half_width) for k, v in d.items() if k != "aero_k"} == {
        "x_m": ("uniform", 1000.0),
        "y_m": ("uniform", 1000.0),
        "h_m": ("uniform", 150.0),
        "heading_deg": ("uniform", 30.0),
        "speed_mps": ("uniform", 10.0),
    }
    assert (d["aero_k"].dist, d["aero_k"].lo, d["aero_k"].hi) == ("uniform", 1.0, 1.5)
    keys = {t.column: t.key for t in spec.targets}
    assert keys["x_m_3"] == "aircraft.position_m[2][0]" and keys["heading_deg_5"] == "aircraft.yaw_deg[4]"
    assert sorted(k for k in keys if k.startswith("aero_k_")) == sorted(
        f"aero_k_{a}" for a in ("drag", "side", "lift", "roll", "pitch", "yaw")
    )
    # base values are the paper scenario's (Table 1)
    base = {t.column: t.base for t in spec.targets}
    assert [base[f"x_m_{i + 1}"] for i in range(5)] == PAPER.aircraft.position_m[:, 0].tolist()
    assert base["aero_k_roll"] == 1.5


def test_shipped_ablation_spec_varies_only_the_topology():
    spec = load_campaign("ablation")
    assert [(v.name, dict(v.overrides)) for v in spec.variants] == [
        ("variable", {"topology.mode": "variable"}),
        ("static", {"topology.mode": "static"}),
    ]
    plan = build_plan(spec.with_runs(2))
    for a, b in zip(plan[0::2], plan[1::2]):
        assert a.draw == b.draw and a.seed == b.seed and a.values == b.values
        da, db = tomllib.loads(a.scenario_toml), tomllib.loads(b.scenario_toml)
        assert da["topology"].pop("mode") == "variable" and db["topology"].pop("mode") == "static"
        assert da == db


# (id, spec text, text the one-line message must contain)
BAD_SPECS = [
    ("unknown-section", HEAD + "[dispersions.x_m]\ndist = 'uniform'\nhalf_width = 1.0\n", "[dispersions]"),
    ("no-campaign", "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1.0\n", "runs"),
    ("runs-missing", HEAD.replace("runs = 4\n", ""), "runs"),
    ("runs-zero", HEAD.replace("runs = 4", "runs = 0"), "runs = 0"),
    ("runs-bool", HEAD.replace("runs = 4", "runs = true"), "runs = true"),
    ("runs-float", HEAD.replace("runs = 4", "runs = 4.5"), "runs = 4.5"),
    ("seed-negative", HEAD.replace("seed = 11", "seed = -1"), "seed = -1"),
    ("backend", HEAD + "backend = 'xplane'\n", "backend"),
    ("campaign-key", HEAD + "workers = 3\n", "workers"),
    ("duration", HEAD.replace("duration_s = 40.0", "duration_s = -5.0"), "duration_s"),
    ("base-missing", HEAD.replace('"paper"', '"no_such_scenario"'), "no_such_scenario"),
    ("base-path-missing", HEAD.replace('"paper"', '"sub/none.toml"'), "none.toml"),
    ("unknown-shorthand", HEAD + "[dispersion.altitude]\ndist = 'uniform'\nhalf_width = 1.0\n", "altitude"),
    ("unknown-dotted-key", HEAD + "[dispersion.\"apf.bb\"]\ndist = 'uniform'\nhalf_width = 1.0\n", "apf.bb"),
    (
        "unknown-dotted-section",
        HEAD + "[dispersion.\"apff.b\"]\ndist = 'uniform'\nhalf_width = 1.0\n",
        "apff.b",
    ),
    (
        "reserved-section",
        HEAD + "[dispersion.\"scenario.seed\"]\ndist = 'choice'\nvalues = [1, 2]\n",
        "scenario.seed",
    ),
    ("dist-unknown", HEAD + "[dispersion.x_m]\ndist = 'poisson'\n", "dist"),
    ("dist-missing", HEAD + "[dispersion.x_m]\nhalf_width = 1.0\n", "dist"),
    ("dispersion-not-table", HEAD + "[dispersion]\nx_m = 5\n", "x_m"),
    ("uniform-no-params", HEAD + "[dispersion.x_m]\ndist = 'uniform'\n", "lo"),
    ("uniform-lo-only", HEAD + "[dispersion.x_m]\ndist = 'uniform'\nlo = 1.0\n", "hi"),
    (
        "uniform-both",
        HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1.0\nlo = 0.0\nhi = 2.0\n",
        "half_width",
    ),
    ("uniform-lo-above-hi", HEAD + "[dispersion.aero_k]\ndist = 'uniform'\nlo = 1.5\nhi = 1.0\n", "hi"),
    (
        "uniform-negative-width",
        HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = -3.0\n",
        "half_width",
    ),
    (
        "uniform-width-string",
        HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 'wide'\n",
        "half_width",
    ),
    (
        "uniform-with-sigma",
        HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1.0\nsigma = 2.0\n",
        "sigma",
    ),
    ("normal-no-sigma", HEAD + "[dispersion.x_m]\ndist = 'normal'\n", "sigma"),
    ("normal-zero-sigma", HEAD + "[dispersion.x_m]\ndist = 'normal'\nsigma = 0.0\n", "sigma"),
    ("normal-nan-sigma", HEAD + "[dispersion.x_m]\ndist = 'normal'\nsigma = nan\n", "sigma"),
    ("choice-empty", HEAD + "[dispersion.\"apf.b\"]\ndist = 'choice'\nvalues = []\n", "values"),
    ("choice-nested", HEAD + "[dispersion.\"apf.b\"]\ndist = 'choice'\nvalues = [[1.0]]\n", "values[0]"),
    (
        "choice-weights-length",
        HEAD + "[dispersion.\"apf.b\"]\ndist = 'choice'\nvalues = [1e5, 2e5]\nweights = [1.0]\n",
        "weights",
    ),
    (
        "choice-weights-negative",
        HEAD + "[dispersion.\"apf.b\"]\ndist = 'choice'\nvalues = [1e5, 2e5]\nweights = [1.0, -1.0]\n",
        "weights[1]",
    ),
    (
        "choice-invalid-value",
        HEAD + "[dispersion.\"topology.mode\"]\ndist = 'choice'\nvalues = ['static', 'x']\n",
        "topology.mode",
    ),
    (
        "uniform-on-a-string",
        HEAD + "[dispersion.\"topology.mode\"]\ndist = 'uniform'\nlo = 0.0\nhi = 1.0\n",
        "topology.mode",
    ),
    (
        "centre-invalid",
        HEAD + "[dispersion.speed_mps]\ndist = 'uniform'\nlo = 100.0\nhi = 120.0\n",
        "speed_mps",
    ),
    (
        "sweep-three-keys",
        HEAD + '[sweep]\n"apf.b" = [1e5]\n"gains.K_V" = [0.2]\n"gains.K_x" = [0.05]\n',
        "[sweep]",
    ),
    ("sweep-not-a-list", HEAD + '[sweep]\n"apf.b" = 1e5\n', "apf.b"),
    ("sweep-empty-list", HEAD + '[sweep]\n"apf.b" = []\n', "apf.b"),
    ("sweep-duplicate", HEAD + '[sweep]\n"apf.b" = [1e5, 1e5]\n', "apf.b"),
    ("sweep-invalid-value", HEAD + '[sweep]\n"gains.K_V" = [0.2, -1.0]\n', "gains.K_V"),
    ("sweep-unknown-key", HEAD + '[sweep]\n"gains.K_Q" = [0.2]\n', "gains.K_Q"),
    ("variant-unknown-key", HEAD + "[variant.a]\n\"topology.moed\" = 'static'\n", "topology.moed"),
    ("variant-invalid-value", HEAD + "[variant.a]\n\"topology.mode\" = 'dynamic'\n", "mode"),
    ("variant-not-a-table", HEAD + "[variant]\na = 1\n", "a"),
    ("variant-bad-name", HEAD + '[variant."a b"]\n"topology.mode" = \'static\'\n', "a b"),
    (
        "conflict-dispersion-variant",
        HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1.0\n"
        '[variant.a]\n"aircraft.position_m" = [[0.0, 0.0, 3000.0]]\n',
        "aircraft.position_m",
    ),
    (
        "conflict-dispersion-sweep",
        HEAD + '[dispersion."apf.b"]\ndist = \'normal\'\nsigma = 1.0\n[sweep]\n"apf.b" = [1e5, 2e5]\n',
        "apf.b",
    ),
    ("not-toml", "runs = = 3\n", "TOML"),
    (
        "sweep-invalid-under-a-variant",  # latency 2 s needs a time-out above it: valid under a, not b
        HEAD + '[sweep]\n"comms.latency_s" = [0.0, 2.0]\n[variant.a]\n"comms.timeout_s" = 3.0\n'
        '[variant.b]\n"comms.timeout_s" = 1.5\n',
        "variant b",
    ),
]


@pytest.mark.parametrize("case", BAD_SPECS, ids=[c[0] for c in BAD_SPECS])
def test_bad_specs_raise_one_line_naming_the_key(case, tmp_path):
    _, text, key = case
    path = write(tmp_path, text)
    with pytest.raises(CampaignError) as info:
        load_campaign(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert key in msg, msg
    assert str(path) in msg


def test_a_sweep_value_needs_only_be_valid_under_the_variants(tmp_path):
    spec = load_campaign(write(tmp_path, HEAD + '[sweep]\n"comms.latency_s" = [0.0, 2.0]\n'
                                               '[variant.a]\n"comms.timeout_s" = 3.0\n'))
    assert spec.sweep.values == ((0.0, 2.0),)


def test_binary_and_missing_specs(tmp_path):
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\x00\xff\xfe")
    for arg in (binary, tmp_path / "none.toml", tmp_path):
        with pytest.raises(CampaignError) as info:
            load_campaign(arg)
        assert "\n" not in str(info.value)


def test_a_bad_spec_exits_2_through_the_real_process(tmp_path):
    path = write(tmp_path, HEAD + "[dispersion.\"apf.bb\"]\ndist = 'uniform'\nhalf_width = 1.0\n")
    key = "apf.bb"
    proc = subprocess.run(
        [sys.executable, "-m", "assembly.campaign", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args,key", [([], "sigma"), (["--runs", "0"], "--runs")])
def test_bad_specs_and_arguments_exit_2_with_one_line(args, key, tmp_path, capsys):
    from assembly.campaign.cli import main

    path = write(
        tmp_path, HEAD + "[dispersion.x_m]\ndist = 'normal'\nsigma = " + ("-1.0" if not args else "1.0")
    )
    assert main([str(path), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------- seeds and draws
def test_run_seeds_depend_only_on_the_campaign_seed_and_the_run(tmp_path):
    path = write(tmp_path, HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1000.0\n")
    spec = load_campaign(path)
    short, long = build_plan(spec.with_runs(2)), build_plan(spec.with_runs(5))
    assert [(p.seed, p.values) for p in short] == [(p.seed, p.values) for p in long[:2]]
    ss = np.random.SeedSequence(11).spawn(5)
    assert [p.seed for p in long] == [int(s.generate_state(1, np.uint32)[0]) for s in ss]
    assert len({p.seed for p in long}) == 5
    again = build_plan(load_campaign(path).with_runs(5))
    assert [p.scenario_toml for p in again] == [p.scenario_toml for p in long]


def test_a_dispersion_does_not_change_the_draws_of_another(tmp_path):
    x = "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1000.0\n"
    y = "[dispersion.y_m]\ndist = 'normal'\nsigma = 300.0\n"
    a = build_plan(load_campaign(write(tmp_path, HEAD + x, "a.toml")))
    b = build_plan(load_campaign(write(tmp_path, HEAD + y + x, "b.toml")))
    for pa, pb in zip(a, b):
        assert {k: v for k, v in pb.values.items() if k.startswith("x_m")} == pa.values
        # each aircraft its own stream: five different offsets
        assert (
            len({round(pa.values[f"x_m_{i}"] - PAPER.aircraft.position_m[i - 1, 0], 9) for i in range(1, 6)})
            == 5
        )


def test_the_resolved_scenario_file_holds_exactly_the_draws(tmp_path):
    text = (
        HEAD + "[dispersion.x_m]\ndist = 'uniform'\nhalf_width = 1000.0\n"
        "[dispersion.heading_deg]\ndist = 'normal'\nsigma = 10.0\n"
        "[dispersion.\"disturbance.aero_k.roll\"]\ndist = 'uniform'\nlo = 1.0\nhi = 1.2\n"
        "[dispersion.\"ground_station.max_retransmissions\"]\ndist = 'uniform'\nhalf_width = 3.0\n"
    )
    spec = load_campaign(write(tmp_path, text))
    for p in build_plan(spec):
        f = tmp_path / f"run{p.run}.toml"
        f.write_text(p.scenario_toml)
        sc = load_scenario(f)
        assert (sc.seed, sc.duration_s, sc.name) == (p.seed, 40.0, "paper")
        np.testing.assert_array_equal(
            sc.aircraft.position_m[:, 0], [p.values[f"x_m_{i}"] for i in range(1, 6)]
        )
        np.testing.assert_array_equal(sc.aircraft.position_m[:, 1:], PAPER.aircraft.position_m[:, 1:])
        np.testing.assert_allclose(
            np.degrees(sc.aircraft.yaw_rad),
            [p.values[f"heading_deg_{i}"] for i in range(1, 6)],
            rtol=0,
            atol=1e-12,
        )
        # one axis dispersed: the other axes keep the base k = 1.5, not the table default 1
        k = sc.disturbance.aero_k
        assert k["roll"] == p.values["disturbance.aero_k.roll"] and 1.0 <= k["roll"] <= 1.2
        assert all(k[a] == 1.5 for a in ("drag", "side", "lift", "pitch", "yaw"))
        # an integer key gets integer draws
        m = p.values["ground_station.max_retransmissions"]
        assert isinstance(m, int) and abs(m - 10) <= 3 and sc.ground_station.max_retransmissions == m


@pytest.mark.parametrize(
    "table,law",
    [
        ("dist = 'uniform'\nhalf_width = 50.0", sps.uniform(loc=-50.0, scale=100.0)),
        ("dist = 'uniform'\nlo = -20.0\nhi = 60.0", sps.uniform(loc=-20.0, scale=80.0)),
        ("dist = 'normal'\nsigma = 25.0", sps.norm(loc=0.0, scale=25.0)),
        ("dist = 'normal'\nsigma = 25.0\nmean = 10.0", sps.norm(loc=10.0, scale=25.0)),
    ],
)
def test_draws_follow_their_distribution(table, law, tmp_path):
    spec = load_campaign(write(tmp_path, HEAD + f'[dispersion."gains.K_h"]\n{table}\n'))
    dist, target = spec.dispersions[0].distribution, spec.targets[0]
    base = 0.0  # the law is stated about 0: sample around it directly
    x = np.array(
        [dist.sample(draws.value_rng(ss, target.column, 0), base) for ss in draws.run_seed_sequences(5, 3000)]
    )
    assert sps.kstest(x, law.cdf).pvalue > 1e-3
    if dist.dist == "uniform":
        lo, hi = law.support()
        assert x.min() >= lo and x.max() <= hi


def test_choice_draws_follow_their_weights(tmp_path):
    spec = load_campaign(
        write(
            tmp_path,
            HEAD + "[dispersion.\"allocation.method\"]\ndist = 'choice'\n"
            "values = ['paper', 'optimal']\nweights = [3.0, 1.0]\n",
        )
    )
    d, t = spec.dispersions[0].distribution, spec.targets[0]
    x = [d.sample(draws.value_rng(ss, t.column, 0), t.base) for ss in draws.run_seed_sequences(1, 4000)]
    k = sum(1 for v in x if v == "paper")
    assert set(x) == {"paper", "optimal"}
    assert sps.binomtest(k, len(x), 0.75).pvalue > 1e-3


def test_invalid_draws_are_redrawn_and_recorded(tmp_path):
    # speeds drawn in [120, 180] while the scenario accepts [130, 170]: a third of the draws is invalid
    text = (
        HEAD.replace("runs = 4", "runs = 8")
        + "[dispersion.speed_mps]\ndist = 'uniform'\nlo = 120.0\nhi = 180.0\n"
    )
    plan = build_plan(load_campaign(write(tmp_path, text)))
    assert all(p.valid for p in plan)
    for p in plan:
        assert all(130.0 <= p.values[f"speed_mps_{i}"] <= 170.0 for i in range(1, 6))
    # P(5 speeds valid) = (2/3)^5 = 0.13: most runs needed redraws, and the count is recorded
    assert sum(p.redraws > 0 for p in plan) >= 4
    # each rejected attempt is counted under its rule (a start speed outside the formation's limits;
    # these were once all "other")
    assert all(len(p.redraw_reasons) == p.redraws for p in plan)
    assert {r for p in plan for r in p.redraw_reasons} == {"start_outside_limits"}
    # the accepted values are the draw of the recorded attempt
    p = plan[0]
    ss = draws.run_seed_sequences(11, 8)[0]
    assert p.values == {
        c: v for c, (_, v) in draws.draw_values(load_campaign(write(tmp_path, text)), ss, p.redraws).items()
    }
    strict = text.replace("duration_s = 40.0\n", "duration_s = 40.0\nmax_redraws = 0\n")
    none = build_plan(load_campaign(write(tmp_path, strict, "strict.toml")))
    bad = [p for p in none if not p.valid]
    assert bad and all("speed_mps" in p.invalid_reason and "\n" not in p.invalid_reason for p in bad)
    assert all(p.scenario_toml == "" for p in bad)


def test_sweep_cells_share_the_draws(tmp_path):
    text = HEAD.replace("runs = 4", "runs = 2") + (
        "[dispersion.y_m]\ndist = 'uniform'\nhalf_width = 500.0\n[sweep]\n\"gains.K_V\" = [0.1, 0.2, 0.4]\n"
    )
    plan = build_plan(load_campaign(write(tmp_path, text)))
    assert len(plan) == 6 and [p.run for p in plan] == list(range(6))
    assert [p.cell_values["gains.K_V"] for p in plan] == [0.1, 0.2, 0.4] * 2
    for p in plan:
        assert p.values == plan[3 * p.draw].values
        assert tomllib.loads(p.scenario_toml)["gains"]["K_V"] == p.cell_values["gains.K_V"]


# ---------------------------------------------------------------------------- statistics
@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (1, 200), (57, 200)])
def test_clopper_pearson_has_its_defining_tail_probabilities(k, n):
    lo, hi = clopper_pearson(k, n)
    alpha = 0.05
    # lo: P(X >= k | lo) = alpha/2 (lo = 0 for k = 0); hi: P(X <= k | hi) = alpha/2 (hi = 1 for k = n)
    if k == 0:
        assert lo == 0.0 and math.isclose(hi, 1 - (alpha / 2) ** (1 / n), rel_tol=1e-9)
    else:
        assert math.isclose(sps.binom.sf(k - 1, n, lo), alpha / 2, rel_tol=1e-6)
    if k == n:
        assert hi == 1.0 and math.isclose(lo, (alpha / 2) ** (1 / n), rel_tol=1e-9)
    else:
        assert math.isclose(sps.binom.cdf(k, n, hi), alpha / 2, rel_tol=1e-6)
    assert clopper_pearson(0, 0) is None


def _row(run, variant, status, sep, collisions=0, t_complete=None, draw=None):
    return {
        "run": str(run),
        "draw": str(run if draw is None else draw),
        "cell": "0",
        "variant": variant,
        "status": status,
        "min_separation_m": "" if sep is None else repr(sep),
        "collisions": "" if sep is None else str(collisions),
        "time_to_complete_s": "" if t_complete is None else repr(t_complete),
    }


def test_group_statistics_count_what_they_define():
    rows = [
        _row(0, "a", "completed", 300.0, 0, 320.0),
        _row(1, "a", "completed", 90.0, 1, 330.0),
        _row(2, "a", "failed", 120.0, 2),
        _row(3, "a", "error", None),
        _row(4, "a", "invalid", None),
        _row(5, "a", "diverged", 400.0),
    ]
    g = group_statistics(rows)
    assert g["runs"] == 6 and g["flown"] == 4
    assert g["status"] == {"completed": 2, "diverged": 1, "error": 1, "failed": 1, "invalid": 1}
    assert (g["collision"]["runs"], g["collision"]["of"]) == (2, 4)
    assert (g["completion"]["runs"], g["completion"]["of"]) == (2, 4)
    assert g["min_separation_m"]["min"] == 90.0 and g["min_separation_m"]["median"] == 210.0
    assert g["time_to_complete_s"]["median"] == 325.0


def test_paired_comparison_of_variants_on_the_same_draws():
    rows = []
    for d, (ca, cb) in enumerate([(0, 1), (0, 1), (0, 1), (0, 0), (1, 1), (1, 0)]):
        rows.append(_row(2 * d, "var", "completed", 300.0 if not ca else 100.0, ca, draw=d))
        rows.append(_row(2 * d + 1, "sta", "completed", 300.0 if not cb else 100.0, cb, draw=d))
    p = paired(rows, "var", "sta")
    assert (
        p["pairs"],
        p["both_collided"],
        p["only_var_collided"],
        p["only_sta_collided"],
        p["neither_collided"],
    ) == (6, 1, 1, 3, 1)
    assert math.isclose(p["mcnemar_exact_p"], 2 * sum(math.comb(4, i) for i in (0, 1)) / 16)


def test_paired_differences_count_only_draws_where_both_have_the_value():
    rows = []
    times = [(300.0, 310.0), (320.0, 350.0), (None, 400.0), (330.0, None), (340.0, 345.0)]
    for d, (ta, tb) in enumerate(times):
        rows.append(_row(2 * d, "paper", "completed", 200.0, 0, ta, draw=d)
                    | {"mean_distance_to_arrival_m": "1000"})
        rows.append(_row(2 * d + 1, "layered", "completed", 300.0, 0, tb, draw=d)
                    | {"mean_distance_to_arrival_m": repr(1000.0 + 10.0 * d)})
    p = paired(rows, "paper", "layered")
    dt = p["time_to_complete_s_layered_minus_paper"]
    assert dt["median"] == 10.0 and dt["max"] == 30.0 and dt["min"] == 5.0  # three draws: 10, 30, 5
    dd = p["mean_distance_to_arrival_m_layered_minus_paper"]
    assert dd["max"] == 40.0 and dd["median"] == 20.0


def test_sweep_statistics_and_heat_map_hold_the_rate_of_each_cell(tmp_path):
    from assembly.campaign.report import figure_sweep, write_report
    from assembly.campaign.runner import columns_of
    from assembly.campaign.stats import campaign_statistics

    text = HEAD.replace("runs = 4", "runs = 3") + (
        '[sweep]\n"gains.K_V" = [0.1, 0.2]\n"gains.K_x" = [0.05, 0.1, 0.2]\n'
        '[variant.a]\n"topology.mode" = "variable"\n[variant.b]\n"topology.mode" = "static"\n'
    )
    spec = load_campaign(write(tmp_path, text))
    plan = build_plan(spec)
    assert len(plan) == 3 * 6 * 2

    def collides(p):  # a known pattern: variant b collides when K_x > 0.05, a only for draw 0 at K_V 0.2
        kx, kv = p.cell_values["gains.K_x"], p.cell_values["gains.K_V"]
        return (p.variant == "b" and kx > 0.05) or (p.variant == "a" and kv == 0.2 and p.draw == 0)

    rows = []
    for p in plan:
        c = collides(p)
        rows.append(
            {
                **{
                    k: str(v)
                    for k, v in {
                        "run": p.run,
                        "draw": p.draw,
                        "cell": p.cell,
                        "variant": p.variant,
                        "seed": p.seed,
                    }.items()
                },
                "status": "completed",
                "reason": "",
                "min_separation_m": "100.0" if c else "400.0",
                "min_separation_pair": "2-3",
                "collisions": "1" if c else "0",
                "time_to_complete_s": "330.0",
            }
        )
    st = campaign_statistics(
        spec, rows, flown_now=len(rows), elapsed_s=60.0, interrupted=False, total_runs=len(plan)
    )
    fig = figure_sweep(st, ["a", "b"])
    for k, v in enumerate(("a", "b")):
        grid = fig.axes[2 * k].images[0].get_array()  # collision rate: panels a, colorbar, b, colorbar
        sep = fig.axes[2 * (4 + k)].images[0].get_array()  # the third row: the smallest separation
        for c in st["sweep"]["cells"]:
            i = [0.1, 0.2].index(c["values"]["gains.K_V"])
            j = [0.05, 0.1, 0.2].index(c["values"]["gains.K_x"])
            want = sum(collides(p) for p in plan if p.cell == c["cell"] and p.variant == v) / 3
            assert c["variants"][v]["collision"]["rate"] == want == grid[i, j]
            mine = [p for p in plan if p.cell == c["cell"] and p.variant == v]
            smallest = min(100.0 if collides(p) else 400.0 for p in mine)
            assert sep[i, j] == smallest
    assert columns_of(spec)[:6] == ["run", "draw", "cell", "gains.K_V", "gains.K_x", "variant"]
    write_report(tmp_path, spec, rows, st)
    report = (tmp_path / "report.md").read_text()
    assert "## Sweep" in report and (tmp_path / "figures" / "sweep.png").is_file()
    assert report.count("| gains.K_V = ") == 12  # 6 cells x 2 variants


def test_a_heat_map_over_a_vector_valued_key():
    """A swept vector (a steady wind) labels its column; each cell lands where its values say."""
    from assembly.campaign.report import figure_sweep

    winds = [[0.0, 0.0, 0.0], [0.0, 10.0, 0.0]]
    cells = []
    for i, sev in enumerate(("none", "light")):
        for j, w in enumerate(winds):
            rate = 0.25 * (2 * i + j)
            stats = {"collision": {"rate": rate}, "completion": {"rate": 1.0 - rate},
                     "min_separation_m": {"min": 100.0 * (i + 1) + j},
                     "time_to_complete_s": {"median": 300.0 + j}}
            values = {"wind.severity": sev, "wind.steady_wind_mps": w}
            cells.append({"values": values, "variants": {"base": stats}})
    keys = ["wind.severity", "wind.steady_wind_mps"]
    fig = figure_sweep({"sweep": {"keys": keys, "cells": cells}}, ["base"])
    collision, sep = fig.axes[0].images[0].get_array(), fig.axes[4].images[0].get_array()
    assert collision.tolist() == [[0.0, 0.25], [0.5, 0.75]]
    assert sep.tolist() == [[100.0, 101.0], [200.0, 201.0]]
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["[0, 0, 0]", "[0, 10, 0]"]
