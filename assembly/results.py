"""The Python API of a mission run: :func:`run_mission` returns a :class:`MissionResult`.

For notebooks and scripts. The result's trajectories, topology and events are pandas
DataFrames with the columns of the files ``python -m assembly.run`` writes (docs/outputs.md),
after the pattern of python-control's ``TimeResponseData.to_pandas()``; ``summary`` is the
dict of ``summary.json``.

Example
-------
>>> from assembly import run_mission
>>> res = run_mission("paper", fdm="analytic", duration_s=60.0)
>>> res.summary["status"], len(res.trajectory)
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

__all__ = ["MissionResult", "run_mission"]


@dataclass(frozen=True)
class MissionResult:
    """What one run produced.

    Attributes
    ----------
    summary : dict
        The run's summary (``summary.json``): status, reason, separation, final formation, ...
    trajectory : pandas.DataFrame
        One row per aircraft per guidance step (``trajectory.csv`` columns).
    topology : pandas.DataFrame
        The topology log (``topology.csv`` columns).
    events : pandas.DataFrame
        ``t, aircraft, event, detail``.
    out_dir : Path or None
        Where the files were written (None: nothing was written).
    """

    summary: dict
    trajectory: Any
    topology: Any
    events: Any
    out_dir: Path | None

    @property
    def status(self) -> str:
        return self.summary["status"]


def run_mission(scenario="paper", fdm: str = "analytic", *, duration_s: float | None = None,
                seed: int | None = None, out_dir: str | Path | None = None, plots: bool = False,
                overrides: Mapping[str, Any] | None = None, **options) -> MissionResult:
    """Fly one mission and return its results.

    Parameters
    ----------
    scenario : str, Path or assembly.scenario.Scenario
        A scenario name in ``data/scenarios``, a TOML path, or a loaded scenario.
    fdm : {"analytic", "jsbsim"}
    duration_s, seed : optional
        Override the scenario's simulated time (s) and seed.
    out_dir : path, optional
        Also write the usual files there (None: nothing is written).
    plots : bool
        Draw the figures (only with ``out_dir``).
    overrides : {dotted key: value}, optional
        Scenario values to change before validation (``{"apf.b": 2e5}``).
    **options
        Other :class:`assembly.mission.MissionOptions` fields (``topology``, ``disturbance``,
        ``eso``, ``method``).

    Returns
    -------
    MissionResult

    Raises
    ------
    assembly.scenario.ScenarioError
        For a bad scenario or override (the message names the file and key).
    """
    from assembly.loss import PHASE_NAMES  # the phases and REMOVED / LEFT_FORMATION after a fault
    from assembly.mission import Mission, MissionOptions
    from assembly.scenario import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, overrides)
    if isinstance(scenario, Scenario) and overrides:
        from assembly.scenario import apply_overrides, scenario_from_document

        sc = scenario_from_document(apply_overrides(sc.document, overrides), sc.path)
    opt = MissionOptions(fdm=fdm, duration_s=sc.duration_s if duration_s is None else float(duration_s),
                         seed=sc.seed if seed is None else int(seed), plots=plots and out_dir is not None,
                         topology=options.pop("topology", sc.topology_mode), **options)
    mission = Mission(sc, opt)
    summary = mission.run(None if out_dir is None else Path(out_dir))
    rec = mission.recorder
    return MissionResult(
        summary=summary, trajectory=rec.trajectory_frame(PHASE_NAMES), topology=rec.topology_frame(),
        events=rec.events_frame(), out_dir=None if out_dir is None else Path(out_dir))
