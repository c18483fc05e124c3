"""A kinematic fleet for testing guidance laws without an FDM (test and study tool).

Each aircraft is a point-mass unicycle with first-order responses to the inner loop's
command ``[V_cmd, phi_cmd, theta_cmd, psi_cmd]``:

    V_dot     = (clip(V_cmd, V_lo, V_hi) - V) / tau_V
    phi_ref   = clip(phi_cmd + K_psi_phi wrap(psi_cmd - psi), +-bank_limit)   (the inner loop's)
    phi_dot   = clip((phi_ref - phi) / tau_phi, +-roll_rate_limit)
    psi_dot   = g tan(phi) / V                                                 (coordinated turn)
    theta_dot = (theta_cmd - theta) / tau_theta,   gamma = theta - alpha_trim
    x_dot = V cos(gamma) cos(psi), y_dot = V cos(gamma) sin(psi), h_dot = V sin(gamma)

Not a model of the A4: it reproduces the structure that matters to the guidance layer
(bank-to-turn with a bank limit, lags, a discrete guidance rate held between samples).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft import N_STATE, S, bank_reference
from simbase.angles import wrap_pi
from simbase.units import DEG_TO_RAD, G0_MPS2

__all__ = ["KinematicParams", "initial_state", "step"]


@dataclass(frozen=True)
class KinematicParams:
    tau_V_s: float = 3.0
    tau_phi_s: float = 0.5
    tau_theta_s: float = 1.0
    roll_rate_limit_rps: float = 60.0 * DEG_TO_RAD
    bank_limit_rad: float = 30.0 * DEG_TO_RAD
    K_psi_phi: float = 3.0
    V_lo_mps: float = 100.0
    V_hi_mps: float = 200.0
    alpha_trim_rad: float = 0.0  # theta = alpha_trim in level flight
    dt_s: float = 0.02


def initial_state(position_m: np.ndarray, psi_rad: np.ndarray, V_mps: np.ndarray,
                  alpha_trim_rad: float = 0.0) -> np.ndarray:
    """Level, wings-level fleet state (N, 12)."""
    P = np.asarray(position_m, dtype=float)
    n = P.shape[0]
    X = np.zeros((n, N_STATE))
    X[:, S.x:S.h + 1] = P
    X[:, S.psi] = psi_rad
    X[:, S.V] = V_mps
    X[:, S.alpha] = alpha_trim_rad
    X[:, S.theta] = alpha_trim_rad
    return X


def step(X: np.ndarray, cmd: np.ndarray, hold_s: float, p: KinematicParams = KinematicParams()) -> np.ndarray:
    """Advance the fleet by ``hold_s`` with ``cmd`` (N, 4) held (explicit Euler, step p.dt_s)."""
    X = np.array(X, dtype=float, copy=True)
    cmd = np.asarray(cmd, dtype=float)
    nsub = max(1, int(round(hold_s / p.dt_s)))
    dt = hold_s / nsub
    a_phi = math.exp(-dt / p.tau_phi_s)
    for _ in range(nsub):
        V, phi, theta, psi = X[:, S.V], X[:, S.phi], X[:, S.theta], X[:, S.psi]
        phi_ref = bank_reference(cmd[:, 1], cmd[:, 3], psi, p.K_psi_phi, p.bank_limit_rad)
        dphi = np.clip((phi_ref - phi) * (1.0 - a_phi), -p.roll_rate_limit_rps * dt,
                       p.roll_rate_limit_rps * dt)
        gamma = theta - p.alpha_trim_rad
        X[:, S.x] += dt * V * np.cos(gamma) * np.cos(psi)
        X[:, S.y] += dt * V * np.cos(gamma) * np.sin(psi)
        X[:, S.h] += dt * V * np.sin(gamma)
        X[:, S.psi] = wrap_pi(psi + dt * G0_MPS2 * np.tan(phi) / V)
        X[:, S.phi] = phi + dphi
        X[:, S.p] = dphi / dt
        X[:, S.theta] = theta + dt * (cmd[:, 2] - theta) / p.tau_theta_s
        X[:, S.V] = V + dt * (np.clip(cmd[:, 0], p.V_lo_mps, p.V_hi_mps) - V) / p.tau_V_s
    return X
