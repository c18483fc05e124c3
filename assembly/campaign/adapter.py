"""The campaign's one hand-over to the mission: scenario documents in, summary metrics out.

Everything the campaign knows about scenarios and missions goes through this module:

* :func:`read_base` reads a base scenario (:func:`assembly.scenario.load_scenario`);
* :func:`check_key` checks a dotted key against the declared scenario schema (and the keys
  ``faults[k].aircraft``, ``faults[k].t_s``, ``faults[k].kind`` of the ``[[faults]]`` tables),
  and :func:`base_value` reads a key's value in a base scenario (the file's value, else the
  declared default, in file units: degrees for ``*_deg`` keys);
* :func:`resolve` applies dotted-key overrides (:func:`assembly.scenario.apply_overrides`)
  and validates the result (:func:`assembly.scenario.scenario_from_document`);
* :func:`fly` flies one resolved scenario file exactly as ``python -m assembly.run
  --scenario FILE --seed S --fdm F`` does (same :class:`assembly.mission.MissionOptions`),
  and :func:`row_metrics` turns its summary into a row of ``runs.csv``.

Row metrics are taken from the summary as ``summary.json`` holds it (floats at that file's
precision), so a replay's ``summary.json`` reproduces a row exactly.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any, Mapping

from aircraft import AERO_AXES  # the axes of the per-axis table [disturbance] aero_k
from assembly.scenario import (
    FAULT_KEY_PATTERN,
    SECTIONS,
    Scenario,
    ScenarioError,
    apply_overrides,
    load_scenario,
    resolve_path,
    scenario_from_document,
)
from simbase.schema import file_key, section_fields

__all__ = [
    "ScenarioError",
    "read_base",
    "check_key",
    "base_value",
    "resolve",
    "fly",
    "row_metrics",
    "replay_command",
    "METRIC_COLUMNS",
    "RESERVED_SECTION",
    "AERO_AXES",
    "KEY_PATTERN",
    "is_fault_key",
]

# The section the campaign itself sets (name, seed, duration of each run): not dispersible.
RESERVED_SECTION = "scenario"
CAMPAIGN_SET_KEYS = ("name", "seed", "duration_s")  # the [scenario] keys every run's own values fill

# The dotted-key grammar of assembly.scenario.apply_overrides: section.key, section.key[i][j],
# section.key.sub.
KEY_PATTERN = re.compile(r"([A-Za-z_]\w*)\.([A-Za-z_]\w*)((?:\[\d+\])*)((?:\.[A-Za-z_]\w*)?)")
_INDEX = re.compile(r"\[(\d+)\]")

# runs.csv columns filled from a mission summary (in this order).
METRIC_COLUMNS: tuple[str, ...] = (
    "status",
    "reason",
    "min_separation_m",
    "min_separation_pair",
    "min_separation_t_s",
    "collisions",
    "collision_pairs",
    "nmacs",
    "losses_of_separation",
    "los_time_s",
    "time_to_complete_s",
    "lost_aircraft",
    "detection_latency_s",
    "time_to_reform_s",
    "min_separation_after_loss_m",
    "mean_distance_to_arrival_m",
    "conflicts_predicted",
    "resolutions_tactical",
    "final_formation_rms_error_m",
    "final_speed_spread_mps",
    "final_attitude_spread_rad",
    "eso_rms_error_w1_rps",
    "sim_time_s",
    "wall_time_s",
)


def read_base(name_or_path: str | Path) -> tuple[Path, dict, Scenario]:
    """The base scenario: its file, its parsed document and the validated scenario.

    Raises
    ------
    ScenarioError
        The scenario is missing or invalid (one line).
    """
    path = resolve_path(name_or_path)
    scenario = load_scenario(path)
    return path, copy.deepcopy(dict(scenario.document)), scenario


def _declared(section: str) -> dict[str, Any]:
    """File key -> dataclass field of a scenario section (both spellings of a ``_deg`` key)."""
    out = {}
    for f in section_fields(SECTIONS[section]):
        out[file_key(f)] = f
        out.setdefault(f.name, f)
    return out


def is_fault_key(key: str) -> bool:
    """``faults[k].aircraft``, ``faults[k].t_s`` or ``faults[k].kind``: a field of the k-th
    ``[[faults]]`` table (k = the base scenario's number of faults adds one)."""
    return FAULT_KEY_PATTERN.fullmatch(key) is not None


def check_key(key: str) -> str | None:
    """Why a dotted scenario key is not acceptable as a campaign target (None: it is).

    Accepted: ``section.key``, ``section.key[i][j]`` and ``section.key.sub`` where the section
    and key are declared in the scenario schema, except the ``[scenario]`` keys the campaign sets
    (:data:`CAMPAIGN_SET_KEYS`: name, seed and duration); and the ``[[faults]]`` keys
    (:func:`is_fault_key`).
    """
    if is_fault_key(key):
        return None
    m = KEY_PATTERN.fullmatch(key)
    if not m:
        return "expected a dotted scenario key: section.key, section.key[i][j] or section.key.sub"
    section, name = m.group(1), m.group(2)
    if section == RESERVED_SECTION and name in CAMPAIGN_SET_KEYS:
        return (f"[scenario] {name} is set by the campaign itself (its name, the run's seed, "
                "[campaign] duration_s)")
    if section not in SECTIONS:
        names = ", ".join(s for s in SECTIONS if s != RESERVED_SECTION)
        return f"unknown scenario section [{section}] (expected one of: {names})"
    keys = _declared(section)
    if name not in keys:
        valid = ", ".join(sorted({file_key(f) for f in section_fields(SECTIONS[section])}))
        return f"unknown key of [{section}] (expected one of: {valid})"
    return None


def base_value(document: Mapping, scenario: Scenario, key: str):
    """The value of a dotted key in a base scenario, in the key's units; None if it has none.

    The file's own value when it gives one, else the section's loaded value (its declared
    default when the file leaves it out). A ``*_deg`` key reads degrees, a ``*_rad`` key
    radians, whichever spelling the file used. ``disturbance.aero_k.<axis>`` reads one axis of
    the aerodynamic mismatch (one number applies to every axis; a missing axis is 1). A
    ``[[faults]]`` key reads the base scenario's fault k (None when it has no fault k).
    """
    fm = FAULT_KEY_PATTERN.fullmatch(key)
    if fm:
        faults = document.get("faults", [])
        k = int(fm.group(1))
        if not isinstance(faults, list) or k >= len(faults) or not isinstance(faults[k], dict):
            return None
        return faults[k].get(fm.group(2), "lost" if fm.group(2) == "kind" else None)
    section, name, idx, sub = KEY_PATTERN.fullmatch(key).groups()
    f = _declared(section)[name]
    angle = f.metadata.get("file_unit") == "deg"
    want_deg = angle and name != f.name  # the key is the degree spelling (file key)
    table = document.get(section, {})
    other = (f.name if want_deg else file_key(f)) if angle else None
    if name in table:
        v = table[name]
    elif other is not None and other in table:
        v = _degrees(table[other]) if want_deg else _radians(table[other])
    else:
        v = getattr(getattr(scenario, "run" if section == RESERVED_SECTION else section), f.name)
        v = v.tolist() if hasattr(v, "tolist") else v
        if want_deg:
            v = _degrees(v)
    for i in (int(i) for i in _INDEX.findall(idx)):
        if not isinstance(v, (list, tuple)) or not 0 <= i < len(v):
            return None
        v = v[i]
    if sub:
        if isinstance(v, Mapping):
            return v.get(sub[1:], 1.0)
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            return None
    return v


def _radians(v):
    if isinstance(v, (list, tuple)):
        return [_radians(x) for x in v]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v) * math.pi / 180.0
    return v


def _degrees(v):
    if isinstance(v, (list, tuple)):
        return [_degrees(x) for x in v]
    if hasattr(v, "tolist"):
        return _degrees(v.tolist())
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v) * 180.0 / math.pi
    return v


def resolve(document: Mapping, overrides: Mapping[str, Any], where: str, path: Path) -> tuple[dict, Scenario]:
    """Apply dotted-key overrides to a scenario document and validate it.

    ``disturbance.aero_k.<axis>`` keys first expand a single-number ``aero_k`` into the full
    per-axis table (so an axis left alone keeps the base value, not 1).

    Returns
    -------
    (document, scenario)

    Raises
    ------
    ScenarioError
        One line naming ``where``, the key, the value and what was expected.
    """
    doc = copy.deepcopy(dict(document))
    if any(k.startswith("disturbance.aero_k.") for k in overrides):
        dist = doc.setdefault("disturbance", {})
        k = dist.get("aero_k", _default_aero_k())
        if isinstance(k, (int, float)) and not isinstance(k, bool):
            dist["aero_k"] = {axis: float(k) for axis in AERO_AXES}
    doc = apply_overrides(doc, overrides, where=where)
    return doc, scenario_from_document(doc, path)


def _default_aero_k():
    for f in section_fields(SECTIONS["disturbance"]):
        if f.name == "aero_k":
            return f.default
    raise AssertionError("[disturbance] declares aero_k")


def fly(scenario_toml: str, path: str | Path, seed: int, fdm: str, out_dir: Path) -> dict:
    """Fly one resolved scenario file (its text) as ``python -m assembly.run`` would.

    The options are those of ``python -m assembly.run --scenario FILE --seed SEED --fdm FDM``
    without other flags: the scenario's duration and topology mode, disturbances and ESO on.
    Figures are not drawn (they do not change the summary). Every output goes to ``out_dir``.

    Returns
    -------
    dict
        The summary, as ``summary.json`` holds it (floats at that file's precision).
    """
    from assembly.mission import Mission, MissionOptions
    from assembly.recorder import summary_text

    doc = tomllib.loads(scenario_toml)
    scenario = scenario_from_document(doc, Path(path))
    options = MissionOptions(
        fdm=fdm,
        duration_s=scenario.duration_s,
        seed=int(seed),
        topology=scenario.topology_mode,
        disturbance=True,
        eso=True,
        plots=False,
    )
    summary = Mission(scenario, options).run(out_dir)
    return json.loads(summary_text(summary))


def _mean(values):
    return float(sum(values) / len(values)) if values else None


def row_metrics(summary: Mapping) -> dict:
    """The ``runs.csv`` metrics of one summary (:data:`METRIC_COLUMNS`; None where absent).

    ``collisions`` counts the pairs that came closer than the ``[safety]`` collision radius at
    some time (the summary's ``collisions`` list, continuous between recorded steps); ``nmacs``
    and ``losses_of_separation`` count the entries of pairs into the NMAC box and the
    separation box, ``los_time_s`` the total time pairs spent inside the latter (the summary's
    ``safety`` block, :mod:`assembly.separation`); ``time_to_complete_s`` is the start of
    the COMPLETE phase (None when the formation did not complete); ``mean_distance_to_arrival_m``
    the fleet's mean distance flown to the assembly points; ``conflicts_predicted`` and
    ``resolutions_tactical`` are the layered method's counts (empty under ``paper``);
    ``lost_aircraft`` (the aircraft declared lost, space-separated), ``detection_latency_s``
    (the largest fault-to-detection time), ``time_to_reform_s`` (from the last fault to the
    survivors' completion) and ``min_separation_after_loss_m`` (between aircraft still in the
    simulation, from the first fault on) are empty without faults.
    """
    cols = summary.get("collisions") or []
    safety = summary.get("safety") or {}
    eso = summary.get("eso_rms_error") or {}
    phases = summary.get("phase_start_s") or {}
    return {
        "status": summary.get("status"),
        "reason": summary.get("reason") or "",
        "min_separation_m": summary.get("min_separation_m"),
        "min_separation_pair": summary.get("min_separation_pair"),
        "min_separation_t_s": summary.get("min_separation_t"),
        "collisions": len(cols),
        "collision_pairs": " ".join(c["pair"] for c in cols),
        "nmacs": safety.get("nmac", {}).get("events"),
        "losses_of_separation": safety.get("loss_of_separation", {}).get("events"),
        "los_time_s": safety.get("loss_of_separation", {}).get("time_s"),
        "time_to_complete_s": phases.get("complete"),
        "lost_aircraft": " ".join(str(a) for a in summary.get("lost_aircraft") or []),
        "detection_latency_s": max((summary.get("detection_latency_s") or {}).values(), default=None),
        "time_to_reform_s": summary.get("time_to_reform_s"),
        "min_separation_after_loss_m": summary.get("min_separation_after_loss_m"),
        "mean_distance_to_arrival_m": _mean([v for v in (summary.get("distance_to_arrival_m") or {}).values()
                                             if v is not None]),
        "conflicts_predicted": (summary.get("avoidance") or {}).get("conflicts_predicted"),
        "resolutions_tactical": (summary.get("avoidance") or {}).get("resolutions_tactical"),
        "final_formation_rms_error_m": summary.get("final_formation_rms_error_m"),
        "final_speed_spread_mps": summary.get("final_speed_spread_mps"),
        "final_attitude_spread_rad": summary.get("final_attitude_spread_rad"),
        "eso_rms_error_w1_rps": eso.get("w1_rps"),
        "sim_time_s": summary.get("sim_time_s"),
        "wall_time_s": summary.get("wall_time_s"),
    }


def replay_command(scenario_file: str | Path, seed: int, fdm: str) -> str:
    """The command that replays one campaign run (same summary metrics)."""
    return f"python -m assembly.run --scenario {scenario_file} --seed {int(seed)} --fdm {fdm}"
