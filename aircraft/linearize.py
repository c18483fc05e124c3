"""Linearisation of a trimmed fleet and identification of its rigid-body modes (docs/results.md
"Cross-validation").

The Jacobians come from central finite differences of
:meth:`aircraft.fdm.LinearizableFDM.derivative_at` — the same code for the analytic and the
JSBSim backend. The 12-state model is split into the classical longitudinal
[V, α, q, θ, h] / [throttle, δe] and lateral-directional [β, p, r, φ, ψ] / [δa, δr] parts
(``control.ss`` with named states), and the modes are read off the eigenvalues:

* longitudinal complex pairs, by natural frequency: short period (fast), phugoid (slow);
* lateral: the complex pair is the Dutch roll, the fastest real pole the roll
  subsidence, the slowest real pole the spiral.

Modes are identified on the 4-state subsystems without h and ψ (MODE_EXCLUDED_STATES):
ψ is a pure integrator and h adds a near-zero density mode that would otherwise be
confused with the spiral-scale real poles.

For JSBSim, :func:`fg_linearization` converts ``jsbsim.FGLinearization`` (ft, norm
commands) to the same SI/radian 12-state form, as an independent cross-check.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aircraft.state import CONTROL_NAMES, N_CONTROL, N_STATE, STATE_NAMES

# Central-difference steps, per state (SI, rad) and per input. Choice: small enough that
# the A4's piecewise-linear tables are not straddled across many breakpoints, large
# enough that JSBSim's double-precision accelerations keep ~8 significant digits.
STATE_STEP: tuple[float, ...] = (
    0.05,  # V, m/s
    1e-4, 1e-4,  # alpha, beta, rad
    1e-4, 1e-4, 1e-4,  # p, q, r, rad/s
    1e-4, 1e-4, 1e-4,  # phi, theta, psi, rad
    1.0, 1.0, 1.0,  # x, y, h, m
)
INPUT_STEP: tuple[float, ...] = (1e-3, 1e-4, 1e-4, 1e-4)  # throttle (1), surfaces (rad)

LONGITUDINAL_STATES: tuple[str, ...] = ("V", "alpha", "q", "theta", "h")
LONGITUDINAL_INPUTS: tuple[str, ...] = ("throttle", "elevator")
LATERAL_STATES: tuple[str, ...] = ("beta", "p", "r", "phi", "psi")
LATERAL_INPUTS: tuple[str, ...] = ("aileron", "rudder")
MODE_EXCLUDED_STATES: tuple[str, ...] = ("h", "psi")  # neutral integrators, see module doc
MODE_NAMES: tuple[str, ...] = ("short_period", "phugoid", "roll", "dutch_roll", "spiral")
OSCILLATORY_IM_TOL = 1e-6  # |Im λ| (rad/s) above which a pole counts as complex

# FGLinearization state order and units (docs/jsbsim.md §4).
class ModeIdentificationError(ValueError):
    """The eigenvalues do not have the classical pattern (two longitudinal complex pairs;
    one lateral complex pair and two real poles)."""


@dataclass(frozen=True)
class Mode:
    """One mode: eigenvalue λ (Im ≥ 0 for a pair), ωn = |λ| (rad/s), ζ = −Re λ / |λ|."""

    name: str
    eigenvalue: complex
    wn_rad_s: float
    zeta: float

    @classmethod
    def from_eigenvalue(cls, name: str, lam: complex) -> "Mode":
        lam = complex(lam.real, abs(lam.imag))
        wn = abs(lam)
        zeta = -lam.real / wn if wn > 0.0 else 1.0
        return cls(name, lam, float(wn), float(zeta))

    @classmethod
    def from_real_pair(cls, name: str, lam1: float, lam2: float) -> "Mode":
        """An overdamped second-order mode from its two real poles: the polynomial
        s² + 2ζωn s + ωn² = (s − λ1)(s − λ2), so ωn = √(λ1 λ2), ζ = −(λ1 + λ2) / (2ωn) ≥ 1; the
        eigenvalue kept is the slower pole (the F4N's short period at 3000 m, docs/aircraft.md)."""
        wn = float(np.sqrt(lam1 * lam2))
        zeta = float(-(lam1 + lam2) / (2.0 * wn))
        slow = lam1 if abs(lam1) < abs(lam2) else lam2
        return cls(name, complex(float(slow), 0.0), wn, zeta)

    def to_json(self) -> dict:
        """``{"eigenvalue": [re, im], "wn_rad_s", "zeta"}``."""
        return {"eigenvalue": [float(self.eigenvalue.real), float(self.eigenvalue.imag)],
                "wn_rad_s": self.wn_rad_s, "zeta": self.zeta}


@dataclass(frozen=True)
class Linearization:
    """ẋ ≈ A (x − x0) + B (u − u0) per aircraft, SI and radians, ``STATE_NAMES`` /
    ``CONTROL_NAMES`` order: A (N, 12, 12), B (N, 12, 4), x0 (N, 12), u0 (N, 4)."""

    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    u0: np.ndarray


def jacobians(fdm, X0: np.ndarray, U0: np.ndarray,
              state_step: tuple[float, ...] = STATE_STEP,
              input_step: tuple[float, ...] = INPUT_STEP) -> Linearization:
    """Central-difference Jacobians of ``fdm.derivative_at`` about (X0, U0), whole fleet.

    Parameters
    ----------
    fdm : LinearizableFDM
        Any backend with ``derivative_at(X (N, 12), U (N, 4)) -> (N, 12)``.
    X0, U0 : (N, 12) and (N, 4) arrays
        Operating point (usually the trim from ``fdm.reset``), SI and radians.
    state_step, input_step : sequences of 12 and 4 floats
        Central-difference half steps.

    Returns
    -------
    Linearization
        A[i, :, j] = (f(x0 + h e_j) − f(x0 − h e_j)) / 2h for aircraft i; B likewise.
        2 × (12 + 4) derivative evaluations, each for all N aircraft at once.
    """
    if not hasattr(fdm, "derivative_at"):
        raise TypeError(f"{type(fdm).__name__} has no derivative_at(X, controls); "
                        "expected an aircraft.fdm.LinearizableFDM backend")
    X0 = np.array(X0, dtype=float, ndmin=2)
    U0 = np.array(U0, dtype=float, ndmin=2)
    if X0.shape[1] != N_STATE or U0.shape != (X0.shape[0], N_CONTROL):
        raise ValueError(f"X0 and U0 must have shapes (N, {N_STATE}) and (N, {N_CONTROL}), "
                         f"got {X0.shape} and {U0.shape}")
    hx = np.asarray(state_step, dtype=float)
    hu = np.asarray(input_step, dtype=float)
    if hx.shape != (N_STATE,) or hu.shape != (N_CONTROL,) or np.any(hx <= 0) or np.any(hu <= 0):
        raise ValueError(f"state_step must be {N_STATE} and input_step {N_CONTROL} positive steps")
    n = X0.shape[0]
    A = np.empty((n, N_STATE, N_STATE))
    B = np.empty((n, N_STATE, N_CONTROL))
    for j in range(N_STATE):
        d = np.zeros(N_STATE)
        d[j] = hx[j]
        A[:, :, j] = (fdm.derivative_at(X0 + d, U0) - fdm.derivative_at(X0 - d, U0)) / (2 * hx[j])
    for j in range(N_CONTROL):
        d = np.zeros(N_CONTROL)
        d[j] = hu[j]
        B[:, :, j] = (fdm.derivative_at(X0, U0 + d) - fdm.derivative_at(X0, U0 - d)) / (2 * hu[j])
    return Linearization(A=A, B=B, x0=X0.copy(), u0=U0.copy())


def _index(names, universe, what):
    try:
        return [universe.index(nm) for nm in names]
    except ValueError:
        raise ValueError(f"{what} {list(names)}; expected names from {list(universe)}") from None


def subsystem(A: np.ndarray, B: np.ndarray, states, inputs):
    """Rows/columns ``states`` of A (12, 12) and rows ``states``, columns ``inputs`` of
    B (12, 4): returns (A_sub, B_sub)."""
    si = _index(states, STATE_NAMES, "states")
    ui = _index(inputs, CONTROL_NAMES, "inputs")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    return A[np.ix_(si, si)], B[np.ix_(si, ui)]


def split_models(A: np.ndarray, B: np.ndarray) -> dict:
    """``control.ss`` longitudinal and lateral-directional models of one aircraft.

    A (12, 12), B (12, 4) in ``STATE_NAMES`` / ``CONTROL_NAMES`` order. Outputs are the
    states. Returns ``{"longitudinal": ss, "lateral": ss}``.
    """
    import control

    out = {}
    for key, states, inputs in (("longitudinal", LONGITUDINAL_STATES, LONGITUDINAL_INPUTS),
                                ("lateral", LATERAL_STATES, LATERAL_INPUTS)):
        a, b = subsystem(A, B, states, inputs)
        out[key] = control.ss(a, b, np.eye(len(states)), np.zeros((len(states), len(inputs))),
                              states=list(states), inputs=list(inputs), outputs=list(states),
                              name=key)
    return out


def _mode_states(states):
    return tuple(s for s in states if s not in MODE_EXCLUDED_STATES)


def mode_eigenvalues(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of the 4-state longitudinal [V, α, q, θ] and lateral [β, p, r, φ]
    blocks of one aircraft's A (12, 12)."""
    zero_b = np.zeros((N_STATE, N_CONTROL))
    a_lon, _ = subsystem(A, zero_b, _mode_states(LONGITUDINAL_STATES), LONGITUDINAL_INPUTS)
    a_lat, _ = subsystem(A, zero_b, _mode_states(LATERAL_STATES), LATERAL_INPUTS)
    return np.linalg.eigvals(a_lon), np.linalg.eigvals(a_lat)


def identify_modes(lon_eigs, lat_eigs) -> dict[str, Mode]:
    """Name the modes from longitudinal (4) and lateral (4) eigenvalues.

    Returns ``{name: Mode}`` for :data:`MODE_NAMES`.

    Raises
    ------
    ModeIdentificationError
        The longitudinal poles are not two complex pairs (or one slow pair and two stable real
        poles faster than it: an overdamped short period, :meth:`Mode.from_real_pair`), or the
        lateral poles are not one complex pair and two real poles; the message lists the
        eigenvalues.
    """
    lon = np.asarray(lon_eigs, dtype=complex).ravel()
    lat = np.asarray(lat_eigs, dtype=complex).ravel()
    pairs = sorted((l for l in lon if l.imag > OSCILLATORY_IM_TOL), key=abs)
    lon_real = [l.real for l in lon if abs(l.imag) <= OSCILLATORY_IM_TOL]
    short_period = None
    if (len(pairs) == 1 and len(lon_real) == 2 and max(lon_real) < 0.0
            and min(abs(v) for v in lon_real) > abs(pairs[0])):
        short_period = Mode.from_real_pair("short_period", *lon_real)
    elif len(pairs) != 2:
        raise ModeIdentificationError(
            f"longitudinal eigenvalues {np.round(lon, 5).tolist()}: expected two complex "
            "pairs (short period and phugoid)")
    lat_pairs = [l for l in lat if l.imag > OSCILLATORY_IM_TOL]
    real = sorted((l for l in lat if abs(l.imag) <= OSCILLATORY_IM_TOL), key=lambda l: l.real)
    if len(lat_pairs) != 1 or len(real) != 2:
        raise ModeIdentificationError(
            f"lateral eigenvalues {np.round(lat, 5).tolist()}: expected one complex pair "
            "(Dutch roll) and two real poles (roll, spiral)")
    return {
        "short_period": short_period or Mode.from_eigenvalue("short_period", pairs[1]),
        "phugoid": Mode.from_eigenvalue("phugoid", pairs[0]),
        "roll": Mode.from_eigenvalue("roll", real[0]),  # most negative: fastest
        "dutch_roll": Mode.from_eigenvalue("dutch_roll", lat_pairs[0]),
        "spiral": Mode.from_eigenvalue("spiral", real[1]),  # closest to the origin
    }


def modes_of(A: np.ndarray) -> dict[str, Mode]:
    """:func:`identify_modes` of one aircraft's A (12, 12)."""
    return identify_modes(*mode_eigenvalues(A))


def fg_linearization(fleet, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``jsbsim.FGLinearization`` of aircraft ``i`` of a trimmed JSBSimFleet, in SI/radians:
    (A (12, 12), B (12, 4)) in ``STATE_NAMES`` / ``CONTROL_NAMES`` order. The conversion from
    JSBSim's feet and norm commands lives in :meth:`JSBSimFleet.fg_linearization`, the one
    module that knows JSBSim's units."""
    return fleet.fg_linearization(i)


__all__ = ["Linearization", "Mode", "ModeIdentificationError", "jacobians", "split_models",
           "subsystem", "mode_eigenvalues", "identify_modes", "modes_of", "fg_linearization",
           "MODE_NAMES", "STATE_STEP", "INPUT_STEP"]
