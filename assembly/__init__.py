"""The guidance layer of the paper (Section 3): scenario, topology, potential field,
assembly points, position allocation, Dubins planning, path following and the mission.

Everything is SI and radians; x north, y east, h up; heading psi measured from +x (north)
towards +y (east), so a right (starboard) turn has psi increasing.

The public API for scripts and notebooks (imported on first use, so ``python -m
assembly.run`` starts without loading numba or the FDMs):

* :func:`run_mission` -> :class:`MissionResult` (DataFrames of the trajectory, topology and
  events, and the summary);
* :func:`load_scenario`, :class:`Scenario`, :class:`ScenarioError`.
"""
from __future__ import annotations

from simbase.kernel_cache import refresh_once as _refresh_kernel_cache

_refresh_kernel_cache()  # numba's cache in step with the sources, before any kernel loads

__all__ = ["run_mission", "MissionResult", "load_scenario", "Scenario", "ScenarioError"]

_WHERE = {"run_mission": "assembly.results", "MissionResult": "assembly.results",
          "load_scenario": "assembly.scenario", "Scenario": "assembly.scenario",
          "ScenarioError": "assembly.scenario"}


def __getattr__(name: str):
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'assembly' has no attribute {name!r}")
