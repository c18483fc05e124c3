"""The recorded inner-loop checks (data/inner_loop_checks.json, aircraft/check_results.py) and the
scenario rule built on them: a fleet flies only types cleared by the check (docs/aircraft.md
"Which types a fleet may fly").

* the file has a record for every type of data/aircraft, backend and gain set, judged against
  today's limits (a new type or a changed criterion without a re-run fails here);
* every recorded verdict follows from its values and limits;
* the A4 is cleared with its paper gains, and a type that failed is refused by the scenario
  with one line naming what it failed, unless the scenario says ``checked_types_only = false``;
* (slow) the A4's and T38's analytic records are what a fresh run gives, to the bit.
"""
import math

import pytest

from aircraft import inner_loop_check as check
from aircraft.check_results import (
    BACKENDS,
    GAIN_SETS,
    cleared_types,
    criteria_limits,
    data_sha256,
    failed_criteria,
    load_check_results,
)
from aircraft.params import available_aircraft, load_aircraft
from assembly.scenario import ScenarioError, load_scenario


@pytest.fixture(scope="module")
def results():
    return load_check_results()


def test_every_type_backend_and_gain_set_is_recorded(results):
    for m in available_aircraft():
        for b in BACKENDS:
            for g in GAIN_SETS:
                assert g in results["types"][m][b], (m, b, g)


def test_the_record_was_judged_against_todays_limits_and_data(results):
    assert results["limits"] == criteria_limits()
    for m, by_backend in results["types"].items():
        for by_gains in by_backend.values():
            for e in by_gains.values():
                assert e["data_sha256"] == data_sha256(m), f"{m}: re-extracted since its check"


def test_each_verdict_follows_from_its_values(results):
    n = 0
    for by_backend in results["types"].values():
        for by_gains in by_backend.values():
            for e in by_gains.values():
                for c in e["criteria"]:
                    if c["unit"] and not c["name"].endswith("(not commanded)"):
                        assert c["passed"] == (math.isfinite(c["value"]) and c["value"] <= c["limit"]), c
                        n += 1
                assert e["passed"] == all(c["passed"] for c in e["criteria"])
                assert e["passed"] <= (e["status"] == "ok")
    assert n > 100


def test_the_a4_is_cleared_with_its_paper_gains_and_the_rule_alike(results):
    assert "a4" in cleared_types("default", results) and "a4" in cleared_types("rule", results)


def test_a_missing_or_stale_record_counts_as_failed(results):
    fake = {"types": {"x": {"analytic": {"rule": {"passed": True, "status": "ok", "criteria": []}}}}}
    assert failed_criteria("x", "rule", fake) == {"jsbsim": ["not checked"]}
    stale = {"types": {"t38": {b: {"rule": {**results["types"]["t38"][b]["rule"], "data_sha256": "0" * 64}}
                               for b in BACKENDS}}}
    assert results["types"]["t38"]["analytic"]["rule"]["passed"] and not failed_criteria("t38", "rule")
    want = {b: ["not checked with today's data file"] for b in BACKENDS}
    assert failed_criteria("t38", "rule", stale) == want
    assert failed_criteria("y", "rule", fake) == {b: ["not checked"] for b in BACKENDS}
    with pytest.raises(ValueError, match="gains 'tuned'"):
        failed_criteria("x", "tuned", fake)


def test_a_type_not_cleared_is_refused_unless_the_scenario_says_so(results):
    refused = [m for m in available_aircraft() if failed_criteria(m, "rule", results)]
    assert refused, "every type is cleared: nothing to refuse"
    m = refused[0]
    speeds = load_aircraft(m).envelope.speed_range_mps
    v = 0.5 * (speeds[0] + speeds[1])
    over = {"aircraft.model": ["a4", m, "a4", "a4", "a4"], "speeds.V_min_mps": v - 5.0,
            "speeds.V_max_mps": v + 5.0, "aircraft.speed_mps": [v] * 5}
    lo, hi = max(110.0, speeds[0]), min(190.0, speeds[1])
    if not lo < v < hi:  # no common envelope with the A4: fly the type alone
        over["aircraft.model"] = m
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper", overrides=over)
    msg = str(info.value)
    assert "\n" not in msg and f"{m} with rule gains failed it" in msg and "checked_types_only = false" in msg
    for b, names in failed_criteria(m, "rule", results).items():
        assert f"{b}: {', '.join(names)}" in msg
    sc = load_scenario("paper", overrides={**over, "aircraft.checked_types_only": False})
    assert m in sc.aircraft.models


def test_the_docs_table_is_the_recorded_one(results):
    """docs/model.md §14.2 shows ``python scripts/inner_loop_checks.py --table`` of the shipped file."""
    import importlib.util

    from aircraft.params import DATA_DIR

    path = DATA_DIR.parent / "scripts" / "inner_loop_checks.py"
    spec = importlib.util.spec_from_file_location("inner_loop_checks", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    table = mod.table(results)
    assert table.count("\n") > 2 * len(results["types"])
    assert table in (DATA_DIR.parent / "docs" / "model.md").read_text()


def test_a_missing_results_file_is_one_line(tmp_path, monkeypatch):
    from aircraft import check_results

    monkeypatch.setattr(check_results, "CHECK_RESULTS_FILE", tmp_path / "none.json")
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper")
    msg = str(info.value)
    assert "\n" not in msg and "none.json" in msg and "scripts/inner_loop_checks.py" in msg
    assert "checked_types_only" in msg
    (tmp_path / "bad.json").write_text("[1, 2]")
    monkeypatch.setattr(check_results, "CHECK_RESULTS_FILE", tmp_path / "bad.json")
    with pytest.raises(ScenarioError, match="a 'types' table"):
        load_scenario("paper")


@pytest.mark.slow
@pytest.mark.parametrize("model", ["a4", "t38"])
def test_the_analytic_record_is_what_a_fresh_run_gives(model, results):
    params = load_aircraft(model)
    rec = check.run_inner_loop("analytic", gains=check.gains_of("rule", params), model=model)
    got = [c.to_json() for c in check.evaluate(rec)]
    want = results["types"][model]["analytic"]["rule"]["criteria"]
    assert [c["name"] for c in got] == [c["name"] for c in want]
    for a, b in zip(got, want):
        assert (a["value"] == b["value"]) or (math.isnan(a["value"]) and math.isnan(b["value"])), a["name"]
