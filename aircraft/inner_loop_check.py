"""The runnable check of the inner loop.

``python -m aircraft.inner_loop_check --fdm analytic|jsbsim --out DIR``.

One aircraft, trimmed at 150 m/s and 3000 m with C_act = 1.5 C_nom and every Section-4
disturbance, flies a command sequence (bank +-30 deg, pitch +-5 deg, heading +90 deg, speed
150 -> 130 -> 170 m/s) under :class:`aircraft.inner_loop.InnerLoop`; this module runs it,
summarises it and writes ``inner_loop.csv``, ``summary.json`` and the paper's Figures 1-2.
"""
from __future__ import annotations

import numpy as np

from aircraft import attitude as att
from aircraft import eso as eso_mod
from aircraft.inner_loop import F_RATE, F_THRUST, F_TRAVEL, N_FLAGS, InnerLoop, InnerLoopGains
from aircraft.state import ATTITUDE, RATES, S
from simbase.angles import wrap_pi
from simbase.files import atomic_write_bytes
from simbase.units import DEG_TO_RAD

__all__ = [
    "TRIM_SPEED_MPS", "TRIM_ALTITUDE_M", "DEFAULT_DURATION_S", "DEFAULT_FDM_RATE_HZ",
    "DEFAULT_CONTROL_RATE_HZ", "CSV_COLUMNS", "COMMAND_TIMELINE", "command_sequence", "run_inner_loop",
    "summarize", "write_outputs", "main",
]

TRIM_SPEED_MPS = 150.0  # the check run is trimmed at 150 m/s, 3000 m (Section 4)
TRIM_ALTITUDE_M = 3000.0
DEFAULT_DURATION_S = 120.0
DEFAULT_FDM_RATE_HZ = 120
DEFAULT_CONTROL_RATE_HZ = 60  # choice: integer divisor of the FDM rate; 60 Hz lets the ESO run faster than 40
CSV_COLUMNS = ("t", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "x", "y", "h",
               "V_cmd", "phi_cmd", "theta_cmd", "psi_cmd", "throttle", "elevator", "aileron", "rudder",
               "w1_phi", "w1_theta", "w1_psi", "w1_hat_phi", "w1_hat_theta", "w1_hat_psi",
               "w2_p", "w2_q", "w2_r", "w2_hat_p", "w2_hat_q", "w2_hat_r")
# Command timeline (choice): (start time s, V_cmd m/s, phi_cmd deg, theta offset from trim deg,
# heading change deg or None = bank only). ~120 s: bank +-30, pitch +-5, heading +90,
# speed 150 -> 130 -> 170.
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


def run_inner_loop(fdm_kind: str = "analytic", duration_s: float = DEFAULT_DURATION_S,
                   fdm_rate_hz: int = DEFAULT_FDM_RATE_HZ, control_rate_hz: int = DEFAULT_CONTROL_RATE_HZ,
                   use_eso: bool = True, gains: InnerLoopGains | None = None, disturbances=None,
                   timeline=COMMAND_TIMELINE):
    """Fly one aircraft through the command sequence; return a dict of recorded arrays.

    The true w2 recorded at control step k is what the ESO sees: the FDM's [p,q,r]_dot at
    t_k plus the rate-sensor disturbance's derivative, minus the nominal f + G u evaluated
    at the measured state with the surfaces held over the previous interval. On a backend
    without kinematic disturbances, w1 is injected as the equivalent body moment
    (``disturbance.equivalent_moment_nm``), recorded as true w1 = 0 (its effect is in w2).
    """
    from aircraft.disturbance import DisturbanceConfig, equivalent_moment_nm
    from aircraft.fdm import FDMError, make_fdm
    from aircraft.params import load_aircraft

    dist = DisturbanceConfig() if disturbances is None else disturbances
    if fdm_rate_hz % control_rate_hz:
        raise ValueError(f"control rate {control_rate_hz} Hz must divide the FDM rate {fdm_rate_hz} Hz")
    ratio = fdm_rate_hz // control_rate_hz
    dt_f = 1.0 / fdm_rate_hz
    dt_c = ratio * dt_f
    params = load_aircraft("a4")
    fdm = make_fdm(fdm_kind, 1, dt_f, aero_scale=dist.aero_scale)
    kinematic = bool(getattr(fdm, "supports_kinematic_disturbance", False))
    trim = fdm.reset(np.array([TRIM_SPEED_MPS]), np.array([TRIM_ALTITUDE_M]),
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
               gains=loop.gains, disturbances=dist)
    return rec


def _rms(a, axis=0):
    a = np.asarray(a, dtype=float)
    if a.size == 0 or np.all(np.isnan(a)):
        return float("nan")
    return np.sqrt(np.nanmean(a ** 2, axis=axis))


def summarize(rec) -> dict:
    """RMS tracking errors per channel, ESO errors over the second half, limit usage."""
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
    return {
        "status": rec["status"],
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
        "notes": {
            "w1_seen": "w1 - g(x1) d_sensor: with disturbed rate measurements the ESO's z3 can only "
                       "estimate this combination (x1_dot = g (x2_meas - d) + w1)",
            "w2": "FDM [p,q,r]_dot + d_sensor_dot - (f + G u) of the nominal model at the measured "
                  "state, u = surfaces held over the previous control interval",
        },
    }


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
        description="Fly one A4 through the inner-loop command sequence with the Section-4 disturbances.")
    p.add_argument("--fdm", choices=("analytic", "jsbsim"), default="analytic")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-eso", action="store_true", help="plain backstepping (no disturbance feedback)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, help="seconds (default 120)")
    p.add_argument("--fdm-rate", type=int, default=DEFAULT_FDM_RATE_HZ, help="Hz (default 120)")
    p.add_argument("--control-rate", type=int, default=DEFAULT_CONTROL_RATE_HZ,
                   help="Hz, divides the FDM rate (default 60)")
    p.add_argument("--eso-bandwidth-scale", type=float, default=eso_mod.PAPER_BANDWIDTH_SCALE,
                   help="ESO bandwidth scale s (1 = the paper's eta = 1)")
    return p


def main(argv=None) -> int:
    import sys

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
        gains = InnerLoopGains(eso_bandwidth_scale=a.eso_bandwidth_scale)
    except ValueError as exc:
        sys.stderr.write(f"aircraft.inner_loop: error: {exc}\n")
        return 2
    rec = run_inner_loop(a.fdm, a.duration, a.fdm_rate, a.control_rate, use_eso=not a.no_eso, gains=gains)
    try:
        summary = write_outputs(rec, a.out)
    except OSError as exc:
        sys.stderr.write(f"aircraft.inner_loop: error: cannot write to {a.out!r}: {exc}\n")
        return 2
    tr = summary["rms_tracking_error_vs_command"]
    print(f"{summary['status']}: RMS V {tr['V_mps']:.3f} m/s, phi {np.degrees(tr['phi_rad']):.3f} deg, "
          f"theta {np.degrees(tr['theta_rad']):.3f} deg, psi {np.degrees(tr['psi_rad']):.3f} deg -> {a.out}")
    return 0 if summary["status"] == "ok" else 1


if __name__ == "__main__":
    raise SystemExit(main())
