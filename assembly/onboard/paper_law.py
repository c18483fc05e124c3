"""The paper's method as one aircraft's law of the onboard-law interface (docs/laws.md §9).

``[guidance] law = "assembly.onboard.paper_law:PaperLaw"`` flies the paper's guidance (the
phase laws of docs/model.md §9: the coordinated arrival speed, the accompanying speed
consensus V_ig2, the Section 3.5 tight laws, the potential field's vector sum and the command
bounds) through :class:`assembly.onboard.law.Law`: each aircraft's instance forms its own
commands from its :class:`~assembly.onboard.law.OwnState` and :class:`~assembly.onboard.law.Inbox`
alone, and nothing else of the fleet.

It runs the same compiled step as the built-in guidance
(:func:`assembly.guidance_kernel.command_step_kernel`), on a fleet-sized call whose every row
is this aircraft's view: its state, its coordination table (``Inbox.entries``), the state
packets it holds (``Inbox.states``), the links it hears (``Inbox.heard``), the weights of the
topology it formed (``Inbox.weights``), the field on it (``OwnState.field_mps``) and the
assignment it received (``Inbox.assignment``). Row i of that call is this aircraft's command.
Because the built-in step forms row i from aircraft i's view only (docs/model.md §13), a
mission flown with this law is the built-in mission, bit for bit (``tests/test_paper_law.py``
checks it over a perfect and a lossy network). It costs one compiled call per aircraft per
guidance step instead of one for the fleet (``scripts/bench_mission.py``).

What it does not wrap: the layered method's tactical layer (``[avoidance] method =
"layered"``: a fleet object with its own state, docs/model.md §12), ``[formation] tight_slots =
"positions"`` (the re-assignment on the first enterer's table) and a numpy-only mission; the
constructor refuses those scenarios with one line.
"""
from __future__ import annotations

import math

import numpy as np

from assembly.consensus import compressed_offsets, reference_speeds
from assembly.onboard.coordination import COORD

__all__ = ["PaperLaw", "PAPER_LAW_SPEC"]

PAPER_LAW_SPEC = "assembly.onboard.paper_law:PaperLaw"  # the [guidance] law string of this class
_TIGHT = 4  # assembly.phases.Phase.TIGHT
_ARR = COORD.arrival_s


class PaperLaw:
    """One aircraft's paper guidance (module docstring): ``PaperLaw(index, n, context, params)``.

    Parameters
    ----------
    index : int, the aircraft's 0-based index
    n : int, the fleet size
    context : assembly.onboard.law.LawContext, with the scenario whose ``[gains]``, ``[guidance]``,
        ``[avoidance]``, ``[dubins]`` and ``[speeds]`` keys are the law's constants
    params : dict, ``[guidance.params]``: must be empty (the constants are the scenario's keys)

    Raises
    ------
    ValueError
        Parameters given, or a scenario the law does not wrap (module docstring).
    """

    def __init__(self, index, n, context, params):
        from assembly.guidance import FleetGuidance
        from assembly.guidance_kernel import command_step_kernel, pack_command_params

        if params:
            raise ValueError(f"takes no [guidance.params] (got {sorted(params)}): its constants are the "
                             "scenario's [gains] and [guidance] keys")
        sc = context.scenario
        if sc.avoidance.method == "layered":
            raise ValueError("does not wrap the layered method's tactical layer ([avoidance] method = "
                             '"layered"); fly it with [guidance] law = "paper"')
        if sc.formation.tight_slots != "allocated":
            raise ValueError('flies [formation] tight_slots = "allocated" only; fly "positions" with '
                             '[guidance] law = "paper"')
        self.i, self.n = int(index), int(n)
        g = FleetGuidance(sc, method="numba")  # the scenario's constants, as the built-in step packs them
        self._kernel = command_step_kernel
        self._pk = pack_command_params(g)
        self._V_h = reference_speeds(np.arange(self.n + 1), self.n, g.V_min, g.V_max)
        i = self.i
        self._standby = np.ascontiguousarray(np.broadcast_to(
            np.array([[g.standby_speed_mps[i]], [g.standby_heading_rad[i]], [g.standby_altitude_m[i]]]),
            (3, self.n)))
        self._rate = g.speed_rate_mps2
        self._loose = np.asarray(sc.formation.loose_offsets_m, dtype=float)
        self._tight = np.asarray(sc.formation.tight_offsets_m, dtype=float)
        self._compression_s = float(sc.compression_time_s)
        self._members = np.ones(self.n, dtype=np.bool_)
        self._zeros_n = np.zeros(self.n)
        self._zeros33 = np.zeros((self.n, self.n, 3))
        self._prev: tuple[float, float] | None = None  # (t, V_cmd) of its last step

    def _rows(self, row, dtype=float) -> np.ndarray:
        """A fleet-sized array whose every row is this aircraft's ``row``."""
        row = np.asarray(row, dtype=dtype)
        return np.ascontiguousarray(np.broadcast_to(row, (self.n,) + row.shape))

    def step(self, t_s, own, inbox):
        """The paper's commands for this aircraft (:meth:`assembly.onboard.law.Law.step`)."""
        n, t = self.n, float(t_s)
        have = own.slot >= 0
        ph = np.full(n, own.phase, dtype=np.int64)
        n_arr = int(np.isfinite(inbox.entries[:, _ARR]).sum())
        off = self._zeros33
        if have and own.phase >= _TIGHT:
            a = np.asarray(inbox.assignment, dtype=int)
            loose, tight = self._loose[a], self._tight[a]
            c = own.tight_start_s
            if math.isfinite(c):  # its own compression clock (docs/model.md §9.4)
                loose = compressed_offsets(loose, tight, t - c, self._compression_s)
            off = self._rows(loose)
        slew = self._prev is not None and math.isfinite(self._rate)
        if slew:
            t0, V_prev = self._prev
            V0, step = np.full(n, V_prev), self._rate * max(t - t0, 0.0)
        else:
            V0, step = self._zeros_n, 0.0
        path = (own.path_bank_rad, own.path_heading_rad, own.path_flight_path_rad)
        bank, head, fpa = (np.full(n, v) for v in path)
        cmd, _ = self._kernel(
            ph, have, np.full(n, n_arr, dtype=np.int64), np.full(n, self._V_h[n_arr]), bank, head, fpa, t,
            self._rows(inbox.entries), self._members, True, self._rows(own.state), self._rows(inbox.weights),
            self._rows(inbox.states), self._rows(inbox.heard, np.bool_), off, np.full(n, own.theta_trim_rad),
            self._standby, self._rows(own.field_mps), slew, V0, float(step), self._pk)
        c = cmd[self.i]
        self._prev = (t, float(c[0]))
        return c.copy()
