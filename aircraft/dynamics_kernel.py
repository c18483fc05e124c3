"""numba twins of :mod:`aircraft.dynamics`: eq. (1) per aircraft in scalar math.

The numpy functions of :mod:`aircraft.dynamics` (with :mod:`aircraft.aero`,
:mod:`aircraft.engine`, :mod:`aircraft.atmosphere`) are the tested reference; each
``name_kernel`` here repeats the arithmetic of ``dynamics.name`` term by term, in the same
order, so the two agree to rounding (tested to 1e-12 relative in
``tests/test_dynamics_kernel.py``). No ``fastmath``: results are reproducible bit for bit.

All arrays float64, C-contiguous; outputs preallocated, written in place; the parameters
are the packed vector of :func:`aircraft.packed_params.pack_params` (its k is the model's
aero scale); state columns through the ``COL_*`` constants of :mod:`aircraft.state`.

* :func:`derivatives_kernel` -- Ẋ (N, 12) of eq. (1) in wind (``dynamics.derivatives``).
* :func:`rate_model_kernel`, :func:`speed_terms_kernel`, :func:`model_terms_kernel` --
  ``dynamics.rate_model``, ``dynamics.speed_terms`` and ``dynamics.model_terms`` (the
  controller's nominal terms).
* :func:`derivative_one` -- one aircraft's Ẋ, the building block of the RK4 kernels of
  :mod:`aircraft.analytic_fdm_kernel`.
"""
from __future__ import annotations

import math

import numba

from aircraft.aero_kernel import aero_one
from aircraft.dynamics import GRAVITY_MPS2
from aircraft.engine_kernel import thrust_limits_n_kernel
from aircraft.packed_params import (
    I_AREA,
    I_C,
    I_CHORD,
    I_CL_DE,
    I_CLL_DA,
    I_CLL_DA_MACH,
    I_CLL_DR,
    I_CM_ADOT,
    I_CM_DE,
    I_CM_DE_MACH,
    I_CN_DA,
    I_CN_DR,
    I_CY_DA,
    I_CY_DR,
    I_K_LIFT,
    I_K_PITCH,
    I_K_ROLL,
    I_K_SIDE,
    I_K_YAW,
    I_MASS,
    I_RA,
    I_RT,
    I_SPAN,
)
from aircraft.state import (
    COL_ALPHA,
    COL_BETA,
    COL_H,
    COL_P,
    COL_PHI,
    COL_PSI,
    COL_Q,
    COL_R,
    COL_THETA,
    COL_V,
    COL_X,
    COL_Y,
)


@numba.njit(cache=True)
def _gravity_wind(sf, cf, st, ct, ca, sa, cb, sb):
    """dynamics.gravity_wind_axes from the trig of φ, θ, α, β: (g_xa, g_ya, g_za), m/s²."""
    g0 = GRAVITY_MPS2 * (-st)
    g1 = GRAVITY_MPS2 * (sf * ct)
    g2 = GRAVITY_MPS2 * (cf * ct)
    g_xa = g0 * (ca * cb) + g1 * sb + g2 * (sa * cb)
    g_ya = g0 * (-ca * sb) + g1 * cb + g2 * (-sa * sb)
    g_za = g0 * (-sa) + g2 * ca
    return g_xa, g_ya, g_za


@numba.njit(cache=True)
def _alpha_dot(V, p, q, r, T, lift, g_za, m, ca, sa, cb, tb):
    """dynamics._alpha_dot for one aircraft."""
    return ((-T * sa - lift) / (m * V * cb) + g_za / (V * cb) + q
            - (p * ca + r * sa) * tb)


@numba.njit(cache=True)
def _inertial_terms(pk, p, q, r):
    """dynamics._inertial_terms: the c1, c2, c5, c6, c8 part of [ṗ, q̇, ṙ] (eq. 1)."""
    c1 = pk[I_C]
    c2 = pk[I_C + 1]
    c5 = pk[I_C + 4]
    c6 = pk[I_C + 5]
    c8 = pk[I_C + 7]
    return (c1 * r + c2 * p) * q, c5 * p * r - c6 * (p * p - r * r), (c8 * p - c2 * r) * q


@numba.njit(cache=True)
def _moment_to_rates(pk, L, M, N):
    """dynamics._moment_to_rates applied to [L̄, M, N]: the c3, c4, c7, c9 block of eq. (1)."""
    c3 = pk[I_C + 2]
    c4 = pk[I_C + 3]
    c7 = pk[I_C + 6]
    c9 = pk[I_C + 8]
    return L * c3 + N * c4, M * c7, L * c4 + N * c9


@numba.njit(cache=True)
def derivative_one(x, T, de, da, dr, w1, md, wn, we, wu, wa, wr, pk, out):
    """dynamics.derivatives for one aircraft: x (12,), w1/md (3,) -> out (12,).

    T thrust (N); de, da, dr surfaces (rad); w1 (3,) rad/s on [φ̇, θ̇, ψ̇]; md (3,) N·m body
    moment; wind (north, east, up) wn, we, wu m/s; wa (3,) its rate m/s²; wr (3,)
    rotational gusts [p_g, q_g, r_g] rad/s.
    """
    V = x[COL_V]
    alpha = x[COL_ALPHA]
    beta = x[COL_BETA]
    p = x[COL_P]
    q = x[COL_Q]
    r = x[COL_R]
    phi = x[COL_PHI]
    theta = x[COL_THETA]
    psi = x[COL_PSI]
    D, Y, L, M0, M1, M2, qbar, mach, ca, sa, cb, sb = aero_one(V, alpha, beta, p - wr[0], q - wr[1],
                                                             r - wr[2], x[COL_H], de, da, dr, pk)
    m = pk[I_MASS]
    sf = math.sin(phi)
    cf = math.cos(phi)
    st = math.sin(theta)
    ct = math.cos(theta)
    ss = math.sin(psi)
    cs = math.cos(psi)
    g_xa, g_ya, g_za = _gravity_wind(sf, cf, st, ct, ca, sa, cb, sb)
    # dynamics.wind_accel_wind_axes: Ẇ (north, east, up) -> body (R_bn Ẇ_NED) -> wind axes.
    # (Skipped for Ẇ = 0, where every term is an exact zero.)
    aN = wa[0]
    aE = wa[1]
    aD = -wa[2]
    if aN != 0.0 or aE != 0.0 or aD != 0.0:
        ab0 = ct * cs * aN + ct * ss * aE + (-st) * aD
        ab1 = (sf * st * cs - cf * ss) * aN + (sf * st * ss + cf * cs) * aE + sf * ct * aD
        ab2 = (cf * st * cs + sf * ss) * aN + (cf * st * ss - sf * cs) * aE + cf * ct * aD
        g_xa = g_xa - (ab0 * (ca * cb) + ab1 * sb + ab2 * (sa * cb))
        g_ya = g_ya - (ab0 * (-ca * sb) + ab1 * cb + ab2 * (-sa * sb))
        g_za = g_za - (ab0 * (-sa) + ab1 * 0.0 + ab2 * ca)
    adot = _alpha_dot(V, p, q, r, T, L, g_za, m, ca, sa, cb, math.tan(beta))
    # Thrust-line moment r_T x (T, 0, 0) and the Cmα̇ term with the model's own α̇.
    chord = pk[I_CHORD]
    M1 = M1 + pk[I_RT + 2] * T
    M2 = M2 + (-pk[I_RT + 1]) * T
    M1 += qbar * pk[I_AREA] * chord * pk[I_K_PITCH] * pk[I_CM_ADOT] * adot * chord / (2.0 * V)
    M0 = M0 + md[0]
    M1 = M1 + md[1]
    M2 = M2 + md[2]
    out[COL_V] = (T * ca * cb - D) / m + g_xa
    out[COL_ALPHA] = adot
    out[COL_BETA] = (-T * ca * sb + Y) / (m * V) + g_ya / V + p * sa - r * ca
    i0, i1, i2 = _inertial_terms(pk, p, q, r)
    m0, m1, m2 = _moment_to_rates(pk, M0, M1, M2)
    out[COL_P] = i0 + m0
    out[COL_Q] = i1 + m1
    out[COL_R] = i2 + m2
    tt = math.tan(theta)
    out[COL_PHI] = p + sf * tt * q + cf * tt * r + w1[0]
    out[COL_THETA] = cf * q + (-sf) * r + w1[1]
    out[COL_PSI] = sf / ct * q + cf / ct * r + w1[2]
    u = V * (ca * cb)
    v = V * sb
    w = V * (sa * cb)
    out[COL_X] = ct * cs * u + (sf * st * cs - cf * ss) * v + (cf * st * cs + sf * ss) * w + wn
    out[COL_Y] = ct * ss * u + (sf * st * ss + cf * cs) * v + (cf * st * ss - sf * cs) * w + we
    out[COL_H] = -((-st) * u + sf * ct * v + cf * ct * w) + wu


@numba.njit(cache=True)
def derivatives_kernel(X, thrust_n, surfaces_rad, w1_rps, moment_dist_nm, wind_mps, wind_accel_mps2,
                       gust_rates_rps, pk, out):
    """Ẋ (N, 12) of eq. (1) in wind into ``out``: twin of :func:`aircraft.dynamics.derivatives`.

    X (N, 12); thrust_n (N,) N; surfaces_rad (N, 3) [δe, δa, δr]; w1_rps, moment_dist_nm,
    wind_mps, wind_accel_mps2, gust_rates_rps (N, 3) (zeros = the reference's None).
    """
    for i in range(X.shape[0]):
        derivative_one(X[i], thrust_n[i], surfaces_rad[i, 0], surfaces_rad[i, 1], surfaces_rad[i, 2],
                       w1_rps[i], moment_dist_nm[i], wind_mps[i, 0], wind_mps[i, 1], wind_mps[i, 2],
                       wind_accel_mps2[i], gust_rates_rps[i], pk, out[i])


@numba.njit(cache=True)
def _rate_model_one(x, T, pk, f, G):
    """dynamics.rate_model for one aircraft: f (3,), G (3, 3) with [ṗ, q̇, ṙ] = f + G δ."""
    V = x[COL_V]
    alpha = x[COL_ALPHA]
    beta = x[COL_BETA]
    p = x[COL_P]
    q = x[COL_Q]
    r = x[COL_R]
    m = pk[I_MASS]
    D, Y, L, M0, M1, M2, qbar, mach, ca, sa, cb, sb = aero_one(V, alpha, beta, p, q, r, x[COL_H],
                                                             0.0, 0.0, 0.0, pk)
    phi = x[COL_PHI]
    theta = x[COL_THETA]
    g_xa, g_ya, g_za = _gravity_wind(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                                     ca, sa, cb, sb)
    adot0 = _alpha_dot(V, p, q, r, T, L, g_za, m, ca, sa, cb, math.tan(beta))
    chord = pk[I_CHORD]
    span = pk[I_SPAN]
    qS = qbar * pk[I_AREA]
    hc = chord / (2.0 * V)
    kY = pk[I_K_SIDE]
    kL = pk[I_K_LIFT]
    kl = pk[I_K_ROLL]
    km = pk[I_K_PITCH]
    kn = pk[I_K_YAW]
    adot_de = -qS * kL * pk[I_CL_DE] / (m * V * cb)  # ∂α̇/∂δe through the lift
    cm_adot = qS * chord * km * pk[I_CM_ADOT] * hc  # pitch moment per unit α̇
    M1 = M1 + pk[I_RT + 2] * T
    M2 = M2 + (-pk[I_RT + 1]) * T
    M1 += cm_adot * adot0
    # Moment per unit surface about the reference point (B[moment, surface]) ...
    B00 = 0.0
    B01 = qS * span * kl * (pk[I_CLL_DA] + pk[I_CLL_DA_MACH] * mach)
    B02 = qS * span * kl * pk[I_CLL_DR]
    B10 = qS * chord * km * (pk[I_CM_DE] + pk[I_CM_DE_MACH] * mach) + cm_adot * adot_de
    B11 = 0.0
    B12 = 0.0
    B20 = 0.0
    B21 = qS * span * kn * pk[I_CN_DA]
    B22 = qS * span * kn * pk[I_CN_DR]
    # ... plus the transfer of the surface-dependent lift / side force: r x dF.
    rx = pk[I_RA]
    ry = pk[I_RA + 1]
    rz = pk[I_RA + 2]
    sL = qS * kL * pk[I_CL_DE]
    f0 = -sL * (-sa)  # dF(δe) = -(qS kL CL_de) z_w
    f1 = -sL * 0.0
    f2 = -sL * ca
    B00 += ry * f2 - rz * f1
    B10 += rz * f0 - rx * f2
    B20 += rx * f1 - ry * f0
    for s in range(2):
        a = qS * kY * (pk[I_CY_DA] if s == 0 else pk[I_CY_DR])  # dF = a y_w
        f0 = a * (-ca * sb)
        f1 = a * cb
        f2 = a * (-sa * sb)
        if s == 0:
            B01 += ry * f2 - rz * f1
            B11 += rz * f0 - rx * f2
            B21 += rx * f1 - ry * f0
        else:
            B02 += ry * f2 - rz * f1
            B12 += rz * f0 - rx * f2
            B22 += rx * f1 - ry * f0
    i0, i1, i2 = _inertial_terms(pk, p, q, r)
    m0, m1, m2 = _moment_to_rates(pk, M0, M1, M2)
    f[0] = i0 + m0
    f[1] = i1 + m1
    f[2] = i2 + m2
    # G = J B, column by column (J = the c3, c4, c7, c9 block)
    G[0, 0], G[1, 0], G[2, 0] = _moment_to_rates(pk, B00, B10, B20)
    G[0, 1], G[1, 1], G[2, 1] = _moment_to_rates(pk, B01, B11, B21)
    G[0, 2], G[1, 2], G[2, 2] = _moment_to_rates(pk, B02, B12, B22)


@numba.njit(cache=True)
def rate_model_kernel(X, thrust_n, pk, f_out, G_out):
    """(f (N, 3), G (N, 3, 3)) into the outputs: twin of :func:`aircraft.dynamics.rate_model`.

    X (N, 12); thrust_n (N,) N (zeros = the reference's ``thrust_n=None``); pk packed with
    the controller's model scale (k = 1 for the nominal model).
    """
    for i in range(X.shape[0]):
        _rate_model_one(X[i], thrust_n[i], pk, f_out[i], G_out[i])


@numba.njit(cache=True)
def speed_terms_kernel(X, surfaces_rad, pk, drag_out, g_xa_out):
    """(drag_n (N,), g_xa_mps2 (N,)) into the outputs: twin of :func:`aircraft.dynamics.speed_terms`.

    surfaces_rad (N, 3) (zeros = the reference's ``surfaces_rad=None``).
    """
    for i in range(X.shape[0]):
        x = X[i]
        res = aero_one(x[COL_V], x[COL_ALPHA], x[COL_BETA], x[COL_P], x[COL_Q], x[COL_R], x[COL_H],
                       surfaces_rad[i, 0], surfaces_rad[i, 1], surfaces_rad[i, 2], pk)
        drag_out[i] = res[0]
        phi = x[COL_PHI]
        theta = x[COL_THETA]
        g_xa, _, _ = _gravity_wind(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                                   res[8], res[9], res[10], res[11])
        g_xa_out[i] = g_xa


@numba.njit(cache=True)
def model_terms_kernel(X, thrust_n, surfaces_rad, pk, f_out, G_out, drag_out, g_xa_out,
                       thrust_min_out, thrust_max_out):
    """Twin of :func:`aircraft.dynamics.model_terms`: rate_model (f, G) at ``thrust_n``,
    speed_terms (drag, g_xa) at ``surfaces_rad`` and the engine's (T_min, T_max) at each
    aircraft's V, h, in one call."""
    rate_model_kernel(X, thrust_n, pk, f_out, G_out)
    speed_terms_kernel(X, surfaces_rad, pk, drag_out, g_xa_out)
    thrust_limits_n_kernel(X[:, COL_V], X[:, COL_H], pk, thrust_min_out, thrust_max_out)


__all__ = ["derivatives_kernel", "rate_model_kernel", "speed_terms_kernel", "model_terms_kernel",
           "derivative_one"]
