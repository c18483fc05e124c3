"""Every scenario key has an effect: a wiring check for every field of every declared section.

The keys are taken from the declarations (:data:`assembly.scenario.SECTIONS`), so a new field
without an entry in :data:`CHECKS` (or :data:`OWN_TESTS`, :data:`REPORTED_ONLY`) fails
:func:`test_every_scenario_key_has_a_wiring_check`. Each check moves one key within its valid
range (on a base scenario where the key can act) and asserts that the output of the law it
configures changes, compared with the unperturbed base:

* ``guidance``: :class:`assembly.guidance.FleetGuidance` built from the scenario, stepped through
  STANDBY, POINT_ASSEMBLY, HOLDING, ACCOMPANYING and TIGHT on a fixed synthetic fleet state with a
  repulsion acting (the commands);
* ``phases``: :class:`assembly.phases.PhaseMachine` on a scripted approach, settle and
  compression (arrival and phase times);
* ``allocation``: :func:`assembly.allocation.allocate` as the mission calls it;
* ``wind``: :class:`aircraft.WindField` sampled along three tracks;
* ``offsets``: the formation the scenario resolves (its generated shapes, the track B);
* ``mission``: a short analytic mission (a few seconds of simulated time), comparing the named
  outputs: the commands, the flown states, the controls, the topology weights, events or the
  summary.

:data:`OWN_TESTS` are keys whose path the probes do not see (a JSBSim-only input, the geodetic
origin, implementation selectors): each has a test of its own below. A key that only names or
describes a run is listed in :data:`REPORTED_ONLY` with the reason, and its check asserts that it
is reported and changes nothing else.
"""

from __future__ import annotations

import copy
import functools
import json
import tomllib
from dataclasses import dataclass, field

import numpy as np
import pytest

from aircraft import S
from assembly.scenario import (
    _EXCLUDED,
    SCENARIO_DIR,
    SECTIONS,
    ScenarioError,
    apply_overrides,
    scenario_from_document,
)
from simbase.schema import describe

PAPER_PATH = SCENARIO_DIR / "paper.toml"
KEYS = [
    (name, d.key)
    for name, cls in SECTIONS.items()
    for d in describe(cls, name)
    if d.key not in _EXCLUDED.get(name, {})
]


# ---------------------------------------------------------------------------- base scenarios
def _paper_doc() -> dict:
    import tomllib

    return tomllib.loads(PAPER_PATH.read_text())


def _without(doc: dict, section: str, *keys: str) -> dict:
    doc = copy.deepcopy(doc)
    for k in keys:
        doc.get(section, {}).pop(k, None)
    return doc


def _encounter_doc(strategic: bool) -> dict:
    import tomllib

    from assembly.scenario.encounters import EncounterParams, encounter

    doc = tomllib.loads(
        encounter("head_on", method="layered", p=EncounterParams(approach_m=3000.0, after_s=5.0))
    )
    doc["avoidance"]["strategic"] = strategic
    return doc


_COMMS = {
    "comms.loss_probability": 0.2,
    "comms.latency_s": 0.3,
    "comms.jitter_s": 0.2,
    "comms.range_loss_start_m": 1000.0,
    "comms.range_loss_full_m": 2500.0,
    "comms.timeout_s": 0.5,
    "comms.silent_intervals": [[2, 4.0, 6.0]],
    "comms.link_outages": [[1, 2, 4.0, 8.0]],
}
_GE_BURST = {
    "comms.loss_model": "gilbert_elliott",
    "comms.loss_probability": 0.3,
    "comms.burst_length_mean": 3.0,
}
_GE_CHAIN = {
    "comms.loss_model": "gilbert_elliott",
    "comms.ge_p_good_to_bad": 0.2,
    "comms.ge_p_bad_to_good": 0.3,
    "comms.ge_loss_good": 0.05,
    "comms.ge_loss_bad": 0.9,
}


def _fault(aircraft: int, t_s: float, kind: str) -> dict:
    """One ``[[faults]]`` entry as dotted overrides (docs/interpretation.md "Losing an aircraft")."""
    return {"faults[0].aircraft": aircraft, "faults[0].t_s": t_s, "faults[0].kind": kind}


# aircraft 3 starts 600 m south of aircraft 1: the potential field acts from the first step of the assembly
_NEAR = {"aircraft.position_m[2]": [-9600.0, -500.0, 3000.0]}
# aircraft 1 starts 200 m above its point: the follower's flight-path command is active
_CLIMB = {"aircraft.position_m[0][2]": 3200.0}


@functools.lru_cache(maxsize=None)
def base_doc(name: str) -> str:
    """The base documents, as JSON text (hashable for the caches)."""
    paper = _paper_doc()
    docs = {
        "paper": paper,
        "generated": _without(
            paper, "formation", "loose_offsets_m", "tight_offsets_m", "track_point_a_m", "track_point_b_m"
        ),
        "near": apply_overrides(paper, _NEAR),
        "climb": apply_overrides(paper, _CLIMB),
        "short": apply_overrides(paper, {"scenario.duration_s": 6.0}),
        "near_comms": apply_overrides(paper, {**_NEAR, **_COMMS}),
        "comms_03": apply_overrides(paper, {**_COMMS, "comms.loss_probability": 0.3}),
        "paper_layered": apply_overrides(paper, {"avoidance.method": "layered"}),
        "comms": apply_overrides(paper, _COMMS),
        "ge_burst": apply_overrides(paper, {**_COMMS, **_GE_BURST}),
        "ge_chain": apply_overrides(paper, {**_COMMS, "comms.loss_probability": 0.0, **_GE_CHAIN}),
        "optimal": apply_overrides(paper, {"allocation.method": "optimal"}),
        "strict_fixed": apply_overrides(paper, {"allocation.check_against_fixed": True}),
        "optimal_strict_fixed": apply_overrides(
            paper, {"allocation.method": "optimal", "allocation.check_against_fixed": True}
        ),
        "repair": apply_overrides(
            paper,
            {
                "allocation.method": "optimal",
                "allocation.check_against_fixed": True,
                "allocation.exhaustive_max_free": 0,
            },
        ),
        "encounter": _encounter_doc(strategic=False),
        "encounter_strategic": _encounter_doc(strategic=True),
        "wind_log": apply_overrides(paper, {"wind.steady_wind_mps": [6.0, 3.0, 0.0], "wind.profile": "log"}),
        "wind_turb": apply_overrides(
            paper, {"wind.severity": "light", "wind.steady_wind_mps": [6.0, 3.0, 0.0], "wind.onset_s": 2.0}
        ),
        "wind_frozen": apply_overrides(paper, {"wind.severity": "light", "wind.correlation": "frozen"}),
        "lost_early": apply_overrides(paper, {**_fault(4, 4.0, "lost"), "scenario.duration_s": 30.0}),
        "lost_tight": apply_overrides(paper, {**_fault(4, 170.0, "lost"), "scenario.duration_s": 200.0}),
        "radio": apply_overrides(paper, {**_fault(4, 200.0, "radio"), "scenario.duration_s": 300.0}),
        "engine": apply_overrides(paper, {**_fault(4, 4.0, "engine"), "scenario.duration_s": 40.0}),
    }
    # a generated ring of 10 (seed 0): three short paths with no detour below L_max (docs/model.md 8.6)
    from assembly.scenario.generate import generate

    docs["ring10"] = tomllib.loads(generate(10, "ring", "v", 0))
    docs["authority"] = apply_overrides(paper, {"formation.compression_rule": "speed_authority"})
    for shape in ("echelon", "grid"):
        docs[shape] = apply_overrides(docs["generated"], {"formation.shape": shape})
    return json.dumps(docs[name])


def scenario(doc_json: str):
    return scenario_from_document(json.loads(doc_json), PAPER_PATH)


def perturbed_doc(base: str, overrides: dict) -> str:
    return json.dumps(apply_overrides(json.loads(base_doc(base)), overrides))


# ---------------------------------------------------------------------------- probes
MISSION_S = 12.0  # simulated seconds of a mission probe: the assembly starts at 2.6 s
SHORT_S = 40.0  # a scenario this short is flown for its own duration


@functools.lru_cache(maxsize=None)
def mission(doc_json: str) -> dict:
    """A short analytic mission (``run_mission``): its outputs by name, as arrays or JSON text.

    The scenario's own duration if at most SHORT_S, else MISSION_S."""
    sc = scenario(doc_json)
    return _mission(doc_json, None if sc.duration_s <= SHORT_S else MISSION_S)


@functools.lru_cache(maxsize=None)
def mission_full(doc_json: str) -> dict:
    """The analytic mission for the scenario's own duration (a loss in the tight phase, a silent
    aircraft crossing the formation: minutes of simulated time, seconds of wall time)."""
    return _mission(doc_json, None)


def _mission(doc_json: str, duration_s: float | None) -> dict:
    from assembly import run_mission

    res = run_mission(scenario(doc_json), fdm="analytic", duration_s=duration_s)
    return _outputs(res.summary, res.trajectory, res.topology, res.events)


@functools.lru_cache(maxsize=None)
def mission_on(doc_json: str, duration_s: float, fdm_factory) -> dict:
    """A mission on the FDM ``fdm_factory`` builds (:class:`assembly.mission.Mission`)."""
    from assembly.loss import PHASE_NAMES
    from assembly.mission import Mission, MissionOptions

    sc = scenario(doc_json)
    m = Mission(
        sc,
        MissionOptions(fdm="analytic", duration_s=duration_s, seed=sc.seed, plots=False),
        fdm_factory=fdm_factory,
    )
    summary = m.run(None)
    rec = m.recorder
    return _outputs(summary, rec.trajectory_frame(PHASE_NAMES), rec.topology_frame(), rec.events_frame())


def _outputs(summary, tr, topo, ev) -> dict:
    keep = (
        "status",
        "reason",
        "scenario",
        "sim_time_s",
        "ground_station",
        "assignment",
        "phase_start_s",
        "final_formation_rms_error_m",
        "final_speed_spread_mps",
        "eso_rms_error",
        "min_separation_m",
        "faults",
        "detection_latency_s",
        "time_to_reform_s",
        "heartbeats",
        "g1_repairs",
        "en_route_reallocations",
    )
    return {
        "cmd": tr[["V_cmd", "phi_cmd", "theta_cmd", "psi_cmd"]].to_numpy(),
        "phi_cmd": tr["phi_cmd"].to_numpy(),
        "t": tr["t"].to_numpy(),
        "state": tr[["x", "y", "h", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi"]].to_numpy(),
        "controls": tr[["throttle", "elevator", "aileron", "rudder"]].to_numpy(),
        "weights": topo[["t", "i", "j", "weight"]].to_numpy(),
        "events": "\n".join(f"{r.t:.2f} {r.aircraft} {r.event} {r.detail}" for r in ev.itertuples()),
        "summary": json.dumps({k: summary.get(k) for k in keep}, sort_keys=True, default=str),
        "name": summary["scenario"],
        # what the [safety] criteria count (their own values, echoed in the summary, left out)
        "safety": json.dumps({k: v for k, v in (summary.get("safety") or {}).items()
                              if k in ("collision", "nmac", "loss_of_separation")}, sort_keys=True),
    }


def _straight_paths(sc):
    from assembly.dubins import plan_path, planning_radius_m
    from assembly.formation import assembly_points

    f = sc.formation
    pts = assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad, sc.n)
    radius = planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    pos, yaw = sc.aircraft.position_m, sc.aircraft.yaw_rad
    return [
        plan_path(pos[i], yaw[i], pts[i], f.heading_rad, radius, sc.dubins.max_climb_angle_rad)
        for i in range(sc.n)
    ]


def _fleet(sc, heights_m, speeds_mps, positions=None, yaw=None) -> np.ndarray:
    X = np.zeros((sc.n, 12))
    P = np.array(sc.aircraft.position_m if positions is None else positions, dtype=float)
    X[:, S.x : S.h + 1] = P
    X[:, S.h] = heights_m
    X[:, S.V] = speeds_mps
    X[:, S.psi] = sc.aircraft.yaw_rad if yaw is None else yaw
    X[:, S.alpha] = 0.04
    X[:, S.theta] = 0.04 + np.array([0.0, 0.01, -0.01, 0.02, 0.0])[: sc.n]
    X[:, S.phi] = np.array([0.0, 0.05, -0.05, 0.1, 0.0])[: sc.n]
    return X


@functools.lru_cache(maxsize=None)
def guidance(doc_json: str) -> dict:
    """FleetGuidance through every phase on a synthetic fleet with a repulsion acting: the commands.

    Steps are 20 s apart, so the speed slew (1 m/s^2) leaves room for the speed bounds to act."""
    from assembly import consensus
    from assembly.guidance import FleetGuidance
    from assembly.phases import Phase

    sc = scenario(doc_json)
    n = sc.n
    g = FleetGuidance(sc, method="numpy")
    A = np.ones((n, n)) - np.eye(n)
    F = np.zeros((n, 3))
    F[0] = [-60.0, 15.0, 25.0]  # a lifting push on aircraft 1 and a braking, sideways one on 2
    F[1] = [10.0, -40.0, -5.0]
    F[1, :2] -= 50.0 * np.array([np.cos(sc.aircraft.yaw_rad[1]), np.sin(sc.aircraft.yaw_rad[1])])
    h = 3000.0 + np.array([0.0, 60.0, -60.0, 20.0, 0.0])  # altitude errors: 2.3 deg of climb at tau 10 s
    V = 150.0 + np.array([0.0, 3.0, -3.0, 1.5, -1.5])
    out = [g.step(0.0, _fleet(sc, h, V), A, F).cmd]  # STANDBY
    g.start_assembly(10.0, _straight_paths(sc))
    X = _fleet(sc, h, V)
    out.append(g.step(20.0, X, A, F).cmd)  # POINT_ASSEMBLY
    X2 = X.copy()
    X2[:, S.x] += 300.0 * np.cos(X[:, S.psi])  # 300 m along the heading in one step (the follower's window)
    X2[:, S.y] += 300.0 * np.sin(X[:, S.psi])
    out.append(g.step(40.0, X2, A, F).cmd)
    mach = g.machine
    mach.phase[0], mach.arrival_time_s[0] = int(Phase.HOLDING), 50.0
    out.append(g.step(60.0, X2, A, F).cmd)  # one arrival: HOLDING and POINT_ASSEMBLY
    mach.phase[:] = int(Phase.ACCOMPANYING)
    mach.arrival_time_s[:] = 70.0
    out.append(g.step(80.0, X2, A, F).cmd)
    # TIGHT, 30 s into the compression: slots 200 m right of and 30 m above the track (the track
    # correction saturates laterally, not vertically), slot errors of tens of metres, headings apart
    mach.phase[:] = int(Phase.TIGHT)
    mach.fleet_phase_start_s[Phase.TIGHT] = 100.0 - 30.0
    mach.tight_start_own_s[:] = 100.0 - 30.0  # every aircraft's own compression clock
    off = g.desired_offsets(100.0)
    err = np.array([0.0, 200.0, 30.0]) + np.array(
        [[0.0, 0.0, 0.0], [40.0, -20.0, 10.0], [-30.0, 15.0, -80.0], [15.0, 5.0, 5.0], [-20.0, 10.0, -5.0]]
    )
    Q = off - off.mean(axis=0) + err + np.array([2000.0, 0.0, 0.0])
    P = consensus.from_track(Q, g.frame)
    yaw = g.frame.psi_l_rad + np.array([0.0, 0.3, -0.4, 0.1, 0.2])
    Xt = _fleet(sc, P[:, 2], V, positions=P, yaw=yaw)
    out.append(g.step(100.0, Xt, A, F).cmd)
    out.append(g.step(120.0, Xt, A, F).cmd)
    return {"cmd": np.concatenate(out)}


def _phase_inputs(sc, mach, t: float):
    """The scripted approach: distances shrink at 10 m/s; the speed spread falls at 0.1 m/s per s
    from ACCOMPANYING on; the RMS slot error falls at 0.1 m per s from TIGHT on."""
    from assembly import consensus
    from assembly.phases import Phase

    n = sc.n
    d = np.maximum(1000.0 - 10.0 * t, 0.0) + np.arange(n) * 20.0
    L = d + 150.0
    t_acc = mach.fleet_phase_start_s.get(Phase.ACCOMPANYING)
    t_tight = mach.fleet_phase_start_s.get(Phase.TIGHT)
    spread = 3.0 if t_acc is None else max(3.0 - 0.1 * (t - t_acc), 0.2)
    if t_tight is not None:
        spread = 0.5
    X = np.zeros((n, 12))
    X[:, S.V] = 150.0 + spread * np.linspace(0.0, 1.0, n)
    off = np.asarray(sc.formation.tight_offsets_m, dtype=float)
    frame = consensus.track_frame(sc.formation.track_point_a_m, sc.formation.track_point_b_m)
    rms = 40.0 if t_tight is None else max(40.0 - 0.1 * (t - t_tight), 0.0)
    e = np.zeros((n, 3))
    e[0, 0] = 1.0
    unit = consensus.formation_rms(off - off.mean(axis=0) + e, off)
    Q = off - off.mean(axis=0) + e * (rms / unit)
    X[:, S.x : S.h + 1] = consensus.from_track(Q, frame)
    return X, L, d


@functools.lru_cache(maxsize=None)
def phases(doc_json: str) -> dict:
    """The phase machine on the scripted approach (1 s steps, 700 s): arrival and fleet phase times."""
    from assembly.phases import PhaseMachine

    sc = scenario(doc_json)
    mach = PhaseMachine(sc.n, sc, method="numpy")
    mach.start_assembly(0.0)
    for k in range(1, 701):
        X, L, d = _phase_inputs(sc, mach, float(k))
        mach.update(float(k), X, L, d)
    times = {p.name: v for p, v in mach.fleet_phase_start_s.items()}
    return {"times": json.dumps({"arrivals": mach.arrival_time_s.tolist(), "fleet": times}, sort_keys=True)}


@functools.lru_cache(maxsize=None)
def allocation(doc_json: str, kernels_spy: bool = False) -> dict:
    """The allocation as the mission makes it (assembly points from M0 and the loose offsets)."""
    from assembly.allocation import allocate
    from assembly.dubins import planning_radius_m
    from assembly.formation import assembly_points

    sc = scenario(doc_json)
    f = sc.formation
    pts = assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad, sc.n)
    radius = planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    r = allocate(
        sc.aircraft.position_m,
        sc.aircraft.yaw_rad,
        pts,
        f.heading_rad,
        radius,
        sc.dubins.max_climb_angle_rad,
        sc.allocation,
    )
    crossings = [[i, j, round(c.x_m, 3), round(c.y_m, 3)] for i, j, c in r.exempt_crossings + r.conflicts]
    return {
        "result": json.dumps(
            {
                "assignment": r.assignment.tolist(),
                "outcome": r.outcome,
                "iterations": r.iterations,
                "changes": list(r.changes),
                "crossings": crossings,
                "theta": None if r.theta is None else np.round(r.theta, 9).tolist(),
            }
        )
    }


@functools.lru_cache(maxsize=None)
def wind(doc_json: str) -> dict:
    """The wind field of the scenario along three tracks (one near the ground), 20 s at 40 Hz."""
    from aircraft import WindField

    sc = scenario(doc_json)
    wf = WindField(sc.wind, 3, 7, 1.0 / 40.0)
    P = np.array([[0.0, 0.0, 3000.0], [500.0, 200.0, 300.0], [0.0, 800.0, 1.0]])
    V, psi = np.full(3, 150.0), np.array([0.0, 1.0, 2.0])
    rows = []
    for k in range(800):
        s = wf.step(P + k * 3.75 * np.column_stack([np.cos(psi), np.sin(psi), np.zeros(3)]), V, psi)
        rows.append(np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in s]))
    return {"wind": np.array(rows)}


@functools.lru_cache(maxsize=None)
def offsets(doc_json: str) -> dict:
    f = scenario(doc_json).formation
    return {"offsets": np.concatenate([f.loose_offsets_m, f.tight_offsets_m, [f.track_point_b_m]])}


PROBES = {
    "mission": mission,
    "mission_full": mission_full,
    "guidance": guidance,
    "phases": phases,
    "allocation": allocation,
    "wind": wind,
    "offsets": offsets,
}


# ---------------------------------------------------------------------------- the checks
@dataclass(frozen=True)
class Check:
    """Move ``[section] key`` to ``value`` (file units) on ``base`` and compare ``outputs`` of ``probe``.

    ``also`` are overrides that must move with the key (a value the validation ties to it); ``at``
    an index into a list-valued key (``"[0]"``: the first aircraft). ``also_in_reference = False``: the
    reference is the base itself (the companions are invalid without the key).
    """

    value: object
    probe: str = "mission"
    outputs: tuple = ("cmd",)
    base: str = "paper"
    also: dict = field(default_factory=dict)
    at: str = ""
    also_in_reference: bool = True


CHECKS: dict[tuple[str, str], Check] = {
    ("scenario", "duration_s"): Check(8.0, outputs=("summary",), base="short"),
    ("scenario", "seed"): Check(3, outputs=("summary", "events")),
    ("rates", "fdm_hz"): Check(240, outputs=("state",)),
    ("rates", "control_hz"): Check(60, outputs=("state",), also={"rates.guidance_hz": 10}),
    ("rates", "guidance_hz"): Check(20, outputs=("state",)),
    ("aircraft", "position_m"): Check([-9000.0, -700.0, 3000.0], outputs=("state",), at="[0]"),
    ("aircraft", "yaw_deg"): Check([110.0, 45.0, -45.0, 150.0, -150.0], outputs=("state",)),
    ("aircraft", "speed_mps"): Check([140.0, 150.0, 150.0, 150.0, 150.0], outputs=("state",)),
    ("speeds", "V_min_mps"): Check(125.0, "guidance"),
    ("speeds", "V_max_mps"): Check(175.0, "guidance"),
    ("ground_station", "loss_probability"): Check(0.5, outputs=("summary",)),
    ("ground_station", "retransmit_interval_s"): Check(2.0, outputs=("summary",)),
    ("ground_station", "max_retransmissions"): Check(1, outputs=("summary",)),
    ("ground_station", "id_assignment_delay_s"): Check(2.0, outputs=("summary",)),
    ("ground_station", "ack_delay_steps"): Check(5, outputs=("summary",)),
    ("ground_station", "link"): Check("comms", outputs=("summary", "events")),
    ("formation", "reference_point_m"): Check(
        [5000.0, 500.0, 3000.0],
        also={
            "formation.track_point_a_m": [5000.0, 500.0, 3000.0],
            "formation.track_point_b_m": [95000.0, 500.0, 3000.0],
        },
    ),
    ("formation", "heading_deg"): Check(10.0, base="generated"),
    ("formation", "shape"): Check("line_abreast", "offsets", ("offsets",), base="generated"),
    ("formation", "loose_spacing_m"): Check(2500.0, "offsets", ("offsets",), base="generated"),
    ("formation", "tight_spacing_m"): Check(1000.0, "offsets", ("offsets",), base="generated"),
    ("formation", "loose_vertical_step_m"): Check(50.0, "offsets", ("offsets",), base="generated"),
    ("formation", "tight_vertical_step_m"): Check(50.0, "offsets", ("offsets",), base="generated"),
    ("formation", "vertical_rule"): Check("per_row", "offsets", ("offsets",), base="generated"),
    ("formation", "v_half_angle_deg"): Check(60.0, "offsets", ("offsets",), base="generated"),
    ("formation", "echelon_side"): Check("left", "offsets", ("offsets",), base="echelon"),
    ("formation", "echelon_angle_deg"): Check(30.0, "offsets", ("offsets",), base="echelon"),
    ("formation", "grid_columns"): Check(2, "offsets", ("offsets",), base="grid"),
    ("formation", "loose_offsets_m"): Check(
        [
            [0.0, 0.0, 0.0],
            [-1500.0, -1700.0, 0.0],
            [-1500.0, 1500.0, 0.0],
            [-3000.0, -3000.0, 0.0],
            [-3000.0, 3000.0, 0.0],
        ]
    ),
    ("formation", "tight_offsets_m"): Check(
        [
            [0.0, 0.0, 0.0],
            [-650.0, -650.0, 150.0],
            [-650.0, 650.0, 100.0],
            [-1300.0, -1300.0, 100.0],
            [-1300.0, 1300.0, 100.0],
        ],
        "guidance",
    ),
    ("formation", "compression_time_s"): Check(60.0, "guidance"),
    # the paper's 120 s uses 0.64 of the along-track authority: at 0.3 the rule lengthens it
    ("formation", "compression_rule"): Check(
        "speed_authority", "guidance", also={"formation.compression_speed_fraction": 0.3}
    ),
    ("formation", "compression_speed_fraction"): Check(0.3, "guidance", base="authority"),
    ("formation", "track_point_a_m"): Check([5000.0, 300.0, 3000.0], "guidance"),
    ("formation", "track_point_b_m"): Check([95000.0, 0.0, 4000.0], "guidance"),
    # the generated B lies on the level line along the heading; the tight law reads only the track's
    # direction and climb (Section 3.5), so B's distance changes where B is, not the commands
    ("formation", "track_length_m"): Check(50000.0, "offsets", ("offsets",), base="generated"),
    ("phases", "arrival_radius_m"): Check(200.0, "phases", ("times",)),
    ("phases", "accompany_settle_speed_mps"): Check(2.0, "phases", ("times",)),
    ("phases", "accompany_settle_time_s"): Check(20.0, "phases", ("times",)),
    ("phases", "complete_position_error_m"): Check(30.0, "phases", ("times",)),
    ("phases", "complete_speed_spread_mps"): Check(0.4, "phases", ("times",)),
    ("phases", "complete_hold_s"): Check(20.0, "phases", ("times",)),
    ("phases", "path_end_tolerance_m"): Check(500.0, "phases", ("times",)),
    ("phases", "speed_average_s"): Check(5.0, "phases", ("times",)),
    ("allocation", "method"): Check("optimal", "allocation", ("result",)),
    ("allocation", "objective"): Check("max", "allocation", ("result",), base="optimal_strict_fixed"),
    ("allocation", "fixed"): Check({}, "allocation", ("result",)),
    ("allocation", "sign_zero"): Check(-1, "allocation", ("result",)),
    ("allocation", "sign_tolerance_m"): Check(600.0, "allocation", ("result",)),
    ("allocation", "check_against_fixed"): Check(True, "allocation", ("result",)),
    ("allocation", "crossing_step_m"): Check(400.0, "allocation", ("result",)),
    ("allocation", "iterations_per_free_squared"): Check(1, "allocation", ("result",), base="strict_fixed"),
    ("allocation", "max_iterations"): Check(5, "allocation", ("result",), base="strict_fixed"),
    ("allocation", "max_repair_iterations"): Check(1, "allocation", ("result",), base="repair"),
    ("allocation", "exhaustive_max_free"): Check(0, "allocation", ("result",), base="optimal_strict_fixed"),
    ("allocation", "max_changes_listed"): Check(1, "allocation", ("result",), base="strict_fixed"),
    ("dubins", "bank_limit_deg"): Check(25.0),
    ("dubins", "max_climb_angle_deg"): Check(2.0, "guidance"),
    ("dubins", "planning_speed_mps"): Check(160.0),
    ("topology", "mode"): Check("static", outputs=("weights",)),
    ("topology", "g1_edges"): Check([[1, 3], [3, 5], [5, 4], [4, 2], [2, 1]], outputs=("weights",)),
    ("topology", "c0"): Check(12.0, outputs=("weights",)),
    ("topology", "comm_radius_m"): Check(2000.0, outputs=("weights",)),
    ("topology", "h"): Check(8.0, outputs=("weights",)),
    ("gains", "K_V"): Check(0.4, "guidance"),
    ("gains", "K_theta"): Check(0.3, "guidance"),
    ("gains", "K_h"): Check(0.003, "guidance"),
    ("gains", "K_y"): Check(0.003, "guidance"),
    ("gains", "K_x"): Check(0.1, "guidance"),
    ("gains", "K_dd"): Check(0.2, "guidance"),
    ("gains", "K_psi"): Check(2.0, "guidance"),
    ("gains", "K_psi_phi"): Check(6.0, outputs=("phi_cmd",)),
    ("gains", "K_phi"): Check(1.0, "guidance"),
    ("guidance", "arrival_speed"): Check("paper", "guidance"),
    ("guidance", "accompany_lateral"): Check("wings_level", "guidance"),
    ("guidance", "standby_field"): Check(True, "guidance"),
    ("guidance", "speed_limits"): Check("aircraft", "guidance"),
    ("guidance", "track_error_form"): Check("formation_centre", "guidance"),
    ("guidance", "standby_altitude_time_constant_s"): Check(20.0, "guidance"),
    ("guidance", "slew_speed_command"): Check(False, "guidance"),
    ("guidance", "speed_command_rate_mps2"): Check(3.0, "guidance"),
    ("guidance", "track_error_unit_m"): Check(50.0, "guidance"),
    ("guidance", "track_correction_limit_deg"): Check(20.0, "guidance"),
    ("guidance", "heading_deviation_limit_deg"): Check(15.0, "guidance"),
    ("guidance", "pitch_deviation_limit_deg"): Check(4.0, "guidance"),
    # a user law (docs/laws.md) flies its own commands; its parameters reach its constructor (the
    # example's flight-path bound acts from the assembly start: U2 climbs to its transit layer)
    ("guidance", "law"): Check("examples.leader_follower:LeaderFollower"),
    ("guidance", "params"): Check({"max_flight_path_deg": 3.0},
                                  also={"guidance.law": "examples.leader_follower:LeaderFollower"}),
    ("avoidance", "method"): Check("layered", outputs=("cmd", "events")),
    ("avoidance", "starboard_turn"): Check(False, "guidance"),
    ("avoidance", "starboard_turn_gain"): Check(1.0, "guidance"),
    ("avoidance", "cap_avoidance"): Check(False, "guidance"),
    ("avoidance", "cap_fraction"): Check(0.3, "guidance"),
    ("avoidance", "bound_flight_path"): Check(False, "guidance"),
    ("avoidance", "flight_path_bound_deg"): Check(5.0, "guidance"),
    ("avoidance", "separation_m"): Check(1000.0, base="encounter"),
    ("avoidance", "vertical_separation_m"): Check(150.0, base="encounter"),
    ("avoidance", "layer_spacing_m"): Check(600.0, base="paper_layered", outputs=("events",)),
    ("avoidance", "lookahead_s"): Check(5.0, base="encounter"),
    ("avoidance", "detector"): Check("cpa", base="encounter"),
    ("avoidance", "resolution_climb_angle_deg"): Check(4.0, base="encounter"),
    ("avoidance", "resolution_spread_m"): Check(500.0, base="encounter"),
    ("avoidance", "resolution_turn_deg"): Check(60.0, base="encounter", also={"avoidance.lookahead_s": 8.0}),
    ("avoidance", "sense_tolerance_m"): Check(
        100.0, base="encounter", also={"aircraft.position_m[1][2]": 3050.0}
    ),
    ("avoidance", "clear_hold_s"): Check(10.0, base="encounter"),
    ("avoidance", "response_time_s"): Check(10.0, base="encounter"),
    ("avoidance", "strategic"): Check(True, base="encounter", outputs=("events",)),
    ("avoidance", "strategic_step_s"): Check(5.0, base="paper_layered", outputs=("events",)),
    ("avoidance", "strategic_basis"): Check("space", base="paper_layered", outputs=("events",)),
    ("apf", "b"): Check(2.0e5, base="near"),
    ("apf", "c_m"): Check(200.0, base="near"),
    ("apf", "z_min_m"): Check(300.0, base="near"),
    ("apf", "z_max_m"): Check(700.0, base="near"),
    ("apf", "continuous_force"): Check(False, base="near"),
    ("path_following", "cross_track_gain_per_m"): Check(0.004),
    ("path_following", "approach_angle_deg"): Check(30.0),
    ("path_following", "heading_gain_per_s"): Check(1.0),
    ("path_following", "altitude_time_constant_s"): Check(20.0, base="climb"),
    ("path_following", "bank_limit_deg"): Check(20.0),
    ("path_following", "climb_limit_deg"): Check(2.0, "guidance"),
    ("path_following", "sample_step_m"): Check(100.0),
    ("path_following", "search_window_m"): Check(100.0, "guidance"),
    ("inner_loop", "K1"): Check([2.0, 2.0, 1.5], outputs=("state",)),
    ("inner_loop", "K2"): Check([8.0, 8.0, 4.0], outputs=("state",)),
    ("inner_loop", "k_V"): Check(1.0, outputs=("state",)),
    ("inner_loop", "att_filter_omega_rps"): Check(4.0, outputs=("state",)),
    ("inner_loop", "att_filter_zeta"): Check(0.7, outputs=("state",)),
    ("inner_loop", "x2d_filter_tau_s"): Check(0.1, outputs=("state",)),
    ("inner_loop", "V_filter_omega_rps"): Check(0.8, outputs=("state",)),
    ("inner_loop", "V_filter_zeta"): Check(0.7, outputs=("state",)),
    ("inner_loop", "thrust_filter_tau_s"): Check(0.3, outputs=("state",)),
    ("inner_loop", "thrust_rate_n_per_s"): Check(300.0, outputs=("state",)),
    ("inner_loop", "bank_limit_deg"): Check(20.0, outputs=("state",)),
    ("inner_loop", "k_beta_per_s"): Check(3.0, outputs=("state",)),
    ("inner_loop", "eso_eta"): Check([2.0, 2.0, 2.0, 2.0], outputs=("state",)),
    ("inner_loop", "eso_mu"): Check([0.6, 0.6, 0.3, 0.3], outputs=("state",)),
    ("inner_loop", "eso_delta"): Check(0.05, outputs=("state",)),
    ("inner_loop", "eso_bandwidth_scale"): Check(3.0, outputs=("state",)),
    ("inner_loop", "speed_observer"): Check(False, outputs=("state",)),
    ("inner_loop", "speed_observer_omega_rps"): Check(3.0, outputs=("state",)),
    ("disturbance", "w1_on"): Check(False, outputs=("state",)),
    ("disturbance", "sensor_on"): Check(False, outputs=("state",)),
    ("disturbance", "aero_on"): Check(False, outputs=("state",)),
    ("disturbance", "w1_scale"): Check(2.0, outputs=("state",)),
    ("disturbance", "sensor_scale"): Check(2.0, outputs=("state",)),
    ("disturbance", "aero_k"): Check(1.2, outputs=("state",)),
    ("wind", "steady_wind_mps"): Check([5.0, 0.0, 0.0], outputs=("state", "cmd")),
    ("wind", "reference_height_m"): Check(50.0, "wind", ("wind",), base="wind_log"),
    ("wind", "profile"): Check("uniform", "wind", ("wind",), base="wind_log"),
    ("wind", "roughness_length_m"): Check(0.1, "wind", ("wind",), base="wind_log"),
    ("wind", "gusts"): Check(
        [{"start_s": 2.0, "amplitude_mps": [3.0, 0.0, 0.0], "length_m": 500.0}], "wind", ("wind",)
    ),
    ("wind", "severity"): Check("moderate", "wind", ("wind",), base="wind_turb"),
    ("wind", "correlation"): Check("frozen", "wind", ("wind",), base="wind_turb"),
    ("wind", "source"): Check("jsbsim", "wind", ("wind",), base="wind_turb"),
    ("wind", "wingspan_m"): Check(15.0, "wind", ("wind",), base="wind_turb"),
    ("wind", "min_height_m"): Check(10.0, "wind", ("wind",), base="wind_turb"),
    ("wind", "frozen_triads"): Check(64, "wind", ("wind",), base="wind_frozen"),
    ("wind", "frozen_min_wavenumber_rpm"): Check(1.0e-4, "wind", ("wind",), base="wind_frozen"),
    ("wind", "onset_s"): Check(5.0, "wind", ("wind",), base="wind_turb"),
    ("wind", "frozen_max_wavenumber_rpm"): Check(0.5, "wind", ("wind",), base="wind_frozen"),
    ("comms", "loss_model"): Check(
        "gilbert_elliott",
        outputs=("weights",),
        base="comms_03",
        also={"comms.burst_length_mean": 3.0},
        also_in_reference=False,
    ),
    ("comms", "loss_probability"): Check(0.4, outputs=("weights",), base="comms"),
    ("comms", "burst_length_mean"): Check(6.0, outputs=("weights",), base="ge_burst"),
    ("comms", "ge_p_good_to_bad"): Check(0.05, outputs=("weights",), base="ge_chain"),
    ("comms", "ge_p_bad_to_good"): Check(0.8, outputs=("weights",), base="ge_chain"),
    ("comms", "ge_loss_good"): Check(0.3, outputs=("weights",), base="ge_chain"),
    ("comms", "ge_loss_bad"): Check(0.5, outputs=("weights",), base="ge_chain"),
    ("comms", "latency_s"): Check(0.1, outputs=("weights",), base="comms"),
    ("comms", "jitter_s"): Check(0.05, outputs=("weights",), base="comms"),
    ("comms", "range_loss_start_m"): Check(1500.0, outputs=("weights",), base="comms"),
    ("comms", "range_loss_full_m"): Check(1600.0, outputs=("weights",), base="comms"),
    ("comms", "silent_intervals"): Check([[2, 4.0, 9.0]], outputs=("weights",), base="comms"),
    ("comms", "link_outages"): Check([[1, 2, 4.0, 11.0]], outputs=("weights",), base="comms"),
    ("comms", "timeout_s"): Check(2.0, outputs=("weights",), base="comms"),
    ("comms", "stale_policy"): Check("hold", outputs=("weights",), base="comms"),
    ("comms", "field_information"): Check("sensed", base="near_comms"),
    ("comms", "sensing_range_m"): Check(500.0, base="near", also={"comms.field_information": "sensed"}),
    ("navigation", "position_noise_m"): Check(5.0),  # the noisy nav state reaches the commands
    ("navigation", "speed_noise_mps"): Check(0.5),
    ("navigation", "heading_noise_deg"): Check(0.5),
    ("outputs", "eso_transient_s"): Check(5.0, outputs=("summary",)),
    # U1 and U3 start 1118 m apart at one altitude (Table 1); the companions put U3 100 m or 20 m higher
    ("safety", "collision_radius_m"): Check(1110.0, outputs=("safety",)),
    ("safety", "nmac_horizontal_m"): Check(1500.0, outputs=("safety",)),
    ("safety", "nmac_vertical_m"): Check(10.0, outputs=("safety",), also={
        "safety.nmac_horizontal_m": 1500.0, "aircraft.position_m[2][2]": 3020.0}),
    ("safety", "separation_horizontal_m"): Check(1500.0, outputs=("safety",)),
    ("safety", "separation_vertical_m"): Check(50.0, outputs=("safety",), also={
        "safety.separation_horizontal_m": 1500.0, "aircraft.position_m[2][2]": 3100.0}),
    # path stretching on the ring of 10: the stretched paths in the events
    ("dubins", "stretch"): Check("none", outputs=("events",), base="ring10"),
    ("dubins", "stretch_margin"): Check(0.1, outputs=("events",), base="ring10"),
    ("dubins", "stretch_grid_step_m"): Check(700.0, outputs=("events",), base="ring10"),
    ("dubins", "stretch_heading_step_deg"): Check(30.0, outputs=("events",), base="ring10"),
    ("dubins", "stretch_max_raise"): Check(0.1, outputs=("events",), base="ring10"),
    ("dubins", "stretch_raise_step"): Check(0.1, outputs=("events",), base="ring10"),
    ("dubins", "stretch_shortlist"): Check(1, outputs=("events",), base="ring10"),
    ("dubins", "stretch_tolerance_m"): Check(50.0, outputs=("events",), base="ring10"),
    # losing an aircraft (U4 lost at 4 s, in the tight phase at 170 s, silent at 200 s, engine out at 4 s)
    ("loss", "heartbeat_period_s"): Check(0.3, outputs=("events", "summary"), base="lost_early"),
    ("loss", "heartbeat_timeout_s"): Check(3.0, outputs=("events", "summary"), base="lost_early"),
    ("loss", "heartbeat_loss_probability"): Check(0.3, outputs=("summary",), base="lost_early"),
    ("loss", "reassign_en_route"): Check(False, outputs=("summary",), base="lost_early"),
    ("loss", "reassign_min_gain_m"): Check(
        0.0, outputs=("summary",), base="lost_early", also={"loss.reassign_min_gain_fraction": 0.0}
    ),
    ("loss", "reassign_min_gain_fraction"): Check(0.5, outputs=("summary",), base="lost_early"),
    ("loss", "reform_time_s"): Check(10.0, "mission_full", base="lost_tight"),
    ("loss", "silent_avoidance_s"): Check(120.0, "mission_full", base="radio"),
    ("loss", "glide_speed_mps"): Check(160.0, base="engine"),
    ("loss", "glide_flight_path_deg"): Check(-10.0, base="engine"),
    ("loss", "glide_speed_gain_rad_per_mps"): Check(0.002, base="engine"),
    ("loss", "glide_flight_path_limit_deg"): Check(2.0, base="engine"),
    ("loss", "exit_altitude_m"): Check(2990.0, outputs=("events",), base="engine"),
    ("outputs", "final_window_s"): Check(3.0, outputs=("summary",)),
    ("outputs", "link_event_weight"): Check(0.3, outputs=("events",)),
    ("outputs", "topology_log"): Check("all", outputs=("weights",)),
}

# Keys checked by a test of their own below (the wiring goes through a path the probes above do not see).
OWN_TESTS = {
    ("aircraft", "model"): "test_the_aircraft_model_is_the_one_flown",
    ("aircraft", "other_type_gains"): "test_other_type_gains_pick_the_rule_or_the_table",
    ("aircraft", "checked_types_only"):
        "test_check_results.test_a_type_not_cleared_is_refused_unless_the_scenario_says_so",
    ("dubins", "planning_speed"): "test_the_planning_speed_key_sets_each_aircrafts_radius",
    ("aircraft", "start_conflict_horizon_s"):
        "test_the_start_conflict_horizon_decides_which_starts_are_rejected",
    ("allocation", "chunk_segments"): "test_allocation_implementation_keys_reach_the_path_table",
    ("allocation", "kernels"): "test_allocation_implementation_keys_reach_the_path_table",
    ("avoidance", "strategic_rounds"): "test_strategic_rounds_reach_the_layer_planner",
    # a sampling step of the arc prediction: tests/test_turn_prediction.py spies on the step used
    ("avoidance", "arc_step_s"): "test_turn_prediction.test_the_arc_step_reaches_the_tactical_prediction",
    ("avoidance", "intent_heading_tolerance_deg"):
        "test_intent.test_the_intent_tolerances_reach_the_tactical_prediction",
    ("avoidance", "intent_track_tolerance_m"):
        "test_intent.test_the_intent_tolerances_reach_the_tactical_prediction",
    # acts only while a resolution meets the field, minutes into a dispersed draw: tests/test_safety_cases.py
    ("avoidance", "resolution_owns_vertical"):
        "test_safety_cases.test_the_field_pushing_a_resolving_aircraft_vertically_is_what_collided",
    ("disturbance", "w1_moment_gain_per_s"): "test_w1_moment_gain_acts_where_w1_cannot_enter_the_kinematics",
    ("frame", "origin_lat_deg"): "test_the_frame_origin_reaches_the_fdm_and_the_acmi_file",
    # acts at the tight start, minutes into a run: tests/test_slot_assignment.py
    ("apf", "tight_range_m"):
        "test_slot_assignment.test_the_field_deadlock_draw_completes_when_the_tight_field_has_a_shorter_range",
    ("formation", "tight_slots"):
        "test_slot_assignment.test_the_harsh_draw_that_deadlocks_completes_with_slots_by_position",
    # acts only after the fleet completes (minutes into a run): tests/test_safety_cases.py
    ("scenario", "end_after_complete_s"):
        "test_safety_cases.test_a_run_can_end_a_set_time_after_the_fleet_completes",
    ("frame", "origin_lon_deg"): "test_the_frame_origin_reaches_the_fdm_and_the_acmi_file",
    # one rule so far ("remove"): tests/test_reallocation.py checks what it does
    ("loss", "slot_rule"): "test_nobody_en_route_and_the_slot_rule",
}

# Keys that only name or describe a run: reported, and nothing else may change.
REPORTED_ONLY = {
    ("scenario", "name"): "names the run in the summary and the output folders",
    ("scenario", "description"): "one line for people, kept in the resolved scenario file",
}


def test_every_scenario_key_has_a_wiring_check():
    declared = set(KEYS)
    covered = set(CHECKS) | set(OWN_TESTS) | set(REPORTED_ONLY)
    assert not declared - covered, f"scenario keys without a wiring check: {sorted(declared - covered)}"
    assert not covered - declared, f"checks for keys that are not declared: {sorted(covered - declared)}"
    assert not set(CHECKS) & set(OWN_TESTS) and not set(CHECKS) & set(REPORTED_ONLY)


def _differs(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape != b.shape or not np.array_equal(a, b, equal_nan=True)
    return a != b


@pytest.mark.parametrize("section, key", sorted(CHECKS), ids=[f"{s}.{k}" for s, k in sorted(CHECKS)])
def test_moving_the_key_changes_the_law_it_configures(section, key):
    c = CHECKS[(section, key)]
    probe = PROBES[c.probe]
    base = base_doc(c.base)
    moved = perturbed_doc(c.base, {f"{section}.{key}{c.at}": c.value, **c.also})
    assert moved != base, f"[{section}] {key} = {c.value!r} is already the base's value"
    if c.also and c.also_in_reference:  # the key moves on top of its companions: they alone are the reference
        base = perturbed_doc(c.base, c.also)
    a, b = probe(base), probe(moved)
    changed = [o for o in c.outputs if _differs(a[o], b[o])]
    assert changed, (
        f"[{section}] {key} = {c.value!r} on base {c.base!r}: {c.probe} outputs {c.outputs} unchanged"
    )


@pytest.mark.parametrize(
    "section, key", sorted(REPORTED_ONLY), ids=[f"{s}.{k}" for s, k in sorted(REPORTED_ONLY)]
)
def test_reported_only_keys_change_nothing_but_the_report(section, key):
    base = base_doc("short")
    moved = perturbed_doc("short", {f"{section}.{key}": "wiring check"})
    a, b = mission(base), mission(moved)
    for o in ("cmd", "state", "controls", "weights", "events"):
        assert not _differs(a[o], b[o]), (section, key, o)
    if key == "name":
        assert a["name"] == "paper" and b["name"] == "wiring check"
    else:
        assert scenario(moved).description == "wiring check" != scenario(base).description


def test_k_psi_phi_in_gains_changes_the_flown_bank_commands():
    """Table 2's K_psi_phi has one place, [gains]; 6 instead of 3 changes the inner loop's heading
    hold, so the aircraft fly differently and the follower's bank commands (the trajectory's
    phi_cmd) differ once the assembly starts, but not before (STANDBY commands wings level)."""
    from assembly.mission import Mission, MissionOptions

    base = mission(base_doc("paper"))
    six = mission(perturbed_doc("paper", {"gains.K_psi_phi": 6.0}))
    opt = MissionOptions(fdm="analytic", duration_s=1.0, plots=False)
    assert Mission(scenario(perturbed_doc("paper", {"gains.K_psi_phi": 6.0})), opt).gains.k_psi_phi == 6.0
    assert Mission(scenario(base_doc("paper")), opt).gains.k_psi_phi == 3.0
    t = six["t"]
    d = np.abs(six["phi_cmd"] - base["phi_cmd"])
    assert np.all(d[t < 2.6] == 0.0)  # STANDBY: phi_cmd = 0 in both
    assert np.nanmax(d) > np.radians(0.1)  # the flown bank commands move by more than a tenth of a degree
    assert np.abs(six["state"][:, 9] - base["state"][:, 9]).max() > np.radians(0.5)  # and the flown bank


def test_the_aircraft_model_is_the_one_flown():
    """``[aircraft] model`` picks the type the FDM flies and the inner loop inverts: one type for the
    fleet, or one per aircraft (a mixed fleet, tests/test_mixed_scenario.py)."""
    from assembly.mission import Mission, MissionOptions

    opt = MissionOptions(fdm="analytic", duration_s=1.0, plots=False)
    m = Mission(scenario(base_doc("paper")), opt)
    assert m.params.name == "a4" and m.fdm.params.name == "a4"
    m = Mission(scenario(perturbed_doc("paper", {"aircraft.model": "t38"})), opt)
    assert m.params.name == "t38" and m.fdm.params.name == "t38" and m.inner.params.name == "t38"
    m = Mission(scenario(perturbed_doc("paper", {"aircraft.model": ["a4", "t38", "a4", "f4n", "a4"]})), opt)
    assert m.fdm.types == ("a4", "t38", "a4", "f4n", "a4")  # per aircraft


def test_other_type_gains_pick_the_rule_or_the_table():
    """``[aircraft] other_type_gains``: the T38 of a mixed fleet flies the rule's gains or the table's."""
    from aircraft import load_aircraft
    from aircraft.gain_rule import gains_for
    from assembly.mission import Mission, MissionOptions

    mixed = {"aircraft.model": ["a4", "t38", "a4", "a4", "a4"]}
    opt = MissionOptions(fdm="analytic", duration_s=1.0, plots=False)
    sc = scenario(perturbed_doc("paper", mixed))
    g = Mission(sc, opt).inner.gains_by_type
    assert g["a4"] == sc.inner_loop_gains() and g["t38"] == gains_for(load_aircraft("t38"), base=g["a4"])
    assert g["t38"] != g["a4"]
    sc = scenario(perturbed_doc("paper", {**mixed, "aircraft.other_type_gains": "inner_loop",
                                          "aircraft.checked_types_only": False}))  # the T38 fails it
    assert Mission(sc, opt).inner.gains_by_type["t38"] == sc.inner_loop_gains()


def test_the_planning_speed_key_sets_each_aircrafts_radius():
    """``[dubins] planning_speed``: "type" plans each aircraft at its type's cruise speed (the T38 at
    170 m/s, the A4 at planning_speed_mps), "fleet" (the default) every aircraft at planning_speed_mps."""
    from assembly.dubins import planning_radius_m

    mixed = {"aircraft.model": ["a4", "t38", "a4", "a4", "a4"]}
    sc = scenario(perturbed_doc("paper", {**mixed, "dubins.planning_speed": "type"}))
    bank = sc.dubins.bank_limit_rad
    a4, t38 = planning_radius_m(bank, 150.0), planning_radius_m(bank, 170.0)
    assert sc.planning_radii_m().tolist() == [a4, t38, a4, a4, a4]
    assert scenario(perturbed_doc("paper", mixed)).planning_radii_m() == a4  # "fleet", the default
    assert scenario(base_doc("paper")).planning_radii_m() == a4


def test_allocation_implementation_keys_reach_the_path_table(monkeypatch):
    """``kernels`` and ``chunk_segments`` select an implementation and a pre-filter (the results are
    equal by design, tests/test_allocation.py): the values must reach the code that uses them. In a
    mission the run's method (MissionOptions.method) selects the kernels, as for every other kernel."""
    import assembly.allocation as alloc

    seen = {"first_crossing": set(), "polyline": set()}
    real_fc, real_pl = alloc.first_crossing, alloc.polyline

    def fc(a, b, method="numba"):
        seen["first_crossing"].add(method)
        return real_fc(a, b, method=method)

    def pl(path, step, chunk):
        seen["polyline"].add(chunk)
        return real_pl(path, step, chunk)

    monkeypatch.setattr(alloc, "first_crossing", fc)
    monkeypatch.setattr(alloc, "polyline", pl)
    allocation.__wrapped__(
        perturbed_doc("paper", {"allocation.kernels": "numpy", "allocation.chunk_segments": 7})
    )
    assert seen == {"first_crossing": {"numpy"}, "polyline": {7}}
    seen = {"first_crossing": set(), "polyline": set()}
    allocation.__wrapped__(base_doc("paper"))
    assert seen == {"first_crossing": {"numba"}, "polyline": {32}}


def _no_kinematic_w1(kind, n, dt_s, aero_scale, origin_rad=None, **options):
    """The analytic fleet without kinematic disturbance input: w1 takes JSBSim's route (a body moment)."""
    from aircraft.fdm import make_fdm

    f = make_fdm("analytic", n, dt_s, aero_scale=aero_scale, **options)
    f.supports_kinematic_disturbance = False
    return f


def _analytic(kind, n, dt_s, aero_scale, origin_rad=None, **options):
    from aircraft.fdm import make_fdm

    return make_fdm("analytic", n, dt_s, aero_scale=aero_scale, **options)


def test_w1_moment_gain_acts_where_w1_cannot_enter_the_kinematics():
    base, moved = base_doc("paper"), perturbed_doc("paper", {"disturbance.w1_moment_gain_per_s": 3.0})
    assert _differs(
        mission_on(base, 6.0, _no_kinematic_w1)["state"], mission_on(moved, 6.0, _no_kinematic_w1)["state"]
    )
    # a backend that takes w1 in its kinematics has no use for the gain
    assert not _differs(mission_on(base, 6.0, _analytic)["state"], mission_on(moved, 6.0, _analytic)["state"])


def test_the_frame_origin_reaches_the_fdm_and_the_acmi_file(tmp_path):
    """The geodetic origin places JSBSim's globe (the FDM factory's ``origin_rad``) and the ACMI file."""
    from assembly.mission import Mission, MissionOptions

    got = {}

    def spy(kind, n, dt_s, aero_scale, origin_rad=None, **options):
        got["origin"] = origin_rad
        return _analytic(kind, n, dt_s, aero_scale, **options)

    for key, value in (("origin_lat_deg", 45.0), ("origin_lon_deg", 7.0)):
        sc = scenario(perturbed_doc("paper", {f"frame.{key}": value}))
        out = tmp_path / key
        Mission(sc, MissionOptions(fdm="analytic", duration_s=0.5, seed=1, plots=False), fdm_factory=spy).run(
            out
        )
        lat, lon = np.degrees(got["origin"])
        assert (lat, lon) == pytest.approx((45.0, 0.0) if key == "origin_lat_deg" else (40.0, 7.0))
        text = (out / "assembly.acmi").read_text()
        ref = "ReferenceLatitude=45.0000000" if key == "origin_lat_deg" else "ReferenceLongitude=7.0000000"
        assert ref in text


def test_strategic_rounds_reach_the_layer_planner(monkeypatch):
    """A second colouring round changes the layers only when the first creates a conflict between two
    aircraft it put on the same layer; on the Table 1 start and the crafted encounters the conflicts
    left after one round are between different layers, so the bound cannot move the outcome there.
    The value must reach the planner of the strategic layer."""
    import assembly.deconfliction as dec

    seen = []
    real = dec.plan_layers

    def spy(*args, **kwargs):
        seen.append(args[10] if len(args) > 10 else kwargs["max_rounds"])
        return real(*args, **kwargs)

    monkeypatch.setattr(dec, "plan_layers", spy)
    for rounds in (1, 3):
        mission.__wrapped__(
            perturbed_doc("paper_layered", {"scenario.duration_s": 3.0, "avoidance.strategic_rounds": rounds})
        )
    assert seen == [1, 3]


def test_the_start_conflict_horizon_decides_which_starts_are_rejected():
    # aircraft 3 head-on with aircraft 1, 1200 m apart at 300 m/s closing: they would pass
    # within z_min about 3.5 s after the start
    doc = tomllib.loads((SCENARIO_DIR / "paper.toml").read_text())
    doc["aircraft"]["position_m"][2] = [-9000.0, 700.0, 3000.0]
    doc["aircraft"]["yaw_deg"][0], doc["aircraft"]["yaw_deg"][2] = 90.0, -90.0
    with pytest.raises(ScenarioError, match="start_conflict_horizon_s"):
        scenario_from_document(apply_overrides(doc, {"aircraft.start_conflict_horizon_s": 6.0}), "h.toml")
    ok = scenario_from_document(apply_overrides(doc, {"aircraft.start_conflict_horizon_s": 2.0}), "h.toml")
    assert ok.aircraft.start_conflict_horizon_s == 2.0

