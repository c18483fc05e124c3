"""Re-allocation after a loss: the survivors' slots and new points for those still en route.

Slot rule ``"remove"`` (``[loss] slot_rule``, :func:`survivor_slots`): every survivor keeps
its assembly point and its slot of the loose and tight formations (the leader keeps the
leader's slot), the lost aircraft's slots are removed, and the formation is re-centred on the
survivors: the tight laws centre the offsets on the aircraft that fly them
(:func:`assembly.consensus.tight_commands`), so the survivors' formation centre follows the
track A -> B.

En route (:func:`reallocate_en_route`): the survivors still flying to their points (phase
POINT_ASSEMBLY) may swap those points. The allocation of Section 3.3 is run again (the
``[allocation]`` method, paper or optimal, with its crossing rule) from where they are now,
over the points they hold, with the ``[allocation] fixed`` aircraft kept on their fixed points.
Its new Dubins paths are taken only if

* they shorten the remaining paths by more than the hysteresis: the gain (the present
  remaining lengths minus the new path lengths, summed, or the largest of each for the
  optimal method's ``objective = "max"``) exceeds both ``reassign_min_gain_m`` and
  ``reassign_min_gain_fraction`` times the present value, and
* the new plan has no crossing between two non-fixed aircraft (the allocation's own check).

Otherwise everyone keeps the path being flown.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from assembly.allocation import AllocationParams, AllocationResult, allocate

__all__ = ["ReallocationDecision", "survivor_slots", "fixed_for", "reallocate_en_route"]


class ReallocationDecision(NamedTuple):
    """What :func:`reallocate_en_route` decided.

    Attributes
    ----------
    aircraft : (E,) int, the 0-based en-route aircraft considered
    reassigned : bool, the new plan is taken
    assignment : (E,) int, the 0-based point of each of them afterwards
    result : AllocationResult or None (no allocation run: fewer than one aircraft)
    present_m, new_m : float, the objective of the present remaining paths and of the new plan, m
    gain_m, threshold_m : float, present - new and the hysteresis threshold, m
    reason : str, one line for the event log
    """

    aircraft: np.ndarray
    reassigned: bool
    assignment: np.ndarray
    result: AllocationResult | None
    present_m: float
    new_m: float
    gain_m: float
    threshold_m: float
    reason: str


def survivor_slots(assignment: np.ndarray, survivors: np.ndarray, rule: str = "remove") -> np.ndarray:
    """The survivors' points (slots) under the slot rule, (N,) int (rows of the others unchanged).

    ``"remove"``: each survivor keeps its point (module docstring).
    """
    a = np.asarray(assignment, dtype=int).copy()
    if rule != "remove":
        raise ValueError(f"survivor_slots rule = {rule!r}; expected 'remove'")
    if np.shape(survivors) != a.shape:
        raise ValueError(f"survivor_slots: survivors of shape {np.shape(survivors)} for {a.size} aircraft")
    return a


def fixed_for(fixed: dict, aircraft: np.ndarray, points: np.ndarray) -> dict:
    """``[allocation] fixed`` ({aircraft: point}, 1-based, of the whole fleet) restricted to a
    sub-problem: the fixed aircraft among ``aircraft`` (0-based) whose fixed point is among
    ``points`` (0-based), renumbered 1-based within the sub-problem."""
    ac = [int(a) for a in aircraft]
    pts = [int(p) for p in points]
    out = {}
    for a, p in dict(fixed).items():
        if a - 1 in ac and p - 1 in pts:
            out[ac.index(a - 1) + 1] = pts.index(p - 1) + 1
    return out


def reallocate_en_route(
    aircraft,
    positions_m,
    yaw_rad,
    points_m,
    point_ids,
    remaining_m,
    goal_heading_rad: float,
    radius_m: float,
    max_climb_angle_rad: float,
    params: AllocationParams,
    min_gain_m: float,
    min_gain_fraction: float,
) -> ReallocationDecision:
    """Re-run the allocation for the en-route survivors, with hysteresis (module docstring).

    Parameters
    ----------
    aircraft : (E,) int, 0-based aircraft numbers (messages and the fixed aircraft)
    positions_m, yaw_rad : (E, 3) m and (E,) rad, where they are now
    points_m : (E, 3) m, the points they hold
    point_ids : (E,) int, 0-based point numbers (aircraft k holds point_ids[k] now)
    remaining_m : (E,) m, what is left of the paths they fly
    goal_heading_rad, radius_m, max_climb_angle_rad : the Dubins planning (Section 3.3)
    params : AllocationParams (method, objective, fixed of the whole fleet, crossing rule)
    min_gain_m, min_gain_fraction : the hysteresis

    Returns
    -------
    ReallocationDecision
    """
    ac = np.asarray(aircraft, dtype=int)
    ids = np.asarray(point_ids, dtype=int)
    L = np.maximum(np.asarray(remaining_m, dtype=float), 0.0)
    if ac.size == 0:
        return ReallocationDecision(ac, False, ids, None, 0.0, 0.0, 0.0, 0.0, "nobody en route")
    sub = params.replace(fixed=fixed_for(params.fixed, ac, ids))
    res = allocate(
        np.asarray(positions_m, dtype=float),
        np.asarray(yaw_rad, dtype=float),
        np.asarray(points_m, dtype=float),
        goal_heading_rad,
        radius_m,
        max_climb_angle_rad,
        sub,
    )
    use_max = params.method == "optimal" and params.objective == "max"
    new_L = res.lengths_m
    present = float(L.max() if use_max else L.sum())
    new = float(new_L.max() if use_max else new_L.sum())
    gain = present - new
    threshold = max(float(min_gain_m), float(min_gain_fraction) * present)
    what = "largest remaining path" if use_max else "remaining paths"
    new_ids = ids[res.assignment]
    def kept(reason: str) -> ReallocationDecision:
        return ReallocationDecision(ac, False, ids, res, present, new, gain, threshold, f"kept: {reason}")

    if not res.feasible:
        return kept(f"the new plan has {len(res.conflicts)} crossing(s) of non-fixed paths")
    if not gain > threshold:
        change = f"shorten by {gain:.0f} m" if gain >= 0.0 else f"lengthen by {-gain:.0f} m"
        return kept(f"the {what} would {change}, not more than the hysteresis {threshold:.0f} m")
    moves = ", ".join(f"U{a + 1}->M{p + 1}" for a, p in zip(ac, new_ids))
    return ReallocationDecision(
        ac,
        True,
        new_ids,
        res,
        present,
        new,
        gain,
        threshold,
        f"new paths {moves}: the {what} shorten by {gain:.0f} m (> {threshold:.0f} m)",
    )
