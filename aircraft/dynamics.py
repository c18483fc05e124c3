"""The paper's eq. (1): wind-axis 6-DoF equations of motion (docs/model.md §1), in wind.

Pure, vectorised functions of (N, ...) arrays. State X columns follow ``aircraft.state.S``.
Stevens & Lewis body-rate equations with c1..c9 (``AircraftParams.c``), engine angular
momentum h_E = 0, thrust along body x through ``engine.thrust_offset_m``, gravity resolved
in wind axes, flat Earth (x north, y east, h up).

Cmα̇: the α̇ in the pitching moment is the model's own α̇ (from the α equation), computed in
closed form because the lift does not depend on α̇ (CL_α̇ = 0 for the A4). α̇ is affine
in the elevator (through the lift), so :func:`rate_model` stays exact.

Flight in wind
--------------
The state stays air-relative: V, α, β describe the velocity of the aircraft relative to
the air, v_a = V (cosα cosβ, sinβ, sinα cosβ) in body axes. With a wind W (north, east, up,
a function of time along the aircraft's path, known with its rate Ẇ), the inertial velocity
is v_i = v_a + W_b, W_b = R_bn W_NED. Newton's law in the rotating body frame,
m (v̇_i|_b + ω × v_i) = F, with v̇_i|_b = v̇_a|_b + R_bn Ẇ_NED − ω × W_b (the body-frame
derivative of W_b), gives

    v̇_a|_b + ω × v_a = F / m − R_bn Ẇ_NED

(the flat-Earth equations with wind of Stevens & Lewis, *Aircraft Control and Simulation*,
and of Etkin, *Dynamics of Atmospheric Flight*, ch. 13): the air-relative velocity obeys the still-air
equation with one more specific force, −Ẇ. The ω × W terms cancel, so a steady uniform wind
changes nothing but the ground track. eq. (1)'s V̇, α̇, β̇ are the projections of the
specific force on the wind axes x_w, z_w, y_w (that is how gravity enters, through g_xa,
g_za, g_ya); the wind term enters exactly alike:

    V̇ += −a_xa,   α̇ += −a_za / (V cosβ),   β̇ += −a_ya / V,
    (a_xa, a_ya, a_za) = (x_w, y_w, z_w) · R_bn Ẇ_NED

— i.e. g_{x,y,z}a is replaced by g_{x,y,z}a − a_{x,y,z}a everywhere in eq. (1), the Cmα̇
term's α̇ included (it is the air-relative α̇). The kinematic ω terms of α̇ and β̇ keep the
body's inertial p, q, r. The position rate is the ground velocity
[ẋ, ẏ, ḣ] = R_nb v_a (with down → up) + W. Rotational turbulence is a rotation of the air:
the aerodynamic forces and moments use the air-relative rates p − p_g, q − q_g, r − r_g
(MIL-F-8785C's p_g, q_g, r_g; Etkin ch. 13), while the inertial (Euler) terms, the
kinematics and the α̇/β̇ ω terms use p, q, r. With zero wind every added term is an exact
zero and the results are the still-air ones bit for bit.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from aircraft.aero import aero_scale_vector, flight_condition, forces_moments, wind_axes_in_body
from aircraft.atmosphere import G0_MPS2
from aircraft.engine import thrust_limits_n
from aircraft.params import AircraftParams
from aircraft.state import S

GRAVITY_MPS2 = G0_MPS2  # flat Earth, constant gravity


def euler_rate_matrix(phi, theta) -> np.ndarray:
    """g(x1) in ẋ1 = g(x1) x2 (eq. 1): [φ̇, θ̇, ψ̇] = g [p, q, r]; shape (N, 3, 3)."""
    phi, theta = np.atleast_1d(phi), np.atleast_1d(theta)
    sp, cp = np.sin(phi), np.cos(phi)
    tt, ct = np.tan(theta), np.cos(theta)
    g = np.zeros(phi.shape + (3, 3))
    g[..., 0, 0] = 1.0
    g[..., 0, 1] = sp * tt
    g[..., 0, 2] = cp * tt
    g[..., 1, 1] = cp
    g[..., 1, 2] = -sp
    g[..., 2, 1] = sp / ct
    g[..., 2, 2] = cp / ct
    return g


def gravity_wind_axes(X: np.ndarray):
    """Gravity components (g_xa, g_ya, g_za) along the wind axes, each (N,), m/s²."""
    phi, theta = X[:, S.phi], X[:, S.theta]
    gb = GRAVITY_MPS2 * np.stack([-np.sin(theta), np.sin(phi) * np.cos(theta),
                                  np.cos(phi) * np.cos(theta)], axis=-1)
    xw, yw, zw = wind_axes_in_body(X[:, S.alpha], X[:, S.beta])
    return np.sum(gb * xw, -1), np.sum(gb * yw, -1), np.sum(gb * zw, -1)


def wind_accel_wind_axes(X: np.ndarray, wind_accel_mps2: np.ndarray):
    """Wind acceleration Ẇ (N, 3) (north, east, up, m/s²) resolved along the wind axes:
    (a_xa, a_ya, a_za), each (N,), m/s² (module docstring, "Flight in wind")."""
    a = np.asarray(wind_accel_mps2, dtype=float)
    a_ned = np.stack([a[:, 0], a[:, 1], -a[:, 2]], axis=-1)
    ab = np.einsum("nji,nj->ni", body_to_ned(X[:, S.phi], X[:, S.theta], X[:, S.psi]), a_ned)
    xw, yw, zw = wind_axes_in_body(X[:, S.alpha], X[:, S.beta])
    return np.sum(ab * xw, -1), np.sum(ab * yw, -1), np.sum(ab * zw, -1)


def air_state_after_wind_change(X: np.ndarray, delta_wind_mps: np.ndarray) -> np.ndarray:
    """The state (N, 12) just after the wind changes suddenly by ΔW (N, 3) (north, east, up).

    The inertial velocity cannot jump, so the air-relative velocity does:
    v_a ← v_a − R_bn ΔW_NED, and V, α, β are recomputed from it (everything else is kept).
    """
    d = np.asarray(delta_wind_mps, dtype=float)
    R = body_to_ned(X[:, S.phi], X[:, S.theta], X[:, S.psi])
    V, a, b = X[:, S.V], X[:, S.alpha], X[:, S.beta]
    v = V[:, None] * np.stack([np.cos(a) * np.cos(b), np.sin(b), np.sin(a) * np.cos(b)], axis=-1)
    v = v - np.einsum("nji,nj->ni", R, np.stack([d[:, 0], d[:, 1], -d[:, 2]], axis=-1))
    out = X.copy()
    out[:, S.V] = np.linalg.norm(v, axis=-1)
    out[:, S.alpha] = np.arctan2(v[:, 2], v[:, 0])
    out[:, S.beta] = np.arcsin(v[:, 1] / out[:, S.V])
    return out


def _alpha_dot(X, thrust, lift, g_za, mass):
    V, alpha, beta = X[:, S.V], X[:, S.alpha], X[:, S.beta]
    p, q, r = X[:, S.p], X[:, S.q], X[:, S.r]
    cb = np.cos(beta)
    return ((-thrust * np.sin(alpha) - lift) / (mass * V * cb) + g_za / (V * cb) + q
            - (p * np.cos(alpha) + r * np.sin(alpha)) * np.tan(beta))


def _inertial_terms(X, c):
    p, q, r = X[:, S.p], X[:, S.q], X[:, S.r]
    return np.stack([(c[0] * r + c[1] * p) * q,
                     c[4] * p * r - c[5] * (p * p - r * r),
                     (c[7] * p - c[1] * r) * q], axis=-1)


def _moment_to_rates(c) -> np.ndarray:
    """[ṗ, q̇, ṙ] per unit [L̄, M, N]: the c3, c4, c7, c9 block of eq. (1), (3, 3)."""
    return np.array([[c[2], 0.0, c[3]], [0.0, c[6], 0.0], [c[3], 0.0, c[8]]])


def _thrust_moment(thrust, params):
    r = params.engine.thrust_offset_m
    # r × (T, 0, 0) = (0, r_z T, −r_y T)
    return np.stack([np.zeros_like(thrust), r[2] * thrust, -r[1] * thrust], axis=-1)


def derivatives(t: float, X: np.ndarray, thrust_n: np.ndarray, surfaces_rad: np.ndarray,
                params: AircraftParams, scale: float | Mapping[str, float] = 1.0,
                w1_rps: np.ndarray | None = None,
                moment_dist_nm: np.ndarray | None = None,
                wind_mps: np.ndarray | None = None,
                wind_accel_mps2: np.ndarray | None = None,
                gust_rates_rps: np.ndarray | None = None) -> np.ndarray:
    """Ẋ (N, 12) of eq. (1), in wind (module docstring, "Flight in wind").

    Parameters
    ----------
    t : float
        Time (s); the model is autonomous, kept for integrator signatures.
    X : (N, 12) state
    thrust_n : (N,) N along body x
    surfaces_rad : (N, 3) [δe, δa, δr]
    params : AircraftParams, the aircraft's data
    scale : aerodynamic scale k (C_act = k C_nom), one value or a dict by axis
    w1_rps : (N, 3) or None, added to [φ̇, θ̇, ψ̇] (the paper's w1)
    moment_dist_nm : (N, 3) or None, added to the body moments [L̄, M, N]
    wind_mps : (N, 3) or None, wind (north, east, up) m/s: added to the position rate
    wind_accel_mps2 : (N, 3) or None, its rate Ẇ (north, east, up) m/s²: −Ẇ in V̇, α̇, β̇
    gust_rates_rps : (N, 3) or None, rotational gusts [p_g, q_g, r_g] rad/s: the aerodynamic
        rates are [p, q, r] − gust_rates
    """
    m = params.mass_kg
    c = params.c
    T = np.asarray(thrust_n, dtype=float).reshape(-1)
    V, alpha, beta = X[:, S.V], X[:, S.alpha], X[:, S.beta]
    phi, theta, psi = X[:, S.phi], X[:, S.theta], X[:, S.psi]
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    g_xa, g_ya, g_za = gravity_wind_axes(X)
    if wind_accel_mps2 is not None:  # −Ẇ: one more specific force, resolved like gravity
        a_xa, a_ya, a_za = wind_accel_wind_axes(X, wind_accel_mps2)
        g_xa, g_ya, g_za = g_xa - a_xa, g_ya - a_ya, g_za - a_za
    Xa = X
    if gust_rates_rps is not None:  # aerodynamic rates relative to the rotating air
        Xa = X.copy()
        Xa[:, S.p:S.r + 1] = X[:, S.p:S.r + 1] - gust_rates_rps
    # The lift (and so α̇) does not depend on α̇: evaluate at α̇ = 0, then add the Cmα̇ term
    # (linear in α̇, pitch axis only) with the model's own α̇.
    F = forces_moments(Xa, surfaces_rad, params, scale)
    adot = _alpha_dot(X, T, F[:, 2], g_za, m)
    D, Y = F[:, 0], F[:, 1]
    qbar, _, _ = flight_condition(X, params)
    k_pitch = aero_scale_vector(scale)[4]
    Mom = F[:, 3:] + _thrust_moment(T, params)
    Mom[:, 1] += (qbar * params.wing_area_m2 * params.chord_m * k_pitch * params.aero.Cm_adot
                  * adot * params.chord_m / (2.0 * V))
    if moment_dist_nm is not None:
        Mom = Mom + moment_dist_nm
    Xd = np.empty_like(X)
    Xd[:, S.V] = (T * ca * cb - D) / m + g_xa
    Xd[:, S.alpha] = adot
    Xd[:, S.beta] = ((-T * ca * sb + Y) / (m * V) + g_ya / V + X[:, S.p] * sa - X[:, S.r] * ca)
    Xd[:, S.p:S.r + 1] = _inertial_terms(X, c) + Mom @ _moment_to_rates(c).T
    eul = np.einsum("nij,nj->ni", euler_rate_matrix(phi, theta), X[:, S.p:S.r + 1])
    if w1_rps is not None:
        eul = eul + w1_rps
    Xd[:, S.phi:S.psi + 1] = eul
    # Velocity in north-east-down from the wind-axis velocity: V cosγ cosχ, V cosγ sinχ, −V sinγ.
    ub = V[:, None] * np.stack([ca * cb, sb, sa * cb], axis=-1)
    Xd[:, S.x:S.h + 1] = (np.einsum("nij,nj->ni", body_to_ned(phi, theta, psi), ub)
                          * np.array([1.0, 1.0, -1.0]))
    if wind_mps is not None:  # ground velocity = air velocity + wind
        Xd[:, S.x:S.h + 1] += wind_mps
    return Xd


def body_to_ned(phi, theta, psi) -> np.ndarray:
    """Rotation matrices (N, 3, 3) taking body-axis vectors to north-east-down."""
    cf, sf, ct, st, cs, ss = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    R = np.empty(np.shape(phi) + (3, 3))
    R[..., 0, 0] = ct * cs
    R[..., 0, 1] = sf * st * cs - cf * ss
    R[..., 0, 2] = cf * st * cs + sf * ss
    R[..., 1, 0] = ct * ss
    R[..., 1, 1] = sf * st * ss + cf * cs
    R[..., 1, 2] = cf * st * ss - sf * cs
    R[..., 2, 0] = -st
    R[..., 2, 1] = sf * ct
    R[..., 2, 2] = cf * ct
    return R


def rate_model(X: np.ndarray, params: AircraftParams, scale: float | Mapping[str, float] = 1.0,
               thrust_n: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(f (N, 3), G (N, 3, 3)) with [ṗ, q̇, ṙ] = f + G [δe, δa, δr] exactly for this model
    (the paper's f_pqr, g_pqr; no disturbance moment).

    ``thrust_n`` (N,) enters f through the thrust-line moment and α̇ (Cmα̇); None means zero
    thrust. This is a separate affine decomposition, not a call of :func:`derivatives`.
    """
    ad = params.aero
    m, c = params.mass_kg, params.c
    k = aero_scale_vector(scale)
    n = X.shape[0]
    T = np.zeros(n) if thrust_n is None else np.broadcast_to(np.asarray(thrust_n, float).reshape(-1), (n,))
    V, alpha, beta = X[:, S.V], X[:, S.alpha], X[:, S.beta]
    zero = np.zeros((n, 3))
    F0 = forces_moments(X, zero, params, scale)  # everything at zero surfaces
    _, _, g_za = gravity_wind_axes(X)
    adot0 = _alpha_dot(X, T, F0[:, 2], g_za, m)
    qbar, mach, _ = flight_condition(X, params)
    qS = qbar * params.wing_area_m2
    hc = params.chord_m / (2.0 * V)
    cb = np.cos(beta)
    adot_de = -qS * k[2] * ad.CL_de / (m * V * cb)  # ∂α̇/∂δe through the lift
    cm_adot = qS * params.chord_m * k[4] * ad.Cm_adot * hc  # pitch moment per unit α̇
    M0 = F0[:, 3:] + _thrust_moment(T, params)
    M0[:, 1] += cm_adot * adot0
    # Moment per unit surface, about the aero reference point ...
    B = np.zeros((n, 3, 3))
    B[:, 0, 1] = qS * params.span_m * k[3] * (ad.Cl_da + ad.Cl_da_mach * mach)
    B[:, 0, 2] = qS * params.span_m * k[3] * ad.Cl_dr
    B[:, 1, 0] = qS * params.chord_m * k[4] * (ad.Cm_de + ad.Cm_de_mach * mach) + cm_adot * adot_de
    B[:, 2, 1] = qS * params.span_m * k[5] * ad.Cn_da
    B[:, 2, 2] = qS * params.span_m * k[5] * ad.Cn_dr
    # ... plus the reference-point transfer of the surface-dependent lift and side force.
    _, yw, zw = wind_axes_in_body(alpha, beta)
    r = ad.aero_ref_offset_m
    dF = np.stack([-(qS * k[2] * ad.CL_de)[:, None] * zw,
                   (qS * k[1] * ad.CY_da)[:, None] * yw,
                   (qS * k[1] * ad.CY_dr)[:, None] * yw], axis=-1)  # (N, 3 force, 3 surface)
    B += np.cross(r[None, :, None], dF, axisa=1, axisb=1, axisc=1)
    J = _moment_to_rates(c)
    f = _inertial_terms(X, c) + M0 @ J.T
    G = np.einsum("ij,njk->nik", J, B)
    return f, G


def speed_terms(X: np.ndarray, params: AircraftParams,
                scale: float | Mapping[str, float] = 1.0,
                surfaces_rad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(drag_n (N,), g_xa_mps2 (N,)) for V̇ = (F_T cosα cosβ − D)/m + g_xa.

    ``surfaces_rad`` (N, 3) adds the surface-dependent drag; None evaluates the drag at
    zero deflection (the controller's nominal model).
    """
    n = X.shape[0]
    s = np.zeros((n, 3)) if surfaces_rad is None else surfaces_rad
    D = forces_moments(X, s, params, scale)[:, 0]
    g_xa, _, _ = gravity_wind_axes(X)
    return D, g_xa


def model_terms(X: np.ndarray, params: AircraftParams, scale: float | Mapping[str, float] = 1.0,
                thrust_n: np.ndarray | None = None, surfaces_rad: np.ndarray | None = None):
    """Everything the inner loop's laws take from the model, at once: ``(f, G, drag_n, g_xa_mps2,
    T_min_n, T_max_n)`` = :func:`rate_model` at ``thrust_n``, :func:`speed_terms` at
    ``surfaces_rad`` and :func:`aircraft.engine.thrust_limits_n` at each aircraft's V, h.

    Shapes (N, 3), (N, 3, 3), then (N,) each; the controller calls it with its nominal model
    (k = 1), its own thrust demand and the surfaces it last sent.
    """
    f, G = rate_model(X, params, scale, thrust_n=thrust_n)
    D, g_xa = speed_terms(X, params, scale, surfaces_rad=surfaces_rad)
    T_min, T_max = thrust_limits_n(X[:, S.V], X[:, S.h], params)
    return f, G, D, g_xa, T_min, T_max


__all__ = ["GRAVITY_MPS2", "euler_rate_matrix", "gravity_wind_axes", "wind_accel_wind_axes",
           "air_state_after_wind_change", "derivatives", "body_to_ned", "rate_model", "speed_terms",
           "model_terms"]
