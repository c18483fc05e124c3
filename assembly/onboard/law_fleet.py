"""Every aircraft's user law, one guidance step at a time (``[guidance] law``, docs/laws.md).

:class:`LawFleet` holds one instance of the law class per aircraft
(:mod:`assembly.onboard.law`). Each guidance step, after the project's guidance step (the phase
machine has written and merged the coordination tables, docs/model.md §13), it hands aircraft i

* its :class:`~assembly.onboard.law.OwnState`: row i of the navigation state, its phase, its
  allocated point and the path follower's commands for its path;
* its :class:`~assembly.onboard.law.Inbox`: row i of the coordination table
  (``PhaseMachine.table``), every entry with its age (:func:`coordination.entry_ages`), and the
  payloads of the other laws that reached it;

calls ``law.step`` once, checks the four commands (:func:`~assembly.onboard.law.command_problem`)
and returns them as the fleet's (N, 4) command array for the inner loop. A law that raises or
returns unusable commands raises :class:`~assembly.onboard.law.LawError` naming the aircraft and
the time.

Payloads. A law may define ``payload()``: up to ``PAYLOAD_SIZE`` floats, read after its step.
They leave in the aircraft's next state packet (the payload of step k rides on the packet of
step k + 1, stamped with the time of step k), so a payload is at least one guidance step old
when it is read. The payload table ``(N, N, 1 + PAYLOAD_SIZE)`` (``[stamp_s, payload...]`` per
entry, row i: what aircraft i holds) is carried like the coordination tables, by a relay
callable ``(t, table) -> coordination.Inbox`` (the world's ``assembly.relay.TableRelay`` on the
same network: the same losses and delays, and relayed hop by hop), and merged newest first;
without a relay (a perfect network) every payload reaches everyone.
"""
from __future__ import annotations

import copy
import math

import numpy as np

from aircraft import S
from assembly.formation import assembly_points
from assembly.law_loader import load_law_class
from assembly.onboard import coordination as co
from assembly.onboard.law import (
    PAYLOAD_SIZE,
    PITCH_LIMIT_RAD,
    Inbox,
    LawContext,
    LawError,
    OwnState,
    Report,
    command_problem,
)
from assembly.onboard.navigation import velocity

__all__ = ["LawFleet", "LawConstructionError", "law_context", "PAYLOAD_FIELDS", "empty_payloads",
           "merge_payloads"]

PAYLOAD_FIELDS = 1 + PAYLOAD_SIZE  # [stamp_s, payload...]: one entry of the payload table
_STAMP, _ARR, _PHASE, _REM, _TSTART = (co.COORD.stamp_s, co.COORD.arrival_s, co.COORD.phase,
                                       co.COORD.remaining_m, co.COORD.tight_start_s)
_POS, _VEL, _SPEED = co.COORD.position_m, co.COORD.velocity_mps, co.COORD.speed_mps
_NAN3 = (math.nan, math.nan, math.nan)
_IX, _IH, _IV, _IPSI = int(S.x), int(S.h), int(S.V), int(S.psi)
_IPHI, _ITHETA, _IALPHA, _IBETA = int(S.phi), int(S.theta), int(S.alpha), int(S.beta)
_IP, _IR = int(S.p), int(S.r)


class LawConstructionError(ValueError):
    """The law class refused its constructor arguments (its ``params``); the message says how."""


def law_context(scenario) -> LawContext:
    """The :class:`~assembly.onboard.law.LawContext` of a scenario (read-only arrays).

    Parameters
    ----------
    scenario : assembly.scenario.Scenario
    """
    f, r = scenario.formation, scenario.rates
    n = scenario.n

    def ro(a):
        a = np.array(a, dtype=float)
        a.setflags(write=False)
        return a

    return LawContext(
        n=n, guidance_dt_s=r.guidance_dt_s, control_dt_s=1.0 / r.control_hz, fdm_dt_s=r.fdm_dt_s,
        V_min_mps=float(scenario.speeds.V_min_mps), V_max_mps=float(scenario.speeds.V_max_mps),
        bank_limit_rad=float(scenario.inner_loop.bank_limit_rad), pitch_limit_rad=PITCH_LIMIT_RAD,
        formation_heading_rad=float(f.heading_rad), reference_point_m=ro(f.reference_point_m),
        track_point_a_m=ro(f.track_point_a_m), track_point_b_m=ro(f.track_point_b_m),
        loose_offsets_m=ro(f.loose_offsets_m), tight_offsets_m=ro(f.tight_offsets_m),
        assembly_points_m=ro(assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad, n)),
        compression_time_s=float(scenario.compression_time_s),
        collision_radius_m=float(scenario.safety.collision_radius_m),
        comm_radius_m=float(scenario.topology.comm_radius_m), payload_size=PAYLOAD_SIZE, scenario=scenario)


def empty_payloads(n: int) -> np.ndarray:
    """(N, N, PAYLOAD_FIELDS): no payload heard of anybody (stamp -inf, NaN values)."""
    P = np.full((n, n, PAYLOAD_FIELDS), np.nan)
    P[:, :, 0] = -np.inf
    return P


def merge_payloads(table: np.ndarray, inbox: co.Inbox) -> None:
    """Merge received payload tables into ``table`` (in place), newest stamp first per entry.

    Parameters
    ----------
    table : (N, N, PAYLOAD_FIELDS), each aircraft's payload table (its own entry written)
    inbox : coordination.Inbox of payload tables (``tables`` (H, N, N, PAYLOAD_FIELDS))
    """
    if inbox.broadcast:  # every aircraft's own entry of this step is the newest there is
        d = np.arange(table.shape[0])
        table[:] = inbox.tables[0][d, d][None, :, :]
        return
    for i, j in zip(*np.nonzero(inbox.slot >= 0)):
        if i == j:
            continue
        got = inbox.tables[inbox.slot[i, j], j]
        newer = got[:, 0] > table[i, :, 0]
        table[i, newer] = got[newer]


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


class LawFleet:
    """One user law per aircraft (module docstring).

    Parameters
    ----------
    scenario : assembly.scenario.Scenario, with ``[guidance] law`` naming a class
    relay : callable ``(t, table) -> coordination.Inbox``, optional, the carriage of the payload
        tables (None: a perfect network)

    Raises
    ------
    assembly.law_loader.LawSpecError
        The law string names no usable class.
    LawConstructionError
        The class raised when constructed (its message names the aircraft and the exception).
    """

    def __init__(self, scenario, relay=None):
        gd = scenario.guidance
        self.spec = gd.law
        self.params = copy.deepcopy(dict(gd.params))
        cls = load_law_class(self.spec)
        self.context = law_context(scenario)
        self.n = n = scenario.n
        self.laws = []
        for i in range(n):
            try:
                self.laws.append(cls(i, n, self.context, copy.deepcopy(self.params)))
            except Exception as exc:  # the user's constructor: its refusal is the user's to read
                raise LawConstructionError(f"{cls.__name__}({i}, {n}, context, params) raised "
                                           f"{_one_line(exc)}") from exc
        self.relay = relay
        self.V_min, self.V_max = self.context.V_min_mps, self.context.V_max_mps
        self.bank_limit = self.context.bank_limit_rad
        self.payloads = empty_payloads(n)
        self._pending: np.ndarray | None = None  # (N, PAYLOAD_SIZE): the payloads of the last step
        self._pending_t = -math.inf
        self._nan_payload = [math.nan] * PAYLOAD_SIZE
        self._diag = np.arange(n)

    # ------------------------------------------------------------------ the step
    def step(self, t: float, X: np.ndarray, guidance, theta_trim_rad: np.ndarray) -> np.ndarray:
        """Every aircraft's law at time ``t``: the (N, 4) commands [V_cmd, phi_cmd, theta_cmd, psi_cmd].

        :meth:`observe` then :meth:`decide` (the mission's path; an environment driving the
        laws from outside calls the two itself, ``assembly.env``).

        Parameters
        ----------
        t : float, s
        X : (N, 12) own navigation states (row i: aircraft i's)
        guidance : assembly.guidance.FleetGuidance, after its step at ``t`` (phases, tables,
            allocation, path follower)
        theta_trim_rad : (N,) rad, the trimmed start pitches

        Raises
        ------
        LawError
            A law raised, returned unusable commands or an unusable payload.
        """
        return self.decide(t, self.observe(t, X, guidance, theta_trim_rad))

    def observe(self, t: float, X: np.ndarray, guidance, theta_trim_rad: np.ndarray, A=None, F=None, Xh=None,
                heard=None) -> list:
        """What every aircraft's law is handed at time ``t``: its own state and its inbox.

        Carries the payloads of the last step (once per guidance step: call it once, then
        :meth:`decide`).

        Parameters
        ----------
        t : float, s
        X : (N, 12) own navigation states (row i: aircraft i's)
        guidance : assembly.guidance.FleetGuidance, after its step at ``t``
        theta_trim_rad : (N,) rad, the trimmed start pitches
        A : (N, N), optional, the variable topology's weights, row i formed by aircraft i (None: 0)
        F : (N, 3) m/s, optional, the potential field on each aircraft (None: NaN)
        Xh : (N, N, 12), optional, the state packets each aircraft holds (None: a perfect network's,
            every row the fleet's states ``X``)
        heard : (N, N) bool, optional, the links that carry information (None: all)

        Returns
        -------
        list of N ``(OwnState, Inbox)``, aircraft order
        """
        t = float(t)
        n = self.n
        pay = self._exchange_payloads(t)
        T = guidance.machine.table
        ages = co.entry_ages(T, t)
        pay_age = t - pay[:, :, 0]
        fleet = self._fleet_rows(X, guidance, theta_trim_rad)
        A = np.zeros((n, n)) if A is None else np.asarray(A, dtype=float)
        F = np.full((n, 3), np.nan) if F is None else np.asarray(F, dtype=float)
        heard = np.ones((n, n), dtype=bool) if heard is None else np.array(heard, dtype=bool)
        np.fill_diagonal(heard, True)
        a = guidance.assignment
        got = guidance.machine.phase >= 1  # the assignment reached it (POINT_ASSEMBLY onwards)
        none = np.full(n, -1, dtype=np.int64)
        views = []
        for i in range(n):
            states = X.copy() if Xh is None else np.array(Xh[i], dtype=float)
            states[i] = X[i]
            assigned = none.copy() if a is None or not got[i] else np.array(a, dtype=np.int64)
            views.append((self._own(i, t, X, fleet, F[i].copy()),
                          self._inbox(i, t, T[i].copy(), ages[i].copy(), pay[i].copy(), pay_age[i].tolist(),
                                      states, heard[i].copy(), A[i].copy(), assigned)))
        return views

    def decide(self, t: float, views: list) -> np.ndarray:
        """Call every aircraft's law on its view of :meth:`observe`; the checked (N, 4) commands.

        Each law's payload (if it has ``payload()``) is read after its step and sent in the
        next step's packets.

        Parameters
        ----------
        t : float, s, the time of ``views``
        views : list of N ``(OwnState, Inbox)`` from :meth:`observe` at ``t``

        Returns
        -------
        (N, 4) [V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd rad]

        Raises
        ------
        LawError
            A law raised, returned unusable commands or an unusable payload.
        """
        t = float(t)
        cmd = np.empty((self.n, 4))
        new_payloads = np.full((self.n, PAYLOAD_SIZE), np.nan)
        for i, (law, (own, inbox)) in enumerate(zip(self.laws, views)):
            try:
                out = law.step(t, own, inbox)
            except Exception as exc:  # the user's law: any exception ends the run, with its reason
                raise LawError(self.spec, i + 1, t, f"step raised {_one_line(exc)}") from exc
            c, why = command_problem(out, self.V_min, self.V_max, self.bank_limit)
            if c is None:
                raise LawError(self.spec, i + 1, t, why)
            cmd[i] = c
            send = getattr(law, "payload", None)
            if send is not None:
                new_payloads[i] = self._payload(i, t, send)
        self._pending, self._pending_t = new_payloads, t
        return cmd

    def _payload(self, i: int, t: float, send) -> list:
        try:
            out = send()
        except Exception as exc:
            raise LawError(self.spec, i + 1, t, f"payload raised {_one_line(exc)}") from exc
        if out is None:
            return self._nan_payload
        try:
            p = [float(x) for x in out]
        except (TypeError, ValueError):
            raise LawError(self.spec, i + 1, t, f"payload returned {repr(out)[:60]}: expected at most "
                                                f"{PAYLOAD_SIZE} numbers") from None
        if len(p) > PAYLOAD_SIZE or any(math.isinf(x) for x in p):
            raise LawError(self.spec, i + 1, t, f"payload returned {len(p)} values {p[:8]}: expected at most "
                                                f"{PAYLOAD_SIZE} numbers, finite or NaN")
        return p + [math.nan] * (PAYLOAD_SIZE - len(p))

    def _exchange_payloads(self, t: float) -> np.ndarray:
        """Write each aircraft's last payload as its own entry, carry the tables, merge: the table."""
        P, d = self.payloads, self._diag
        if self._pending is not None:
            P[d, d, 0] = self._pending_t
            P[d, d, 1:] = self._pending
        if self.relay is None:  # a perfect network: every own entry reaches everyone now
            P[:] = P[d, d][None, :, :]
        else:
            merge_payloads(P, self.relay(t, P))
        return P

    @staticmethod
    def _fleet_rows(X, guidance, theta_trim) -> tuple:
        """The step's per-aircraft scalars as Python lists (one conversion for the fleet)."""
        mach, fc, a = guidance.machine, guidance.follow, guidance.assignment
        phase = mach.phase.tolist()
        a = None if a is None else a.tolist()
        slot = [a[i] if a is not None and p >= 1 else -1 for i, p in enumerate(phase)]
        if fc is None:
            path = None
        else:
            path = list(zip(fc.remaining_m.tolist(), fc.bank_rad.tolist(), fc.heading_rad.tolist(),
                            fc.flight_path_rad.tolist()))
        return (X.tolist(), velocity(X), phase, slot, path, guidance.points_m, mach.arrival_time_s.tolist(),
                mach.tight_start_own_s.tolist(), np.asarray(theta_trim, dtype=float).tolist())

    def _own(self, i: int, t: float, X: np.ndarray, fleet: tuple, field) -> OwnState:
        rows, V, phase, slot, path, points, arrival, tight, trim = fleet
        x = rows[i]
        state = X[i].copy()
        if slot[i] >= 0 and path is not None:
            point = points[i].copy()
            rem, bank, head, fpa = path[i]
        else:
            point = np.array(_NAN3)
            rem = bank = head = fpa = math.nan
        # positional, in the field order of OwnState (a hot path: see scripts/bench_mission.py)
        return OwnState(i, t, state[_IX:_IH + 1], V[i].copy(), x[_IV], x[_IPSI], x[_ITHETA] - x[_IALPHA],
                        x[_IPHI], x[_ITHETA], x[_IALPHA], x[_IBETA], state[_IP:_IR + 1], state, phase[i],
                        slot[i], point, rem, bank, head, fpa, arrival[i], tight[i], trim[i], field)

    def _inbox(self, i, t, entries, ages, pay, pay_age, states, links, weights, assignment) -> Inbox:
        reports = {}
        rows, age = entries.tolist(), ages.tolist()
        for k in range(self.n):
            if k == i:
                continue
            e = rows[k]
            heard = e[_STAMP] > -math.inf
            if not heard and not pay_age[k] < math.inf:
                continue
            row = entries[k]
            # positional, in the field order of Report (a hot path)
            reports[k] = Report(k, e[_STAMP], age[k], row[_POS:_POS + 3], row[_VEL:_VEL + 3], e[_SPEED],
                                int(e[_PHASE]) if heard else -1, e[_ARR], e[_REM], e[_TSTART], pay[k, 1:],
                                pay_age[k])
        return Inbox(t, reports, entries, ages, states, links, weights, assignment)
