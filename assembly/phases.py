"""The per-aircraft phase machine of the assembly mission (Sections 2.1, 3.3-3.5), run onboard.

Every aircraft runs its own machine: its phase, its timers and its compression clock change
on its own navigation state and on what it has heard (its coordination table,
:mod:`assembly.onboard.coordination`), never on the fleet's true state (docs/model.md,
"Onboard autonomy"). The arrays below hold the whole fleet, row i being aircraft i's machine.
Phases advance one way only; each transition is an event ``(t_s, aircraft, event, detail)``
returned by :meth:`PhaseMachine.update` (aircraft 1..N as in the paper; 0 = the fleet).

    STANDBY --start_assembly--> POINT_ASSEMBLY --own arrival--> HOLDING
    HOLDING / POINT_ASSEMBLY --it knows that every member has arrived--> ACCOMPANYING
    ACCOMPANYING --the speed spread it sees < accompany_settle_speed_mps for
        accompany_settle_time_s, or it hears that a member is TIGHT--> TIGHT
    TIGHT --compressed on its own clock, the formation error and speed spread it sees below
        complete_position_error_m and complete_speed_spread_mps for complete_hold_s, or it
        hears that a member has completed--> COMPLETE

What an aircraft sees of the others is its table: their arrivals, phases, compression starts,
positions (dead-reckoned by their age) and speeds, as the newest reports that reached it,
directly or by relay. An aircraft entering TIGHT on hearing of another takes the earliest
compression start it has heard, so the fleet compresses on one clock up to the delays. Over
a perfect network every aircraft hears every report of the step in that step, so all
aircraft decide alike, at the same step, as one fleet-wide machine would.

The fleet phase (the least advanced member's), the fleet phase start times and the "complete"
event of the whole formation are the observer's record, not an onboard decision.

Members (the project's loss handling, :meth:`PhaseMachine.set_members`): after a loss only the
survivors are members, a fact every survivor learns from the ground station's loss notice.
Every rule above then counts the members only; the phases of the others are kept as they were.
Survivors that had completed go back to TIGHT (COMPLETE -> TIGHT, re-forming) and complete
again once the re-formed formation holds; reports of COMPLETE written before the switch no
longer count, and the completion also waits for the end of the re-forming blend
(``reform_until_s``).
"""
from __future__ import annotations

from enum import IntEnum
from typing import Callable

import numpy as np

from assembly import consensus
from assembly.onboard import coordination as co
from assembly.onboard import machine as mach

__all__ = ["Phase", "Event", "PhaseMachine"]


class Phase(IntEnum):
    STANDBY = 0
    POINT_ASSEMBLY = 1
    HOLDING = 2
    ACCOMPANYING = 3
    TIGHT = 4
    COMPLETE = 5


Event = tuple  # (t_s: float, aircraft: int (0 = fleet), event: str, detail: str)

_TIGHT = int(Phase.TIGHT)
_COMPLETE = int(Phase.COMPLETE)


class PhaseMachine:
    """Every aircraft's phase machine: phases, arrival times, timers, compression clocks, tables.

    Parameters
    ----------
    n : int, number of aircraft
    scenario : ``assembly.scenario.Scenario`` (uses ``phases``, ``formation``, ``wind``)
    method : {"numba", "numpy"}, the kernels of the table merge and the formation error

    Attributes
    ----------
    phase : (N,) int array of :class:`Phase`
    arrival_time_s : (N,) float, NaN until the aircraft arrives at its assembly point (own sensing)
    phase_start_s : (N, len(Phase)) float, NaN for phases not (yet) entered
    tight_start_own_s : (N,) float, each aircraft's compression start (NaN before TIGHT)
    table : (N, N, COORD.size), each aircraft's coordination table (row i: what i knows)
    fleet_phase_start_s : dict Phase -> float, when the fleet phase first reached each phase (record)
    """

    def __init__(self, n: int, scenario, method: str = "numba"):
        if method not in ("numba", "numpy"):
            raise ValueError(f"PhaseMachine method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        if int(n) != scenario.n:
            raise ValueError(f"PhaseMachine: n = {n} but scenario {scenario.name!r} "
                             f"has {scenario.n} aircraft")
        self.n = n = int(n)
        self.cfg = scenario.phases
        self.formation = scenario.formation
        self.compression_time_s = scenario.compression_time_s  # docs/model.md §9.4
        self.phase = np.full(n, int(Phase.STANDBY), dtype=np.int64)
        self.arrival_time_s = np.full(n, np.nan)
        self.phase_start_s = np.full((n, len(Phase)), np.nan)
        self.tight_start_own_s = np.full(n, np.nan)
        self.table = co.empty_table(n)
        self.fleet_phase_start_s: dict[Phase, float] = {}
        self._settle_since_s = np.full(n, np.nan)
        self._complete_since_s = np.full(n, np.nan)
        self._fleet_phase = Phase.STANDBY
        avg = scenario.phases.speed_average_s
        if avg is None:  # turbulence or speed noise makes the instantaneous speeds differ at random
            w = scenario.wind
            avg = 5.0 if (w.severity != "none" or scenario.navigation.speed_noise_mps > 0.0) else 0.0
        self.speed_average_s = float(avg)
        self._V_avg: np.ndarray | None = None  # (N, N): row i, the filtered speeds aircraft i sees
        self._t_prev: float | None = None
        self.tight_offsets_m = np.asarray(scenario.formation.tight_offsets_m, dtype=float).copy()
        self.members = np.ones(n, dtype=bool)  # aircraft in the formation (all until a loss)
        self.reform_until_s = -np.inf  # completion waits for the survivors' re-forming blend
        self._reformed_at_s = -np.inf  # reports of COMPLETE older than this are of the old formation
        self.completions_s: list[float] = []  # every time the formation completed (again after a loss)
        self.same_tables = True  # every row of the table is the same (the last inbox was a perfect network's)
        self._frame = consensus.track_frame(self.formation.track_point_a_m, self.formation.track_point_b_m)
        self._frame_seen = self._frame
        self._params = mach.pack_machine_params(self.cfg, self.compression_time_s, self.speed_average_s,
                                                self._frame)
        self._n_arrived_believed = np.zeros(n, dtype=np.int64)
        self._broadcast = co.broadcast_inbox(self.table)  # a perfect network's inbox: a view of the table
        self._members_changed()

    def set_tight_offsets(self, tight_offsets_m: np.ndarray) -> None:
        """New tight offsets (N, 3) for the completion test (slots re-assigned by position)."""
        self.tight_offsets_m = np.asarray(tight_offsets_m, dtype=float).copy()
        self._members_changed()

    def _members_changed(self) -> None:
        """The members' indices and tight offsets, as the step reads them."""
        self._member_idx = np.flatnonzero(self.members).astype(np.int64)
        self._off_members = np.ascontiguousarray(self.tight_offsets_m[self.members])

    # ------------------------------------------------------------------ queries
    @property
    def fleet_phase(self) -> Phase:
        """The least advanced member's phase (the observer's record)."""
        return Phase(int(self.phase[self._member_idx].min()))

    @property
    def arrived(self) -> np.ndarray:
        """(N,) bool: has reached its assembly point (its own sensing)."""
        return np.isfinite(self.arrival_time_s)

    @property
    def believed_arrived(self) -> np.ndarray:
        """(N, N) bool: ``[i, k]`` aircraft i knows that aircraft k has arrived."""
        return co.believed_arrived(self.table)

    @property
    def n_arrived(self) -> int:
        """Members that have reached their assembly points (the observer's count)."""
        return int(np.isfinite(self.arrival_time_s)[self.members].sum())

    @property
    def n_arrived_believed(self) -> np.ndarray:
        """(N,) int: the members each aircraft knows to have arrived (as of the last update)."""
        return self._n_arrived_believed

    @property
    def n_members(self) -> int:
        return int(self.members.sum())

    @property
    def tight_start_s(self) -> float | None:
        """When the fleet phase reached TIGHT (the record; each aircraft's own clock:
        :attr:`tight_start_own_s`)."""
        return self.fleet_phase_start_s.get(Phase.TIGHT)

    def mask(self, *phases: Phase) -> np.ndarray:
        """(N,) bool: aircraft in any of ``phases``."""
        return np.isin(self.phase, [int(p) for p in phases])

    # ------------------------------------------------------------------ transitions
    def _set(self, t: float, idx: np.ndarray, new: Phase, events: list) -> None:
        for i in np.flatnonzero(idx):
            self._enter(t, int(i), new, events)

    def _enter(self, t: float, i: int, new: Phase, events: list) -> None:
        """Aircraft i (0-based) enters phase ``new`` at t, unless it is already there or beyond."""
        old = Phase(int(self.phase[i]))
        if old >= new:
            return
        self.phase[i] = int(new)
        self.phase_start_s[i, int(new)] = t
        events.append((t, i + 1, "phase", f"{old.name} -> {new.name}"))

    def _fleet_events(self, t: float, events: list) -> None:
        fp = int(self.phase[self._member_idx].min())
        if fp <= self._fleet_phase:
            return
        while self._fleet_phase < fp:  # one event per fleet phase entered, in order
            self._fleet_phase = Phase(int(self._fleet_phase) + 1)
            if self._fleet_phase == Phase.HOLDING and fp > Phase.HOLDING:
                continue  # the fleet skips HOLDING when the last aircraft arrives directly
            self.fleet_phase_start_s[self._fleet_phase] = t
            events.append((t, 0, "fleet_phase", self._fleet_phase.name))

    def start_assembly(self, t: float, assignment=None, aircraft=None) -> list[Event]:
        """Assembly command acknowledged and points allocated: STANDBY -> POINT_ASSEMBLY.

        Parameters
        ----------
        t : float, s, the time of the start (of the events)
        assignment : (N,) int, 0-based point of each aircraft (None = identity). The
            formation offsets are listed per POINT; aircraft i's offset is that of its point.
        aircraft : (N,) bool, optional, the aircraft that have the ground station's assignment
            message (None: all); the others start on :meth:`start_aircraft`
        """
        if assignment is not None:
            a = np.asarray(assignment, dtype=int)
            if sorted(a.tolist()) != list(range(self.n)):
                raise ValueError(f"assignment {a.tolist()}: expected a permutation of 0..{self.n - 1}")
            self.tight_offsets_m = np.asarray(self.formation.tight_offsets_m, dtype=float)[a]
            self._members_changed()
        return self.start_aircraft(t, np.ones(self.n, dtype=bool) if aircraft is None else aircraft)

    def start_aircraft(self, t: float, aircraft) -> list[Event]:
        """``aircraft`` (N,) bool have the assignment message now: STANDBY -> POINT_ASSEMBLY."""
        events: list = []
        self._set(t, (self.phase == Phase.STANDBY) & np.asarray(aircraft, dtype=bool), Phase.POINT_ASSEMBLY,
                  events)
        self._fleet_events(t, events)
        return events

    def update(self, t: float, X: np.ndarray, remaining_length_m: np.ndarray,
               distance_to_point_m: np.ndarray, frame: consensus.TrackFrame | None = None,
               relay: Callable | None = None) -> list[Event]:
        """Advance every aircraft's machine at time ``t``.

        1. Each aircraft senses its own arrival (its distance to its point, its remaining path).
        2. It writes its own entry and sends its table: ``relay(t, table)`` returns the
           :class:`~assembly.onboard.coordination.Inbox` of what reached each aircraft (None:
           a perfect network, every table of this step reaches everyone in this step).
        3. It merges what it received, and decides on its own state and its table.

        Parameters
        ----------
        t : float, s
        X : (N, 12) own navigation states (row i: aircraft i's)
        remaining_length_m : (N,) own remaining Dubins path length, m (ignored once arrived)
        distance_to_point_m : (N,) own 3-D distance to the allocated assembly point, m
        frame : TrackFrame of the track A -> B, optional (the scenario's when None)
        relay : callable ``(t, table) -> Inbox``, optional: the message layer

        Returns
        -------
        list of events ``(t, aircraft, event, detail)``; each transition is reported once.
        """
        L = np.ascontiguousarray(remaining_length_m, dtype=float)
        d = np.ascontiguousarray(distance_to_point_m, dtype=float)
        X = np.ascontiguousarray(X, dtype=float)
        events: list = []
        t = float(t)
        ph, mem, T, pk = self.phase, self.members, self.table, self._params
        if frame is not None and frame is not self._frame_seen:
            if not (np.array_equal(frame.origin_m, self._frame.origin_m)
                    and np.array_equal(frame.e_x, self._frame.e_x)):
                raise ValueError("PhaseMachine.update: frame differs from the scenario's track A -> B")
            self._frame_seen = frame
        # 1. own arrivals (Section 3.3: within the radius, or at the path's end), own entries out
        now = mach.sense(t, X, L, d, ph, mem, self.arrival_time_s, self.tight_start_own_s, T, pk,
                         method=self.method)
        before = int((np.isfinite(self.arrival_time_s) & mem & ~now).sum()) if now.any() else 0
        for j, i in enumerate(np.flatnonzero(now) if now.any() else ()):
            events.append((t, int(i) + 1, "arrived", f"distance {d[i]:.1f} m, remaining path "
                                                     f"{max(L[i], 0.0):.1f} m, "
                                                     f"{before + j + 1} of {self.n_members} arrived"))
        # 2. what arrived in
        inbox = self._broadcast if relay is None else relay(t, T)
        self.same_tables = bool(inbox.broadcast)
        # 3. decisions, each on the own table
        first = self._V_avg is None
        if first:
            self._V_avg = np.full((self.n, self.n), np.nan)
        ph1, ph2, ph3, spread, rms, held, n_arr = mach.decide(
            t, T, inbox.tables, inbox.slot, inbox.broadcast, mem, ph, self.arrival_time_s,
            self.tight_start_own_s, self._settle_since_s, self._complete_since_s, self._V_avg, first,
            -np.inf if self._t_prev is None else self._t_prev, self.reform_until_s, self._reformed_at_s,
            self._member_idx, self._off_members, pk, method=self.method)
        self._t_prev = t
        self._n_arrived_believed = n_arr
        if (ph3 != ph).any():
            self._transitions(t, ph, ph1, ph2, ph3, held, rms, spread, events)
        self._fleet_events(t, events)
        return events

    def _transitions(self, t, ph, ph1, ph2, ph3, held, rms, spread, events: list) -> None:
        """The events of a step's transitions, stage by stage, and the record of a completed formation."""
        ph0 = ph.copy()
        for new, old in ((ph1, ph0), (ph2, ph1), (ph3, ph2)):  # each stage's transitions, in order
            for i in np.flatnonzero(new != old):
                self._enter(t, int(i), Phase(int(new[i])), events)
        done = (ph3 == _COMPLETE) & (ph2 != _COMPLETE)
        if done.any() and (self.phase[self.members] == _COMPLETE).all():  # the record: formation complete
            first_i = int(np.flatnonzero(held)[0]) if held.any() else int(np.flatnonzero(done)[0])
            self.completions_s.append(t)
            events.append((t, 0, "complete", f"formation RMS error {rms[first_i]:.2f} m, "
                                             f"speed spread {spread[first_i]:.3f} m/s"))

    def set_members(self, t: float, members: np.ndarray, tight_offsets_m: np.ndarray | None = None,
                    reform_until_s: float | None = None) -> list[Event]:
        """Only ``members`` (N,) bool form the formation from now on (a loss; module docstring).

        Parameters
        ----------
        t : float, s
        members : (N,) bool, a subset of the present members (at least one)
        tight_offsets_m : (N, 3), optional, the members' new tight offsets (rows of the others unused)
        reform_until_s : float, optional, the completion waits until this time (the re-forming blend)

        Returns
        -------
        list of events: ``phase`` COMPLETE -> TIGHT for members that had completed (re-forming),
        and ``fleet_phase`` if the fleet phase changes.
        """
        members = np.asarray(members, dtype=bool).copy()
        if members.shape != (self.n,) or not members.any() or (members & ~self.members).any():
            raise ValueError(f"set_members: {members.tolist()}; expected a non-empty subset of the members "
                             f"{self.members.tolist()}")
        self.members = members
        if tight_offsets_m is not None:
            self.tight_offsets_m = np.asarray(tight_offsets_m, dtype=float).copy()
        if reform_until_s is not None:
            self.reform_until_s = float(reform_until_s)
        self._reformed_at_s = float(t)
        self._members_changed()
        events: list = []
        back = members & (self.phase == _COMPLETE)
        for i in np.flatnonzero(back):
            self.phase[i] = _TIGHT
            events.append((t, int(i) + 1, "phase", "COMPLETE -> TIGHT (re-forming without the lost "
                                                   "aircraft)"))
        self._complete_since_s[:] = np.nan
        self._settle_since_s[:] = np.nan
        fp = self.fleet_phase
        if fp < self._fleet_phase:  # the survivors re-form: the fleet is back in TIGHT
            self._fleet_phase = fp
            self.fleet_phase_start_s.pop(Phase.COMPLETE, None)
            events.append((t, 0, "fleet_phase", f"{fp.name} (re-forming)"))
        self._fleet_events(t, events)
        return events
