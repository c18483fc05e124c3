"""Named state and control vectors for one aircraft and for a fleet.

The paper's state X = [V, alpha, beta, p, q, r, phi, theta, psi, x, y, h] (eq. 1) in SI
and radians: V true airspeed (m/s), alpha/beta aerodynamic angles, p/q/r body rates
(rad/s), phi/theta/psi Euler angles, x north, y east, h up (m).

A fleet is an ``(N, 12)`` float array whose columns are ``STATE_NAMES``; index it with
:class:`S` (``X[:, S.V]``), never with bare numbers. Controls are ``(N, 4)`` arrays with
columns ``CONTROL_NAMES``: throttle in [0, 1], surfaces in radians with the JSBSim A4's
sign convention (negative elevator = nose up). The controllers never assume a sign: they
invert the control-effectiveness matrix of the nominal model.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np

STATE_NAMES: tuple[str, ...] = (
    "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "x", "y", "h",
)
STATE_UNITS: tuple[str, ...] = (
    "m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "m", "m", "m",
)
CONTROL_NAMES: tuple[str, ...] = ("throttle", "elevator", "aileron", "rudder")
CONTROL_UNITS: tuple[str, ...] = ("1", "rad", "rad", "rad")
N_STATE = len(STATE_NAMES)
N_CONTROL = len(CONTROL_NAMES)


class S(IntEnum):
    """Column index of each state in a fleet array."""

    V = 0
    alpha = 1
    beta = 2
    p = 3
    q = 4
    r = 5
    phi = 6
    theta = 7
    psi = 8
    x = 9
    y = 10
    h = 11


class C(IntEnum):
    """Column index of each control in a fleet control array."""

    throttle = 0
    elevator = 1
    aileron = 2
    rudder = 3


# Convenient slices for the two halves of the attitude loop (Section 2.2).
ATTITUDE = slice(S.phi, S.psi + 1)  # x1 = [phi, theta, psi]
RATES = slice(S.p, S.r + 1)  # x2 = [p, q, r]
POSITION = slice(S.x, S.h + 1)  # [x, y, h]
SURFACES = slice(C.elevator, C.rudder + 1)  # [elevator, aileron, rudder]


@dataclass(frozen=True)
class AircraftState:
    """One aircraft's state, SI and radians (see module docstring)."""

    V: float
    alpha: float
    beta: float
    p: float
    q: float
    r: float
    phi: float
    theta: float
    psi: float
    x: float
    y: float
    h: float

    def to_array(self) -> np.ndarray:
        """Return the state as a ``(12,)`` array in ``STATE_NAMES`` order."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=float)

    @classmethod
    def from_array(cls, x: np.ndarray) -> "AircraftState":
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (N_STATE,):
            raise ValueError(f"state must have {N_STATE} entries {STATE_NAMES}, got shape {x.shape}")
        return cls(*map(float, x))


def check_fleet_state(X: np.ndarray, what: str = "state") -> np.ndarray:
    """Validate a fleet state array and return it as a float ``(N, 12)`` array.

    Raises
    ------
    ValueError
        If the shape is wrong or any entry is NaN or infinite; the message names the
        aircraft (1-based, as in the paper) and the state.
    """
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X.reshape(1, -1)
    if X.ndim != 2 or X.shape[1] != N_STATE:
        raise ValueError(f"{what} must have shape (N, {N_STATE}) with columns {STATE_NAMES}, got {X.shape}")
    bad = ~np.isfinite(X)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{what}: aircraft {i + 1} has {STATE_NAMES[j]} = {float(X[i, j])!r}; expected a finite number")
    return X


def check_dt(dt_s: float, what: str = "dt_s") -> float:
    """Return ``dt_s`` as a float after checking it is finite and positive."""
    dt = float(dt_s)
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"{what} = {dt_s!r}; expected a finite time step > 0 s")
    return dt


def fleet_frame(X: np.ndarray, t_s: float | None = None):
    """Return a fleet state as a pandas DataFrame with named columns (one row per aircraft)."""
    import pandas as pd

    X = check_fleet_state(X)
    df = pd.DataFrame(X, columns=list(STATE_NAMES))
    df.insert(0, "aircraft", np.arange(1, X.shape[0] + 1))
    if t_s is not None:
        df.insert(0, "t", float(t_s))
    return df
