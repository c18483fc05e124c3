"""Trim and linear models of one aircraft for notebooks and scripts (python-control).

:func:`linear_models` trims the aircraft on either backend, linearises it through the common
FDM interface (:mod:`aircraft.linearize`, central differences of ``derivative_at``) and
returns the longitudinal and lateral-directional ``control.StateSpace`` models with named
states and inputs, ready for ``control.damp``, ``control.step_response`` or a loop closure.

Example
-------
>>> from aircraft import linear_models
>>> lm = linear_models("analytic", speed_mps=150.0, altitude_m=3000.0, scale=1.5)
>>> import control
>>> wn, zeta, poles = control.damp(lm.longitudinal, doprint=False)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft.fdm import make_fdm
from aircraft.linearize import jacobians, modes_of, split_models
from aircraft.state import C, S

__all__ = ["LinearModels", "linear_models"]


@dataclass(frozen=True)
class LinearModels:
    """A trimmed aircraft and its linear models (SI, radians; ``aircraft.state`` names).

    Attributes
    ----------
    x0 : (12,) trim state; u0 : (4,) trim controls [throttle, elevator, aileron, rudder]
    A : (12, 12), B : (12, 4), the full linearisation about (x0, u0)
    longitudinal : control.StateSpace, states [V, alpha, q, theta, h], inputs [throttle, elevator]
    lateral : control.StateSpace, states [beta, p, r, phi, psi], inputs [aileron, rudder]
    modes : {name: Mode}, short period, phugoid, roll, Dutch roll, spiral
    """

    x0: np.ndarray
    u0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    longitudinal: object
    lateral: object
    modes: dict

    @property
    def trim(self) -> dict:
        """The trim as named numbers.

        Speed (m/s), altitude (m), alpha, theta (rad), throttle, surfaces (rad).
        """
        x, u = self.x0, self.u0
        return {"speed_mps": float(x[S.V]), "altitude_m": float(x[S.h]), "alpha_rad": float(x[S.alpha]),
                "theta_rad": float(x[S.theta]), "throttle": float(u[C.throttle]),
                "elevator_rad": float(u[C.elevator]), "aileron_rad": float(u[C.aileron]),
                "rudder_rad": float(u[C.rudder])}


def linear_models(fdm: str, speed_mps: float, altitude_m: float, scale: float = 1.5, bank_rad: float = 0.0,
                  dt_s: float = 1.0 / 120.0) -> LinearModels:
    """Trim one aircraft and return its linear models.

    Parameters
    ----------
    fdm : {"analytic", "jsbsim"}
        The backend (the same code linearises both).
    speed_mps, altitude_m : float
        True airspeed (m/s) and altitude above sea level (m) of the trim.
    scale : float
        Aerodynamic scale k (C_act = k C_nom), > 0; the paper's plant is 1.5.
    bank_rad : float
        Bank angle (rad); nonzero trims a steady coordinated turn.
    dt_s : float
        The backend's integration step (s); it does not affect the linearisation.

    Returns
    -------
    LinearModels

    Raises
    ------
    ValueError
        For a speed, altitude, scale or bank that is not finite and positive (bank: |bank| < 80 deg).
    aircraft.fdm.TrimError
        If no trim exists at that condition.
    """
    for name, v in (("speed_mps", speed_mps), ("altitude_m", altitude_m), ("scale", scale)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"linear_models {name} = {v!r}; expected a finite value > 0")
    if not (math.isfinite(bank_rad) and abs(bank_rad) < math.radians(80.0)):
        raise ValueError(f"linear_models bank_rad = {bank_rad!r}; expected |bank| < 80 deg")
    fleet = make_fdm(fdm, 1, dt_s, float(scale))
    U0 = fleet.reset(np.array([float(speed_mps)]), float(altitude_m), 0.0, 0.0, 0.0,
                     phi_rad=float(bank_rad) if bank_rad else None)
    X0 = fleet.state()
    lin = jacobians(fleet, X0, U0)
    ss = split_models(lin.A[0], lin.B[0])
    return LinearModels(x0=X0[0], u0=U0[0], A=lin.A[0], B=lin.B[0], longitudinal=ss["longitudinal"],
                        lateral=ss["lateral"], modes=modes_of(lin.A[0]))
