"""Equations of motion (aircraft.dynamics, aircraft.aero, aircraft.engine)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aircraft.aero import AERO_AXES, aero_scale_vector, coefficients, forces_moments
from aircraft.dynamics import GRAVITY_MPS2, derivatives, euler_rate_matrix, rate_model, speed_terms
from aircraft.engine import throttle_for_thrust, thrust_limits_n, thrust_n
from aircraft.params import load_aircraft
from aircraft.state import S

P = load_aircraft()


def random_states(rng, n):
    return np.column_stack([
        rng.uniform(120, 180, n), rng.uniform(-0.1, 0.2, n), rng.uniform(-0.1, 0.1, n),
        rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-0.8, 0.8, n), rng.uniform(-0.5, 0.5, n),
        rng.uniform(-3, 3, n), rng.uniform(-1e3, 1e3, (n, 2)), rng.uniform(2000, 4000, n)])


def zero_aero(params, **extra):
    ad = params.aero
    z = {f.name: 0.0 for f in dataclasses.fields(ad) if isinstance(getattr(ad, f.name), float)}
    z["alpha_max_rad"] = 1.5
    z["CL_alpha_table"] = np.zeros_like(ad.CL_alpha_table)
    z["CD0_alpha_table"] = np.zeros_like(ad.CD0_alpha_table)
    return dataclasses.replace(params, aero=dataclasses.replace(ad, **z), **extra)


def euler_from_R(R):
    return np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(R[2, 0]), np.arctan2(R[1, 0], R[0, 0])])


def R_body_to_ned(phi, theta, psi):
    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    return rz(psi) @ ry(theta) @ rx(phi)


def expm_skew(w, h):
    """Rotation matrix exp([w]x h) (Rodrigues)."""
    th = np.linalg.norm(w) * h
    k = w / np.linalg.norm(w)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def test_eq1_matches_body_axis_newton_euler():
    """Eq. (1) in wind axes equals body-axis Newton–Euler + rotation-matrix kinematics."""
    params = dataclasses.replace(P, Ixz_kgm2=1500.0)  # exercise the cross-inertia terms
    x = np.array([140.0, 0.08, -0.05, 0.3, -0.2, 0.15, 0.4, 0.2, 1.0, 100.0, -50.0, 3000.0])
    X = x[None]
    T, u = np.array([9000.0]), np.array([[-0.05, 0.03, -0.02]])
    w1 = np.array([[0.01, -0.02, 0.03]])
    md = np.array([[300.0, -500.0, 200.0]])
    got = derivatives(0.0, X, T, u, params, scale=1.3, w1_rps=w1, moment_dist_nm=md)[0]

    V, a, b = x[S.V], x[S.alpha], x[S.beta]
    w = x[S.p:S.r + 1]
    phi, th, psi = x[S.phi:S.psi + 1]
    m = params.mass_kg
    uvw = V * np.array([np.cos(a) * np.cos(b), np.sin(b), np.sin(a) * np.cos(b)])
    Rbn = R_body_to_ned(phi, th, psi)
    D, Y, L = forces_moments(X, u, params, 1.3)[0, :3]
    # wind -> body: forces (−D, Y, −L) along the wind axes rotated by β then α
    # wind -> body: rotate by β about z_w, then by α about y (body x_w = (cα cβ, sβ, sα cβ))
    Rwb = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]]) @ \
        np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    assert np.allclose(Rwb @ [1, 0, 0], uvw / V)
    Fb = Rwb @ np.array([-D, Y, -L]) + np.array([T[0], 0, 0]) + m * Rbn.T @ np.array([0, 0, GRAVITY_MPS2])
    uvw_dot = Fb / m - np.cross(w, uvw)
    Vd = uvw @ uvw_dot / V
    ad = (uvw[0] * uvw_dot[2] - uvw[2] * uvw_dot[0]) / (uvw[0] ** 2 + uvw[2] ** 2)
    bd = (uvw_dot[1] * V - uvw[1] * Vd) / (V**2 * np.cos(b))
    Mcg = forces_moments(X, u, params, 1.3, alpha_dot=np.array([ad]))[0, 3:]
    r_t = params.engine.thrust_offset_m
    Mcg = Mcg + np.cross(r_t, [T[0], 0, 0]) + md[0]
    I = params.inertia_kgm2
    wd = np.linalg.solve(I, Mcg - np.cross(w, I @ w))
    h = 1e-5  # Euler-angle rates from the rotation matrix propagated by exp([w]x h)
    eul_d = (euler_from_R(Rbn @ expm_skew(w, h)) - euler_from_R(Rbn @ expm_skew(w, -h))) / (2 * h) + w1[0]
    ned = Rbn @ uvw
    expected = np.concatenate([[Vd, ad, bd], wd, eul_d, [ned[0], ned[1], -ned[2]]])
    np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-9)


def rk4(f, X, dt, n):
    for _ in range(n):
        k1 = f(X)
        k2 = f(X + 0.5 * dt * k1)
        k3 = f(X + 0.5 * dt * k2)
        k4 = f(X + dt * k3)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


def test_free_fall_zero_aero():
    """No aero, no thrust, level start: h = h0 − g t²/2, horizontal speed constant."""
    params = zero_aero(P)
    X0 = np.zeros((1, 12))
    X0[0, S.V], X0[0, S.h], X0[0, S.psi] = 100.0, 3000.0, 0.7
    t, dt = 5.0, 0.01
    X = rk4(lambda X: derivatives(0.0, X, np.zeros(1), np.zeros((1, 3)), params), X0, dt, int(t / dt))
    assert X[0, S.h] == pytest.approx(3000.0 - 0.5 * GRAVITY_MPS2 * t**2, abs=1e-6)
    assert X[0, S.x] == pytest.approx(100.0 * t * np.cos(0.7), abs=1e-6)
    assert X[0, S.y] == pytest.approx(100.0 * t * np.sin(0.7), abs=1e-6)
    vh = X[0, S.V] * np.cos(X[0, S.alpha])  # body does not rotate: u stays the horizontal speed
    assert vh == pytest.approx(100.0, abs=1e-6)
    assert X[0, S.V] == pytest.approx(np.hypot(100.0, GRAVITY_MPS2 * t), abs=1e-6)


def test_torque_free_spin_conserves_momentum_and_energy():
    params = zero_aero(P, Ixz_kgm2=1200.0)
    X0 = np.zeros((1, 12))
    X0[0, S.V], X0[0, S.h] = 100.0, 3000.0
    X0[0, S.p:S.r + 1] = [0.25, 0.12, -0.18]
    X0[0, S.phi:S.psi + 1] = [0.1, 0.2, 0.3]
    I = params.inertia_kgm2

    def H_E(X):
        w = X[0, S.p:S.r + 1]
        Rbn = R_body_to_ned(*X[0, S.phi:S.psi + 1])
        return Rbn @ (I @ w), 0.5 * w @ I @ w

    H0, E0 = H_E(X0)
    X = rk4(lambda X: derivatives(0.0, X, np.zeros(1), np.zeros((1, 3)), params), X0, 0.005, 400)
    H1, E1 = H_E(X)
    assert np.linalg.norm(H1 - H0) < 1e-8 * np.linalg.norm(H0)
    assert E1 == pytest.approx(E0, rel=1e-9)
    assert np.linalg.norm(X[0, S.p:S.r + 1] - X0[0, S.p:S.r + 1]) > 1e-3  # it did precess


def test_scale_is_exact_per_axis():
    rng = np.random.default_rng(1)
    X = random_states(rng, 20)
    u = rng.uniform(-0.3, 0.3, (20, 3))
    ad = rng.normal(0, 0.3, 20)
    nom = coefficients(X, u, P, 1.0, alpha_dot=ad)
    np.testing.assert_array_equal(coefficients(X, u, P, 1.5, alpha_dot=ad), 1.5 * nom)
    ks = dict(zip(AERO_AXES, (1.1, 1.2, 1.3, 1.4, 1.6, 1.7)))
    np.testing.assert_allclose(coefficients(X, u, P, ks, alpha_dot=ad),
                               nom * np.array(list(ks.values())), rtol=1e-15, atol=0)
    with pytest.raises(ValueError, match="thrust"):
        aero_scale_vector({"thrust": 2.0})
    with pytest.raises(ValueError, match="-1"):
        aero_scale_vector(-1.0)


@pytest.mark.parametrize("scale", [1.0, 1.5])
def test_rate_model_is_exact(scale):
    rng = np.random.default_rng(2)
    X = random_states(rng, 50)
    u = rng.uniform(-0.3, 0.3, (50, 3))
    T = rng.uniform(0, 3e4, 50)
    Xd = derivatives(0.0, X, T, u, P, scale)
    f, G = rate_model(X, P, scale, thrust_n=T)
    np.testing.assert_allclose(f + np.einsum("nij,nj->ni", G, u), Xd[:, S.p:S.r + 1], rtol=1e-12, atol=1e-12)
    D, gxa = speed_terms(X, P, scale, surfaces_rad=u)
    np.testing.assert_allclose((T * np.cos(X[:, 1]) * np.cos(X[:, 2]) - D) / P.mass_kg + gxa,
                               Xd[:, S.V], rtol=1e-12, atol=1e-12)


def test_euler_rate_matrix_inverse_kinematics():
    rng = np.random.default_rng(3)
    phi, th = rng.uniform(-1, 1, 10), rng.uniform(-1, 1, 10)
    g = euler_rate_matrix(phi, th)
    # θ̇ = q cosφ − r sinφ, ψ̇ cosθ = q sinφ + r cosφ, φ̇ = p + ψ̇ sinθ
    pqr = rng.normal(size=(10, 3))
    e = np.einsum("nij,nj->ni", g, pqr)
    np.testing.assert_allclose(e[:, 1], pqr[:, 1] * np.cos(phi) - pqr[:, 2] * np.sin(phi))
    np.testing.assert_allclose(e[:, 0], pqr[:, 0] + e[:, 2] * np.sin(th))


def test_engine_map_inverse_and_limits():
    rng = np.random.default_rng(4)
    V, h = rng.uniform(130, 170, 30), rng.uniform(2500, 3500, 30)
    thr = rng.uniform(0, 1, 30)
    T = thrust_n(thr, V, h, P)
    np.testing.assert_allclose(throttle_for_thrust(T, V, h, P), thr, atol=1e-12)
    tmin, tmax = thrust_limits_n(V, h, P)
    assert np.all(tmin < T) and np.all(T < tmax)
    assert np.array_equal(throttle_for_thrust(tmax + 1e3, V, h, P), np.ones(30))
    assert np.array_equal(throttle_for_thrust(tmin - 1e3, V, h, P), np.zeros(30))
    # docs/jsbsim.md (flying, second implementation of the measurement): J52 at 3000 m, ~150 m/s:
    # throttle 0.5 -> 8.6 kN, 0.6 -> 12.4 kN, 1.0 -> 35-36 kN (measured while accelerating)
    got = thrust_n(np.array([0.5, 0.6, 1.0]), 150.0, 3000.0, P)
    np.testing.assert_allclose(got, [8600, 12400, 35500], rtol=0.05)
