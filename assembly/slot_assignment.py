"""Tight slots re-assigned by position when the tight phase starts (``[formation] tight_slots =
"positions"``, docs/model.md §9.3).

The paper gives each aircraft the tight offset of the assembly point it was allocated (Section
3.5: loose point k compresses to tight slot k). After a long accompanying phase the aircraft need
not be near their loose slots: the accompanying law settles the speeds, not the positions. An
aircraft ahead of the one whose slot is ahead of its own must then pass it, and in the tight
phase the consensus law's pull and the potential field's push along the line between them can
hold each other (a deadlock: speeds agreed, slot errors of hundreds of metres).

With ``"positions"`` the members' tight slots are re-assigned once, at the moment the first of
them enters TIGHT, to minimise the sum of squared distances between where each aircraft is and
where its slot is, both about their centroids in the track frame (so the assignment does not
depend on where the formation is, only on its shape): a linear assignment problem
(``scipy.optimize.linear_sum_assignment``). The positions are the table of the aircraft whose
TIGHT report the others adopt (docs/model.md §13): the new slots travel with that report, and an
aircraft uses its tight slot only once it is in TIGHT.
"""
from __future__ import annotations

import numpy as np

from assembly.consensus import TrackFrame, to_track

__all__ = ["SLOT_RULES", "assign_slots"]

SLOT_RULES = ("allocated", "positions")


def assign_slots(positions_m: np.ndarray, offsets_m: np.ndarray, frame: TrackFrame) -> np.ndarray:
    """The slot of each aircraft that minimises the total squared distance to the slots.

    Parameters
    ----------
    positions_m : (M, 3) [north, east, up] positions of the members (m)
    offsets_m : (M, 3) their present tight offsets [forward, right, up] (m), one per member
    frame : TrackFrame, the formation's track frame

    Returns
    -------
    (M,) int: member a takes the offset row ``perm[a]``; the identity when the present slots are
    already the best (ties keep the present slot: the cost of the present assignment is compared
    first).
    """
    from scipy.optimize import linear_sum_assignment  # scipy.optimize: 0.25 s to import, only when used

    q = to_track(np.asarray(positions_m, dtype=float), frame)
    o = np.asarray(offsets_m, dtype=float)
    q = q - q.mean(axis=0)
    o = o - o.mean(axis=0)
    cost = np.sum((q[:, None, :] - o[None, :, :]) ** 2, axis=-1)
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(len(rows), dtype=int)
    perm[rows] = cols
    identity = np.arange(len(rows))
    if cost[identity, identity].sum() <= cost[identity, perm].sum():
        return identity
    return perm
