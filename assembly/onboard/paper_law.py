"""The project's built-in guidance as onboard laws of the law interface (docs/laws.md §9).

Two laws, each one aircraft's:

* :class:`PaperLaw` (``[guidance] law = "assembly.onboard.paper_law:PaperLaw"``): the paper's
  method, the phase laws of docs/model.md §9 (the coordinated arrival speed, the accompanying
  speed consensus V_ig2, the Section 3.5 tight laws, the potential field's vector sum and the
  command bounds);
* :class:`LayeredLaw` (``...:LayeredLaw``): the layered method of docs/model.md §12, the same
  laws with the tactical layer (conflicts detected to the state-based standard on what the
  aircraft was told, its group's vertical spread, the starboard turn) and the field's vertical
  rule; the strategic layer's transit layers reach it in its path commands.

Each instance forms its aircraft's commands from its :class:`~assembly.onboard.law.OwnState` and
:class:`~assembly.onboard.law.Inbox` alone: its state, its coordination table
(``Inbox.entries``), the state packets it holds (``Inbox.states``), the links it hears
(``Inbox.heard``), the weights of the topology it formed (``Inbox.weights``), the field on it
(``OwnState.field_mps``) and the assignment it received (``Inbox.assignment``). It keeps a
private :class:`assembly.guidance.FleetGuidance` of the fleet's size and asks it for the
commands (:meth:`~assembly.guidance.FleetGuidance.commands`) on inputs whose every row is this
aircraft's view; row i is its command. The tactical layer's state (whom it resolves against, its
target altitude) lives in that private guidance, advanced on its own view only.

Because the built-in step forms row i from aircraft i's view only (docs/model.md §13), a mission
flown with these laws is the built-in mission, bit for bit (``tests/test_paper_law.py``, over a
perfect and a lossy network). The cost is one fleet-sized step per aircraft per guidance step
instead of one for the fleet (docs/laws.md §6).

Not wrapped: ``[formation] tight_slots = "positions"`` (a re-assignment on the first enterer's
table) and a numpy-only mission; the constructor refuses those scenarios with one line, as it
refuses the other method's scenario (``PaperLaw`` with ``[avoidance] method = "layered"`` and
``LayeredLaw`` without).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from assembly.consensus import reference_speeds
from assembly.onboard.coordination import COORD

__all__ = ["PaperLaw", "LayeredLaw", "PAPER_LAW_SPEC", "LAYERED_LAW_SPEC"]

PAPER_LAW_SPEC = "assembly.onboard.paper_law:PaperLaw"  # the [guidance] law strings of the two classes
LAYERED_LAW_SPEC = "assembly.onboard.paper_law:LayeredLaw"
_ARR = COORD.arrival_s


class _PathCommands(NamedTuple):
    """The path follower's commands as the guidance reads them (``assembly.path_following``), (N,) rad."""

    bank_rad: np.ndarray
    heading_rad: np.ndarray
    flight_path_rad: np.ndarray


class _BuiltinLaw:
    """The built-in guidance on one aircraft's view (module docstring)."""

    layered = False

    def __init__(self, index, n, context, params):
        from assembly.guidance import FleetGuidance

        name = type(self).__name__
        if params:
            raise ValueError(f"{name} takes no [guidance.params] (got {sorted(params)}): its constants are "
                             "the scenario's [gains], [guidance] and [avoidance] keys")
        sc = context.scenario
        if (sc.avoidance.method == "layered") != self.layered:
            raise ValueError(f"{name} flies [avoidance] method = "
                             f"{'layered' if self.layered else 'paper'} (the scenario has "
                             f"{sc.avoidance.method!r}); fly it with "
                             f"{'LayeredLaw' if sc.avoidance.method == 'layered' else 'PaperLaw'}")
        if sc.formation.tight_slots != "allocated":
            raise ValueError(f'{name} flies [formation] tight_slots = "allocated" only; fly "positions" '
                             'with [guidance] law = "paper"')
        self.i, self.n = int(index), int(n)
        self._g = FleetGuidance(sc, method="numba")  # private: its state is this aircraft's alone
        self._V_h = reference_speeds(np.arange(self.n + 1), self.n, self._g.V_min, self._g.V_max)
        self._loose = np.asarray(sc.formation.loose_offsets_m, dtype=float)
        self._tight = np.asarray(sc.formation.tight_offsets_m, dtype=float)
        self._prev: tuple[float, float] | None = None  # (t, V_cmd) of its last step

    def _rows(self, row, dtype=float) -> np.ndarray:
        """A fleet-sized array whose every row is this aircraft's ``row``."""
        row = np.asarray(row, dtype=dtype)
        return np.ascontiguousarray(np.broadcast_to(row, (self.n,) + row.shape))

    def _view(self, own, inbox) -> None:
        """Set the private guidance's state to this aircraft's view: every row of its coordination
        table, compression clock and offsets is this aircraft's."""
        g, mach = self._g, self._g.machine
        if own.slot >= 0 and g.assignment is None:  # the assignment has reached it: the offsets per point
            a = np.asarray(inbox.assignment, dtype=int)
            g.assignment = a.copy()
            g.loose_offsets_m, g.tight_offsets_m = self._loose[a], self._tight[a]
        mach.table = self._rows(inbox.entries)
        mach.same_tables = True  # one view in every row
        mach.tight_start_own_s = np.full(self.n, own.tight_start_s)

    def step(self, t_s, own, inbox):
        """This aircraft's commands (:meth:`assembly.onboard.law.Law.step`)."""
        n, t = self.n, float(t_s)
        self._view(own, inbox)
        n_arr = int(np.isfinite(inbox.entries[:, _ARR]).sum())
        g = self._g
        V0, step = None, 0.0
        if self._prev is not None and math.isfinite(g.speed_rate_mps2):
            t0, V_prev = self._prev
            V0, step = np.full(n, V_prev), g.speed_rate_mps2 * max(t - t0, 0.0)
        fc = _PathCommands(np.full(n, own.path_bank_rad), np.full(n, own.path_heading_rad),
                           np.full(n, own.path_flight_path_rad))
        cmd, _, _ = g.commands(
            t, np.full(n, own.phase, dtype=np.int64), own.slot >= 0, np.full(n, n_arr, dtype=np.int64),
            np.full(n, self._V_h[n_arr]), fc, self._rows(own.state), self._rows(inbox.weights),
            self._rows(own.field_mps), np.full(n, own.theta_trim_rad), self._rows(inbox.states),
            self._rows(inbox.heard, np.bool_), None, V0, step)
        c = cmd[self.i]
        self._prev = (t, float(c[0]))
        return c.copy()


class PaperLaw(_BuiltinLaw):
    """The paper's method as one aircraft's law: ``PaperLaw(index, n, context, params)``.

    Parameters
    ----------
    index : int, the aircraft's 0-based index
    n : int, the fleet size
    context : assembly.onboard.law.LawContext, with the scenario whose ``[gains]``, ``[guidance]``,
        ``[dubins]`` and ``[speeds]`` keys are the law's constants
    params : dict, ``[guidance.params]``: must be empty

    Raises
    ------
    ValueError
        Parameters given, or a scenario it does not wrap (module docstring).
    """

    layered = False


class LayeredLaw(_BuiltinLaw):
    """The layered method (docs/model.md §12) as one aircraft's law; arguments as :class:`PaperLaw`'s,
    the scenario's ``[avoidance]`` keys (``method = "layered"``) its tactical layer's constants.

    ``project_avoidance`` keeps the scenario's avoidance layers in the run (docs/laws.md §2): the
    ground station's strategic plan (the transit layers, in the path commands it is handed) and
    the built-in guidance's record of the tactical layer's events beside it.
    """

    layered = True
    project_avoidance = True
