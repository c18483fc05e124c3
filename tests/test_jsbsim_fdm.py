"""The JSBSim fleet backend (aircraft.jsbsim_fdm.JSBSimFleet)."""
import math

import numpy as np
import pytest

from aircraft.fdm import FDMError, FleetFDM, TrimError, make_fdm
from aircraft.jsbsim_fdm import ALPHA_STALL_RAD, JSBSimFleet
from aircraft.params import SurfaceLimits
from aircraft.state import C, S
from simbase.units import SLUGFT2_TO_KGM2

LIM = SurfaceLimits()  # the numbers the model builder uses when no a4.toml exists yet


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("jsbsim-cache")


def test_is_a_fleet_fdm_and_built_by_make_fdm(cache):
    fleet = make_fdm("jsbsim", n=2, dt_s=1 / 120, aero_scale=1.5, cache_dir=cache)
    assert isinstance(fleet, JSBSimFleet) and isinstance(fleet, FleetFDM)
    assert fleet.n == 2 and fleet.dt_s == 1 / 120 and fleet.supports_kinematic_disturbance is False


def test_level_trim_holds_10s_open_loop(cache):
    fleet = JSBSimFleet(1, aero_scale=1.5, cache_dir=cache)
    u = fleet.reset(150.0, 3000.0, 0.3, 0.0, 0.0)
    X0 = fleet.state()[0]
    assert X0[S.V] == pytest.approx(150.0, abs=1e-6) and X0[S.h] == pytest.approx(3000.0, abs=1e-3)
    hist = []
    for _ in range(1200):
        fleet.step(u)
        hist.append(fleet.state()[0])
    H = np.array(hist)
    assert fleet.tick == 1200 and fleet.time_s == 1200 * (1 / 120)
    assert np.max(np.abs(H[:, S.h] - X0[S.h])) <= 1.0
    assert np.max(np.abs(H[:, S.V] - X0[S.V])) <= 0.1
    # it did fly: 10 s at 150 m/s along heading 0.3 rad in the shared frame (±1 %)
    dist = np.hypot(H[-1, S.x] - X0[S.x], H[-1, S.y] - X0[S.y])
    assert dist == pytest.approx(1500.0, rel=0.01)
    assert math.atan2(H[-1, S.y] - X0[S.y], H[-1, S.x] - X0[S.x]) == pytest.approx(0.3, abs=2e-3)


def test_steady_turn_trim_holds_bank_and_turn_rate(cache):
    fleet = JSBSimFleet(1, aero_scale=1.5, cache_dir=cache)
    phi = math.radians(30)
    u = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0, phi_rad=phi)
    X0 = fleet.state()[0]
    fleet.step(u, n_steps=600)
    X = fleet.state()[0]
    assert X[S.phi] == pytest.approx(phi, abs=0.01)
    rate = (X[S.psi] - X0[S.psi]) / 5.0
    assert rate == pytest.approx(9.80665 * math.tan(phi) / 150.0, rel=0.02)  # g tanφ / V


def test_initial_position_in_shared_frame(cache):
    fleet = JSBSimFleet(3, cache_dir=cache)
    x = np.array([0.0, 2000.0, -15000.0])
    y = np.array([0.0, -1500.0, 18000.0])
    psi = np.array([0.0, 1.0, -2.5])
    fleet.reset(150.0, [3000.0, 3100.0, 2900.0], psi, x, y)
    X = fleet.state()
    # reset takes one FDM step after trim: each aircraft has moved V dt along its heading
    step = 150.0 / 120.0
    np.testing.assert_allclose(X[:, S.x], x + step * np.cos(psi), atol=0.02)
    np.testing.assert_allclose(X[:, S.y], y + step * np.sin(psi), atol=0.02)
    np.testing.assert_allclose(X[:, S.h], [3000.0, 3100.0, 2900.0], atol=0.01)
    np.testing.assert_allclose(X[:, S.psi], psi, atol=1e-6)  # continuous, not wrapped to [0, 2π)


def test_surface_commands_limits_and_rate(cache):
    fleet = JSBSimFleet(3, aero_scale=1.5, cache_dir=cache)
    for sign in (+1.0, -1.0):
        u0 = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
        U = u0.copy()
        U[0, C.elevator] = 0.5 * sign  # beyond either elevator limit
        U[1, C.aileron] = 0.5 * sign
        U[2, C.rudder] = -0.5 * sign
        hist = []
        for _ in range(60):  # 0.5 s
            fleet.step(U)
            hist.append(np.diag(fleet.surfaces_rad()))
        H = np.array(hist)
        want = np.array([LIM.elevator_max_rad if sign > 0 else LIM.elevator_min_rad,
                         sign * LIM.aileron_max_rad, -sign * LIM.rudder_max_rad])
        np.testing.assert_allclose(H[-1], want, rtol=0, atol=1e-12)  # clipped at the limit
        slope = np.abs(np.diff(np.vstack([np.diag(u0[:, 1:]), H]), axis=0)) * 120.0
        assert slope.max() <= LIM.surface_rate_rps * (1 + 1e-9)
        assert slope.max() >= LIM.surface_rate_rps * 0.999  # the rate limit is what acts
    # within the limits, the commanded angle is the angle read back once the actuator is there
    u0 = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    U = u0.copy()
    U[:, 1:] += np.array([[0.02, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, -0.05]])
    fleet.step(U, n_steps=12)  # 0.1 s > 0.05 rad / 1.0472 rad/s
    np.testing.assert_allclose(fleet.surfaces_rad(), U[:, 1:], rtol=0, atol=1e-12)


def test_five_in_lockstep_equal_each_alone_bit_for_bit(cache):
    rng = np.random.default_rng(7)
    V = np.array([140.0, 145.0, 150.0, 155.0, 160.0])
    h = np.array([2900.0, 3000.0, 3050.0, 3100.0, 3200.0])
    psi = rng.uniform(-math.pi, math.pi, 5)
    x = rng.uniform(-3000, 3000, 5)
    y = rng.uniform(-3000, 3000, 5)
    phi = np.array([0.0, 0.0, 0.3, 0.0, -0.2])
    n_blocks, block = 20, 12  # 2 s, controls piecewise constant every 0.1 s
    dU = rng.normal(0.0, 1.0, (n_blocks, 5, 4)) * np.array([0.03, 0.01, 0.01, 0.01])

    def fly(fleet, idx):
        u = fleet.reset(V[idx], h[idx], psi[idx], x[idx], y[idx], phi[idx])
        out = [fleet.state()]
        for b in range(n_blocks):
            for _ in range(block):
                fleet.step(u + dU[b, idx])
                out.append(fleet.state())
        return np.array(out)

    together = fly(JSBSimFleet(5, cache_dir=cache), np.arange(5))
    alone = JSBSimFleet(1, cache_dir=cache)
    for i in range(5):
        single = fly(alone, np.array([i]))
        assert np.array_equal(single[:, 0, :], together[:, i, :]), f"aircraft {i + 1} differs"
    assert np.ptp(together[:, :, S.q]) > 1e-3  # the commands did excite the aircraft


def test_n_steps_equals_repeated_single_steps(cache):
    a = JSBSimFleet(2, cache_dir=cache)
    b = JSBSimFleet(2, cache_dir=cache)
    ua = a.reset(150.0, 3000.0, 0.0, [0.0, 500.0], 0.0)
    ub = b.reset(150.0, 3000.0, 0.0, [0.0, 500.0], 0.0)
    ua[:, C.elevator] += 0.01
    a.step(ua, n_steps=24)
    for _ in range(24):
        b.step(ua)
    assert a.tick == b.tick == 24
    assert np.array_equal(a.state(), b.state()) and np.array_equal(ua[:, 0], ub[:, 0])


def test_disturbance_moment_gives_inverse_inertia_times_moment(cache):
    fleet = JSBSimFleet(2, aero_scale=1.5, cache_dir=cache)
    u = fleet.reset(150.0, 3000.0, 0.0, 0.0, [0.0, 300.0])
    J = fleet.inertia_kgm2()
    # JSBSim's inertia is the XML's (fuel tank at the CG adds nothing): Iyy = 25900 slug ft²
    assert J[0, 1, 1] == pytest.approx(25900 * SLUGFT2_TO_KGM2, rel=1e-9)
    dM = np.array([[0.0, 0.0, 0.0], [4000.0, -9000.0, 6000.0]])
    fleet.set_disturbance_moment(dM)
    fleet.step(u)
    acc = fleet.angular_accel_rps2()
    expected = np.linalg.solve(J[1], dM[1])
    np.testing.assert_allclose(acc[1] - acc[0], expected, rtol=1e-6, atol=1e-9)
    assert abs(expected[1]) > 0.01  # a sizeable change, not noise
    fleet.set_disturbance_moment(np.zeros((2, 3)))
    fleet.step(u)
    a2 = fleet.angular_accel_rps2()
    assert np.max(np.abs(a2[1] - expected)) > 0.5 * abs(expected[1])  # removed again


def test_thrust_balances_drag_at_trim(cache):
    fleet = JSBSimFleet(1, aero_scale=1.5, cache_dir=cache)
    fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    T = fleet.thrust_n()[0]
    drag = fleet.aero_loads()[0, 0]
    alpha = fleet.state()[0, S.alpha]
    assert 5e3 < T < 20e3
    assert T * math.cos(alpha) == pytest.approx(drag, rel=0.01)  # level: T cos α = D


def test_stall_and_ground_stop_the_run_naming_aircraft_and_time(cache):
    fleet = JSBSimFleet(2, aero_scale=1.5, cache_dir=cache)
    u = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    U = u.copy()
    U[1, C.elevator] = LIM.elevator_min_rad  # full nose up on aircraft 2
    with pytest.raises(FDMError, match=r"aircraft 2: angle of attack .* stall") as exc:
        for _ in range(600):
            fleet.step(U)
    assert exc.value.aircraft == 2 and 0.1 < exc.value.t_s < 5.0
    assert exc.value.t_s == fleet.time_s
    assert fleet.state()[1, S.alpha] > ALPHA_STALL_RAD  # what was reached is still readable
    with pytest.raises(FDMError, match="before reset"):
        fleet.step(U)
    u = fleet.reset(150.0, 30.0, 0.0, 0.0, 0.0)
    U = u.copy()
    U[0, C.elevator] += 0.04  # gentle nose down from 30 m
    with pytest.raises(FDMError, match=r"aircraft 1: altitude .* below sea level") as exc:
        for _ in range(1200):
            fleet.step(U)
    assert exc.value.aircraft == 1


@pytest.mark.parametrize("V", [40.0, 400.0])
def test_trim_outside_envelope_names_the_condition(V, cache):
    fleet = JSBSimFleet(2, cache_dir=cache)
    with pytest.raises(TrimError) as exc:
        fleet.reset([150.0, V], 3000.0, 0.0, 0.0, 0.0)
    msg = str(exc.value)
    assert exc.value.aircraft == 2 and "aircraft 2" in msg
    assert f"V = {V:g} m/s" in msg and "h = 3000 m" in msg and "bank = 0 rad" in msg
    assert "k = 1.5" in msg
    u = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)  # the fleet is usable again afterwards
    assert u.shape == (2, 4)


@pytest.mark.parametrize("kwargs, match", [
    ({"aircraft": "F22"}, "unknown JSBSim aircraft"),
    ({"aero_scale": 0.0}, "k > 0"),
    ({"aero_scale": -1.5}, "k > 0"),
    ({"aero_scale": {"lift": 1.5, "pitch": 0.0}}, "pitch"),
    ({"aero_scale": {"Lift": 1.5}}, "unknown"),
    ({"aero_scale": float("nan")}, "finite"),
    ({"n": 0}, "n = 0"),
    ({"dt_s": 0.0}, "dt_s"),
])
def test_bad_construction_is_a_clear_error(kwargs, match, cache):
    args = {"n": 1, "cache_dir": cache, **kwargs}
    with pytest.raises(ValueError, match=match):
        JSBSimFleet(**args)


def test_bad_calls_are_clear_errors(cache):
    fleet = JSBSimFleet(2, cache_dir=cache)
    with pytest.raises(ValueError, match="V_mps"):
        fleet.reset([150.0, float("nan")], 3000.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"h_m: aircraft 1"):
        fleet.reset(150.0, [-10.0, 3000.0], 0.0, 0.0, 0.0)
    u = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="shape"):
        fleet.step(u[:1])
    with pytest.raises(ValueError, match="n_steps"):
        fleet.step(u, n_steps=0)
    with pytest.raises(ValueError, match="moment_nm"):
        fleet.set_disturbance_moment(np.zeros(3))
    with pytest.raises(NotImplementedError, match="quaternion"):
        fleet.set_kinematic_disturbance(np.zeros((2, 3)))


def test_state_from_raw_kernel_equals_numpy():
    """The batched read's conversion and checks: the kernel twin equals the numpy reference bit
    for bit, psi unwrapped across 0/2 pi about the previous read, longitude about lon0, and
    the first failing aircraft found (NaN, below sea level, past stall)."""
    from aircraft.jsbsim_fdm import ALPHA_STALL_RAD, state_from_raw, state_from_raw_kernel
    from aircraft.state import N_STATE

    rng = np.random.default_rng(3)
    n = 40
    gain = rng.uniform(0.3, 2.0, N_STATE)
    offset = rng.normal(size=N_STATE)
    gain[[S.psi, S.alpha]] = 1.0  # as JSBSimFleet's: psi and alpha are taken as they are
    offset[[S.psi, S.alpha, S.h]] = 0.0
    lon0 = 0.1
    for case in range(4):
        raw = rng.normal(size=(n, N_STATE))
        raw[:, S.h] = rng.uniform(100, 5000, n)
        raw[:, S.alpha] = rng.uniform(-0.2, 0.2, n)
        raw[:, S.psi] = rng.uniform(0.0, 2 * np.pi, n)
        raw[:, S.y] = lon0 + rng.normal(scale=1e-3, size=n) + 2 * np.pi * rng.integers(-1, 2, n)
        psi_prev = raw[:, S.psi] + rng.normal(scale=0.1, size=n) + 2 * np.pi * rng.integers(-2, 3, n)
        want_bad = -1
        if case:
            k = [None, 7, 12, 30][case]
            raw[k, [S.q, S.h, S.alpha][case - 1]] = [np.nan, -5.0, 0.5][case - 1]
            want_bad = k
        X_np, X_nb = np.empty((n, N_STATE)), np.empty((n, N_STATE))
        p_np, p_nb = psi_prev.copy(), psi_prev.copy()
        bad_np = state_from_raw(raw, gain, offset, p_np, lon0, ALPHA_STALL_RAD, X_np)
        bad_nb = state_from_raw_kernel(raw, gain, offset, p_nb, lon0, ALPHA_STALL_RAD, X_nb)
        assert bad_np == bad_nb == want_bad
        np.testing.assert_array_equal(X_nb, X_np)
        np.testing.assert_array_equal(p_nb, p_np)
        ok = np.isfinite(X_np).all(axis=1)
        # continuous about the last read
        assert np.all(np.abs(X_np[ok, S.psi] - psi_prev[ok]) <= np.pi + 1e-12)
        lon = (X_np[:, S.y] - offset[S.y]) / gain[S.y]
        assert np.all(np.abs(lon[ok] - lon0) < 0.01)  # wrapped about lon0


# --------------------------------------------------------------------------- fly_interval
def _interval_setup(cache, n=3, method="numba"):
    """A trimmed JSBSim fleet with its inner loop and disturbance injector, as the mission builds them."""
    from aircraft.disturbance import DisturbanceConfig
    from aircraft.disturbance_kernel import DisturbanceInjector
    from aircraft.inner_loop import InnerLoop, InnerLoopGains
    from aircraft.params import load_aircraft

    params = load_aircraft()
    fleet = JSBSimFleet(n, aero_scale=1.5, cache_dir=cache)
    U0 = fleet.reset(np.array([150.0, 145.0, 158.0])[:n], 3000.0, np.linspace(-0.4, 0.4, n),
                     600.0 * np.arange(n), 0.0)
    cfg = DisturbanceConfig()
    inner = InnerLoop(n, params, 3 * fleet.dt_s, gains=InnerLoopGains(), method=method)
    Xm = fleet.state()
    Xm[:, S.p:S.r + 1] += cfg.rate_sensor_rps(0.0)
    inner.reset(Xm, U0)
    return fleet, inner, DisturbanceInjector(cfg, params.inertia_kgm2, n, method=method)


def _interval_commands(k, n=3):
    c = np.empty((n, 4))
    c[:, 0] = 150.0 + 10.0 * np.sin(0.1 * k + np.arange(n))
    c[:, 1] = 0.3 * np.sin(0.05 * k + np.arange(n))
    c[:, 2] = 0.03
    c[:, 3] = np.where(np.arange(n) == 0, 0.2, np.nan)
    return c


def test_fly_interval_flies_the_missions_control_loop_bit_for_bit(cache):
    """fly_interval (the injection and the inner loop in one call per control step, w1 as the body
    moment) against the mission's step-by-step control loop on a twin fleet: the same bits in the
    fleet, the inner loop and the injector after 20 guidance intervals, and the same record."""
    from aircraft.fdm import IntervalFDM

    a, b = _interval_setup(cache), _interval_setup(cache)
    assert isinstance(a[0], IntervalFDM)
    for k in range(20):
        cmd = _interval_commands(k)
        rec = a[0].fly_interval(a[1], a[2], cmd, 4, 3)
        fleet, inner, inj = b
        for _ in range(4):  # assembly.mission.Mission._control_step
            t = fleet.time_s
            X = fleet.state()
            Xm = inj.apply(t, X, check=False)
            fleet.set_disturbance_moment(inj.moment_nm)
            fleet.step(inner.update(t, Xm, cmd, check=False), 3)
        assert rec.t_s == t and np.array_equal(rec.X, X) and np.array_equal(rec.w1_hat, inner.w1_hat)
    assert a[0].tick == b[0].tick == 20 * 4 * 3
    assert np.array_equal(a[0].state(), b[0].state())
    assert np.array_equal(a[0].surfaces_rad(), b[0].surfaces_rad())
    for name in ("w1_hat", "w2_hat", "x1d", "x2d", "throttle"):
        assert np.array_equal(getattr(a[1], name), getattr(b[1], name)), name
    assert np.array_equal(a[2].moment_nm, b[2].moment_nm) and np.any(a[2].moment_nm != 0.0)
    assert np.ptp(a[0].state()[:, S.phi]) > 0.05  # the commands banked the aircraft


def test_measured_control_step_kernel_equals_its_numpy_composition(cache):
    """The injection + inner loop kernel against injector.apply + inner_loop.update on numpy, 1e-12."""
    from aircraft.measured_control import measured_control_step

    fa, ia, ja = _interval_setup(cache, method="numba")
    _, ib, jb = _interval_setup(cache, method="numpy")
    X = fa.state()
    for k in range(5):
        out = []
        for inner, inj in ((ia, ja), (ib, jb)):
            Xm, U = np.empty((3, 12)), np.empty((3, 4))
            measured_control_step(inner, inj, 0.1 * k, X, _interval_commands(k), Xm, U)
            out.append((Xm, U, inj.moment_nm.copy(), inner.w1_hat))
        for got, ref in zip(*out):
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)


def test_fly_interval_refuses_an_inner_loop_of_another_rate_or_size(cache):
    fleet, inner, inj = _interval_setup(cache)
    cmd = _interval_commands(0)
    with pytest.raises(ValueError, match="is not fdm_per_control"):
        fleet.fly_interval(inner, inj, cmd, 4, 2)  # the loop steps 3 FDM steps, not 2
    with pytest.raises(ValueError, match="expected integers >= 1"):
        fleet.fly_interval(inner, inj, cmd, 0, 3)
    _, other, other_inj = _interval_setup(cache, n=2)
    with pytest.raises(ValueError, match="this fleet has 3"):
        fleet.fly_interval(other, other_inj, cmd, 4, 3)
    assert fleet.tick == 0  # nothing was flown
