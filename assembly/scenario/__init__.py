"""Scenario files: the declared schema of every section, loading and validation.

A scenario is a TOML file (``data/scenarios/*.toml``). Each ``[section]`` is a frozen
dataclass declared with :func:`simbase.schema.param` (type, unit, range, default, meaning),
here or in the module that uses it (:data:`SECTIONS` lists them all). Loading is strict:

* every value has the exact type (a bool is not a number, a string is not a bool), is
  finite and in range; per-aircraft lists have N entries; aircraft and point numbers are
  in 1..N;
* the sections must agree with each other (:func:`load_scenario` lists the rules: the
  speed envelope, start altitudes inside the aircraft data's envelope, the field range
  below the tight spacing and R_c, the formation heading along the track A -> B, ...);
* any error raises :class:`ScenarioError`, ONE line naming the file, ``[section] key``,
  the value and what was expected.

A section left out of a file gets its declared defaults, which are the project's
documented choices (docs/scenario_keys.md, generated from these declarations by
:func:`scenario_key_table`).

Keys ending in ``_deg`` are converted to the field ``<name>_rad`` on loading: files are
written for people, everything inside is SI and radians.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from aircraft import (
    DisturbanceConfig,
    InnerLoopGains,
    WindParams,
    available_aircraft,
    common_envelope,
    load_aircraft,
)
from assembly.allocation import AllocationParams
from assembly.apf import ApfParams
from assembly.comms import CommsParams
from assembly.faults import FaultEntry, LossParams, check_loss_params, parse_faults
from assembly.graphs import g1_edges as generated_g1_edges
from assembly.graphs import strong_components
from assembly.law_loader import LawSpecError, load_law_class, parse_law_spec
from assembly.onboard.law import PAPER_LAW
from assembly.path_following import PathFollowerGains
from assembly.sensors import NavigationParams
from assembly.separation import SafetyParams
from assembly.shapes import SHAPES, VERTICAL_RULES, formation_offsets
from assembly.stretch import STRETCH_METHODS
from assembly.topology import TopologyParams
from simbase.schema import (
    ConfigError,
    Described,
    FieldError,
    Section,
    describe,
    file_key,
    format_value,
    load_section,
    param,
    section_fields,
)
from simbase.units import DEG_TO_RAD

__all__ = [
    "ScenarioError", "START_TOO_CLOSE", "START_CONFLICT", "START_OUTSIDE_LIMITS",
    "Scenario", "load_scenario", "resolve_path", "SECTIONS", "scenario_key_table",
    "apply_overrides", "MAX_DURATION_S", "SCENARIO_DIR",
    "RunSettings", "Rates", "AircraftSet", "Speeds", "GroundStationParams", "Formation", "Phases",
    "AllocationParams", "Dubins", "Gains", "GuidanceParams", "AvoidanceParams", "OutputParams", "FrameParams",
    "LossParams", "FaultEntry", "FAULTS_KEY", "common_envelope",
]

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "data" / "scenarios"
MAX_DURATION_S = 86400.0  # a sane bound on simulated time (24 h); the recorder grows with the run
MAX_AIRCRAFT = 200  # the largest fleet a scenario may declare
DEG = DEG_TO_RAD


class ScenarioError(ConfigError):
    """A scenario file is missing, unreadable or invalid (one line: file, key, value, expected).

    ``kind`` names the rule a few errors break, for the campaigns' redraw reasons:
    :data:`START_TOO_CLOSE`, :data:`START_CONFLICT`, :data:`START_OUTSIDE_LIMITS`, or "" for every other.
    """

    def __init__(self, message: str, kind: str = ""):
        super().__init__(message)
        self.kind = kind


START_TOO_CLOSE = "start_too_close"  # two starts within the [safety] collision radius
START_CONFLICT = "start_conflict"  # two start states would pass within it inside the start horizon
START_OUTSIDE_LIMITS = "start_outside_limits"  # a start speed or altitude outside the limits


# ---------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class RunSettings(Section):
    """``[scenario]``: what the file is and how long it flies."""

    name: str = param("", "name of the scenario (reports, output folders)", default_text="the file's name")
    description: str = param("", "one line for people")
    duration_s: float = param(450.0, "simulated time of a run (the paper's formation completes at ~330 s)",
                              unit="s", lo=0.0, hi=MAX_DURATION_S, lo_open=True)
    seed: int = param(0, "seed of every random draw of a run (message loss, ...)", unit="1", lo=0)
    end_after_complete_s: float | None = param(
        None, "end the run this long after the fleet has COMPLETE (status completed), instead of flying the "
        "whole duration: for campaigns whose question is the assembly (a fault scheduled later is then not "
        "flown)", unit="s", lo=0.0, optional=True, default_text="none: fly the whole duration")


@dataclass(frozen=True)
class Rates(Section):
    """``[rates]``: the three integer rates on the FDM's tick counter."""

    fdm_hz: int = param(120, "FDM integration rate (JSBSim's default)", unit="Hz", lo=1, hi=2000)
    control_hz: int = param(40, "inner loop (ESO + backstepping) rate, an integer divisor of fdm_hz",
                            unit="Hz", lo=1, hi=2000)
    guidance_hz: int = param(10, "guidance rate, an integer divisor of control_hz", unit="Hz", lo=1, hi=2000)

    def check(self):
        if self.fdm_hz % self.control_hz:
            raise FieldError("control_hz", self.control_hz, f"an integer divisor of fdm_hz = {self.fdm_hz}")
        if self.control_hz % self.guidance_hz:
            raise FieldError("guidance_hz", self.guidance_hz,
                             f"an integer divisor of control_hz = {self.control_hz}")

    @property
    def fdm_dt_s(self) -> float:
        return 1.0 / self.fdm_hz

    @property
    def guidance_dt_s(self) -> float:
        return 1.0 / self.guidance_hz

    @property
    def fdm_per_control(self) -> int:
        return self.fdm_hz // self.control_hz

    @property
    def control_per_guidance(self) -> int:
        return self.control_hz // self.guidance_hz


def _aircraft_models(value):
    """``[aircraft] model``: one data-file name, or a list of them (one per aircraft, checked against N
    in :meth:`AircraftSet.check`); a list of one type is that type."""
    known = tuple(available_aircraft())
    want = f"one of {', '.join(repr(m) for m in known)} (data/aircraft), or a list of them, one per aircraft"
    if isinstance(value, str):
        if value not in known:
            raise FieldError("", value, want)
        return value
    if isinstance(value, (list, tuple)) and value:
        for k, m in enumerate(value):
            if not isinstance(m, str) or m not in known:
                raise FieldError(f"[{k}]", m, want)
        return value[0] if len(set(value)) == 1 else tuple(value)
    raise FieldError("", value, want)


@dataclass(frozen=True)
class AircraftSet(Section):
    """``[aircraft]``: the fleet when the assembly command is confirmed (Table 1)."""

    position_m: np.ndarray = param(doc="start positions [x north, y east, h up], one row per aircraft",
                                   unit="m", kind="array", shape=("N", 3), required=True)
    yaw_rad: np.ndarray = param(doc="start headings (from north towards east)", unit="rad", kind="array",
                                shape=("N",), file_unit="deg", required=True)
    speed_mps: np.ndarray = param(doc="start true airspeeds, inside [V_min, V_max]", unit="m/s", kind="array",
                                  shape=("N",), lo=0.0, lo_open=True, required=True)
    model: str | tuple = param(
        "a4", "aircraft type: one data-file name of data/aircraft for the whole fleet, or a list with one "
        "per aircraft (a mixed fleet, docs/aircraft.md)", kind="custom", parse=_aircraft_models,
        type_text="a name of data/aircraft or a list of N names")
    other_type_gains: str = param(
        "rule", "inner-loop gains of every type but the A4: rule (from the type's own trim and modes, "
        "docs/model.md §14) or inner_loop (the [inner_loop] table's, tuned for the A4); the A4 flies the "
        "table's", choices=("rule", "inner_loop"))
    checked_types_only: bool = param(
        True, "fly only types whose inner loop passed the full inner-loop check on both backends with "
        "the gains this scenario gives them (data/inner_loop_checks.json, docs/aircraft.md \"Which types a "
        "fleet may fly\"); false flies any type of data/aircraft")
    start_conflict_horizon_s: float = param(
        6.0, "starts whose straight-line motion brings a pair within the collision radius "
        "sooner than this are rejected: from a standing start the A4 needs "
        "about 6 s to open z_min (roll-in 1.5 s, then 40 deg bank by both; "
        "or 8 deg climb and descent after 2 s)", unit="s", lo=0.0, hi=60.0)

    def check(self):
        n = self.position_m.shape[0]
        if not 2 <= n <= MAX_AIRCRAFT:
            raise FieldError("position_m", Described(f"{n} aircraft"), f"2 to {MAX_AIRCRAFT} aircraft")
        for key, a in (("yaw_deg", self.yaw_rad), ("speed_mps", self.speed_mps)):
            if a.shape != (n,):
                raise FieldError(key, Described(f"{a.shape[0]} entries"), f"{n} entries, one per aircraft")
        if not isinstance(self.model, str) and len(self.model) != n:
            raise FieldError("model", list(self.model),
                             f"one type for the fleet or {n} entries, one per aircraft")

    @property
    def n(self) -> int:
        return int(self.position_m.shape[0])

    @property
    def models(self) -> tuple[str, ...]:
        """(N,) the type of every aircraft (data-file names), in aircraft order."""
        return (self.model,) * self.n if isinstance(self.model, str) else tuple(self.model)

    @property
    def types(self) -> tuple[str, ...]:
        """The distinct types of the fleet, in order of first appearance."""
        return tuple(dict.fromkeys(self.models))

    def gain_set(self, model: str) -> str:
        """The gains type ``model`` flies: ``"default"`` (the [inner_loop] table's; always the A4's)
        or ``"rule"`` (:func:`aircraft.gain_rule.gains_for`), by ``other_type_gains``."""
        return "default" if model == "a4" or self.other_type_gains == "inner_loop" else "rule"


@dataclass(frozen=True)
class Speeds(Section):
    """``[speeds]``: the fleet's commanded speed envelope (Table 2)."""

    V_min_mps: float = param(130.0, "lowest commanded speed (Table 2)", unit="m/s", lo=0.0, lo_open=True,
                             source="paper")
    V_max_mps: float = param(170.0, "highest commanded speed (Table 2)", unit="m/s", lo=0.0, lo_open=True,
                             source="paper")

    def check(self):
        if not self.V_min_mps < self.V_max_mps:
            raise FieldError("V_max_mps", self.V_max_mps, f"a value above V_min_mps = {self.V_min_mps:g}")


@dataclass(frozen=True)
class GroundStationParams(Section):
    """``[ground_station]``: the assembly-command protocol of Section 2.1 (its numbers are choices)."""

    loss_probability: float = param(
        0.2, "each command and each acknowledgement is lost with this probability",
        unit="1", lo=0.0, hi=0.99)
    retransmit_interval_s: float = param(
        1.0, "the station retransmits to silent aircraft this often", unit="s",
        lo=0.0, hi=600.0, lo_open=True)
    max_retransmissions: int = param(10, "then the run ends \"failed\"", unit="1", lo=0, hi=10000)
    id_assignment_delay_s: float = param(0.5, "time from the last acknowledgement to the identifiers",
                                         unit="s", lo=0.0, hi=600.0)
    ack_delay_steps: int = param(
        1, "guidance steps from an acknowledgement to its arrival at the station "
        "(link = comms: from the command's reception to the acknowledgement's sending)",
        unit="1", lo=1, hi=1000)
    link: str = param(
        "own", "own: each message lost with loss_probability, instantaneous (the paper's text); "
        "comms: the station's messages also go through the [comms] message layer (its loss model, "
        "latency, jitter and the aircraft's silent intervals; assembly.comms.StationLinks)",
        choices=("own", "comms"))


_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class Formation(Section):
    """``[formation]``: assembly geometry (Section 3.3) and the track of the tight phase (3.5).

    Offsets are (forward, right, up) in the formation frame, listed per assembly point;
    without explicit offsets they are generated (:func:`assembly.shapes.formation_offsets`):
    by default a V behind the leader with point 2 on the left, the paper's (its signs are
    lost: this is the only choice that gives the paper's encounter of aircraft 2 and 3),
    whose 1500 m and 650 m steps along and across are nearest-neighbour spacings of
    1500 sqrt(2) and 650 sqrt(2) m.
    """

    reference_point_m: tuple = param((5000.0, 0.0, 3000.0), "M0, the geometric centre of the assembly points "
                                     "(Section 4)", unit="m", length=3, source="paper")
    heading_rad: float = param(
        0.0, "formation heading (from north towards east); must be the heading of "
        "the track A -> B", unit="rad", file_unit="deg", lo=-2 * math.pi, hi=2 * math.pi)
    shape: str = param("v", "shape of the generated formations", choices=SHAPES)
    loose_spacing_m: float = param(
        1500.0 * _SQRT2, "generated formation: nearest-neighbour horizontal spacing "
        "of the loose formation (the paper's 1500 m steps)", unit="m", lo=0.0,
        lo_open=True, source="paper")
    tight_spacing_m: float = param(
        650.0 * _SQRT2, "generated formation: nearest-neighbour horizontal spacing "
        "of the tight formation (the paper's 650 m steps)", unit="m", lo=0.0,
        lo_open=True, source="paper")
    loose_vertical_step_m: float = param(0.0, "generated loose formation: height of the wingmen above the "
                                         "leader", unit="m")
    tight_vertical_step_m: float = param(100.0, "generated tight formation: height of the wingmen above the "
                                         "leader (the paper's sign is lost: they step up)", unit="m")
    vertical_rule: str = param(
        "wingmen", "wingmen (every slot but the leader at the step) or per_row (row k at "
        "k steps)", choices=VERTICAL_RULES)
    v_half_angle_rad: float = param(
        math.pi / 4, "angle of each arm of a V (or diamond) from the rearward axis",
        unit="rad", file_unit="deg", lo=math.pi / 6, hi=math.pi / 2)
    echelon_side: str = param("right", "side of an echelon", choices=("right", "left"))
    echelon_angle_rad: float = param(math.pi / 4, "angle of an echelon from the rearward axis", unit="rad",
                                     file_unit="deg", lo=0.0, hi=math.pi / 2)
    grid_columns: int | None = param(None, "slots per row of a grid", unit="1", lo=1, hi=MAX_AIRCRAFT,
                                     optional=True, default_text="ceil(sqrt(N))")
    loose_offsets_m: np.ndarray | None = param(None, "explicit loose offsets, one row per point", unit="m",
                                               kind="array", shape=("N", 3), optional=True,
                                               default_text="generated")
    tight_offsets_m: np.ndarray | None = param(None, "explicit tight offsets, one row per point", unit="m",
                                               kind="array", shape=("N", 3), optional=True,
                                               default_text="generated")
    compression_time_s: float = param(
        120.0, "loose -> tight offsets blended over this time (Section 3.5's "
        "time-related compression); with compression_rule = \"speed_authority\" "
        "the shortest", unit="s", lo=0.0, lo_open=True)
    tight_slots: str = param(
        "allocated", "the tight slot of each aircraft: its allocated point's (the paper, Section 3.5) or "
        "re-assigned by position when the tight phase starts (positions: a linear assignment on the "
        "track-frame positions about their centroid, docs/model.md 9.3)", choices=("allocated", "positions"))
    compression_rule: str = param(
        "speed_authority", "fixed (compression_time_s) or speed_authority (longer "
        "where the slots would move faster than compression_speed_fraction of what the "
        "aircraft can add, docs/model.md 9.4)", choices=("fixed", "speed_authority"))
    compression_speed_fraction: float = param(
        0.65, "speed_authority: the share of the speed envelope's half "
        "width (along), V_h sin(heading clip) (across) and V_h sin(pitch "
        "clip) (up) the slots may move at (the paper's 120 s uses 0.64 "
        "along)", unit="1", lo=0.0, hi=1.0, lo_open=True)
    track_point_a_m: tuple | None = param(None, "track point A of the tight phase", unit="m", length=3,
                                          optional=True, default_text="reference_point_m")
    track_point_b_m: tuple | None = param(None, "track point B of the tight phase", unit="m", length=3,
                                          optional=True, default_text="A + track_length_m along the heading")
    track_length_m: float = param(90000.0, "length of the generated track A -> B", unit="m", lo=1000.0)

    def generated(self, n: int, spacing_m: float, step_m: float) -> np.ndarray:
        """Offsets of the generated shape for ``n`` aircraft."""
        return formation_offsets(self.shape, n, spacing_m, step_m, vertical_rule=self.vertical_rule,
                                 v_half_angle_rad=self.v_half_angle_rad, echelon_side=self.echelon_side,
                                 echelon_angle_rad=self.echelon_angle_rad, grid_columns=self.grid_columns)

    def resolved(self, n: int) -> "Formation":
        """A copy with every derived value made explicit for ``n`` aircraft."""
        a = self.track_point_a_m if self.track_point_a_m is not None else self.reference_point_m
        b = self.track_point_b_m
        if b is None:
            b = (a[0] + self.track_length_m * math.cos(self.heading_rad),
                 a[1] + self.track_length_m * math.sin(self.heading_rad), a[2])
        loose = self.loose_offsets_m
        if loose is None:
            loose = self.generated(n, self.loose_spacing_m, self.loose_vertical_step_m)
        tight = self.tight_offsets_m
        if tight is None:
            tight = self.generated(n, self.tight_spacing_m, self.tight_vertical_step_m)
        return self.replace(track_point_a_m=tuple(a), track_point_b_m=tuple(b), loose_offsets_m=loose,
                            tight_offsets_m=tight)


@dataclass(frozen=True)
class Phases(Section):
    """``[phases]``: when a phase counts as reached (choices)."""

    arrival_radius_m: float = param(300.0, "an aircraft has \"arrived\" within this distance of its point",
                                    unit="m", lo=0.0, lo_open=True)
    accompany_settle_speed_mps: float = param(1.0, "speed spread below which the sparse formation is settled",
                                              unit="m/s", lo=0.0, lo_open=True)
    accompany_settle_time_s: float = param(10.0, "... held this long before the tight phase starts", unit="s",
                                           lo=0.0, lo_open=True)
    complete_position_error_m: float = param(
        20.0, "tight-formation RMS slot error for \"complete\"", unit="m",
        lo=0.0, lo_open=True)
    complete_speed_spread_mps: float = param(1.0, "speed spread for \"complete\"", unit="m/s", lo=0.0,
                                             lo_open=True)
    complete_hold_s: float = param(10.0, "both held this long", unit="s", lo=0.0, lo_open=True)
    path_end_tolerance_m: float = param(1.0, "remaining Dubins length at or below this counts as the path's "
                                        "end (an arrival)", unit="m", lo=0.0, lo_open=True)
    speed_average_s: float | None = param(
        None, "the speed spreads of the settle and completion rules are taken "
        "on speeds low-pass filtered with this time constant (0: the "
        "instantaneous speeds)", unit="s", lo=0.0, hi=600.0, optional=True,
        default_text="0 in still air, 5 with continuous turbulence or speed noise ([navigation])")


@dataclass(frozen=True)
class Dubins(Section):
    """``[dubins]``: the planning of the assembly paths (Section 3.3)."""

    bank_limit_rad: float = param(
        30.0 * DEG, "planning bank: turn radius R = V^2 / (g tan(bank))", unit="rad",
        file_unit="deg", lo=0.0, hi=80.0 * DEG, lo_open=True)
    max_climb_angle_rad: float = param(5.0 * DEG, "flight-path angle of the altitude change", unit="rad",
                                       file_unit="deg", lo=0.0, hi=30.0 * DEG, lo_open=True)
    planning_speed_mps: float = param(150.0, "speed V of the planning radius (the Table 1 speed)", unit="m/s",
                                      lo=0.0, lo_open=True)
    planning_speed: str = param(
        "fleet", "whose speed V plans each aircraft's turns: fleet (planning_speed_mps for every aircraft: "
        "the types of a formation fly the same commanded speeds, so at the same bank they turn on the same "
        "radius) or type (its type's cruise speed, the middle trim speed of its data's [envelope], within "
        "[V_min, V_max]; planning_speed_mps for a type without one, as the A4: a Dubins radius per "
        "aircraft, docs/aircraft.md)", choices=("fleet", "type"))
    stretch: str = param("detour", "none (the shortest paths) or detour (paths too short to be flown in the "
                         "time-coordinated window are stretched through a waypoint, docs/model.md 8.6)",
                         choices=STRETCH_METHODS)
    stretch_margin: float = param(
        0.05, "detour: every path reaches (1 + this) L_max V_min / V_plan, so the "
        "shortest flies (1 + this) V_min (at most L_max: every path as long as the longest)",
        unit="1", lo=0.0, hi=1.0)
    stretch_grid_step_m: float = param(1000.0, "detour: spacing of the grid of waypoints searched", unit="m",
                                       lo=0.0, hi=5000.0, lo_open=True)
    stretch_max_raise: float = param(
        0.5, "detour: where a path has no detour of a length in [target, L_max], "
        "L_max (and with it the target) is raised by up to this fraction",
        unit="1", lo=0.0, hi=2.0)
    stretch_raise_step: float = param(
        0.05, "detour: ... in steps of this fraction of L_max", unit="1", lo=0.0,
        hi=1.0, lo_open=True)
    stretch_shortlist: int = param(
        8, "detour: waypoints per path (nearest the target length) whose crossings "
        "with the other paths are counted", unit="1", lo=1, hi=100)
    stretch_tolerance_m: float = param(0.1, "detour: the bisection stops this close to the target length",
                                       unit="m", lo=0.0, hi=100.0, lo_open=True)
    stretch_heading_step_rad: float = param(
        10.0 * DEG, "detour: grid of the heading through the waypoint (the "
        "shortest detour's is taken)", unit="rad", file_unit="deg", lo=0.0,
        hi=90.0 * DEG, lo_open=True)


@dataclass(frozen=True)
class Gains(Section):
    """``[gains]``: the consensus gains of Table 2 (K_x is not in it, and K_psi is not used as printed)."""

    K_V: float = param(0.2, "speed consensus gain (Table 2)", unit="1", lo=0.0, source="paper")
    K_theta: float = param(0.1, "pitch consensus gain (Table 2)", unit="1", lo=0.0, source="paper")
    K_h: float = param(0.001, "vertical offset gain (Table 2)", unit="rad/m", lo=0.0, source="paper")
    K_y: float = param(0.001, "lateral offset gain (Table 2)", unit="rad/m", lo=0.0, source="paper")
    K_x: float = param(0.05, "along-track offset gain of V_ig (not in Table 2)", unit="1/s", lo=0.0)
    K_dd: float = param(
        0.1, "track-error gain K_Delta_d (Table 2)", unit="rad per track_error_unit_m", lo=0.0,
        source="paper")
    K_psi: float = param(1.0, "heading consensus gain (Table 2 says 150: a limit cycle on the A4)", unit="1",
                         lo=0.0)
    K_psi_phi: float = param(3.0, "bank per heading error (Table 2); the inner loop's heading hold uses it",
                             unit="rad/rad", lo=0.0, source="paper")
    K_phi: float = param(0.5, "bank consensus gain (Table 2)", unit="1", lo=0.0, source="paper")


def _law_spec(value) -> str:
    """``[guidance] law``: its syntax (the class it names is checked by :meth:`_Checks.guidance_law`)."""
    try:
        parse_law_spec(value)
    except LawSpecError as exc:
        raise FieldError("", value, str(exc)) from None
    return value


def _law_params(value) -> dict:
    """``[guidance.params]``: a table with string keys (any TOML values), copied."""
    if not isinstance(value, Mapping):
        raise FieldError("", value, "a table of parameters, [guidance.params] name = value")
    return copy.deepcopy(dict(value))


@dataclass(frozen=True)
class GuidanceParams(Section):
    """``[guidance]``: how the phase laws are turned into commands (choices and their paper positions),
    or a user's law in their place (``law``, ``[guidance.params]``: docs/laws.md)."""

    arrival_speed: str = param(
        "coordinated", "point-assembly speed: coordinated (time-coordinated arrival, "
        "the project's, centralised) or paper (V_h alone)", choices=("coordinated", "paper"))
    accompany_lateral: str = param(
        "route_heading", "holding/accompanying lateral law: route_heading (hold the "
        "route's vector-field heading) or wings_level (the paper's phi_ig2 = 0)",
        choices=("route_heading", "wings_level"))
    standby_field: bool = param(False, "the potential field also acts in STANDBY (the paper: throughout)")
    speed_limits: str = param("formation", "bounds of the speed command after the field is blended in: "
                              "formation ([V_min, V_max]) or aircraft (the aircraft data's envelope, so the "
                              "field's braking acts)", choices=("formation", "aircraft"))
    track_error_form: str = param(
        "slot", "Delta_d of Section 3.5: the track error of the own slot, or of the "
        "formation centre as the aircraft knows it (the paper's text)",
        choices=("slot", "formation_centre"))
    standby_altitude_time_constant_s: float = param(10.0, "STANDBY altitude hold: gamma = dh / (V tau)",
                                                    unit="s", lo=0.0, lo_open=True)
    slew_speed_command: bool = param(True, "rate-limit the speed command (the A4 decelerates at 1.2-1.8 "
                                     "m/s^2 at idle between 130 and 170 m/s, C_act = 1.5 C_nom)")
    speed_command_rate_mps2: float = param(1.0, "slew rate of the speed command", unit="m/s^2", lo=0.0,
                                           lo_open=True)
    track_error_unit_m: float = param(100.0, "Section 3.5's Delta_d is measured in units of this length",
                                      unit="m", lo=0.0, lo_open=True)
    track_correction_limit_rad: float = param(10.0 * DEG, "|theta_d| and |psi_d| saturate here", unit="rad",
                                              file_unit="deg", lo=0.0, hi=90.0 * DEG, lo_open=True)
    heading_deviation_limit_rad: float = param(30.0 * DEG, "|psi_ig - psi_l| is clipped here", unit="rad",
                                               file_unit="deg", lo=0.0, hi=180.0 * DEG, lo_open=True)
    pitch_deviation_limit_rad: float = param(8.0 * DEG, "|theta_ig - theta_i0 - theta_l| is clipped here",
                                             unit="rad", file_unit="deg", lo=0.0, hi=45.0 * DEG, lo_open=True)
    law: str = param(
        PAPER_LAW, "the guidance law of every aircraft: paper (the project's built-in laws above, "
        "docs/model.md 9) or a user's class, \"package.module:Class\" or \"path/to/file.py:Class\" (relative "
        "to the current directory or the repository), called once per guidance step on each aircraft's own "
        "state and inbox (docs/laws.md)", kind="custom", parse=_law_spec,
        type_text='"paper" \\| "module:Class"')
    params: dict = param(
        {}, "[guidance.params]: the user law's parameters, a table of TOML values passed to its "
        "constructor (none with law = \"paper\")", kind="custom", parse=_law_params, type_text="table")

    def check(self):
        if self.law == PAPER_LAW and self.params:
            raise FieldError("params", self.params, 'no parameters with law = "paper" (the built-in laws '
                             "read [gains] and the keys above)")


@dataclass(frozen=True)
class AvoidanceParams(Section):
    """``[avoidance]``: collision avoidance on top of the phase laws.

    ``paper``: the allocation's crossing check and the potential field of Section 3.2.
    ``layered`` (the default): also a strategic layer at allocation time (4-D conflict
    prediction on the planned paths and transit altitude layers, :mod:`assembly.deconfliction`)
    and a tactical layer in flight (closest-point-of-approach prediction, a vertical and then
    a lateral resolution, :mod:`assembly.avoidance`), with the potential field underneath.
    The three additions to the field (starboard turn, cap, flight-path bound) are switches of
    their own under either method.
    """

    method: str = param("layered", "paper (crossing check + potential field) or layered (+ strategic and "
                        "tactical layers)", choices=("paper", "layered"))
    starboard_turn: bool = param(True, "addition (\"rule of the air\"): each pair's repulsion is turned to "
                                 "starboard, so a head-on pair both turn right")
    starboard_turn_gain: float = param(2.0, "the starboard push is this times F_xy rotated by -90 deg "
                                       "(2 = 63 deg)", unit="1", lo=0.0)
    cap_avoidance: bool = param(True, "addition: cap |F + push| at cap_fraction V_cmd, so the commanded "
                                "velocity keeps a forward component")
    cap_fraction: float = param(0.9, "the cap, as a fraction of V_cmd", unit="1", lo=0.0, hi=1.0,
                                lo_open=True)
    bound_flight_path: bool = param(True, "addition: bound the commanded flight-path angle after the field "
                                    "is blended in")
    flight_path_bound_rad: float = param(10.0 * DEG, "that bound", unit="rad", file_unit="deg", lo=0.0,
                                         hi=45.0 * DEG, lo_open=True)
    separation_m: float | None = param(None, "layered: the horizontal separation standard", unit="m", lo=0.0,
                                       lo_open=True, optional=True, default_text="2 z_min")
    vertical_separation_m: float | None = param(
        None, "layered: a pair this far apart vertically is separated",
        unit="m", lo=0.0, lo_open=True, optional=True,
        default_text="separation_m")
    layer_spacing_m: float | None = param(
        None, "layered: spacing of the transit altitude layers (above the "
        "vertical standard, so that altitude-hold errors do not re-trigger "
        "the tactical layer)", unit="m", lo=0.0, lo_open=True, optional=True,
        default_text="1.2 vertical_separation_m")
    detector: str = param(
        "intervals", "layered: the tactical conflict test: the loss-of-separation intervals entered inside "
        "the horizon (intervals, the state-based standard) or separation at the closest approach inside it "
        "(cpa, the detector of earlier versions; "
        "assembly.conflict_detection), or the intervals of the constant-turn arcs each aircraft's bank "
        "predicts (arcs, assembly.turn_prediction), or of each aircraft's stated plan where it flies one: "
        "its path segment and planned altitude, carried in its messages (intent, assembly.onboard.intent; "
        "the arcs otherwise)", choices=("cpa", "intervals", "arcs", "intent"))
    arc_step_s: float = param(
        0.25, "layered, detector arcs: the sampling of the predicted arcs (each arc flown as chords this "
        "long: at most a step^2 / 8 off it, a the centripetal acceleration)", unit="s", lo=0.0, hi=2.0,
        lo_open=True)
    intent_heading_tolerance_rad: float = param(
        20.0 * DEG, "layered, detector intent: a stated path segment is used only while the aircraft's "
        "heading is within this of the segment's tangent at its position (beyond: it has left its path, "
        "and is predicted on its bank's arc)", unit="rad", file_unit="deg", lo=0.0, hi=90.0 * DEG,
        lo_open=True)
    intent_track_tolerance_m: float = param(
        100.0, "layered, detector intent: ... and while it is within this of the segment (the circle of a "
        "turn, the line of a straight segment)", unit="m", lo=0.0, lo_open=True)
    resolution_spread_m: float | None = param(
        None, "layered: altitude step between the members of a tactical conflict group (above the vertical "
        "standard, so that altitude-hold errors at the crossing do not lose it)", unit="m", lo=0.0,
        lo_open=True, optional=True, default_text="layer_spacing_m")
    resolution_owns_vertical: bool = param(
        True, "layered: while an aircraft resolves, the potential field's vertical part is added to its "
        "flight path only where it widens its group's vertical spread (up above the group's mean, down "
        "below it, none for the middle one): the field cannot push it towards the aircraft the spread "
        "separates it from (it still acts horizontally)")
    lookahead_s: float | None = param(
        None, "layered: the horizon of the tactical conflict prediction", unit="s",
        lo=0.0, hi=300.0, lo_open=True, optional=True,
        default_text="2 (response + vertical separation / (2 V_min sin climb)), at least R_c / (2 V_max)")
    resolution_climb_angle_rad: float = param(
        8.0 * DEG, "layered: flight-path angle of a vertical "
        "resolution", unit="rad", file_unit="deg", lo=0.0, hi=15.0 * DEG,
        lo_open=True)
    resolution_turn_rad: float = param(30.0 * DEG, "layered: heading change of a lateral resolution (to "
                                       "starboard)", unit="rad", file_unit="deg", lo=0.0, hi=90.0 * DEG,
                                       lo_open=True)
    sense_tolerance_m: float = param(1.0, "layered: closer in altitude than this, the lower-numbered "
                                     "aircraft of a pair climbs", unit="m", lo=0.0)
    clear_hold_s: float = param(
        3.0, "layered: a resolution ends after this long without a conflict", unit="s",
        lo=0.0, hi=60.0)
    response_time_s: float = param(2.0, "layered: time for the aircraft to start a manoeuvre (in the turn "
                                   "decision and the default horizon)", unit="s", lo=0.0, hi=30.0)
    strategic: bool = param(True, "layered: resolve the predicted conflicts of the plan with altitude layers "
                            "before anyone flies")
    strategic_step_s: float = param(
        0.5, "layered: time step of the 4-D prediction (the space basis samples the paths every "
        "strategic_step_s V_min)", unit="s", lo=0.0, hi=10.0,
        lo_open=True)
    strategic_basis: str = param(
        "timing", "layered: the strategic layer's conflicts: the planned 4-D motion (timing) or the paths "
        "in space, whenever flown (space: every pair whose paths cross within the standard is layered "
        "apart at the crossing; assembly.deconfliction)", choices=("timing", "space"))
    strategic_rounds: int = param(
        4, "layered: colourings of the remaining conflicts, at most", unit="1", lo=1,
        hi=50)

    def resolved(self, z_min_m: float, comm_radius_m: float, V_min: float, V_max: float) -> "AvoidanceParams":
        """A copy with the derived defaults made explicit."""
        sep = 2.0 * z_min_m if self.separation_m is None else self.separation_m
        vsep = sep if self.vertical_separation_m is None else self.vertical_separation_m
        layer = 1.2 * vsep if self.layer_spacing_m is None else self.layer_spacing_m
        look = self.lookahead_s
        if look is None:
            need = self.response_time_s + vsep / (2.0 * V_min * math.sin(self.resolution_climb_angle_rad))
            look = max(2.0 * need, comm_radius_m / (2.0 * V_max))
        spread = layer if self.resolution_spread_m is None else self.resolution_spread_m
        return self.replace(separation_m=sep, vertical_separation_m=vsep, layer_spacing_m=layer,
                            resolution_spread_m=spread, lookahead_s=look)


@dataclass(frozen=True)
class OutputParams(Section):
    """``[outputs]``: what the summary and the logs measure (choices)."""

    eso_transient_s: float = param(20.0, "ESO errors are summarised after this start-up transient", unit="s",
                                   lo=0.0)
    final_window_s: float = param(10.0, "\"final\" formation figures are averaged over the last window",
                                  unit="s", lo=0.0, lo_open=True)
    link_event_weight: float = param(
        0.5, "a G2 link counts as made (link_made event) above this weight "
        "(f(0.6 R_c) = 0.5)", unit="1", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
    topology_log: str = param("sparse", "topology.csv: sparse (pairs in G1 or within R_c) or all pairs",
                              choices=("sparse", "all"))


@dataclass(frozen=True)
class FrameParams(Section):
    """``[frame]``: the geodetic origin of the local frame (JSBSim and the ACMI file)."""

    origin_lat_rad: float = param(40.0 * DEG, "latitude of the origin", unit="rad", file_unit="deg",
                                  lo=-85.0 * DEG, hi=85.0 * DEG)
    origin_lon_rad: float = param(0.0, "longitude of the origin", unit="rad", file_unit="deg",
                                  lo=-180.0 * DEG, hi=180.0 * DEG)


# Section name in files -> declaration, in file order; keys a file may not set in that section.
SECTIONS: dict[str, type] = {
    "scenario": RunSettings, "rates": Rates, "aircraft": AircraftSet, "speeds": Speeds,
    "ground_station": GroundStationParams, "formation": Formation, "phases": Phases,
    "allocation": AllocationParams, "dubins": Dubins, "topology": TopologyParams, "gains": Gains,
    "guidance": GuidanceParams, "avoidance": AvoidanceParams, "apf": ApfParams,
    "path_following": PathFollowerGains, "inner_loop": InnerLoopGains, "disturbance": DisturbanceConfig,
    "wind": WindParams, "comms": CommsParams, "navigation": NavigationParams, "loss": LossParams,
    "safety": SafetyParams, "outputs": OutputParams,
    "frame": FrameParams,
}
FAULTS_KEY = "faults"  # the one top-level array of tables: [[faults]] (assembly.faults)
_EXCLUDED = {"inner_loop": {"k_psi_phi": "set in [gains] K_psi_phi (one place for Table 2's K_psi_phi)"}}


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario: one attribute per section, every derived value explicit.

    Attributes
    ----------
    path : Path
        The file it was read from.
    document : dict
        The parsed TOML (with overrides applied): what a resolved scenario file is written from.
    g1_edges : tuple of (from, to)
        G1 as 1-based edges (a generator name resolved).
    faults : tuple of assembly.faults.FaultEntry
        The ``[[faults]]`` tables (empty: every aircraft survives).
    """

    path: Path
    document: dict
    run: RunSettings
    rates: Rates
    aircraft: AircraftSet
    speeds: Speeds
    ground_station: GroundStationParams
    formation: Formation
    phases: Phases
    allocation: AllocationParams
    dubins: Dubins
    topology: TopologyParams
    gains: Gains
    guidance: GuidanceParams
    avoidance: AvoidanceParams
    apf: ApfParams
    path_following: PathFollowerGains
    inner_loop: InnerLoopGains
    disturbance: DisturbanceConfig
    wind: WindParams
    comms: CommsParams
    navigation: NavigationParams
    loss: LossParams
    safety: SafetyParams
    outputs: OutputParams
    frame: FrameParams
    g1_edges: tuple
    faults: tuple = ()  # FaultEntry per [[faults]] table, in file order

    @property
    def name(self) -> str:
        return self.run.name

    @property
    def description(self) -> str:
        return self.run.description

    @property
    def duration_s(self) -> float:
        return self.run.duration_s

    @property
    def seed(self) -> int:
        return self.run.seed

    @property
    def n(self) -> int:
        return self.aircraft.n

    @property
    def topology_mode(self) -> str:
        return self.topology.mode

    def g1_matrix(self) -> np.ndarray:
        """G1 adjacency, (N, N) with ``A[i, j] = 1`` when i receives from j (edge j -> i)."""
        A = np.zeros((self.n, self.n))
        for j, i in self.g1_edges:
            A[i - 1, j - 1] = 1.0
        return A

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    @property
    def compression_time_s(self) -> float:
        """The loose -> tight compression time (s): ``[formation] compression_time_s``, or under
        ``compression_rule = "speed_authority"`` at least the time the slots need to move within
        the aircraft's speed and deviation authority (:func:`assembly.consensus.compression_time_s`)."""
        f, g = self.formation, self.guidance
        if f.compression_rule == "fixed":
            return float(f.compression_time_s)
        from assembly.consensus import compression_time_s

        return compression_time_s(
            f.loose_offsets_m, f.tight_offsets_m, f.compression_time_s, self.speeds.V_min_mps,
            self.speeds.V_max_mps, g.heading_deviation_limit_rad, g.pitch_deviation_limit_rad,
            f.compression_speed_fraction)

    def inner_loop_gains(self) -> InnerLoopGains:
        """The inner loop's gains with Table 2's K_psi_phi from ``[gains]`` (its one place)."""
        return self.inner_loop.replace(k_psi_phi=self.gains.K_psi_phi)

    def planning_radii_m(self):
        """The Dubins planning radius (Section 3.3, docs/model.md §8.4): one float when every aircraft
        plans at the same speed (a fleet of one type, or ``[dubins] planning_speed = "fleet"``), else
        (N,) m, each aircraft's at its type's cruise speed (``planning_speed = "type"``)."""
        from assembly.dubins import planning_radius_m

        d, sp = self.dubins, self.speeds
        speeds = {}
        for m in self.aircraft.types:
            trims = load_aircraft(m).envelope.trim_speeds_mps
            speeds[m] = (d.planning_speed_mps if d.planning_speed == "fleet" or not trims
                         else min(max(float(np.median(trims)), sp.V_min_mps), sp.V_max_mps))
        if len(set(speeds.values())) == 1:
            return planning_radius_m(d.bank_limit_rad, next(iter(speeds.values())))
        r = {m: planning_radius_m(d.bank_limit_rad, v) for m, v in speeds.items()}
        return np.array([r[m] for m in self.aircraft.models])

    def inner_loop_gains_by_type(self) -> dict:
        """{type: InnerLoopGains} of the fleet's types: the A4 flies :meth:`inner_loop_gains`, every
        other type the rule's gains on that base (``[aircraft] other_type_gains = "rule"``,
        :func:`aircraft.gain_rule.gains_for`) or the same (``"inner_loop"``)."""
        base = self.inner_loop_gains()
        out = {}
        for m in self.aircraft.types:
            if self.aircraft.gain_set(m) == "default":
                out[m] = base
            else:
                from aircraft import gains_for

                out[m] = gains_for(load_aircraft(m), base=base)
        return out


# ---------------------------------------------------------------------------- loading
def resolve_path(name_or_path: str | Path) -> Path:
    """A bare name is looked up in ``data/scenarios``; anything else is a path to a readable file."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and p.parent == Path(".") and not p.exists():
        p = SCENARIO_DIR / f"{name_or_path}.toml"
    if p.is_dir():
        raise ScenarioError(f"scenario {str(name_or_path)!r}: {p} is a folder; expected a TOML file")
    if not p.is_file():
        available = ", ".join(sorted(q.stem for q in SCENARIO_DIR.glob("*.toml")))
        raise ScenarioError(f"scenario {str(name_or_path)!r}: no file {p} (available by name: {available})")
    return p


def _read_document(path: Path) -> dict:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a text file (byte {exc.start} is not UTF-8); expected a TOML "
                            f"scenario") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {str(exc).splitlines()[0]}") from None


_INDEX = re.compile(r"\[(\d+)\]")
FAULT_KEY_PATTERN = re.compile(r"faults\[(\d+)\]\.(aircraft|t_s|kind)")  # the dotted keys of [[faults]]


def apply_overrides(document: Mapping, overrides: Mapping[str, Any], where: str = "overrides") -> dict:
    """A copy of a scenario document with dotted keys set: ``"apf.b"``, ``"gains.K_V"``,
    ``"aircraft.position_m[2][0]"`` (0-based list indices), ``"disturbance.aero_k.drag"``, and
    ``"faults[k].aircraft"`` / ``"faults[k].t_s"`` / ``"faults[k].kind"`` for the k-th (0-based)
    ``[[faults]]`` table (k = the number of tables adds one).

    Raises
    ------
    ScenarioError
        An unknown section, a malformed key, or an index outside the list.
    """
    doc = copy.deepcopy(dict(document))
    for key, value in overrides.items():
        fm = FAULT_KEY_PATTERN.fullmatch(key)
        if fm:
            faults = doc.get(FAULTS_KEY, [])
            if not isinstance(faults, list):
                raise ScenarioError(f"{where}: {key!r}: [[faults]] is not an array of tables in the scenario")
            faults = doc[FAULTS_KEY] = copy.deepcopy(faults)
            k = int(fm.group(1))
            if k > len(faults):
                raise ScenarioError(f"{where}: {key!r}: index {k} is outside [[faults]] (length "
                                    f"{len(faults)}; index {len(faults)} adds a fault)")
            if k == len(faults):
                faults.append({})
            if not isinstance(faults[k], dict):
                raise ScenarioError(f"{where}: {key!r}: [[faults]][{k}] is not a table in the scenario")
            faults[k][fm.group(2)] = value
            continue
        m = re.fullmatch(r"([A-Za-z_]\w*)\.([A-Za-z_]\w*)((?:\[\d+\])*)((?:\.[A-Za-z_]\w*)?)", key)
        if not m:
            raise ScenarioError(f"{where}: {key!r}: "
                                "expected section.key, section.key[i][j] or section.key.sub")
        section, name, idx, sub = m.groups()
        if section not in SECTIONS:
            raise ScenarioError(f"{where}: {key!r}: unknown section [{section}] "
                                f"(expected: {', '.join(SECTIONS)})")
        table = doc.setdefault(section, {})
        if not isinstance(table, dict):
            raise ScenarioError(f"{where}: {key!r}: [{section}] is not a table in the scenario")
        indices = [int(i) for i in _INDEX.findall(idx)]
        if not indices and not sub:
            table[name] = value
            continue
        if name not in table and sub and not indices and _is_table_key(section, name):
            table[name] = {}  # a key whose default is a table: set entry by entry ([guidance.params])
        if name not in table:
            raise ScenarioError(f"{where}: {key!r}: [{section}] {name} is not in the scenario, so it has no "
                                f"{'entries' if indices else 'keys'} to set")
        target = table[name] = copy.deepcopy(table[name])
        if sub:
            if not isinstance(target, dict):
                table[name] = target = {} if not isinstance(target, (int, float)) else {}
            target[sub[1:]] = value
            continue
        for depth, i in enumerate(indices):
            if not isinstance(target, list) or not 0 <= i < len(target):
                raise ScenarioError(f"{where}: {key!r}: index {i} is outside [{section}] {name} "
                                    f"(length {len(target) if isinstance(target, list) else 'not a list'})")
            if depth == len(indices) - 1:
                target[i] = value
            else:
                target = target[i]
    return doc


def _is_table_key(section: str, name: str) -> bool:
    """``[section] name`` is declared with a table as its default (``[guidance] params``)."""
    for f in section_fields(SECTIONS[section]):
        if name in (f.name, file_key(f)) and f.default_factory is not dataclasses.MISSING:
            return isinstance(f.default_factory(), dict)
    return False


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario by name (``data/scenarios/<name>.toml``) or path.

    Parameters
    ----------
    name_or_path : str or Path
    overrides : {dotted key: value}, optional
        Values set on the document before validation (:func:`apply_overrides`).

    Raises
    ------
    ScenarioError
        One line naming the file, the ``[section] key``, the value and what was expected.
    """
    path = resolve_path(name_or_path)
    doc = _read_document(path)
    if not overrides:
        return scenario_from_document(doc, path)
    doc = apply_overrides(doc, overrides, where=f"override (on {path})")
    try:
        return scenario_from_document(doc, path)
    except ScenarioError as exc:
        raise _blame_override(exc, overrides, path) from None


def _blame_override(exc: ScenarioError, overrides: Mapping[str, Any], path: Path) -> ScenarioError:
    """The error of a value an override set names the override, not the file it was set on."""
    msg = str(exc)
    prefix = f"{path}: "
    for key, value in overrides.items():
        section, _, rest = key.partition(".")
        field = re.split(r"[.\[]", rest, maxsplit=1)[0]
        if rest and msg.startswith(prefix) and f"[{section}] {field}" in msg:
            return ScenarioError(f"override {key} = {format_value(value)} (on {path}): {msg[len(prefix):]}")
    return exc


def scenario_from_document(doc: Mapping, path: Path) -> Scenario:
    """Validate a parsed scenario document (see :func:`load_scenario`)."""
    for name, value in doc.items():  # in file order: the first problem is the one reported
        if name == FAULTS_KEY:
            continue  # the array of tables [[faults]], checked below
        if name not in SECTIONS:
            raise ScenarioError(f"{path}: unknown section [{name}] (expected one of: {', '.join(SECTIONS)})")
        if not isinstance(value, dict):
            raise ScenarioError(f"{path}: [{name}] must be a table of keys, got {format_value(value)} "
                                f"({type(value).__name__})")
    if "aircraft" not in doc:
        raise ScenarioError(f"{path}: [aircraft] position_m: "
                            "missing (a scenario needs at least its aircraft)")
    sec = {}
    for name, cls in SECTIONS.items():
        sec[name] = _section(cls, doc.get(name, {}), name, path)
    run = sec["scenario"]
    if not run.name:
        sec["scenario"] = run.replace(name=path.stem)
    n = sec["aircraft"].n
    ctx = _Checks(path, n, sec)
    sec["formation"] = ctx.formation()
    g1 = ctx.g1_edges()
    ctx.fleet()
    faults = ctx.faults(doc.get(FAULTS_KEY)) if FAULTS_KEY in doc else ()
    ctx.guidance_law(faults)
    sc = Scenario(path=path, document=dict(doc), g1_edges=g1, faults=faults,
                  **{("run" if k == "scenario" else k): v for k, v in sec.items()})
    return sc


def _section(cls, table, name, path):
    try:
        return load_section(cls, table, name, path, exclude=_EXCLUDED.get(name))
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None


class _Checks:
    """The rules across sections; each error names the key it blames."""

    def __init__(self, path: Path, n: int, sec: dict):
        self.path, self.n, self.sec = path, n, sec

    def err(self, section: str, key: str, value, expected: str, kind: str = "") -> ScenarioError:
        return ScenarioError(f"{self.path}: [{section}] {key} = {format_value(value)}: expected {expected}",
                             kind=kind)

    def formation(self) -> Formation:
        f = self.sec["formation"]
        n = self.n
        for key in ("loose_offsets_m", "tight_offsets_m"):
            off = getattr(f, key)
            if off is not None and off.shape != (n, 3):
                raise self.err("formation", key, Described(f"{off.shape[0]} rows"),
                               f"{n} rows (one per point) of 3 numbers")
        f = f.resolved(n)
        for key in ("loose_offsets_m", "tight_offsets_m"):
            off = getattr(f, key)
            d = np.linalg.norm(off[:, None, :] - off[None, :, :], axis=-1) + np.eye(n) * 1e18
            i, j = np.unravel_index(np.argmin(d), d.shape)
            if d[i, j] < 1e-6:
                raise self.err("formation", f"{key}[{max(i, j)}]", off[max(i, j)],
                               f"an offset different from point {min(i, j) + 1}'s")
        a, b = np.asarray(f.track_point_a_m), np.asarray(f.track_point_b_m)
        ab = b - a
        if math.hypot(ab[0], ab[1]) < 1000.0:
            raise self.err(
                "formation", "track_point_b_m", f.track_point_b_m,
                f"a point at least 1000 m horizontally from track_point_a_m = {list(f.track_point_a_m)}")
        track_heading = math.atan2(ab[1], ab[0])
        dpsi = (f.heading_rad - track_heading + math.pi) % (2 * math.pi) - math.pi
        if abs(dpsi) > HEADING_TRACK_TOLERANCE_RAD:
            raise self.err("formation", "heading_deg", f.heading_rad / DEG,
                           f"the heading of the track A -> B, {track_heading / DEG:.2f} deg (within "
                           f"{HEADING_TRACK_TOLERANCE_RAD / DEG:g} deg)")
        apf, topo = self.sec["apf"], self.sec["topology"]
        tight = f.tight_offsets_m
        d = np.linalg.norm(tight[:, None, :] - tight[None, :, :], axis=-1) + np.eye(n) * 1e18
        nearest = float(d.min())
        if apf.z_max_m >= nearest:
            raise self.err("apf", "z_max_m", apf.z_max_m,
                           f"a range below the tight formation's nearest spacing, {nearest:.1f} m")
        if apf.z_max_m > topo.comm_radius_m:
            raise self.err(
                "apf", "z_max_m", apf.z_max_m,
                f"a range at most [topology] comm_radius_m = {topo.comm_radius_m:g} m (a pair must "
                f"communicate before it repels)")
        return f

    def g1_edges(self) -> tuple:
        topo, n = self.sec["topology"], self.n
        g = topo.g1_edges
        if isinstance(g, str):
            try:
                edges = generated_g1_edges(g, n, self.sec["formation"].tight_offsets_m)
            except ValueError as exc:
                raise self.err("topology", "g1_edges", g, str(exc).split("; expected ")[-1]) from None
        else:
            edges = g
        for k, (a, b) in enumerate(edges):
            for x in (a, b):
                if not 1 <= x <= n:
                    raise self.err("topology", f"g1_edges[{k}]", [a, b], f"aircraft numbers in 1..{n}")
        groups = strong_components(edges, n)
        if len(groups) != 1:
            raise self.err("topology", "g1_edges", [list(e) for e in edges],
                           f"a strongly connected G1 (Section 3.1); its components are {groups}")
        return tuple(edges)

    def checked_types(self, ac) -> None:
        """Refuse a type that has not passed the inner-loop check with the gains it will fly
        (the A4 always flies the [inner_loop] table's, the other types ``other_type_gains``)."""
        from aircraft import cleared_types, failed_criteria

        for m in ac.types:
            gains = ac.gain_set(m)
            try:
                failed = failed_criteria(m, gains)
            except ValueError as exc:  # the results file missing or unreadable
                raise self.err("aircraft", "checked_types_only", True,
                               f"the recorded inner-loop checks ({' '.join(str(exc).split())}), or false "
                               "to fly the types unchecked") from None
            if failed:
                what = "; ".join(f"{b}: {', '.join(v)}" for b, v in failed.items())
                cleared = ", ".join(cleared_types(gains))
                raise self.err("aircraft", "model", ac.model if isinstance(ac.model, str) else list(ac.model),
                               f"types cleared by the inner-loop check with the gains they fly ({m} with "
                               f"{gains} gains failed it, {what}; cleared: {cleared}; "
                               "data/inner_loop_checks.json); [aircraft] checked_types_only = false flies it "
                               "anyway")

    def fleet(self) -> None:
        ac, sp, n = self.sec["aircraft"], self.sec["speeds"], self.n
        run = self.sec["scenario"]
        env = {m: load_aircraft(m).envelope for m in ac.types}
        lo_v, hi_v = common_envelope(env.values())
        lo_h, hi_h = common_envelope(env.values(), "altitude_range_m")
        ranges = "; ".join(f"{m} [{e.speed_range_mps[0]:g}, {e.speed_range_mps[1]:g}] m/s, "
                           f"[{e.altitude_range_m[0]:g}, {e.altitude_range_m[1]:g}] m"
                           for m, e in env.items())
        if not (lo_v < hi_v and lo_h < hi_h):  # a mixed fleet whose types share no envelope
            raise self.err("aircraft", "model", list(ac.models),
                           f"types with a common envelope of speeds and altitudes (the data cover {ranges})")
        for key, v in (("V_min_mps", sp.V_min_mps), ("V_max_mps", sp.V_max_mps)):
            if not lo_v <= v <= hi_v:
                raise self.err("speeds", key, v, (
                    f"a speed inside the {ac.model} data's envelope [{lo_v:g}, {hi_v:g}] m/s" if len(env) == 1
                    else f"a speed inside the common envelope [{lo_v:g}, {hi_v:g}] m/s of the fleet's types "
                         f"({ranges})"))
        if ac.checked_types_only:
            self.checked_types(ac)
        for i in range(n):
            h = float(ac.position_m[i, 2])
            e = env[ac.models[i]]
            if not e.altitude_range_m[0] <= h <= e.altitude_range_m[1]:
                raise self.err("aircraft", f"position_m[{i}][2]", h,
                               f"a start altitude (aircraft {i + 1}) inside the {ac.models[i]} data's "
                               f"envelope [{e.altitude_range_m[0]:g}, {e.altitude_range_m[1]:g}] m",
                               kind=START_OUTSIDE_LIMITS)
            v = float(ac.speed_mps[i])
            if not sp.V_min_mps <= v <= sp.V_max_mps:
                raise self.err("aircraft", f"speed_mps[{i}]", v, f"a start speed (aircraft {i + 1}) in "
                               f"[V_min, V_max] = [{sp.V_min_mps:g}, {sp.V_max_mps:g}] m/s",
                               kind=START_OUTSIDE_LIMITS)
        p = ac.position_m
        d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1) + np.eye(n) * 1e18
        i, j = sorted(np.unravel_index(np.argmin(d), d.shape))
        z_min = self.sec["safety"].collision_radius_m
        if d[i, j] <= z_min:
            raise self.err("aircraft", f"position_m[{j}]", p[j].tolist(),
                           f"aircraft {j + 1} to start more than the collision radius [safety] "
                           f"collision_radius_m = {z_min:g} m from aircraft {i + 1} "
                           f"(they are {d[i, j]:.1f} m apart)", kind=START_TOO_CLOSE)
        H = ac.start_conflict_horizon_s
        if H > 0.0:  # straight-line closest approach of the start states, level, within H
            v = np.stack([ac.speed_mps * np.cos(ac.yaw_rad), ac.speed_mps * np.sin(ac.yaw_rad), np.zeros(n)],
                         axis=1)
            r = p[None, :, :] - p[:, None, :]
            dv = v[None, :, :] - v[:, None, :]
            vv = np.einsum("ijk,ijk->ij", dv, dv)
            tc = np.clip(-np.einsum("ijk,ijk->ij", r, dv) / np.where(vv > 0.0, vv, 1.0), 0.0, H)
            dc = np.linalg.norm(r + dv * tc[..., None], axis=-1) + np.eye(n) * 1e18
            i, j = sorted(np.unravel_index(np.argmin(dc), dc.shape))
            if dc[i, j] <= z_min:
                raise self.err(
                    "aircraft", f"yaw_deg[{j}]", round(math.degrees(float(ac.yaw_rad[j])), 6),
                    f"starts not already in conflict: aircraft {i + 1} and {j + 1} would pass "
                    f"{dc[i, j]:.0f} m apart (collision radius {z_min:g} m) {tc[i, j]:.1f} s after the "
                    f"start, sooner than [aircraft] start_conflict_horizon_s = {H:g} s", kind=START_CONFLICT)
        for a, pt in self.sec["allocation"].fixed.items():
            if not 1 <= a <= n:
                raise self.err("allocation", f"fixed.{a}", pt, f"an aircraft number in 1..{n} as the key")
            if not 1 <= pt <= n:
                raise self.err("allocation", f"fixed.{a}", pt, f"a point number in 1..{n}")
        comms = self.sec["comms"]
        for key, items, width in (("silent_intervals", comms.silent_intervals, 1),
                                  ("link_outages", comms.link_outages, 2)):
            for k, e in enumerate(items):
                if not all(1 <= a <= n for a in e[:width]):
                    raise self.err("comms", f"{key}[{k}]", list(e), f"aircraft numbers in 1..{n}")
        steps = run.duration_s * self.sec["rates"].fdm_hz
        if steps > 2**53:
            raise self.err("scenario", "duration_s", run.duration_s, "a duration the tick counter can count")

    def guidance_law(self, faults) -> None:
        """``[guidance] law``: the class it names imports and implements the law interface
        (:func:`assembly.law_loader.load_law_class`); a user law flies no loss response."""
        law = self.sec["guidance"].law
        if law == PAPER_LAW:
            return
        try:
            load_law_class(law)
        except LawSpecError as exc:
            raise self.err("guidance", "law", law, str(exc)) from None
        if faults:
            raise self.err("guidance", "law", law, '"paper" in a scenario with [[faults]] (a user law flies '
                           "no loss response: its detection, re-allocation and re-forming are the built-in "
                           "laws)")

    def faults(self, value) -> tuple:
        """``[[faults]]`` (:func:`assembly.faults.parse_faults`) and ``[loss]`` against the rates and
        the message layer (:func:`assembly.faults.check_loss_params`)."""
        try:
            faults = parse_faults(value, self.n, self.sec["scenario"].duration_s, self.path)
            if faults:
                check_loss_params(self.sec["loss"], self.sec["rates"].guidance_dt_s,
                                  self.sec["comms"].max_delay_s, self.path)
        except ConfigError as exc:
            raise ScenarioError(str(exc)) from None
        return faults


HEADING_TRACK_TOLERANCE_RAD = 0.5 * DEG  # formation heading vs the track A -> B


# ---------------------------------------------------------------------------- documentation
def scenario_key_table() -> str:
    """The table of scenario keys (docs/scenario_keys.md), generated from the declarations (Markdown)."""
    rows = ["| section | key | type | unit | range | default | meaning |",
            "|---|---|---|---|---|---|---|"]
    for name, cls in SECTIONS.items():
        for d in describe(cls, name):
            if d.key in _EXCLUDED.get(name, {}):
                continue
            meaning = d.meaning + (" (paper)" if d.source == "paper" else "")
            default = f"`{d.default}`" if d.default_is_value else d.default
            cells = [f"`[{name}]`", f"`{d.key}`", d.type, d.unit, d.range, default, meaning]
            rows.append("| " + " | ".join(c.replace("|", "\\|") if i != 2 else c for i, c in enumerate(cells))
                        + " |")
    for d in describe(FaultEntry, FAULTS_KEY):  # the array of tables, one row per key of a table
        default = f"`{d.default}`" if d.default_is_value else d.default
        cells = [f"`[[{FAULTS_KEY}]]`", f"`{d.key}`", d.type, d.unit, d.range, default, d.meaning]
        rows.append("| " + " | ".join(c.replace("|", "\\|") if i != 2 else c for i, c in enumerate(cells))
                    + " |")
    return "\n".join(rows) + "\n"
