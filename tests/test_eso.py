"""The Section-2.2 ESO: fal, the numba kernel against numpy, disturbance estimation on a
synthetic plant with known f and G, and input checking."""
import numpy as np
import pytest

from aircraft.attitude import euler_rate_matrix
from aircraft.disturbance import W1_AMPLITUDE_RPS, DisturbanceConfig
from aircraft.eso import (
    FAL_DELTA,
    ExtendedStateObserver,
    effective_eta,
    eso_step,
    eso_step_kernel,
    fal,
    substeps_for,
)


def test_fal_continuous_odd_and_slope():
    d = 0.01
    for mu in (0.25, 0.5, 1.0):
        # continuity at the edge of the linear zone, from both sides
        assert fal(d * (1 - 1e-12), mu, d) == pytest.approx(d ** mu, rel=1e-9)
        assert fal(d * (1 + 1e-12), mu, d) == pytest.approx(d ** mu, rel=1e-9)
        # slope inside the zone is delta^(mu-1); outside it is the power law
        e = np.array([1e-5, 3e-3])
        np.testing.assert_allclose(fal(e, mu, d), e * d ** (mu - 1.0), rtol=1e-13)
        np.testing.assert_allclose(fal(np.array([0.2, 2.0]), mu, d), np.array([0.2, 2.0]) ** mu, rtol=1e-13)
        x = np.linspace(-0.1, 0.1, 2001)
        y = fal(x, mu, d)
        np.testing.assert_array_equal(y, -fal(-x, mu, d))
        assert np.all(np.diff(y) > 0)  # monotone
    assert fal(0.0, 0.5, d) == 0.0
    with pytest.raises(ValueError, match="delta"):
        fal(1.0, 0.5, 0.0)


def test_kernel_equals_numpy_reference():
    rng = np.random.default_rng(7)
    n = 6
    z = rng.normal(scale=0.05, size=(4, n, 3))
    x1 = rng.normal(scale=0.3, size=(n, 3))
    x2 = rng.normal(scale=0.2, size=(n, 3))
    g = euler_rate_matrix(x1[:, 0], x1[:, 1])
    b = rng.normal(size=(n, 3))
    eta = effective_eta((1, 1, 1, 1), 2.0)
    mu = np.array([0.5, 0.5, 0.25, 0.25])
    ref = eso_step(z, 1 / 60, 3, x1, x2, g, b, eta, mu, FAL_DELTA)
    zk = z.copy()
    eso_step_kernel(zk, 1 / 60, 3, x1, x2, g, b, eta, mu, FAL_DELTA)
    np.testing.assert_allclose(zk, ref, rtol=1e-12, atol=1e-15)
    assert not np.allclose(ref, z)  # it moved


def test_substeps_keep_euler_stable():
    eta = effective_eta((1, 1, 1, 1), 5.0)
    mu = (0.5, 0.5, 0.25, 0.25)
    assert substeps_for(1 / 60, eta, mu, 0.01) >= 2
    assert substeps_for(1 / 60, effective_eta((1, 1, 1, 1), 1.0), mu, 0.01) == 1
    assert substeps_for(1 / 60, eta, mu, 0.001) > substeps_for(1 / 60, eta, mu, 0.01)


def _synthetic_run(scale, sensor_on, T=24.0, dtc=1 / 60):
    """Attitude/rate plant with f = -0.5 x2, G = I, known w1 (Section 4) and constant w2.

    Integrated with a fine Euler step; the ESO runs at the control rate on the measured
    (sensor-disturbed) rates. Returns times and estimation errors of z3 against the w1 the
    observer can see: w1 - g(x1) d_sensor (since x1_dot = g (x2_meas - d) + w1), and of
    z4 against w2 + d_sensor_dot - 0.5 ... (here: w2 - f(x2_meas) + f(x2) + d_dot).
    """
    dist = DisturbanceConfig(sensor_on=sensor_on)
    x1 = np.array([[0.1, 0.05, 0.3]])
    x2 = np.zeros((1, 3))
    eso = ExtendedStateObserver(1, bandwidth_scale=scale)
    eso.reset(x1, x2 + dist.rate_sensor_rps(0.0))
    w2 = np.array([[0.1, -0.05, 0.02]])
    G = np.eye(3)[None]
    sub = 8
    h = dtc / sub
    ts, e3, e4 = [], [], []
    for k in range(int(round(T / dtc))):
        tc = k * dtc
        u = 0.2 * np.array([[np.sin(0.7 * tc), np.cos(0.5 * tc), 0.3 * np.sin(tc)]])
        for j in range(sub):
            g = euler_rate_matrix(x1[:, 0], x1[:, 1])
            x1d = np.einsum("nij,nj->ni", g, x2) + dist.w1_rps(tc + j * h)
            x2d = -0.5 * x2 + u + w2
            x1, x2 = x1 + h * x1d, x2 + h * x2d
        t = (k + 1) * dtc
        g = euler_rate_matrix(x1[:, 0], x1[:, 1])
        d = dist.rate_sensor_rps(t)
        x2m = x2 + d
        eso.update(dtc, x1, x2m, g, -0.5 * x2m, G, u)
        w1_seen = dist.w1_rps(t) - g[0] @ d
        w2_seen = w2[0] + 0.5 * d + dist.rate_sensor_rate_rps2(t)
        ts.append(t)
        e3.append(eso.w1_hat[0] - w1_seen)
        e4.append(eso.w2_hat[0] - w2_seen)
    return np.array(ts), np.array(e3), np.array(e4)


@pytest.mark.parametrize("scale, bound, bound_w2", [(1.0, 0.95, 0.08), (3.0, 0.35, 0.03)])
def test_eso_tracks_w1_on_synthetic_plant(scale, bound, bound_w2):
    # Measured (all disturbances, 60 Hz): RMS of z3 - w1_seen over t > 12 s is 0.85 A at the
    # paper's gains (too slow for the pi rad/s sensor-induced part) and 0.26 A at bandwidth
    # scale 3 (A = 2 deg/s; w1_seen itself has RMS ~ A); asserted with margin.
    t, e3, e4 = _synthetic_run(scale, sensor_on=True)
    late = t > 12.0
    rms = np.sqrt(np.mean(e3[late] ** 2, axis=0))
    assert np.all(rms < bound * W1_AMPLITUDE_RPS), rms / W1_AMPLITUDE_RPS
    # w2 (constant + sensor-induced, amplitude ~0.11 rad/s^2) is followed too:
    # measured RMS 0.064 (scale 1) and 0.022 (scale 3) rad/s^2
    rms4 = np.sqrt(np.mean(e4[late] ** 2, axis=0))
    assert np.all(rms4 < bound_w2), rms4


def test_eso_without_sensor_noise_tracks_injected_w1():
    t, e3, _ = _synthetic_run(3.0, sensor_on=False)
    late = t > 12.0
    assert np.all(np.sqrt(np.mean(e3[late] ** 2, axis=0)) < 0.2 * W1_AMPLITUDE_RPS)


def test_invalid_inputs_name_the_value():
    eso = ExtendedStateObserver(2)
    eso.reset(np.zeros((2, 3)), np.zeros((2, 3)))
    g = np.tile(np.eye(3), (2, 1, 1))
    ok = np.zeros((2, 3))
    with pytest.raises(ValueError, match="dt"):
        eso.update(0.0, ok, ok, g, ok, g, ok)
    with pytest.raises(ValueError, match="x2_meas.*shape"):
        eso.update(0.01, ok, np.zeros((3, 3)), g, ok, g, ok)
    bad = ok.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="x1_meas.*nan"):
        eso.update(0.01, bad, ok, g, ok, g, ok)
    with pytest.raises(ValueError, match="eta"):
        ExtendedStateObserver(2, eta=(1, 1, -1, 1))
    with pytest.raises(ValueError, match="n = 0"):
        ExtendedStateObserver(0)


def test_observer_methods_agree():
    """ExtendedStateObserver(method="numba") and (method="numpy") step alike (1e-12)."""
    rng = np.random.default_rng(9)
    n = 4
    a, b = (ExtendedStateObserver(n, bandwidth_scale=2.0, method=m) for m in ("numba", "numpy"))
    x1, x2 = rng.normal(scale=0.3, size=(n, 3)), rng.normal(scale=0.2, size=(n, 3))
    a.reset(x1, x2)
    b.reset(x1, x2)
    for _ in range(30):
        x1 = x1 + rng.normal(scale=0.01, size=(n, 3))
        x2 = x2 + rng.normal(scale=0.02, size=(n, 3))
        g = euler_rate_matrix(x1[:, 0], x1[:, 1])
        f, G, u = rng.normal(size=(n, 3)), np.tile(np.eye(3), (n, 1, 1)), rng.normal(scale=0.1, size=(n, 3))
        a.update(1 / 40, x1, x2, g, f, G, u)
        b.update(1 / 40, x1, x2, g, f, G, u)
    np.testing.assert_allclose(a.z, b.z, rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="method"):
        ExtendedStateObserver(2, method="fortran")
