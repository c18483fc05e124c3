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

from simbase.layout import Layout

__all__ = [
    "STATE_LAYOUT", "CONTROL_LAYOUT", "STATE_NAMES", "STATE_UNITS", "CONTROL_NAMES", "CONTROL_UNITS",
    "N_STATE", "N_CONTROL", "S", "C", "COL_V", "COL_ALPHA", "COL_BETA", "COL_P", "COL_Q", "COL_R", "COL_PHI",
    "COL_THETA", "COL_PSI", "COL_X", "COL_Y", "COL_H", "COL_THROTTLE", "COL_ELEVATOR", "COL_AILERON",
    "COL_RUDDER", "ATTITUDE", "RATES", "POSITION", "SURFACES", "AircraftState", "check_fleet_state",
    "check_dt", "fleet_frame",
]

# The one declaration of each layout: (name, unit) in column order.
_STATE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("V", "m/s"), ("alpha", "rad"), ("beta", "rad"), ("p", "rad/s"), ("q", "rad/s"), ("r", "rad/s"),
    ("phi", "rad"), ("theta", "rad"), ("psi", "rad"), ("x", "m"), ("y", "m"), ("h", "m"),
)
_CONTROL_COLUMNS: tuple[tuple[str, str], ...] = (
    ("throttle", "1"), ("elevator", "rad"), ("aileron", "rad"), ("rudder", "rad"),
)
STATE_LAYOUT = Layout("aircraft state", [(name, 1) for name, _ in _STATE_COLUMNS])
CONTROL_LAYOUT = Layout("aircraft controls", [(name, 1) for name, _ in _CONTROL_COLUMNS])
STATE_NAMES: tuple[str, ...] = STATE_LAYOUT.names
STATE_UNITS: tuple[str, ...] = tuple(unit for _, unit in _STATE_COLUMNS)
CONTROL_NAMES: tuple[str, ...] = CONTROL_LAYOUT.names
CONTROL_UNITS: tuple[str, ...] = tuple(unit for _, unit in _CONTROL_COLUMNS)
N_STATE = STATE_LAYOUT.size
N_CONTROL = CONTROL_LAYOUT.size

S = IntEnum("S", {name: getattr(STATE_LAYOUT, name) for name in STATE_NAMES}, module=__name__)
S.__doc__ = "Column index of each state in a fleet array (from ``STATE_LAYOUT``)."
C = IntEnum("C", {name: getattr(CONTROL_LAYOUT, name) for name in CONTROL_NAMES}, module=__name__)
C.__doc__ = "Column index of each control in a fleet control array (from ``CONTROL_LAYOUT``)."

# The same offsets as plain ints, for numba kernels (a module-level int is a compile-time
# constant there): X[i, COL_PHI], never X[i, 6].
(COL_V, COL_ALPHA, COL_BETA, COL_P, COL_Q, COL_R, COL_PHI, COL_THETA, COL_PSI,
 COL_X, COL_Y, COL_H) = (int(S[name]) for name in STATE_NAMES)
COL_THROTTLE, COL_ELEVATOR, COL_AILERON, COL_RUDDER = (int(C[name]) for name in CONTROL_NAMES)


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
        raise ValueError(f"{what}: aircraft {i + 1} has {STATE_NAMES[j]} = {float(X[i, j])!r}; "
                         "expected a finite number")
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
