"""The fidelity ledger: every departure from the paper, switched one at a time, measured.

    python scripts/fidelity_ledger.py --fdm analytic    # fly, write docs/ledger/analytic.json, re-render
    python scripts/fidelity_ledger.py --fdm jsbsim      # the same on JSBSim (docs/ledger/jsbsim.json)
    python scripts/fidelity_ledger.py --render          # only re-render from the committed JSON
    python scripts/fidelity_ledger.py --refresh-facts   # recompute the quoted facts (no flying), re-render
    python scripts/fidelity_ledger.py --check           # exit 1 if a rendering is out of date

For each departure (:data:`DEPARTURES`), the paper scenario (``data/scenarios/paper.toml``,
the project's reading) is flown with that one switch moved to the paper's position; then
``paper_strict.toml`` (every switch at the paper's position where the A4 can fly it) is
flown, and again with each switch moved back to the project's position, one at a time.
Each run is measured by :func:`metrics` (status and reason, minimum separation and its
pair, arrival spread, phase times, final formation RMS error and speed spread, time at
idle throttle, collisions) and stored in ``docs/ledger/<fdm>.json``.

The renderings are pure functions of those JSON files: ``docs/ledger.md`` (analytic) and
``docs/ledger_jsbsim.md`` (:func:`render_backend`), and the summary of both in the "Fidelity
ledger" section of ``docs/interpretation.md``, between the markers ``<!-- ledger:start -->`` and
``<!-- ledger:end -->`` (:func:`render_summary`).
``tests/test_ledger.py`` checks that the committed files are these renderings.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA_DIR = ROOT / "docs" / "ledger"
DOCS = {"analytic": ROOT / "docs" / "ledger.md", "jsbsim": ROOT / "docs" / "ledger_jsbsim.md"}
SUMMARY = ROOT / "docs" / "interpretation.md"  # the page whose "Fidelity ledger" summarises both
START, END = "<!-- ledger:start -->", "<!-- ledger:end -->"
FDMS = ("analytic", "jsbsim")
FDM_LABEL = {"analytic": "analytic", "jsbsim": "JSBSim"}
IDLE_THROTTLE = 1e-3  # a throttle at or below this counts as idle (the throttle is normalised to [0, 1])


@dataclass(frozen=True)
class Departure:
    """One departure of ``paper.toml`` from the paper's text, and the switch that undoes it.

    ``paper_setting`` puts the switch at the paper's position and ``project_setting`` at
    ``paper.toml``'s (both dotted scenario overrides). ``strict_setting`` is what
    ``paper_strict.toml`` sets when the paper's position cannot be flown (None: the paper's
    position), and ``forced`` says why. Texts may name facts of :func:`facts` as ``{name}``.
    """

    key: str
    name: str
    paper: str
    project: str
    why: str
    paper_setting: dict
    project_setting: dict
    strict_setting: dict | None = None
    forced: str = ""
    extra: dict = field(default_factory=dict)


DEPARTURES = (
    Departure(
        "speed_clip",
        "speed clip after the field",
        "V_g1 = \\|F\\| acts as a speed command (Section 3.2); nothing bounds the blended speed",
        "the blended speed is clipped to [V_min, V_max] = [130, 170] m/s in every phase "
        '(`[guidance] speed_limits = "formation"`)',
        "Table 2's envelope. Head-on at 300 m the blended speed is {headon_speed_mps} m/s, "
        "and the clip makes it 130 m/s: the field's braking does nothing",
        {"guidance.speed_limits": "aircraft"},
        {"guidance.speed_limits": "formation"},
        forced="the A4 data's envelope ({a4_speed_range}) still bounds the command",
    ),
    Departure(
        "track_error_form",
        "Delta_d form",
        "theta_d = K_Delta_d s_h Delta_d_h, psi_d = K_Delta_d s_y Delta_d_y, Delta_d of the formation "
        "centre (Section 3.5)",
        'the track error of the aircraft\'s own slot (`track_error_form = "slot"`): absolute slot tracking '
        "as strong as one neighbour's K_y term",
        "each aircraft knows its own slot exactly; the centre needs the neighbours' states",
        {"guidance.track_error_form": "formation_centre"},
        {"guidance.track_error_form": "slot"},
    ),
    Departure(
        "track_error_unit",
        "Delta_d unit s_h, s_y",
        "s_h, s_y are not defined (read literally: 1, Delta_d in metres)",
        "Delta_d in units of 100 m (`track_error_unit_m = 100`): K_Delta_d = 0.1 gives 0.1 rad per 100 m",
        "0.1 rad per metre reaches the {track_clip_deg} deg clip at {track_clip_error_m} m of error",
        {"guidance.track_error_unit_m": 1.0},
        {"guidance.track_error_unit_m": 100.0},
    ),
    Departure(
        "accompany_lateral",
        "accompanying lateral law",
        "phi_ig2 = 0: wings level (Section 3.4)",
        "phi_cmd = 0 and the route's vector-field heading, so the inner loop banks K_psi_phi dpsi "
        '(`accompany_lateral = "route_heading"`)',
        "holds the loose-formation route laterally; the paper's law has no lateral term",
        {"guidance.accompany_lateral": "wings_level"},
        {"guidance.accompany_lateral": "route_heading"},
    ),
    Departure(
        "arrival_speed",
        "point-assembly speed law",
        "no law for the aircraft en route: V_h alone (Section 3.4)",
        "time-coordinated arrival V_i = clip(L_i / T*, V_min, V_max), T* from the remaining lengths each "
        'aircraft has heard (flooded in its messages) (`arrival_speed = "coordinated"`)',
        "arrivals closer together, so the holding phase is short",
        {"guidance.arrival_speed": "paper"},
        {"guidance.arrival_speed": "coordinated"},
    ),
    Departure(
        "standby_field",
        "field in STANDBY",
        "the field is not switched off in any phase (Section 3.2)",
        "off until the assembly command is confirmed (`standby_field = false`)",
        "there is nothing to fly round before the paths exist",
        {"guidance.standby_field": True},
        {"guidance.standby_field": False},
    ),
    Departure(
        "K_x",
        "K_x",
        "V_ig's equation writes K_h (Table 2: 0.001); the text after it says K_x, which Table 2 lacks",
        "K_x = 0.05 1/s",
        "linear estimate of the along-track time constant, (1 + K_V lambda) / (K_x lambda) on the tight "
        "formation's graph "
        "(Re lambda_2 = {tight_lambda2}): {tau_kx_paper_s} s at 0.001, {tau_kx_project_s} s at 0.05",
        {"gains.K_x": 0.001},
        {"gains.K_x": 0.05},
    ),
    Departure(
        "K_psi",
        "K_psi",
        "Table 2: 150",
        "K_psi = 1",
        "150 drives a heading/bank limit cycle on the A4 (`scripts/kpsi_study.py`)",
        {"gains.K_psi": 150.0},
        {"gains.K_psi": 1.0},
    ),
    Departure(
        "slew",
        "speed command slew",
        "none",
        "the speed command is slewed at 1 m/s^2",
        "the A4 decelerates at only {idle_decel_130}, {idle_decel_150} and {idle_decel_170} m/s^2 at idle "
        "at 130, 150 and 170 m/s (analytic model, 3000 m, C_act = 1.5 C_nom)",
        {"guidance.slew_speed_command": False},
        {"guidance.slew_speed_command": True},
    ),
    Departure(
        "tight_clips",
        "tight-phase clips",
        "none",
        "\\|theta_d\\|, \\|psi_d\\| <= 10 deg; \\|psi_ig - psi_l\\| <= 30 deg; "
        "\\|theta_ig - theta_i0 - theta_l\\| <= 8 deg",
        "bounded manoeuvres while in formation",
        {
            "guidance.track_correction_limit_deg": 90.0,
            "guidance.heading_deviation_limit_deg": 180.0,
            "guidance.pitch_deviation_limit_deg": 45.0,
        },
        {
            "guidance.track_correction_limit_deg": 10.0,
            "guidance.heading_deviation_limit_deg": 30.0,
            "guidance.pitch_deviation_limit_deg": 8.0,
        },
        forced="these are the largest bounds the scenario accepts",
    ),
    Departure(
        "starboard_turn",
        "starboard turn (rule of the air)",
        "none",
        "each pair's repulsion turned to starboard by atan(2) = 63 deg",
        "the turn direction of a mirror-symmetric encounter becomes a rule (both to starboard) instead of "
        "the geometry's residual asymmetry",
        {"avoidance.starboard_turn": False},
        {"avoidance.starboard_turn": True},
    ),
    Departure(
        "cap",
        "avoidance cap",
        "none",
        "\\|F + push\\| <= 0.9 V_cmd",
        "the blended velocity keeps a forward component",
        {"avoidance.cap_avoidance": False},
        {"avoidance.cap_avoidance": True},
    ),
    Departure(
        "flight_path_bound",
        "flight-path bound",
        "none",
        "\\|gamma_cmd\\| <= 10 deg after the field is blended in",
        "keeps the commanded pitch flyable",
        {"avoidance.bound_flight_path": False},
        {"avoidance.bound_flight_path": True},
        strict_setting={"avoidance.bound_flight_path": True},
        forced="without it paper_strict stalls just after TIGHT starts (the table below: "
        "paper_strict with this switch at the paper's position)",
        extra={"strict_paper_run": True},
    ),
    Departure(
        "bank_limit",
        "bank limit",
        "phi_ig = K_psi_phi (psi_ig - psi_i) - sum a K_phi (phi_i - phi_j), unbounded (Section 3.5)",
        "the inner loop bounds the bank reference at 40 deg (`[inner_loop] bank_limit_deg`)",
        "a bank authority; 36.6 deg flies the 150 m/s Dubins arcs at 170 m/s",
        {"inner_loop.bank_limit_deg": 80.0},
        {"inner_loop.bank_limit_deg": 40.0},
        strict_setting={"inner_loop.bank_limit_deg": 40.0},
        forced="at 80 deg (the largest the scenario accepts) paper_strict stalls in a turn (the table below)",
        extra={"strict_paper_run": True},
    ),
    Departure(
        "continuous_force",
        "field continuous at z_max",
        "Phi = b / (e^(z/c) - e^(z_min/c)) on (z_min, z_max], 0 beyond (Section 3.2)",
        "the force at z_max, {edge_force_mps} m/s, is subtracted inside the range "
        "(`[apf] continuous_force = true`)",
        "as written the force drops by {edge_force_mps} m/s at z_max = 900 m, {tight_margin_m} m inside "
        "the tight formation's nearest spacing",
        {"apf.continuous_force": False},
        {"apf.continuous_force": True},
    ),
    Departure(
        "speed_observer",
        "speed observer",
        "the speed law of Section 2.2 (no extended state)",
        "an extended state on V_dot (omega 1 rad/s)",
        "removes the steady speed error of the x1.5 drag",
        {"inner_loop.speed_observer": False},
        {"inner_loop.speed_observer": True},
    ),
)


# ---------------------------------------------------------------------------- measuring
def metrics(summary: dict, trajectory) -> dict:
    """The ledger's numbers for one run (JSON-able; None where a figure does not exist).

    Parameters
    ----------
    summary : dict, the run's ``summary.json``
    trajectory : pandas.DataFrame, the run's trajectory (columns ``t``, ``aircraft``, ``throttle``)
    """
    import numpy as np

    arr = list(summary["arrival_times_s"].values())
    idle = trajectory["throttle"].to_numpy() <= IDLE_THROTTLE
    steps = np.unique(trajectory["t"].to_numpy())
    dt = float(np.median(np.diff(steps))) if steps.size > 1 else 0.0  # the guidance step of the record
    idle_s = (trajectory.assign(idle=idle).groupby("aircraft")["idle"].sum() * dt).max()

    def num(v, nd=4):
        return None if v is None or not math.isfinite(v) else round(float(v), nd)

    return {
        "status": summary["status"],
        "reason": summary["reason"],
        "min_separation_m": num(summary.get("min_separation_m"), 1),
        "min_separation_pair": summary.get("min_separation_pair"),
        "min_separation_t_s": num(summary.get("min_separation_t"), 1),
        "arrival_spread_s": num(max(arr) - min(arr), 1) if all(v is not None for v in arr) else None,
        "phase_start_s": {k: num(v, 1) for k, v in summary["phase_start_s"].items()},
        "final_rms_m": num(summary.get("final_formation_rms_error_m")),
        "final_speed_spread_mps": num(summary.get("final_speed_spread_mps")),
        "idle_throttle_s": num(idle_s, 1),
        "collisions": len(summary.get("collisions", [])),
    }


def fly(scenario: str, fdm: str, overrides: dict) -> dict:
    """Fly one scenario with overrides and measure it (:func:`metrics`)."""
    from assembly import run_mission

    res = run_mission(scenario, fdm=fdm, overrides=overrides or None)
    return metrics(res.summary, res.trajectory)


def facts() -> dict:
    """Numbers the ledger's texts quote, computed from the code (backend-independent)."""
    import numpy as np

    from aircraft import S, load_aircraft
    from aircraft.fdm import make_fdm
    from assembly import topology
    from assembly.apf import edge_force, force_magnitude
    from assembly.guidance import blend_field
    from assembly.scenario import load_scenario

    sc = load_scenario("paper")
    out = {}
    # head-on at 300 m: the blended speed before the clip (cap on, no starboard push)
    F = np.array([[-float(force_magnitude(300.0, sc.apf)), 0.0, 0.0]])
    V, _, _ = blend_field(
        np.array([150.0]), np.array([0.0]), np.array([0.0]), F, 0.0, sc.avoidance.cap_fraction, method="numpy"
    )
    out["headon_speed_mps"] = f"{V[0]:.0f}"
    lo, hi = load_aircraft(sc.aircraft.model).envelope.speed_range_mps
    out["a4_speed_range"] = f"{lo:g}-{hi:g} m/s"
    # the along-track consensus on the tight formation's graph
    off = sc.formation.tight_offsets_m
    X = np.zeros((sc.n, 12))
    X[:, S.V] = 150.0
    X[:, S.x : S.h + 1] = off + np.array(sc.formation.reference_point_m)
    A = topology.adjacency(X, sc.g1_matrix(), sc.topology).A
    lam = float(np.sort(np.linalg.eigvals(np.diag(A.sum(axis=1)) - A).real)[1])
    out["tight_lambda2"] = f"{lam:.3g}"
    for key, K in (("tau_kx_paper_s", 0.001), ("tau_kx_project_s", sc.gains.K_x)):
        out[key] = f"{(1.0 + sc.gains.K_V * lam) / (K * lam):.0f}"
    # idle deceleration, level, 3000 m, C_act = 1.5 C_nom (the paper's drag), analytic model
    for V0 in (130.0, 150.0, 170.0):
        f = make_fdm("analytic", 1, 1.0 / 120.0, aero_scale=sc.disturbance.aero_scale)
        u = np.array(
            f.reset(np.array([V0]), np.array([3000.0]), np.array([0.0]), np.array([0.0]), np.array([0.0])),
            dtype=float,
        )
        u[:, 0] = 0.0
        X0 = f.state().copy()
        f.step(u, 240)
        out[f"idle_decel_{V0:.0f}"] = f"{(X0[0, S.V] - f.state()[0, S.V]) / 2.0:.1f}"
    out["edge_force_mps"] = f"{edge_force(sc.apf):.1f}"
    clip = sc.guidance.track_correction_limit_rad
    out["track_clip_deg"] = f"{np.degrees(clip):.0f}"
    out["track_clip_error_m"] = f"{clip / sc.gains.K_dd:.1f}"  # K_dd rad per metre with Delta_d in metres
    d = np.linalg.norm(off[:, None, :2] - off[None, :, :2], axis=-1) + np.eye(sc.n) * 1e9
    out["tight_margin_m"] = f"{d.min() - sc.apf.z_max_m:.0f}"
    return out


def measure_backend(fdm: str, log=print) -> dict:
    """Every run of the ledger on one backend: the JSON stored in ``docs/ledger/<fdm>.json``."""
    runs = {"paper": fly("paper", fdm, {})}
    log(f"{fdm} paper: {runs['paper']['status']}")
    for d in DEPARTURES:
        runs[f"paper|{d.key}"] = fly("paper", fdm, d.paper_setting)
        log(f"{fdm} paper, {d.name} at the paper's position: {runs[f'paper|{d.key}']['status']}")
    runs["paper_strict"] = fly("paper_strict", fdm, {})
    log(f"{fdm} paper_strict: {runs['paper_strict']['status']}")
    for d in DEPARTURES:
        back = d.project_setting if d.strict_setting is None else d.paper_setting
        runs[f"paper_strict|{d.key}"] = fly("paper_strict", fdm, back)
        log(f"{fdm} paper_strict, {d.name} switched: {runs[f'paper_strict|{d.key}']['status']}")
    return {"fdm": fdm, "generated_by": "scripts/fidelity_ledger.py", "facts": facts(), "runs": runs}


# ---------------------------------------------------------------------------- rendering
def _f(v, fmt="{:.0f}"):
    return "–" if v is None else fmt.format(v)


def _g3(v):
    return "–" if v is None else f"{v:.3g}"


def status_text(m: dict) -> str:
    if m["status"] == "completed":
        return "completed"
    return f"{m['status']}: {m['reason']}"


def cells(m: dict) -> list[str]:
    """The metric cells of one run, in the order of :data:`METRIC_HEADERS`."""
    ps = m["phase_start_s"]
    sep = (
        "–"
        if m["min_separation_m"] is None
        else f"{m['min_separation_m']:.0f}, {m['min_separation_pair']}, {m['min_separation_t_s']:.0f}"
    )
    return [
        status_text(m),
        sep,
        _f(m["arrival_spread_s"], "{:.1f}"),
        " / ".join(_f(ps[k], "{:.0f}") for k in ("accompanying", "tight", "complete")),
        _g3(m["final_rms_m"]),
        _g3(m["final_speed_spread_mps"]),
        _f(m["idle_throttle_s"], "{:.1f}"),
        str(m["collisions"]),
    ]


METRIC_HEADERS = (
    "status",
    "min separation (m), pair, t (s)",
    "arrival spread (s)",
    "accompanying / tight / complete (s)",
    "final RMS error (m)",
    "final speed spread (m/s)",
    "idle throttle (s)",
    "collisions",
)
_SHORT = (
    "status",
    "min sep (m)",
    "arrival spread (s)",
    "phases (s)",
    "RMS (m)",
    "speed spread (m/s)",
    "idle (s)",
    "collisions",
)


def _setting(ov: dict) -> str:
    return ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in ov.items())


def _fill(text: str, fx: dict) -> str:
    return text.format(**fx)


def render_backend(data: dict) -> str:
    """``docs/ledger.md`` (analytic) or ``docs/ledger_jsbsim.md`` from one backend's JSON."""
    fdm, runs, fx = data["fdm"], data["runs"], data["facts"]
    other = "ledger_jsbsim.md" if fdm == "analytic" else "ledger.md"
    head = "| run | " + " | ".join(METRIC_HEADERS) + " |"
    rule = "|---" * (1 + len(METRIC_HEADERS)) + "|"
    lines = [
        f"# Fidelity ledger, {FDM_LABEL[fdm]} backend",
        "",
        "Generated by `python scripts/fidelity_ledger.py` from "
        f"`docs/ledger/{fdm}.json`; do not edit. The other backend: [{other}]({other}). The "
        '"Fidelity ledger" of [interpretation.md](interpretation.md#fidelity-ledger) summarises both.',
        "",
        "Each departure of `paper.toml` (the project's reading of the paper) from the paper's text is a "
        "scenario switch. The first table flies `paper.toml` with one switch at a time moved to the paper's "
        "position; the second flies `paper_strict.toml` (every switch at the paper's position where the A4 "
        'can fly it) with one switch at a time moved back to the project\'s position. "idle throttle" is '
        "the most time one aircraft spent at idle throttle; phases are the fleet's start times.",
        "",
        "## The departures",
        "",
        "| departure | the paper's text | the project (`paper.toml`) | why | the paper's position | "
        "`paper_strict.toml` |",
        "|---|---|---|---|---|---|",
    ]
    for d in DEPARTURES:
        if d.strict_setting is not None:
            strict = f"{_setting(d.strict_setting)}: forced, {_fill(d.forced, fx)}"
        else:
            strict = "the paper's position" + (f"; {_fill(d.forced, fx)}" if d.forced else "")
        lines.append(
            f"| {d.name} | {d.paper} | {_fill(d.project, fx)} | {_fill(d.why, fx)} | "
            f"{_setting(d.paper_setting)} | {strict} |"
        )
    lines += [
        "",
        "## `paper.toml` with one switch at the paper's position",
        "",
        head,
        rule,
        "| **paper.toml** | " + " | ".join(cells(runs["paper"])) + " |",
    ]
    for d in DEPARTURES:
        lines.append(
            f"| {d.name}: {_setting(d.paper_setting)} | " + " | ".join(cells(runs[f"paper|{d.key}"])) + " |"
        )
    lines += [
        "",
        "## `paper_strict.toml` with one switch moved",
        "",
        "Each row moves one switch back to the project's position; for a forced departure the row "
        "instead flies the paper's position, which `paper_strict.toml` cannot keep.",
        "",
        head,
        rule,
        "| **paper_strict.toml** | " + " | ".join(cells(runs["paper_strict"])) + " |",
    ]
    for d in DEPARTURES:
        back = d.project_setting if d.strict_setting is None else d.paper_setting
        lines.append(
            f"| {d.name}: {_setting(back)} | " + " | ".join(cells(runs[f"paper_strict|{d.key}"])) + " |"
        )
    return "\n".join(lines) + "\n"


def _brief_status(m: dict) -> str:
    if m["status"] == "completed":
        return "completed"
    hit = re.search(r"at t = +([0-9.]+) s", m["reason"])
    if m["status"] == "diverged" and hit:
        return f"diverged at {float(hit.group(1)):.0f} s ({m['reason'].split(' at t =')[0]})"
    if "did not complete" in m["reason"]:
        return "did not complete"
    return status_text(m)


def _brief(m: dict) -> dict:
    """The metrics of a summary effect cell, formatted."""
    ps = m["phase_start_s"]
    sep = (
        "–"
        if m["min_separation_m"] is None
        else f"{m['min_separation_m']:.0f} m ({m['min_separation_pair']})"
    )
    return {
        "min sep": sep,
        "arrival spread": _f(m["arrival_spread_s"], "{:.1f} s"),
        "tight": _f(ps["tight"], "{:.0f} s"),
        "complete": _f(ps["complete"], "{:.0f} s"),
        "RMS": _f(m["final_rms_m"], "{:.3g} m"),
        "speed spread": _f(m["final_speed_spread_mps"], "{:.3g} m/s"),
        "idle": _f(m["idle_throttle_s"], "{:.1f} s"),
        "collisions": str(m["collisions"]),
    }


def effect(base: dict, m: dict) -> str:
    """What changes from ``base`` to ``m`` at the tables' precision: "metric a → b; ..."."""
    out = [f"**{_brief_status(m)}**"] if m["status"] != base["status"] else []
    a, b = _brief(base), _brief(m)
    out += [f"{k} {a[k]} → {b[k]}" for k in a if a[k] != b[k]]
    return "; ".join(out) if out else "no change"


def render_summary(datas: dict) -> str:
    """The ledger block of ``docs/interpretation.md`` from every backend's JSON (``{fdm: data}``)."""
    fx = next(iter(datas.values()))["facts"]
    fdms = [f for f in FDMS if f in datas]
    lines = [
        "Generated by `python scripts/fidelity_ledger.py` (full tables: [docs/ledger.md](ledger.md), "
        "[docs/ledger_jsbsim.md](ledger_jsbsim.md)). The measured effect is `paper.toml` with that one "
        "switch at the paper's position, against `paper.toml` (only the figures that change): min sep is the "
        "minimum separation and its pair; tight and complete are the fleet's phase start times; RMS and "
        "speed "
        "spread are the final formation's; idle is the most time one aircraft spent at idle throttle.",
        "",
        "| departure | the paper's text | the project | why | measured effect |",
        "|---|---|---|---|---|",
    ]
    for d in DEPARTURES:
        eff = "<br>".join(
            f"{FDM_LABEL[f]}: {effect(datas[f]['runs']['paper'], datas[f]['runs'][f'paper|{d.key}'])}"
            for f in fdms
        )
        lines.append(
            f"| {d.name} ({_setting(d.paper_setting)}) | {d.paper} | {_fill(d.project, fx)} | "
            f"{_fill(d.why, fx)} | {eff} |"
        )
    lines += [
        "",
        "`paper_strict.toml` beside `paper.toml`:",
        "",
        "| | "
        + " | ".join(f"{s}, {FDM_LABEL[f]}" for s in ("paper.toml", "paper_strict.toml") for f in fdms)
        + " |",
        "|---" * (1 + 2 * len(fdms)) + "|",
    ]
    runs = [datas[f]["runs"][s] for s in ("paper", "paper_strict") for f in fdms]
    for k, name in enumerate(METRIC_HEADERS):
        lines.append(f"| {name} | " + " | ".join(cells(r)[k] for r in runs) + " |")
    forced = [d for d in DEPARTURES if d.strict_setting is not None]
    lines += [
        "",
        "Forced in `paper_strict.toml` (the A4 cannot fly the paper's position), measured as "
        "`paper_strict.toml` with the switch at the paper's position:",
        "",
    ]
    for d in forced:
        res = "; ".join(
            f"{FDM_LABEL[f]}: {_brief_status(datas[f]['runs'][f'paper_strict|{d.key}'])}" for f in fdms
        )
        lines.append(
            f"- **{d.name}** ({_setting(d.strict_setting)} kept; {_setting(d.paper_setting)}): {res}."
        )
    return "\n".join(lines) + "\n"


def load_data() -> dict:
    """``{fdm: data}`` for every backend whose JSON is committed."""
    return {
        f: json.loads((DATA_DIR / f"{f}.json").read_text()) for f in FDMS if (DATA_DIR / f"{f}.json").exists()
    }


def with_ledger(text: str, block: str) -> str:
    """``text`` with the block between the ledger markers replaced by ``block``."""
    a, b = text.index(START) + len(START), text.index(END)
    return text[:a] + "\n" + block + text[b:]


def renderings(datas: dict) -> dict:
    """``{path: text}`` of every file the JSON renders into."""
    out = {DOCS[f]: render_backend(d) for f, d in datas.items()}
    out[SUMMARY] = with_ledger(SUMMARY.read_text(encoding="utf-8"), render_summary(datas))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fdm", choices=FDMS, help="fly the ledger on this backend and store its JSON")
    p.add_argument("--render", action="store_true", help="only re-render from the committed JSON")
    p.add_argument(
        "--check", action="store_true", help="exit 1 if a rendering differs from the committed file"
    )
    p.add_argument(
        "--refresh-facts", action="store_true", help="recompute the facts the texts quote (no flying)"
    )
    args = p.parse_args(argv)
    if args.refresh_facts:
        fx = facts()
        for f, data in load_data().items():
            data["facts"] = fx
            (DATA_DIR / f"{f}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    if args.fdm:
        data = measure_backend(args.fdm, log=lambda s: print(s, file=sys.stderr))
        DATA_DIR.mkdir(parents=True, exist_ok=True)
        (DATA_DIR / f"{args.fdm}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    datas = load_data()
    if not datas:
        print(f"no ledger data in {DATA_DIR}; run with --fdm first", file=sys.stderr)
        return 1
    stale = []
    for path, text in renderings(datas).items():
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            stale.append(path)
            if not args.check:
                path.write_text(text, encoding="utf-8")
    if args.check and stale:
        print(
            "out of date: "
            + ", ".join(str(s.relative_to(ROOT)) for s in stale)
            + "; run python scripts/fidelity_ledger.py --render",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
