"""The own navigation state of each aircraft, and the velocity vector it reports.

An aircraft navigates on its own sensors. The mission hands the guidance the navigation
state (the FDM's state in still air; speed over the ground and course in wind); this module
turns a state into the velocity vector that is reported to the others and used to
dead-reckon their reports.
"""
from __future__ import annotations

import numba
import numpy as np

from aircraft import S

__all__ = ["velocity", "velocity_kernel"]

_IV, _IALPHA, _ITHETA, _IPSI = int(S.V), int(S.alpha), int(S.theta), int(S.psi)


def velocity(X: np.ndarray) -> np.ndarray:
    """Ground velocity (..., 3) [x_dot, y_dot, h_dot] (m/s) of states (..., 12), for dead reckoning.

    gamma = theta - alpha (wings level, sideslip neglected), ground track = heading psi::

        x_dot = V cos(gamma) cos(psi),  y_dot = V cos(gamma) sin(psi),  h_dot = V sin(gamma).
    """
    X = np.asarray(X, dtype=float)
    V = X[..., S.V]
    gam = X[..., S.theta] - X[..., S.alpha]
    psi = X[..., S.psi]
    Vc = V * np.cos(gam)
    return np.stack([Vc * np.cos(psi), Vc * np.sin(psi), V * np.sin(gam)], axis=-1)


@numba.njit(cache=True)
def velocity_kernel(X):
    """numba version of :func:`velocity` for a fleet (N, 12) -> (N, 3) (to rounding: libm's cos and sin)."""
    n = X.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        V = X[i, _IV]
        gam = X[i, _ITHETA] - X[i, _IALPHA]
        Vc = V * np.cos(gam)
        psi = X[i, _IPSI]
        out[i, 0] = Vc * np.cos(psi)
        out[i, 1] = Vc * np.sin(psi)
        out[i, 2] = V * np.sin(gam)
    return out


