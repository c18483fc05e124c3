"""numba twins of the analytic fleet's steps (:mod:`aircraft.analytic_fdm`).

* :func:`fleet_step_kernel` -- twin of :func:`aircraft.analytic_fdm.fleet_step`: actuators,
  ``n_steps`` RK4 steps of eq. (1) in the wind W + Ẇ (t − t_start), the FDM checks, the
  end-of-step [ṗ, q̇, ṙ].
* :func:`fly_interval_kernel` -- twin of :func:`aircraft.analytic_fdm.fly_interval`: a whole
  guidance interval of control steps (Section-4 disturbances, the fused inner loop,
  :func:`fleet_step_kernel`) in one call.

Both repeat the numpy reference's arithmetic in the same order (tested to 1e-12 relative in
``tests/test_analytic_fdm_kernel.py``); no ``fastmath``, so a run is reproducible bit for bit.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from aircraft.disturbance_kernel import inject_kernel, w1_value
from aircraft.dynamics_kernel import derivative_one
from aircraft.engine_kernel import thrust_one
from aircraft.inner_loop import control_step_kernel
from aircraft.packed_params import I_ALPHA_MAX, I_HI, I_LO, I_THR_MAX, I_THR_MIN
from aircraft.state import COL_ALPHA, COL_H, COL_P, COL_Q, COL_R, COL_V, N_CONTROL, N_STATE
from simbase.angles import clip_scalar

# Status codes of the step kernels (and of their numpy references).
STEP_OK = 0
STEP_BAD_CONTROLS = 1  # a non-finite control: nothing was changed
STEP_BAD_STATE = 2  # the new state failed the FDM checks (non-finite, h < 0, |α| > α_max, V <= 1)
MIN_SPEED_MPS = 1.0  # the FDM checks' airspeed floor (AnalyticFleet's FDMError below it)


@numba.njit(cache=True)
def state_ok_one(x, amax):
    """The FDM checks of one new state (12,): finite, h >= 0, |α| <= α_max, V > 1 m/s."""
    for j in range(N_STATE):
        if not math.isfinite(x[j]):
            return False
    return not (x[COL_H] < 0.0 or abs(x[COL_ALPHA]) > amax or x[COL_V] <= MIN_SPEED_MPS)


@numba.njit(cache=True)
def fleet_step_kernel(X, thrust_n, surfaces_rad, controls, w1_rps, moment_dist_nm, wind_mps,
                      wind_accel_mps2, gust_rates_rps, n_steps, dt_s, rate_step_rad, spool_gain, pk,
                      X_new, pqr_dot):
    """``n_steps`` steps of the analytic fleet, in place: twin of
    :func:`aircraft.analytic_fdm.fleet_step` (same arguments, ``pk`` for ``params, scale``).

    Per step and aircraft: surfaces rate limited (``rate_step_rad`` per step) toward the
    clipped command, then clipped to the travel limits; thrust
    ``+= spool_gain (T_map(throttle, V, h) - thrust)``; one RK4 step of eq. (1) with the
    actuators and disturbances held and the wind ``wind_mps + wind_accel_mps2 (t - t_start)``
    at every stage time. After every step the new fleet state is checked; on failure X keeps
    the last good state and X_new holds the bad one.

    Returns
    -------
    (status, steps_done) : STEP_OK / STEP_BAD_CONTROLS / STEP_BAD_STATE and the number of
    steps completed (the failing step is not counted). ``pqr_dot`` (N, 3) gets the
    end-of-step [ṗ, q̇, ṙ] unless a step failed.
    """
    # end_rates: always True (the caller checks n_steps >= 1), computed rather than a literal
    # True, for which numba would compile _fleet_steps once more than for fly_interval_kernel's bool
    return _fleet_steps(X, thrust_n, surfaces_rad, controls, w1_rps, moment_dist_nm, wind_mps,
                        wind_accel_mps2, gust_rates_rps, n_steps, dt_s, rate_step_rad, spool_gain, pk,
                        X_new, pqr_dot, n_steps >= 0)


@numba.njit(cache=True)
def _fleet_steps(X, thrust_n, surfaces_rad, controls, w1_rps, moment_dist_nm, wind_mps,
                 wind_accel_mps2, gust_rates_rps, n_steps, dt_s, rate_step_rad, spool_gain, pk,
                 X_new, pqr_dot, end_rates):
    """:func:`fleet_step_kernel`; ``end_rates`` False skips the end-of-step [ṗ, q̇, ṙ] (inside
    :func:`fly_interval_kernel`, where only the last control step's is kept)."""
    n = X.shape[0]
    for i in range(n):
        for j in range(N_CONTROL):
            if not math.isfinite(controls[i, j]):
                return STEP_BAD_CONTROLS, 0
    work = np.empty((5, N_STATE))  # k1, k2, k3, k4, stage state
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    half = 0.5 * dt_s
    sixth = dt_s / 6.0
    amax = pk[I_ALPHA_MAX]
    for step in range(n_steps):
        for i in range(n):
            thr = clip_scalar(controls[i, 0], pk[I_THR_MIN], pk[I_THR_MAX])
            for j in range(3):
                lo = pk[I_LO + j]
                hi = pk[I_HI + j]
                cmd = clip_scalar(controls[i, 1 + j], lo, hi)
                s = surfaces_rad[i, j]
                s = s + clip_scalar(cmd - s, -rate_step_rad, rate_step_rad)
                surfaces_rad[i, j] = clip_scalar(s, lo, hi)
            x = X[i]
            T_ss = thrust_one(thr, x[COL_V], x[COL_H], pk)
            T = thrust_n[i] + spool_gain * (T_ss - thrust_n[i])  # exact first-order lag
            thrust_n[i] = T
            de = surfaces_rad[i, 0]
            da = surfaces_rad[i, 1]
            dr = surfaces_rad[i, 2]
            w1 = w1_rps[i]
            md = moment_dist_nm[i]
            wa = wind_accel_mps2[i]
            wr = gust_rates_rps[i]
            t0 = step * dt_s  # wind at the stage times t0, t0 + dt/2, t0 + dt (ramped)
            t1 = t0 + half
            t2 = t0 + dt_s
            n0 = wind_mps[i, 0] + wa[0] * t0
            e0 = wind_mps[i, 1] + wa[1] * t0
            u0 = wind_mps[i, 2] + wa[2] * t0
            n1 = wind_mps[i, 0] + wa[0] * t1
            e1 = wind_mps[i, 1] + wa[1] * t1
            u1 = wind_mps[i, 2] + wa[2] * t1
            n2 = wind_mps[i, 0] + wa[0] * t2
            e2 = wind_mps[i, 1] + wa[1] * t2
            u2 = wind_mps[i, 2] + wa[2] * t2
            derivative_one(x, T, de, da, dr, w1, md, n0, e0, u0, wa, wr, pk, k1)
            for j in range(N_STATE):
                xs[j] = x[j] + half * k1[j]
            derivative_one(xs, T, de, da, dr, w1, md, n1, e1, u1, wa, wr, pk, k2)
            for j in range(N_STATE):
                xs[j] = x[j] + half * k2[j]
            derivative_one(xs, T, de, da, dr, w1, md, n1, e1, u1, wa, wr, pk, k3)
            for j in range(N_STATE):
                xs[j] = x[j] + dt_s * k3[j]
            derivative_one(xs, T, de, da, dr, w1, md, n2, e2, u2, wa, wr, pk, k4)
            for j in range(N_STATE):
                X_new[i, j] = x[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        # The FDM checks: the whole fleet's new state, before it is accepted.
        for i in range(n):
            if not state_ok_one(X_new[i], amax):
                return STEP_BAD_STATE, step
        for i in range(n):
            for j in range(N_STATE):
                X[i, j] = X_new[i, j]
    if not end_rates:
        return STEP_OK, n_steps
    t_end = n_steps * dt_s
    for i in range(n):
        wa = wind_accel_mps2[i]
        derivative_one(X[i], thrust_n[i], surfaces_rad[i, 0], surfaces_rad[i, 1], surfaces_rad[i, 2],
                       w1_rps[i], moment_dist_nm[i], wind_mps[i, 0] + wa[0] * t_end,
                       wind_mps[i, 1] + wa[1] * t_end, wind_mps[i, 2] + wa[2] * t_end, wa,
                       gust_rates_rps[i], pk, k1)
        pqr_dot[i, 0] = k1[COL_P]
        pqr_dot[i, 1] = k1[COL_Q]
        pqr_dot[i, 2] = k1[COL_R]
    return STEP_OK, n_steps


@numba.njit(cache=True)
def fly_interval_kernel(X, thrust_n, surfaces_rad, w1_rps, moment_dist_nm, wind_mps, wind_accel_mps2,
                        gust_rates_rps, wind_t0_s, tick0, dt_s, rate_step_rad, spool_gain, pk, X_new,
                        pqr_dot, dist_c, inertia_kgm2, moment_nm, p, pk_nominal, n_sub, started, use_eso,
                        use_speed_obs, cmd, f, G, drag, gxa, tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T,
                        chi, vobs, out_x1d, out_x2d, out_F_T0, flags, throttle, n_control, fdm_per_control,
                        X_meas, U, X_last, wind_now):
    """A guidance interval of ``n_control`` control steps in one call: twin of
    :meth:`aircraft.analytic_fdm.AnalyticFleet.fly_interval`'s step-by-step composition.

    Control step k at tick ``tick0 + k fdm_per_control`` (t = tick dt_s):

    1. :func:`aircraft.disturbance_kernel.inject_kernel` at t: ``X_meas`` = X with the
       rate-sensor disturbance, ``moment_nm`` (the injector's) its w1 moment;
    2. w1(t) into ``w1_rps`` (the fleet's kinematic disturbance, held over the step);
    3. :func:`aircraft.inner_loop.control_step_kernel` on ``X_meas`` and ``cmd`` -> ``U``
       (the inner loop's arrays, from ``f`` to ``throttle``, advanced in place; its
       observers step from the second call on, or from the first if ``started``);
    4. :func:`fleet_step_kernel` with ``U`` for ``fdm_per_control`` steps, the wind at the
       step's start ``wind_mps + wind_accel_mps2 (t - wind_t0_s)`` (``set_wind``'s ramp).

    The fleet arrays (X ... pqr_dot) are those of :func:`fleet_step_kernel`; ``dist_c``,
    ``inertia_kgm2`` those of :func:`~aircraft.disturbance_kernel.inject_kernel`; ``p`` ...
    ``throttle`` those of :func:`~aircraft.inner_loop.control_step_kernel`. Scratch:
    ``X_meas`` (N, 12), ``U`` (N, 4), ``wind_now`` (N, 3); ``X_last`` (N, 12) gets the true
    state at the start of the last control step flown.

    Returns
    -------
    (status, controls_done, steps_done) : the status of the last fleet step (STEP_OK after
    the whole interval), the control steps completed before it, and the FDM steps completed
    in the failing control step (0 on success).
    """
    n = X.shape[0]
    for k in range(n_control):
        tick = tick0 + k * fdm_per_control
        t = tick * dt_s
        for i in range(n):
            for j in range(N_STATE):
                X_last[i, j] = X[i, j]
        inject_kernel(t, dist_c, inertia_kgm2, X, X_meas, moment_nm)
        w = w1_value(t, dist_c)
        for i in range(n):
            for j in range(3):
                w1_rps[i, j] = w
        control_step_kernel(p, pk_nominal, n_sub, started or k > 0, use_eso, use_speed_obs, X_meas, cmd,
                            f, G, drag, gxa, tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs,
                            out_x1d, out_x2d, out_F_T0, flags, throttle, U)
        dt_wind = t - wind_t0_s
        for i in range(n):
            for j in range(3):
                wind_now[i, j] = wind_mps[i, j] + wind_accel_mps2[i, j] * dt_wind
        status, done = _fleet_steps(X, thrust_n, surfaces_rad, U, w1_rps, moment_dist_nm, wind_now,
                                    wind_accel_mps2, gust_rates_rps, fdm_per_control, dt_s, rate_step_rad,
                                    spool_gain, pk, X_new, pqr_dot, k == n_control - 1)
        if status != STEP_OK:
            return status, k, done
    return STEP_OK, n_control, 0


__all__ = ["fleet_step_kernel", "fly_interval_kernel", "state_ok_one", "STEP_OK", "STEP_BAD_CONTROLS",
           "STEP_BAD_STATE", "MIN_SPEED_MPS"]
