"""The recorded inner-loop check of every type, and which types a fleet may fly.

``data/inner_loop_checks.json`` holds, for every type of ``data/aircraft``, each backend
(analytic, jsbsim) and each gain set (``rule``: the type's own, :mod:`aircraft.gain_rule`;
``default``: the A4's paper tuning), the verdicts of :func:`aircraft.inner_loop_check.evaluate`
from the full 120 s check (``python scripts/inner_loop_checks.py`` writes it). It also records
the limits it was judged against, so a change of the criteria shows as a stale file.

Each record also holds the SHA-256 of the type's data file it was flown with
(:func:`data_sha256`); a record whose data file has changed since counts as not checked (a
re-extracted type must be flown again). A type is **cleared** for a gain set when it passed on
both backends. A scenario flies only
cleared types unless it says ``[aircraft] checked_types_only = false`` (docs/aircraft.md
"Which types a fleet may fly"): the ESO and backstepping gains of one airframe may not be stable
on another, and a type whose loop misses the check's bank or saturation limits would fly the
mission's turns on a loop nobody verified.
"""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

from aircraft.params import DATA_DIR
from simbase.units import RAD_TO_DEG

__all__ = ["CHECK_RESULTS_FILE", "BACKENDS", "GAIN_SETS", "CheckResultsError", "criteria_limits",
           "data_sha256", "load_check_results", "failed_criteria", "cleared_types"]

CHECK_RESULTS_FILE = DATA_DIR / "inner_loop_checks.json"
BACKENDS = ("analytic", "jsbsim")
GAIN_SETS = ("rule", "default")


def criteria_limits() -> dict:
    """The pass limits of :mod:`aircraft.inner_loop_check` today, as the results file records them."""
    from aircraft import inner_loop_check as check

    return {"bank_deg": check.MAX_BANK_ERROR_RAD * RAD_TO_DEG,
            "pitch_deg": check.MAX_PITCH_ERROR_RAD * RAD_TO_DEG,
            "heading_deg": check.MAX_HEADING_ERROR_RAD * RAD_TO_DEG,
            "speed_mps": check.MAX_SPEED_ERROR_MPS, "saturation_s": check.MAX_SURFACE_SATURATION_S,
            "attitude_settle_s": check.ATTITUDE_SETTLE_S, "heading_settle_s": check.HEADING_SETTLE_S,
            "speed_settle_s": check.SPEED_SETTLE_S,
            "speed_allowance_reference": check.SPEED_ALLOWANCE_REFERENCE,
            "duration_s": check.DEFAULT_DURATION_S}


class CheckResultsError(ValueError):
    """The results file is missing or unreadable (the message names it and what writes it)."""


def data_sha256(model: str) -> str:
    """SHA-256 (hex) of ``data/aircraft/<model>.toml``, the data a check was flown with."""
    import hashlib

    from aircraft.params import AIRCRAFT_DIR

    return hashlib.sha256((AIRCRAFT_DIR / f"{str(model).lower()}.toml").read_bytes()).hexdigest()


@lru_cache(maxsize=4)
def _read(path: str) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise CheckResultsError(f"{path}: cannot read the recorded inner-loop checks ({exc}); "
                                "python scripts/inner_loop_checks.py writes them") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("types"), dict):
        raise CheckResultsError(f"{path}: expected the recorded inner-loop checks (a 'types' table); "
                                "python scripts/inner_loop_checks.py writes them")
    return doc


def load_check_results(path: Path | str | None = None) -> dict:
    """The results file as a dict: ``{"limits": ..., "types": {model: {backend: {gains: entry}}}}``.

    Each entry is ``{"passed": bool, "status": str, "criteria": [Criterion.to_json(), ...],
    "speed_allowances_s": [...]}``.

    Parameters
    ----------
    path : path, optional, default :data:`CHECK_RESULTS_FILE`

    Raises
    ------
    CheckResultsError
        No results file, or not one (run ``python scripts/inner_loop_checks.py``).
    """
    return _read(str(Path(CHECK_RESULTS_FILE if path is None else path).resolve()))


def failed_criteria(model: str, gains: str = "rule", results: dict | None = None) -> dict[str, list[str]]:
    """What ``model`` failed with ``gains``, per backend (``{}``: cleared).

    A backend with no record counts as failed (``["not checked"]``), and so does a record flown
    with other data than today's data file (``["not checked with today's data file"]``).

    Parameters
    ----------
    model : str, a data-file name of data/aircraft
    gains : {"rule", "default"}
    results : dict, optional, :func:`load_check_results` (default: the shipped file)
    """
    if gains not in GAIN_SETS:
        raise ValueError(f"gains {gains!r}; expected one of {list(GAIN_SETS)}")
    res = load_check_results() if results is None else results
    by_backend = res.get("types", {}).get(str(model).lower(), {})
    out = {}
    sha = None
    for backend in BACKENDS:
        entry = by_backend.get(backend, {}).get(gains)
        if entry is not None and "data_sha256" in entry:
            sha = data_sha256(model) if sha is None else sha
        if entry is None:
            out[backend] = ["not checked"]
        elif "data_sha256" in entry and entry["data_sha256"] != sha:
            out[backend] = ["not checked with today's data file"]
        elif not entry["passed"]:
            out[backend] = [c["name"] for c in entry["criteria"] if not c["passed"]] or [entry["status"]]
    return out


def cleared_types(gains: str = "rule", results: dict | None = None) -> tuple[str, ...]:
    """The types that passed the check with ``gains`` on both backends, sorted."""
    res = load_check_results() if results is None else results
    return tuple(sorted(m for m in res.get("types", {}) if not failed_criteria(m, gains, res)))
