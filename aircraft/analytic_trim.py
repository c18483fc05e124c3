"""Trim of the analytic model: straight flight or a steady coordinated turn.

Unknowns α, β, thrust, δe, δa, δr; equations V̇ = α̇ = β̇ = ṗ = q̇ = ṙ = 0 of eq. (1).
θ follows from α, β, φ and the flight-path angle γ (Stevens & Lewis rate-of-climb
constraint); the turn rate is ψ̇ = g tanφ / V and the body rates are its projection.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.optimize import least_squares

from aircraft.dynamics import GRAVITY_MPS2, derivatives
from aircraft.engine import throttle_for_thrust, thrust_limits_n
from aircraft.fdm import TrimError
from aircraft.params import AircraftParams
from aircraft.state import N_STATE, S

__all__ = ["TRIM_TOL", "THRUST_SCALE_N", "TrimPoint", "trim"]

TRIM_TOL = 1e-10  # residual tolerance of the scaled accelerations
THRUST_SCALE_N = 1.0e4  # unknown thrust is solved in units of 10 kN (conditioning)


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition (SI, radians)."""

    V_mps: float
    h_m: float
    gamma_rad: float
    alpha_rad: float
    beta_rad: float
    theta_rad: float
    phi_rad: float
    p_rps: float
    q_rps: float
    r_rps: float
    throttle: float
    thrust_n: float
    elevator_rad: float
    aileron_rad: float
    rudder_rad: float

    def state(self, psi: float = 0.0, x: float = 0.0, y: float = 0.0) -> np.ndarray:
        """(12,) state at heading ``psi`` (rad) and position (x north, y east), m."""
        X = np.zeros(N_STATE)
        X[S.V], X[S.alpha], X[S.beta] = self.V_mps, self.alpha_rad, self.beta_rad
        X[S.p], X[S.q], X[S.r] = self.p_rps, self.q_rps, self.r_rps
        X[S.phi], X[S.theta], X[S.psi] = self.phi_rad, self.theta_rad, psi
        X[S.x], X[S.y], X[S.h] = x, y, self.h_m
        return X

    def controls(self) -> np.ndarray:
        """(4,) [throttle, elevator, aileron, rudder]."""
        return np.array([self.throttle, self.elevator_rad, self.aileron_rad, self.rudder_rad])


def _theta_from_gamma(alpha, beta, phi, gamma):
    a = np.cos(alpha) * np.cos(beta)
    b = np.sin(phi) * np.sin(beta) + np.cos(phi) * np.sin(alpha) * np.cos(beta)
    sg = np.sin(gamma)
    return np.arctan2(a * b + sg * np.sqrt(a * a - sg * sg + b * b), a * a - sg * sg)


def _state(z, V, h, phi, gamma):
    alpha, beta = z[0], z[1]
    theta = _theta_from_gamma(alpha, beta, phi, gamma)
    turn = GRAVITY_MPS2 * np.tan(phi) / V  # ψ̇ of a coordinated turn
    X = np.zeros((1, N_STATE))
    X[0, S.V], X[0, S.alpha], X[0, S.beta] = V, alpha, beta
    X[0, S.phi], X[0, S.theta], X[0, S.h] = phi, theta, h
    X[0, S.p] = -turn * np.sin(theta)
    X[0, S.q] = turn * np.sin(phi) * np.cos(theta)
    X[0, S.r] = turn * np.cos(phi) * np.cos(theta)
    return X


def trim(params: AircraftParams, V_mps: float, h_m: float,
         scale: float | Mapping[str, float] = 1.0, bank_rad: float = 0.0,
         gamma_rad: float = 0.0) -> TrimPoint:
    """Trim the analytic model at speed ``V_mps``, altitude ``h_m``, bank ``bank_rad`` and
    flight-path angle ``gamma_rad``.

    Raises
    ------
    TrimError
        No solution found, or the solution needs a surface or throttle beyond its limits;
        the message names the flight condition.
    ValueError
        Non-finite or non-positive speed.
    """
    V, h, phi, gamma = float(V_mps), float(h_m), float(bank_rad), float(gamma_rad)
    for name, v in (("V_mps", V), ("h_m", h), ("bank_rad", phi), ("gamma_rad", gamma)):
        if not np.isfinite(v):
            raise ValueError(f"trim: {name} = {v!r}; expected a finite number")
    if V <= 0:
        raise ValueError(f"trim: V_mps = {V!r}; expected > 0")
    cond = (f"V = {V:.1f} m/s, h = {h:.0f} m, bank = {np.degrees(phi):.1f} deg, "
            f"gamma = {np.degrees(gamma):.1f} deg, aero scale {scale}")
    if abs(phi) >= np.radians(80.0):
        raise TrimError(f"trim failed at {cond}: bank must be below 80 deg")
    acc_scale = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])

    def residual(z):
        X = _state(z, V, h, phi, gamma)
        Xd = derivatives(0.0, X, np.array([z[2] * THRUST_SCALE_N]), z[None, 3:6], params, scale)
        return Xd[0, S.V:S.r + 1] * acc_scale

    z0 = np.array([0.05, 0.0, 0.7, -0.05, 0.0, 0.0])
    sol = least_squares(residual, z0, method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    res = np.max(np.abs(sol.fun))
    if not sol.success or not np.isfinite(res) or res > 1e-7:
        raise TrimError(f"trim failed at {cond}: residual {res:.3g} ({sol.message})")
    alpha, beta, T = sol.x[0], sol.x[1], sol.x[2] * THRUST_SCALE_N
    surf = sol.x[3:6]
    if abs(alpha) > params.aero.alpha_max_rad:
        raise TrimError(f"trim failed at {cond}: alpha {np.degrees(alpha):.1f} deg beyond the "
                        f"model's limit {np.degrees(params.aero.alpha_max_rad):.1f} deg")
    lo, hi = params.limits.lower_rad, params.limits.upper_rad
    names = ("elevator", "aileron", "rudder")
    for i in range(3):
        if not lo[i] <= surf[i] <= hi[i]:
            raise TrimError(f"trim failed at {cond}: {names[i]} {surf[i]:.3f} rad outside "
                            f"[{lo[i]:.2f}, {hi[i]:.2f}] rad")
    tmin, tmax = (float(t[0]) for t in thrust_limits_n(V, h, params))
    if not tmin <= T <= tmax:
        raise TrimError(f"trim failed at {cond}: thrust {T:.0f} N outside the engine's "
                        f"[{tmin:.0f}, {tmax:.0f}] N")
    X = _state(sol.x, V, h, phi, gamma)[0]
    return TrimPoint(V_mps=V, h_m=h, gamma_rad=gamma, alpha_rad=float(alpha), beta_rad=float(beta),
                     theta_rad=float(X[S.theta]), phi_rad=phi, p_rps=float(X[S.p]),
                     q_rps=float(X[S.q]), r_rps=float(X[S.r]),
                     throttle=float(throttle_for_thrust(T, V, h, params)[0]), thrust_n=float(T),
                     elevator_rad=float(surf[0]), aileron_rad=float(surf[1]), rudder_rad=float(surf[2]))
