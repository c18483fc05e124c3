"""The runnable check of the inner loop, for any aircraft type.

``python -m aircraft.inner_loop_check --model MODEL --fdm analytic|jsbsim [--gains rule|default] --out DIR``.

One aircraft, trimmed at its type's middle trim speed and altitude (the A4: 150 m/s and 3000 m,
Section 4; :func:`aircraft.gain_rule.trim_condition`) with C_act = 1.5 C_nom and every Section-4
disturbance, flies a command sequence (bank +-30 deg, pitch +-5 deg, heading +90 deg, speed
trim -> trim - 20 -> trim + 20 m/s, the A4's 150 -> 130 -> 170) under
:class:`aircraft.inner_loop.InnerLoop`, with the A4's gains (``default``, the paper's tuning) or
the type's own (``rule``, :func:`aircraft.gain_rule.gains_for`). This module runs it, summarises
it, writes ``inner_loop.csv``, ``summary.json`` and the paper's Figures 1-2, and judges it
against the pass criteria below (:func:`evaluate`): PASS/FAIL per criterion, exit status 1 on a
failure (docs/model.md "Inner-loop gains per type").

**Pass criteria.** Each is the worst the A4 reaches today with its paper gains (ESO-backstepping,
either backend, docs/model.md "Inner-loop gains per type"), times :data:`CRITERIA_MARGIN` = 2,
rounded up; the same numbers judge every type:

* the run completes with finite states (no NaN, no FDM failure);
* bank: |phi - phi_cmd| after :data:`ATTITUDE_SETTLE_S` of each bank-hold segment;
* pitch: |theta - theta_cmd| after :data:`ATTITUDE_SETTLE_S` of every segment;
* heading: |psi - psi_cmd| from the end of the turn (the 90 deg at the bank limit, plus
  :data:`HEADING_SETTLE_S`) to the end of the heading hold;
* speed: |V - V_cmd| after :data:`SPEED_SETTLE_S` of each speed command, plus that step's
  allowance: how much longer the type's own engine needs for it than the A4's for its step
  (:func:`speed_step_allowances_s`; zero for the A4, and for every step a type makes as fast);
* saturation: no surface held at a travel or rate limit for longer than
  :data:`MAX_SURFACE_SATURATION_S` at a stretch.

**The speed allowance.** A speed step is thrust- or drag-limited: the A4's -20 m/s step takes
14.6 s at idle with C_act = 1.5 C_nom and its +40 m/s step 9.7 s at full throttle
(:func:`aircraft.speed_authority.shortest_speed_change_s`), so its 15 s settle leaves it 0.4 s
and 5.3 s of slack. A type whose engine needs longer for its own step (the T38's +40 m/s: 15.6 s)
would be judged before its airframe could have arrived, however good its loop. Each step of the
type's timeline is therefore judged ``max(0, t_type - t_A4)`` later, and the timeline's later
rows move by as much, so every window keeps its A4 length. The limits themselves are the same
for every type.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft import attitude as att
from aircraft.inner_loop import F_RATE, F_THRUST, F_TRAVEL, N_FLAGS, InnerLoop, InnerLoopGains
from aircraft.state import ATTITUDE, RATES, S
from simbase.angles import wrap_pi
from simbase.files import atomic_write_bytes
from simbase.units import DEG_TO_RAD, G0_MPS2

__all__ = [
    "COMMAND_TIMELINE_TRIM_SPEED_MPS", "DEFAULT_DURATION_S", "DEFAULT_FDM_RATE_HZ",
    "DEFAULT_CONTROL_RATE_HZ", "CSV_COLUMNS", "COMMAND_TIMELINE", "GAIN_CHOICES", "CRITERIA_MARGIN",
    "ATTITUDE_SETTLE_S", "HEADING_SETTLE_S", "SPEED_SETTLE_S", "MAX_BANK_ERROR_RAD", "MAX_PITCH_ERROR_RAD",
    "MAX_HEADING_ERROR_RAD", "MAX_SPEED_ERROR_MPS", "MAX_SURFACE_SATURATION_S", "Criterion",
    "SPEED_ALLOWANCE_REFERENCE", "command_sequence", "timeline_for", "speed_step_allowances_s",
    "stretch_timeline", "gains_of", "run_inner_loop", "settled_errors", "evaluate",
    "format_criteria", "summarize", "write_outputs", "main",
]

# The speed the command timeline's speeds are written for (the A4's middle trim, Section 4): for
# another type the timeline is shifted by its trim speed minus this (timeline_for).
COMMAND_TIMELINE_TRIM_SPEED_MPS = 150.0
DEFAULT_DURATION_S = 120.0
DEFAULT_FDM_RATE_HZ = 120
DEFAULT_CONTROL_RATE_HZ = 60  # choice: integer divisor of the FDM rate; 60 Hz lets the ESO run faster than 40
CSV_COLUMNS = ("t", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "x", "y", "h",
               "V_cmd", "phi_cmd", "theta_cmd", "psi_cmd", "throttle", "elevator", "aileron", "rudder",
               "w1_phi", "w1_theta", "w1_psi", "w1_hat_phi", "w1_hat_theta", "w1_hat_psi",
               "w2_p", "w2_q", "w2_r", "w2_hat_p", "w2_hat_q", "w2_hat_r")
# Command timeline (choice): (start time s, V_cmd m/s, phi_cmd deg, theta offset from trim deg,
# heading change deg or None = bank only). ~120 s: bank +-30, pitch +-5, heading +90,
# speed 150 -> 130 -> 170 (written for the A4's 150 m/s trim; timeline_for shifts it).
COMMAND_TIMELINE = (
    (0.0, 150.0, 0.0, 0.0, None),
    (3.0, 150.0, 30.0, 0.0, None),
    (13.0, 150.0, -30.0, 0.0, None),
    (23.0, 150.0, 0.0, 0.0, None),
    (30.0, 150.0, 0.0, 5.0, None),
    (37.0, 150.0, 0.0, -5.0, None),
    (44.0, 150.0, 0.0, 0.0, None),
    (50.0, 150.0, 0.0, 0.0, 90.0),
    (85.0, 130.0, 0.0, 0.0, 90.0),
    (102.0, 170.0, 0.0, 0.0, 90.0),
)
# --gains: "default" = InnerLoopGains() (the A4's paper tuning), "rule" = aircraft.gain_rule.gains_for.
GAIN_CHOICES = ("default", "rule")

# Pass criteria (module docstring). Each limit is the worst the A4 reaches with its paper gains
# (ESO-backstepping, 120 s, this code; analytic / JSBSim in the comments) x CRITERIA_MARGIN, rounded
# up to 0.1 deg, 0.1 m/s or 0.1 s. Plain backstepping (--no-eso) is judged for comparison only.
CRITERIA_MARGIN = 2.0
ATTITUDE_SETTLE_S = 3.0  # a bank or pitch step settles in 3 s (A4: a 60 deg bank reversal to 0.8 deg)
HEADING_SETTLE_S = 10.0  # after the turn at the bank limit: 2 time constants V / (g K_psi_phi) (A4: 5.1 s)
SPEED_SETTLE_S = 15.0  # a 20 or 40 m/s speed step, thrust- and drag-limited (A4: -20 m/s takes ~17 s)
MAX_BANK_ERROR_RAD = 1.7 * DEG_TO_RAD  # A4: 0.833 / 0.674 deg
MAX_PITCH_ERROR_RAD = 1.8 * DEG_TO_RAD  # A4: 0.888 / 0.604 deg
MAX_HEADING_ERROR_RAD = 1.9 * DEG_TO_RAD  # A4: 0.929 / 0.748 deg
MAX_SPEED_ERROR_MPS = 2.7  # A4: 1.230 / 1.338 m/s
MAX_SURFACE_SATURATION_S = 0.5  # A4: 0.217 / 0.233 s (rate-limited during the steps; travel-limited 0.03 s)
# The type whose slack over its own engine every type's speed steps keep (module docstring).
SPEED_ALLOWANCE_REFERENCE = "a4"


def command_sequence(t_s, theta0_rad: float, psi0_rad: float, timeline=COMMAND_TIMELINE) -> np.ndarray:
    """Commands [V_cmd, phi_cmd, theta_cmd, psi_cmd] at times ``t_s`` (T,) -> (T, 4)."""
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    starts = np.array([row[0] for row in timeline])
    idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(timeline) - 1)
    out = np.empty((t.size, 4))
    for j, (_, V, phi, dth, dpsi) in enumerate(timeline):
        sel = idx == j
        out[sel, 0] = V
        out[sel, 1] = phi * DEG_TO_RAD
        out[sel, 2] = theta0_rad + dth * DEG_TO_RAD
        out[sel, 3] = np.nan if dpsi is None else float(wrap_pi(psi0_rad + dpsi * DEG_TO_RAD))
    return out


def timeline_for(trim_speed_mps: float, timeline=COMMAND_TIMELINE) -> tuple:
    """``timeline`` with every speed shifted by ``trim_speed_mps`` - :data:`COMMAND_TIMELINE_TRIM_SPEED_MPS`.

    The A4 (150 m/s) gets :data:`COMMAND_TIMELINE` unchanged; a type trimmed at 170 m/s flies
    170 -> 150 -> 190 m/s (its three trim speeds, 20 m/s apart like the A4's).

    Parameters
    ----------
    trim_speed_mps : float, the type's middle trim speed
    timeline : tuple of (t_s, V_cmd, phi_cmd_deg, theta_offset_deg, heading_change_deg or None)
    """
    dv = float(trim_speed_mps) - COMMAND_TIMELINE_TRIM_SPEED_MPS
    if dv == 0.0:
        return tuple(timeline)
    return tuple((t, V + dv, phi, dth, dpsi) for t, V, phi, dth, dpsi in timeline)


def speed_step_allowances_s(params, timeline, altitude_m: float, aero_scale=1.5,
                            reference_timeline=COMMAND_TIMELINE,
                            reference: str = SPEED_ALLOWANCE_REFERENCE) -> tuple[float, ...]:
    """Per timeline row, the extra time (s) its speed step is given (module docstring).

    For each row whose V_cmd differs from the row before, ``max(0, t_type - t_ref)``: ``t_type``
    is the shortest time the type's engine allows for its step at ``altitude_m`` and
    ``aero_scale`` (:func:`aircraft.speed_authority.shortest_speed_change_s`), ``t_ref`` the
    reference type's for the same row of ``reference_timeline`` at its own trim altitude. Every
    other row gets 0. The reference type against its own timeline gets zeros without computing.

    Parameters
    ----------
    params : AircraftParams, the type checked
    timeline : tuple of rows (t_s, V_cmd, ...), the type's timeline (:func:`timeline_for`)
    altitude_m : float, the type's trim altitude, m
    aero_scale : float or mapping, the check's aerodynamic scale (C_act / C_nom)
    reference_timeline : tuple of rows, the reference type's timeline, row for row
    reference : str, the reference type

    Raises
    ------
    aircraft.speed_authority.SpeedAuthorityError
        The type (or the reference) cannot make one of the steps.
    ValueError
        The two timelines have different lengths.
    """
    from aircraft.gain_rule import trim_condition
    from aircraft.params import load_aircraft
    from aircraft.speed_authority import shortest_speed_change_s

    if len(timeline) != len(reference_timeline):
        raise ValueError(f"timeline has {len(timeline)} rows, the reference's {len(reference_timeline)}")
    if params.name.lower() == reference.lower() and tuple(timeline) == tuple(reference_timeline):
        return (0.0,) * len(timeline)
    ref = load_aircraft(reference)
    ref_alt = trim_condition(ref).altitude_m
    out = [0.0]
    for k in range(1, len(timeline)):
        v0, v1 = float(timeline[k - 1][1]), float(timeline[k][1])
        if v0 == v1:
            out.append(0.0)
            continue
        t_type = shortest_speed_change_s(params, v0, v1, altitude_m, aero_scale)
        t_ref = shortest_speed_change_s(ref, float(reference_timeline[k - 1][1]),
                                        float(reference_timeline[k][1]), ref_alt, aero_scale)
        out.append(max(0.0, t_type - t_ref))
    return tuple(out)


def stretch_timeline(timeline, allowances_s) -> tuple:
    """``timeline`` with each row's start moved by the allowances of the rows before it.

    Row k's own start stays; its segment, and so the window judged after its speed step, is
    ``allowances_s[k]`` longer.

    Parameters
    ----------
    timeline : tuple of rows (t_s, ...)
    allowances_s : sequence of float, one per row (:func:`speed_step_allowances_s`)
    """
    shift = np.concatenate([[0.0], np.cumsum(np.asarray(allowances_s, dtype=float))[:-1]])
    return tuple((float(row[0]) + float(d),) + tuple(row[1:]) for row, d in zip(timeline, shift))


def gains_of(choice: str, params, base: InnerLoopGains | None = None) -> InnerLoopGains:
    """The gains ``--gains`` names: ``"default"`` (``base`` or ``InnerLoopGains()``) or ``"rule"``
    (:func:`aircraft.gain_rule.gains_for` of ``params``, the fields it does not derive from ``base``).

    Parameters
    ----------
    choice : {"default", "rule"}
    params : AircraftParams
    base : InnerLoopGains, optional
    """
    if choice == "default":
        return InnerLoopGains() if base is None else base
    if choice == "rule":
        from aircraft.gain_rule import gains_for

        return gains_for(params, base=base)
    raise ValueError(f"gains {choice!r}; expected one of {list(GAIN_CHOICES)}")


def run_inner_loop(fdm_kind: str = "analytic", duration_s: float = DEFAULT_DURATION_S,
                   fdm_rate_hz: int = DEFAULT_FDM_RATE_HZ, control_rate_hz: int = DEFAULT_CONTROL_RATE_HZ,
                   use_eso: bool = True, gains: InnerLoopGains | None = None, disturbances=None,
                   timeline=None, model: str = "a4"):
    """Fly one aircraft of type ``model`` through the command sequence; return a dict of recorded arrays.

    The aircraft is trimmed at its type's middle trim speed and altitude
    (:func:`aircraft.gain_rule.trim_condition`). ``timeline`` (absolute speeds) defaults to
    :data:`COMMAND_TIMELINE` shifted to that trim speed (:func:`timeline_for`) and stretched by
    the type's speed allowances (:func:`speed_step_allowances_s`, :func:`stretch_timeline`;
    ``duration_s`` grows by the allowances of the rows it reaches); a ``timeline`` given is flown
    as it is, with no allowance. ``gains`` defaults to ``InnerLoopGains()``.

    The true w2 recorded at control step k is what the ESO sees: the FDM's [p,q,r]_dot at
    t_k plus the rate-sensor disturbance's derivative, minus the nominal f + G u evaluated
    at the measured state with the surfaces held over the previous interval. On a backend
    without kinematic disturbances, w1 is injected as the equivalent body moment
    (``disturbance.equivalent_moment_nm``), recorded as true w1 = 0 (its effect is in w2).
    """
    from aircraft.disturbance import DisturbanceConfig, equivalent_moment_nm
    from aircraft.fdm import FDMError, make_fdm
    from aircraft.gain_rule import trim_condition
    from aircraft.params import load_aircraft

    dist = DisturbanceConfig() if disturbances is None else disturbances
    if fdm_rate_hz % control_rate_hz:
        raise ValueError(f"control rate {control_rate_hz} Hz must divide the FDM rate {fdm_rate_hz} Hz")
    ratio = fdm_rate_hz // control_rate_hz
    dt_f = 1.0 / fdm_rate_hz
    dt_c = ratio * dt_f
    params = load_aircraft(model)
    tc = trim_condition(params)
    if timeline is None:
        timeline = timeline_for(tc.middle_speed_mps)
        allowances = speed_step_allowances_s(params, timeline, tc.altitude_m, dist.aero_scale)
        duration_s = float(duration_s) + sum(d for row, d in zip(timeline, allowances) if row[0] < duration_s)
        timeline = stretch_timeline(timeline, allowances)
    else:
        allowances = (0.0,) * len(timeline)
    # the A4 keeps the calls it always made (its backends' own defaults load the A4)
    opts = {} if params.name.lower() == "a4" else (
        {"params": params} if fdm_kind == "analytic" else {"aircraft": params.name})
    fdm = make_fdm(fdm_kind, 1, dt_f, aero_scale=dist.aero_scale, **opts)
    kinematic = bool(getattr(fdm, "supports_kinematic_disturbance", False))
    trim = fdm.reset(np.array([tc.middle_speed_mps]), np.array([tc.altitude_m]),
                     np.zeros(1), np.zeros(1), np.zeros(1))
    X = fdm.state()
    theta0, psi0 = float(X[0, S.theta]), float(X[0, S.psi])
    loop = InnerLoop(1, params, dt_c, gains=gains, use_eso=use_eso)
    Xm = X.copy()
    Xm[:, RATES] += dist.rate_sensor_rps(0.0)
    loop.reset(Xm, trim)
    n_ctrl = int(round(duration_s / dt_c))
    rec = {k: np.full((n_ctrl, w), np.nan) for k, w in (
        ("X", 12), ("cmd", 4), ("u", 4), ("w1", 3), ("w1_seen", 3), ("w1_hat", 3), ("w2", 3), ("w2_hat", 3),
        ("z1_err", 3), ("z2_err", 3), ("x1d", 3), ("V_ref", 1), ("chi", 1), ("flags", N_FLAGS),
        ("thrust", 1), ("F_T0", 1), ("F_T", 1))}
    rec["t"] = np.arange(n_ctrl) * dt_c
    u_prev = trim.copy()
    status = "ok"
    k_done = 0
    w_zero = np.zeros((1, 3))
    try:
        for k in range(n_ctrl):
            tick0 = k * ratio
            t = tick0 * dt_f
            X = fdm.state()
            d_s = dist.rate_sensor_rps(t)
            Xm = X.copy()
            Xm[:, RATES] += d_s
            cmd = command_sequence(t, theta0, psi0, timeline)
            terms = loop.model_terms(Xm)
            f, G = terms[0], terms[1]
            w2_true = (fdm.angular_accel_rps2() + dist.rate_sensor_rate_rps2(t)
                       - f - np.einsum("nij,nj->ni", G, u_prev[:, 1:]))
            U = loop.update(t, Xm, cmd, terms=terms)
            gx = att.euler_rate_matrix(X[:, S.phi], X[:, S.theta])
            w1 = dist.w1_rps(t)[None, :]
            rec["X"][k] = X[0]
            rec["cmd"][k] = cmd[0]
            rec["u"][k] = U[0]
            rec["w1"][k] = w1[0] if kinematic else 0.0
            rec["w1_seen"][k] = (w1 if kinematic else w_zero)[0] - gx[0] @ d_s
            rec["w1_hat"][k] = loop.w1_hat[0]
            rec["w2"][k] = w2_true[0]
            rec["w2_hat"][k] = loop.w2_hat[0]
            rec["z1_err"][k] = loop.z1[0] - Xm[0, ATTITUDE]
            rec["z2_err"][k] = loop.z2[0] - Xm[0, RATES]
            rec["x1d"][k] = loop.x1d[0]
            rec["V_ref"][k] = loop.V_ref[0]
            rec["chi"][k] = loop.chi_V[0]
            rec["flags"][k] = loop.saturation_flags[0]
            rec["thrust"][k] = fdm.thrust_n()[0]
            rec["F_T0"][k], rec["F_T"][k] = loop.thrust_demand_n[0]
            u_prev = U
            for j in range(ratio):
                tj = (tick0 + j) * dt_f
                w1j = dist.w1_rps(tj)[None, :]
                if kinematic:
                    fdm.set_kinematic_disturbance(w1j)
                elif dist.w1_on:
                    Xj = fdm.state()
                    fdm.set_disturbance_moment(equivalent_moment_nm(
                        w1j, Xj[:, S.phi], Xj[:, S.theta], params.inertia_kgm2))
                fdm.step(U, 1)
            k_done = k + 1
    except FDMError as exc:
        status = f"FDMError: {exc}"
        k_done = k
    for key in list(rec):
        rec[key] = rec[key][:k_done]
    rec.update(status=status, fdm=fdm_kind, use_eso=use_eso, dt_control_s=dt_c, dt_fdm_s=dt_f,
               kinematic_w1=kinematic, params=params, theta0=theta0, psi0=psi0,
               gains=loop.gains, disturbances=dist, model=params.name, timeline=tuple(timeline),
               speed_allowances_s=tuple(float(d) for d in allowances),
               trim_speed_mps=tc.middle_speed_mps, trim_altitude_m=tc.altitude_m)
    return rec


def _rms(a, axis=0):
    a = np.asarray(a, dtype=float)
    if a.size == 0 or np.all(np.isnan(a)):
        return float("nan")
    return np.sqrt(np.nanmean(a ** 2, axis=axis))


def summarize(rec) -> dict:
    """RMS tracking errors per channel, ESO errors over the second half, limit usage, and the
    pass criteria (:func:`settled_errors`, :func:`evaluate`)."""
    X, cmd, t = rec["X"], rec["cmd"], rec["t"]
    dt = rec["dt_control_s"]
    lim = rec["params"].limits
    bank_only = np.isnan(cmd[:, 3])
    e_phi = np.where(bank_only, X[:, S.phi] - cmd[:, 1], np.nan)
    e_psi = np.where(bank_only, np.nan, wrap_pi(X[:, S.psi] - np.nan_to_num(cmd[:, 3])))
    track = {
        "V_mps": float(_rms(X[:, S.V] - cmd[:, 0])),
        "phi_rad": float(_rms(e_phi)),
        "theta_rad": float(_rms(X[:, S.theta] - cmd[:, 2])),
        "psi_rad": float(_rms(e_psi)),
    }
    x1d = rec["x1d"]
    track_ref = {
        "V_mps": float(_rms(X[:, S.V] - rec["V_ref"][:, 0])),
        "phi_rad": float(_rms(X[:, S.phi] - x1d[:, 0])),
        "theta_rad": float(_rms(X[:, S.theta] - x1d[:, 1])),
    }
    half = t >= 0.5 * (t[-1] if t.size else 0.0)
    names1, names2 = ("phi", "theta", "psi"), ("p", "q", "r")
    e1 = _rms(rec["w1_hat"][half] - rec["w1"][half]) if half.any() else np.full(3, np.nan)
    e1s = _rms(rec["w1_hat"][half] - rec["w1_seen"][half]) if half.any() else np.full(3, np.nan)
    e2 = _rms(rec["w2_hat"][half] - rec["w2"][half]) if half.any() else np.full(3, np.nan)
    flags = rec["flags"].astype(bool) if rec["flags"].size else np.zeros((0, N_FLAGS), bool)
    u = rec["u"]
    surf = u[:, 1:]
    at_lim = (surf <= lim.lower_rad + 1e-12) | (surf >= lim.upper_rad - 1e-12)
    thr = u[:, 0]
    names = ("elevator", "aileron", "rudder")
    limits = {
        "surface_travel_limit_s": {n: float(flags[:, F_TRAVEL + i].sum() * dt) for i, n in enumerate(names)},
        "surface_at_limit_s": {n: float(at_lim[:, i].sum() * dt) for i, n in enumerate(names)},
        "surface_rate_limit_s": {n: float(flags[:, F_RATE + i].sum() * dt) for i, n in enumerate(names)},
        "thrust_demand_saturated_s": float(flags[:, F_THRUST].sum() * dt),
        "throttle_at_limit_s": float(((thr <= 0.0) | (thr >= 1.0)).sum() * dt),
        "surfaces_within_limits": bool(np.all(surf >= lim.lower_rad - 1e-12)
                                       and np.all(surf <= lim.upper_rad + 1e-12)),
        "throttle_within_limits": bool(np.all((thr >= 0.0) & (thr <= 1.0))),
    }
    limits["any_limit_hit"] = bool(flags.any() or limits["throttle_at_limit_s"] > 0)
    g = rec["gains"]
    criteria = evaluate(rec)
    return {
        "status": rec["status"],
        "passed": all(c.passed for c in criteria),
        "model": rec.get("model", "a4"),
        "trim": {"speed_mps": rec.get("trim_speed_mps"), "altitude_m": rec.get("trim_altitude_m")},
        "fdm": rec["fdm"],
        "use_eso": rec["use_eso"],
        "duration_s": float(t[-1] + dt) if t.size else 0.0,
        "control_rate_hz": round(1.0 / dt, 6),
        "fdm_rate_hz": round(1.0 / rec["dt_fdm_s"], 6),
        "w1_injection": "kinematic (Euler-angle rates)" if rec["kinematic_w1"] else
                        "equivalent body moment J g(x1)^-1 w1 * k_w1 (true w1 logged as 0, effect in w2)",
        "eso_bandwidth_scale": g.eso_bandwidth_scale,
        "speed_observer": bool(g.speed_observer and rec["use_eso"]),
        "rms_tracking_error_vs_command": track,
        "rms_tracking_error_vs_filtered_reference": track_ref,
        "rms_eso_error_second_half": {
            "w1_vs_injected_rps": {n: float(v) for n, v in zip(names1, np.atleast_1d(e1))},
            "w1_vs_seen_rps": {n: float(v) for n, v in zip(names1, np.atleast_1d(e1s))},
            "w2_rps2": {n: float(v) for n, v in zip(names2, np.atleast_1d(e2))},
        },
        "max_abs_chi_V_mps": float(np.max(np.abs(rec["chi"]))) if rec["chi"].size else 0.0,
        "limits": limits,
        "settled_errors": settled_errors(rec),
        "speed_allowances_s": [float(d) for d in rec.get("speed_allowances_s", ())],
        "speed_allowance_reference": SPEED_ALLOWANCE_REFERENCE,
        "criteria": [c.to_json() for c in criteria],
        "notes": {
            "w1_seen": "w1 - g(x1) d_sensor: with disturbed rate measurements the ESO's z3 can only "
                       "estimate this combination (x1_dot = g (x2_meas - d) + w1)",
            "w2": "FDM [p,q,r]_dot + d_sensor_dot - (f + G u) of the nominal model at the measured "
                  "state, u = surfaces held over the previous control interval",
        },
    }


def _segments(timeline, t_end: float):
    """(start, end, row) of each timeline row, the last ending at ``t_end``."""
    starts = [float(row[0]) for row in timeline]
    ends = starts[1:] + [float(t_end)]
    return [(a, b, row) for a, b, row in zip(starts, ends, timeline) if b > a]


def _max_abs(err, sel) -> float:
    """max |err| over ``sel`` (NaN if ``sel`` is empty or ``err`` non-finite there)."""
    if not np.any(sel):
        return float("nan")
    e = np.abs(np.asarray(err)[sel])
    return float(np.max(e)) if np.all(np.isfinite(e)) else float("nan")


def _longest_run_s(flags, dt: float) -> float:
    """Longest stretch (s) over which ``flags`` (T,) is True."""
    best = cur = 0
    for v in np.asarray(flags, dtype=bool):
        cur = cur + 1 if v else 0
        best = max(best, cur)
    return best * dt


def settled_errors(rec) -> dict:
    """The quantities the pass criteria judge (module docstring), from a :func:`run_inner_loop` record.

    Returns ``{"finite", "bank_error_rad", "pitch_error_rad", "heading_error_rad",
    "speed_error_mps", "surface_saturation_s", "heading_window_s"}``: the worst absolute
    error in each channel's settled windows (NaN when a window is empty), the longest stretch
    any surface was travel- or rate-limited, and the heading window (start, end) in s. The
    heading error is None when the timeline commands no heading.
    """
    t, X, cmd = rec["t"], rec["X"], rec["cmd"]
    dt = rec["dt_control_s"]
    timeline = rec["timeline"]
    t_end = float(t[-1] + dt) if t.size else 0.0
    finite = bool(rec["status"] == "ok" and t.size and np.all(np.isfinite(X))
                  and np.all(np.isfinite(rec["u"])))
    segs = _segments(timeline, t_end)
    bank = np.zeros(t.size, bool)
    pitch = np.zeros(t.size, bool)
    for a, b, row in segs:
        win = (t >= a + ATTITUDE_SETTLE_S) & (t < b)
        pitch |= win
        if row[4] is None:
            bank |= win
    # heading: from the end of the turn at the bank limit (+ HEADING_SETTLE_S) to the end of the hold
    heading = np.zeros(t.size, bool)
    hwin = (float("nan"), float("nan"))
    heading_commanded = any(row[4] is not None for _, _, row in segs)
    bank_limit = rec["gains"].bank_limit_rad
    k = 0
    while k < len(segs):
        a, _, row = segs[k]
        if row[4] is None:
            k += 1
            continue
        j = k
        while j + 1 < len(segs) and segs[j + 1][2][4] == row[4]:
            j += 1
        hold_end = segs[j][1]
        V = float(row[1])
        turn_s = abs(row[4]) * DEG_TO_RAD * V / (G0_MPS2 * math.tan(bank_limit))
        start = a + turn_s + HEADING_SETTLE_S
        if start < hold_end:
            heading |= (t >= start) & (t < hold_end)
            hwin = (start, hold_end)
        k = j + 1
    # speed: SPEED_SETTLE_S (plus the step's allowance) after every change of V_cmd, and after the start
    allowance = dict(zip((float(row[0]) for row in timeline),
                         rec.get("speed_allowances_s", (0.0,) * len(timeline))))
    speed = np.zeros(t.size, bool)
    changes = [segs[0][0]] if segs else []
    for (_, _, prev), (a, _, row) in zip(segs, segs[1:]):
        if row[1] != prev[1]:
            changes.append(a)
    for a, b in zip(changes, changes[1:] + [t_end]):
        speed |= (t >= a + SPEED_SETTLE_S + allowance.get(float(a), 0.0)) & (t < b)
    flags = rec["flags"].astype(bool) if rec["flags"].size else np.zeros((0, N_FLAGS), bool)
    sat = flags[:, F_TRAVEL:F_TRAVEL + 3].any(axis=1) | flags[:, F_RATE:F_RATE + 3].any(axis=1)
    return {
        "finite": finite,
        "bank_error_rad": _max_abs(X[:, S.phi] - cmd[:, 1], bank) if t.size else float("nan"),
        "pitch_error_rad": _max_abs(X[:, S.theta] - cmd[:, 2], pitch) if t.size else float("nan"),
        "heading_error_rad": (None if not heading_commanded else
                              _max_abs(wrap_pi(X[:, S.psi] - np.nan_to_num(cmd[:, 3])), heading)
                              if t.size else float("nan")),
        "speed_error_mps": _max_abs(X[:, S.V] - cmd[:, 0], speed) if t.size else float("nan"),
        "surface_saturation_s": _longest_run_s(sat, dt),
        "heading_window_s": [float(v) for v in hwin],
    }


@dataclass(frozen=True)
class Criterion:
    """One pass criterion's verdict: what the run reached (``value``) against the largest value
    that passes (``limit``), in ``unit``."""

    name: str
    passed: bool
    value: float
    limit: float
    unit: str

    def to_json(self) -> dict:
        """``{"name", "passed", "value", "limit", "unit"}``."""
        return {"name": self.name, "passed": bool(self.passed), "value": float(self.value),
                "limit": float(self.limit), "unit": self.unit}


def evaluate(rec) -> list[Criterion]:
    """Judge a :func:`run_inner_loop` record against the pass criteria (module docstring).

    An empty window or a non-finite error fails its criterion; a channel the timeline does not
    command (no heading change) passes as "not commanded", value NaN. Angles are in degrees.
    """
    e = settled_errors(rec)
    r2d = 1.0 / DEG_TO_RAD

    def ok(v, lim):
        return bool(e["finite"] and math.isfinite(v) and v <= lim)

    out = [Criterion("finite states, no FDM failure", e["finite"], 0.0 if e["finite"] else 1.0, 0.0, "")]
    for name, key, lim, scale, unit in (
            ("bank error after settling", "bank_error_rad", MAX_BANK_ERROR_RAD, r2d, "deg"),
            ("pitch error after settling", "pitch_error_rad", MAX_PITCH_ERROR_RAD, r2d, "deg"),
            ("heading error after the turn", "heading_error_rad", MAX_HEADING_ERROR_RAD, r2d, "deg"),
            ("speed error after settling", "speed_error_mps", MAX_SPEED_ERROR_MPS, 1.0, "m/s"),
            ("longest surface saturation", "surface_saturation_s", MAX_SURFACE_SATURATION_S, 1.0, "s")):
        if e[key] is None:
            out.append(Criterion(name + " (not commanded)", True, float("nan"), lim * scale, unit))
        else:
            out.append(Criterion(name, ok(e[key], lim), e[key] * scale, lim * scale, unit))
    return out


def format_criteria(criteria) -> str:
    """One line per criterion: ``PASS|FAIL  name: value <= limit unit``."""
    lines = []
    for c in criteria:
        if c.unit:
            lines.append(f"{'PASS' if c.passed else 'FAIL'}  {c.name}: {c.value:.3f} <= {c.limit:g} {c.unit}")
        else:
            lines.append(f"{'PASS' if c.passed else 'FAIL'}  {c.name}")
    return "\n".join(lines)


def write_outputs(rec, out_dir) -> dict:
    """Write inner_loop.csv, summary.json and the Figure 1/2 PNGs atomically; return the summary."""
    import io
    import json
    from pathlib import Path

    from aircraft import plots

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cols = np.column_stack([rec["t"], rec["X"], rec["cmd"], rec["u"], rec["w1"], rec["w1_hat"],
                            rec["w2"], rec["w2_hat"]]) if rec["t"].size else np.zeros((0, len(CSV_COLUMNS)))
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    if cols.size:
        np.savetxt(buf, cols, delimiter=",", fmt="%.10g")
    atomic_write_bytes(out / "inner_loop.csv", buf.getvalue().encode())
    summary = summarize(rec)
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=2, allow_nan=True) + "\n").encode())
    for name, fig in (("fig1_eso_observation_error.png", plots.figure1_observation_error(rec)),
                      ("fig2_disturbance_estimates.png", plots.figure2_disturbances(rec))):
        b = io.BytesIO()
        fig.savefig(b, format="png", dpi=110)
        plots.close(fig)
        atomic_write_bytes(out / name, b.getvalue())
    return summary


def _parser():
    import argparse

    class _OneLineParser(argparse.ArgumentParser):
        def error(self, message):
            import sys

            sys.stderr.write(f"aircraft.inner_loop: error: {message}\n")
            raise SystemExit(2)

    p = _OneLineParser(
        prog="python -m aircraft.inner_loop_check",
        description="Fly one aircraft through the inner-loop command sequence with the Section-4 "
                    "disturbances and judge it against the pass criteria.")
    p.add_argument("--model", default="a4", help="aircraft type: data/aircraft/<model>.toml (default a4)")
    p.add_argument("--fdm", choices=("analytic", "jsbsim"), default="analytic")
    p.add_argument("--gains", choices=GAIN_CHOICES, default="default",
                   help="default: the A4's paper gains; rule: the type's own (aircraft.gain_rule)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-eso", action="store_true", help="plain backstepping (no disturbance feedback)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION_S,
                   help="seconds (default 120, plus the type's speed allowances)")
    p.add_argument("--fdm-rate", type=int, default=DEFAULT_FDM_RATE_HZ, help="Hz (default 120)")
    p.add_argument("--control-rate", type=int, default=DEFAULT_CONTROL_RATE_HZ,
                   help="Hz, divides the FDM rate (default 60)")
    p.add_argument("--eso-bandwidth-scale", type=float, default=None,
                   help="ESO bandwidth scale s (1 = the paper's eta = 1; default: the gains' own, 1 for "
                        "the default gains)")
    return p


def main(argv=None) -> int:
    """The command line (module docstring): exit 0 when every criterion passes, 1 when one fails
    (or the type cannot be trimmed or flown on that backend), 2 on a bad argument. With
    ``--no-eso`` the criteria are printed for comparison and the exit status is the run's (0 when
    it completes).

    Parameters
    ----------
    argv : list of str, optional
    """
    import sys

    from aircraft.fdm import FDMError

    p = _parser()
    a = p.parse_args(argv)
    try:
        if not (np.isfinite(a.duration) and a.duration > 0):
            raise ValueError(f"--duration {a.duration!r}: expected a time > 0 s")
        if a.fdm_rate <= 0 or a.control_rate <= 0:
            raise ValueError(f"--fdm-rate {a.fdm_rate} / --control-rate {a.control_rate}: "
                             "expected positive integers")
        if a.fdm_rate % a.control_rate:
            raise ValueError(f"--control-rate {a.control_rate} Hz must divide --fdm-rate {a.fdm_rate} Hz")
        from aircraft.params import load_aircraft

        params = load_aircraft(a.model)
        gains = gains_of(a.gains, params)
        if a.eso_bandwidth_scale is not None:
            gains = gains.replace(eso_bandwidth_scale=a.eso_bandwidth_scale)
    except (ValueError, FDMError) as exc:
        sys.stderr.write(f"aircraft.inner_loop: error: {' '.join(str(exc).split())}\n")
        return 2
    try:
        rec = run_inner_loop(a.fdm, a.duration, a.fdm_rate, a.control_rate, use_eso=not a.no_eso, gains=gains,
                             model=a.model)
    except (ValueError, FDMError) as exc:  # no trim, or a backend without this type
        sys.stderr.write(f"aircraft.inner_loop: error: {a.model} on {a.fdm}: {' '.join(str(exc).split())}\n")
        return 1
    try:
        summary = write_outputs(rec, a.out)
    except OSError as exc:
        sys.stderr.write(f"aircraft.inner_loop: error: cannot write to {a.out!r}: {exc}\n")
        return 2
    tr = summary["rms_tracking_error_vs_command"]
    print(f"{a.model} on {a.fdm}, {a.gains} gains: {summary['status']}: RMS V {tr['V_mps']:.3f} m/s, "
          f"phi {np.degrees(tr['phi_rad']):.3f} deg, theta {np.degrees(tr['theta_rad']):.3f} deg, "
          f"psi {np.degrees(tr['psi_rad']):.3f} deg -> {a.out}")
    steps = [(row[1], d) for row, d in zip(rec["timeline"], rec["speed_allowances_s"]) if d > 0.0]
    if steps:
        print("speed steps judged later, by the extra time the type's engine needs over the "
              f"{SPEED_ALLOWANCE_REFERENCE.upper()}'s: "
              + ", ".join(f"+{d:.1f} s (to {v:g} m/s)" for v, d in steps))
    print(format_criteria(Criterion(**c) for c in summary["criteria"]))
    if a.no_eso:  # the criteria judge the paper's ESO-backstepping; plain backstepping is a comparison
        print(f"{'PASS' if summary['passed'] else 'FAIL'} (plain backstepping: for comparison, not judged)")
        return 0 if summary["status"] == "ok" else 1
    print("PASS" if summary["passed"] else "FAIL")
    return 0 if summary["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
