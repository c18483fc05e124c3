"""The environment's safety measure of one step: closest approaches, collisions, losses of separation.

Between the observation before a step (t) and after it (t + dt) every aircraft is taken on
the straight segment between its two sampled true positions, as the mission's own record
measures separation (:mod:`assembly.separation`, docs/model.md §12): per pair, the closest
approach on the segment, a collision where it is below ``[safety] collision_radius_m``, and a
loss of separation where the pair is inside the box ``separation_horizontal_m`` x
``separation_vertical_m`` at some instant of it. Aircraft no longer in the simulation (a
``[[faults]]`` loss) count nothing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from assembly.separation import box_interval, segment_closest_approach

__all__ = ["StepSeparation", "step_separation"]


@dataclass(frozen=True)
class StepSeparation:
    """The pairs' separation over one step (module docstring).

    Attributes
    ----------
    distance_m : (N, N) m, each pair's closest approach over the step (inf on the diagonal
        and for an aircraft not in the simulation)
    collision : (N, N) bool, closer than ``collision_radius_m`` (symmetric)
    loss_of_separation : (N, N) bool, inside the loss-of-separation box (symmetric)
    """

    distance_m: np.ndarray
    collision: np.ndarray
    loss_of_separation: np.ndarray

    def nearest_m(self) -> np.ndarray:
        """(N,) m, each aircraft's closest approach to any other (inf: nobody else)."""
        return self.distance_m.min(axis=1) if self.distance_m.size else np.zeros(0)


def step_separation(P0: np.ndarray, P1: np.ndarray, present: np.ndarray, safety) -> StepSeparation:
    """The separation of every pair over the step from ``P0`` to ``P1`` (module docstring).

    Parameters
    ----------
    P0, P1 : (N, 3) m, the true positions [north, east, up] before and after the step (equal:
        the instant ``P1``)
    present : (N,) bool, the aircraft in the simulation
    safety : assembly.separation.SafetyParams, ``[safety]``

    Returns
    -------
    StepSeparation
    """
    r0 = P0[None, :, :] - P0[:, None, :]
    r1 = P1[None, :, :] - P1[:, None, :]
    _, d = segment_closest_approach(r0, r1)
    lo, hi = box_interval(r0, r1, safety.separation_horizontal_m, safety.separation_vertical_m)
    pair = np.outer(present, present)
    np.fill_diagonal(pair, False)
    d = np.where(pair, d, np.inf)
    return StepSeparation(d, d < safety.collision_radius_m, pair & (hi > lo))
