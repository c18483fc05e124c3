"""numba twins of the analytic A4's aerodynamics (:mod:`aircraft.aero`, :mod:`aircraft.atmosphere`).

Scalar functions for one aircraft, used by the kernels of :mod:`aircraft.dynamics_kernel`:
:func:`isa_rho_a` repeats ``atmosphere.isa``, :func:`aero_one` repeats
``aero.forces_moments`` (at α̇ = 0, with ``aero.transfer_drag_coefficient``'s moment
transfer to the CG), term by term in the same order, on the packed parameters of
:func:`aircraft.packed_params.pack_params`. :func:`alpha_tables_kernel` is the twin of
:func:`aircraft.aero.alpha_tables` (numpy's ``np.interp`` algorithm, bit-identical:
:func:`interp2_packed`).
"""
from __future__ import annotations

import math

import numba

from aircraft.atmosphere import (
    EARTH_RADIUS_M,
    G0_MPS2,
    GAMMA_AIR,
    LAPSE_KPM,
    P0_PA,
    R_AIR_JKGK,
    T0_K,
    TROPOPAUSE_M,
)
from aircraft.packed_params import (
    I_AREA,
    I_CD_BETA,
    I_CD_DE,
    I_CD_K,
    I_CHORD,
    I_CL_DE,
    I_CL_Q,
    I_CLL_BETA,
    I_CLL_BETA_ALPHA,
    I_CLL_DA,
    I_CLL_DA_MACH,
    I_CLL_DR,
    I_CLL_P,
    I_CLL_R,
    I_CM0,
    I_CM_ALPHA,
    I_CM_DE,
    I_CM_DE_MACH,
    I_CM_Q,
    I_CN_BETA,
    I_CN_DA,
    I_CN_DR,
    I_CN_P,
    I_CN_R,
    I_CY_BETA,
    I_CY_DA,
    I_CY_DR,
    I_CY_P,
    I_CY_R,
    I_K_DRAG,
    I_K_LIFT,
    I_K_PITCH,
    I_K_ROLL,
    I_K_SIDE,
    I_K_YAW,
    I_N_ALPHA,
    I_OFF_ALPHA,
    I_OFF_CD0,
    I_OFF_CL,
    I_RA,
    I_SPAN,
)

# Same expression as in atmosphere.isa, so the same double.
_ISA_EXPONENT = -G0_MPS2 / (LAPSE_KPM * R_AIR_JKGK)


@numba.njit(cache=True)
def isa_rho_a(h):
    """(density kg/m³, speed of sound m/s) at geometric altitude h: atmosphere.isa."""
    hg = h * EARTH_RADIUS_M / (EARTH_RADIUS_M + h)
    ht = min(hg, TROPOPAUSE_M)
    T = T0_K + LAPSE_KPM * ht
    p = P0_PA * (T / T0_K) ** _ISA_EXPONENT
    above = hg - ht
    if above != 0.0:  # exp(-0) = 1 exactly: skipping it in the troposphere changes nothing
        p = p * math.exp(-G0_MPS2 * above / (R_AIR_JKGK * T))
    rho = p / (R_AIR_JKGK * T)
    a = math.sqrt(GAMMA_AIR * R_AIR_JKGK * T)
    return rho, a


@numba.njit(cache=True)
def interp2_packed(x, pk, off_x, off_y1, off_y2, n):
    """np.interp of x on the grid pk[off_x:off_x+n] for two tables at once (one search):
    numpy's algorithm and formula, so each value is np.interp's bit for bit."""
    if x < pk[off_x]:
        return pk[off_y1], pk[off_y2]
    if x >= pk[off_x + n - 1]:  # numpy: right value beyond, dy[n-1] exactly on the last point
        return pk[off_y1 + n - 1], pk[off_y2 + n - 1]
    lo = 0
    hi = n - 1  # invariant xp[lo] <= x < xp[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if pk[off_x + mid] <= x:
            lo = mid
        else:
            hi = mid
    x0 = pk[off_x + lo]
    a = pk[off_y1 + lo]
    b = pk[off_y2 + lo]
    if x0 == x:
        return a, b
    dx = pk[off_x + lo + 1] - x0
    return ((pk[off_y1 + lo + 1] - a) / dx * (x - x0) + a,
            (pk[off_y2 + lo + 1] - b) / dx * (x - x0) + b)


@numba.njit(cache=True)
def aero_one(V, alpha, beta, p, q, r, h, de, da, dr, pk):
    """aero.forces_moments for one aircraft (α̇ = 0) plus what eq. (1) needs next.

    p, q, r are the aerodynamic (air-relative) rates. Returns D, Y, L (N, wind axes), the
    three moments about the CG (N·m), qbar (Pa), mach, and the trig of α, β.
    """
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    cb = math.cos(beta)
    sb = math.sin(beta)
    rho, a_snd = isa_rho_a(h)
    qbar = 0.5 * rho * V * V
    mach = V / a_snd
    span = pk[I_SPAN]
    chord = pk[I_CHORD]
    hb = span / (2.0 * V)
    hc = chord / (2.0 * V)
    ph = p * hb
    qh = q * hc
    rh = r * hb
    n_a = int(pk[I_N_ALPHA])
    off_a = int(pk[I_OFF_ALPHA])
    CLa, CD0 = interp2_packed(alpha, pk, off_a, int(pk[I_OFF_CL]), int(pk[I_OFF_CD0]), n_a)
    CL = CLa + pk[I_CL_Q] * qh + pk[I_CL_DE] * de
    CD = CD0 + pk[I_CD_K] * CL * CL + pk[I_CD_BETA] * abs(beta) + pk[I_CD_DE] * abs(de)
    CY = pk[I_CY_BETA] * beta + pk[I_CY_P] * ph + pk[I_CY_R] * rh + pk[I_CY_DA] * da + pk[I_CY_DR] * dr
    Cl = (pk[I_CLL_BETA] * beta + pk[I_CLL_P] * ph + pk[I_CLL_R] * rh
          + (pk[I_CLL_DA] + pk[I_CLL_DA_MACH] * mach) * da + pk[I_CLL_DR] * dr)
    if pk[I_CLL_BETA_ALPHA] != 0.0:  # optional term (aero.coefficients): 0 leaves Cl untouched
        Cl = Cl + pk[I_CLL_BETA_ALPHA] * alpha * beta
    Cm = (pk[I_CM0] + pk[I_CM_ALPHA] * alpha + pk[I_CM_Q] * qh
          + (pk[I_CM_DE] + pk[I_CM_DE_MACH] * mach) * de)
    Cn = pk[I_CN_BETA] * beta + pk[I_CN_P] * ph + pk[I_CN_R] * rh + pk[I_CN_DA] * da + pk[I_CN_DR] * dr
    qS = qbar * pk[I_AREA]
    D = qS * (CD * pk[I_K_DRAG])
    Y = qS * (CY * pk[I_K_SIDE])
    L = qS * (CL * pk[I_K_LIFT])
    M0 = qS * (Cl * pk[I_K_ROLL]) * span
    M1 = qS * (Cm * pk[I_K_PITCH]) * chord
    M2 = qS * (Cn * pk[I_K_YAW]) * span
    # aero.transfer_drag_coefficient: drag at zero surfaces moves the force to the CG.
    CL0 = CLa + pk[I_CL_Q] * qh
    CDt = CD0 + pk[I_CD_K] * CL0 * CL0 + pk[I_CD_BETA] * abs(beta)
    Dt = qS * pk[I_K_DRAG] * CDt
    # Fb = -Dt x_w + Y y_w - L z_w with x_w = (cα cβ, sβ, sα cβ), y_w = (-cα sβ, cβ, -sα sβ),
    # z_w = (-sα, 0, cα)
    F0 = -Dt * (ca * cb) + Y * (-ca * sb) - L * (-sa)
    F1 = -Dt * sb + Y * cb
    F2 = -Dt * (sa * cb) + Y * (-sa * sb) - L * ca
    rx = pk[I_RA]
    ry = pk[I_RA + 1]
    rz = pk[I_RA + 2]
    M0 = M0 + (ry * F2 - rz * F1)
    M1 = M1 + (rz * F0 - rx * F2)
    M2 = M2 + (rx * F1 - ry * F0)
    return D, Y, L, M0, M1, M2, qbar, mach, ca, sa, cb, sb


@numba.njit(cache=True)
def alpha_tables_kernel(alpha_rad, pk, CL_out, CD0_out):
    """CL(α), CD0(α) (N,) each into the outputs: twin of :func:`aircraft.aero.alpha_tables`."""
    n_a = int(pk[I_N_ALPHA])
    off_a = int(pk[I_OFF_ALPHA])
    for i in range(alpha_rad.shape[0]):
        CL_out[i], CD0_out[i] = interp2_packed(alpha_rad[i], pk, off_a, int(pk[I_OFF_CL]),
                                               int(pk[I_OFF_CD0]), n_a)


__all__ = ["isa_rho_a", "interp2_packed", "aero_one", "alpha_tables_kernel"]
