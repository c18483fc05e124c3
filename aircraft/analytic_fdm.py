"""The analytic fleet backend: eq. (1) for N aircraft, fixed-step RK4 (``FleetFDM``).

Per step: actuators first (surfaces rate limited toward the clipped command; thrust a
first-order spool lag toward the steady map thrust at the commanded throttle), then one
RK4 step of eq. (1) with the actuator outputs and the disturbances held over the step.

Wind (:meth:`AnalyticFleet.set_wind`): the wind set at t_set with rate Ẇ is
W(t) = W + Ẇ (t − t_set) until changed, evaluated at every RK4 stage; eq. (1) in wind is
:func:`aircraft.dynamics.derivatives` (air-relative state, −Ẇ specific force, position
rate = air velocity + wind, aerodynamic rates relative to the rotational gusts).

Two implementations of the same step, one convention: :func:`fleet_step` is the readable
numpy reference (built on :func:`aircraft.dynamics.derivatives`), its numba twin
:func:`aircraft.analytic_fdm_kernel.fleet_step_kernel`; ``AnalyticFleet(method=...)``
picks one. Likewise :meth:`AnalyticFleet.fly_interval` advances a whole guidance interval
(disturbances, inner loop, FDM steps): one call of
:func:`aircraft.analytic_fdm_kernel.fly_interval_kernel` on the numba path, the per-step
composition of the numpy pieces otherwise. The pairs agree to rounding
(tests/test_analytic_fdm.py).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from aircraft import analytic_fdm_kernel as fk
from aircraft.aero import aero_scale_vector
from aircraft.analytic_fdm_kernel import MIN_SPEED_MPS, STEP_BAD_CONTROLS, STEP_BAD_STATE, STEP_OK
from aircraft.analytic_trim import trim
from aircraft.dynamics import air_state_after_wind_change, body_to_ned, derivatives
from aircraft.engine import thrust_n as engine_thrust_n
from aircraft.fdm import FDMError, IntervalRecord, TrimError, check_interval
from aircraft.packed_params import pack_params
from aircraft.params import AircraftParams, load_aircraft
from aircraft.state import N_CONTROL, N_STATE, RATES, STATE_NAMES, S, check_dt, check_fleet_state

INTEGRATORS = ("rk4",)
METHODS = ("numba", "numpy")


def _state_ok(X: np.ndarray, alpha_max_rad: float) -> np.ndarray:
    """(N,) bool: the FDM checks of each new state (finite, h >= 0, |α| <= α_max, V > 1 m/s)."""
    return (np.all(np.isfinite(X), axis=1) & ~(X[:, S.h] < 0.0) & ~(np.abs(X[:, S.alpha]) > alpha_max_rad)
            & ~(X[:, S.V] <= MIN_SPEED_MPS))


def fleet_step(X, thrust_n, surfaces_rad, controls, w1_rps, moment_dist_nm, wind_mps, wind_accel_mps2,
               gust_rates_rps, n_steps, dt_s, rate_step_rad, spool_gain, params, scale, X_new, pqr_dot):
    """``n_steps`` steps of the analytic fleet, in place (numpy reference of
    :func:`aircraft.analytic_fdm_kernel.fleet_step_kernel`).

    Per step: actuators first (surfaces rate limited by ``rate_step_rad`` toward the clipped
    command, then clipped to the travel limits; thrust ``+= spool_gain (T_map - thrust)``,
    the exact first-order spool lag), then one RK4 step of eq. (1)
    (:func:`aircraft.dynamics.derivatives`) with actuators and disturbances held and the wind
    ``wind_mps + wind_accel_mps2 (t - t_start)`` at every stage time. Each new fleet state
    is checked before it is accepted.

    Parameters
    ----------
    X, thrust_n, surfaces_rad : arrays, updated in place
        X (N, 12), thrust_n (N,) N, surfaces_rad (N, 3) rad.
    controls : (N, 4) [throttle, δe, δa, δr] commands (held)
    w1_rps, moment_dist_nm : (N, 3) disturbances (held)
    wind_mps : (N, 3) the wind (north, east, up) at the start
    wind_accel_mps2, gust_rates_rps : (N, 3) (held)
    n_steps : int
    dt_s : float, s
    rate_step_rad : float, rad per step
    spool_gain : float in (0, 1]
    params, scale : the plant (AircraftParams and its aero scale k)
    X_new : (N, 12) scratch: the failing state after a failure
    pqr_dot : (N, 3) rad/s², written with the end-of-step [ṗ, q̇, ṙ] unless a step failed

    Returns
    -------
    (status, steps_done) : STEP_OK / STEP_BAD_CONTROLS (nothing changed) / STEP_BAD_STATE
    (X keeps the last good state) and the number of steps completed.
    """
    if not np.all(np.isfinite(controls)):
        return STEP_BAD_CONTROLS, 0
    e, lim = params.engine, params.limits
    lo, hi = lim.lower_rad, lim.upper_rad
    thr = np.clip(controls[:, 0], e.throttle_min, e.throttle_max)
    cmd = np.clip(controls[:, 1:], lo, hi)
    half = 0.5 * dt_s

    def f(Xs, wind):
        return derivatives(0.0, Xs, thrust_n, surfaces_rad, params, scale, w1_rps, moment_dist_nm, wind,
                           wind_accel_mps2, gust_rates_rps)

    for step in range(int(n_steps)):
        surfaces_rad[...] = np.clip(surfaces_rad + np.clip(cmd - surfaces_rad, -rate_step_rad, rate_step_rad),
                                    lo, hi)
        T_ss = engine_thrust_n(thr, X[:, S.V], X[:, S.h], params)
        thrust_n[...] = thrust_n + spool_gain * (T_ss - thrust_n)
        t0 = step * dt_s
        t1 = t0 + half
        k1 = f(X, wind_mps + wind_accel_mps2 * t0)
        k2 = f(X + half * k1, wind_mps + wind_accel_mps2 * t1)
        k3 = f(X + half * k2, wind_mps + wind_accel_mps2 * t1)
        k4 = f(X + dt_s * k3, wind_mps + wind_accel_mps2 * (t0 + dt_s))
        X_new[...] = X + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not np.all(_state_ok(X_new, params.aero.alpha_max_rad)):
            return STEP_BAD_STATE, step
        X[...] = X_new
    end = f(X, wind_mps + wind_accel_mps2 * (int(n_steps) * dt_s))
    pqr_dot[...] = end[:, RATES]
    return STEP_OK, int(n_steps)


def fly_interval(fleet, inner_loop, injector, cmd, n_control: int, fdm_per_control: int,
                 w1_as_moment: bool = False) -> IntervalRecord:
    """``n_control`` control steps of ``fdm_per_control`` FDM steps each, composed from the
    three objects' own methods: the reference of
    :func:`aircraft.analytic_fdm_kernel.fly_interval_kernel` (and the path of
    :meth:`AnalyticFleet.fly_interval` unless all three are on ``method="numba"``).

    Per control step at t = ``fleet.time_s``: ``injector.apply`` (measured state, w1
    moment), w1(t) as the fleet's kinematic disturbance (or, with ``w1_as_moment``, the
    injector's equivalent body moment, JSBSim's route), ``inner_loop.update`` on the
    measured state, ``fleet.step`` with its controls. Returns the last step's
    :class:`IntervalRecord`.
    """
    for _ in range(int(n_control)):
        t = fleet.time_s
        X = fleet.state()
        Xm = injector.apply(t, X, check=False)
        if w1_as_moment:
            fleet.set_disturbance_moment(injector.moment_nm)
        else:
            fleet.set_kinematic_disturbance(np.full((fleet.n, 3), injector.w1_rps(t)))
        U = inner_loop.update(t, Xm, cmd, check=False)
        fleet.step(U, fdm_per_control)
    return IntervalRecord(t, X, inner_loop.w1_hat)


def _fleet_vector(v, n: int, name: str) -> np.ndarray:
    a = np.broadcast_to(np.asarray(v, dtype=float).reshape(-1) if np.ndim(v) else np.asarray(v, float), (n,))
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{name}: aircraft {i + 1} has {a[i]!r}; expected a finite number")
    return np.array(a, dtype=float)


def _fleet_matrix(v, n: int, cols: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim == 1 and a.size == cols:
        a = np.broadcast_to(a, (n, cols))
    if a.shape != (n, cols):
        raise ValueError(f"{name} must have shape ({n}, {cols}), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{name}: aircraft {i + 1} column {j} is {a[i, j]!r}; expected a finite number")
    return np.array(a, dtype=float)


class AnalyticFleet:
    """N analytic A4s on one clock (implements :class:`aircraft.fdm.FleetFDM`).

    Parameters
    ----------
    n : int, number of aircraft
    dt_s : float, integration step (s)
    aero_scale : C_act = k C_nom (one k or a dict by axis), the paper's 1.5 by default
    params : AircraftParams or None (then ``load_aircraft(aircraft)``)
    aircraft : str, the data file loaded when ``params`` is None (``data/aircraft/<name>.toml``)
    integrator : "rk4" (fixed step)
    method : {"numba", "numpy"}
        Step with :func:`~aircraft.analytic_fdm_kernel.fleet_step_kernel` (default) or its
        numpy reference :func:`fleet_step`. The parameters and the aero scale are packed for
        the kernel once, here: replacing ``params`` afterwards does not affect the kernel path.
    """

    supports_kinematic_disturbance = True

    def __init__(self, n: int, dt_s: float, aero_scale: float | Mapping[str, float] = 1.5,
                 params: AircraftParams | None = None, aircraft: str = "a4",
                 integrator: str = "rk4", method: str = "numba"):
        if int(n) != n or n < 1:
            raise ValueError(f"n = {n!r}; expected a positive number of aircraft")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator = {integrator!r}; expected one of {INTEGRATORS}")
        self.n = int(n)
        self.dt_s = check_dt(dt_s)
        aero_scale_vector(aero_scale)  # validate now
        self.aero_scale = aero_scale
        self.params = load_aircraft(aircraft) if params is None else params
        lim = self.params.limits
        self._lo, self._hi = lim.lower_rad, lim.upper_rad
        self._rate_step = lim.surface_rate_rps * self.dt_s
        self._spool_gain = 1.0 - np.exp(-self.dt_s / self.params.engine.spool_tau_s)
        if method not in METHODS:
            raise ValueError(f"AnalyticFleet method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        self._pk = pack_params(self.params, aero_scale)
        self._X = np.zeros((self.n, 12))
        self._X[:, S.V] = 150.0
        self._X[:, S.h] = 3000.0
        self._thrust = np.zeros(self.n)
        self._surf = np.zeros((self.n, 3))
        self._w1 = np.zeros((self.n, 3))
        self._mdist = np.zeros((self.n, 3))
        self._zero_wind()
        self._Xn = np.zeros((self.n, N_STATE))  # step scratch: the candidate new state
        # fly_interval_kernel scratch: measured state, controls, state at the last control
        # step's start, wind at a control step's start
        self._fly_scratch = (np.zeros((self.n, N_STATE)), np.zeros((self.n, N_CONTROL)),
                             np.zeros((self.n, N_STATE)), np.zeros((self.n, 3)))
        self._idle_controls = np.zeros((self.n, N_CONTROL))  # finite dummy for 0-step kernel calls
        self._tick = 0
        self._pqr_dot = np.zeros((self.n, 3))

    # -- clock -------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        return self._tick

    @property
    def time_s(self) -> float:
        return self._tick * self.dt_s

    # -- set-up ------------------------------------------------------------------------
    def reset(self, V_mps, h_m, psi_rad, x_m, y_m, phi_rad=None) -> np.ndarray:
        """Trim every aircraft (analytic trim, this fleet's aero scale) and place it.

        Returns the trim controls (N, 4). Raises TrimError naming the aircraft.
        """
        n = self.n
        V = _fleet_vector(V_mps, n, "V_mps")
        h = _fleet_vector(h_m, n, "h_m")
        psi = _fleet_vector(psi_rad, n, "psi_rad")
        x = _fleet_vector(x_m, n, "x_m")
        y = _fleet_vector(y_m, n, "y_m")
        phi = np.zeros(n) if phi_rad is None else _fleet_vector(phi_rad, n, "phi_rad")
        U = np.zeros((n, N_CONTROL))
        X = np.zeros((n, 12))
        T = np.zeros(n)
        cache: dict[tuple[float, float, float], object] = {}
        for i in range(n):  # not a hot path; identical conditions are trimmed once
            key = (V[i], h[i], phi[i])
            try:
                tp = cache.get(key) or trim(self.params, V[i], h[i], self.aero_scale, bank_rad=phi[i])
            except TrimError as exc:
                raise TrimError(f"aircraft {i + 1}: {exc}", aircraft=i + 1, t_s=0.0) from exc
            cache[key] = tp
            X[i] = tp.state(psi[i], x[i], y[i])
            U[i] = tp.controls()
            T[i] = tp.thrust_n
        self._X, self._thrust, self._surf = X, T, U[:, 1:].copy()
        self._w1 = np.zeros((n, 3))
        self._mdist = np.zeros((n, 3))
        self._tick = 0
        self._zero_wind()
        self._pqr_dot = self._rates_dot(X)
        return U

    def _zero_wind(self) -> None:
        self._wind = np.zeros((self.n, 3))
        self._wind_acc = np.zeros((self.n, 3))
        self._gust_rates = np.zeros((self.n, 3))
        self._wind_t0_s = 0.0  # time at which the wind was set

    def set_wind(self, velocity_mps: np.ndarray, accel_mps2: np.ndarray, gust_rates_rps: np.ndarray,
                 mean_mps: np.ndarray | None = None) -> None:
        """Fly in the wind W(t) = velocity + accel (t − now) (north, east, up; (N, 3) m/s and
        m/s²) with rotational gusts [p_g, q_g, r_g] (N, 3) rad/s, until changed.

        A jump of the wind (``velocity_mps`` differs from the wind the fleet had now) keeps
        the ground velocity and changes the airspeed, as on JSBSim, whose state is inertial
        (:func:`aircraft.dynamics.air_state_after_wind_change`). ``mean_mps`` (the steady part
        of ``velocity_mps``) is accepted for the interface; the model needs only the total.
        """
        W = np.ascontiguousarray(_fleet_matrix(velocity_mps, self.n, 3, "velocity_mps"))
        jump = W - self._wind_now()
        if np.any(jump != 0.0):
            self._X = air_state_after_wind_change(self._X, jump)
        self._wind = W
        self._wind_acc = np.ascontiguousarray(_fleet_matrix(accel_mps2, self.n, 3, "accel_mps2"))
        self._gust_rates = np.ascontiguousarray(_fleet_matrix(gust_rates_rps, self.n, 3, "gust_rates_rps"))
        if mean_mps is not None:
            _fleet_matrix(mean_mps, self.n, 3, "mean_mps")
        self._wind_t0_s = self.time_s
        self._pqr_dot = self._rates_dot(self._X)

    def wind_mps(self) -> np.ndarray:
        """The wind (N, 3) (north, east, up) m/s at the current time."""
        return self._wind_now()

    def _wind_now(self) -> np.ndarray:
        return self._wind + self._wind_acc * (self.time_s - self._wind_t0_s)

    def ground_velocity_mps(self) -> np.ndarray:
        """Velocity over the ground (N, 3) (north, east, up) m/s: air velocity + wind."""
        X = self._X
        V, a, b = X[:, S.V], X[:, S.alpha], X[:, S.beta]
        ub = V[:, None] * np.stack([np.cos(a) * np.cos(b), np.sin(b), np.sin(a) * np.cos(b)], axis=-1)
        ned = np.einsum("nij,nj->ni", body_to_ned(X[:, S.phi], X[:, S.theta], X[:, S.psi]), ub)
        return ned * np.array([1.0, 1.0, -1.0]) + self._wind_now()

    def set_state(self, X: np.ndarray, thrust_n: np.ndarray | None = None,
                  surfaces_rad: np.ndarray | None = None) -> None:
        """Overwrite the fleet state (N, 12) (and optionally thrust (N,), surfaces (N, 3))."""
        X = check_fleet_state(X)
        if X.shape[0] != self.n:
            raise ValueError(f"state has {X.shape[0]} aircraft; this fleet has {self.n}")
        self._X = X.copy()
        if thrust_n is not None:
            self._thrust = _fleet_vector(thrust_n, self.n, "thrust_n")
        if surfaces_rad is not None:
            self._surf = np.ascontiguousarray(
                np.clip(_fleet_matrix(surfaces_rad, self.n, 3, "surfaces_rad"), self._lo, self._hi))
        self._pqr_dot = self._rates_dot(self._X)

    def set_kinematic_disturbance(self, w1_rps: np.ndarray) -> None:
        w = w1_rps
        # Called every control step: a finite (N, 3) float64 array is taken as it is.
        if (type(w) is np.ndarray and w.dtype == np.float64 and w.shape == (self.n, 3)
                and w.flags.c_contiguous and math.isfinite(w.sum())):
            self._w1 = w.copy()
        else:
            self._w1 = np.ascontiguousarray(_fleet_matrix(w1_rps, self.n, 3, "w1_rps"))

    def set_disturbance_moment(self, moment_nm: np.ndarray) -> None:
        self._mdist = np.ascontiguousarray(_fleet_matrix(moment_nm, self.n, 3, "moment_nm"))

    # -- stepping ----------------------------------------------------------------------
    def _step_arrays(self, X, controls, n_steps: int, pqr_dot) -> tuple[int, int]:
        """One call of the fleet step (this fleet's method) on its own arrays."""
        if self.method == "numba":
            return fk.fleet_step_kernel(X, self._thrust, self._surf, controls, self._w1, self._mdist,
                                        self._wind_now(), self._wind_acc, self._gust_rates, n_steps,
                                        self.dt_s, self._rate_step, self._spool_gain, self._pk, self._Xn,
                                        pqr_dot)
        return fleet_step(X, self._thrust, self._surf, controls, self._w1, self._mdist, self._wind_now(),
                          self._wind_acc, self._gust_rates, n_steps, self.dt_s, self._rate_step,
                          self._spool_gain, self.params, self.aero_scale, self._Xn, pqr_dot)

    def _rates_dot(self, X):
        # Zero steps of the fleet step = only its end-of-step [p_dot, q_dot, r_dot]
        # (one compiled kernel for the whole backend keeps the first-call JIT short).
        out = np.empty((self.n, 3))
        self._step_arrays(np.ascontiguousarray(X), self._idle_controls, 0, out)
        return out

    def step(self, controls: np.ndarray, n_steps: int = 1) -> None:
        """Hold ``controls`` (N, 4) and advance ``n_steps`` steps of ``dt_s``
        (:func:`fleet_step` or its kernel, by ``method``).

        Raises ValueError for a non-finite control (nothing changes) and FDMError naming the
        aircraft, the cause and the time when a new state fails the checks (the last good
        state is kept; the failing step counts on the clock).
        """
        U = controls
        # Fast path for the usual (N, 4) float64 array (anything else is copied to one, so
        # the kernel compiles one signature only); finiteness is checked in the step.
        if not (type(U) is np.ndarray and U.dtype == np.float64 and U.shape == (self.n, N_CONTROL)
                and U.flags.c_contiguous and U.flags.writeable):
            U = np.ascontiguousarray(_fleet_matrix(controls, self.n, N_CONTROL, "controls"))
        status, done = self._step_arrays(self._X, U, int(n_steps), self._pqr_dot)
        self._after_step(status, done, controls)

    def _after_step(self, status: int, done: int, controls) -> None:
        """Advance the clock by ``done`` steps and raise what a failed step calls for."""
        if status == STEP_BAD_CONTROLS:
            _fleet_matrix(controls, self.n, N_CONTROL, "controls")  # raises, naming the value
            raise ValueError("controls contain a non-finite value")  # not reached
        self._tick += done
        if status == STEP_BAD_STATE:
            self._tick += 1  # the failing step counts on the clock
            self._check(self._Xn)  # raises FDMError naming aircraft, cause and time
            raise FDMError(f"non-finite or out-of-envelope state at t = {self.time_s:.3f} s",
                           aircraft=0, t_s=self.time_s)  # not reached

    def fly_interval(self, inner_loop, injector, cmd: np.ndarray, n_control: int,
                     fdm_per_control: int) -> IntervalRecord:
        """Fly ``n_control`` control steps of ``fdm_per_control`` FDM steps each with ``cmd`` held.

        Each control step at time t = tick dt: the Section-4 disturbances of ``injector``
        (:class:`aircraft.disturbance_kernel.DisturbanceInjector`: the rate-sensor error on
        the measured p, q, r; w1(t) held as this fleet's kinematic disturbance over the
        step, ``injector.moment_nm`` updated), ``inner_loop.update`` on the measured state
        (:class:`aircraft.inner_loop.InnerLoop`: ESO, backstepping, speed law) and
        ``fdm_per_control`` RK4 steps with its controls, in the wind of :meth:`set_wind`.

        With this fleet, the inner loop and the injector all on ``method="numba"`` the whole
        interval is ONE call of :func:`aircraft.analytic_fdm_kernel.fly_interval_kernel`;
        otherwise the same steps are composed in Python from the three objects' own methods.
        Either way the fleet, the inner loop and the injector are left exactly as the
        step-by-step loop leaves them (so both can be mixed), and a failing step raises the
        FDMError of :meth:`step` (aircraft, time, cause). A fleet whose
        ``supports_kinematic_disturbance`` is set False takes JSBSim's route: w1 as the
        injector's body moment (:meth:`set_disturbance_moment`), composed in Python.

        Parameters
        ----------
        inner_loop : InnerLoop (reset, N aircraft)
        injector : DisturbanceInjector (N aircraft)
        cmd : (N, 4) [V_cmd, phi_cmd, theta_cmd, psi_cmd]
            Not checked: the caller's guidance produces it.
        n_control, fdm_per_control : int >= 1

        Returns
        -------
        IntervalRecord of the last control step: its time, the true state at its start and
        the ESO's w1 estimate after it.
        """
        n_control, fdm_per_control = check_interval(self, inner_loop, injector, n_control, fdm_per_control)
        if not self.supports_kinematic_disturbance:  # w1 as the body moment (standing in for JSBSim)
            return fly_interval(self, inner_loop, injector, cmd, n_control, fdm_per_control,
                                w1_as_moment=True)
        if self.method == inner_loop.method == injector.method == "numba":
            return self._fly_interval_kernel(inner_loop, injector, np.ascontiguousarray(cmd, dtype=float),
                                             n_control, fdm_per_control)
        return fly_interval(self, inner_loop, injector, cmd, n_control, fdm_per_control)

    def _fly_interval_kernel(self, inner, injector, cmd, n_control: int, fdm_per_control: int):
        X_meas, U, X_last, wind = self._fly_scratch
        status, controls_done, steps_done = fk.fly_interval_kernel(
            self._X, self._thrust, self._surf, self._w1, self._mdist, self._wind, self._wind_acc,
            self._gust_rates, self._wind_t0_s, self._tick, self.dt_s, self._rate_step, self._spool_gain,
            self._pk, self._Xn, self._pqr_dot,
            injector.vector, injector.inertia_kgm2, injector.moment_nm,
            inner.packed_gains, inner.packed_model, inner.eso_substeps, inner.started, inner.use_eso,
            inner.gains.speed_observer, cmd, *inner.state_arrays(),
            n_control, fdm_per_control, X_meas, U, X_last, wind)
        inner.mark_started()
        self._tick += controls_done * fdm_per_control
        self._after_step(status, steps_done, U)
        t_last = (self._tick - fdm_per_control) * self.dt_s
        return IntervalRecord(t_last, X_last.copy(), inner.w1_hat)

    def _check(self, X):
        t = self.time_s
        bad = ~np.all(np.isfinite(X), axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise FDMError(f"aircraft {i + 1}: non-finite state at t = {t:.3f} s", aircraft=i + 1, t_s=t)
        low = X[:, S.h] < 0.0
        if low.any():
            i = int(np.argmax(low))
            raise FDMError(f"aircraft {i + 1}: ground strike (h = {X[i, S.h]:.1f} m) at t = {t:.3f} s",
                           aircraft=i + 1, t_s=t)
        amax = self.params.aero.alpha_max_rad
        st = np.abs(X[:, S.alpha]) > amax
        if st.any():
            i = int(np.argmax(st))
            raise FDMError(f"aircraft {i + 1}: alpha {np.degrees(X[i, S.alpha]):.1f} deg beyond the "
                           f"model's limit {np.degrees(amax):.1f} deg (stall) at t = {t:.3f} s",
                           aircraft=i + 1, t_s=t)
        if np.any(X[:, S.V] <= 1.0):
            i = int(np.argmax(X[:, S.V] <= 1.0))
            raise FDMError(f"aircraft {i + 1}: airspeed {X[i, S.V]:.2f} m/s at t = {t:.3f} s",
                           aircraft=i + 1, t_s=t)

    # -- outputs -----------------------------------------------------------------------
    def state(self) -> np.ndarray:
        return self._X.copy()

    def angular_accel_rps2(self) -> np.ndarray:
        """[ṗ, q̇, ṙ] (N, 3) of eq. (1) at the end of the last step (with its inputs)."""
        return self._pqr_dot.copy()

    def thrust_n(self) -> np.ndarray:
        return self._thrust.copy()

    def surfaces_rad(self) -> np.ndarray:
        return self._surf.copy()

    def derivative_at(self, X: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """Ẋ (N, 12) of eq. (1) at state ``X`` (N, 12) with ``controls`` (N, 4)
        (:class:`~aircraft.fdm.LinearizableFDM`; used by :mod:`aircraft.linearize`).

        Surfaces at the clipped commands (no rate limit), thrust the engine map's steady
        thrust at the clipped throttle and the state's V, h; no disturbances. Pure: the
        fleet's own state is not touched.
        """
        X = check_fleet_state(X)
        if X.shape[0] != self.n:
            raise ValueError(f"state has {X.shape[0]} aircraft; this fleet has {self.n}")
        U = _fleet_matrix(controls, self.n, N_CONTROL, "controls")
        e = self.params.engine
        thr = np.clip(U[:, 0], e.throttle_min, e.throttle_max)
        T = engine_thrust_n(thr, X[:, S.V], X[:, S.h], self.params)
        surf = np.clip(U[:, 1:], self._lo, self._hi)
        return derivatives(0.0, X, T, surf, self.params, self.aero_scale)


__all__ = ["AnalyticFleet", "IntervalRecord", "fleet_step", "fly_interval", "STATE_NAMES"]
