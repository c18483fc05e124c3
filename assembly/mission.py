"""The assembly mission: ground station -> allocation -> phases, on one shared clock.

The loop is the guidance chain of the paper (Figure 5), run at three integer rates:

    guidance step (10 Hz):  ground station, allocation, topology (Section 3.1),
                            potential field (3.2), phase laws (3.3-3.5) -> commands
    control step  (40 Hz):  rate-sensor disturbance, ESO + backstepping (2.2) -> surfaces, throttle
    FDM step     (120 Hz):  JSBSim or the analytic eq. (1), all aircraft in lockstep

Time is always ``tick * dt`` from the FDM's integer tick counter. State lives in the FDM,
the inner loop (observer and filters), the guidance (phase machine, follower) and the
ground station; everything else is a pure function of arrays.

A scenario with ``[[faults]]`` adds :class:`assembly.loss.LossResponse` (losing an aircraft:
heartbeats, the loss notice, re-allocation, G1 repair), called at four marked places: the
start of a guidance step, the guidance step once a fault has happened, the record, and the
controls (throttle 0 after an engine failure).

A scenario with a user law (``[guidance] law = "module:Class"``, docs/laws.md) adds
:class:`assembly.onboard.law_fleet.LawFleet`: after the guidance step (which keeps the phase
machine, the coordination tables and the record running) every aircraft's law is called on its
own state and inbox, and its commands replace the built-in ones on the way to the inner loop.
The project's avoidance layers do not act then (the law flies its own); a law that fails ends
the run "failed" (:class:`assembly.onboard.law.LawError`), with every output written.

:meth:`Mission.run` is :meth:`Mission.start` and then, per guidance step,
:meth:`Mission.begin_step` (everything before the laws' commands, with what each user law is
handed) and :meth:`Mission.finish_step` (the laws' commands, the record, the flight). A driver
that decides the commands itself between the two (``assembly.env``, docs/laws.md §8) steps the
same code.
"""
from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from aircraft import (
    ATTITUDE,
    RATES,
    DisturbanceConfig,
    DisturbanceInjector,
    FDMError,
    InnerLoop,
    S,
    TrimError,
    WindField,
    common_envelope,
    euler_rate_matrix,
    load_aircraft,
    make_fdm,
)
from assembly import apf, consensus, topology
from assembly.allocation import allocate
from assembly.comms import Network
from assembly.formation import assembly_points
from assembly.ground_station import GroundStation
from assembly.guidance import FleetGuidance
from assembly.mission_outputs import DeferredInterrupt, write_outputs
from assembly.onboard.coordination import COORD
from assembly.onboard.law import PAPER_LAW, LawError
from assembly.phases import Phase
from assembly.recorder import GrowingArray, Recorder
from assembly.relay import TableRelay
from assembly.scenario import MAX_DURATION_S, Scenario
from assembly.sensors import NAVIGATION_STREAM, NavigationSensors
from assembly.stretch import stretch_paths
from assembly.topology_field import pack_field_params, topology_and_field
from simbase.angles import wrap_pi

__all__ = ["MissionOptions", "GuidanceStep", "check_compatible", "Mission", "graph_lambda2"]

_BANK_PITCH = slice(int(S.phi), int(S.phi) + 2)  # [phi, theta] (adjacent columns of S): the ESO error's


@dataclass(frozen=True)
class MissionOptions:
    """What the command line can change on top of a scenario."""

    fdm: str = "jsbsim"
    duration_s: float = 450.0
    seed: int = 0
    topology: str = "variable"  # or "static": G1 only (the ablation)
    disturbance: bool = True
    eso: bool = True
    plots: bool = True
    method: str = "numba"  # the guidance layer's kernels, or "numpy": their references

    def __post_init__(self):
        if self.fdm not in ("jsbsim", "analytic"):
            raise ValueError(f"MissionOptions fdm = {self.fdm!r}; expected 'jsbsim' or 'analytic'")
        if not (isinstance(self.duration_s, (int, float)) and math.isfinite(self.duration_s)
                and 0 < self.duration_s <= MAX_DURATION_S):
            raise ValueError(f"MissionOptions duration_s = {self.duration_s!r}; "
                             f"expected (0, {MAX_DURATION_S:g}] s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"MissionOptions seed = {self.seed!r}; expected an integer >= 0")
        if self.topology not in ("variable", "static"):
            raise ValueError(f"MissionOptions topology = {self.topology!r}; expected 'variable' or 'static'")
        if self.method not in ("numba", "numpy"):
            raise ValueError(f"MissionOptions method = {self.method!r}; expected 'numba' or 'numpy'")


@dataclass
class GuidanceStep:
    """One guidance step between :meth:`Mission.begin_step` and :meth:`Mission.finish_step`.

    Attributes
    ----------
    t : float, s, the step's time
    stop : bool, the run must stop here (the ground station or the loss notice gave up)
    X_true : (N, 12) the FDM's states at ``t`` (``aircraft.S`` order)
    X : (N, 12) the navigation states the laws read (ground speed and course in wind, noisy
        with ``[navigation]`` noise)
    events : list of (t, aircraft, event, detail), recorded by :meth:`Mission.finish_step`
    cmd : (N, 4) or None, the built-in guidance's commands [V_cmd, phi_cmd, theta_cmd, psi_cmd]
        (navigation frame; after a fault the loss response's overrides included)
    A : (N, N) or None, the topology's weights to record
    in_g1 : (N, N) bool or None, the G1 mask to record
    after_fault : bool, the loss response flies this step (``LossResponse.step``)
    views : list of N (OwnState, Inbox) or None, what each user law is handed (None: "paper")
    """

    t: float
    stop: bool
    X_true: np.ndarray
    X: np.ndarray
    events: list = field(default_factory=list)
    cmd: np.ndarray | None = None
    A: np.ndarray | None = None
    in_g1: np.ndarray | None = None
    after_fault: bool = False
    views: list | None = None


def check_compatible(scenario: Scenario, options: MissionOptions) -> None:
    """Scenario choices that need a given backend; raises ScenarioError naming the key."""
    from assembly.scenario import ScenarioError

    if scenario.faults:
        from assembly.faults import check_faults_in_run
        from simbase.schema import ConfigError

        try:
            check_faults_in_run(scenario.faults, options.duration_s, scenario.path)
        except ConfigError as exc:
            raise ScenarioError(str(exc)) from None
    w = scenario.wind
    if w.source == "jsbsim" and w.severity != "none" and options.fdm != "jsbsim":
        raise ScenarioError(f"{scenario.path}: [wind] source = \"jsbsim\": expected the jsbsim backend for "
                            f"JSBSim's native turbulence (this run uses {options.fdm!r})")


class Mission:
    """One run of a scenario.

    Parameters
    ----------
    scenario : Scenario
    options : MissionOptions
    fdm_factory : callable, optional
        ``fdm_factory(kind, n, dt_s, aero_scale)`` -> FleetFDM; default
        :func:`aircraft.fdm.make_fdm` (tests pass a wrapper to force a failure).
    """

    def __init__(self, scenario: Scenario, options: MissionOptions,
                 fdm_factory: Callable | None = None):
        self.sc = scenario
        self.opt = options
        sc = scenario
        n = sc.n
        self.n = n
        # the fleet's types (docs/aircraft.md): params of the first; the altitude band common to all
        self.params = load_aircraft(sc.aircraft.models[0])
        self.altitude_range_m = common_envelope((load_aircraft(m).envelope for m in sc.aircraft.types),
                                                "altitude_range_m")
        self.disturbance = sc.disturbance if options.disturbance else DisturbanceConfig.off()
        self.gains = sc.inner_loop_gains()
        r = sc.rates
        self.dt_fdm = r.fdm_dt_s
        self.fdm_per_control = r.fdm_per_control
        self.control_per_guidance = r.control_per_guidance
        self.dt_control = self.dt_fdm * self.fdm_per_control
        factory = fdm_factory or make_fdm
        wind_seed = _stream_seed(options.seed, 1)
        fdm_options = {}
        check_compatible(sc, options)
        native = sc.wind.jsbsim_turbulence(n, wind_seed)
        if native is not None:
            fdm_options["native_turbulence"] = native
        if len(sc.aircraft.types) == 1:  # one type: the fleet as it always was
            self.fdm = factory(options.fdm, n, self.dt_fdm, aero_scale=self.disturbance.aero_scale,
                               origin_rad=(sc.frame.origin_lat_rad, sc.frame.origin_lon_rad),
                               **self._type_option(sc.aircraft.types[0]), **fdm_options)
            self.injector = DisturbanceInjector(self.disturbance, self.params.inertia_kgm2, n)
            self.inner = InnerLoop(n, self.params, self.dt_control, gains=sc.inner_loop_gains_by_type()[
                sc.aircraft.types[0]], use_eso=options.eso)
        else:  # a mixed fleet: one fleet, inner loop and injector per type (aircraft.mixed_fleet)
            from aircraft import make_flight

            self.fdm, self.inner, self.injector = make_flight(
                options.fdm, sc.aircraft.models, self.dt_fdm, self.dt_control,
                gains_by_type=sc.inner_loop_gains_by_type(), use_eso=options.eso,
                disturbance=self.disturbance, aero_scale=self.disturbance.aero_scale,
                origin_rad=(sc.frame.origin_lat_rad, sc.frame.origin_lon_rad), fdm_factory=fdm_factory,
                **fdm_options)
        # the air (the project's wind, gusts and turbulence), stepped at the control rate
        self.wind = WindField(sc.wind, n, wind_seed, self.dt_control) if _has_project_wind(sc.wind) else None
        self._wind_ned = np.zeros((n, 3))
        self.in_wind = self.wind is not None or native is not None
        self._crab_rad = self._ground_minus_air = None
        # the network (perfect by default: then every aircraft knows every other's true state;
        # with faults a perfect link model, so that a silent aircraft's links time out)
        self.network = (None if sc.comms.is_perfect and not sc.faults else
                        Network(sc.comms, n, np.random.SeedSequence(options.seed, spawn_key=(2,)),
                                r.guidance_dt_s, method=options.method))
        self._graph_log: list[tuple[float, float, int]] = []
        self.sensors = (None if sc.navigation.is_perfect else NavigationSensors(
            sc.navigation, n, np.random.SeedSequence(options.seed, spawn_key=(NAVIGATION_STREAM,))))
        self.kinematic_w1 = bool(getattr(self.fdm, "supports_kinematic_disturbance", False))
        self.method = options.method
        # each aircraft's coordination table rides on its state messages (assembly.relay)
        self.relay = (None if self.network is None else
                      TableRelay(self.network, n, COORD.size))
        # a user law (docs/laws.md) flies its own: the project's avoidance layers stay out of it,
        # unless its class says it flies them (project_avoidance, docs/laws.md §2)
        self.laws = self._user_laws(sc) if sc.guidance.law != PAPER_LAW else None
        keep = self.laws is None or bool(getattr(self.laws.laws[0], "project_avoidance", False))
        guidance_sc = sc if keep else sc.replace(avoidance=sc.avoidance.replace(method="paper"))
        self.guidance = FleetGuidance(guidance_sc, method=options.method, relay=self.relay)
        self.strategic_plan = None  # the layered method's strategic plan, once the paths are allocated
        self._transit_s = np.zeros(n)  # planned time of each aircraft in a transit layer, s
        self.rng = np.random.default_rng(options.seed)
        links = None
        if sc.ground_station.link == "comms":  # the station's messages on the same message layer
            from assembly.comms import StationLinks

            links = StationLinks(sc.comms, n, np.random.SeedSequence(options.seed, spawn_key=(2,)),
                                 sc.ground_station.loss_probability)
        self.ground = GroundStation(sc.ground_station, n, self.rng, links)
        self.g1 = sc.g1_matrix()
        self._g1_mask = self.g1 != 0
        self.variable = options.topology == "variable"
        self._heard_all = np.ones((self.n, self.n), dtype=bool)  # a perfect network: every link heard
        # topology, field and link state in one call where the field acts on what the aircraft are told
        self._field_params = None
        if sc.comms.field_information != "sensed":
            self._field_params = pack_field_params(sc.topology, sc.apf, self.variable,
                                                   sc.outputs.link_event_weight)
        self.recorder = Recorder(n, safety=sc.safety, comm_radius_m=sc.topology.comm_radius_m,
                                 topology_log=sc.outputs.topology_log)
        self.allocation = None
        self.paths = None  # the paths flown: the allocation's, stretched where [dubins] stretch says so
        self.stretch = None  # the StretchResult of the detour method
        self.points_m = None
        self.trim_controls = None
        self.theta_trim = None
        # ---- losing an aircraft (docs/results.md "Losing an aircraft"): the faults and the response
        self.loss = None
        if sc.faults:
            from assembly.loss import LossResponse

            self.loss = LossResponse(self)

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _type_option(model: str) -> dict:
        """The FDM option of a one-type fleet: none for the A4 (the backends' default), else its type."""
        return {} if model == "a4" else {"aircraft": model}

    def _user_laws(self, sc: Scenario):
        """One ``[guidance] law`` per aircraft (:class:`assembly.onboard.law_fleet.LawFleet`), its
        payloads on the message layer; a class that refuses its parameters is a ScenarioError."""
        from assembly.law_loader import LawSpecError
        from assembly.onboard.law_fleet import PAYLOAD_FIELDS, LawConstructionError, LawFleet
        from assembly.scenario import ScenarioError
        from simbase.schema import format_value

        relay = None if self.network is None else TableRelay(self.network, self.n, PAYLOAD_FIELDS)
        try:
            return LawFleet(sc, relay=relay)
        except LawSpecError as exc:
            raise ScenarioError(f"{sc.path}: [guidance] law = {format_value(sc.guidance.law)}: "
                                f"expected {exc}") from None
        except LawConstructionError as exc:
            if not sc.guidance.params:  # no parameters to blame: the class refused the scenario
                raise ScenarioError(f"{sc.path}: [guidance] law = {format_value(sc.guidance.law)}: expected "
                                    f"a scenario the law accepts; {exc}") from None
            raise ScenarioError(f"{sc.path}: [guidance] params = {format_value(sc.guidance.params)}: "
                                f"expected parameters {sc.guidance.law} accepts; {exc}") from None

    def _start(self) -> None:
        sc = self.sc
        pos, yaw, V = sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps
        self.trim_controls = self.fdm.reset(V, pos[:, 2], yaw, pos[:, 0], pos[:, 1])
        X = self.fdm.state()
        self.theta_trim = X[:, S.theta].copy()
        self.inner.reset(self._measure(X, 0.0), self.trim_controls)
        self._wind_fresh = self.wind is not None
        if self._wind_fresh:  # the wind of the first control interval, already in the record at t = 0
            self._step_wind(X)

    def _step_wind(self, X: np.ndarray) -> None:
        """One control step of the wind field: the air each aircraft meets until the next one."""
        ws = self.wind.step(X[:, S.x:S.h + 1], X[:, S.V], X[:, S.psi])
        self.fdm.set_wind(ws.velocity_mps, ws.accel_mps2, ws.gust_rates_rps, ws.mean_mps)
        self._wind_ned = ws.velocity_mps

    def _measure(self, X: np.ndarray, t: float) -> np.ndarray:
        """What the controller sees: exact attitude, rate sensors with their disturbance (Section 4)."""
        Xm = X.copy()
        Xm[:, RATES] += self.disturbance.rate_sensor_rps(t)
        return Xm

    def _allocate(self, t: float, X: np.ndarray, received: np.ndarray | None = None) -> list:
        """Assembly points from M0 and the loose offsets, allocation, Dubins paths (Section 3.3), at the
        ground station; ``received`` (N,) bool: the aircraft that have its assignment message now (the
        others start POINT_ASSEMBLY when theirs arrives)."""
        sc, f = self.sc, self.sc.formation
        self.points_m = assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad, self.n)
        pos = X[:, [S.x, S.y, S.h]]
        radius = sc.planning_radii_m()  # (N,) for a mixed fleet planning at each type's speed
        res = allocate(pos, X[:, S.psi], self.points_m, f.heading_rad, radius, sc.dubins.max_climb_angle_rad,
                       sc.allocation.replace(kernels=self.method))
        self.allocation = res
        events = [(t, 0, "allocation",
                   f"{res.method}: " + ", ".join(f"U{a}->M{p}" for a, p in res.as_dict().items()))]
        events += [(t, 0, "allocation_change", c) for c in res.changes]
        for i, path in enumerate(res.paths):
            events.append((t, i + 1, "path_planned",
                           f"{path.word} {path.length:.0f} m to M{res.assignment[i] + 1}"))
        for i, j, c in res.exempt_crossings:
            events.append((t, 0, "paths_cross",
                           f"U{i + 1} and U{j + 1} (fixed) at x = {c.x_m:.0f} m, y = {c.y_m:.0f} m"))
        self.paths, stretch_events = self._stretch(t, res.paths)
        events += stretch_events
        profiles, strategic_events = self._strategic_layers(t, X, self.paths)
        events += strategic_events
        events += self.guidance.start_assembly(t, self.paths, res.assignment, profiles, aircraft=received)
        return events

    def _stretch(self, t: float, paths):
        """``[dubins] stretch = "detour"``: paths too short for the time-coordinated window are
        stretched through a waypoint (:mod:`assembly.stretch`, docs/model.md §8.6); the paths to
        fly and the events."""
        d, sp = self.sc.dubins, self.sc.speeds
        if d.stretch == "none":
            return tuple(paths), []
        st = stretch_paths(
            paths, sp.V_min_mps, sp.V_max_mps, d.stretch_margin, grid_step_m=d.stretch_grid_step_m,
            tolerance_m=d.stretch_tolerance_m, heading_step_rad=d.stretch_heading_step_rad,
            shortlist=d.stretch_shortlist, max_raise=d.stretch_max_raise,
            raise_step=d.stretch_raise_step,
            crossing_step_m=self.sc.allocation.crossing_step_m)
        self.stretch = st
        events = []
        for i in np.flatnonzero(st.stretched):
            p = st.paths[i]
            events.append((
                t, int(i) + 1, "path_stretched",
                f"{p.word} {p.length:.0f} m (from {paths[i].length:.0f} m; target {st.target_m:.0f} m), "
                f"waypoint ({p.waypoint[0]:.0f}, {p.waypoint[1]:.0f}) m, {p.detour_m:.0f} m from "
                f"the path's middle"))
        for i in np.flatnonzero((np.array([p.length for p in paths]) < st.target_m) & ~st.stretched):
            events.append((t, int(i) + 1, "path_not_stretched",
                           f"no detour of {paths[i].length:.0f} m reaches "
                           f"{st.target_m:.0f} m within the window"))
        return st.paths, events

    def _strategic_layers(self, t: float, X: np.ndarray, paths, aircraft=None):
        """The layered method's strategic layer: predict the plan in 4-D, resolve its conflicts with
        transit altitude layers (:mod:`assembly.deconfliction`); returns the altitude profiles (or
        None) and the events. ``aircraft``: the 0-based aircraft of ``paths`` and of the rows of
        ``X`` when they are a part of the fleet (a re-allocation after a loss; the first plan,
        kept for the summary, is then left as it is)."""
        av = self.guidance.tactical and self.guidance.avoidance
        if not av or not av.strategic:
            return None, []
        ids = np.arange(len(paths)) if aircraft is None else np.asarray(aircraft, dtype=int)
        from assembly.deconfliction import layered_altitude, plan_layers

        sc = self.sc
        L = max(p.length for p in paths)
        horizon = L / sc.speeds.V_min_mps + 60.0
        plan = plan_layers(
            paths, X[:, S.V], sc.speeds.V_min_mps, sc.speeds.V_max_mps, sc.formation.heading_rad,
            av.separation_m, av.vertical_separation_m, sc.dubins.max_climb_angle_rad, horizon,
            av.strategic_step_s, av.strategic_rounds, av.layer_spacing_m,
            self.altitude_range_m, av.strategic_basis)
        if aircraft is None:
            self.strategic_plan = plan
        events = [(t + 0.0, int(ids[c.i]) + 1, "conflict_predicted",
                   f"with U{ids[c.j] + 1} at t = {t + c.t_s:.0f} s: {c.horizontal_m:.0f} m horizontally, "
                   f"{c.vertical_m:.0f} m vertically") for c in plan.predicted]
        for i in np.flatnonzero(plan.layers_m != 0.0):
            events.append((t, int(ids[i]) + 1, "transit_layer", f"{plan.layers_m[i]:+.0f} m"))
        remaining = {(c.i, c.j) for c in plan.remaining}
        for c in plan.predicted:
            if (c.i, c.j) not in remaining:
                events.append((t, int(ids[c.i]) + 1, "conflict_resolved",
                               f"with U{ids[c.j] + 1} (altitude layers)"))
        for c in plan.remaining:
            events.append((t, int(ids[c.i]) + 1, "conflict_remaining", f"with U{ids[c.j] + 1} at t = "
                           f"{t + c.t_s:.0f} s: {c.horizontal_m:.0f} m (left to the tactical layer)"))
        climb = sc.dubins.max_climb_angle_rad
        V_plan, _ = consensus.coordinated_arrival_speed(
            np.array([p.length for p in paths]), np.ones(len(paths), bool),
            sc.speeds.V_min_mps, sc.speeds.V_max_mps, method="numpy")
        for i, (p, off) in enumerate(zip(paths, plan.layers_m)):
            if off != 0.0:  # the planned time away from the path's own altitude profile (> 1 m)
                s_m = np.linspace(0.0, p.length, 2001)
                away = np.abs(
                    layered_altitude(s_m, p.length, p.h_start_m, p.h_goal_m, p.h_goal_m + off, climb)
                    - p.altitude_at(s_m)) > 1.0
                self._transit_s[ids[i]] = float(away.mean() * p.length / V_plan[i])
        if not (plan.layers_m != 0.0).any():
            return None, events
        profiles = [
            (lambda s, p=p, off=off: layered_altitude(s, p.length, p.h_start_m, p.h_goal_m,
                                                      p.h_goal_m + off, climb))
            if off != 0.0 else None for p, off in zip(paths, plan.layers_m)]
        return profiles, events

    # ------------------------------------------------------------------ the loop
    def run(self, out_dir: Path | str | None, progress: Callable | None = None) -> dict:
        """Fly the mission, write every output into ``out_dir`` and return the summary.

        Whatever stops the run (completion, Ctrl-C, an FDM failure, the ground station giving
        up), everything recorded so far is written and the summary says why it stopped.
        ``out_dir=None`` writes nothing (the record stays in :attr:`recorder`).
        """
        out_dir = None if out_dir is None else Path(out_dir)
        wall0 = time.perf_counter()
        status, reason, fault = "completed", "", {}
        self._prepare_run()
        t = 0.0
        try:
            self._start()
            n_steps = int(round(self.opt.duration_s * self.sc.rates.guidance_hz))
            end_after = self.sc.run.end_after_complete_s
            complete_since = None
            for _ in range(n_steps):
                t = self.fdm.time_s
                if self._guidance_step(t):
                    lost_notice = self.loss.failure if self.loss is not None else ""
                    status, reason = "failed", lost_notice or self.ground.detail
                    break
                if progress is not None:
                    progress(t, Phase(self.guidance.machine.fleet_phase).name.lower())
                if end_after is not None:  # [scenario] end_after_complete_s: the assembly is the question
                    if self.guidance.machine.fleet_phase >= Phase.COMPLETE:
                        complete_since = t if complete_since is None else complete_since
                        if t - complete_since >= end_after - 1e-9:
                            break
                    else:
                        complete_since = None
            else:
                t = self.fdm.time_s
                if self.guidance.machine.fleet_phase < Phase.COMPLETE:
                    status = "failed"
                    reason = (f"the formation did not complete within {self.opt.duration_s:.0f} s "
                              f"(fleet phase {self.guidance.machine.fleet_phase.name}"
                              f"{self._why_not_complete()})")
        except KeyboardInterrupt:
            status, reason = "interrupted", f"interrupted by the user at t = {self.fdm.time_s:.2f} s"
        except TrimError as exc:  # before the first step: nothing flew
            status, reason = "failed", f"trim failed: {exc}"
            self.recorder.event(0.0, exc.aircraft or 0, "fault", str(exc))
        except LawError as exc:  # a user law raised or returned unusable commands (docs/laws.md)
            status, reason = "failed", str(exc)
            fault = {"law_failure": {"aircraft": exc.aircraft, "t_s": exc.t_s, "what": exc.what}}
            if exc.__cause__ is not None:
                fault["law_traceback"] = "".join(traceback.format_exception(exc.__cause__))
            self.recorder.event(exc.t_s, exc.aircraft, "fault", str(exc))
        except FDMError as exc:
            status, reason = "diverged", str(exc)
            fault = {"diverged_aircraft": exc.aircraft, "diverged_t_s": exc.t_s}
            self.recorder.event(exc.t_s if exc.t_s is not None else t, exc.aircraft or 0, "fault", str(exc))
        except Exception as exc:  # a bug or an unforeseen state: keep what was recorded, say why
            if _caused_by_interrupt(exc):  # Ctrl-C inside a compiled kernel (numba wraps it in a SystemError)
                status, reason = "interrupted", f"interrupted by the user at t = {self.fdm.time_s:.2f} s"
            else:
                status = "failed"
                reason = f"unexpected error at t = {self.fdm.time_s:.2f} s: {type(exc).__name__}: {exc}"
                fault = {"traceback": traceback.format_exc()}
                self.recorder.event(self.fdm.time_s, 0, "fault", reason)
        wall = time.perf_counter() - wall0
        with DeferredInterrupt() as interrupt:  # from here on Ctrl-C cannot leave a file half done
            summary = self._summary(status, reason, fault, wall)
            summary["out_dir"] = None if out_dir is None else str(out_dir)
            if out_dir is None:
                return summary
            return write_outputs(self, out_dir, summary, interrupt)

    def _prepare_run(self) -> None:
        """The run's accumulators and link state, empty (before :meth:`_start`)."""
        self._eso_t = GrowingArray(())
        self._eso_att = GrowingArray((self.n, 2))  # phi, theta
        self._eso_w1_hat = GrowingArray((self.n, 3))
        self._control_k = 0
        self._guidance_k = 0
        self._links = np.zeros((self.n, self.n), dtype=bool)
        self._apf_active = np.zeros(self.n, dtype=bool)

    def start(self) -> None:
        """The run's first instant, for a driver that steps the mission itself (``assembly.env``).

        Empties the accumulators, trims the fleet at the scenario's start and resets the inner
        loop, as :meth:`run` does before its first step; then call :meth:`begin_step` and
        :meth:`finish_step` once per guidance step (:meth:`run`'s loop is exactly that).

        Raises
        ------
        aircraft.TrimError
            The fleet cannot be trimmed at the scenario's start.
        """
        self._prepare_run()
        self._start()

    def _guidance_step(self, t: float) -> bool:
        """One guidance step and the control/FDM steps under it; True if the run must stop."""
        step = self.begin_step(t)
        if step.stop:
            return True
        self.finish_step(step)
        return False

    def begin_step(self, t: float) -> GuidanceStep:
        """The first part of a guidance step at ``t``: everything before the laws' commands.

        Faults and the ground station, the navigation state, the beliefs, the topology, the
        field and the built-in guidance step (phases, coordination tables, path follower) with
        their events; with a user law, what every aircraft's law is handed
        (:meth:`assembly.onboard.law_fleet.LawFleet.observe`).

        Parameters
        ----------
        t : float, s, the FDM's time (``self.fdm.time_s``)

        Returns
        -------
        GuidanceStep, for :meth:`finish_step` (``stop`` True: the run must stop, nothing flies)
        """
        X = X_true = self.fdm.state()
        events = []
        if self.loss is not None:  # faults, heartbeats, the loss notice (assembly.loss)
            stop, loss_events = self.loss.begin_step(t, X_true)
            events += loss_events
            if stop:
                self.recorder.events_from(events)
                return GuidanceStep(t, True, X_true, X_true)
        if not self.ground.ready:
            events += self.ground.update(t)
            if self.ground.failed:
                self.recorder.events_from(events)
                return GuidanceStep(t, True, X_true, X_true)
            if self.ground.ready:
                got_events, got = self.ground.deliver_assignment(t)
                events += self._allocate(t, X, got)
                events += got_events
        elif self.ground.assignment_pending:  # the assignment message still on its way to some
            got_events, got = self.ground.deliver_assignment(t)
            events += got_events
            if got.any():
                events += self.guidance.start_aircraft(t, got)
        X = self._navigation_state(X)  # what the guidance laws read (ground speed and course in wind)
        if self.sensors is not None:  # [navigation] noise: what each aircraft's own sensors tell it
            X = self.sensors.measure(X)
        Xh, heard, net_events = self._beliefs(t, X)
        events += net_events
        after_fault = self.loss is not None and self.loss.started
        if after_fault:  # after a fault: survivors, obstacles (assembly.loss)
            cmd, A, in_g1, step_events = self.loss.step(t, X, Xh, heard, self.theta_trim)
            events += step_events
            F = None  # the loss response forms its own field (not handed to a user law)
        else:
            if self._field_params is not None:  # the field from what the aircraft are told: one call
                tf = topology_and_field(X, Xh, self._g1_mask, self._heard_all if heard is None else heard,
                                        self._field_params, self._links, self._apf_active, self.sc.topology,
                                        self.sc.apf, method=self.method)
                topo, F = tf.topo, tf.F
                link_state = (tf.linked, tf.active, tf.links_changed, tf.field_changed)
            else:
                topo = topology.adjacency(X, self.g1, self.sc.topology, variable=self.variable, Xh=Xh,
                                          heard=heard, method=self.method)
                F, link_state = self._repulsion(X, Xh, topo), None
            A = topo.A
            if self.sc.apf.tight_range_m is not None:
                F = self._tight_field(X, Xh, A, F)
            out = self.guidance.step(t, X, A, F, theta_trim_rad=self.theta_trim, Xh=Xh, heard=heard)
            events += out.events
            events += self._topology_events(t, topo, F, link_state)
            cmd, in_g1 = out.cmd, self._g1_mask
        # a user law: what every aircraft's law is handed, its own state and inbox (docs/laws.md)
        views = (None if self.laws is None else
                 self.laws.observe(t, X, self.guidance, self.theta_trim, A=A, F=F, Xh=Xh, heard=heard))
        return GuidanceStep(t, False, X_true, X, events, cmd, A, in_g1, after_fault, views)

    def finish_step(self, step: GuidanceStep) -> None:
        """The second part of a guidance step: the laws' commands, the record, the flight.

        With a user law every aircraft's law is called on its view
        (:meth:`assembly.onboard.law_fleet.LawFleet.decide`) and its commands replace the
        built-in ones (after a fault, those of the aircraft the guidance still flies,
        :attr:`assembly.loss.LossResponse.guided`: the others fly the loss response's); the
        commands are turned into air-relative ones, the step is recorded with its events, and
        the inner loop flies them over the guidance interval (the control and FDM steps).

        Parameters
        ----------
        step : GuidanceStep, of :meth:`begin_step` (not stopped)

        Raises
        ------
        assembly.onboard.law.LawError
            A user law raised or returned unusable commands.
        aircraft.FDMError
            The FDM diverged.
        """
        t, X_true, cmd = step.t, step.X_true, step.cmd
        if step.views is not None:  # the laws' commands (docs/laws.md)
            law_cmd = self.laws.decide(t, step.views)
            if step.after_fault:  # only the aircraft the guidance flies (assembly.env: faults)
                g = self.loss.guided
                cmd = np.array(cmd, dtype=float)
                cmd[g] = law_cmd[g]
                self.loss.note_commands(cmd, g)
            else:
                cmd = law_cmd
        if self.loss is not None and not step.after_fault:
            self.loss.note_commands(cmd)
        cmd = self._air_relative(cmd)
        if step.after_fault:
            Xr, ph, u, cr, air = self.loss.record(X_true, self.guidance.phase, self._controls_now(), cmd,
                                                  self._air_now())
            self.recorder.record_step(t, ph, Xr, u, cr, step.A, step.in_g1, air=air, check=False)
        else:
            self.recorder.record_step(t, self.guidance.phase, X_true, self._controls_now(), cmd, step.A,
                                      self._g1_mask, air=self._air_now(), check=False)
        A, events = step.A, step.events
        if self.network is not None and self._guidance_k % self.sc.rates.guidance_hz == 0:
            self._graph_log.append((t, graph_lambda2(A), int(np.count_nonzero(A))))
        self._guidance_k += 1
        self.recorder.events_from(events)
        fly = getattr(self.fdm, "fly_interval", None)
        engine_out = self.loss is not None and bool(self.loss.engine_out.any())
        if fly is not None and self.wind is None and not engine_out:
            # The whole interval in one call (IntervalFDM): the same control steps as
            # _control_step's, the FDM, inner loop and injector left as that loop leaves them
            # (w1 kinematic on the analytic backend; on JSBSim the equivalent moment, which is
            # zero when w1 is off, where _control_step writes none).
            # With the project's wind the loop below runs instead: the wind field is sampled at
            # every control step (_step_wind), which the fused call does not do; after an engine
            # failure too: its throttle is overridden at every control step (LossResponse.controls).
            rec = fly(self.inner, self.injector, cmd, self.control_per_guidance, self.fdm_per_control)
            self._control_k += self.control_per_guidance
            if rec.t_s >= self.sc.outputs.eso_transient_s:
                self._accumulate_eso_error(rec.t_s, rec.X, rec.w1_hat)
            return
        for _ in range(self.control_per_guidance):
            self._control_step(cmd)

    def _navigation_state(self, X: np.ndarray) -> np.ndarray:
        """The state the guidance laws read. In still air it is the FDM's. In wind
        (docs/interpretation.md: the laws guide the aircraft over the ground) its speed is the speed
        over the ground and its heading the course, so consensus and path following act on the
        motion the formation's geometry follows; :meth:`_air_relative` turns the commands back."""
        self._crab_rad = self._ground_minus_air = None
        if not self.in_wind:
            return X
        vg = self.fdm.ground_velocity_mps()
        Xn = X.copy()
        Vg = np.linalg.norm(vg, axis=1)
        crab = wrap_pi(np.arctan2(vg[:, 1], vg[:, 0]) - X[:, S.psi])
        Xn[:, S.V] = Vg
        Xn[:, S.psi] = X[:, S.psi] + crab
        self._crab_rad, self._ground_minus_air = crab, Vg - X[:, S.V]
        return Xn

    def _air_relative(self, cmd: np.ndarray) -> np.ndarray:
        """Commands of the laws (speed over the ground, course) as the inner loop's (airspeed, heading)."""
        if self._crab_rad is None:
            return cmd
        out = cmd.copy()
        out[:, 0] = np.clip(cmd[:, 0] - self._ground_minus_air, self.sc.speeds.V_min_mps,
                            self.sc.speeds.V_max_mps)
        out[:, 3] = cmd[:, 3] - self._crab_rad  # NaN (bank only) stays NaN
        return out

    def _beliefs(self, t: float, X: np.ndarray):
        """What each aircraft knows of the others (Xh (N, N, 12), heard (N, N) or None) and the
        network's events: the true states over a perfect network, else the messages received."""
        if self.network is None:
            return topology.perfect_beliefs(X), None, []
        view = self.network.exchange(t, X)
        Xh = view.X_hat.copy()
        never = ~np.isfinite(Xh).all(axis=2)  # links never heard: no information at all
        if never.any():
            i, _ = np.nonzero(never)
            Xh[never] = X[i]  # the receiver's own state: every difference with it is 0 (and A is 0)
        events = [(e.t, e.receiver, e.event, f"from U{e.sender}: {e.detail}") for e in view.events]
        return Xh, view.heard, events

    def _tight_field(self, X: np.ndarray, Xh, A: np.ndarray, F: np.ndarray) -> np.ndarray:
        """``[apf] tight_range_m``: for the aircraft in TIGHT, the field without the pairs farther
        apart than the range (their forces, computed as the field computes them, subtracted)."""
        tight = self.guidance.machine.phase >= Phase.TIGHT
        if not tight.any() or self.sc.comms.field_information == "sensed":
            return F
        P = X[:, S.x:S.h + 1]
        Ph = P[None, :, :] if Xh is None else Xh[:, :, S.x:S.h + 1]
        d = np.linalg.norm(P[:, None, :] - Ph, axis=-1)
        far = (np.asarray(A) != 0) & (d > self.sc.apf.tight_range_m) & tight[:, None]
        if not far.any():
            return F
        return F - apf.repulsive_force(X, far, self.sc.apf, Xh=Xh, method=self.method)

    def _repulsion(self, X: np.ndarray, Xh: np.ndarray, topo,
                   present: np.ndarray | None = None) -> np.ndarray:
        """The potential field (Section 3.2) from what each aircraft knows: the positions it was told
        (only aircraft it hears and weighs repel it), or its own sensing of every aircraft within range
        (``present``: (N,) bool, the aircraft still in the simulation, the only ones to sense)."""
        c = self.sc.comms
        if c.field_information == "sensed":
            d = topology.pairwise_distances(X[:, S.x:S.h + 1])
            mask = d <= c.sensing_range_m
            if present is not None:
                mask &= present[None, :]
            return apf.repulsive_force(X, mask, self.sc.apf, method=self.method)
        return apf.repulsive_force(X, topo.A, self.sc.apf, Xh=Xh, method=self.method)

    def _air_now(self) -> np.ndarray | None:
        """[wind north, east, down, ground speed] (N, 4), m/s, or None in still air."""
        if self.wind is None and self.sc.wind.source != "jsbsim":
            return None
        air = np.empty((self.n, 4))
        air[:, 0], air[:, 1], air[:, 2] = self._wind_ned[:, 0], self._wind_ned[:, 1], -self._wind_ned[:, 2]
        vg = self.fdm.ground_velocity_mps()
        air[:, 3] = np.hypot(vg[:, 0], vg[:, 1])
        return air

    def _controls_now(self) -> np.ndarray:
        u = np.empty((self.n, 4))
        u[:, 0] = self.inner.throttle
        u[:, 1:] = self.fdm.surfaces_rad()
        return u

    def _control_step(self, cmd: np.ndarray) -> None:
        t = self.fdm.time_s
        X = self.fdm.state()
        # Section 4 disturbances, held over the control interval (w1 changes at 1.5 rad/s,
        # far below 40 Hz): the rate-sensor error on the measurement, and w1 in the kinematics
        # or, where the backend cannot take it there (JSBSim), as the equivalent body moment.
        if self.wind is not None and not self._wind_fresh:
            self._step_wind(X)
        self._wind_fresh = False
        Xm = self.injector.apply(t, X, check=False)
        if self.kinematic_w1:
            self.fdm.set_kinematic_disturbance(np.repeat(self.disturbance.w1_rps(t)[None, :], self.n, axis=0))
        elif self.disturbance.w1_on:
            self.fdm.set_disturbance_moment(self.injector.moment_nm)
        U = self.inner.update(t, Xm, cmd, check=False)
        if self.loss is not None:  # an engine failure: throttle 0 (assembly.loss)
            self.loss.controls(U)
        self.fdm.step(U, self.fdm_per_control)
        self._control_k += 1
        if t >= self.sc.outputs.eso_transient_s and self._control_k % self.control_per_guidance == 0:
            self._accumulate_eso_error(t, X)

    def _accumulate_eso_error(self, t: float, X: np.ndarray, w1_hat: np.ndarray | None = None) -> None:
        """Keep a guidance-rate sample of the ESO's w1 estimate (the error is formed at the end);
        ``w1_hat``: the estimate if the caller has it (an IntervalRecord's), else the inner loop's."""
        self._eso_t.append(t)
        self._eso_att.append(X[:, _BANK_PITCH])
        self._eso_w1_hat.append(self.inner.w1_hat if w1_hat is None else w1_hat)

    def _eso_rms_error(self) -> dict | None:
        """RMS error of the ESO's w1 estimate against w1 as the observer sees it: the rate-sensor
        disturbance d leaks into it (x1_dot = g (x2_meas - d) + w1), so the target is w1 - g d."""
        # the three columns grow together, but a Ctrl-C can land between their appends: the
        # samples are those all three hold
        k = min(len(self._eso_t), len(self._eso_att), len(self._eso_w1_hat))
        if k == 0:
            return None
        d = self.disturbance
        t = self._eso_t.view()[:k]
        att = self._eso_att.view()[:k]
        gx = euler_rate_matrix(att[..., 0].ravel(), att[..., 1].ravel()).reshape(k, self.n, 3, 3)
        sensor = np.stack([d.rate_sensor_rps(tt) for tt in t])  # (k, 3)
        w1 = np.stack([d.w1_rps(tt) for tt in t])[:, None, :] if self.kinematic_w1 else 0.0
        e = self._eso_w1_hat.view()[:k] - (w1 - np.einsum("knij,kj->kni", gx, sensor))
        return {"w1_rps": float(np.sqrt(np.mean(e * e)))}

    def _topology_events(self, t: float, topo, F: np.ndarray, link_state=None) -> list:
        """Links of G2 made and lost (weight crossing ``[outputs] link_event_weight``), field on/off;
        ``link_state``: this step's (linked, active, links_changed, field_changed) of
        :func:`assembly.topology.link_state` if already formed
        (:func:`assembly.topology_field.topology_and_field`)."""
        events = []
        if link_state is None:
            link_state = topology.link_state(topo.A2, self.sc.outputs.link_event_weight, F, self._links,
                                             self._apf_active, method=self.method)
        linked, active, links_changed, field_changed = link_state
        if links_changed:  # the Python loop only when a link changes
            changed = np.argwhere(np.triu(linked != self._links, 1))
            for i, j in changed:
                what = "link_made" if linked[i, j] else "link_lost"
                events.append((t, 0, what,
                               f"U{i + 1}-U{j + 1} G2 weight {max(topo.A2[i, j], topo.A2[j, i]):.3f} "
                               f"at {topo.distances_m[i, j]:.0f} m"))
        self._links = linked
        if field_changed:
            for i in np.flatnonzero(active != self._apf_active):
                events.append((t, int(i) + 1, "apf_on" if active[i] else "apf_off",
                               f"|F| = {np.linalg.norm(F[i]):.1f} m/s"))
        self._apf_active = active
        return events

    # ------------------------------------------------------------------ results
    def _summary(self, status: str, reason: str, fault: dict, wall_s: float) -> dict:
        rec, sc, n = self.recorder, self.sc, self.n
        sim_t = float(self.fdm.time_s)
        mach = self.guidance.machine
        s = {"status": status, "reason": reason, "fdm": self.opt.fdm, "scenario": sc.name,
             "seed": int(self.opt.seed), "topology": self.opt.topology, "disturbance": self.opt.disturbance,
             "eso": self.opt.eso, "n_aircraft": n, "sim_time_s": sim_t, "wall_time_s": wall_s,
             "realtime_factor": sim_t / wall_s if wall_s > 0 else None}
        s.update(fault)
        s["ground_station"] = {
            "status": self.ground.status, "retransmissions": int(self.ground.retransmissions),
            "ack_time_s": {str(i + 1): _num(v) for i, v in enumerate(self.ground.ack_time_s)}}
        s["assignment"] = ({str(a): p for a, p in self.allocation.as_dict().items()}
                           if self.allocation else {})
        s["arrival_times_s"] = {str(i + 1): _num(v) for i, v in enumerate(mach.arrival_time_s)}
        if self.guidance.slot_permutation:  # [formation] tight_slots = "positions" moved someone
            s["tight_slots"] = {str(a): b for a, b in self.guidance.slot_permutation.items()}
        s["phase_start_s"] = {name.lower(): _num(mach.fleet_phase_start_s.get(p))
                              for name, p in (("POINT_ASSEMBLY", Phase.POINT_ASSEMBLY),
                                              ("ACCOMPANYING", Phase.ACCOMPANYING),
                                              ("TIGHT", Phase.TIGHT), ("COMPLETE", Phase.COMPLETE))}
        if rec.n_steps:
            d, pair, tt = rec.min_separation()
            s.update(min_separation_m=d, min_separation_pair=pair, min_separation_t=tt)
            s["pair_min_separation_m"] = rec.pair_min_separation()
            s["collisions"] = rec.collisions()
            s["safety"] = rec.separation.summary()
            if n >= 3:
                w = rec.max_weight
                s["pair_2_3"] = {"min_distance_m": s["pair_min_separation_m"]["2-3"],
                                 "max_weight": float(max(w[1, 2], w[2, 1])),
                                 "in_g1": bool(self.g1[1, 2] or self.g1[2, 1])}
            else:
                s["pair_2_3"] = {}
            s.update(self._final_metrics())
            s["distance_to_arrival_m"] = self._distance_to_arrival(mach.arrival_time_s)
        else:
            s.update(min_separation_m=None, min_separation_pair=None, min_separation_t=None,
                     pair_min_separation_m={}, collisions=[])
        s["eso_rms_error"] = self._eso_rms_error()
        tac = self.guidance.tactical
        if tac is not None:
            plan = self.strategic_plan
            flown = rec.pair_min_separation() if rec.n_steps else {}
            pairs: dict[str, dict] = {}
            for c in (plan.predicted if plan else []):
                pairs.setdefault(f"{c.i + 1}-{c.j + 1}", {})["plan_m"] = float(math.hypot(c.horizontal_m,
                                                                                           c.vertical_m))
            for (i, j), d in tac.predicted_cpa.items():
                pairs.setdefault(f"{i + 1}-{j + 1}", {})["tactical_m"] = d
            for key, v in pairs.items():
                v["flown_m"] = flown.get(key)
            s["avoidance"] = {
                "method": "layered",
                "conflicts_predicted": len(plan.predicted) if plan else 0,
                "conflicts_resolved_strategic": (
                    len(plan.predicted)
                    - len({(c.i, c.j) for c in plan.remaining} & {(c.i, c.j) for c in plan.predicted}))
                if plan else 0,
                "conflicts_remaining_strategic": len(plan.remaining) if plan else 0,
                "transit_layers_m": {str(i + 1): float(v) for i, v in enumerate(plan.layers_m) if v != 0.0}
                if plan else {},
                "resolutions_tactical": int(tac.resolutions),
                # per pair: the closest approach predicted on the plan (strategic, before the layers)
                # and by the tactical layer (at its first resolution), and as flown
                "pair_closest_approach_m": dict(sorted(pairs.items())),
                "time_resolving_s": {str(i + 1): float(v) for i, v in enumerate(tac.time_off_path_s)},
                "time_in_transit_layer_s": {str(i + 1): float(v) for i, v in enumerate(self._transit_s)},
                "time_off_path_s": {str(i + 1): float(a + b) for i, (a, b) in
                                    enumerate(zip(tac.time_off_path_s, self._transit_s))},
            }
        else:
            s["avoidance"] = {"method": "paper"}
        if self.laws is not None:  # a user law (docs/laws.md): it flies its own avoidance, if any
            s["avoidance"] = {"method": "law"}
            s["guidance_law"] = {"law": self.laws.spec, "params": self.laws.params}
        if self.loss is not None:  # lost aircraft, survivors, detection, re-allocations (assembly.loss)
            s.update(self.loss.summary())
        w = sc.wind
        s["wind"] = {"steady_wind_mps": list(w.steady_wind_mps), "severity": w.severity, "source": w.source,
                     "correlation": w.correlation, "gusts": len(w.gusts)}
        if self.network is not None:
            import dataclasses as _dc

            st = _dc.asdict(self.network.stats())
            lam = [x[1] for x in self._graph_log]
            st["lambda2_min"] = float(min(lam)) if lam else None
            st["lambda2_mean"] = float(np.mean(lam)) if lam else None
            s["network"] = st
        return s

    def _distance_to_arrival(self, arrival_time_s) -> dict:
        """``{aircraft: distance flown from the start to its arrival (m)}`` (None if it did not
        arrive): the path each aircraft actually flew to its assembly point, manoeuvres included."""
        rec = self.recorder
        t = rec.t_s
        P = rec.X[:, :, [S.x, S.y, S.h]]
        step = np.nan_to_num(np.linalg.norm(np.diff(P, axis=0), axis=2))  # 0 once removed (NaN rows)
        d = np.concatenate([np.zeros((1, P.shape[1])), np.cumsum(step, axis=0)])
        return {str(i + 1): (None if ta is None or not np.isfinite(ta) else float(np.interp(ta, t, d[:, i])))
                for i, ta in enumerate(arrival_time_s)}

    def _why_not_complete(self) -> str:
        """What holds the fleet back at the end of a run that did not complete (for its reason):
        in TIGHT the slot errors against ``complete_position_error_m`` and the aircraft the
        potential field still acts on (the formation laws and the field holding each other);
        in ACCOMPANYING the speed spread against the settle threshold; before, who has not arrived."""
        mach, ph = self.guidance.machine, self.sc.phases
        members = np.flatnonzero(self.guidance.members)
        X = self.fdm.state()[members]
        fleet = mach.fleet_phase
        if fleet >= Phase.TIGHT:
            f = self.sc.formation
            _, e = consensus.formation_error(X, self.guidance.tight_offsets_m[members], f.track_point_a_m,
                                             f.track_point_b_m)
            err = np.linalg.norm(e, axis=1)
            worst = [int(k) for k in np.argsort(-err) if err[k] > ph.complete_position_error_m][:3]
            field = [int(members[k]) + 1 for k in range(members.size) if self._apf_active[members[k]]]
            text = ", ".join(f"U{members[k] + 1} {err[k]:.0f} m" for k in worst)
            out = f": slot errors {text} (complete below {ph.complete_position_error_m:g} m)" if worst else ""
            spread = float(np.ptp(X[:, S.V]))
            if spread > ph.complete_speed_spread_mps:
                out += (f"{'; ' if out else ': '}speed spread {spread:.2f} m/s (complete below "
                        f"{ph.complete_speed_spread_mps:g} m/s)")
            if field:
                out += (f"; the potential field acts on {', '.join(f'U{i}' for i in field)}: the formation "
                        "laws and the field hold each other")
            if not out:  # the test passes on the true states now: it has not held long enough
                out = (f": slot errors below {ph.complete_position_error_m:g} m and speed spread "
                       f"{spread:.2f} m/s now, not yet held {ph.complete_hold_s:g} s in every aircraft's "
                       "own view")
            return out
        if fleet == Phase.ACCOMPANYING:
            return (f": speed spread {float(np.ptp(X[:, S.V])):.2f} m/s (settles below "
                    f"{ph.accompany_settle_speed_mps:g} m/s)")
        missing = [int(i) + 1 for i in members if np.isnan(mach.arrival_time_s[i])]
        return f": not arrived {', '.join(f'U{i}' for i in missing)}" if missing else ""

    def _final_metrics(self) -> dict:
        rec, f = self.recorder, self.sc.formation
        t = rec.t_s
        sel = t >= t[-1] - self.sc.outputs.final_window_s
        members = self.guidance.members  # after a loss: the survivors' formation
        X = rec.X[sel][:, members]
        offsets = self.guidance.tight_offsets_m[members]
        errs, vs, att = [], [], []
        for Xk in X:
            # the tight offsets reordered by the allocation (offsets are listed per assembly point)
            rms, _ = consensus.formation_error(Xk, offsets, f.track_point_a_m, f.track_point_b_m)
            errs.append(rms)
            vs.append(np.ptp(Xk[:, S.V]))
            a = Xk[:, ATTITUDE]
            if np.ptp(a, axis=0).max() > math.pi:  # an angle a whole turn apart (psi is not wrapped)
                a = a[0] + consensus.wrap_pi(a - a[0])
            att.append(float(np.max(np.abs(consensus.wrap_pi(a - a.mean(axis=0))))))
        return {
            "final_formation_rms_error_m": float(np.mean(errs)), "final_speed_spread_mps": float(np.mean(vs)),
            "final_attitude_spread_rad": float(np.mean(att))}

    def extra_outputs(self) -> dict[str, str]:
        """Files beyond the recorder's: ``{file name: text}`` (``graph.csv`` with a network model)."""
        if self.network is None:
            return {}
        rows = "".join(f"{t:.10g},{lam:.10g},{k}\n" for t, lam, k in self._graph_log)
        return {"graph.csv": "t,lambda2,links\n" + rows}


def _stream_seed(seed: int, stream: int) -> int:
    """An integer seed of the run's independent random stream ``stream`` (1 wind, 2 network)."""
    return int(np.random.SeedSequence(int(seed), spawn_key=(stream,)).generate_state(1)[0])


def _has_project_wind(w) -> bool:
    """True when the project's wind field has something to generate (steady wind, gusts, turbulence)."""
    return any(v != 0.0 for v in w.steady_wind_mps) or bool(w.gusts) or w.project_turbulence


def graph_lambda2(A: np.ndarray) -> float:
    """lambda_2 of the graph actually used: the second-smallest eigenvalue of the symmetric part of
    its Laplacian, (L + L^T) / 2 (0 when the graph falls apart)."""
    L = np.diag(A.sum(axis=1)) - A
    return float(np.linalg.eigvalsh(0.5 * (L + L.T))[1]) if A.shape[0] > 1 else 0.0


def _caused_by_interrupt(exc: BaseException) -> bool:
    """True if a KeyboardInterrupt is in the chain of ``exc`` (its causes and contexts)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _num(v):
    """A float for JSON, None for NaN/None."""
    if v is None:
        return None
    v = float(v)
    return None if math.isnan(v) else v
