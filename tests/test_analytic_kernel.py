"""numba kernels of the analytic model (aircraft.analytic_kernel) against the numpy reference."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aircraft import analytic_kernel as ak
from aircraft.analytic_fdm import AnalyticFleet
from aircraft.dynamics import derivatives, rate_model, speed_terms
from aircraft.engine import thrust_limits_n, thrust_n
from aircraft.fdm import FDMError
from aircraft.params import load_aircraft
from aircraft.state import S

P = load_aircraft()
P_IXZ = dataclasses.replace(P, Ixz_kgm2=1500.0)  # the A4 has Ixz = 0: exercise c2, c4, c6 too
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


def assert_rel(got, ref, rtol=RTOL):
    """|got - ref| <= rtol |ref| element-wise (atol only at the float64 floor, 1e-300)."""
    err = np.abs(got - ref)
    bound = rtol * np.abs(ref) + 1e-300
    worst = np.unravel_index(np.argmax(err / bound), err.shape)
    assert np.all(err <= bound), f"at {worst}: got {got[worst]!r}, ref {ref[worst]!r}"


@pytest.mark.parametrize("params", [P, P_IXZ], ids=["a4", "a4_ixz"])
@pytest.mark.parametrize("scale", SCALES, ids=["k1", "k1.5", "k_axes"])
def test_derivative_equals_numpy_eq1(params, scale):
    X, T, u, w1, md = envelope_samples(np.random.default_rng(10), 250)
    pk = ak.pack_params(params, scale)
    ref = derivatives(0.0, X, T, u, params, scale, w1, md)
    got = ak.derivatives_packed(X, T, u, pk, w1, md)
    assert_rel(got, ref)
    # Without disturbances (the reference's None) too.
    assert_rel(ak.derivatives_packed(X, T, u, pk), derivatives(0.0, X, T, u, params, scale))


@pytest.mark.parametrize("scale", SCALES, ids=["k1", "k1.5", "k_axes"])
def test_rate_model_and_speed_terms_kernels_equal_numpy(scale):
    X, T, u, _, _ = envelope_samples(np.random.default_rng(11), 250)
    pk = ak.pack_params(P_IXZ, scale)
    f, G = rate_model(X, P_IXZ, scale, thrust_n=T)
    fk, Gk = ak.rate_model_packed(X, pk, T)
    assert_rel(fk, f)
    assert_rel(Gk, G)
    f0, G0 = rate_model(X, P_IXZ, scale)  # thrust None = zero thrust
    fk0, Gk0 = ak.rate_model_packed(X, pk)
    assert_rel(fk0, f0)
    assert_rel(Gk0, G0)
    # Second property: the kernel's affine model reproduces the kernel's own eq. (1).
    pqr = ak.derivatives_packed(X, T, u, pk)[:, S.p:S.r + 1]
    np.testing.assert_allclose(fk + np.einsum("nij,nj->ni", Gk, u), pqr, rtol=1e-11, atol=1e-11)
    for surf in (u, None):
        D, g = speed_terms(X, P_IXZ, scale, surfaces_rad=surf)
        Dk, gk = ak.speed_terms_packed(X, pk, surfaces_rad=surf)
        assert_rel(Dk, D)
        assert_rel(gk, g)


def test_model_terms_kernel_matches_the_three_references():
    X, T, u, _, _ = envelope_samples(np.random.default_rng(12), 200)
    pk = ak.pack_params(P, 1.0)
    n = X.shape[0]
    f, G, D, g, tmin, tmax = (np.empty((n, 3)), np.empty((n, 3, 3)), np.empty(n), np.empty(n),
                              np.empty(n), np.empty(n))
    ak.model_terms_kernel(X, T, u, pk, f, G, D, g, tmin, tmax)
    fr, Gr = rate_model(X, P, 1.0, thrust_n=T)
    Dr, gr = speed_terms(X, P, 1.0, surfaces_rad=u)
    lo, hi = thrust_limits_n(X[:, S.V], X[:, S.h], P)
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
    thr[31:35], V[35:39], h[39:43] = [0.0, 1.0, -1.0, 2.0], [110.0, 190.0, 0.0, 1e3], [2000.0, 4000.0, -1e3, 2e4]
    pk = ak.pack_params(P)
    got = ak.thrust_packed(thr, V, h, pk)
    np.testing.assert_array_equal(got, thrust_n(thr, V, h, P))
    # Clamping is real: beyond the table the thrust equals the edge value.
    edge = ak.thrust_packed([1.0, 1.0], [190.0, 500.0], [4000.0, 9000.0], pk)
    assert edge[0] == edge[1] == e.thrust_table_n[-1, -1, -1]


def test_alpha_tables_kernel_is_np_interp_including_clamping():
    ad = P.aero
    alpha = np.concatenate([np.random.default_rng(14).uniform(-0.5, 0.7, 300), ad.alpha_table_rad,
                            [-10.0, 10.0, ad.alpha_table_rad[0], ad.alpha_table_rad[-1]]])
    pk = ak.pack_params(P)
    CL, CD0 = np.empty_like(alpha), np.empty_like(alpha)
    ak.alpha_tables_kernel(alpha, pk, CL, CD0)
    np.testing.assert_array_equal(CL, np.interp(alpha, ad.alpha_table_rad, ad.CL_alpha_table))
    np.testing.assert_array_equal(CD0, np.interp(alpha, ad.alpha_table_rad, ad.CD0_alpha_table))
    assert CL[-4] == ad.CL_alpha_table[0] and CL[-3] == ad.CL_alpha_table[-1]


def _twin_fleets(n, scale, seed):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(130, 170, n), rng.uniform(0.0, 0.08, n), rng.uniform(-0.03, 0.03, n),
                         rng.uniform(-0.2, 0.2, (n, 3)), rng.uniform(-0.6, 0.6, n), rng.uniform(-0.2, 0.2, n),
                         rng.uniform(-3, 3, n), rng.uniform(-1e3, 1e3, (n, 2)), rng.uniform(2500, 3500, n)])
    U = np.column_stack([rng.uniform(0.2, 0.9, n), rng.uniform(-0.2, 0.1, n),
                         rng.uniform(-0.5, 0.5, (n, 2))])  # some beyond the travel limits
    T0 = rng.uniform(5e3, 1e4, n)
    s0 = rng.uniform(-0.05, 0.05, (n, 3))
    w1 = rng.normal(0, 0.01, (n, 3))
    md = rng.normal(0, 300, (n, 3))
    fleets = []
    for use_kernel in (True, False):
        f = AnalyticFleet(n, DT, aero_scale=scale, use_kernel=use_kernel)
        f.set_state(X, thrust_n=T0, surfaces_rad=s0)
        f.set_kinematic_disturbance(w1)
        f.set_disturbance_moment(md)
        fleets.append(f)
    return fleets, U


@pytest.mark.parametrize("scale", SCALES, ids=["k1", "k1.5", "k_axes"])
def test_kernel_fleet_step_equals_numpy_reference(scale):
    (fk, fr), U = _twin_fleets(6, scale, 20)
    np.testing.assert_allclose(fk.angular_accel_rps2(), fr.angular_accel_rps2(), rtol=RTOL, atol=0)
    fk.step(U, 1)
    fr.step(U, 1)
    assert_rel(fk.state(), fr.state())  # one step: the RK4 step itself
    fk.step(U, 24)  # then 0.2 s: actuators saturate and the lag moves
    fr.step(U, 24)
    assert fk.tick == fr.tick == 25
    assert_rel(fk.state(), fr.state(), rtol=1e-11)  # rounding grows slowly over 25 steps
    assert_rel(fk.thrust_n(), fr.thrust_n(), rtol=1e-11)
    np.testing.assert_array_equal(fk.surfaces_rad(), fr.surfaces_rad())  # exact arithmetic only
    assert_rel(fk.angular_accel_rps2(), fr.angular_accel_rps2(), rtol=1e-10)


def test_kernel_failure_is_the_reference_failure():
    """Stall on aircraft 2: same FDMError text, tick, and the last good state kept."""
    errors, states, ticks = [], [], []
    for use_kernel in (True, False):
        f = AnalyticFleet(2, DT, use_kernel=use_kernel)
        U = f.reset(150.0, 3000.0, 0.0, 0.0, [0.0, 300.0])
        U[1, 1] = -0.35
        with pytest.raises(FDMError) as ei:
            f.step(U, 600)
        errors.append((str(ei.value), ei.value.aircraft, ei.value.t_s))
        states.append(f.state())
        ticks.append(f.tick)
    assert errors[0] == errors[1] and errors[0][1] == 2
    assert ticks[0] == ticks[1] and ticks[0] > 1
    np.testing.assert_allclose(states[0], states[1], rtol=1e-9)
    assert np.abs(states[0][1, S.alpha]) <= P.aero.alpha_max_rad  # the bad state was not kept


def test_kernel_bad_controls_change_nothing_and_name_value():
    f = AnalyticFleet(2, DT)
    U = f.reset(150.0, 3000.0, 0.0, 0.0, [0.0, 300.0])
    X0, T0, s0 = f.state(), f.thrust_n(), f.surfaces_rad()
    U[1, 2] = np.inf
    with pytest.raises(ValueError, match=r"aircraft 2 column 2 is .*inf"):
        f.step(U, 5)
    np.testing.assert_array_equal(f.state(), X0)
    np.testing.assert_array_equal(f.thrust_n(), T0)
    np.testing.assert_array_equal(f.surfaces_rad(), s0)
    assert f.tick == 0
    # A broadcast (4,) command and a Fortran-ordered array take the checked slow path.
    g = AnalyticFleet(2, DT)
    g.reset(150.0, 3000.0, 0.0, 0.0, [0.0, 300.0])
    g.step(np.asfortranarray(np.tile(U[0], (2, 1))), 3)
    h = AnalyticFleet(2, DT)
    h.reset(150.0, 3000.0, 0.0, 0.0, [0.0, 300.0])
    h.step(U[0], 3)
    np.testing.assert_array_equal(g.state(), h.state())


def test_pack_params_layout_roundtrip():
    pk = ak.pack_params(P_IXZ, SCALES[2])
    assert pk[ak.I_MASS] == P_IXZ.mass_kg
    np.testing.assert_array_equal(pk[ak.I_C:ak.I_C + 9], P_IXZ.c)
    np.testing.assert_array_equal(pk[ak.I_K:ak.I_K + 6], [1.2, 0.9, 0.8, 1.1, 1.7, 1.3])
    e = P_IXZ.engine
    off, n_t, n_v = int(pk[ak.I_OFF_THRUST]), int(pk[ak.I_N_THR]), int(pk[ak.I_N_SPD])
    ih, iv, it = 3, 2, 7
    assert pk[off + (ih * n_v + iv) * n_t + it] == e.thrust_table_n[ih, iv, it]
    assert pk.size == off + e.thrust_table_n.size
    with pytest.raises(ValueError, match="thrust"):
        ak.pack_params(P, {"thrust": 2.0})


def test_each_kernel_compiles_one_signature_only():
    """Fortran-ordered, read-only and broadcast inputs are normalised before the kernel, so
    the first-call JIT cost is paid once (one compiled variant per kernel)."""
    f = AnalyticFleet(2, DT)
    U = f.reset(150.0, 3000.0, 0.0, 0.0, [0.0, 300.0])
    ro = U.copy()
    ro.setflags(write=False)
    for controls in (U, np.asfortranarray(U), ro, U[0]):
        f.step(controls, 2)
    f.set_kinematic_disturbance(np.asfortranarray(np.ones((2, 3)) * 1e-3))
    f.set_disturbance_moment(np.ones(3))
    f.step(U, 2)
    ak.derivatives_packed(np.asfortranarray(f.state()), f.thrust_n(), f.surfaces_rad(), ak.pack_params(P))
    assert len(ak.fleet_step_kernel.signatures) == 1
    assert len(ak.derivatives_kernel.signatures) == 1
