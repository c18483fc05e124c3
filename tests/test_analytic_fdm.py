"""The analytic fleet backend (aircraft.analytic_fdm) and trim (aircraft.analytic_trim)."""
from __future__ import annotations

import numpy as np
import pytest

from aircraft.analytic_fdm import AnalyticFleet
from aircraft.analytic_trim import trim
from aircraft.dynamics import derivatives
from aircraft.fdm import FDMError, FleetFDM, TrimError
from aircraft.params import load_aircraft
from aircraft.state import S

P = load_aircraft()
DT = 1.0 / 120.0


def test_fleet_implements_protocol():
    assert isinstance(AnalyticFleet(2, DT), FleetFDM)


def test_trim_holds_open_loop_20s():
    fleet = AnalyticFleet(3, DT, aero_scale=1.5)
    U = fleet.reset([130.0, 150.0, 170.0], 3000.0, [0.0, 1.0, -2.0], 0.0, [0.0, 500.0, 1000.0])
    X0 = fleet.state()
    fleet.step(U, int(round(20.0 / DT)))
    X = fleet.state()
    assert fleet.tick == 2400 and fleet.time_s == pytest.approx(20.0)
    assert np.all(np.abs(X[:, S.h] - X0[:, S.h]) < 5.0)
    assert np.all(np.abs(X[:, S.V] - X0[:, S.V]) < 0.5)
    # it really flew 20 s along its heading
    dist = np.hypot(X[:, S.x] - X0[:, S.x], X[:, S.y] - X0[:, S.y])
    np.testing.assert_allclose(dist, 20.0 * X0[:, S.V], rtol=1e-3)


def test_trim_zeroes_all_accelerations_and_turns_coordinated():
    tp = trim(P, 150.0, 3000.0, scale=1.5, bank_rad=np.radians(30.0))
    Xd = derivatives(0.0, tp.state()[None], np.array([tp.thrust_n]),
                     tp.controls()[None, 1:], P, 1.5)[0]
    assert np.max(np.abs(Xd[S.V:S.r + 1])) < 1e-8
    assert Xd[S.psi] == pytest.approx(9.80665 * np.tan(np.radians(30.0)) / 150.0, rel=1e-9)
    assert abs(Xd[S.h]) < 1e-6 and abs(tp.beta_rad) < 0.01


def test_trim_error_names_condition():
    with pytest.raises(TrimError, match="V = 40.0 m/s"):
        trim(P, 40.0, 3000.0)  # far below the stall speed


def test_fleet_step_equals_single_aircraft_steps_bitwise():
    rng = np.random.default_rng(5)
    n = 4
    X = np.column_stack([rng.uniform(130, 170, n), rng.uniform(0.0, 0.08, n), rng.uniform(-0.03, 0.03, n),
                         rng.uniform(-0.1, 0.1, (n, 3)), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.1, 0.1, n),
                         rng.uniform(-3, 3, n), rng.uniform(-1e3, 1e3, (n, 2)), rng.uniform(2500, 3500, n)])
    U = np.column_stack([rng.uniform(0.3, 0.7, n), rng.uniform(-0.1, 0.0, n),
                         rng.uniform(-0.05, 0.05, (n, 2))])
    T0 = rng.uniform(5e3, 1e4, n)
    w1 = rng.normal(0, 0.01, (n, 3))
    md = rng.normal(0, 100, (n, 3))
    fleet = AnalyticFleet(n, DT)
    fleet.set_state(X, thrust_n=T0, surfaces_rad=np.zeros((n, 3)))
    fleet.set_kinematic_disturbance(w1)
    fleet.set_disturbance_moment(md)
    fleet.step(U, 30)
    for i in range(n):
        one = AnalyticFleet(1, DT)
        one.set_state(X[i:i + 1], thrust_n=T0[i:i + 1], surfaces_rad=np.zeros((1, 3)))
        one.set_kinematic_disturbance(w1[i:i + 1])
        one.set_disturbance_moment(md[i:i + 1])
        one.step(U[i:i + 1], 30)
        assert np.array_equal(one.state()[0], fleet.state()[i])
        assert np.array_equal(one.angular_accel_rps2()[0], fleet.angular_accel_rps2()[i])


def test_actuators_rate_limited_clipped_and_spool_lag():
    fleet = AnalyticFleet(1, DT)
    U = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    s0, T0 = fleet.surfaces_rad(), fleet.thrust_n()
    cmd = U.copy()
    cmd[0, 1:] = [5.0, -5.0, 5.0]  # far beyond the travel limits
    cmd[0, 0] = 0.8
    fleet.step(cmd, 6)
    s = fleet.surfaces_rad()
    np.testing.assert_allclose(np.abs(s - s0), 6 * P.limits.surface_rate_rps * DT, rtol=1e-12)
    fleet.step(cmd, 40)  # 46 steps of 1/120 s at 60 deg/s covers the 0.35 rad travel
    np.testing.assert_array_equal(fleet.surfaces_rad()[0], [0.30, -0.35, 0.35])
    # first-order lag: after one time constant ~63 % of the way to the (moving) target
    f2 = AnalyticFleet(1, DT)
    f2.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    n_tau = int(round(P.engine.spool_tau_s / DT))
    f2.step(np.array([[0.8, *U[0, 1:]]]), n_tau)
    from aircraft.engine import thrust_n
    T_ss = thrust_n(0.8, f2.state()[:, S.V], f2.state()[:, S.h], P)
    frac = (f2.thrust_n() - T0) / (T_ss - T0)
    assert frac[0] == pytest.approx(1 - np.exp(-n_tau * DT / P.engine.spool_tau_s), abs=0.01)


def test_angular_accel_is_eq1_at_end_of_step():
    fleet = AnalyticFleet(2, DT)
    U = fleet.reset([140.0, 160.0], 3000.0, 0.0, 0.0, 0.0)
    U[:, 2] += 0.05
    fleet.step(U, 10)
    ref = derivatives(0.0, fleet.state(), fleet.thrust_n(), fleet.surfaces_rad(), P, 1.5)[:, S.p:S.r + 1]
    np.testing.assert_allclose(fleet.angular_accel_rps2(), ref, rtol=1e-12, atol=1e-12)
    assert abs(fleet.angular_accel_rps2()[0, 0]) > 0.01  # the aileron kick rolls it


def test_stall_and_ground_raise_fdmerror_with_aircraft_and_time():
    fleet = AnalyticFleet(2, DT)
    U = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    U[1, 1] = -0.35  # full nose-up elevator on aircraft 2
    with pytest.raises(FDMError) as ei:
        fleet.step(U, 600)
    assert ei.value.aircraft == 2 and "alpha" in str(ei.value) and ei.value.t_s > 0
    fleet = AnalyticFleet(1, DT)
    U = fleet.reset(150.0, 5.0, 0.0, 0.0, 0.0)
    X = fleet.state()
    X[0, S.theta] -= 0.2  # dive at the ground
    fleet.set_state(X)
    with pytest.raises(FDMError, match="ground"):
        fleet.step(U, 240)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_invalid_state_names_value(bad):
    fleet = AnalyticFleet(2, DT)
    X = np.tile(trim(P, 150.0, 3000.0, 1.5).state(), (2, 1))
    X[1, S.q] = bad
    with pytest.raises(ValueError, match=rf"aircraft 2 has q = .*{bad!r}"):
        fleet.set_state(X)


@pytest.mark.parametrize("dt", [0.0, -0.01, np.nan])
def test_non_positive_dt_names_value(dt):
    with pytest.raises(ValueError, match=rf"dt_s = {dt!r}"):
        AnalyticFleet(1, dt)


def test_unknown_aircraft_and_bad_controls():
    with pytest.raises(ValueError, match="'x99'"):
        AnalyticFleet(1, DT, aircraft="x99")
    fleet = AnalyticFleet(1, DT)
    U = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    U[0, 0] = np.nan
    with pytest.raises(ValueError, match="nan"):
        fleet.step(U)


@pytest.mark.slow
def test_analytic_trim_matches_jsbsim_fgtrim():
    """Stock JSBSim A4 (FGTrim FULL, gear up) vs the analytic trim, nominal aero."""
    import os

    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    for V in (130.0, 150.0, 170.0):
        fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
        fdm.load_model("A4")
        fdm["ic/h-sl-ft"] = 3000.0 / 0.3048
        fdm["ic/vt-fps"] = V / 0.3048
        fdm.run_ic()
        fdm.get_propulsion().init_running(-1)
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        fdm.run()
        fdm.do_trim(1)
        tp = trim(P, V, 3000.0)
        assert abs(np.degrees(tp.alpha_rad) - fdm["aero/alpha-deg"]) < 0.3
        assert abs(tp.elevator_rad - fdm["fcs/elevator-pos-rad"]) < 0.005
        assert abs(tp.throttle - fdm["fcs/throttle-cmd-norm[0]"]) < 0.03
