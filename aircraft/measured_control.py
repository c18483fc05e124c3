"""One control step on the measured state: the Section-4 injection and the inner loop in one call.

A control step of the mission measures the fleet (the rate-sensor disturbance on p, q, r,
and w1 turned into its equivalent body moment:
:class:`aircraft.disturbance_kernel.DisturbanceInjector`)
and runs the inner loop on that measurement (:class:`aircraft.inner_loop.InnerLoop`: ESO,
backstepping, speed law). :func:`measured_control_step` does both in one compiled call,
:func:`measured_control_step_kernel` (:func:`aircraft.disturbance_kernel.inject_kernel`, then
:func:`aircraft.inner_loop.control_step_kernel`), when the injector and the loop are on
``method="numba"``; otherwise it composes ``injector.apply`` and ``inner_loop.update`` (the
reference). Either way the injector's moment and the loop's state are left as the two calls
leave them. :meth:`aircraft.jsbsim_fdm.JSBSimFleet.fly_interval` flies a guidance interval on it.
"""
from __future__ import annotations

import numba
import numpy as np

from aircraft.disturbance_kernel import inject_kernel
from aircraft.inner_loop import control_step_kernel

__all__ = ["measured_control_step", "measured_control_step_kernel"]


def measured_control_step(inner_loop, injector, t_s: float, X: np.ndarray, cmd: np.ndarray,
                          X_meas: np.ndarray, U: np.ndarray) -> None:
    """Measure the fleet at ``t_s`` and run the inner loop on it (module docstring).

    Parameters
    ----------
    inner_loop : InnerLoop (reset, N aircraft)
    injector : DisturbanceInjector (N aircraft); its ``moment_nm`` (N, 3) N m is updated
    t_s : float, s
    X : (N, 12) true state (C-contiguous float64)
    cmd : (N, 4) [V_cmd m/s, phi_cmd, theta_cmd, psi_cmd rad] (C-contiguous float64)
    X_meas : (N, 12) out, the measured state
    U : (N, 4) out, [throttle, elevator, aileron, rudder] (1, rad)
    """
    if inner_loop.method == injector.method == "numba":
        measured_control_step_kernel(float(t_s), injector.vector, injector.inertia_kgm2, X, X_meas,
                                     injector.moment_nm, inner_loop.packed_gains, inner_loop.packed_model,
                                     inner_loop.eso_substeps, inner_loop.started, inner_loop.use_eso,
                                     inner_loop.gains.speed_observer, cmd, *inner_loop.state_arrays(), U)
        inner_loop.mark_started()
        return
    X_meas[...] = injector.apply(t_s, X, check=False)
    U[...] = inner_loop.update(t_s, X_meas, cmd, check=False)


@numba.njit(cache=True)
def measured_control_step_kernel(t, c, J, X, X_meas, moment, p, pk, n_sub, started, use_eso, use_speed_obs,
                                 cmd, f, G, drag, gxa, tmin, tmax, z, attf, x2d_f, u_prev, vref, F_T, chi,
                                 vobs, out_x1d, out_x2d, out_F_T0, flags, throttle, U):
    """numba twin of :func:`measured_control_step`: the arguments of
    :func:`aircraft.disturbance_kernel.inject_kernel` (``t`` ... ``moment``), then those of
    :func:`aircraft.inner_loop.control_step_kernel` from ``p`` on, with ``X_meas`` as its state."""
    inject_kernel(t, c, J, X, X_meas, moment)
    control_step_kernel(p, pk, n_sub, started, use_eso, use_speed_obs, X_meas, cmd, f, G, drag, gxa, tmin,
                        tmax, z, attf, x2d_f, u_prev, vref, F_T, chi, vobs, out_x1d, out_x2d, out_F_T0, flags,
                        throttle, U)
