"""The paper's nonlinear extended state observer (ESO), Section 2.2, fleet-vectorised.

Plant (Section 2.2, docs/model.md §2): x1 = [phi, theta, psi], x2 = [p, q, r],

    x1_dot = g(x1) x2 + w1,      x2_dot = f + G u + w2.

Observer, with e1 = z1 - x1, e2 = z2 - x2 (x1, x2 as measured):

    z1_dot = -eta1 fal(e1, mu1, delta) + g(x1) z2 + z3
    z2_dot = -eta2 fal(e2, mu2, delta) + f + G u + z4
    z3_dot = -eta3 fal(e1, mu3, delta)          (z3 -> w1_hat)
    z4_dot = -eta4 fal(e2, mu4, delta)          (z4 -> w2_hat)

Section 4 gives eta1..eta4 = 1, mu1 = mu2 = 1/2, mu3 = mu4 = 1/4 (the defaults here).

Discretisation: explicit Euler at the control rate, with inputs (x1, x2, g, f + G u)
held over the step, split into equal sub-steps so that Euler is stable for the fal
slope in its linear zone (``substeps_for``). The numpy functions are the reference;
``eso_step_kernel`` is the numba hot path (equal to within rounding; tested).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from aircraft.state import check_dt
from simbase.layout import Layout

__all__ = [
    "ESO_STATE", "Z1", "Z2", "Z3", "Z4", "N_ESO", "PAPER_ETA", "PAPER_MU", "FAL_DELTA",
    "PAPER_BANDWIDTH_SCALE", "EULER_STABILITY_LIMIT", "fal", "effective_eta", "substeps_for",
    "eso_derivative", "eso_step", "fal_divisors", "eso_step_one", "eso_step_kernel", "ExtendedStateObserver",
]

# Rows of the observer state z (4, N, 3): z1 -> x1, z2 -> x2, z3 -> w1_hat, z4 -> w2_hat.
ESO_STATE = Layout("ESO state", [("z1", 1), ("z2", 1), ("z3", 1), ("z4", 1)])
Z1, Z2, Z3, Z4 = ESO_STATE.z1, ESO_STATE.z2, ESO_STATE.z3, ESO_STATE.z4
N_ESO = ESO_STATE.size

PAPER_ETA = (1.0, 1.0, 1.0, 1.0)  # Section 4
PAPER_MU = (0.5, 0.5, 0.25, 0.25)  # Section 4
# Choice: half-width of fal's linear zone (rad for e1, rad/s for e2). Inside it fal is
# e / delta^(1 - mu), which removes the infinite slope of |e|^mu at 0 (no chattering).
FAL_DELTA = 0.01
# Choice: bandwidth scale s of the observer, eta -> (s eta1, s eta2, s^2 eta3, s^2 eta4)
# (keeps the error polynomial's shape while scaling its roots by s). 1 = the paper.
PAPER_BANDWIDTH_SCALE = 1.0
# Largest |lambda| dt allowed for one explicit-Euler sub-step of the linearised observer.
EULER_STABILITY_LIMIT = 0.5


def fal(e, mu, delta):
    """Han's fal function: |e|^mu sign(e) outside a linear zone |e| <= delta.

    Inside the zone fal = e / delta^(1 - mu) (slope delta^(mu - 1)); it is continuous
    at |e| = delta, odd, and monotone.

    Parameters
    ----------
    e : array_like
    mu : float or array_like broadcastable to e, in (0, 1]
    delta : float > 0
    """
    e = np.asarray(e, dtype=float)
    mu = np.asarray(mu, dtype=float)
    if delta <= 0.0 or not np.isfinite(delta):
        raise ValueError(f"fal delta = {delta!r}; expected a finite number > 0")
    a = np.abs(e)
    lin = e / delta ** (1.0 - mu)
    with np.errstate(invalid="ignore", divide="ignore"):
        nonlin = np.sign(e) * a ** mu
    return np.where(a <= delta, lin, nonlin)


def effective_eta(eta, bandwidth_scale: float) -> np.ndarray:
    """Observer gains after the bandwidth scale: (s eta1, s eta2, s^2 eta3, s^2 eta4)."""
    eta = np.asarray(eta, dtype=float).reshape(4)
    s = float(bandwidth_scale)
    return np.array([s * eta[0], s * eta[1], s * s * eta[2], s * s * eta[3]])


def substeps_for(dt_s: float, eta_eff, mu, delta: float) -> int:
    """Number of Euler sub-steps that keep the linearised observer stable at dt.

    In fal's linear zone each channel is e_dot = -a e + z, z_dot = -b e with
    a = eta1 delta^(mu1-1), b = eta3 delta^(mu3-1); its roots are bounded by a + sqrt(b).
    """
    eta_eff = np.asarray(eta_eff, dtype=float)
    mu = np.asarray(mu, dtype=float)
    slope = eta_eff * delta ** (mu - 1.0)
    lam = max(slope[0] + math.sqrt(slope[2]), slope[1] + math.sqrt(slope[3]))
    return max(1, int(math.ceil(dt_s * lam / EULER_STABILITY_LIMIT)))


def eso_derivative(z, x1, x2, g_x1, b, eta_eff, mu, delta):
    """Right-hand side of the ESO (reference, numpy).

    Parameters
    ----------
    z : ndarray (4, N, 3)
        [z1, z2, z3, z4].
    x1, x2 : ndarray (N, 3)
        Measured attitude (rad) and rates (rad/s).
    g_x1 : ndarray (N, 3, 3)
        Euler-rate matrix g(x1).
    b : ndarray (N, 3)
        Nominal f + G u (rad/s^2).
    eta_eff, mu : (4,)
    delta : float

    Returns
    -------
    ndarray (4, N, 3)
    """
    e1 = z[Z1] - x1
    e2 = z[Z2] - x2
    d = np.empty_like(z)
    d[Z1] = -eta_eff[0] * fal(e1, mu[0], delta) + np.einsum("nij,nj->ni", g_x1, z[Z2]) + z[Z3]
    d[Z2] = -eta_eff[1] * fal(e2, mu[1], delta) + b + z[Z4]
    d[Z3] = -eta_eff[2] * fal(e1, mu[2], delta)
    d[Z4] = -eta_eff[3] * fal(e2, mu[3], delta)
    return d


def eso_step(z, dt_s, n_sub, x1, x2, g_x1, b, eta_eff, mu, delta):
    """Advance the ESO by dt with ``n_sub`` explicit-Euler sub-steps (reference, numpy)."""
    h = dt_s / n_sub
    z = np.array(z, dtype=float)
    for _ in range(n_sub):
        z = z + h * eso_derivative(z, x1, x2, g_x1, b, eta_eff, mu, delta)
    return z


@numba.njit(cache=True)
def _fal_scalar(e, mu, delta, lin_div):
    """fal of one error; ``lin_div`` = delta ** (1 - mu), computed once per kernel call."""
    a = abs(e)
    if a <= delta:
        return e / lin_div
    s = 1.0 if e > 0.0 else -1.0
    return s * a ** mu


@numba.njit(cache=True)
def fal_divisors(mu, delta):
    """fal's linear-zone divisors delta ** (1 - mu_k), k = 1..4 (the same doubles as in fal)."""
    return (delta ** (1.0 - mu[0]), delta ** (1.0 - mu[1]), delta ** (1.0 - mu[2]),
            delta ** (1.0 - mu[3]))


@numba.njit(cache=True)
def eso_step_one(z, i, h, n_sub, x1, x2, g_x1, b, eta_eff, mu, delta, lin, d):
    """:func:`eso_step_kernel` for aircraft ``i`` of ``z`` (4, N, 3): x1, x2, b (3,) and
    g_x1 (3, 3) are its inputs, h the sub-step, ``lin`` :func:`fal_divisors`, d (4, 3) scratch."""
    l0, l1, l2, l3 = lin
    for _ in range(n_sub):
        for k in range(3):
            e1 = z[Z1, i, k] - x1[k]
            e2 = z[Z2, i, k] - x2[k]
            gz = g_x1[k, 0] * z[Z2, i, 0] + g_x1[k, 1] * z[Z2, i, 1] + g_x1[k, 2] * z[Z2, i, 2]
            d[Z1, k] = -eta_eff[0] * _fal_scalar(e1, mu[0], delta, l0) + gz + z[Z3, i, k]
            d[Z2, k] = -eta_eff[1] * _fal_scalar(e2, mu[1], delta, l1) + b[k] + z[Z4, i, k]
            d[Z3, k] = -eta_eff[2] * _fal_scalar(e1, mu[2], delta, l2)
            d[Z4, k] = -eta_eff[3] * _fal_scalar(e2, mu[3], delta, l3)
        for k in range(3):
            for r in range(N_ESO):
                z[r, i, k] += h * d[r, k]


@numba.njit(cache=True)
def eso_step_kernel(z, dt_s, n_sub, x1, x2, g_x1, b, eta_eff, mu, delta):
    """numba twin of :func:`eso_step`; updates ``z`` (4, N, 3) in place."""
    h = dt_s / n_sub
    lin = fal_divisors(mu, delta)
    d = np.empty((N_ESO, 3))
    xi = np.empty((3, 3))  # one aircraft's x1, x2, b (copies: cheaper than views)
    gi = np.empty((3, 3))
    for i in range(z.shape[1]):
        for k in range(3):
            xi[0, k] = x1[i, k]
            xi[1, k] = x2[i, k]
            xi[2, k] = b[i, k]
            for j in range(3):
                gi[k, j] = g_x1[i, k, j]
        eso_step_one(z, i, h, n_sub, xi[0], xi[1], gi, xi[2], eta_eff, mu, delta, lin, d)


def _check_array(name: str, a, shape) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != shape:
        raise ValueError(f"ESO input {name} has shape {a.shape}; expected {shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"ESO input {name} contains a non-finite value: {a[~np.isfinite(a)][0]!r}")
    return a


class ExtendedStateObserver:
    """The Section-2.2 ESO for N aircraft.

    Parameters
    ----------
    n : int
        Number of aircraft.
    eta, mu : 4-tuples
        Observer gains and fal exponents (defaults: the paper's Section-4 values).
    delta : float
        fal linear-zone half-width (``FAL_DELTA``).
    bandwidth_scale : float
        s in eta -> (s eta1, s eta2, s^2 eta3, s^2 eta4); 1 = the paper.
    method : {"numba", "numpy"}
        :func:`eso_step_kernel` (default) or its numpy reference :func:`eso_step`.
    """

    def __init__(self, n: int, eta=PAPER_ETA, mu=PAPER_MU, delta: float = FAL_DELTA,
                 bandwidth_scale: float = PAPER_BANDWIDTH_SCALE, method: str = "numba"):
        if int(n) != n or n < 1:
            raise ValueError(f"ESO n = {n!r}; expected a positive integer number of aircraft")
        eta = np.asarray(eta, dtype=float)
        mu = np.asarray(mu, dtype=float)
        if eta.shape != (4,) or np.any(~np.isfinite(eta)) or np.any(eta <= 0):
            raise ValueError(f"ESO eta = {eta.tolist()!r}; expected four finite gains > 0")
        if mu.shape != (4,) or np.any(~(mu > 0)) or np.any(mu > 1):
            raise ValueError(f"ESO mu = {mu.tolist()!r}; expected four exponents in (0, 1]")
        if not (np.isfinite(delta) and delta > 0):
            raise ValueError(f"ESO delta = {delta!r}; expected a finite number > 0")
        if not (np.isfinite(bandwidth_scale) and bandwidth_scale > 0):
            raise ValueError(f"ESO bandwidth_scale = {bandwidth_scale!r}; expected > 0")
        self.n = int(n)
        self.eta = eta
        self.mu = mu
        self.delta = float(delta)
        self.bandwidth_scale = float(bandwidth_scale)
        self.eta_eff = effective_eta(eta, bandwidth_scale)
        if method not in ("numba", "numpy"):
            raise ValueError(f"ESO method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        self.z = np.zeros((ESO_STATE.size, self.n, 3))
        self._sub_cache: dict[float, int] = {}

    def reset(self, x1: np.ndarray, x2: np.ndarray) -> None:
        """Start at z1 = x1, z2 = x2, zero disturbance estimates."""
        self.z[Z1] = _check_array("x1", x1, (self.n, 3))
        self.z[Z2] = _check_array("x2", x2, (self.n, 3))
        self.z[Z3] = 0.0
        self.z[Z4] = 0.0

    def substeps(self, dt_s: float) -> int:
        """Euler sub-steps used for a control step of ``dt_s``."""
        k = self._sub_cache.get(dt_s)
        if k is None:
            k = substeps_for(dt_s, self.eta_eff, self.mu, self.delta)
            self._sub_cache[dt_s] = k
        return k

    def update(self, dt_s, x1_meas, x2_meas, g_x1, f, G, u, check: bool = True) -> None:
        """Advance the observer by one control step.

        Parameters
        ----------
        dt_s : float
            Control step (s), > 0.
        x1_meas, x2_meas : ndarray (N, 3)
            Measured attitude (rad) and body rates (rad/s).
        g_x1 : ndarray (N, 3, 3)
            g(x1) at the measured attitude.
        f : ndarray (N, 3)
            Nominal rate-model drift (rad/s^2).
        G : ndarray (N, 3, 3)
            Nominal control effectiveness (rad/s^2 per rad).
        u : ndarray (N, 3)
            Surfaces [elevator, aileron, rudder] applied over this step (rad).
        check : bool
            Check dt_s and the shapes and values of the arrays; False skips the checks
            for a caller that has made them.
        """
        n = self.n
        if check:
            dt_s = check_dt(dt_s)
            x1_meas = _check_array("x1_meas", x1_meas, (n, 3))
            x2_meas = _check_array("x2_meas", x2_meas, (n, 3))
            g_x1 = _check_array("g_x1", g_x1, (n, 3, 3))
            f = _check_array("f", f, (n, 3))
            G = _check_array("G", G, (n, 3, 3))
            u = _check_array("u", u, (n, 3))
        b = f + np.einsum("nij,nj->ni", G, u)
        self.step_with_b(dt_s, x1_meas, x2_meas, g_x1, b)

    def step_with_b(self, dt_s, x1, x2, g_x1, b) -> None:
        """Advance with b = f + G u already formed (no checks; hot path)."""
        n_sub = self.substeps(dt_s)
        if self.method == "numba":
            eso_step_kernel(self.z, dt_s, n_sub, x1, x2, g_x1, b, self.eta_eff, self.mu, self.delta)
        else:
            self.z = eso_step(self.z, dt_s, n_sub, x1, x2, g_x1, b, self.eta_eff, self.mu, self.delta)

    @property
    def z1(self) -> np.ndarray:
        """Attitude estimate (N, 3), rad."""
        return self.z[Z1].copy()

    @property
    def z2(self) -> np.ndarray:
        """Rate estimate (N, 3), rad/s."""
        return self.z[Z2].copy()

    @property
    def w1_hat(self) -> np.ndarray:
        """Estimate of w1 (z3), (N, 3), rad/s."""
        return self.z[Z3].copy()

    @property
    def w2_hat(self) -> np.ndarray:
        """Estimate of w2 (z4), (N, 3), rad/s^2."""
        return self.z[Z4].copy()
