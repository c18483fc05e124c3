"""Artificial potential field for collision avoidance (Section 3.2).

Potential of a pair at distance z (m), for z in (z_min, z_max], zero beyond z_max::

    Phi0(z) = b / (exp(z/c) - exp(z_min/c))           (-> +inf as z -> z_min+)
    g(z)    = -dPhi0/dz = (b/c) exp(z/c) / (exp(z/c) - exp(z_min/c))^2
    Phi(z)  = Phi0(z) - Phi0(z_max) - g(z_max) (z_max - z)

The two subtracted terms make both Phi and the force continuous at z_max (the paper's
Phi0 jumps to 0 there); Phi stays non-negative and decreasing on (z_min, z_max]. The
force on aircraft i from j is ``f_ij = (g(z) - g(z_max)) (p_i - p_j) / z`` (away from j),
``F_i = sum_j mask_ij f_ij``, and the commands are V_g1 = |F_i|, psi_g1 = atan2(F_y, F_x),
theta_g1 = atan2(F_z, |F_xy|) (Section 3.2).

With the defaults g(z_max) = 19.7 m/s. ``ApfParams.continuous_force = False`` gives the
paper's field as written: Phi = Phi0 - Phi0(z_max) (the constant does not change the force)
and f_ij = g(z) (p_i - p_j) / z, a force that drops from 19.7 m/s to 0 at z_max.

Because the paper turns |F| into a speed command, F is a velocity in m/s and b has units
m^2/s. Recommended use in the mission: add F to the path-following velocity vector
(:func:`blend_velocity`), which leaves the path commands unchanged wherever F = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from aircraft import S
from simbase.schema import FieldError, Section, param

__all__ = [
    "ApfParams", "edge_force", "potential", "force_magnitude", "MAX_PAIR_FORCE_MPS", "repulsive_force",
    "repulsive_force_kernel", "ForceCommand", "commands_from_force", "blend_velocity",
]

_IX, _IY, _IH = int(S.x), int(S.y), int(S.h)
_POS = slice(_IX, _IH + 1)


@dataclass(frozen=True)
class ApfParams(Section):
    """Potential-field parameters of Section 3.2 (the paper gives no values: all choices).

    With the defaults the pair force is about 772 m/s at 300 m, 113 m/s at 500 m, 26 m/s
    at 700 m and 0 at z_max = 900 m (:func:`force_magnitude`; without ``continuous_force``
    each is 19.7 m/s larger and the force drops from 19.7 m/s to 0 at z_max), a velocity correction
    comparable to the 130-170 m/s flight speed where a collision is near and negligible far
    out. z_min = 150 m is the collision radius (two A4 wingspans, 8.4 m, are far inside it).
    """

    b: float = param(1.0e5, "scale of the potential Phi (F is a velocity correction)", unit="m^2/s",
                     lo=0.0, lo_open=True)
    c_m: float = param(300.0, "decay length c of the potential", unit="m", lo=0.0, lo_open=True)
    z_min_m: float = param(150.0, "collision radius: closer than this counts as a collision; Phi is "
                           "infinite here", unit="m", lo=0.0, lo_open=True)
    z_max_m: float = param(900.0, "range of the field (must be below the tight formation's nearest "
                           "spacing and at most R_c)", unit="m", lo=0.0, lo_open=True)
    continuous_force: bool = param(True, "subtract the force at z_max, so that the force is continuous there "
                                   "(the paper's Phi as written: False, the force drops to 0 at z_max)")
    tight_range_m: float | None = param(
        None, "in TIGHT, an aircraft feels the field only of aircraft closer than this: the tight slots are "
        "about z_max apart, and the field of a neighbour a few hundred metres off its slot can hold the "
        "consensus pull (a deadlock; docs/model.md 9.3)", unit="m", lo=0.0, lo_open=True, optional=True,
        default_text="none: z_max, the paper's field")

    def check(self):
        if not self.z_min_m < self.z_max_m:
            raise FieldError("z_max_m", self.z_max_m, f"a value above z_min_m = {self.z_min_m:g} m")
        if self.tight_range_m is not None and not self.z_min_m < self.tight_range_m <= self.z_max_m:
            raise FieldError("tight_range_m", self.tight_range_m,
                             f"a range in (z_min_m, z_max_m] = ({self.z_min_m:g}, {self.z_max_m:g}] m")


def _g(z, p: ApfParams):
    """-dPhi0/dz for z > z_min (float array)."""
    ez = np.exp((z - p.z_min_m) / p.c_m)  # exp(z/c) / exp(z_min/c), scaled to avoid overflow
    return (p.b / p.c_m) * np.exp(-p.z_min_m / p.c_m) * ez / (ez - 1.0) ** 2


def edge_force(params: ApfParams) -> float:
    """The force subtracted everywhere inside the range, g(z_max) (m/s); 0 without ``continuous_force``."""
    return float(_g(params.z_max_m, params)) if params.continuous_force else 0.0


def potential(z_m, params: ApfParams) -> np.ndarray:
    """Phi(z) in the units of b (m^2/s): +inf for z <= z_min, 0 for z > z_max."""
    p = params
    z = np.asarray(z_m, dtype=float)
    inside = (z > p.z_min_m) & (z <= p.z_max_m)
    zi = np.where(inside, z, p.z_max_m)
    ez = np.exp((zi - p.z_min_m) / p.c_m)
    ezm = np.exp((p.z_max_m - p.z_min_m) / p.c_m)
    scale = p.b * math.exp(-p.z_min_m / p.c_m)
    phi = scale / (ez - 1.0) - scale / (ezm - 1.0) - edge_force(p) * (p.z_max_m - zi)
    return np.where(z <= p.z_min_m, np.inf, np.where(inside, phi, 0.0))


def force_magnitude(z_m, params: ApfParams) -> np.ndarray:
    """-dPhi/dz (m/s): ``g(z) - g(z_max)`` (``g(z)`` without ``continuous_force``) inside (z_min, z_max],
    0 beyond, +inf at or below z_min."""
    p = params
    z = np.asarray(z_m, dtype=float)
    inside = (z > p.z_min_m) & (z <= p.z_max_m)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        g = _g(np.where(inside, z, p.z_max_m), p) - edge_force(p)
    return np.where(z <= p.z_min_m, np.inf, np.where(inside, g, 0.0))


MAX_PAIR_FORCE_MPS = 1.0e4  # per-pair cap: a pair at or inside z_min (Phi infinite) gets a large finite push


def repulsive_force(X: np.ndarray, mask: np.ndarray, params: ApfParams, Xh: np.ndarray | None = None,
                    max_force_mps: float = MAX_PAIR_FORCE_MPS, method: str = "numba") -> np.ndarray:
    """Resultant repulsion F_i (m/s) on each aircraft (Section 3.2).

    Parameters
    ----------
    X : (N, 12) fleet state (own positions in columns x, y, h, m)
    mask : (N, N) array
        Nonzero where aircraft i knows j's position, so j can repel i: with the variable
        topology pass ``Topology.A`` (every pair within R_c, and G1 links); with a static
        topology pass ``A1`` (G1 neighbours only: pairs that do not communicate do not repel,
        the failure the paper's variable topology fixes).
    params : ApfParams
    Xh : (N, N, 12), optional
        What each aircraft knows of the others (``Xh[i, j]``; the true states when None): the
        pair force acts along p_i - p_hat_ij at z_ij = |p_i - p_hat_ij|.
    max_force_mps : float
        Per-pair magnitude cap, so that a pair at or inside z_min (where Phi is infinite)
        yields a large finite push instead of inf/NaN.
    method : {"numba", "numpy"}
        :func:`repulsive_force_kernel` or the numpy code of this function (its reference).

    Returns
    -------
    (N, 3) array F, ``F[i] = sum_j mask[i, j] f_ij``, f_ij pointing from j to i.
    """
    from assembly.topology import perfect_beliefs

    X = np.ascontiguousarray(X, dtype=float)
    Xh = perfect_beliefs(X) if Xh is None else np.ascontiguousarray(Xh, dtype=float)
    m = np.ascontiguousarray(np.asarray(mask) != 0)
    if method == "numba":
        return repulsive_force_kernel(X, Xh, m, float(params.b), float(params.c_m), float(params.z_min_m),
                                      float(params.z_max_m), float(max_force_mps),
                                      bool(params.continuous_force))
    if method != "numpy":
        raise ValueError(f"repulsive_force method = {method!r}; expected 'numba' or 'numpy'")
    diff = X[:, None, _POS] - Xh[:, :, _POS]  # p_i - p_hat_ij
    z = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    active = m & (z <= params.z_max_m)
    np.fill_diagonal(active, False)
    if not active.any():
        return np.zeros((X.shape[0], 3))
    mag = np.where(
        active, np.minimum(force_magnitude(np.where(active, z, params.z_max_m), params), max_force_mps),
        0.0)
    # coincident aircraft: no direction; push along +x for the lower index (deterministic)
    zs = np.where(z > 0.0, z, 1.0)
    unit = diff / zs[..., None]
    same = active & (z <= 0.0)
    if same.any():
        i, j = np.nonzero(same)
        unit[i, j] = np.where((i < j)[:, None], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    return np.einsum("ij,ijk->ik", mag, unit)


@numba.njit(cache=True)
def repulsive_force_kernel(X, Xh, mask, b, c, z_min, z_max, max_force, continuous):
    """numba twin of :func:`repulsive_force` (same arithmetic as :func:`force_magnitude`;
    ``continuous``: subtract the force at z_max)."""
    n = X.shape[0]
    F = np.zeros((n, 3))
    scale = (b / c) * math.exp(-z_min / c)
    ezm = math.exp((z_max - z_min) / c)
    g_max = scale * ezm / ((ezm - 1.0) * (ezm - 1.0)) if continuous else 0.0
    for i in range(n):
        for j in range(n):
            if i == j or not mask[i, j]:
                continue
            d0 = X[i, _IX] - Xh[i, j, _IX]
            d1 = X[i, _IY] - Xh[i, j, _IY]
            d2 = X[i, _IH] - Xh[i, j, _IH]
            z = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if z > z_max:
                continue
            if z <= z_min:
                f = max_force
            else:
                e = math.exp((z - z_min) / c)
                f = scale * e / ((e - 1.0) * (e - 1.0)) - g_max
                f = f if f <= max_force else max_force
            if z > 0.0:
                F[i, 0] += f * d0 / z
                F[i, 1] += f * d1 / z
                F[i, 2] += f * d2 / z
            else:  # coincident: push along +x for the lower index
                F[i, 0] += -f if i < j else f
    return F


class ForceCommand(NamedTuple):
    """Commands from the repulsion (Section 3.2), each (N,)."""

    speed_mps: np.ndarray  # V_g1 = |F|
    heading_rad: np.ndarray  # psi_g1 = atan2(F_y, F_x); 0 where F = 0
    pitch_rad: np.ndarray  # theta_g1 = atan2(F_z, |F_xy|); 0 where F = 0


def commands_from_force(F: np.ndarray) -> ForceCommand:
    """V_g1, psi_g1, theta_g1 from the resultant force F (N, 3) (Section 3.2).

    The paper's arctan of ratios is read as atan2 so that the heading covers all four
    quadrants; psi is from +x (north) towards +y (east).
    """
    F = np.asarray(F, dtype=float)
    hxy = np.hypot(F[:, 0], F[:, 1])
    return ForceCommand(np.sqrt(hxy ** 2 + F[:, 2] ** 2), np.arctan2(F[:, 1], F[:, 0]),
                        np.arctan2(F[:, 2], hxy))


def blend_velocity(speed_mps, heading_rad, flight_path_rad, F: np.ndarray) -> ForceCommand:
    """Add the repulsion F (m/s) to the velocity vector (V, psi, gamma): returns (V', psi', gamma').

    Where F = 0 the commands come back unchanged; the caller clips V' to [V_min, V_max].
    """
    V = np.asarray(speed_mps, dtype=float)
    psi = np.asarray(heading_rad, dtype=float)
    gam = np.asarray(flight_path_rad, dtype=float)
    v = np.stack([V * np.cos(gam) * np.cos(psi), V * np.cos(gam) * np.sin(psi), V * np.sin(gam)], axis=-1)
    return commands_from_force(v + np.asarray(F, dtype=float))
