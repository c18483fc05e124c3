"""The coordination table: what each aircraft reports of itself and has heard of the others.

Every guidance step each aircraft writes its own entry and sends its whole table with its
state message (the same packet, so the same loss, delay, jitter and outages, docs/model.md
"Onboard autonomy"). A receiver keeps, for every aircraft k, the newest entry of k that has
reached it by any path: directly from k, or relayed in the table of an aircraft that had it
(flooding along whatever links deliver). A report received in a step leaves in the relay's
packet of the next step (store and forward at the guidance rate), so an entry reaches an
aircraft h hops away after the delays of h links and h - 1 steps, and each link may lose it.

Array layout: ``table (N, N, COORD.size)``; ``table[i, k]`` is what aircraft i knows of
aircraft k, ``table[i, i]`` its own entry (written each step from its own state). The entry
fields (:data:`COORD`):

=================  =======  ====================================================================
field              unit     meaning
=================  =======  ====================================================================
stamp_s            s        when k wrote the entry (-inf: nothing heard of k)
arrival_s          s        when k arrived at its assembly point (NaN: not yet)
phase              1        k's phase (:class:`assembly.phases.Phase`)
remaining_m        m        k's remaining Dubins path length (for the coordinated arrival)
tight_start_s      s        when k started the compression (TIGHT; NaN: not yet)
position_m         m (3)    k's position x north, y east, h up
velocity_mps       m/s (3)  k's velocity vector (:func:`assembly.onboard.navigation.velocity`)
speed_mps          m/s      k's speed V (the settle and completion tests)
segment_kind ...   (8)      k's flight intent: its path segment and planned altitude
                            (:data:`assembly.onboard.intent.INTENT`; NaN: none stated)
=================  =======  ====================================================================

An entry is 20 float64 values, 160 bytes; a table is 160 N bytes.

Merging keeps the newest stamp (:func:`merge`): an older report never overwrites a newer one,
so a table converges to the newest that can have arrived, whatever the order of delivery.
Every function has a numpy reference and a numba twin (``method=``).
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from aircraft import S
from assembly.onboard.intent import INTENT
from assembly.onboard.navigation import velocity
from simbase.layout import Layout

__all__ = ["COORD", "ENTRY_BYTES", "Inbox", "empty_table", "write_own", "broadcast_inbox", "merge",
           "merge_kernel", "entry_ages", "believed_positions", "believed_arrived"]

COORD = Layout("coordination entry", [
    ("stamp_s", 1), ("arrival_s", 1), ("phase", 1), ("remaining_m", 1), ("tight_start_s", 1),
    ("position_m", 3), ("velocity_mps", 3), ("speed_mps", 1),
    *((name, INTENT.slice(name).stop - INTENT.slice(name).start) for name in INTENT.names),
])
ENTRY_BYTES = 8 * COORD.size  # float64 fields
_STAMP, _ARR, _PHASE, _REM, _TSTART = (COORD.stamp_s, COORD.arrival_s, COORD.phase, COORD.remaining_m,
                                       COORD.tight_start_s)
_POS, _VEL, _SPEED = COORD.position_m, COORD.velocity_mps, COORD.speed_mps
_F = COORD.size


class Inbox(NamedTuple):
    """The coordination tables that reached each aircraft in one guidance step.

    ``tables`` (H, N, N, COORD.size): the tables the aircraft sent at the last H steps (a ring;
    ``tables[s, j]`` is aircraft j's table of ring slot s). ``slot`` (N, N) int64: ``slot[i, j]``
    is the ring slot of the message from j that reached i in this step, -1 if none did.
    ``broadcast``: every aircraft received every other's table of this step (a perfect network);
    ``tables`` then holds that one step and ``slot`` is not read.
    """

    tables: np.ndarray
    slot: np.ndarray
    broadcast: bool


def empty_table(n: int) -> np.ndarray:
    """(N, N, COORD.size): nothing heard of anybody (stamp -inf, NaN fields, phase 0)."""
    T = np.full((n, n, _F), np.nan)
    T[:, :, _STAMP] = -np.inf
    T[:, :, _PHASE] = 0.0
    return T


def write_own(table: np.ndarray, t_s: float, X_own: np.ndarray, phase: np.ndarray, arrival_s: np.ndarray,
              remaining_m: np.ndarray, tight_start_s: np.ndarray) -> None:
    """Write every aircraft's own entry ``table[i, i]`` at time ``t_s`` (in place).

    Parameters
    ----------
    table : (N, N, COORD.size)
    t_s : float, s
    X_own : (N, 12) own navigation states (row i: aircraft i's)
    phase : (N,) int, own phases
    arrival_s : (N,) s, own arrival times (NaN: not arrived)
    remaining_m : (N,) m, own remaining path lengths
    tight_start_s : (N,) s, own compression starts (NaN: not in TIGHT)
    """
    d = np.arange(table.shape[0])
    own = table[d, d]
    own[:, _STAMP] = t_s
    own[:, _ARR] = arrival_s
    own[:, _PHASE] = phase
    own[:, _REM] = remaining_m
    own[:, _TSTART] = tight_start_s
    own[:, _POS:_POS + 3] = X_own[:, S.x:S.h + 1]
    own[:, _VEL:_VEL + 3] = velocity(X_own)
    own[:, _SPEED] = X_own[:, S.V]
    table[d, d] = own


def broadcast_inbox(table: np.ndarray) -> Inbox:
    """The inbox of a perfect network: every aircraft receives every table sent this step."""
    n = table.shape[0]
    return Inbox(table[None], np.zeros((n, n), dtype=np.int64), True)


def merge(table: np.ndarray, inbox: Inbox, method: str = "numba") -> None:
    """Merge the received tables into ``table`` (in place): for every (i, k), the newest entry.

    Parameters
    ----------
    table : (N, N, COORD.size), each aircraft's table after it wrote its own entry
    inbox : Inbox of this step
    method : {"numba", "numpy"}
    """
    if inbox.broadcast:  # everyone's own entry of this step is the newest there is
        d = np.arange(table.shape[0])
        table[:] = inbox.tables[0][d, d][None, :, :]
        return
    if method == "numba":
        merge_kernel(table, inbox.tables, inbox.slot)
        return
    if method != "numpy":
        raise ValueError(f"merge method = {method!r}; expected 'numba' or 'numpy'")
    n = table.shape[0]
    for i in range(n):
        for j in np.flatnonzero(inbox.slot[i] >= 0):
            if j == i:
                continue
            got = inbox.tables[inbox.slot[i, j], j]  # (N, F): j's table as sent
            newer = got[:, _STAMP] > table[i, :, _STAMP]
            table[i, newer] = got[newer]


@numba.njit(cache=True)
def merge_kernel(table, tables, slot):
    """numba twin of :func:`merge` (the general path)."""
    n = table.shape[0]
    for i in range(n):
        for j in range(n):
            s = slot[i, j]
            if s < 0 or j == i:
                continue
            for k in range(n):
                if tables[s, j, k, _STAMP] > table[i, k, _STAMP]:
                    for f in range(_F):
                        table[i, k, f] = tables[s, j, k, f]


def entry_ages(table: np.ndarray, t_s: float) -> np.ndarray:
    """(N, N) s: the age of every entry at ``t_s`` (inf for nothing heard)."""
    return t_s - table[:, :, _STAMP]


def believed_positions(table: np.ndarray, t_s: float) -> np.ndarray:
    """(N, N, 3) m: every entry's position dead-reckoned to ``t_s`` along its velocity.

    An entry of age 0 is its position exactly (no arithmetic on it); NaN where nothing is heard.
    """
    age = entry_ages(table, t_s)
    P = table[:, :, _POS:_POS + 3]
    old = age > 0.0
    if not old.any():
        return P.copy()
    return np.where(old[:, :, None], P + np.where(old, age, 0.0)[:, :, None] * table[:, :, _VEL:_VEL + 3], P)


def believed_arrived(table: np.ndarray) -> np.ndarray:
    """(N, N) bool: ``[i, k]`` aircraft i knows that aircraft k has arrived."""
    return np.isfinite(table[:, :, _ARR])
