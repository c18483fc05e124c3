"""Campaign statistics (``campaign.json``): rates with exact intervals, quantiles, throughput.

Definitions (each group: the whole campaign, each variant, each sweep cell, each cell under
each variant):

* a run has *flown* when it has a minimum separation (status ``completed``, ``failed``,
  ``diverged`` or ``interrupted``); ``error`` and ``invalid`` rows have not, and are counted
  by status only;
* a flown run *collides* if any pair came closer than the scenario's ``[safety]`` collision
  radius at any time (continuous between recorded steps; the mission summary's ``collisions``
  list, ``runs.csv`` column ``collisions`` > 0); it has an *NMAC* or a *loss of separation*
  when ``runs.csv``'s ``nmacs`` or ``losses_of_separation`` is > 0 (the ``[safety]`` boxes);
* a flown run *completes* when its status is ``completed`` (the formation completed within
  the duration);
* rates are k / flown with the exact (Clopper-Pearson) two-sided interval at
  :data:`CONFIDENCE`: the ``beta`` quantiles that ``scipy.stats.binomtest(...).proportion_ci
  (method="exact")`` returns (Clopper & Pearson, Biometrika 26, 1934);
* quantiles (:data:`QUANTILES`, numpy's default linear interpolation) of the minimum
  separation over flown runs and of the time to complete over completed runs;
* variants run on the same draws, so they are also compared in pairs (:func:`paired`):
  the draws where only one of two variants collided, and the exact McNemar test on them
  (a two-sided binomial test of the discordant pairs at p = 1/2).
"""

from __future__ import annotations

import itertools
import math
from typing import Iterable, Mapping

import numpy as np
from scipy import stats as sps

from assembly.campaign.plan import REDRAW_REASONS
from assembly.campaign.spec import CampaignSpec
from assembly.campaign.table import parse_cell

__all__ = [
    "CONFIDENCE",
    "QUANTILES",
    "FLOWN_STATUSES",
    "clopper_pearson",
    "group_statistics",
    "redraw_statistics",
    "paired",
    "campaign_statistics",
    "collided",
    "number",
]

CONFIDENCE = 0.95
QUANTILES: dict[str, float] = {
    "min": 0.0,
    "p05": 0.05,
    "p25": 0.25,
    "median": 0.5,
    "p75": 0.75,
    "p95": 0.95,
    "max": 1.0,
}
FLOWN_STATUSES = ("completed", "failed", "diverged", "interrupted")


def number(row: Mapping, key: str) -> float | None:
    """A numeric cell of a row (text or number); None if empty or not a number."""
    v = row.get(key)
    v = parse_cell(v) if isinstance(v, str) else v
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def flown(row: Mapping) -> bool:
    return row.get("status") in FLOWN_STATUSES and number(row, "min_separation_m") is not None


def collided(row: Mapping) -> bool:
    return flown(row) and (number(row, "collisions") or 0) > 0


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """The exact two-sided interval of a binomial proportion k/n; None for n = 0."""
    if n == 0:
        return None
    ci = sps.binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def _rate(k: int, n: int) -> dict:
    ci = clopper_pearson(k, n)
    return {"runs": k, "of": n, "rate": (k / n) if n else None, "ci95": list(ci) if ci else None}


def _quantiles(values: list[float]) -> dict | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    return {name: float(np.quantile(a, q)) for name, q in QUANTILES.items()} | {"mean": float(a.mean())}


def group_statistics(rows: Iterable[Mapping]) -> dict:
    """Counts by status, collision, NMAC, loss-of-separation and completion rates, quantiles, for one
    group of rows."""
    rows = list(rows)
    status: dict[str, int] = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    fl = [r for r in rows if flown(r)]
    done = [r for r in fl if r["status"] == "completed"]
    return {
        "runs": len(rows),
        "status": dict(sorted(status.items())),
        "flown": len(fl),
        "collision": _rate(sum(1 for r in fl if collided(r)), len(fl)),
        "nmac": _rate(sum(1 for r in fl if (number(r, "nmacs") or 0) > 0), len(fl)),
        "loss_of_separation": _rate(sum(1 for r in fl if (number(r, "losses_of_separation") or 0) > 0),
                                    len(fl)),
        "completion": _rate(len(done), len(fl)),
        "min_separation_m": _quantiles([number(r, "min_separation_m") for r in fl]),
        "time_to_complete_s": _quantiles(
            [v for v in (number(r, "time_to_complete_s") for r in done) if v is not None]
        ),
    }


def redraw_statistics(rows: Iterable[Mapping]) -> dict:
    """The draws that were redrawn and why, counted once per draw (every cell and variant of a
    draw shares its attempts): ``{"draws": draws seen, "draws_redrawn": draws with at least one
    rejected attempt, "rejected_attempts": in all, "by_reason": {reason: rejected attempts}}``
    over :data:`assembly.campaign.plan.REDRAW_REASONS`."""
    first: dict[int, Mapping] = {}
    for r in rows:
        first.setdefault(int(number(r, "draw")), r)
    by_reason = dict.fromkeys(REDRAW_REASONS, 0)
    redrawn = 0
    for r in first.values():
        reasons = str(r.get("redraw_reasons") or "").split()
        redrawn += bool(reasons)
        for why in reasons:
            by_reason[why if why in by_reason else "other"] += 1
    return {"draws": len(first), "draws_redrawn": redrawn, "rejected_attempts": sum(by_reason.values()),
            "by_reason": by_reason}


def paired(rows: Iterable[Mapping], a: str, b: str) -> dict:
    """Variants ``a`` and ``b`` on the same draws (and cells): who collided, and McNemar's test."""
    by = {}
    for r in rows:
        by.setdefault((r["draw"], r["cell"]), {})[r["variant"]] = r
    pairs = [(d[a], d[b]) for d in by.values() if a in d and b in d and flown(d[a]) and flown(d[b])]
    both = sum(1 for x, y in pairs if collided(x) and collided(y))
    only_a = sum(1 for x, y in pairs if collided(x) and not collided(y))
    only_b = sum(1 for x, y in pairs if collided(y) and not collided(x))
    diff = [number(y, "min_separation_m") - number(x, "min_separation_m") for x, y in pairs]
    p = float(sps.binomtest(only_a, only_a + only_b, 0.5).pvalue) if only_a + only_b else None

    def delta(key):  # b - a where both have the value (e.g. both completed)
        d = [(number(y, key), number(x, key)) for x, y in pairs]
        return _quantiles([u - v for u, v in d if u is not None and v is not None])
    return {
        "variants": [a, b],
        "pairs": len(pairs),
        "both_collided": both,
        f"only_{a}_collided": only_a,
        f"only_{b}_collided": only_b,
        "neither_collided": len(pairs) - both - only_a - only_b,
        "mcnemar_exact_p": p,
        f"min_separation_m_{b}_minus_{a}": _quantiles(diff),
        f"time_to_complete_s_{b}_minus_{a}": delta("time_to_complete_s"),
        f"mean_distance_to_arrival_m_{b}_minus_{a}": delta("mean_distance_to_arrival_m"),
    }


def campaign_statistics(
    spec: CampaignSpec,
    rows: list[Mapping],
    *,
    flown_now: int,
    elapsed_s: float,
    interrupted: bool,
    total_runs: int,
    workers: int = 0,
) -> dict:
    """Everything ``campaign.json`` holds.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its name, files, settings and variants).
    rows : list of dict
        ``runs.csv`` rows (text or values), in run order.
    flown_now : int
        Runs finished by this session (throughput).
    elapsed_s : float
        Wall time of this session from the first submission, s.
    interrupted : bool
        The session was interrupted (the campaign is then not complete).
    total_runs : int
        Runs the campaign has in all.
    workers : int
        Worker processes of this session.
    """
    variants = [v.name for v in spec.variants]
    out = {
        "campaign": spec.name,
        "spec": spec.shown_path(),
        "base_scenario": spec.shown_path("base"),
        "backend": spec.settings.backend,
        "seed": spec.settings.seed,
        "duration_s": spec.duration_s,
        "collision_radius_m": spec.collision_radius_m,
        "runs_per_cell": spec.runs,
        "total_runs": total_runs,
        "finished_runs": len(rows),
        "complete": len(rows) == total_runs and not interrupted,
        "interrupted": interrupted,
        "confidence": CONFIDENCE,
        "throughput": {
            "runs": flown_now,
            "elapsed_s": elapsed_s,
            "workers": workers,
            "runs_per_minute": 60.0 * flown_now / elapsed_s if elapsed_s > 0 and flown_now else None,
        },
        "redraws": redraw_statistics(rows),
        "all": group_statistics(rows),
        "variants": {v: group_statistics(r for r in rows if r["variant"] == v) for v in variants},
    }
    if len(variants) > 1:
        out["paired"] = [paired(rows, a, b) for a, b in itertools.combinations(variants, 2)]
    if spec.sweep is not None:
        cells = []
        for c, cell in enumerate(spec.cells()):
            sel = [r for r in rows if int(number(r, "cell")) == c]
            cells.append(
                {
                    "cell": c,
                    "values": cell,
                    "all": group_statistics(sel),
                    "variants": {v: group_statistics(r for r in sel if r["variant"] == v) for v in variants},
                }
            )
        out["sweep"] = {"keys": list(spec.sweep.keys), "cells": cells}
    return _finite(out)


def _finite(v):
    """NaN and infinities as None (strict JSON)."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
