"""The engine map's numba twins (aircraft.engine_kernel) and the inner loop's model terms
equal their numpy references (aircraft.engine, aircraft.dynamics.model_terms) to 1e-12."""
import numpy as np
import pytest

from aircraft import inner_loop as il
from aircraft.engine import throttle_for_thrust, thrust_limits_n, thrust_n
from aircraft.engine_kernel import throttle_for_thrust_kernel, thrust_limits_n_kernel
from aircraft.packed_params import pack_params
from aircraft.params import load_aircraft
from aircraft.state import S

from conftest import call_kernel


def throttle_for_thrust_numba(T, V, h, pk):
    return call_kernel(throttle_for_thrust_kernel, (T, V, h, pk), T.size)

P = load_aircraft("a4")


def test_throttle_kernel_equals_numpy_inside_and_outside_the_map():
    rng = np.random.default_rng(3)
    n = 400
    e = P.engine
    # Speeds/altitudes also beyond the table edges (clamped in both implementations).
    V = rng.uniform(e.speed_table_mps[0] - 30.0, e.speed_table_mps[-1] + 30.0, n)
    h = rng.uniform(e.altitude_table_m[0] - 500.0, e.altitude_table_m[-1] + 500.0, n)
    lo, hi = thrust_limits_n(V, h, P)
    T = rng.uniform(lo - 2000.0, hi + 2000.0)  # about 10 % of the demands outside [T_min, T_max]
    pk = pack_params(P, 1.0)
    ref = throttle_for_thrust(T, V, h, P)
    got = throttle_for_thrust_numba(T, V, h, pk)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert np.any(got == e.throttle_min) and np.any(got == e.throttle_max)  # both clamps exercised
    # Second property: inside the map it inverts the thrust map.
    inside = (T > lo) & (T < hi)
    np.testing.assert_allclose(thrust_n(got[inside], V[inside], h[inside], P), T[inside], rtol=1e-10)


def test_throttle_kernel_is_independent_of_the_aero_scale():
    rng = np.random.default_rng(4)
    V, h = rng.uniform(120, 180, 50), rng.uniform(2000, 4000, 50)
    T = rng.uniform(5e3, 30e3, 50)
    a = throttle_for_thrust_numba(T, V, h, pack_params(P, 1.0))
    b = throttle_for_thrust_numba(T, V, h, pack_params(P, 1.5))
    np.testing.assert_array_equal(a, b)


def test_thrust_limits_kernel_is_bitwise_numpy():
    rng = np.random.default_rng(5)
    V, h = rng.uniform(80, 220, 60), rng.uniform(1000, 5000, 60)
    lo, hi = call_kernel(thrust_limits_n_kernel, (V, h, pack_params(P)), 60, 60)
    lo_r, hi_r = thrust_limits_n(V, h, P)
    np.testing.assert_array_equal(lo, lo_r)
    np.testing.assert_array_equal(hi, hi_r)


@pytest.mark.parametrize("seed", [0, 1])
def test_inner_loop_model_terms_kernel_equals_numpy(seed):
    rng = np.random.default_rng(seed)
    n = 30
    loop = il.InnerLoop(n, P, 1 / 40)
    ref_loop = il.InnerLoop(n, P, 1 / 40, method="numpy")
    X = np.zeros((n, 12))
    X[:, S.V] = rng.uniform(125, 175, n)
    X[:, S.alpha] = rng.uniform(-0.02, 0.1, n)
    X[:, S.beta] = rng.normal(scale=0.02, size=n)
    X[:, S.p:S.r + 1] = rng.normal(scale=0.2, size=(n, 3))
    X[:, S.phi] = rng.uniform(-0.8, 0.8, n)
    X[:, S.theta] = rng.uniform(-0.2, 0.3, n)
    X[:, S.psi] = rng.uniform(-3, 3, n)
    X[:, S.h] = rng.uniform(2000, 4000, n)
    trim = np.column_stack([rng.uniform(0.3, 0.7, n), rng.normal(scale=0.05, size=(n, 3))])
    loop.reset(X, trim)  # sets the controller's thrust and surfaces the terms depend on
    ref_loop.reset(X, trim)
    assert np.all(loop.thrust_demand_n[:, 1] > 0)
    got = loop.model_terms(X)
    ref = ref_loop.model_terms(X)
    for name, a, b in zip(("f", "G", "D", "g_xa", "T_min", "T_max"), got, ref):
        assert a.shape == b.shape, name
        scale = max(np.max(np.abs(b)), 1e-300)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale, err_msg=name)
    # The surfaces enter the drag: a loop with other surfaces must give another D.
    other = il.InnerLoop(n, P, 1 / 40)
    other.reset(X, trim + np.array([0.0, 0.1, 0.1, 0.1]))
    assert np.all(other.model_terms(X)[2] != got[2])
