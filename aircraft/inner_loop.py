"""The inner loop: ESO + ESO-backstepping attitude law + constrained speed law (Section 2.2).

:class:`InnerLoop` turns fleet commands [V_cmd, phi_cmd, theta_cmd, psi_cmd] into
controls [throttle, elevator, aileron, rudder] for N aircraft at the control rate.
Two paths, one convention: :func:`control_step` is the readable numpy reference (the
nominal model terms of :func:`aircraft.dynamics.model_terms`, then :func:`control_law`
built on :mod:`aircraft.eso`, :mod:`aircraft.attitude`, :mod:`aircraft.speed`, then
:func:`aircraft.engine.throttle_for_thrust`); :func:`control_step_kernel` is its numba twin,
ONE call per control step (``control_law_kernel`` is the twin of ``control_law``).
``InnerLoop(method="numba"|"numpy")`` picks one; the pairs are tested equal to 1e-12 in
``tests/test_inner_loop.py``. The gains are one flat vector laid out by :data:`PARAMS`.

Run ``python -m aircraft.inner_loop_check --fdm analytic --out DIR`` (or ``aircraft-inner-loop``)
for the runnable check (:mod:`aircraft.inner_loop_check`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from aircraft import attitude as att
from aircraft import eso as eso_mod
from aircraft import speed as spd
from aircraft.dynamics import model_terms
from aircraft.dynamics_kernel import model_terms_kernel
from aircraft.engine import throttle_for_thrust
from aircraft.engine_kernel import throttle_for_thrust_kernel, throttle_one
from aircraft.eso import Z3, Z4
from aircraft.packed_params import pack_params
from aircraft.state import (
    ATTITUDE,
    COL_AILERON,
    COL_ALPHA,
    COL_BETA,
    COL_ELEVATOR,
    COL_H,
    COL_P,
    COL_PHI,
    COL_PSI,
    COL_Q,
    COL_R,
    COL_RUDDER,
    COL_THETA,
    COL_THROTTLE,
    COL_V,
    RATES,
    SURFACES,
    C,
    S,
    check_dt,
    check_fleet_state,
)
from simbase.angles import clip_scalar, wrap_pi_scalar
from simbase.layout import Layout
from simbase.schema import Section, param
from simbase.units import G0_MPS2

METHODS = ("numba", "numpy")


def _positive(n: int) -> dict:
    return dict(lo=0.0, lo_open=True, length=n)


@dataclass(frozen=True)
class InnerLoopGains(Section):
    """Gains and filter constants of the inner loop (Section 2.2; choices unless marked paper)."""

    K1: tuple = param((1.5, 1.5, 1.0), "diagonal backstepping gains of the attitude step (phi, theta, psi)",
                      unit="1/s", **_positive(3))
    K2: tuple = param((6.0, 6.0, 3.0), "diagonal backstepping gains of the rate step (p, q, r)", unit="1/s",
                      **_positive(3))
    k_V: float = param(0.5, "speed-error gain k_V of the constrained backstepping speed law", unit="1/s",
                       lo=0.0, lo_open=True)
    att_filter_omega_rps: float = param(2.5, "natural frequency of the 2nd-order command filter on the bank "
                                        "and pitch references (gives x1d, x1d_dot)", unit="rad/s", lo=0.0,
                                        lo_open=True)
    att_filter_zeta: float = param(1.0, "damping of that filter", unit="1", lo=0.0, lo_open=True)
    x2d_filter_tau_s: float = param(0.05, "time constant of the first-order filter on x2d (gives x2d_dot)",
                                    unit="s", lo=0.0, lo_open=True)
    V_filter_omega_rps: float = param(0.4, "natural frequency of the 2nd-order reference filter on V_cmd",
                                      unit="rad/s", lo=0.0, lo_open=True)
    V_filter_zeta: float = param(1.0, "damping of that filter", unit="1", lo=0.0, lo_open=True)
    thrust_filter_tau_s: float = param(0.1, "lag of the speed law's command filter", unit="s", lo=0.0,
                                       lo_open=True)
    thrust_rate_n_per_s: float = param(40000.0, "thrust-rate limit of the command filter (the J52 spools "
                                       "trim to full in about 1 s)", unit="N/s", lo=0.0, lo_open=True)
    k_psi_phi: float = param(att.K_PSI_PHI, "bank per heading error, phi_ref = phi_cmd + k_psi_phi "
                             "wrap(psi_cmd - psi) (Table 2 K_psi_phi; a scenario sets it in [gains])",
                             unit="rad/rad", lo=0.0, source="paper")
    bank_limit_rad: float = param(att.BANK_LIMIT_RAD, "bank authority of the heading-hold loop", unit="rad",
                                  file_unit="deg", lo=0.0, hi=80.0 * math.pi / 180.0, lo_open=True)
    k_beta_per_s: float = param(att.K_BETA_PER_S, "sideslip washout on the yaw-rate reference, "
                                "psi_d_dot = g tan(phi) / V + k_beta beta", unit="1/s", lo=0.0)
    eso_eta: tuple = param(eso_mod.PAPER_ETA, "ESO gains eta1..eta4 (Section 4)", unit="1", source="paper",
                           **_positive(4))
    eso_mu: tuple = param(eso_mod.PAPER_MU, "ESO exponents mu1..mu4 of fal (Section 4)", unit="1",
                          lo=0.0, hi=1.0, lo_open=True, length=4, source="paper")
    eso_delta: float = param(eso_mod.FAL_DELTA, "linear zone delta of fal", unit="1", lo=0.0, lo_open=True)
    eso_bandwidth_scale: float = param(eso_mod.PAPER_BANDWIDTH_SCALE, "s in eta -> (s, s, s^2, s^2) eta; 1 = "
                                       "the paper's gains", unit="1", lo=0.0, lo_open=True)
    speed_observer: bool = param(True, "beyond the paper: an extended state on V_dot removes the k = 1.5 "
                                 "drag mismatch (on only with the ESO)")
    speed_observer_omega_rps: float = param(1.0, "bandwidth w of that observer (l1 = 2 w, l2 = w^2)",
                                            unit="rad/s", lo=0.0, lo_open=True)


# The kernel's flat parameter vector (built once per InnerLoop by _pack_params): one list.
PARAMS = Layout("inner-loop parameters", [
    ("K1", 3), ("K2", 3), ("k_V", 1),
    ("att_filter_Ad", 4), ("att_filter_Bd", 2),  # bank/pitch command filter, [r, r_dot] ZOH
    ("x2d_filter_alpha", 1), ("x2d_filter_tau_s", 1),
    ("V_filter_Ad", 4), ("V_filter_Bd", 2),  # speed reference filter
    ("surface_lower_rad", 3), ("surface_upper_rad", 3), ("surface_step_rad", 1),
    ("mass_kg", 1), ("thrust_rate_n_per_s", 1), ("thrust_filter_alpha", 1),
    ("k_psi_phi", 1), ("bank_limit_rad", 1), ("k_beta_per_s", 1),
    ("eso_eta", 4), ("eso_mu", 4), ("eso_delta", 1),
    ("speed_obs_l1", 1), ("speed_obs_l2", 1), ("dt_s", 1),
])
P_K1 = PARAMS.K1
P_K2 = PARAMS.K2
P_KV = PARAMS.k_V
P_ADA = PARAMS.att_filter_Ad
P_BDA = PARAMS.att_filter_Bd
P_A2 = PARAMS.x2d_filter_alpha
P_TAU2 = PARAMS.x2d_filter_tau_s
P_ADV = PARAMS.V_filter_Ad
P_BDV = PARAMS.V_filter_Bd
P_LO = PARAMS.surface_lower_rad
P_HI = PARAMS.surface_upper_rad
P_DU = PARAMS.surface_step_rad
P_MASS = PARAMS.mass_kg
P_TRATE = PARAMS.thrust_rate_n_per_s
P_TLAG = PARAMS.thrust_filter_alpha
P_KPP = PARAMS.k_psi_phi
P_BANK = PARAMS.bank_limit_rad
P_KB = PARAMS.k_beta_per_s
P_ETA = PARAMS.eso_eta
P_MU = PARAMS.eso_mu
P_DELTA = PARAMS.eso_delta
P_L1 = PARAMS.speed_obs_l1
P_L2 = PARAMS.speed_obs_l2
P_DT = PARAMS.dt_s
N_PARAMS = PARAMS.size

# Columns of the commands (N, 4) the inner loop takes (psi_cmd NaN = bank only).
COMMANDS = Layout("inner-loop commands", [("V_cmd", 1), ("phi_cmd", 1), ("theta_cmd", 1), ("psi_cmd", 1)])
CMD_V, CMD_PHI, CMD_THETA, CMD_PSI = COMMANDS.V_cmd, COMMANDS.phi_cmd, COMMANDS.theta_cmd, COMMANDS.psi_cmd

# The controller's state arrays: a 2nd-order command filter's [value, rate] (attf (N, 2, 2) by
# channel [bank, pitch], vref (N, 2)) and the speed observer's [V_hat, d_hat] (vobs (N, 2)).
FILTER = Layout("command filter state", [("value", 1), ("rate", 1)])
R_VAL, R_DOT = FILTER.value, FILTER.rate
ATT_CHANNELS = Layout("attitude command filter channels", [("bank", 1), ("pitch", 1)])
A_BANK, A_PITCH = ATT_CHANNELS.bank, ATT_CHANNELS.pitch
SPEED_OBS = Layout("speed observer state", [("V_hat", 1), ("d_hat", 1)])
O_V, O_D = SPEED_OBS.V_hat, SPEED_OBS.d_hat

# Columns of the saturation flags (N, N_FLAGS) of the last command.
FLAGS = Layout("inner-loop saturation flags", [("travel", 3), ("rate", 3), ("thrust", 1)])
F_TRAVEL = FLAGS.travel
F_RATE = FLAGS.rate
F_THRUST = FLAGS.thrust
N_FLAGS = FLAGS.size
SPEED_OBS_SUBSTEPS = 1


def _pack_params(g: InnerLoopGains, limits, mass_kg: float, dt_s: float) -> np.ndarray:
    p = np.zeros(N_PARAMS)
    L = PARAMS
    p[L.slice("K1")] = g.K1
    p[L.slice("K2")] = g.K2
    p[P_KV] = g.k_V
    Ad, Bd = att.second_order_filter_matrices(g.att_filter_omega_rps, g.att_filter_zeta, dt_s)
    p[L.slice("att_filter_Ad")] = Ad.ravel()
    p[L.slice("att_filter_Bd")] = Bd
    p[P_A2] = att.first_order_alpha(g.x2d_filter_tau_s, dt_s)
    p[P_TAU2] = g.x2d_filter_tau_s
    Ad, Bd = att.second_order_filter_matrices(g.V_filter_omega_rps, g.V_filter_zeta, dt_s)
    p[L.slice("V_filter_Ad")] = Ad.ravel()
    p[L.slice("V_filter_Bd")] = Bd
    p[L.slice("surface_lower_rad")] = limits.lower_rad
    p[L.slice("surface_upper_rad")] = limits.upper_rad
    p[P_DU] = limits.surface_rate_rps * dt_s
    p[P_MASS] = mass_kg
    p[P_TRATE] = g.thrust_rate_n_per_s
    p[P_TLAG] = att.first_order_alpha(g.thrust_filter_tau_s, dt_s)
    p[P_KPP] = g.k_psi_phi
    p[P_BANK] = g.bank_limit_rad
    p[P_KB] = g.k_beta_per_s
    p[L.slice("eso_eta")] = eso_mod.effective_eta(g.eso_eta, g.eso_bandwidth_scale)
    p[L.slice("eso_mu")] = g.eso_mu
    p[P_DELTA] = g.eso_delta
    w = g.speed_observer_omega_rps
    p[P_L1] = 2.0 * w
    p[P_L2] = w * w
    p[P_DT] = dt_s
    return p


@numba.njit(cache=True)
def _solve3(a, b0, b1, b2):
    """attitude.solve3 for one 3x3 system (the adjugate formula)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    x0 = (c00 * b0 + c10 * b1 + c20 * b2) / det
    x1 = (c01 * b0 + c11 * b1 + c21 * b2) / det
    x2 = (c02 * b0 + c12 * b1 + c22 * b2) / det
    return x0, x1, x2


def control_law(p, n_sub, step_observers, use_eso, use_speed_obs, X, cmd, f, G, drag, gxa,
                tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs,
                out_x1d, out_x2d, out_F_T0, flags):
    """One step of the ESO, the ESO-backstepping attitude law and the constrained speed law
    (Section 2.2), numpy reference of :func:`control_law_kernel` (same arguments and order
    of operations).

    Parameters
    ----------
    p : (N_PARAMS,) packed gains (:data:`PARAMS`)
    n_sub : int, ESO Euler sub-steps
    step_observers : bool, advance the observers over the last interval (False on the first step)
    use_eso, use_speed_obs : bool, feed the ESO's / speed observer's estimates back
    X : (N, 12) measured state
    cmd : (N, 4) [V_cmd, phi_cmd, theta_cmd, psi_cmd (NaN = bank only)]
    f, G, drag, gxa, tmin, tmax : the nominal model terms (:func:`aircraft.dynamics.model_terms`)
    z, attf, x2d_f, u_prev, vref, F_T, chi, vobs : arrays
        The controller's state, updated in place: z (4, N, 3), attf (N, 2, 2), x2d_f (N, 3),
        u_prev (N, 3) (becomes the surfaces sent), vref (N, 2), F_T (N,), chi (N,), vobs (N, 2).
    out_x1d, out_x2d, out_F_T0, flags : arrays
        Written: out_x1d, out_x2d (N, 3), out_F_T0 (N,), flags (N, N_FLAGS) bool.
    """
    dt = p[P_DT]
    m = p[P_MASS]
    n = X.shape[0]
    x1 = X[:, ATTITUDE]
    x2 = X[:, RATES]
    gx = att.euler_rate_matrix(X[:, S.phi], X[:, S.theta])
    V, alpha, beta = X[:, S.V], X[:, S.alpha], X[:, S.beta]
    cab = np.cos(alpha) * np.cos(beta)
    if step_observers:
        b = f + np.einsum("nij,nj->ni", G, u_prev)
        z[...] = eso_mod.eso_step(z, dt, n_sub, x1, x2, gx, b, p[PARAMS.slice("eso_eta")],
                                  p[PARAMS.slice("eso_mu")], p[P_DELTA])
        vdot_model = (F_T * cab - drag) / m + gxa
        vh, dh = spd.speed_observer_step(vobs[:, O_V], vobs[:, O_D], V, vdot_model,
                                         p[P_L1], p[P_L2], dt, SPEED_OBS_SUBSTEPS)
        vobs[:, O_V], vobs[:, O_D] = vh, dh
    # references
    phi_ref = att.bank_reference(cmd[:, CMD_PHI], cmd[:, CMD_PSI], X[:, S.psi], p[P_KPP], p[P_BANK])
    Ad = p[PARAMS.slice("att_filter_Ad")].reshape(2, 2)
    Bd = p[PARAMS.slice("att_filter_Bd")]
    refs = np.stack([phi_ref, cmd[:, CMD_THETA]], axis=1)  # (N, 2)
    attf[...] = np.einsum("ij,ncj->nci", Ad, attf) + refs[:, :, None] * Bd
    x1d = np.stack([attf[:, A_BANK, R_VAL], attf[:, A_PITCH, R_VAL], X[:, S.psi]], axis=1)
    x1d_dot = np.stack([attf[:, A_BANK, R_DOT], attf[:, A_PITCH, R_DOT],
                        att.coordinated_yaw_rate(X[:, S.phi], V, beta, p[P_KB])], axis=1)
    out_x1d[...] = x1d
    w1h = z[Z3] if use_eso else np.zeros((n, 3))
    w2h = z[Z4] if use_eso else np.zeros((n, 3))
    delta1, x2d = att.virtual_rate_command(x1, x1d, x1d_dot, w1h, gx, p[PARAMS.slice("K1")])
    out_x2d[...] = x2d
    x2d_dot = (x2d - x2d_f) / p[P_TAU2]
    x2d_f[...] = x2d + (x2d_f - x2d) * p[P_A2]
    u_raw = att.surface_command(x2, x2d, x2d_dot, delta1, w2h, gx, f, G, p[PARAMS.slice("K2")])
    u, travel, rate = att.limit_surfaces(u_raw, u_prev, p[PARAMS.slice("surface_lower_rad")],
                                         p[PARAMS.slice("surface_upper_rad")], 1.0, p[P_DU])
    u_prev[...] = u
    # speed
    Ad = p[PARAMS.slice("V_filter_Ad")].reshape(2, 2)
    Bd = p[PARAMS.slice("V_filter_Bd")]
    vref[...] = vref @ Ad.T + cmd[:, CMD_V:CMD_V + 1] * Bd
    zbar = (V - vref[:, R_VAL]) - chi
    dhat = vobs[:, O_D] if (use_eso and use_speed_obs) else np.zeros(n)
    FT0 = spd.thrust_demand_n(zbar, vref[:, R_DOT], gxa, drag, dhat, alpha, beta, m, p[P_KV])
    out_F_T0[...] = FT0
    F_T_new, tsat = spd.thrust_command_filter(F_T, FT0, tmin, tmax, p[P_TRATE], p[P_TLAG], dt)
    F_T[...] = F_T_new
    chi[...] = spd.chi_update(chi, F_T, FT0, alpha, beta, m, p[P_KV], dt)
    flags[:, FLAGS.slice("travel")] = travel
    flags[:, FLAGS.slice("rate")] = rate
    flags[:, F_THRUST] = tsat


@numba.njit(cache=True)
def control_law_kernel(p, n_sub, step_observers, use_eso, use_speed_obs, X, cmd, f, G, drag, gxa,
                       tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs,
                       out_x1d, out_x2d, out_F_T0, flags):
    """numba twin of :func:`control_law` (same arguments, same order of operations)."""
    n = X.shape[0]
    g = np.empty((3, 3))
    b = np.empty(3)
    x1 = np.empty(3)
    x2 = np.empty(3)
    d = np.empty((eso_mod.N_ESO, 3))
    dt = p[P_DT]
    eta = p[P_ETA:P_ETA + 4]
    mu = p[P_MU:P_MU + 4]
    lin = eso_mod.fal_divisors(mu, p[P_DELTA])
    h_eso = dt / n_sub
    ek = math.exp(-p[P_KV] * dt)  # chi_V's exact decay over the step (speed.chi_update)
    for i in range(n):
        phi = X[i, COL_PHI]
        th = X[i, COL_THETA]
        psi = X[i, COL_PSI]
        sp = math.sin(phi)
        cp = math.cos(phi)
        tt = math.tan(th)
        ct = math.cos(th)
        g[0, 0] = 1.0
        g[0, 1] = sp * tt
        g[0, 2] = cp * tt
        g[1, 0] = 0.0
        g[1, 1] = cp
        g[1, 2] = -sp
        g[2, 0] = 0.0
        g[2, 1] = sp / ct
        g[2, 2] = cp / ct
        alpha = X[i, COL_ALPHA]
        beta = X[i, COL_BETA]
        V = X[i, COL_V]
        cab = math.cos(alpha) * math.cos(beta)
        m = p[P_MASS]
        # --- observers over the last control interval (inputs held: u_prev, F_T) -----
        if step_observers:
            for k in range(3):
                b[k] = (f[i, k] + G[i, k, 0] * u_prev[i, 0] + G[i, k, 1] * u_prev[i, 1]
                        + G[i, k, 2] * u_prev[i, 2])
                x1[k] = X[i, COL_PHI + k]
                x2[k] = X[i, COL_P + k]
            eso_mod.eso_step_one(z, i, h_eso, n_sub, x1, x2, g, b, eta, mu, p[P_DELTA], lin, d)
            vdot_model = (F_T[i] * cab - drag[i]) / m + gxa[i]
            h = dt / SPEED_OBS_SUBSTEPS
            for _ in range(SPEED_OBS_SUBSTEPS):
                e = V - vobs[i, O_V]
                vobs[i, O_V] = vobs[i, O_V] + h * (vdot_model + vobs[i, O_D] + p[P_L1] * e)
                vobs[i, O_D] = vobs[i, O_D] + h * (p[P_L2] * e)
        # --- attitude references: bank from heading, 2nd-order command filter -----------
        phi_ref = cmd[i, CMD_PHI]
        if not math.isnan(cmd[i, CMD_PSI]):
            phi_ref = phi_ref + p[P_KPP] * wrap_pi_scalar(cmd[i, CMD_PSI] - psi)
        phi_ref = clip_scalar(phi_ref, -p[P_BANK], p[P_BANK])
        for c in (A_BANK, A_PITCH):
            ref = phi_ref if c == A_BANK else cmd[i, CMD_THETA]
            r0 = attf[i, c, R_VAL]
            r1 = attf[i, c, R_DOT]
            attf[i, c, R_VAL] = p[P_ADA] * r0 + p[P_ADA + 1] * r1 + p[P_BDA] * ref
            attf[i, c, R_DOT] = p[P_ADA + 2] * r0 + p[P_ADA + 3] * r1 + p[P_BDA + 1] * ref
        x1d0 = attf[i, A_BANK, R_VAL]
        x1d1 = attf[i, A_PITCH, R_VAL]
        x1d2 = psi
        x1dd0 = attf[i, A_BANK, R_DOT]
        x1dd1 = attf[i, A_PITCH, R_DOT]
        x1dd2 = G0_MPS2 * math.tan(phi) / V + p[P_KB] * beta
        out_x1d[i, 0] = x1d0
        out_x1d[i, 1] = x1d1
        out_x1d[i, 2] = x1d2
        w10 = z[Z3, i, 0] if use_eso else 0.0
        w11 = z[Z3, i, 1] if use_eso else 0.0
        w12 = z[Z3, i, 2] if use_eso else 0.0
        d10 = phi - x1d0
        d11 = th - x1d1
        d12 = wrap_pi_scalar(psi - x1d2)
        x2d0, x2d1, x2d2 = _solve3(g, -p[P_K1] * d10 + x1dd0 - w10,
                                   -p[P_K1 + 1] * d11 + x1dd1 - w11,
                                   -p[P_K1 + 2] * d12 + x1dd2 - w12)
        out_x2d[i, 0] = x2d0
        out_x2d[i, 1] = x2d1
        out_x2d[i, 2] = x2d2
        # --- x2d_dot from a first-order filter on x2d --------------------------------
        a2 = p[P_A2]
        tau2 = p[P_TAU2]
        xd0 = (x2d0 - x2d_f[i, 0]) / tau2
        xd1 = (x2d1 - x2d_f[i, 1]) / tau2
        xd2 = (x2d2 - x2d_f[i, 2]) / tau2
        x2d_f[i, 0] = x2d0 + (x2d_f[i, 0] - x2d0) * a2
        x2d_f[i, 1] = x2d1 + (x2d_f[i, 1] - x2d1) * a2
        x2d_f[i, 2] = x2d2 + (x2d_f[i, 2] - x2d2) * a2
        # --- surface command u = G^-1(-K2 d2 + x2d_dot - f - g^T d1 - w2_hat) ----------
        w20 = z[Z4, i, 0] if use_eso else 0.0
        w21 = z[Z4, i, 1] if use_eso else 0.0
        w22 = z[Z4, i, 2] if use_eso else 0.0
        gt0 = g[0, 0] * d10 + g[1, 0] * d11 + g[2, 0] * d12
        gt1 = g[0, 1] * d10 + g[1, 1] * d11 + g[2, 1] * d12
        gt2 = g[0, 2] * d10 + g[1, 2] * d11 + g[2, 2] * d12
        r0 = -p[P_K2] * (X[i, COL_P] - x2d0) + xd0 - f[i, 0] - gt0 - w20
        r1 = -p[P_K2 + 1] * (X[i, COL_Q] - x2d1) + xd1 - f[i, 1] - gt1 - w21
        r2 = -p[P_K2 + 2] * (X[i, COL_R] - x2d2) + xd2 - f[i, 2] - gt2 - w22
        u0, u1, u2 = _solve3(G[i], r0, r1, r2)
        du = p[P_DU]
        for k in range(3):
            uk = u0 if k == 0 else (u1 if k == 1 else u2)
            uc = clip_scalar(uk, p[P_LO + k], p[P_HI + k])
            flags[i, F_TRAVEL + k] = uc != uk
            step = uc - u_prev[i, k]
            stepc = clip_scalar(step, -du, du)
            flags[i, F_RATE + k] = stepc != step
            u_prev[i, k] = u_prev[i, k] + stepc
        # --- constrained backstepping speed law -------------------------------------
        v0 = vref[i, R_VAL]
        v1 = vref[i, R_DOT]
        vref[i, R_VAL] = p[P_ADV] * v0 + p[P_ADV + 1] * v1 + p[P_BDV] * cmd[i, CMD_V]
        vref[i, R_DOT] = p[P_ADV + 2] * v0 + p[P_ADV + 3] * v1 + p[P_BDV + 1] * cmd[i, CMD_V]
        kV = p[P_KV]
        zbar = (V - vref[i, R_VAL]) - chi[i]
        dhat = vobs[i, O_D] if (use_eso and use_speed_obs) else 0.0
        FT0 = (m * (-kV * zbar + vref[i, R_DOT] - gxa[i] - dhat) + drag[i]) / cab
        out_F_T0[i] = FT0
        target = clip_scalar(FT0, tmin[i], tmax[i])
        flags[i, F_THRUST] = target != FT0
        stp = (target - F_T[i]) * (1.0 - p[P_TLAG])
        dmax = p[P_TRATE] * dt
        stp = clip_scalar(stp, -dmax, dmax)
        F_T[i] = clip_scalar(F_T[i] + stp, tmin[i], tmax[i])
        chi[i] = chi[i] * ek + (1.0 - ek) * ((F_T[i] - FT0) * cab / m) / kV


def control_step(p, params, n_sub, step_observers, use_eso, use_speed_obs, X, cmd, f, G, drag, gxa,
                 tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs,
                 out_x1d, out_x2d, out_F_T0, flags, throttle, out_u):
    """A whole control step, numpy reference of :func:`control_step_kernel`.

    The nominal model terms (:func:`aircraft.dynamics.model_terms` at k = 1, the controller's
    own thrust ``F_T`` and last surfaces ``u_prev``) into f, G, drag, gxa, tmin, tmax, then
    :func:`control_law`, then the throttle of the filtered thrust
    (:func:`aircraft.engine.throttle_for_thrust`) into ``throttle`` (N,); writes
    [throttle, elevator, aileron, rudder] into ``out_u`` (N, 4). ``params`` is the nominal
    :class:`~aircraft.params.AircraftParams` (the kernel takes it packed).
    """
    terms = model_terms(X, params, 1.0, thrust_n=F_T, surfaces_rad=u_prev)
    for out, value in zip((f, G, drag, gxa, tmin, tmax), terms):
        out[...] = value
    control_law(p, n_sub, step_observers, use_eso, use_speed_obs, X, cmd, f, G, drag, gxa,
                tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs, out_x1d, out_x2d, out_F_T0, flags)
    throttle[...] = throttle_for_thrust(F_T, X[:, S.V], X[:, S.h], params)
    out_u[:, C.throttle] = throttle
    out_u[:, SURFACES] = u_prev


@numba.njit(cache=True)
def control_step_kernel(p, pk, n_sub, step_observers, use_eso, use_speed_obs, X, cmd, f, G, drag, gxa,
                        tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs,
                        out_x1d, out_x2d, out_F_T0, flags, throttle, out_u):
    """numba twin of :func:`control_step`, one dispatch for a whole control step (``pk``: the
    nominal model packed by :func:`aircraft.packed_params.pack_params` at k = 1)."""
    model_terms_kernel(X, F_T, u_prev, pk, f, G, drag, gxa, tmin, tmax)
    control_law_kernel(p, n_sub, step_observers, use_eso, use_speed_obs, X, cmd, f, G, drag, gxa,
                       tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs,
                       out_x1d, out_x2d, out_F_T0, flags)
    for i in range(X.shape[0]):
        throttle[i] = throttle_one(F_T[i], X[i, COL_V], X[i, COL_H], pk)
        out_u[i, COL_THROTTLE] = throttle[i]
        out_u[i, COL_ELEVATOR] = u_prev[i, 0]
        out_u[i, COL_AILERON] = u_prev[i, 1]
        out_u[i, COL_RUDDER] = u_prev[i, 2]


class InnerLoop:
    """ESO-backstepping attitude control + constrained backstepping speed control, N aircraft.

    Parameters
    ----------
    n : int
        Number of aircraft.
    params : aircraft.params.AircraftParams
        The NOMINAL model the controller inverts (k = 1).
    dt_s : float
        Control step (s).
    gains : InnerLoopGains
    use_eso : bool
        False: the plain backstepping law (w_hat = 0; the observers still run, so their
        estimates can be logged, but nothing is fed back).
    method : {"numba", "numpy"}
        ``"numba"``: one call of :func:`control_step_kernel` per control step (default);
        ``"numpy"``: its reference :func:`control_step`.
    """

    def __init__(self, n: int, params, dt_s: float, gains: InnerLoopGains | None = None,
                 use_eso: bool = True, method: str = "numba"):
        if int(n) != n or n < 1:
            raise ValueError(f"InnerLoop n = {n!r}; expected a positive integer number of aircraft")
        if method not in METHODS:
            raise ValueError(f"InnerLoop method = {method!r}; expected 'numba' or 'numpy'")
        self.n = int(n)
        self.params = params
        self.dt_s = check_dt(dt_s, "InnerLoop dt_s")
        self.gains = InnerLoopGains() if gains is None else gains
        self.use_eso = bool(use_eso)
        self.method = method
        self._p = _pack_params(self.gains, params.limits, params.mass_kg, self.dt_s)
        # The nominal model (k = 1) packed once for the model-term and throttle kernels.
        self._pk = pack_params(params, 1.0)
        self._p.setflags(write=False)  # constant, read-only as the packed model (one kernel type)
        self.eso = eso_mod.ExtendedStateObserver(
            self.n, eta=self.gains.eso_eta, mu=self.gains.eso_mu, delta=self.gains.eso_delta,
            bandwidth_scale=self.gains.eso_bandwidth_scale, method=method)
        self._n_sub = self.eso.substeps(self.dt_s)
        self._alloc()

    def _alloc(self):
        n = self.n
        self._attf = np.zeros((n, ATT_CHANNELS.size, FILTER.size))
        self._x2d_f = np.zeros((n, 3))
        self._u = np.zeros((n, 3))
        self._vref = np.zeros((n, FILTER.size))
        self._F_T = np.zeros(n)
        self._chi = np.zeros(n)
        self._vobs = np.zeros((n, SPEED_OBS.size))
        self._x1d = np.zeros((n, 3))
        self._x2d = np.zeros((n, 3))
        self._F_T0 = np.zeros(n)
        self._flags = np.zeros((n, N_FLAGS), dtype=np.bool_)
        self._throttle = np.zeros(n)
        # Preallocated model terms of the last step (written by the step functions).
        self._terms = (np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros(n), np.zeros(n),
                       np.zeros(n), np.zeros(n))
        self._arrays = None  # state_arrays(), cached
        self._started = False
        self._reset_done = False

    # ------------------------------------------------------------------ model terms
    def model_terms(self, X: np.ndarray):
        """Nominal model terms the laws use (k = 1), fresh arrays.

        Parameters
        ----------
        X : ndarray (N, 12)
            (Measured) fleet state.

        Returns
        -------
        f (N, 3) rad/s^2, G (N, 3, 3) rad/s^2 per rad, D (N,) N, g_xa (N,) m/s^2,
        T_min (N,) N, T_max (N,) N: :func:`aircraft.dynamics.model_terms` at the controller's
        own thrust demand and the surfaces it last sent (``method="numpy"``) or its twin
        :func:`aircraft.dynamics_kernel.model_terms_kernel`.
        """
        n = self.n
        X = np.ascontiguousarray(X, dtype=float)
        if self.method == "numpy":
            f, G, D, gxa, tmin, tmax = model_terms(X, self.params, 1.0, thrust_n=self._F_T,
                                                   surfaces_rad=self._u)
            return (np.ascontiguousarray(f), np.ascontiguousarray(G), np.ascontiguousarray(D),
                    np.ascontiguousarray(gxa), np.ascontiguousarray(np.broadcast_to(tmin, (n,))),
                    np.ascontiguousarray(np.broadcast_to(tmax, (n,))))
        out = (np.empty((n, 3)), np.empty((n, 3, 3)), np.empty(n), np.empty(n), np.empty(n), np.empty(n))
        model_terms_kernel(X, self._F_T, self._u, self._pk, *out)
        return out

    # ------------------------------------------------------------------ reset/update
    def reset(self, X_meas: np.ndarray, trim_controls: np.ndarray) -> None:
        """Initialise at a (trimmed) state: filters at the current attitude and speed,
        surfaces and thrust at the trim values, chi_V = 0, ESO at the measured state.

        The speed observer's d_hat starts at the value that makes the nominal V_dot
        zero at trim (the plant is trimmed, the model is not): a choice that removes
        the start-up transient of the drag-mismatch estimate.
        """
        from aircraft.engine import thrust_n

        X = check_fleet_state(X_meas, "InnerLoop.reset X_meas")
        if X.shape[0] != self.n:
            raise ValueError(f"InnerLoop.reset X_meas has {X.shape[0]} aircraft; expected {self.n}")
        U = np.asarray(trim_controls, dtype=float)
        if U.shape != (self.n, 4) or not np.all(np.isfinite(U)):
            raise ValueError(f"InnerLoop.reset trim_controls has shape {U.shape} or non-finite "
                             f"values; expected finite (N, 4) = ({self.n}, 4)")
        self._alloc()
        self.eso.reset(X[:, ATTITUDE], X[:, RATES])
        self._attf[:, A_BANK, R_VAL] = X[:, S.phi]
        self._attf[:, A_PITCH, R_VAL] = X[:, S.theta]
        self._x2d_f[:] = X[:, RATES]
        self._u[:] = self.params.limits.clip(U[:, 1:])
        self._vref[:, R_VAL] = X[:, S.V]
        self._F_T[:] = thrust_n(U[:, 0], X[:, S.V], X[:, S.h], self.params)
        self._throttle[:] = U[:, 0]
        f, G, D, gxa, tmin, tmax = self.model_terms(X)
        ca = np.cos(X[:, S.alpha]) * np.cos(X[:, S.beta])
        self._vobs[:, O_V] = X[:, S.V]
        self._vobs[:, O_D] = -((self._F_T * ca - D) / self.params.mass_kg + gxa)
        self._reset_done = True

    def _check_update(self, t_s, X_meas, cmd):
        if not self._reset_done:
            raise ValueError("InnerLoop.update called before reset()")
        if not np.isfinite(t_s):
            raise ValueError(f"InnerLoop.update t_s = {t_s!r}; expected a finite time")
        X = check_fleet_state(X_meas, "InnerLoop.update X_meas")
        if X.shape[0] != self.n:
            raise ValueError(f"InnerLoop.update X_meas has {X.shape[0]} aircraft; expected {self.n}")
        cmd = np.asarray(cmd, dtype=float)
        if cmd.shape != (self.n, 4):
            raise ValueError(f"InnerLoop.update cmd has shape {cmd.shape}; expected ({self.n}, 4) "
                             f"[V_cmd, phi_cmd, theta_cmd, psi_cmd]")
        names = COMMANDS.names
        bad = np.column_stack([~np.isfinite(cmd[:, :CMD_PSI]), np.isinf(cmd[:, CMD_PSI])])
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(f"InnerLoop.update cmd: aircraft {i + 1} has {names[j]} = {float(cmd[i, j])!r}; "
                             f"expected a finite value (psi_cmd may be NaN = no heading hold)")
        if np.any(cmd[:, CMD_V] <= 0):
            raise ValueError(f"InnerLoop.update V_cmd = {cmd[:, CMD_V].min()!r}; expected > 0 m/s")
        return np.ascontiguousarray(X), np.ascontiguousarray(cmd)

    def state_arrays(self) -> tuple:
        """The controller's state and output arrays, in the argument order of
        :func:`control_step_kernel` after ``cmd`` (the model terms first): the arrays
        themselves, for kernels that advance this loop in place (see
        :meth:`aircraft.analytic_fdm.AnalyticFleet.fly_interval`)."""
        a = self._arrays
        if a is None or a[6] is not self.eso.z:  # built once per reset (the ESO's z is in place)
            f, G, D, gxa, tmin, tmax = self._terms
            a = self._arrays = (f, G, D, gxa, tmin, tmax, self.eso.z, self._attf, self._x2d_f, self._u,
                                self._vref, self._F_T, self._chi, self._vobs, self._x1d, self._x2d,
                                self._F_T0, self._flags, self._throttle)
        return a

    @property
    def packed_gains(self) -> np.ndarray:
        """The kernel parameter vector (:data:`PARAMS` layout), read-only."""
        return self._p

    @property
    def packed_model(self) -> np.ndarray:
        """The nominal model packed for the kernels (k = 1), read-only."""
        return self._pk

    @property
    def eso_substeps(self) -> int:
        """ESO Euler sub-steps per control step."""
        return self._n_sub

    @property
    def started(self) -> bool:
        """True once a step has run (the observers then advance over each interval)."""
        return self._started

    def mark_started(self) -> None:
        """Record that a step was run on this loop's arrays outside :meth:`update`."""
        self._started = True

    def update(self, t_s: float, X_meas: np.ndarray, cmd: np.ndarray, check: bool = True,
               terms=None) -> np.ndarray:
        """One control step.

        Parameters
        ----------
        t_s : float
            Time (s); only checked (the laws are time-invariant).
        X_meas : ndarray (N, 12)
            Measured state (rate-sensor disturbance on p, q, r; attitude exact).
        cmd : ndarray (N, 4)
            [V_cmd (m/s), phi_cmd, theta_cmd, psi_cmd (rad)]; psi_cmd NaN = bank only.
        check : bool
            Check the call (after :meth:`reset`, finite time, shapes and finite commands);
            False skips the checks for a caller that has made them.
        terms : tuple, optional
            Precomputed :meth:`model_terms` (f, G, D, g_xa, T_min, T_max): then
            :func:`control_law` (or its kernel) and the throttle map run on them. Without
            them the whole step is :func:`control_step` (one numba call,
            :func:`control_step_kernel`, with ``method="numba"``).

        Returns
        -------
        ndarray (N, 4): [throttle, elevator, aileron, rudder] (throttle in [0, 1], rad).
        """
        if check:
            X, cmd = self._check_update(t_s, X_meas, cmd)
        else:
            X = X_meas
        out = np.empty((self.n, 4))
        numba_path = self.method == "numba"
        if terms is None:
            step = control_step_kernel if numba_path else control_step
            step(self._p, self._pk if numba_path else self.params, self._n_sub, self._started, self.use_eso,
                 self.gains.speed_observer, X, cmd, *self.state_arrays(), out)
            self._started = True
            return out
        f, G, D, gxa, tmin, tmax = (np.ascontiguousarray(a, dtype=float) for a in terms)
        law = control_law_kernel if numba_path else control_law
        law(self._p, self._n_sub, self._started, self.use_eso, self.gains.speed_observer,
            X, cmd, f, G, D, gxa, tmin, tmax, self.eso.z, self._attf, self._x2d_f,
            self._u, self._vref, self._F_T, self._chi, self._vobs,
            self._x1d, self._x2d, self._F_T0, self._flags)
        if numba_path:
            throttle_for_thrust_kernel(self._F_T, np.ascontiguousarray(X[:, S.V]),
                                       np.ascontiguousarray(X[:, S.h]), self._pk, self._throttle)
        else:
            self._throttle[:] = throttle_for_thrust(self._F_T, X[:, S.V], X[:, S.h], self.params)
        self._started = True
        out[:, C.throttle] = self._throttle
        out[:, SURFACES] = self._u
        return out

    # ------------------------------------------------------------------ read-only views
    @property
    def throttle(self) -> np.ndarray:
        """Throttle sent on the last step (the trim throttle after :meth:`reset`), (N,) in [0, 1]."""
        return self._throttle.copy()

    @property
    def w1_hat(self) -> np.ndarray:
        """ESO estimate of w1, (N, 3) rad/s."""
        return self.eso.w1_hat

    @property
    def w2_hat(self) -> np.ndarray:
        """ESO estimate of w2, (N, 3) rad/s^2."""
        return self.eso.w2_hat

    @property
    def z1(self) -> np.ndarray:
        return self.eso.z1

    @property
    def z2(self) -> np.ndarray:
        return self.eso.z2

    @property
    def chi_V(self) -> np.ndarray:
        """Compensating signal chi_V of the speed law, (N,) m/s."""
        return self._chi.copy()

    @property
    def x1d(self) -> np.ndarray:
        """Filtered attitude reference [phi_d, theta_d, psi_d], (N, 3) rad."""
        return self._x1d.copy()

    @property
    def x2d(self) -> np.ndarray:
        """Virtual rate command, (N, 3) rad/s."""
        return self._x2d.copy()

    @property
    def V_ref(self) -> np.ndarray:
        """Filtered speed reference, (N,) m/s."""
        return self._vref[:, R_VAL].copy()

    @property
    def thrust_demand_n(self) -> np.ndarray:
        """Unconstrained thrust F_T0 and filtered thrust F_T, (N, 2) N."""
        return np.stack([self._F_T0, self._F_T], axis=1)

    @property
    def speed_disturbance_hat(self) -> np.ndarray:
        """Speed observer's estimate of the unmodelled V_dot, (N,) m/s^2."""
        return self._vobs[:, O_D].copy()

    @property
    def surface_saturated(self) -> np.ndarray:
        """Travel limit active on the last command, (N, 3) bool."""
        return self._flags[:, FLAGS.slice("travel")].copy()

    @property
    def surface_rate_limited(self) -> np.ndarray:
        """Rate limit active on the last command, (N, 3) bool."""
        return self._flags[:, FLAGS.slice("rate")].copy()

    @property
    def saturation_flags(self) -> np.ndarray:
        """All limit flags of the last command, (N, N_FLAGS) bool in the :data:`FLAGS` layout
        (travel (3), rate (3), thrust (1))."""
        return self._flags.copy()

    @property
    def thrust_saturated(self) -> np.ndarray:
        """Thrust demand outside [T_min, T_max] on the last step, (N,) bool."""
        return self._flags[:, F_THRUST].copy()


__all__ = ["InnerLoop", "InnerLoopGains", "PARAMS", "FLAGS", "N_PARAMS", "N_FLAGS", "control_law",
           "control_law_kernel", "control_step", "control_step_kernel"]
