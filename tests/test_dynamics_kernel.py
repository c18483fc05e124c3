"""The numba twins of the analytic model (aircraft.dynamics_kernel, aero_kernel, engine_kernel)
equal their numpy references (aircraft.dynamics, aero, engine) to 1e-12 relative over and beyond
the envelope, and the packed parameter layout holds what it declares."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aircraft import packed_params as pp
from aircraft.aero import alpha_tables
from aircraft.aero_kernel import alpha_tables_kernel
from aircraft.dynamics import derivatives, model_terms, rate_model, speed_terms
from aircraft.dynamics_kernel import (
    derivatives_kernel,
    model_terms_kernel,
    rate_model_kernel,
    speed_terms_kernel,
)
from aircraft.engine import thrust_n
from aircraft.engine_kernel import thrust_n_kernel
from aircraft.params import load_aircraft
from aircraft.state import S

from conftest import call_kernel, rows

P = load_aircraft()
P_IXZ = dataclasses.replace(P, Ixz_kgm2=1500.0)  # the A4 has Ixz = 0: exercise c2, c4, c6 too
P_T38 = load_aircraft("t38")  # the optional Cl_beta_alpha term (docs/aircraft.md)
DT = 1.0 / 120.0
SCALES = [1.0, 1.5, {"drag": 1.2, "side": 0.9, "lift": 0.8, "roll": 1.1, "pitch": 1.7, "yaw": 1.3}]
RTOL = 1e-12


def envelope_samples(rng, n):
    """States, thrust, surfaces and disturbances spanning (and leaving) the model's tables:
    V 90-220 m/s (speed table 110-190), α -0.3..0.5 (table -0.2..0.45), h 0-14 km
    (engine table 2-4 km; ISA tropopause at 11 km), all attitudes."""
    X = np.column_stack([
        rng.uniform(90, 220, n), rng.uniform(-0.3, 0.5, n), rng.uniform(-0.2, 0.2, n),
        rng.uniform(-1.0, 1.0, (n, 3)), rng.uniform(-1.3, 1.3, n), rng.uniform(-1.2, 1.2, n),
        rng.uniform(-np.pi, np.pi, n), rng.uniform(-1e4, 1e4, (n, 2)), rng.uniform(0, 14000, n)])
    T = rng.uniform(0, 4e4, n)
    u = rng.uniform(-0.4, 0.4, (n, 3))
    w1 = rng.normal(0, 0.05, (n, 3))
    md = rng.normal(0, 2e3, (n, 3))
    return X, T, u, w1, md


def derivatives_by(method, X, T, u, params, scale, w1=None, md=None, W=None, A=None, R=None):
    """dynamics.derivatives (numpy) or its kernel, called alike."""
    if method == "numpy":
        return derivatives(0.0, X, T, u, params, scale, w1, md, W, A, R)
    n = X.shape[0]
    return call_kernel(derivatives_kernel, (rows(X, n, 12), rows(T, n), rows(u, n, 3), rows(w1, n, 3),
                                            rows(md, n, 3), rows(W, n, 3), rows(A, n, 3), rows(R, n, 3),
                                            pp.pack_params(params, scale)), (n, 12))


def rate_model_by(method, X, params, scale, T=None):
    if method == "numpy":
        return rate_model(X, params, scale, thrust_n=T)
    n = X.shape[0]
    return call_kernel(rate_model_kernel, (rows(X, n, 12), rows(T, n), pp.pack_params(params, scale)),
                       (n, 3), (n, 3, 3))


def speed_terms_by(method, X, params, scale, u=None):
    if method == "numpy":
        return speed_terms(X, params, scale, surfaces_rad=u)
    n = X.shape[0]
    return call_kernel(speed_terms_kernel, (rows(X, n, 12), rows(u, n, 3), pp.pack_params(params, scale)),
                       (n,), (n,))


def assert_rel(got, ref, rtol=RTOL):
    """|got - ref| <= rtol |ref| element-wise (atol only at the float64 floor, 1e-300)."""
    err = np.abs(got - ref)
    bound = rtol * np.abs(ref) + 1e-300
    worst = np.unravel_index(np.argmax(err / bound), err.shape)
    assert np.all(err <= bound), f"at {worst}: got {got[worst]!r}, ref {ref[worst]!r}"


@pytest.mark.parametrize("params", [P, P_IXZ, P_T38], ids=["a4", "a4_ixz", "t38"])
@pytest.mark.parametrize("scale", SCALES, ids=["k1", "k1.5", "k_axes"])
def test_derivative_equals_numpy_eq1(params, scale):
    X, T, u, w1, md = envelope_samples(np.random.default_rng(10), 250)
    ref = derivatives_by("numpy", X, T, u, params, scale, w1, md)
    got = derivatives_by("numba", X, T, u, params, scale, w1, md)
    assert_rel(got, ref)
    # Without disturbances (the reference's None) too.
    assert_rel(derivatives_by("numba", X, T, u, params, scale),
               derivatives_by("numpy", X, T, u, params, scale))


@pytest.mark.parametrize("scale", SCALES, ids=["k1", "k1.5", "k_axes"])
def test_rate_model_and_speed_terms_kernels_equal_numpy(scale):
    X, T, u, _, _ = envelope_samples(np.random.default_rng(11), 250)
    f, G = rate_model_by("numpy", X, P_IXZ, scale, T)
    fk, Gk = rate_model_by("numba", X, P_IXZ, scale, T)
    assert_rel(fk, f)
    assert_rel(Gk, G)
    f0, G0 = rate_model_by("numpy", X, P_IXZ, scale)  # thrust None = zero thrust
    fk0, Gk0 = rate_model_by("numba", X, P_IXZ, scale)
    assert_rel(fk0, f0)
    assert_rel(Gk0, G0)
    # Second property: the kernel's affine model reproduces the kernel's own eq. (1).
    pqr = derivatives_by("numba", X, T, u, P_IXZ, scale)[:, S.p:S.r + 1]
    np.testing.assert_allclose(fk + np.einsum("nij,nj->ni", Gk, u), pqr, rtol=1e-11, atol=1e-11)
    for surf in (u, None):
        D, g = speed_terms_by("numpy", X, P_IXZ, scale, surf)
        Dk, gk = speed_terms_by("numba", X, P_IXZ, scale, surf)
        assert_rel(Dk, D)
        assert_rel(gk, g)


def test_model_terms_kernel_equals_numpy():
    X, T, u, _, _ = envelope_samples(np.random.default_rng(12), 200)
    pk = pp.pack_params(P, 1.0)
    n = X.shape[0]
    f, G, D, g, tmin, tmax = call_kernel(model_terms_kernel, (X, T, u, pk), (n, 3), (n, 3, 3), n, n, n, n)
    fr, Gr, Dr, gr, lo, hi = model_terms(X, P, 1.0, thrust_n=T, surfaces_rad=u)
    assert_rel(f, fr)
    assert_rel(G, Gr)
    assert_rel(D, Dr)
    assert_rel(g, gr)
    np.testing.assert_array_equal(tmin, lo)
    np.testing.assert_array_equal(tmax, hi)


def test_engine_map_kernel_is_bitwise_numpy_including_clamping():
    rng = np.random.default_rng(13)
    e = P.engine
    n = 400
    thr = rng.uniform(-0.3, 1.3, n)
    V = rng.uniform(60, 260, n)
    h = rng.uniform(-500, 8000, n)
    # exactly on breakpoints and on / beyond every edge
    thr[:21] = e.throttle_table
    V[21:26] = e.speed_table_mps
    h[26:31] = e.altitude_table_m
    thr[31:35] = [0.0, 1.0, -1.0, 2.0]
    V[35:39] = [110.0, 190.0, 0.0, 1e3]
    h[39:43] = [2000.0, 4000.0, -1e3, 2e4]
    pk = pp.pack_params(P)
    got = call_kernel(thrust_n_kernel, (thr, V, h, pk), n)
    np.testing.assert_array_equal(got, thrust_n(thr, V, h, P))
    # Clamping is real: beyond the table the thrust equals the edge value.
    edge = call_kernel(thrust_n_kernel, (np.array([1.0, 1.0]), np.array([190.0, 500.0]),
                                         np.array([4000.0, 9000.0]), pk), 2)
    assert edge[0] == edge[1] == e.thrust_table_n[-1, -1, -1]


def test_alpha_tables_kernel_is_np_interp_including_clamping():
    ad = P.aero
    alpha = np.concatenate([np.random.default_rng(14).uniform(-0.5, 0.7, 300), ad.alpha_table_rad,
                            [-10.0, 10.0, ad.alpha_table_rad[0], ad.alpha_table_rad[-1]]])
    pk = pp.pack_params(P)
    CL, CD0 = call_kernel(alpha_tables_kernel, (alpha, pk), alpha.size, alpha.size)
    CLr, CD0r = alpha_tables(alpha, P)
    np.testing.assert_array_equal(CL, CLr)
    np.testing.assert_array_equal(CD0, CD0r)
    np.testing.assert_array_equal(CL, np.interp(alpha, ad.alpha_table_rad, ad.CL_alpha_table))
    assert CL[-4] == ad.CL_alpha_table[0] and CL[-3] == ad.CL_alpha_table[-1]


def test_pack_params_layout_roundtrip():
    pk = pp.pack_params(P_IXZ, SCALES[2])
    assert pk[pp.I_MASS] == P_IXZ.mass_kg
    np.testing.assert_array_equal(pk[pp.PACKED.slice("c")], P_IXZ.c)
    np.testing.assert_array_equal(pk[pp.PACKED.slice("aero_k")], [1.2, 0.9, 0.8, 1.1, 1.7, 1.3])
    for name in pp.AERO_SCALARS:  # every scalar derivative where the layout declares it
        assert pk[getattr(pp.PACKED, name)] == getattr(P_IXZ.aero, name), name
    assert len(set(pp.PACKED.names)) == len(pp.PACKED.names)
    e = P_IXZ.engine
    off, n_t, n_v = int(pk[pp.I_OFF_THRUST]), int(pk[pp.I_N_THR]), int(pk[pp.I_N_SPD])
    ih, iv, it = 3, 2, 7
    assert pk[off + (ih * n_v + iv) * n_t + it] == e.thrust_table_n[ih, iv, it]
    assert pk.size == off + e.thrust_table_n.size
    with pytest.raises(ValueError, match="thrust"):
        pp.pack_params(P, {"thrust": 2.0})
