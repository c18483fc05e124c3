"""The shipped scenario files derived from ``paper.toml`` stay in step with it.

``paper_turbulence.toml`` is the paper scenario in moderate turbulence and a crosswind: it
differs from ``paper.toml`` in exactly the keys its header names (the run's name and length,
the phase tests that read averaged speeds, and ``[wind]``), so a key added to or changed in
``paper.toml`` reaches it too. (``paper_strict.toml`` is held to ``paper.toml`` by the
fidelity ledger's own test, tests/test_ledger.py.)
"""
from __future__ import annotations

import tomllib

from assembly.scenario import SCENARIO_DIR, load_scenario

TURBULENCE_KEYS = {
    "scenario.name", "scenario.description", "scenario.duration_s",
    "phases.accompany_settle_speed_mps", "phases.complete_speed_spread_mps", "phases.speed_average_s",
    "wind.steady_wind_mps", "wind.severity", "wind.correlation",
}


def _flat(doc: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in doc.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _doc(name: str) -> dict:
    return _flat(tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text()))


def test_paper_turbulence_differs_from_paper_only_in_its_named_keys():
    paper, turb = _doc("paper"), _doc("paper_turbulence")
    differing = {k for k in paper.keys() | turb.keys() if paper.get(k) != turb.get(k)}
    assert differing == TURBULENCE_KEYS
    text = (SCENARIO_DIR / "paper_turbulence.toml").read_text().splitlines()
    for key in TURBULENCE_KEYS - {"scenario.name", "scenario.description"}:
        section, field = key.split(".")
        line = next(x for x in text if x.startswith(f"{field} ="))
        assert "turbulence:" in line or section == "wind", key  # each difference says why


def test_paper_turbulence_loads_to_the_paper_scenario_in_wind():
    paper, turb = load_scenario("paper"), load_scenario("paper_turbulence")
    assert turb.avoidance == paper.avoidance and turb.dubins == paper.dubins and turb.gains == paper.gains
    assert turb.wind.severity == "moderate" and turb.duration_s == 600.0
