"""ESO-backstepping attitude law: closed-loop error dynamics on an exactly known plant,
heading-by-bank reference, coordinated-turn yaw, surface limiting, filters."""
import numpy as np
import pytest

from aircraft import attitude as att
from aircraft.disturbance import euler_rate_matrix_inverse
from simbase.units import DEG_TO_RAD, G0_MPS2


def _random_plant(rng, n):
    x1 = np.column_stack([rng.uniform(-0.6, 0.6, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-3, 3, n)])
    x2 = rng.normal(scale=0.3, size=(n, 3))
    f = rng.normal(size=(n, 3))
    G = rng.normal(size=(n, 3, 3)) + 3.0 * np.eye(3)
    return x1, x2, f, G


def test_backstepping_closed_loop_error_dynamics_and_lyapunov():
    rng = np.random.default_rng(11)
    n = 50
    x1, x2, f, G = _random_plant(rng, n)
    w1 = rng.normal(scale=0.05, size=(n, 3))
    w2 = rng.normal(scale=0.5, size=(n, 3))
    x1d = x1 + rng.normal(scale=0.2, size=(n, 3))
    x1d_dot = rng.normal(scale=0.1, size=(n, 3))
    x2d_dot = rng.normal(scale=0.1, size=(n, 3))
    K1 = np.array([1.5, 2.0, 0.8])
    K2 = np.array([6.0, 5.0, 3.0])
    g = att.euler_rate_matrix(x1[:, 0], x1[:, 1])
    d1, x2d = att.virtual_rate_command(x1, x1d, x1d_dot, w1, g, K1)  # exact w_hat = w
    u = att.surface_command(x2, x2d, x2d_dot, d1, w2, g, f, G, K2)
    d2 = x2 - x2d
    # plant derivatives (the synthetic plant is exactly x1_dot = g x2 + w1, x2_dot = f + G u + w2)
    x1_dot = np.einsum("nij,nj->ni", g, x2) + w1
    x2_dot = f + np.einsum("nij,nj->ni", G, u) + w2
    d1_dot = x1_dot - x1d_dot
    d2_dot = x2_dot - x2d_dot
    np.testing.assert_allclose(d1_dot, -K1 * d1 + np.einsum("nij,nj->ni", g, d2), atol=1e-10)
    np.testing.assert_allclose(d2_dot, -K2 * d2 - np.einsum("nji,nj->ni", g, d1), atol=1e-10)
    Vdot = np.sum(d1 * d1_dot, axis=1) + np.sum(d2 * d2_dot, axis=1)
    np.testing.assert_allclose(Vdot, -np.sum(K1 * d1 ** 2, 1) - np.sum(K2 * d2 ** 2, 1), rtol=1e-9)
    assert np.all(Vdot < 0)


def test_euler_rate_matrix_and_inverse():
    rng = np.random.default_rng(3)
    phi, th = rng.uniform(-1, 1, 20), rng.uniform(-1.2, 1.2, 20)
    g = att.euler_rate_matrix(phi, th)
    gi = euler_rate_matrix_inverse(phi, th)
    np.testing.assert_allclose(np.einsum("nij,njk->nik", g, gi), np.tile(np.eye(3), (20, 1, 1)), atol=1e-12)
    # kinematics by hand at one point: pure yaw rate r, wings level -> psi_dot = r / cos(theta)
    assert att.euler_rate_matrix(np.array([0.0]), np.array([0.3]))[0, 2, 2] == pytest.approx(1 / np.cos(0.3))


def test_dynamics_euler_matrix_agrees():
    from aircraft.dynamics import euler_rate_matrix

    rng = np.random.default_rng(4)
    phi, th = rng.uniform(-1, 1, 10), rng.uniform(-1, 1, 10)
    np.testing.assert_allclose(att.euler_rate_matrix(phi, th), euler_rate_matrix(phi, th), atol=1e-14)


def test_solve3_matches_linalg():
    rng = np.random.default_rng(5)
    A = rng.normal(size=(30, 3, 3)) + 2 * np.eye(3)
    b = rng.normal(size=(30, 3))
    np.testing.assert_allclose(att.solve3(A, b), np.linalg.solve(A, b[..., None])[..., 0],
                               rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError, match="singular"):
        att.solve3(np.zeros((1, 3, 3)), np.ones((1, 3)))


def test_bank_reference_heading_hold_and_bank_only():
    psi = np.array([0.0, 0.0, 3.0, 0.0])
    psi_cmd = np.array([np.nan, 0.1, -3.0, np.pi / 2])
    phi_cmd = np.array([0.3, 0.0, 0.0, 0.0])
    ref = att.bank_reference(phi_cmd, psi_cmd, psi)
    assert ref[0] == pytest.approx(0.3)  # NaN heading = bank only
    assert ref[1] == pytest.approx(att.K_PSI_PHI * 0.1)
    # -3 - 3 wraps to 2 pi - 6 = +0.283 (turn right the short way), clipped to the bank limit
    assert ref[2] == pytest.approx(min(att.K_PSI_PHI * (2 * np.pi - 6.0), att.BANK_LIMIT_RAD))
    assert ref[3] == pytest.approx(att.BANK_LIMIT_RAD)


def test_coordinated_yaw_rate():
    phi = np.array([30 * DEG_TO_RAD])
    r = att.coordinated_yaw_rate(phi, np.array([150.0]), np.array([0.0]))
    assert r[0] == pytest.approx(G0_MPS2 * np.tan(phi[0]) / 150.0)
    r2 = att.coordinated_yaw_rate(phi, np.array([150.0]), np.array([0.01]), k_beta_per_s=2.0)
    assert r2[0] - r[0] == pytest.approx(0.02)


def test_limit_surfaces_travel_and_rate():
    lo, hi = np.array([-0.35, -0.35, -0.35]), np.array([0.30, 0.35, 0.35])
    u_prev = np.array([[0.29, 0.0, 0.0]])
    u_raw = np.array([[0.5, 0.01, -0.2]])
    u, travel, rate = att.limit_surfaces(u_raw, u_prev, lo, hi, 1.0472, 1 / 60)
    assert travel.tolist() == [[True, False, False]]
    assert u[0, 0] == pytest.approx(0.30)  # reachable within one step
    assert u[0, 1] == pytest.approx(0.01)
    assert u[0, 2] == pytest.approx(-1.0472 / 60)
    assert rate.tolist() == [[False, False, True]]


def test_second_order_filter_matches_continuous_step():
    w, z, dt = 2.5, 1.0, 1 / 60
    Ad, Bd = att.second_order_filter_matrices(w, z, dt)
    s = np.zeros(2)
    for _ in range(60):
        s = Ad @ s + Bd * 1.0
    t = 1.0
    exact = 1 - (1 + w * t) * np.exp(-w * t)  # critically damped unit step
    assert s[0] == pytest.approx(exact, rel=1e-12)
    assert s[1] == pytest.approx(w * w * t * np.exp(-w * t), rel=1e-12)
