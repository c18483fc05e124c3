"""eq. (1) in wind on the analytic backend: kernel = numpy reference with wind terms; closed
forms (a steady uniform wind only drifts the track by W t; a wind acceleration changes the
airspeed at -x_w · Ẇ; a rotational gust gives the damping moment of the rate derivatives);
a wind jump keeps the ground velocity; zero wind is bit-identical to still air."""
from __future__ import annotations

import numpy as np
import pytest

from aircraft.aero import aero_scale_vector, flight_condition, wind_axes_in_body
from aircraft.analytic_fdm import AnalyticFleet
from aircraft.dynamics import body_to_ned, derivatives
from aircraft.dynamics_kernel import derivatives_kernel
from aircraft.packed_params import pack_params
from aircraft.params import load_aircraft
from aircraft.state import S

from conftest import call_kernel, rows


def derivatives_numba(X, T, u, pk, *rest):
    """dynamics.derivatives' kernel twin, called like the reference (None = zero)."""
    n = X.shape[0]
    rest = list(rest) + [None] * (5 - len(rest))
    return call_kernel(derivatives_kernel, (rows(X, n, 12), rows(T, n), rows(u, n, 3),
                                            *(rows(a, n, 3) for a in rest), pk), (n, 12))

P = load_aircraft()
DT = 1.0 / 120.0
K = 1.5


def assert_rel(got, ref, rtol=1e-12):
    err = np.abs(got - ref)
    assert np.all(err <= rtol * np.abs(ref) + 1e-300), f"max rel err {np.max(err / (np.abs(ref) + 1e-300))}"


@pytest.mark.parametrize("scale", [1.0, 1.5])
def test_kernel_equals_numpy_with_wind(scale):
    rng = np.random.default_rng(4)
    n = 200
    X = np.column_stack([rng.uniform(100, 200, n), rng.uniform(-0.2, 0.4, n),
                         rng.uniform(-0.2, 0.2, n), rng.uniform(-1, 1, (n, 3)), rng.uniform(-1.2, 1.2, n),
                         rng.uniform(-1.2, 1.2, n), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(-1e4, 1e4, (n, 2)), rng.uniform(0, 9000, n)])
    T, u = rng.uniform(0, 4e4, n), rng.uniform(-0.3, 0.3, (n, 3))
    w1, md = rng.normal(0, 0.05, (n, 3)), rng.normal(0, 2e3, (n, 3))
    W, A, R = rng.normal(0, 10, (n, 3)), rng.normal(0, 3, (n, 3)), rng.normal(0, 0.1, (n, 3))
    pk = pack_params(P, scale)
    ref = derivatives(0.0, X, T, u, P, scale, w1, md, W, A, R)
    assert_rel(derivatives_numba(X, T, u, pk, w1, md, W, A, R), ref)
    # zero wind arrays = no wind, bit for bit
    z = np.zeros((n, 3))
    np.testing.assert_array_equal(derivatives(0.0, X, T, u, P, scale, w1, md, z, z, z),
                                  derivatives(0.0, X, T, u, P, scale, w1, md))
    np.testing.assert_array_equal(derivatives_numba(X, T, u, pk, w1, md, z, z, z),
                                  derivatives_numba(X, T, u, pk, w1, md))


def _trimmed(n=2, method="numba"):
    f = AnalyticFleet(n, DT, aero_scale=K, method=method)
    U = f.reset(150.0, 3000.0, [0.0, 1.0][:n], 0.0, [0.0, 500.0][:n])
    return f, U


@pytest.mark.parametrize("method", ["numba", "numpy"])
def test_steady_uniform_wind_only_drifts_the_track(method):
    (a, U), (b, _) = _trimmed(method=method), _trimmed(method=method)
    X0, T0, s0 = a.state(), a.thrust_n(), a.surfaces_rad()
    W = np.array([[12.0, -7.0, 0.0], [-3.0, 9.0, 0.0]])  # horizontal: a vertical wind would move
    #   the aircraft through the density gradient, changing the airspeed dynamics (correctly)
    a.set_wind(W, np.zeros((2, 3)), np.zeros((2, 3)), mean_mps=W)
    a.set_state(X0, thrust_n=T0, surfaces_rad=s0)  # the trim, air-relative, in the wind
    steps = 1200 if method == "numba" else 240  # 10 s (2 s on the slow numpy reference)
    a.step(U, steps)
    b.step(U, steps)  # still air
    Xa, Xb = a.state(), b.state()
    cols = [c for c in range(12) if c not in (S.x, S.y, S.h)]
    np.testing.assert_allclose(Xa[:, cols], Xb[:, cols], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Xa[:, S.x:S.h + 1] - Xb[:, S.x:S.h + 1], W * steps * DT, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a.ground_velocity_mps(), b.ground_velocity_mps() + W, rtol=0, atol=1e-9)


def test_wind_acceleration_changes_airspeed_at_the_predicted_rate():
    """Level flight heading north, a growing headwind Ẇ = (-0.5, 0, 0) m/s²: V̇ = -x_w · R_bn Ẇ
    = 0.5 cos γ on top of the trim's V̇ = 0; after 0.2 s, ΔV = 0.1 m/s within 3 %."""
    f, U = _trimmed(1)
    X = f.state()
    A = np.array([[-0.5, 0.0, 0.0]])
    Xd = derivatives(0.0, X, f.thrust_n(), f.surfaces_rad(), P, K, wind_accel_mps2=A)
    Xd0 = derivatives(0.0, X, f.thrust_n(), f.surfaces_rad(), P, K)
    xw, yw, zw = wind_axes_in_body(X[:, S.alpha], X[:, S.beta])
    ab = np.einsum("nji,nj->ni", body_to_ned(X[:, S.phi], X[:, S.theta], X[:, S.psi]), [[-0.5, 0.0, 0.0]])
    assert Xd[0, S.V] - Xd0[0, S.V] == pytest.approx(-float(np.sum(ab * xw)), rel=1e-12)
    # wings level, β = 0, heading north: x_w · R_bn Ẇ = -0.5 cos(θ - α), i.e. V̇ = 0.5 cos γ
    assert Xd[0, S.V] - Xd0[0, S.V] == pytest.approx(0.5 * np.cos(X[0, S.theta] - X[0, S.alpha]), rel=1e-9)
    V0 = X[0, S.V]
    f.set_wind(np.zeros((1, 3)), A, np.zeros((1, 3)))
    f.step(U, 24)
    assert f.state()[0, S.V] - V0 == pytest.approx(0.1, rel=0.03)
    assert f.wind_mps()[0, 0] == pytest.approx(-0.1, rel=1e-12)  # W(t) = W + Ẇ t


def test_rotational_gust_gives_the_damping_moment():
    """q_g: Δq̇ = c7 ΔM with ΔM = -q̄ S c̄ k Cm_q (c̄ / 2V) q_g (plus the reference-point
    transfer of the CL_q lift); p_g: Δṗ, Δṙ from Cl_p, Cn_p (and CY_p's side force)."""
    f, U = _trimmed(1)
    X, T, s = f.state(), f.thrust_n(), f.surfaces_rad()
    ad, c = P.aero, P.c
    qbar, _, _ = flight_condition(X, P)
    qS = float(qbar[0] * P.wing_area_m2)
    V = X[0, S.V]
    k = aero_scale_vector(K)
    base = derivatives(0.0, X, T, s, P, K)
    xw, yw, zw = (v[0] for v in wind_axes_in_body(X[:, S.alpha], X[:, S.beta]))
    qg = 0.05
    d = derivatives(0.0, X, T, s, P, K, gust_rates_rps=np.array([[0.0, qg, 0.0]])) - base
    dM = -qS * P.chord_m * k[4] * ad.Cm_q * P.chord_m / (2 * V) * qg
    dF = -(-qS * k[2] * ad.CL_q * P.chord_m / (2 * V) * qg) * zw  # lift change, along -z_w
    dM_total = np.array([0.0, dM, 0.0]) + np.cross(ad.aero_ref_offset_m, dF)
    J = np.array([[c[2], 0, c[3]], [0, c[6], 0], [c[3], 0, c[8]]])
    np.testing.assert_allclose(d[0, S.p:S.r + 1], J @ dM_total, rtol=1e-9, atol=1e-12)
    assert d[0, S.q] == pytest.approx(c[6] * dM, rel=0.02)
    pg = 0.1
    d = derivatives(0.0, X, T, s, P, K, gust_rates_rps=np.array([[pg, 0.0, 0.0]])) - base
    hb = P.span_m / (2 * V)
    dL = -qS * P.span_m * k[3] * ad.Cl_p * hb * pg
    dN = -qS * P.span_m * k[5] * ad.Cn_p * hb * pg
    dY = -qS * k[1] * ad.CY_p * hb * pg * yw
    dM_total = np.array([dL, 0.0, dN]) + np.cross(ad.aero_ref_offset_m, dY)
    np.testing.assert_allclose(d[0, S.p:S.r + 1], J @ dM_total, rtol=1e-9, atol=1e-12)
    assert abs(d[0, S.p]) > 0.1 * pg  # a real effect (Cl_p damping), not a zero


def test_wind_jump_keeps_the_ground_velocity():
    f, U = _trimmed(2)
    g0 = f.ground_velocity_mps()
    W = np.array([[10.0, 0.0, 0.0], [0.0, 5.0, -2.0]])
    f.set_wind(W, np.zeros((2, 3)), np.zeros((2, 3)))
    np.testing.assert_allclose(f.ground_velocity_mps(), g0, rtol=0, atol=1e-9)
    assert f.state()[0, S.V] == pytest.approx(140.0, abs=0.02)  # a 10 m/s tailwind step


def test_zero_wind_is_bit_identical_to_still_air():
    (a, U), (b, _) = _trimmed(), _trimmed()
    a.set_wind(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    a.step(U, 240)
    b.step(U, 240)
    np.testing.assert_array_equal(a.state(), b.state())
    np.testing.assert_array_equal(a.angular_accel_rps2(), b.angular_accel_rps2())


def test_kernel_step_equals_reference_step_in_wind():
    (a, U), (b, _) = _trimmed(method="numba"), _trimmed(method="numpy")
    rng = np.random.default_rng(8)
    for _ in range(6):
        W, A, R = rng.normal(0, 3, (2, 3)), rng.normal(0, 1, (2, 3)), rng.normal(0, 0.02, (2, 3))
        for f in (a, b):
            f.set_wind(W, A, R)
            f.step(U, 5)
    assert_rel(a.state(), b.state(), rtol=1e-10)
    assert_rel(a.angular_accel_rps2(), b.angular_accel_rps2(), rtol=1e-9)
