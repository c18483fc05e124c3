"""Losing an aircraft mid-mission: the faults, their detection, and the survivors' formation.

:class:`LossResponse` is the mission's part for ``[[faults]]`` (:mod:`assembly.faults`); the
mission calls it at four places (:mod:`assembly.mission`): at the start of each guidance step
(:meth:`LossResponse.begin_step`), for the guidance step itself once a fault has happened
(:meth:`LossResponse.step`), for what is recorded (:meth:`LossResponse.record`) and on the
controls sent to the FDM (:meth:`LossResponse.controls`).

The sequence (docs/results.md "Losing an aircraft"):

1. **Fault** at ``t_s`` (event ``aircraft_lost``). "lost": the aircraft leaves the simulation
   (recorded as NaN from then on, masked from every graph, the field and the pair safety; the
   replay marks it destroyed) and stops transmitting. "radio": it stops transmitting and
   receiving (:meth:`assembly.comms.Network.mark_gone`) and flies its last commands. "engine":
   throttle 0, a wings-level glide pitching for ``[loss] glide_speed_mps``; it leaves the
   simulation below ``exit_altitude_m`` (event ``aircraft_removed``).
2. **Detection** by heartbeats (:mod:`assembly.heartbeat`): the ground station declares the
   aircraft lost after the heartbeat time-out, or at the first heartbeat reporting the engine
   failure (event ``loss_detected``, with the latency). The aircraft's neighbours have already
   timed its links out (``link_timeout`` events of the message layer, which the mission then
   uses even where the scenario's comms are perfect: a perfect link model until the fault).
3. **Confirmation and broadcast**: the station sends the loss to every survivor by the
   protocol of Section 2.1 (:class:`assembly.ground_station.GroundStation`, the
   ``[ground_station]`` loss probability and retransmissions; events ``loss_notice_*``); once
   every survivor has acknowledged (plus ``id_assignment_delay_s``), the survivors switch
   together. Should the protocol give up, the run ends "failed" as in Section 2.1.
4. **Re-allocation** (event ``reallocation``, :mod:`assembly.reallocation`): slots by the slot
   rule; en-route survivors re-allocated with hysteresis; new paths checked for crossings and,
   under the layered avoidance, by the strategic layer's 4-D prediction; the survivors'
   desired offsets blended over ``reform_time_s``; survivors that had completed re-form.
5. **G1 repair** (event ``g1_repaired``, :func:`assembly.graphs.bypass_repair`), with lambda_2
   before and after.

Until the switch the fleet flies its old plan with what it knows: an aircraft removed from the
simulation is represented by the station's belief (its last heartbeat, dead-reckoned), as the
network represents it to its neighbours. After the switch only the survivors are members
(:meth:`assembly.guidance.FleetGuidance.set_members`); aircraft still flying outside the
formation (radio, engine, or a live aircraft declared lost) stay obstacles: they keep their
distance-based G2 weight in the potential field while their messages are heard, and the
sensed field (``[comms] field_information = "sensed"``) sees every aircraft in the simulation.
A removed aircraft's equations are still integrated by the FDM (its interface has no removal),
on a straight and level hold, but nothing reads them.

The record keeps N aircraft: rows of removed aircraft are NaN, their phase ``REMOVED``; an
aircraft flying outside the formation has the phase ``LEFT_FORMATION``.
"""

from __future__ import annotations

import math

import numpy as np

from aircraft import S, load_aircraft
from assembly import apf, topology
from assembly.faults import MIN_SURVIVORS
from assembly.graphs import bypass_repair
from assembly.ground_station import GroundStation
from assembly.heartbeat import HeartbeatMonitor
from assembly.phases import Phase
from assembly.reallocation import reallocate_en_route, survivor_slots

__all__ = ["LossResponse", "LEFT_FORMATION", "REMOVED", "PHASE_NAMES", "NOTICE_STREAM"]

LEFT_FORMATION = len(Phase)  # recorded phase of an aircraft flying outside the formation
REMOVED = len(Phase) + 1  # recorded phase of an aircraft no longer in the simulation
PHASE_NAMES = {**{int(p): p.name for p in Phase}, LEFT_FORMATION: "LEFT_FORMATION", REMOVED: "REMOVED"}
NOTICE_STREAM = 4  # spawn-key word of the loss notices' message losses under the run's seed
_NOTICE_EVENTS = {
    "command_sent": "loss_notice_sent",
    "command_lost": "loss_notice_lost",
    "command_received": "loss_notice_received",
    "ack_sent": "loss_ack_sent",
    "ack_lost": "loss_ack_lost",
    "ack_received": "loss_ack_received",
    "retransmit": "loss_notice_retransmit",
    "assembly_failed": "loss_notice_failed",
}
_FAULT_TEXT = {
    "lost": "lost: leaves the simulation and stops transmitting",
    "radio": "radio failure: silent, flies its last commands",
    "engine": "engine failure: throttle 0, gliding wings level",
}
_TIME_EPS_S = 1e-9


class LossResponse:
    """The faults of a mission and the fleet's response (module docstring).

    Parameters
    ----------
    mission : assembly.mission.Mission, before its run (reads its scenario, options and network)
    """

    def __init__(self, mission):
        sc = mission.sc
        n = mission.n
        self.mission = mission
        self.sc = sc
        self.p = sc.loss
        self.n = n
        self.kind = [""] * n
        self.fault_t_s = np.full(n, np.nan)
        for f in sc.faults:
            self.kind[f.aircraft - 1] = f.kind
            self.fault_t_s[f.aircraft - 1] = f.t_s
        self._pending = sorted((f.t_s, f.aircraft - 1) for f in sc.faults)
        self.started = False  # a fault has happened
        self.present = np.ones(n, dtype=bool)  # in the simulation
        self.members = np.ones(n, dtype=bool)  # in the formation
        self.declared = np.zeros(n, dtype=bool)
        self.engine_out = np.zeros(n, dtype=bool)  # throttle held at 0
        self.declared_t_s = np.full(n, np.nan)
        self.removed_t_s = np.full(n, np.nan)
        self.removal = [""] * n  # the ACMI event: "Destroyed" or "LeftArea"
        self.reallocation_t_s: list[float] = []
        self.repairs: list[dict] = []
        self.decisions: list[dict] = []
        self.failure = ""
        c = sc.comms
        dt = sc.rates.guidance_dt_s
        self.monitor = HeartbeatMonitor(
            n,
            self.p.heartbeat_period_s,
            self.p.heartbeat_timeout_s,
            self.p.heartbeat_loss_probability,
            c.latency_s,
            c.jitter_s,
            dt,
            mission.opt.seed,
        )
        self._notice: GroundStation | None = None
        self._notice_ids = np.zeros(0, dtype=int)
        self._notices = 0
        self._switch_due = False
        self._hold = np.full((n, 4), np.nan)  # held commands: radio (last), removed/left (straight, level)
        self._hold_h = np.full(n, np.nan)
        self._radio_hold = np.zeros(n, dtype=bool)  # holding the last commands (radio failure)
        self._last_cmd = np.full((n, 4), np.nan)
        self._remaining = None
        envelopes = [load_aircraft(m).envelope for m in sc.aircraft.types]
        self.glide_speed_mps = (
            sc.speeds.V_min_mps if self.p.glide_speed_mps is None else self.p.glide_speed_mps
        )
        self.exit_altitude_m = (
            max(e.altitude_range_m[0] for e in envelopes) if self.p.exit_altitude_m is None
            else self.p.exit_altitude_m
        )
        self.assignment = None  # each aircraft's point once allocated (re-allocations included)

    # ------------------------------------------------------------------ 1-3: faults, detection, notice
    def begin_step(self, t: float, X: np.ndarray) -> tuple[bool, list]:
        """Faults due, heartbeats and declarations, the loss notice (before the guidance step).

        Parameters
        ----------
        t : float, s
        X : (N, 12) the true states

        Returns
        -------
        (stop, events): stop is True when the loss notice failed (the run ends "failed",
        :attr:`failure` says why).
        """
        events: list = []
        while self._pending and self._pending[0][0] <= t + _TIME_EPS_S:
            tf, i = self._pending.pop(0)
            events += self._fault(t, i, X)
        for i in np.flatnonzero(self.engine_out & self.present):  # a glider below the exit altitude leaves
            if X[i, S.h] < self.exit_altitude_m:
                events += self._remove(
                    t,
                    int(i),
                    X,
                    "LeftArea",
                    f"left the simulation at h = {X[i, S.h]:.0f} m (below {self.exit_altitude_m:g} m)",
                )
        for i, why in self.monitor.update(t, X):
            events += self._declare(t, i, why, X)
        if (self.members & ~self.declared).sum() < MIN_SURVIVORS:  # only possible with lost heartbeats
            self.failure = (
                f"fewer than {MIN_SURVIVORS} aircraft are left in the formation "
                f"(declared lost: {', '.join(str(k + 1) for k in np.flatnonzero(self.declared))})"
            )
            return True, events
        if self._notice is not None:
            for e in self._notice.update(t):
                if e.event == "ids_assigned":
                    continue
                who = 0 if e.aircraft == 0 else int(self._notice_ids[e.aircraft - 1]) + 1
                events.append((e.t, who, _NOTICE_EVENTS.get(e.event, e.event), e.detail))
            if self._notice.failed:
                self.failure = f"the loss notice did not reach every survivor: {self._notice.detail}"
                return True, events
            if self._notice.ready:
                self._notice = None
                self._switch_due = True
        return False, events

    def _fault(self, t: float, i: int, X: np.ndarray) -> list:
        kind = self.kind[i]
        self.started = True
        net = self.mission.network
        if kind in ("lost", "radio"):
            self.monitor.sending[i] = False
            if net is not None:
                net.mark_gone(i)
        if kind == "radio":  # the last commands (straight and level before any was sent)
            if np.isfinite(self._last_cmd[i, [0, 1, 2]]).all():
                self._hold[i] = self._last_cmd[i]
                self._radio_hold[i] = True
            else:
                self._hold[i] = self._level(i, X)
        elif kind == "engine":
            self.monitor.engine_out[i] = True
            self.engine_out[i] = True
        ev = [(t, i + 1, "aircraft_lost", f"{_FAULT_TEXT[kind]} (fault at t = {self.fault_t_s[i]:g} s)")]
        if kind == "lost":
            ev += self._remove(t, i, X, "Destroyed", "destroyed: removed from the simulation")
        return ev

    def _remove(self, t: float, i: int, X: np.ndarray, acmi_event: str, text: str) -> list:
        self.present[i] = False
        self.engine_out[i] = False
        self.removed_t_s[i] = t
        self.removal[i] = acmi_event
        self._hold[i] = self._level(i, X)
        return [(t, i + 1, "aircraft_removed", text)]

    def _level(self, i: int, X: np.ndarray) -> np.ndarray:
        """Straight and level at the present speed and altitude (NaN heading: wings level)."""
        self._hold_h[i] = X[i, S.h]
        sp = self.sc.speeds
        return np.array([float(np.clip(X[i, S.V], sp.V_min_mps, sp.V_max_mps)), 0.0, np.nan, np.nan])

    def _declare(self, t: float, i: int, why: str, X: np.ndarray) -> list:
        self.started = True
        self.declared[i] = True
        self.declared_t_s[i] = t
        tf = self.fault_t_s[i]
        if math.isfinite(tf) and t >= tf - _TIME_EPS_S:
            what = (
                f"heartbeat {'reports an engine failure' if why == 'engine' else 'time-out'}; "
                f"detection latency {t - tf:.2f} s"
            )
        else:  # a live aircraft whose heartbeats were lost: it leaves the formation
            what = "heartbeat time-out without a fault (heartbeats lost): it leaves the formation"
            self._hold[i] = self._level(i, X)
        events = [(t, i + 1, "loss_detected", what)]
        if not self.mission.ground.ready:
            self.mission.ground.withdraw(i)
        survivors = np.flatnonzero(self.members & ~self.declared)
        rng = np.random.default_rng(
            np.random.SeedSequence(int(self.mission.opt.seed), spawn_key=(NOTICE_STREAM, self._notices))
        )
        self._notices += 1
        self._notice = GroundStation(self.sc.ground_station, survivors.size, rng,
                                     labels=[int(k) + 1 for k in survivors])
        self._notice_ids = survivors
        return events

    # ------------------------------------------------------------------ the guidance step
    def step(self, t: float, X: np.ndarray, Xh, heard, theta_trim_rad: np.ndarray):
        """The mission's guidance step once a fault has happened (module docstring).

        Parameters
        ----------
        t : float, s
        X : (N, 12) the navigation states (the mission's)
        Xh, heard : the network's beliefs (N, N, 12) and heard links (N, N) or None
        theta_trim_rad : (N,) trim pitch

        Returns
        -------
        cmd (N, 4) in the navigation frame, the weights A (N, N) and G1 mask (N, N) to record,
        the events.
        """
        m = self.mission
        events: list = []
        if self._switch_due and m.allocation is not None:
            self._switch_due = False
            events += self._switch(t, X)
        Xg = np.array(X, dtype=float)
        for i in np.flatnonzero(~self.present):  # what the fleet knows of an aircraft no longer there
            b = self.monitor.belief(t, int(i))
            if np.all(np.isfinite(b)):
                Xg[i] = b
        topo = topology.adjacency(
            Xg, m.g1, self.sc.topology, variable=m.variable, Xh=Xh, heard=heard, method=m.method
        )
        F = self._field(t, Xg, Xh, topo)
        inside = np.outer(self.members, self.members)
        A_cons = topo.A * inside
        known = (topo.A != 0) & self.present[None, :]
        out = m.guidance.step(
            t, Xg, A_cons, F, theta_trim_rad=theta_trim_rad, Xh=Xh, heard=heard, known=known
        )
        self._remaining = out.remaining_m
        events += out.events
        events += m._topology_events(t, topo, F)
        cmd = np.array(out.cmd, dtype=float)
        self._last_cmd[self.present] = cmd[self.present]
        self._override(X, cmd, theta_trim_rad)
        live = np.outer(self.present, self.present)
        return cmd, topo.A * live, m._g1_mask & live, events

    def _field(self, t: float, X: np.ndarray, Xh, topo) -> np.ndarray:
        """The potential field: the mission's (:meth:`assembly.mission.Mission._repulsion`, only the
        aircraft in the simulation sensed), and, with communicated information and
        ``silent_avoidance_s`` > 0, the dead-reckoned last positions of the aircraft declared lost
        by time-out in the last ``silent_avoidance_s`` (the network keeps extrapolating them)."""
        m = self.mission
        silent = (
            self.declared
            & ~self.engine_out
            & (t - self.declared_t_s <= self.p.silent_avoidance_s)
            & np.array([k != "engine" for k in self.kind])
        )
        if self.sc.comms.field_information == "sensed" or not silent.any() or Xh is None:
            return m._repulsion(X, Xh, topo, present=self.present)
        mask = (topo.A != 0) | silent[None, :]
        np.fill_diagonal(mask, False)
        return apf.repulsive_force(X, mask, self.sc.apf, Xh=Xh, method=m.method)

    def _override(self, X: np.ndarray, cmd: np.ndarray, th0: np.ndarray) -> None:
        """Commands of the aircraft that no longer fly the guidance's (in place)."""
        tau = self.sc.guidance.standby_altitude_time_constant_s
        climb = self.sc.dubins.max_climb_angle_rad
        held = np.isfinite(self._hold[:, 0])
        radio = self._radio_hold & self.present
        cmd[radio] = self._hold[radio]
        level = held & ~radio
        if level.any():  # straight and level: the altitude held as in STANDBY
            V = np.maximum(X[level, S.V], 1.0)
            gam = np.clip((self._hold_h[level] - X[level, S.h]) / (V * tau), -climb, climb)
            cmd[level] = np.column_stack(
                [self._hold[level, 0], np.zeros(V.size), th0[level] + gam, np.full(V.size, np.nan)]
            )
        glide = self.engine_out & self.present
        if glide.any():  # wings level, pitching for the glide speed
            lim = self.p.glide_flight_path_limit_rad
            gam = np.clip(
                self.p.glide_flight_path_rad
                + self.p.glide_speed_gain_rad_per_mps * (X[glide, S.V] - self.glide_speed_mps),
                -lim,
                lim,
            )
            cmd[glide] = np.column_stack(
                [
                    np.full(gam.size, self.glide_speed_mps),
                    np.zeros(gam.size),
                    th0[glide] + gam,
                    np.full(gam.size, np.nan),
                ]
            )

    def note_commands(self, cmd: np.ndarray, aircraft: np.ndarray | None = None) -> None:
        """The commands flown at a step (a radio failure holds the last ones).

        Parameters
        ----------
        cmd : (N, 4) the step's commands in the navigation frame
        aircraft : (N,) bool, optional, the aircraft whose commands these are (None: all)
        """
        if aircraft is None:
            self._last_cmd[:] = cmd
        else:
            self._last_cmd[aircraft] = cmd[aircraft]

    @property
    def guided(self) -> np.ndarray:
        """(N,) bool: the aircraft flying the guidance's commands: in the simulation, neither
        holding (a radio failure, a live aircraft declared lost) nor gliding (an engine failure)."""
        return self.present & ~np.isfinite(self._hold[:, 0]) & ~self.engine_out

    # ------------------------------------------------------------------ 4-5: the switch
    def _switch(self, t: float, X: np.ndarray) -> list:
        m = self.mission
        g = m.guidance
        lost = np.flatnonzero(self.declared & self.members)
        survivors = self.members & ~self.declared
        events: list = []
        rep = bypass_repair(m.g1, lost, members=np.flatnonzero(self.members))
        if not rep.strongly_connected:  # cannot happen for a strongly connected G1 (graphs docstring)
            raise RuntimeError(
                f"G1 repair left the survivors {np.flatnonzero(survivors) + 1} not strongly connected"
            )
        m.g1 = rep.A
        m._g1_mask = rep.A != 0
        added = ", ".join(f"{a}->{b}" for a, b in rep.added) or "none needed"
        events.append(
            (
                t,
                0,
                "g1_repaired",
                f"without U{', U'.join(str(i + 1) for i in lost)}: bypass edges "
                f"{added}; strongly connected; lambda_2 {rep.lambda2_before:.4f} -> "
                f"{rep.lambda2_after:.4f}",
            )
        )
        self.repairs.append(
            {
                "t_s": t,
                "lost": [int(i) + 1 for i in lost],
                "bypass_edges": [list(e) for e in rep.added],
                "lambda2_before": rep.lambda2_before,
                "lambda2_after": rep.lambda2_after,
            }
        )
        if self.assignment is None:
            self.assignment = np.asarray(m.allocation.assignment, dtype=int).copy()
        self.assignment = survivor_slots(self.assignment, survivors, self.p.slot_rule)
        detail = self._en_route(t, X, survivors, events)
        self.reallocation_t_s.append(t)
        events.append(
            (
                t,
                0,
                "reallocation",
                f"survivors U{', U'.join(str(i + 1) for i in np.flatnonzero(survivors))}"
                f" keep their slots (slot rule {self.p.slot_rule}); {detail}",
            )
        )
        events += g.set_members(t, survivors, self.assignment, self.p.reform_time_s)
        self.members = survivors
        return events

    def _en_route(self, t: float, X: np.ndarray, survivors: np.ndarray, events: list) -> str:
        """Re-allocation of the survivors still flying to their points; returns the decision text."""
        m, g, sc = self.mission, self.mission.guidance, self.sc
        E = np.flatnonzero(survivors & (g.machine.phase == int(Phase.POINT_ASSEMBLY)))
        if not self.p.reassign_en_route or E.size == 0:
            return "nobody en route" if E.size == 0 else "en-route re-allocation off"
        remaining = (
            np.array([g.paths[i].length for i in E])
            if self._remaining is None or not np.all(np.isfinite(self._remaining[E]))
            else self._remaining[E]
        )
        pts = np.array([g.points_m[i] for i in E])
        ids = self.assignment[E]
        radius = sc.planning_radii_m()
        radius = radius[E] if np.ndim(radius) else radius  # the survivors' own, in a mixed fleet
        d = reallocate_en_route(
            E,
            X[E][:, [S.x, S.y, S.h]],
            X[E, S.psi],
            pts,
            ids,
            remaining,
            sc.formation.heading_rad,
            radius,
            sc.dubins.max_climb_angle_rad,
            sc.allocation.replace(kernels=m.method),
            self.p.reassign_min_gain_m,
            self.p.reassign_min_gain_fraction,
        )
        self.decisions.append(
            {
                "t_s": t,
                "aircraft": [int(i) + 1 for i in E],
                "reassigned": d.reassigned,
                "present_m": d.present_m,
                "new_m": d.new_m,
                "gain_m": d.gain_m,
                "threshold_m": d.threshold_m,
            }
        )
        if not d.reassigned:
            return d.reason
        res = d.result
        for k, i in enumerate(E):
            events.append(
                (
                    t,
                    int(i) + 1,
                    "path_planned",
                    f"{res.paths[k].word} {res.paths[k].length:.0f} m to "
                    f"M{d.assignment[k] + 1} (re-allocation)",
                )
            )
        for a, b, c in res.exempt_crossings:
            events.append(
                (
                    t,
                    0,
                    "paths_cross",
                    f"U{E[a] + 1} and U{E[b] + 1} (fixed) at x = {c.x_m:.0f} m, "
                    f"y = {c.y_m:.0f} m (re-allocation)",
                )
            )
        profiles, strategic = m._strategic_layers(t, X[E], list(res.paths), aircraft=E)
        events += strategic
        g.replan(E, list(res.paths), profiles)
        self.assignment[E] = d.assignment
        return d.reason

    # ------------------------------------------------------------------ record, controls
    def record(self, X: np.ndarray, phase: np.ndarray, controls: np.ndarray, cmd: np.ndarray, air):
        """What the recorder keeps of this step: removed aircraft NaN, phases marked, the
        engine-out throttle 0. Returns (X, phase, controls, cmd, air)."""
        gone = ~self.present
        ph = np.array(phase, dtype=int)
        ph[~self.members & self.present] = LEFT_FORMATION
        ph[gone] = REMOVED
        u = np.array(controls, dtype=float)
        u[self.engine_out & self.present, 0] = 0.0
        if not gone.any():
            return X, ph, u, cmd, air
        X = np.array(X, dtype=float)
        X[gone] = np.nan
        u[gone] = np.nan
        cmd = np.array(cmd, dtype=float)
        cmd[gone] = np.nan
        if air is None:  # still air: the recorder's own columns (no wind, the horizontal airspeed)
            air = np.zeros((self.n, 4))
            air[:, 3] = X[:, S.V] * np.cos(X[:, S.theta] - X[:, S.alpha])
        air = np.array(air, dtype=float)
        air[gone] = np.nan
        return X, ph, u, cmd, air

    def controls(self, U: np.ndarray) -> None:
        """Throttle 0 for the aircraft whose engine failed (in place on the (N, 4) controls)."""
        if self.engine_out.any():
            U[self.engine_out & self.present, 0] = 0.0

    # ------------------------------------------------------------------ outputs
    @property
    def removals(self) -> dict:
        """``{aircraft index: (t_s, "Destroyed" | "LeftArea")}`` of the aircraft removed (ACMI)."""
        return {int(i): (float(self.removed_t_s[i]), self.removal[i]) for i in np.flatnonzero(~self.present)}

    @property
    def losses(self) -> list:
        """``[(aircraft 1-based, fault time s, kind)]`` for the figures."""
        return [
            (i + 1, float(self.fault_t_s[i]), self.kind[i])
            for i in range(self.n)
            if math.isfinite(self.fault_t_s[i]) and self.fault_t_s[i] <= self.mission.fdm.time_s
        ]

    def _separation_after(self, t0: float):
        rec = self.mission.recorder
        if rec.n_steps == 0:
            return None, None, None
        return _pair_min_after(rec.t_s, rec.X[:, :, [S.x, S.y, S.h]], t0)

    def summary(self) -> dict:
        """The summary keys of a run with faults (docs/outputs.md)."""
        mach = self.mission.guidance.machine
        faults = []
        for i in range(self.n):
            if not (math.isfinite(self.fault_t_s[i]) or self.declared[i]):
                continue
            tf, td = self.fault_t_s[i], self.declared_t_s[i]
            faults.append(
                {
                    "aircraft": i + 1,
                    "kind": self.kind[i] or "none",
                    "t_s": _num(tf),
                    "detected_t_s": _num(td),
                    "detection_latency_s": _num(td - tf)
                    if math.isfinite(tf) and td >= tf - _TIME_EPS_S
                    else None,
                    "removed_t_s": _num(self.removed_t_s[i]),
                }
            )
        t_fault = [f["t_s"] for f in faults if f["t_s"] is not None and f["t_s"] <= self.mission.fdm.time_s]
        last_switch = self.reallocation_t_s[-1] if self.reallocation_t_s else None
        done = [c for c in mach.completions_s if last_switch is not None and c >= last_switch]
        reform = (
            (done[0] - max(t_fault)) if (done and t_fault and bool(self.members.sum() < self.n)) else None
        )
        after = self._separation_after(min(t_fault)) if t_fault else (None, None, None)
        return {
            "faults": faults,
            "min_separation_after_loss_m": after[0],
            "min_separation_after_loss_pair": after[1],
            "min_separation_after_loss_t_s": after[2],
            "lost_aircraft": [int(i) + 1 for i in np.flatnonzero(self.declared)],
            "survivors": [int(i) + 1 for i in np.flatnonzero(self.members)],
            "detection_latency_s": {
                str(f["aircraft"]): f["detection_latency_s"]
                for f in faults
                if f["detection_latency_s"] is not None
            },
            "reallocation_t_s": list(self.reallocation_t_s),
            "time_to_reform_s": reform,
            "g1_repairs": self.repairs,
            "en_route_reallocations": self.decisions,
            "heartbeats": {"sent": int(self.monitor.sent.sum()), "lost": int(self.monitor.lost.sum())},
        }


def _pair_min_after(t_s: np.ndarray, P: np.ndarray, t0: float, chunk: int = 256):
    """Smallest distance between two aircraft both in the simulation at or after ``t0``: (m, "i-j", t)
    or Nones. ``P`` (T, N, 3) positions, NaN for aircraft no longer there."""
    k0 = int(np.searchsorted(t_s, t0 - _TIME_EPS_S))
    n = P.shape[1]
    iu, ju = np.triu_indices(n, 1)
    best = (np.inf, None, None)
    for a in range(k0, t_s.size, chunk):
        Q = P[a : a + chunk]
        d = np.linalg.norm(Q[:, iu] - Q[:, ju], axis=-1)
        if np.isnan(d).all():
            continue
        k, q = np.unravel_index(int(np.nanargmin(d)), d.shape)
        if d[k, q] < best[0]:
            best = (float(d[k, q]), f"{iu[q] + 1}-{ju[q] + 1}", float(t_s[a + k]))
    return best if best[1] is not None else (None, None, None)


def _num(v):
    if v is None:
        return None
    v = float(v)
    return None if math.isnan(v) else v
