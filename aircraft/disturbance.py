"""The Section-4 disturbances: attitude-equation w1, rate-sensor noise, aero mismatch.

Paper, Section 4 (Table/list under Figure 1):

1. aerodynamic mismatch C_act = 1.5 C_nom (the plant flies k = 1.5, the controller's
   model is nominal, k = 1);
2. attitude-equation disturbance w1 = 2 sin(1.5 t) pi/180 rad/s on each of phi_dot,
   theta_dot, psi_dot (eq. 1's w11, w12, w13);
3. rate-sensor disturbance 2 sin(pi t + 4 pi/5) pi/180 rad/s added to the MEASURED
   p, q, r (the attitude angles are measured exactly).

Each can be switched off and scaled with :class:`DisturbanceConfig`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from aircraft.aero import AERO_AXES
from aircraft.state import RATES, S
from simbase.layout import Layout
from simbase.schema import FieldError, Section, param
from simbase.units import DEG_TO_RAD

W1_AMPLITUDE_RPS = 2.0 * DEG_TO_RAD  # Section 4: 2 pi/180
W1_OMEGA_RPS = 1.5  # Section 4: sin(1.5 t)
SENSOR_AMPLITUDE_RPS = 2.0 * DEG_TO_RAD  # Section 4: 2 pi/180
SENSOR_OMEGA_RPS = math.pi  # Section 4: sin(pi t + 4 pi / 5)
SENSOR_PHASE_RAD = 0.8 * math.pi
PAPER_AERO_SCALE = 1.5  # Section 4: C_act = 1.5 C_nom
# Choice: on a backend that cannot add w1 to the Euler-angle rates (JSBSim integrates its
# own quaternion), w1 is injected as the body moment M = J g(x1)^-1 w1 * K_W1_PER_S, i.e.
# an angular-acceleration disturbance whose size in rad/s^2 equals w1's in rad/s.
K_W1_PER_S = 1.0


def _parse_aero_k(value):
    """C_act = k C_nom: one k for every coefficient, or a table by axis (missing axes: 1)."""
    def one(x, key):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise FieldError(key, x, "a finite number")
        if not AERO_K_MIN < x <= AERO_K_MAX:
            raise FieldError(key, x, f"a value in ({AERO_K_MIN:g}, {AERO_K_MAX:g}]")
        return float(x)

    if isinstance(value, dict):
        unknown = sorted(set(value) - set(AERO_AXES))
        if unknown:
            raise FieldError(f".{unknown[0]}", value[unknown[0]], f"an axis in {', '.join(AERO_AXES)}")
        return {axis: one(value.get(axis, 1.0), f".{axis}") for axis in AERO_AXES}
    return one(value, "")


AERO_K_MIN, AERO_K_MAX = 0.0, 5.0  # range of the aero scale k accepted from a scenario


@dataclass(frozen=True)
class DisturbanceConfig(Section):
    """Which Section-4 disturbances are on, and how strongly."""

    w1_on: bool = param(True, "attitude-equation disturbance w1 = 2 sin(1.5 t) pi/180 on each Euler-angle "
                        "rate (Section 4)", source="paper")
    sensor_on: bool = param(True, "rate-sensor disturbance 2 sin(pi t + 4 pi/5) pi/180 on each measured body "
                            "rate (Section 4)", source="paper")
    aero_on: bool = param(True, "aerodynamic mismatch C_act = aero_k C_nom (Section 4)", source="paper")
    w1_scale: float = param(1.0, "multiplier on the paper's w1 amplitude", unit="1", lo=0.0)
    sensor_scale: float = param(1.0, "multiplier on the paper's rate-sensor amplitude", unit="1", lo=0.0)
    aero_k: Any = param(PAPER_AERO_SCALE, "k of C_act = k C_nom: one number, or a table by axis "
                        "{drag, side, lift, roll, pitch, yaw} (missing axes 1)", kind="custom",
                        parse=_parse_aero_k, type_text="number or table", default_text="1.5",
                        source="paper")
    w1_moment_gain_per_s: float = param(K_W1_PER_S, "on JSBSim (no kinematic input), w1 enters as the body "
                                        "moment J g(x1)^-1 w1 times this gain", unit="1/s", lo=0.0,
                                        lo_open=True)

    @classmethod
    def off(cls) -> "DisturbanceConfig":
        """All disturbances off (nominal plant, exact sensors)."""
        return cls(w1_on=False, sensor_on=False, aero_on=False)

    @property
    def aero_scale(self) -> float | dict:
        """The plant's aero scale k, one number or a dict by axis (1 when the mismatch is off)."""
        if not self.aero_on:
            return 1.0
        return dict(self.aero_k) if isinstance(self.aero_k, dict) else float(self.aero_k)

    def w1_rps(self, t_s) -> np.ndarray:
        """Attitude-equation disturbance on [phi_dot, theta_dot, psi_dot], rad/s.

        Parameters
        ----------
        t_s : float or array (T,)

        Returns
        -------
        ndarray (3,) for scalar t, else (T, 3).
        """
        t = np.asarray(t_s, dtype=float)
        a = W1_AMPLITUDE_RPS * self.w1_scale if self.w1_on else 0.0
        v = a * np.sin(W1_OMEGA_RPS * t)
        return np.repeat(v[..., None], 3, axis=-1)

    def rate_sensor_rps(self, t_s) -> np.ndarray:
        """Rate-sensor disturbance added to measured [p, q, r], rad/s; (3,) or (T, 3)."""
        t = np.asarray(t_s, dtype=float)
        a = SENSOR_AMPLITUDE_RPS * self.sensor_scale if self.sensor_on else 0.0
        v = a * np.sin(SENSOR_OMEGA_RPS * t + SENSOR_PHASE_RAD)
        return np.repeat(v[..., None], 3, axis=-1)

    def rate_sensor_rate_rps2(self, t_s) -> np.ndarray:
        """Time derivative of :meth:`rate_sensor_rps`, rad/s^2; (3,) or (T, 3)."""
        t = np.asarray(t_s, dtype=float)
        a = SENSOR_AMPLITUDE_RPS * self.sensor_scale if self.sensor_on else 0.0
        v = a * SENSOR_OMEGA_RPS * np.cos(SENSOR_OMEGA_RPS * t + SENSOR_PHASE_RAD)
        return np.repeat(v[..., None], 3, axis=-1)


def euler_rate_matrix_inverse(phi_rad: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
    """g(x1)^-1: body rates from Euler-angle rates, [p,q,r] = g^-1 [phi_dot,theta_dot,psi_dot].

    Parameters
    ----------
    phi_rad, theta_rad : ndarray (N,)

    Returns
    -------
    ndarray (N, 3, 3)
    """
    phi = np.asarray(phi_rad, dtype=float)
    th = np.asarray(theta_rad, dtype=float)
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    out = np.zeros(phi.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 2] = -st
    out[..., 1, 1] = cp
    out[..., 1, 2] = sp * ct
    out[..., 2, 1] = -sp
    out[..., 2, 2] = cp * ct
    return out


def equivalent_moment_nm(w1_rps: np.ndarray, phi_rad: np.ndarray, theta_rad: np.ndarray,
                         inertia_kgm2: np.ndarray, k_w1_per_s: float = K_W1_PER_S) -> np.ndarray:
    """Body moment that stands in for w1 on a backend without kinematic disturbances.

    M = J g(x1)^-1 w1 k_w1, so the rate loop sees an angular-acceleration disturbance
    of the same size (rad/s^2) as w1 (rad/s).

    Parameters
    ----------
    w1_rps : ndarray (N, 3)
    phi_rad, theta_rad : ndarray (N,)
    inertia_kgm2 : ndarray (3, 3)
    k_w1_per_s : float
        The gain k_w1 (1/s) of the equivalent moment.

    Returns
    -------
    ndarray (N, 3), N*m.
    """
    ginv = euler_rate_matrix_inverse(phi_rad, theta_rad)
    rates = np.einsum("nij,nj->ni", ginv, np.asarray(w1_rps, dtype=float)) * float(k_w1_per_s)
    return rates @ np.asarray(inertia_kgm2, dtype=float).T


# The injection's flat parameter vector (DisturbanceConfig -> injection_vector): one list.
INJECTION = Layout("disturbance injection", [
    ("w1_amplitude_rps", 1), ("w1_omega_rps", 1),  # w1 = a sin(omega t) on each Euler-angle rate
    ("sensor_amplitude_rps", 1), ("sensor_omega_rps", 1), ("sensor_phase_rad", 1),
    ("w1_moment_gain_per_s", 1),  # k_w1 of the equivalent moment
])
D_W1_AMP = INJECTION.w1_amplitude_rps
D_W1_OMEGA = INJECTION.w1_omega_rps
D_SENSOR_AMP = INJECTION.sensor_amplitude_rps
D_SENSOR_OMEGA = INJECTION.sensor_omega_rps
D_SENSOR_PHASE = INJECTION.sensor_phase_rad
D_K_W1 = INJECTION.w1_moment_gain_per_s


def injection_vector(config: DisturbanceConfig) -> np.ndarray:
    """The :data:`INJECTION` vector of ``config`` (amplitudes 0 for a disturbance that is off)."""
    c = np.zeros(INJECTION.size)
    c[D_W1_AMP] = W1_AMPLITUDE_RPS * config.w1_scale if config.w1_on else 0.0
    c[D_W1_OMEGA] = W1_OMEGA_RPS
    c[D_SENSOR_AMP] = SENSOR_AMPLITUDE_RPS * config.sensor_scale if config.sensor_on else 0.0
    c[D_SENSOR_OMEGA] = SENSOR_OMEGA_RPS
    c[D_SENSOR_PHASE] = SENSOR_PHASE_RAD
    c[D_K_W1] = float(config.w1_moment_gain_per_s)
    return c


def inject(t, c, J, X, X_meas_out, moment_out) -> None:
    """What a simulation loop does with the Section-4 disturbances at a control step at
    time ``t`` (s), for N aircraft: numpy reference of
    :func:`aircraft.disturbance_kernel.inject_kernel`.

    ``X_meas_out`` (N, 12) gets the true state ``X`` with the rate-sensor disturbance on
    p, q, r; ``moment_out`` (N, 3) N·m the equivalent body moment J g(x1)^-1 w1 k_w1 of w1
    (:func:`equivalent_moment_nm`). ``c`` is the :data:`INJECTION` vector, ``J`` (3, 3) kg m².
    """
    w = c[D_W1_AMP] * math.sin(c[D_W1_OMEGA] * t)
    s = c[D_SENSOR_AMP] * math.sin(c[D_SENSOR_OMEGA] * t + c[D_SENSOR_PHASE])
    X_meas_out[...] = X
    X_meas_out[:, RATES] += s
    w1 = np.full((X.shape[0], 3), w)
    moment_out[...] = equivalent_moment_nm(w1, X[:, S.phi], X[:, S.theta], J, c[D_K_W1])


__all__ = ["DisturbanceConfig", "W1_AMPLITUDE_RPS", "W1_OMEGA_RPS", "SENSOR_AMPLITUDE_RPS",
           "SENSOR_OMEGA_RPS", "SENSOR_PHASE_RAD", "PAPER_AERO_SCALE", "K_W1_PER_S",
           "euler_rate_matrix_inverse",
           "equivalent_moment_nm", "INJECTION", "injection_vector", "inject"]
