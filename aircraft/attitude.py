"""ESO-backstepping attitude law (paper Section 2.2; docs/model.md §3), fleet-vectorised numpy.

x1 = [phi, theta, psi], x2 = [p, q, r]:  x1_dot = g(x1) x2 + w1,  x2_dot = f + G u + w2.

    delta1 = x1 - x1d
    x2d    = g(x1)^-1 ( -K1 delta1 + x1d_dot - w1_hat )
    delta2 = x2 - x2d
    u      = G^-1 ( -K2 delta2 + x2d_dot - f - g(x1)^T delta1 - w2_hat )

With w_hat = 0 this is the plain backstepping law used for comparison. With exact
w_hat the closed loop is delta1_dot = -K1 delta1 + g delta2, delta2_dot = -K2 delta2
- g^T delta1, so V = |delta1|^2/2 + |delta2|^2/2 has V_dot = -delta1' K1 delta1
- delta2' K2 delta2 < 0 (tested on a synthetic plant).

A fixed wing turns by banking (choice, documented in the report): the inner loop takes
[V, phi, theta, psi] commands and forms the bank reference
phi_ref = clip(phi_cmd + K_psi_phi wrap(psi_cmd - psi), +-bank_limit) (K_psi_phi = 3,
Table 2; psi_cmd = NaN means bank only). The psi row of the backstepping law does not
track psi: delta1_psi = 0 and psi_d_dot is the coordinated-turn rate g tan(phi) / V plus
a sideslip washout k_beta * beta, so the rudder keeps beta ~ 0.

These numpy functions are the reference; the hot path is the fused numba kernel in
:mod:`aircraft.inner_loop` (tested equal).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from aircraft.dynamics import euler_rate_matrix  # the one g(x1), re-exported here (in __all__)
from simbase.angles import wrap_pi
from simbase.units import DEG_TO_RAD, G0_MPS2

__all__ = [
    "euler_rate_matrix", "K_PSI_PHI", "BANK_LIMIT_RAD", "K_BETA_PER_S", "bank_reference",
    "coordinated_yaw_rate", "solve3", "virtual_rate_command", "surface_command", "limit_surfaces",
    "second_order_filter_matrices", "first_order_alpha",
]

K_PSI_PHI = 3.0  # Table 2: phi_ref = K_psi_phi (psi_cmd - psi) (+ phi_cmd), rad/rad
BANK_LIMIT_RAD = 35.0 * DEG_TO_RAD  # choice: bank authority of the heading-hold loop
K_BETA_PER_S = 1.0  # choice: sideslip washout on the yaw-rate reference, psi_d_dot += k_beta beta


def bank_reference(phi_cmd_rad, psi_cmd_rad, psi_rad, k_psi_phi: float = K_PSI_PHI,
                   bank_limit_rad: float = BANK_LIMIT_RAD) -> np.ndarray:
    """Bank reference from a bank and a heading command (heading hold by banking).

    Parameters
    ----------
    phi_cmd_rad, psi_cmd_rad, psi_rad : ndarray (N,)
        psi_cmd = NaN means "no heading hold": phi_ref = phi_cmd.
    k_psi_phi : float
        Heading-hold gain, rad of bank per rad of heading error (Table 2).
    bank_limit_rad : float
        Bank authority of the heading hold (rad).

    Returns
    -------
    ndarray (N,), clipped to +-bank_limit_rad.
    """
    psi_cmd = np.asarray(psi_cmd_rad, dtype=float)
    hold = np.isfinite(psi_cmd)
    err = np.where(hold, wrap_pi(np.where(hold, psi_cmd, 0.0) - psi_rad), 0.0)
    return np.clip(np.asarray(phi_cmd_rad, dtype=float) + k_psi_phi * err, -bank_limit_rad, bank_limit_rad)


def coordinated_yaw_rate(phi_rad, V_mps, beta_rad, k_beta_per_s: float = K_BETA_PER_S) -> np.ndarray:
    """psi_d_dot of a coordinated turn plus sideslip washout, rad/s, (N,).

    The horizontal turn rate of a coordinated turn is chi_dot = g tan(phi) / V at any
    flight-path angle (lift tilted by phi in the plane normal to the velocity balances
    g cos(gamma) and turns the path), so no cos(theta) factor is applied. Positive beta
    is reduced by positive r (beta_dot contains -r cos(alpha)), hence + k_beta beta.
    """
    return G0_MPS2 * np.tan(phi_rad) / V_mps + k_beta_per_s * beta_rad


def solve3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve A x = b for a stack of 3x3 systems by the adjugate (same formula as the kernel).

    Parameters
    ----------
    A : (N, 3, 3)
    b : (N, 3)

    Returns
    -------
    (N, 3)
    """
    a = A
    c00 = a[:, 1, 1] * a[:, 2, 2] - a[:, 1, 2] * a[:, 2, 1]
    c01 = a[:, 1, 2] * a[:, 2, 0] - a[:, 1, 0] * a[:, 2, 2]
    c02 = a[:, 1, 0] * a[:, 2, 1] - a[:, 1, 1] * a[:, 2, 0]
    det = a[:, 0, 0] * c00 + a[:, 0, 1] * c01 + a[:, 0, 2] * c02
    if np.any(np.abs(det) < 1e-300) or not np.all(np.isfinite(det)):
        raise ValueError("control-effectiveness matrix G is singular; cannot invert it")
    c10 = a[:, 0, 2] * a[:, 2, 1] - a[:, 0, 1] * a[:, 2, 2]
    c11 = a[:, 0, 0] * a[:, 2, 2] - a[:, 0, 2] * a[:, 2, 0]
    c12 = a[:, 0, 1] * a[:, 2, 0] - a[:, 0, 0] * a[:, 2, 1]
    c20 = a[:, 0, 1] * a[:, 1, 2] - a[:, 0, 2] * a[:, 1, 1]
    c21 = a[:, 0, 2] * a[:, 1, 0] - a[:, 0, 0] * a[:, 1, 2]
    c22 = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    x0 = (c00 * b[:, 0] + c10 * b[:, 1] + c20 * b[:, 2]) / det
    x1 = (c01 * b[:, 0] + c11 * b[:, 1] + c21 * b[:, 2]) / det
    x2 = (c02 * b[:, 0] + c12 * b[:, 1] + c22 * b[:, 2]) / det
    return np.stack([x0, x1, x2], axis=-1)


def virtual_rate_command(x1, x1d, x1d_dot, w1_hat, g_x1, K1):
    """First backstepping step: delta1 = x1 - x1d, x2d = g^-1(-K1 delta1 + x1d_dot - w1_hat).

    Parameters
    ----------
    x1, x1d, x1d_dot, w1_hat : (N, 3)
    g_x1 : (N, 3, 3)
    K1 : (3,) diagonal gains, 1/s

    Returns
    -------
    delta1 (N, 3) rad, x2d (N, 3) rad/s
    """
    delta1 = x1 - x1d
    delta1[:, 2] = wrap_pi(delta1[:, 2])
    x2d = solve3(g_x1, -K1 * delta1 + x1d_dot - w1_hat)
    return delta1, x2d


def surface_command(x2, x2d, x2d_dot, delta1, w2_hat, g_x1, f, G, K2):
    """Second step: u = G^-1(-K2 delta2 + x2d_dot - f - g^T delta1 - w2_hat).

    Returns
    -------
    u (N, 3) rad, unconstrained [elevator, aileron, rudder].
    """
    delta2 = x2 - x2d
    gT_d1 = np.einsum("nji,nj->ni", g_x1, delta1)
    return solve3(G, -K2 * delta2 + x2d_dot - f - gT_d1 - w2_hat)


def limit_surfaces(u_raw, u_prev, lower_rad, upper_rad, rate_rps: float, dt_s: float):
    """Clip to the travel limits, then rate-limit against the previous command.

    The rate limit equals the actuator's, so the FDM's actuator can follow the command
    within one control step and the surfaces the ESO assumes are the ones flown.

    Returns
    -------
    u (N, 3), travel_sat (N, 3) bool, rate_sat (N, 3) bool
    """
    u_c = np.clip(u_raw, lower_rad, upper_rad)
    travel = u_c != u_raw
    du_max = rate_rps * dt_s
    du = np.clip(u_c - u_prev, -du_max, du_max)
    rate = du != (u_c - u_prev)
    return u_prev + du, travel, rate


def second_order_filter_matrices(omega_rps: float, zeta: float, dt_s: float):
    """Exact zero-order-hold discretisation of r_ddot = w^2 (ref - r) - 2 zeta w r_dot.

    Returns
    -------
    Ad (2, 2), Bd (2,) with [r, r_dot]_{k+1} = Ad [r, r_dot]_k + Bd ref_k.
    """
    w = float(omega_rps)
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    M = np.zeros((3, 3))
    M[:2, :2] = A * dt_s
    M[1, 2] = w * w * dt_s
    E = expm(M)
    return E[:2, :2].copy(), E[:2, 2].copy()


def first_order_alpha(tau_s: float, dt_s: float) -> float:
    """Exact discrete pole of x_dot = (u - x)/tau: x_{k+1} = u + (x_k - u) * alpha."""
    return math.exp(-dt_s / tau_s)
