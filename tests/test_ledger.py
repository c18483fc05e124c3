"""The fidelity ledger (scripts/fidelity_ledger.py): its rows are the differences between
``paper.toml`` and ``paper_strict.toml``, and the committed tables are its renderings.

* every departure's project setting is what ``paper.toml`` loads to, its paper setting (or,
  where forced, its strict setting) what ``paper_strict.toml`` loads to, and moving it changes
  the loaded scenario;
* ``paper.toml`` with every strict setting applied IS ``paper_strict.toml`` (names aside), so
  every difference between the two files is a ledger row;
* ``docs/ledger.md``, ``docs/ledger_jsbsim.md`` and the block between the ledger markers of
  ``docs/interpretation.md`` (its "Fidelity ledger") are the script's renderings of the committed
  ``docs/ledger/*.json``, which hold a run for every row on both backends, and the facts the
  texts quote are what the code gives now.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from assembly.scenario import SECTIONS, load_scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ledger():
    path = REPO / "scripts" / "fidelity_ledger.py"
    spec = importlib.util.spec_from_file_location("fidelity_ledger", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fidelity_ledger"] = mod  # dataclasses resolve annotations through the module
    spec.loader.exec_module(mod)
    return mod


def _same(a, b) -> bool:
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(
            _same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and np.array_equal(a, b)
    return a == b


def _sections(sc):
    return {name: (sc.run if name == "scenario" else getattr(sc, name)) for name in SECTIONS}


def _differing(a, b) -> set:
    sa, sb = _sections(a), _sections(b)
    return {name for name in SECTIONS if not _same(sa[name], sb[name])}


def _strict(d) -> dict:
    return d.paper_setting if d.strict_setting is None else d.strict_setting


def test_each_row_is_a_switch_between_the_two_files(ledger):
    paper, strict = load_scenario("paper"), load_scenario("paper_strict")
    for d in ledger.DEPARTURES:
        assert not _differing(load_scenario("paper", d.project_setting), paper), d.key
        assert not _differing(load_scenario("paper_strict", _strict(d)), strict), d.key
        assert _differing(load_scenario("paper", d.paper_setting), paper), d.key
        assert set(d.paper_setting) == set(d.project_setting), d.key
        assert (d.strict_setting is None) or d.forced, d.key  # a forced departure says why


def test_paper_with_every_strict_setting_is_paper_strict(ledger):
    overrides = {}
    for d in ledger.DEPARTURES:
        overrides.update(_strict(d))
    moved = load_scenario("paper", overrides)
    assert _differing(moved, load_scenario("paper_strict")) == {"scenario"}  # name and description
    assert moved.run.duration_s == load_scenario("paper_strict").run.duration_s


def test_committed_ledger_files_are_the_renderings_of_its_data(ledger):
    datas = ledger.load_data()
    assert set(datas) == {"analytic", "jsbsim"}
    keys = {"paper", "paper_strict"} | {
        f"{s}|{d.key}" for s in ("paper", "paper_strict") for d in ledger.DEPARTURES
    }
    for fdm, data in datas.items():
        assert data["fdm"] == fdm and set(data["runs"]) == keys, fdm
    for path, text in ledger.renderings(datas).items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path.name}: run python scripts/fidelity_ledger.py --render"
        )


def test_the_quoted_facts_are_what_the_code_gives(ledger):
    fresh = ledger.facts()
    for fdm, data in ledger.load_data().items():
        assert data["facts"] == fresh, f"{fdm}: run python scripts/fidelity_ledger.py --refresh-facts"


def test_metrics_of_a_run(ledger):
    """The ledger's metrics on a hand-made summary and trajectory (closed-form values)."""
    import pandas as pd

    summary = {
        "status": "failed",
        "reason": "r",
        "min_separation_m": 300.04,
        "min_separation_pair": "2-3",
        "min_separation_t": 90.0,
        "arrival_times_s": {"1": 100.0, "2": 112.5},
        "phase_start_s": {"point_assembly": 2.6, "accompanying": 112.5, "tight": None, "complete": None},
        "final_formation_rms_error_m": 1.5,
        "final_speed_spread_mps": 0.25,
        "collisions": [{}],
    }
    t = np.repeat(np.arange(10) * 0.1, 2)
    tr = pd.DataFrame(
        {"t": t, "aircraft": np.tile([1, 2], 10), "throttle": np.where(np.tile([1, 2], 10) == 2, 0.0, 0.5)}
    )
    m = ledger.metrics(summary, tr)
    assert m["arrival_spread_s"] == 12.5 and m["idle_throttle_s"] == pytest.approx(1.0)
    assert m["collisions"] == 1 and m["phase_start_s"]["tight"] is None and m["min_separation_m"] == 300.0
    assert ledger.effect(m, m) == "no change"
    other = dict(m, final_rms_m=2.5)
    assert ledger.effect(m, other) == "RMS 1.5 m → 2.5 m"


def test_the_claims_of_the_scenario_files_and_the_docs_hold_in_the_data(ledger):
    """What ``paper.toml``, ``paper_strict.toml`` and ``docs/interpretation.md`` say the ledger measured."""
    from assembly.scenario import GuidanceParams
    from simbase.schema import describe

    for fdm, data in ledger.load_data().items():
        runs = data["runs"]
        assert runs["paper"]["status"] == "completed", fdm
        assert runs["paper|K_x"]["status"] != "completed", fdm  # paper.toml: K_x = 0.001 does not complete
        strict = runs["paper_strict"]  # runs to its duration and does not complete
        assert strict["status"] == "failed" and "did not complete within 450 s" in strict["reason"], fdm
        # no one switch back at the project's position makes it complete
        assert all(runs[f"paper_strict|{d.key}"]["status"] != "completed" for d in ledger.DEPARTURES), fdm
        for key in ("flight_path_bound", "bank_limit"):  # forced: without them the A4 stalls
            m = runs[f"paper_strict|{key}"]
            assert m["status"] == "diverged" and "stall" in m["reason"], (fdm, key)
        tight = runs["paper_strict|flight_path_bound"]["reason"]  # about 2 s after TIGHT starts
        t = float(ledger.re.search(r"at t = +([0-9.]+) s", tight).group(1))
        assert 0.0 < t - strict["phase_start_s"]["tight"] < 5.0, fdm
    fx = ledger.load_data()["analytic"]["facts"]
    doc = next(d.meaning for d in describe(GuidanceParams, "guidance") if d.key == "slew_speed_command")
    span = f"{fx['idle_decel_130']}-{fx['idle_decel_170']} m/s^2"
    assert span in doc and span in (REPO / "data/scenarios/paper.toml").read_text()
