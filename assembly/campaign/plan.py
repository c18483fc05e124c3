"""The plan of a campaign: every run's draws, settings and resolved scenario file.

Runs are numbered draw-major: run ``r * (cells * variants) + c * variants + v`` is draw r
in sweep cell c under variant v, so a campaign extended to more runs keeps its run numbers
and every prefix holds whole draws (each variant and cell alike).

Each run's scenario is the base scenario with, in this order, ``[scenario]`` name, seed
(the run's mission seed) and duration, the cell's values, the variant's settings and the
draws. That document, written with ``tomli_w``, is the run's ``scenario.toml``: flying it
with ``python -m assembly.run --scenario FILE --seed SEED --fdm BACKEND`` replays the run.

Invalid draws: a draw that makes the scenario invalid under ANY cell or variant (a start
speed outside [V_min, V_max], two aircraft closer than z_min, an altitude outside the
aircraft data, ...) is redrawn whole, with the next ``attempt`` of every value's stream
(:func:`assembly.campaign.draws.value_rng`), at most ``[campaign] max_redraws`` times. The
accepted draws are thus the dispersion conditioned on a valid scenario (rejection
sampling), identical across cells and variants; ``runs.csv`` records the number of
redraws and, in ``redraw_reasons``, why each rejected attempt was rejected
(:data:`REDRAW_REASONS`: ``start_too_close``, two starts within the ``[safety]`` collision
radius; ``start_conflict``, two start states that would pass within it inside ``[aircraft]
start_conflict_horizon_s``; ``start_outside_limits``, a start speed outside [V_min, V_max] or a
start altitude outside the aircraft data's envelope; ``other``, any other rule of the scenario). A
draw still invalid after the last attempt is recorded as status ``invalid``
with the scenario's error as its reason, and is not flown.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from assembly.campaign import adapter, draws
from assembly.campaign.spec import CampaignSpec
from assembly.scenario import START_CONFLICT, START_OUTSIDE_LIMITS, START_TOO_CLOSE

__all__ = ["PlannedRun", "REDRAW_REASONS", "build_plan", "run_folder_name", "plan_columns", "redraw_reason"]

REDRAW_REASONS = (START_TOO_CLOSE, START_CONFLICT, START_OUTSIDE_LIMITS, "other")


def redraw_reason(exc: Exception) -> str:
    """The :data:`REDRAW_REASONS` entry of a rejected draw's scenario error."""
    kind = getattr(exc, "kind", "")
    return kind if kind in REDRAW_REASONS else "other"


@dataclass(frozen=True)
class PlannedRun:
    """One run of the plan (everything but its outcome)."""

    run: int
    draw: int
    cell: int
    cell_values: dict
    variant: str
    seed: int
    redraws: int
    redraw_reasons: tuple = ()  # why each rejected attempt was rejected (REDRAW_REASONS)
    values: dict = field(default_factory=dict)  # column -> drawn value
    scenario_toml: str = ""
    invalid_reason: str = ""  # non-empty: no valid draw, the run is not flown

    @property
    def valid(self) -> bool:
        return not self.invalid_reason


def run_folder_name(run: int, total: int) -> str:
    """``0007``: the run's folder under ``OUT/runs`` (at least four digits)."""
    return f"{run:0{max(4, len(str(max(total - 1, 0))))}d}"


def plan_columns(spec: CampaignSpec) -> list[str]:
    """The leading ``runs.csv`` columns a plan fills (before the metrics)."""
    sweep = list(spec.sweep.keys) if spec.sweep is not None else []
    return ["run", "draw", "cell", *sweep, "variant", "seed", "redraws", "redraw_reasons",
            *[t.column for t in spec.targets]]


def _header(spec: CampaignSpec, run: int, draw: int, variant: str, cell: dict) -> str:
    where = ", ".join(f"{k} = {v!r}" for k, v in cell.items())
    return (
        f"# Campaign {spec.name!r}, run {run} (draw {draw}, variant {variant!r}"
        + (f", cell {where}" if where else "")
        + f"): {spec.base_path.name} with its draws made concrete.\n"
        f"# Replay: python -m assembly.run --scenario THIS_FILE --seed SEED --fdm {spec.settings.backend}\n"
    )


def build_plan(spec: CampaignSpec, scenario_dir: Path | None = None) -> list[PlannedRun]:
    """Every run of ``spec`` in run order.

    Parameters
    ----------
    spec : CampaignSpec
    scenario_dir : Path, optional
        Where the runs' scenario files go (``OUT/runs``); used for the validation messages.
    """
    cells = spec.cells()
    variants = spec.variants
    per_draw = len(cells) * len(variants)
    total = spec.runs * per_draw
    seqs = draws.run_seed_sequences(spec.settings.seed, spec.runs)
    out: list[PlannedRun] = []
    for r, ss in enumerate(seqs):
        seed = draws.mission_seed(ss)
        fixed = {
            "scenario.name": spec.base_name,
            "scenario.seed": seed,
            "scenario.duration_s": spec.duration_s,
        }
        docs: dict[tuple[int, int], dict] = {}
        reason = ""
        values: dict[str, Any] = {}
        attempt = 0
        rejected: list[str] = []
        for attempt in range(spec.settings.max_redraws + 1):
            drawn = draws.draw_values(spec, ss, attempt)
            values = {col: v for col, (_, v) in drawn.items()}
            overrides = {key: v for key, v in drawn.values()}
            docs, reason = {}, ""
            for c, cell in enumerate(cells):
                for v, variant in enumerate(variants):
                    run = r * per_draw + c * len(variants) + v
                    path = _scenario_path(scenario_dir, run, total)
                    try:
                        doc, _ = adapter.resolve(
                            spec.base_document,
                            {**fixed, **cell, **variant.overrides, **overrides},
                            where=str(path),
                            path=path,
                        )
                    except adapter.ScenarioError as exc:
                        reason = f"no valid draw in {attempt + 1} attempts: {exc}"
                        rejected.append(redraw_reason(exc))
                        break
                    docs[(c, v)] = doc
                if reason:
                    break
            if not reason:
                break
        for c, cell in enumerate(cells):
            for v, variant in enumerate(variants):
                run = r * per_draw + c * len(variants) + v
                doc = docs.get((c, v))
                text = (
                    _header(spec, run, r, variant.name, cell) + tomli_w.dumps(doc) if doc is not None else ""
                )
                out.append(
                    PlannedRun(
                        run=run,
                        draw=r,
                        cell=c,
                        cell_values=dict(cell),
                        variant=variant.name,
                        seed=seed,
                        redraws=attempt,
                        redraw_reasons=tuple(rejected),
                        values=dict(values),
                        scenario_toml=text,
                        invalid_reason=reason,
                    )
                )
    return out


def _scenario_path(scenario_dir: Path | None, run: int, total: int) -> Path:
    name = f"{run_folder_name(run, total)}/scenario.toml"
    return (scenario_dir / name) if scenario_dir is not None else Path(name)
