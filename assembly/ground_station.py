"""The ground station's assembly-command protocol (Section 2.1 of the paper).

"The process begins when the ground station transmits an assembly command. Each aircraft,
upon receiving this command, must send back an acknowledgment; if an aircraft fails to
receive the command, the ground station will retransmit it. Once the command is
acknowledged by all aircraft, the ground station assigns each a unique identifier."

The paper gives no protocol numbers; this module is an event-driven model of that text
on the mission's shared clock. :meth:`GroundStation.update` is called once per guidance
step and returns the :class:`Event` s of that step:

* at the first call the command is broadcast to every aircraft;
* each message (the command to aircraft i, and aircraft i's acknowledgement) is lost
  independently with ``loss_probability`` (one draw of the seeded generator per message,
  in aircraft order, so the same seed gives the same event list);
* radio propagation is instantaneous: a command that is not lost is received in the step
  it was sent, and the aircraft acknowledges in that step; the acknowledgement reaches the
  station ``config.ack_delay_steps`` guidance steps later (choice);
* every ``retransmit_interval_s`` the station retransmits to each aircraft whose
  acknowledgement has not arrived, at most ``max_retransmissions`` times; an aircraft that
  receives the command again acknowledges again (the duplicate is logged);
* if acknowledgements are still missing one interval after the last retransmission the
  protocol fails (``status = "failed"``, an ``assembly_failed`` event naming the silent
  aircraft);
* ``id_assignment_delay_s`` after the last acknowledgement the station assigns the
  identifiers 1..N (aircraft i gets identifier i, the paper's Table 1 numbering: choice)
  and :attr:`ready` becomes True;
* an aircraft the station has declared lost (:meth:`GroundStation.withdraw`) is no longer
  waited for, and gets no identifier;
* the identifiers and the allocation (the assignment message) reach each aircraft at once
  (:meth:`GroundStation.deliver_assignment`): the aircraft starts its point assembly when it
  has it.

With ``config.link = "comms"`` the same protocol runs over the fleet's message layer
(:class:`assembly.comms.StationLinks`): a command or acknowledgement is lost by the [comms]
loss model or, independently, with ``loss_probability``; it arrives after the [comms] latency
and jitter and is acted on at the first guidance step at or after its arrival; an aircraft
receiving the command sends its acknowledgement ``ack_delay_steps`` steps later (not while it
is silent). The assignment message goes down each aircraft's link too, repeated blindly (no
acknowledgement) at the ready step and every ``retransmit_interval_s`` after it,
``max_retransmissions`` times; an aircraft acts on the first copy that reaches it
(``assignment_received``; ``assignment_lost`` for a lost copy).

Aircraft are numbered 1..N in events; aircraft 0 is the ground station / the fleet.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["GROUND_STATION", "EVENT_NAMES", "Event", "GroundStation"]

# Float tolerance when comparing the clock with a retransmission or assignment deadline,
# so that 10 steps of 0.1 s count as 1.0 s.
_TIME_EPS_S = 1e-9

GROUND_STATION = 0  # the "aircraft" number of fleet-level events

EVENT_NAMES = (
    "command_sent", "command_lost", "command_received", "ack_sent", "ack_lost",
    "ack_received", "retransmit", "ids_assigned", "assembly_failed", "assignment_received",
    "assignment_lost",
)


@dataclass(frozen=True)
class Event:
    """One logged event.

    Attributes
    ----------
    t : float
        Simulated time (s).
    aircraft : int
        1..N, or 0 for the ground station / the whole fleet.
    event : str
        Event name (``snake_case``).
    detail : str
        Free text (may be empty).
    """

    t: float
    aircraft: int
    event: str
    detail: str = ""


class GroundStation:
    """Event-driven assembly-command protocol of Section 2.1.

    Parameters
    ----------
    config : assembly.scenario.GroundStationParams
        ``loss_probability``, ``retransmit_interval_s``, ``max_retransmissions``,
        ``id_assignment_delay_s`` and ``ack_delay_steps`` (validated by the section).
    n : int
        Number of aircraft (>= 1).
    rng : numpy.random.Generator
        Source of the message losses (seed it for reproducible runs); ``link = "own"``.
    links : assembly.comms.StationLinks, optional
        The message layer's station links; required with ``config.link = "comms"``.
    labels : sequence of int, optional
        The aircraft number (1..) each of the station's n aircraft has in the fleet, for the
        events' details (default 1..n; the loss notice's protocol runs over the survivors only).
    """

    def __init__(self, config, n: int, rng: np.random.Generator, links=None, labels=None):
        self.config = config
        self.loss_probability = float(config.loss_probability)
        self.retransmit_interval_s = float(config.retransmit_interval_s)
        self.max_retransmissions = int(config.max_retransmissions)
        self.id_assignment_delay_s = float(config.id_assignment_delay_s)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"GroundStation n = {n!r}; expected an integer number of aircraft >= 1")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"GroundStation rng = {rng!r}; expected a numpy.random.Generator")
        self.n = int(n)
        self._labels = list(range(1, self.n + 1)) if labels is None else [int(k) for k in labels]
        if len(self._labels) != self.n:
            raise ValueError(f"GroundStation labels {labels!r}: expected {self.n} aircraft numbers")
        self._rng = rng
        self._links = links
        if getattr(config, "link", "own") == "comms" and links is None:
            raise ValueError("GroundStation: link = 'comms' needs the message layer's StationLinks")
        self._cmd_in_flight: list[tuple[float, int]] = []  # link = comms: (arrival time, aircraft)
        self._ack_pending: list[tuple[int, int]] = []  # link = comms: (send step, aircraft)
        self._t = 0.0
        self._ack_time_s = np.full(self.n, np.nan)
        # Acknowledgements in flight: (arrival step, aircraft index 0-based, lost?)
        self._in_flight: list[tuple[int, int, bool]] = []
        self._received: set[int] = set()  # aircraft that have received the command at least once
        self._step = -1  # index of the current update() call
        self._last_send_t: float | None = None
        self._retransmissions = 0
        self._all_acked_t: float | None = None
        self._status = "idle"
        self._detail = ""
        self._withdrawn: set[int] = set()
        self._ready_t: float | None = None
        self._assigned = np.zeros(self.n, dtype=bool)  # aircraft that have their assignment message
        self._assign_rounds = 0  # copies of the assignment message sent to each target
        self._assign_in_flight: list[tuple[float, int]] = []  # (arrival time, aircraft)

    # ------------------------------------------------------------------ properties
    @property
    def status(self) -> str:
        """``"idle"`` (before the first update), ``"waiting"``, ``"ready"`` or ``"failed"``."""
        return self._status

    @property
    def detail(self) -> str:
        """Why the protocol failed ('' unless :attr:`failed`)."""
        return self._detail

    @property
    def ready(self) -> bool:
        """True once every aircraft has acknowledged and the identifiers are assigned."""
        return self._status == "ready"

    @property
    def failed(self) -> bool:
        """True when the retransmission limit was reached with aircraft still silent."""
        return self._status == "failed"

    @property
    def ack_time_s(self) -> np.ndarray:
        """(N,) time of each aircraft's first acknowledgement to arrive (s), NaN if none yet."""
        return self._ack_time_s.copy()

    @property
    def retransmissions(self) -> int:
        """Number of retransmission rounds sent so far."""
        return self._retransmissions

    def withdraw(self, i: int) -> None:
        """Stop waiting for aircraft ``i`` (0-based), declared lost: the protocol completes without it."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.n:
            raise ValueError(f"GroundStation.withdraw i = {i!r}; expected an aircraft index in "
                             f"0..{self.n - 1}")
        self._withdrawn.add(int(i))
        waiting = [k for k in range(self.n) if k not in self._withdrawn]
        if self._all_acked_t is None and waiting and not np.isnan(self._ack_time_s[waiting]).any():
            self._all_acked_t = max(float(np.nanmax(self._ack_time_s[waiting])), 0.0)

    # ------------------------------------------------------------------ protocol
    def update(self, t_s: float) -> list[Event]:
        """Advance the protocol to time ``t_s`` (one call per guidance step).

        Returns
        -------
        list of Event
            The events of this step, in the order they happened.
        """
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"GroundStation.update t_s = {t_s!r}; expected a finite time")
        if self._status in ("ready", "failed"):
            return []
        self._step += 1
        self._t = t
        events: list[Event] = []
        if self._links is not None:
            self._deliver_commands(t, events)
        if self._status == "idle":
            self._status = "waiting"
            self._send(t, range(self.n), events)
            return events

        self._deliver_acks(t, events)
        silent = self._silent()
        if silent.size == 0:
            if t + _TIME_EPS_S >= self._all_acked_t + self.id_assignment_delay_s:
                for i in range(self.n):
                    if i not in self._withdrawn:
                        events.append(Event(t, i + 1, "ids_assigned", f"identifier {i + 1}"))
                self._status = "ready"
                self._ready_t = t
            return events

        if t + _TIME_EPS_S >= self._last_send_t + self.retransmit_interval_s:
            names = ", ".join(str(self._labels[i]) for i in silent)
            if self._retransmissions >= self.max_retransmissions:
                self._status = "failed"
                self._detail = (f"no acknowledgement from aircraft {names} after "
                                f"{self._retransmissions} retransmissions")
                events.append(Event(t, GROUND_STATION, "assembly_failed", self._detail))
                return events
            self._retransmissions += 1
            events.append(Event(
                t, GROUND_STATION, "retransmit",
                f"attempt {self._retransmissions}/{self.max_retransmissions} to aircraft {names}"))
            self._send(t, silent, events)
        return events

    @property
    def assignment_pending(self) -> bool:
        """Some aircraft (not withdrawn) still waits for its assignment message, and copies may come."""
        if self._links is None or self._ready_t is None or self._assigned.all():
            return False  # own link: everyone had it at the ready step
        return bool(self._waiting_assignment().size) and (
            self._assign_rounds <= self.max_retransmissions or bool(self._assign_in_flight))

    def _waiting_assignment(self) -> np.ndarray:
        w = ~self._assigned
        if self._withdrawn:
            w[list(self._withdrawn)] = False
        return np.flatnonzero(w)

    def deliver_assignment(self, t_s: float) -> tuple[list[Event], np.ndarray]:
        """The assignment message (identifiers and allocation) at time ``t_s``, once :attr:`ready`.

        With ``link = "own"`` every aircraft has it at the ready step (a withdrawn one too: the
        mission does not count it). With
        ``link = "comms"`` the station sends a copy down each link at the ready step and every
        ``retransmit_interval_s`` after it, ``max_retransmissions`` times in all after the first;
        each copy is lost or delayed by the message layer.

        Returns
        -------
        (events, (N,) bool: the aircraft that received their first copy at this step)
        """
        t = float(t_s)
        new = np.zeros(self.n, dtype=bool)
        events: list[Event] = []
        if self._ready_t is None:
            return events, new
        if self._links is None:  # instantaneous, as the command: every aircraft starts together
            new[:] = ~self._assigned
            self._assigned |= new
            return events, new
        due_round = self._assign_rounds <= self.max_retransmissions and (
            t + _TIME_EPS_S >= self._ready_t + self._assign_rounds * self.retransmit_interval_s)
        if due_round:
            self._assign_rounds += 1
            for i in range(self.n):
                if i in self._withdrawn:
                    continue
                arrival = self._links.send("down", i, t)
                if arrival is None:
                    events.append(Event(t, i + 1, "assignment_lost", f"copy {self._assign_rounds}"))
                else:
                    self._assign_in_flight.append((arrival, i))
        due = sorted(m for m in self._assign_in_flight if m[0] <= t + _TIME_EPS_S)
        self._assign_in_flight = [m for m in self._assign_in_flight if m[0] > t + _TIME_EPS_S]
        for _, i in due:
            if not self._assigned[i] and i not in self._withdrawn:
                self._assigned[i] = new[i] = True
                events.append(Event(t, i + 1, "assignment_received",
                                    f"{t - self._ready_t:.2f} s after the first copy"))
        return events, new

    def _silent(self) -> np.ndarray:
        silent = np.isnan(self._ack_time_s)
        if self._withdrawn:
            silent[list(self._withdrawn)] = False
        return np.flatnonzero(silent)

    def _send(self, t: float, targets, events: list[Event]) -> None:
        """Send the command to ``targets`` (0-based); receivers acknowledge at once."""
        self._last_send_t = t
        if self._links is not None:
            for i in targets:
                i = int(i)
                events.append(Event(t, i + 1, "command_sent", ""))
                arrival = self._links.send("down", i, t)
                if arrival is None:
                    events.append(Event(t, i + 1, "command_lost", ""))
                else:
                    self._cmd_in_flight.append((arrival, i))
            self._deliver_commands(t, events)
            return
        for i in targets:
            i = int(i)
            events.append(Event(t, i + 1, "command_sent", ""))
            if self._rng.random() < self.loss_probability:
                events.append(Event(t, i + 1, "command_lost", ""))
                continue
            duplicate = i in self._received
            events.append(Event(t, i + 1, "command_received", "duplicate" if duplicate else ""))
            self._received.add(i)
            lost = bool(self._rng.random() < self.loss_probability)
            self._in_flight.append((self._step + self.config.ack_delay_steps, i, lost))
            events.append(Event(t, i + 1, "ack_sent", "duplicate" if duplicate else ""))

    def _deliver_commands(self, t: float, events: list[Event]) -> None:
        """link = comms: commands that have arrived are received; their acknowledgements leave
        ``ack_delay_steps`` steps later on the aircraft's up link."""
        due = sorted(m for m in self._cmd_in_flight if m[0] <= t + _TIME_EPS_S)
        self._cmd_in_flight = [m for m in self._cmd_in_flight if m[0] > t + _TIME_EPS_S]
        for _, i in due:
            duplicate = i in self._received
            events.append(Event(t, i + 1, "command_received", "duplicate" if duplicate else ""))
            self._received.add(i)
            self._ack_pending.append((self._step + self.config.ack_delay_steps, i))
        sending = [m for m in self._ack_pending if m[0] <= self._step]
        self._ack_pending = [m for m in self._ack_pending if m[0] > self._step]
        for _, i in sending:
            arrival = self._links.send("up", i, t)
            events.append(Event(t, i + 1, "ack_sent", ""))
            # (arrival time, aircraft, lost): kept with the own-link acknowledgements below
            self._in_flight.append((math.inf if arrival is None else arrival, i, arrival is None))

    def _deliver_acks(self, t: float, events: list[Event]) -> None:
        if self._links is not None:
            due = [m for m in self._in_flight if m[2] or m[0] <= t + _TIME_EPS_S]
            self._in_flight = [m for m in self._in_flight if not (m[2] or m[0] <= t + _TIME_EPS_S)]
            due = [(0, i, lost) for _, i, lost in due]
        else:
            due = [m for m in self._in_flight if m[0] <= self._step]
            self._in_flight = [m for m in self._in_flight if m[0] > self._step]
        self._record_acks(t, due, events)

    def _record_acks(self, t: float, due, events: list[Event]) -> None:
        for _, i, lost in due:
            if lost:
                events.append(Event(t, i + 1, "ack_lost", ""))
                continue
            first = bool(np.isnan(self._ack_time_s[i]))
            events.append(Event(t, i + 1, "ack_received", "" if first else "duplicate"))
            if first:
                self._ack_time_s[i] = t
        if self._all_acked_t is None and self._silent().size == 0:
            self._all_acked_t = t
