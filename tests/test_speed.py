"""Constrained backstepping speed law on a point-mass speed plant with thrust limits:
the filtered thrust never leaves its limits, chi_V grows while the demand is saturated and
returns to 0 once it is back inside, and the law reproduces its design error dynamics."""
import numpy as np
import pytest

from aircraft import speed as spd
from aircraft.attitude import first_order_alpha, second_order_filter_matrices

M = 6000.0
T_MIN, T_MAX = 500.0, 20000.0
K_V = 0.5
DT = 1 / 60


def _drag(V):
    return 0.3 * V ** 2  # ~6.8 kN at 150 m/s


def _fly(V_cmd_of_t, T=60.0, drag_scale=1.0, use_dob=False):
    n = 1
    Ad, Bd = second_order_filter_matrices(0.4, 1.0, DT)
    lag = first_order_alpha(0.1, DT)
    V = np.array([150.0])
    vref = np.array([[150.0, 0.0]])
    F_T = np.array([_drag(150.0)])
    chi = np.zeros(n)
    Vh, dh = V.copy(), np.zeros(n)
    out = []
    for k in range(int(T / DT)):
        t = k * DT
        vref = vref @ Ad.T + V_cmd_of_t(t) * Bd
        zbar = V - vref[:, 0] - chi
        D = _drag(V)
        d = dh if use_dob else np.zeros(n)
        FT0 = spd.thrust_demand_n(zbar, vref[:, 1], 0.0, D, d, 0.0, 0.0, M, K_V)
        F_T, sat = spd.thrust_command_filter(F_T, FT0, T_MIN, T_MAX, 40000.0, lag, DT)
        chi = spd.chi_update(chi, F_T, FT0, 0.0, 0.0, M, K_V, DT)
        Vh, dh = spd.speed_observer_step(Vh, dh, V, (F_T - D) / M, 2.0, 1.0, DT, 1)
        # plant: drag_scale x the model's drag, thrust applied exactly (fine sub-steps)
        for _ in range(4):
            V = V + DT / 4 * (F_T - drag_scale * _drag(V)) / M
        out.append((t, V[0], vref[0, 0], F_T[0], FT0[0], chi[0], sat[0]))
    return np.array(out)


def test_thrust_within_limits_and_chi_returns_to_zero():
    # 150 -> 190 m/s at t = 1 s: F_T0 far above T_max for several seconds
    r = _fly(lambda t: 190.0 if t >= 1.0 else 150.0, T=80.0)
    t, V, vref, F_T, FT0, chi, sat = r.T
    assert np.all(F_T >= T_MIN) and np.all(F_T <= T_MAX)
    assert sat.any() and FT0.max() > T_MAX  # the limit was really hit
    assert np.max(np.abs(chi)) > 0.5  # chi_V absorbed the unattainable part
    last_sat = t[sat.astype(bool)].max()
    assert last_sat < 60.0
    assert abs(chi[-1]) < 1e-3 * np.max(np.abs(chi))  # back to 0 once inside the limits
    assert abs(V[-1] - 190.0) < 0.05  # and the speed arrives (no wind-up overshoot beyond 1 m/s)
    assert V.max() < 191.0


def test_nominal_plant_error_dynamics():
    # With the plant equal to the model and no limits hit, z_V obeys z_dot = -k_V z (+ filter lag):
    # measure the decay of an initial speed error at constant command.
    r = _fly(lambda t: 150.0, T=8.0)
    assert np.all(np.abs(r[:, 1] - 150.0) < 1e-6)
    r = _fly(lambda t: 151.0, T=40.0)
    assert abs(r[-1, 1] - 151.0) < 1e-3


def test_drag_mismatch_steady_error_and_observer():
    # k = 1.5 drag: without compensation z_V -> -0.5 D / (m k_V) (the law's design error)
    r = _fly(lambda t: 150.0, T=60.0, drag_scale=1.5)
    V_end = r[-1, 1]
    D = _drag(V_end)
    assert V_end - 150.0 == pytest.approx(-0.5 * D / (M * K_V), rel=0.02)
    r2 = _fly(lambda t: 150.0, T=60.0, drag_scale=1.5, use_dob=True)
    assert abs(r2[-1, 1] - 150.0) < 0.02


def test_chi_update_exact_for_constant_forcing():
    chi = np.array([0.3])
    forcing_ft = np.array([600.0])  # F_T - F_T0
    c = spd.chi_update(chi, forcing_ft, 0.0, 0.1, 0.05, M, K_V, 2.0)
    f = 600.0 * np.cos(0.1) * np.cos(0.05) / M
    exact = 0.3 * np.exp(-K_V * 2.0) + f / K_V * (1 - np.exp(-K_V * 2.0))
    assert c[0] == pytest.approx(exact, rel=1e-12)
