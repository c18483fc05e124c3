"""Constrained (command-filtered) backstepping speed law (paper Section 2.2; docs/model.md §4).

    V_dot = (F_T cos(alpha) cos(beta) - D)/m + g_xa
    z_V   = V - V_ref,   zbar_V = z_V - chi_V
    F_T0  = [m(-k_V zbar_V + V_ref_dot - g_xa - d_hat) + D] / (cos(alpha) cos(beta))
    F_T   = command filter of F_T0: first-order lag, thrust-rate limit, [T_min, T_max]
    chi_V_dot = -k_V chi_V + (F_T - F_T0) cos(alpha) cos(beta) / m,  chi_V(0) = 0

D and g_xa are the NOMINAL model's (``dynamics.speed_terms`` at k = 1). The plant flies
k = 1.5 drag, so without compensation the loop settles where -k_V z_V = 0.5 D / m, i.e.
a steady speed error z_V = -0.5 D / (m k_V) (about -0.6 m/s at 150 m/s with k_V = 0.5).
Beyond the paper (switchable, see ``InnerLoopGains.speed_observer``): d_hat, a linear
extended-state estimate of the unmodelled V_dot (drag mismatch, engine lag), removes it.
With d_hat = 0 the law is the paper's.

Numpy reference functions; the hot path is the fused kernel in :mod:`aircraft.inner_loop`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["thrust_demand_n", "thrust_command_filter", "chi_update", "speed_observer_step"]


def thrust_demand_n(zbar_V, V_ref_dot, g_xa, drag_n, d_hat, alpha, beta, mass_kg: float, k_V: float):
    """F_T0, the thrust the backstepping law asks for (N), (N,)."""
    ca = np.cos(alpha) * np.cos(beta)
    return (mass_kg * (-k_V * zbar_V + V_ref_dot - g_xa - d_hat) + drag_n) / ca


def thrust_command_filter(F_T_prev, F_T0, T_min, T_max, rate_n_per_s: float, lag_alpha: float, dt_s: float):
    """One step of the thrust command filter: first-order lag, rate limit, magnitude limit.

    Parameters
    ----------
    F_T_prev, F_T0, T_min, T_max : (N,) N
    rate_n_per_s : float
        Thrust-rate limit.
    lag_alpha : float
        exp(-dt / tau) of the filter's lag.
    dt_s : float
        The step (s): the rate limit allows rate_n_per_s dt_s per step.

    Returns
    -------
    F_T (N,), saturated (N,) bool (magnitude limit active on the demand)
    """
    target = np.clip(F_T0, T_min, T_max)
    sat = target != F_T0
    step = (target - F_T_prev) * (1.0 - lag_alpha)
    dmax = rate_n_per_s * dt_s
    F_T = np.clip(F_T_prev + np.clip(step, -dmax, dmax), T_min, T_max)
    return F_T, sat


def chi_update(chi, F_T, F_T0, alpha, beta, mass_kg: float, k_V: float, dt_s: float):
    """chi_V_{k+1} for chi_dot = -k_V chi + (F_T - F_T0) cos(alpha) cos(beta) / m.

    Exact for a constant input over the step (first-order hold of the forcing is not
    needed at the control rate): chi e^{-k dt} + (1 - e^{-k dt}) forcing / k.
    """
    e = np.exp(-k_V * dt_s)
    forcing = (F_T - F_T0) * np.cos(alpha) * np.cos(beta) / mass_kg
    return chi * e + (1.0 - e) * forcing / k_V


def speed_observer_step(V_hat, d_hat, V_meas, V_dot_model, l1: float, l2: float, dt_s: float, n_sub: int):
    """Linear extended-state observer of V_dot's unmodelled part (beyond the paper).

    V_hat_dot = V_dot_model + d_hat + l1 (V - V_hat),  d_hat_dot = l2 (V - V_hat).
    """
    h = dt_s / n_sub
    for _ in range(n_sub):
        e = V_meas - V_hat
        V_hat = V_hat + h * (V_dot_model + d_hat + l1 * e)
        d_hat = d_hat + h * (l2 * e)
    return V_hat, d_hat
