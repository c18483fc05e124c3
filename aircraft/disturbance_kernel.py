"""One numba call per control step for the Section-4 disturbance injection on a fleet.

:func:`inject_kernel` is the twin of :func:`aircraft.disturbance.inject` (the rate-sensor
disturbance added to the measured p, q, r; w1 turned into the equivalent body moment for a
backend without kinematic disturbances), tested equal to 1e-12 in
``tests/test_disturbance_kernel.py``. At N = 5 the ~25 small numpy operations of the
reference cost more than the inner-loop kernel itself. :class:`DisturbanceInjector` holds
the injection vector and the moment and picks the path (``method=``).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from aircraft import disturbance as dist_mod
from aircraft.disturbance import D_K_W1, D_SENSOR_AMP, D_SENSOR_OMEGA, D_SENSOR_PHASE, D_W1_AMP, D_W1_OMEGA
from aircraft.state import COL_P, COL_PHI, COL_Q, COL_R, COL_THETA, N_STATE, check_fleet_state


@numba.njit(cache=True)
def w1_value(t, c):
    """The Section-4 w1 (rad/s, the same on each Euler-angle rate) at time t."""
    return c[D_W1_AMP] * math.sin(c[D_W1_OMEGA] * t)


@numba.njit(cache=True)
def inject_one(t, c, J, x, x_meas_out, moment_out):
    """:func:`inject_kernel` for one aircraft: x (12,) -> x_meas_out (12,), moment_out (3,)."""
    w = w1_value(t, c)
    s = c[D_SENSOR_AMP] * math.sin(c[D_SENSOR_OMEGA] * t + c[D_SENSOR_PHASE])
    k = c[D_K_W1]
    for j in range(N_STATE):
        x_meas_out[j] = x[j]
    x_meas_out[COL_P] += s
    x_meas_out[COL_Q] += s
    x_meas_out[COL_R] += s
    sp = math.sin(x[COL_PHI])
    cp = math.cos(x[COL_PHI])
    st = math.sin(x[COL_THETA])
    ct = math.cos(x[COL_THETA])
    # g(x1)^-1 w1 with w1 = (w, w, w)
    r0 = (w - st * w) * k
    r1 = (cp * w + sp * ct * w) * k
    r2 = (-sp * w + cp * ct * w) * k
    for a in range(3):
        moment_out[a] = r0 * J[a, 0] + r1 * J[a, 1] + r2 * J[a, 2]


@numba.njit(cache=True)
def inject_kernel(t, c, J, X, X_meas_out, moment_out):
    """Measured state and w1 equivalent moment for N aircraft at time ``t``: twin of
    :func:`aircraft.disturbance.inject` (same arguments).

    Parameters
    ----------
    t : float, s
    c : ndarray (INJECTION.size,), the :data:`aircraft.disturbance.INJECTION` vector
    J : ndarray (3, 3), kg m^2
    X : ndarray (N, 12) true state.
    X_meas_out : ndarray (N, 12), X with the rate-sensor disturbance added to p, q, r.
    moment_out : ndarray (N, 3), N m, J g(x1)^-1 w1 k_w1 (Section 4 w1 as a body moment).
    """
    for i in range(X.shape[0]):
        inject_one(t, c, J, X[i], X_meas_out[i], moment_out[i])


class DisturbanceInjector:
    """Section-4 rate-sensor and w1-moment injection for a fleet of ``n`` aircraft.

    The equivalent moment is scaled by ``config.w1_moment_gain_per_s``.

    Parameters
    ----------
    config : aircraft.disturbance.DisturbanceConfig
    inertia_kgm2 : array (3, 3)
    n : int
    method : {"numba", "numpy"}
        :func:`inject_kernel` (default) or its reference :func:`aircraft.disturbance.inject`.
    """

    def __init__(self, config, inertia_kgm2, n: int, method: str = "numba"):
        J = np.ascontiguousarray(inertia_kgm2, dtype=float)
        if J.shape != (3, 3) or not np.all(np.isfinite(J)):
            raise ValueError(f"DisturbanceInjector inertia_kgm2 has shape {J.shape} or non-finite values; "
                             "expected a finite (3, 3) matrix in kg m^2")
        if int(n) != n or n < 1:
            raise ValueError(f"DisturbanceInjector n = {n!r}; expected a positive integer")
        if method not in ("numba", "numpy"):
            raise ValueError(f"DisturbanceInjector method = {method!r}; expected 'numba' or 'numpy'")
        self.n = int(n)
        self.method = method
        self._J = np.array(J, dtype=float)
        self._c = dist_mod.injection_vector(config)
        for a in (self._J, self._c):  # constant, read-only as every packed vector (one kernel type)
            a.setflags(write=False)
        self.moment_nm = np.zeros((self.n, 3))

    @property
    def inertia_kgm2(self) -> np.ndarray:
        """The inertia tensor (3, 3) kg m² of the equivalent moment (read-only)."""
        return self._J

    @property
    def vector(self) -> np.ndarray:
        """The :data:`aircraft.disturbance.INJECTION` vector (read-only)."""
        return self._c

    def w1_rps(self, t_s: float) -> float:
        """The Section-4 w1 (rad/s, on each Euler-angle rate) at ``t_s``, as the injection uses it."""
        return float(self._c[D_W1_AMP] * math.sin(self._c[D_W1_OMEGA] * t_s))

    def apply(self, t_s: float, X: np.ndarray, check: bool = True) -> np.ndarray:
        """Return the measured state (N, 12) (a new array); update :attr:`moment_nm` (N, 3) N m."""
        if check:
            X = check_fleet_state(X, "DisturbanceInjector.apply X")
            if X.shape[0] != self.n:
                raise ValueError(f"DisturbanceInjector.apply X has {X.shape[0]} aircraft; expected {self.n}")
            X = np.ascontiguousarray(X, dtype=float)
        Xm = np.empty((self.n, N_STATE))
        inject = inject_kernel if self.method == "numba" else dist_mod.inject
        inject(float(t_s), self._c, self._J, X, Xm, self.moment_nm)
        return Xm


__all__ = ["inject_kernel", "inject_one", "w1_value", "DisturbanceInjector"]
