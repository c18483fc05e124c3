"""The environment's observation and action spaces: layout, units, encoding (docs/laws.md §8).

An agent's observation is a flat float64 vector built from exactly what its onboard law is
handed (:class:`assembly.onboard.law.OwnState` and :class:`assembly.onboard.law.Inbox`,
docs/laws.md §2.2-2.3): first its own block (:class:`Own`, ``OWN_SIZE`` values), then one
block per other aircraft (:class:`Other`, ``OTHER_SIZE`` values) in increasing aircraft order
without itself (:meth:`ObservationLayout.others`). SI units, radians, the world frame
[north, east, up]:

=========================  ======  =============================================================
own block                  unit    meaning
=========================  ======  =============================================================
``NORTH, EAST, UP``        m       its position
``V``                      m/s     its speed (in wind: over the ground)
``PSI``                    rad     heading (in wind: course), wrapped to [-pi, pi)
``GAMMA, PHI, THETA``      rad     flight-path angle, bank, pitch
``PHASE``                  1       its phase, 0 STANDBY ... 5 COMPLETE (``assembly.phases.Phase``)
``POINT_NORTH .. UP``      m       its allocated assembly point minus its position (0 before)
``ASSIGNED``               1       1 once its point is allocated (``OwnState.slot >= 0``), else 0
=========================  ======  =============================================================

=========================  ======  =============================================================
other block (aircraft k)   unit    meaning
=========================  ======  =============================================================
``REL_NORTH .. REL_UP``    m       k's reported position minus its own (``Report.position_m``)
``V_NORTH .. V_UP``        m/s     k's reported velocity
``AGE``                    s       the report's age (``Report.age_s``); the position dead-reckons
                                   as ``rel + AGE * v``
``HEARD``                  1       1 once an entry of k is in its coordination table, else 0 (and
                                   every other value of the block 0)
=========================  ======  =============================================================

The action is the four inner-loop commands ``[V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd
rad]`` of docs/laws.md §2.5, in a Box of ``[V_min, V_max]``, ``+-bank_limit``,
``+-PITCH_LIMIT_RAD`` and [-pi, pi]. :func:`checked_action` clips the first three to the box
(``"clip"``) or refuses a value outside it (``"reject"``); ``psi_cmd`` is an angle: any finite
value is flown as given (the inner loop wraps it) and NaN means no heading hold (bank only).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property

import numpy as np
from gymnasium import spaces

from assembly.onboard.coordination import COORD

__all__ = ["Own", "Other", "OWN_SIZE", "OTHER_SIZE", "ACTION_NAMES", "ACTION_MODES", "ObservationLayout",
           "observation_space", "action_space", "encode", "checked_action"]

_TWO_PI = 2.0 * math.pi
_STAMP, _POS, _VEL = COORD.stamp_s, COORD.position_m, COORD.velocity_mps  # columns of a table row


class Own(IntEnum):
    """Indices of the own block of an observation (module docstring)."""

    NORTH = 0
    EAST = 1
    UP = 2
    V = 3
    PSI = 4
    GAMMA = 5
    PHI = 6
    THETA = 7
    PHASE = 8
    POINT_NORTH = 9
    POINT_EAST = 10
    POINT_UP = 11
    ASSIGNED = 12


class Other(IntEnum):
    """Indices inside one other aircraft's block of an observation (module docstring)."""

    REL_NORTH = 0
    REL_EAST = 1
    REL_UP = 2
    V_NORTH = 3
    V_EAST = 4
    V_UP = 5
    AGE = 6
    HEARD = 7


OWN_SIZE = len(Own)
OTHER_SIZE = len(Other)
ACTION_NAMES = ("V_cmd_mps", "phi_cmd_rad", "theta_cmd_rad", "psi_cmd_rad")  # assembly.recorder.CMD_NAMES
ACTION_MODES = ("clip", "reject")
_OWN_UNITS = ("m", "m", "m", "m/s", "rad", "rad", "rad", "rad", "1", "m", "m", "m", "1")
_OTHER_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "s", "1")


@dataclass(frozen=True)
class ObservationLayout:
    """Where each value of an N-aircraft fleet's observation vector is (module docstring).

    Parameters
    ----------
    n : int, the fleet size (>= 1)
    """

    n: int

    @property
    def size(self) -> int:
        """The length of one observation: ``OWN_SIZE + (n - 1) OTHER_SIZE``."""
        return OWN_SIZE + (self.n - 1) * OTHER_SIZE

    def others(self, i: int) -> tuple[int, ...]:
        """The 0-based aircraft of aircraft ``i``'s other blocks, in block order.

        Parameters
        ----------
        i : int, the observing aircraft (0-based)
        """
        return tuple(k for k in range(self.n) if k != i)

    @cached_property
    def _others_index(self) -> tuple[np.ndarray, ...]:
        """:meth:`others` of every aircraft as index arrays (read-only), built once."""
        out = []
        for i in range(self.n):
            a = np.array(self.others(i), dtype=np.intp)
            a.setflags(write=False)
            out.append(a)
        return tuple(out)

    def index(self, field: Other, block: int) -> int:
        """The index of ``field`` of other block ``block`` (0-based, :meth:`others` order).

        Parameters
        ----------
        field : Other
        block : int, 0 .. n - 2
        """
        if not 0 <= block < self.n - 1:
            raise IndexError(f"block {block}: expected 0..{self.n - 2}")
        return OWN_SIZE + block * OTHER_SIZE + int(field)

    def names(self, i: int) -> tuple[str, ...]:
        """Every value's name for aircraft ``i``: ``"own.NORTH [m]"``, ``"U2.REL_NORTH [m]"``, ...

        Parameters
        ----------
        i : int, the observing aircraft (0-based)
        """
        out = [f"own.{f.name} [{u}]" for f, u in zip(Own, _OWN_UNITS)]
        for k in self.others(i):
            out += [f"U{k + 1}.{f.name} [{u}]" for f, u in zip(Other, _OTHER_UNITS)]
        return tuple(out)


def observation_space(layout: ObservationLayout) -> spaces.Box:
    """The Box of one agent's observation (float64, bounds of the module docstring).

    Parameters
    ----------
    layout : ObservationLayout
    """
    inf = math.inf
    own_lo = [-inf, -inf, -inf, 0.0, -math.pi, -math.pi, -math.pi, -math.pi, 0.0, -inf, -inf, -inf, 0.0]
    own_hi = [inf, inf, inf, inf, math.pi, math.pi, math.pi, math.pi, 5.0, inf, inf, inf, 1.0]
    other_lo = [-inf] * 6 + [0.0, 0.0]
    other_hi = [inf] * 6 + [inf, 1.0]
    lo = np.array(own_lo + other_lo * (layout.n - 1))
    hi = np.array(own_hi + other_hi * (layout.n - 1))
    return spaces.Box(lo, hi, dtype=np.float64)


def action_space(context) -> spaces.Box:
    """The Box of one agent's action: ``[V_cmd, phi_cmd, theta_cmd, psi_cmd]`` (module docstring).

    Parameters
    ----------
    context : assembly.onboard.law.LawContext, the bounds (``V_min_mps``, ``V_max_mps``,
        ``bank_limit_rad``, ``pitch_limit_rad``)
    """
    lo = np.array([context.V_min_mps, -context.bank_limit_rad, -context.pitch_limit_rad, -math.pi])
    hi = np.array([context.V_max_mps, context.bank_limit_rad, context.pitch_limit_rad, math.pi])
    return spaces.Box(lo, hi, dtype=np.float64)


def encode(own, inbox, layout: ObservationLayout) -> np.ndarray:
    """One agent's observation vector from its law's view (module docstring).

    Parameters
    ----------
    own : assembly.onboard.law.OwnState
    inbox : assembly.onboard.law.Inbox
    layout : ObservationLayout

    Returns
    -------
    (layout.size,) float64
    """
    o = np.zeros(layout.size)
    p = own.position_m
    o[Own.NORTH:Own.UP + 1] = p
    o[Own.V] = own.V_mps
    o[Own.PSI] = (own.psi_rad + math.pi) % _TWO_PI - math.pi
    o[Own.GAMMA], o[Own.PHI], o[Own.THETA] = own.gamma_rad, own.phi_rad, own.theta_rad
    o[Own.PHASE] = own.phase
    if own.slot >= 0:
        o[Own.POINT_NORTH:Own.POINT_UP + 1] = own.assembly_point_m - p
        o[Own.ASSIGNED] = 1.0
    # the other blocks from the inbox's coordination table, the rows its Reports are made of
    # (Report.position_m, velocity_mps, age_s of aircraft k: row k of entries and ages_s)
    k = layout._others_index[own.index]
    E = inbox.entries[k]
    heard = E[:, _STAMP] > -math.inf  # else nothing heard, or a payload only: the block stays 0
    blocks = o[OWN_SIZE:].reshape(layout.n - 1, OTHER_SIZE)
    blocks[heard, Other.REL_NORTH:Other.REL_UP + 1] = E[heard, _POS:_POS + 3] - p
    blocks[heard, Other.V_NORTH:Other.V_UP + 1] = E[heard, _VEL:_VEL + 3]
    blocks[heard, Other.AGE] = inbox.ages_s[k][heard]
    blocks[heard, Other.HEARD] = 1.0
    return o


def checked_action(action, space: spaces.Box, mode: str, agent: str) -> np.ndarray:
    """An agent's action as the commands to fly (module docstring: ``"clip"`` or ``"reject"``).

    Parameters
    ----------
    action : 4 numbers [V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd rad]
    space : spaces.Box, the agent's action space
    mode : {"clip", "reject"}
    agent : str, its name (for the messages)

    Returns
    -------
    (4,) float64, within the box but for ``psi_cmd`` (finite or NaN)

    Raises
    ------
    ValueError
        Not 4 numbers; a NaN or an infinity (but a NaN ``psi_cmd``); with ``"reject"``, a
        value outside the box.
    """
    try:
        a = np.array(action, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{agent}: action {action!r}: expected 4 numbers {list(ACTION_NAMES)}") from None
    if a.shape != (4,):
        raise ValueError(f"{agent}: action of {a.size} values: expected 4 {list(ACTION_NAMES)}")
    if not np.isfinite(a[:3]).all() or math.isinf(a[3]):
        raise ValueError(f"{agent}: action {a.tolist()}: expected finite V_cmd, phi_cmd and theta_cmd, "
                         f"and a finite psi_cmd or NaN (bank only)")
    lo, hi = space.low[:3], space.high[:3]
    if mode == "clip":
        a[:3] = np.minimum(np.maximum(a[:3], lo), hi)
        return a
    bad = [k for k in range(3) if not lo[k] <= a[k] <= hi[k]]
    if bad:
        k = bad[0]
        raise ValueError(f"{agent}: {ACTION_NAMES[k]} = {a[k]:.6g}: expected a value in "
                         f"[{lo[k]:.6g}, {hi[k]:.6g}] (action_mode = 'reject')")
    return a
