"""Assembly points from the reference point M0 and the formation offsets (Section 3.3).

Offsets are given in the formation frame (forward, right, up) in metres; the formation
heading psi_f is measured from +x (north) towards +y (east). World displacement of an
offset (f, r, u): ``dx = f cos psi_f - r sin psi_f``, ``dy = f sin psi_f + r cos psi_f``,
``dh = u`` (right of a north-heading formation is east, +y).

M0 is the GEOMETRIC CENTRE of the assembly points (Section 3.3), so
``M_i = M0 + Rot(psi_f) (offset_i - mean(offsets))``.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "PAPER_LOOSE_OFFSETS_M", "PAPER_TIGHT_OFFSETS_M", "PAPER_REFERENCE_POINT_M",
    "PAPER_FORMATION_HEADING_RAD", "check_offsets", "offsets_to_world", "assembly_points",
]

# The paper's formations (Section 4; signs lost in the text: choice, a V behind the leader
# with point 2 on the left (west for a north-heading formation) and point 3 on the right,
# so the Dubins paths of aircraft 2 (starting east of 3) and 3 cross: the paper's encounter).
PAPER_LOOSE_OFFSETS_M = np.array([
    [0.0, 0.0, 0.0], [-1500.0, -1500.0, 0.0], [-1500.0, 1500.0, 0.0],
    [-3000.0, -3000.0, 0.0], [-3000.0, 3000.0, 0.0]])
PAPER_TIGHT_OFFSETS_M = np.array([
    [0.0, 0.0, 0.0], [-650.0, -650.0, 100.0], [-650.0, 650.0, 100.0],
    [-1300.0, -1300.0, 100.0], [-1300.0, 1300.0, 100.0]])
PAPER_REFERENCE_POINT_M = np.array([5000.0, 0.0, 3000.0])
# Choice: the formation flies north (psi_f = 0, +x). M0 lies at x = +5000 m, east-west
# centred, and three of the five aircraft start west-south-west of it (x = -9000..-10000 m),
# so a north heading gives them short, mostly straight paths; the two starting north of M0
# turn back. Arrival heading at every point = the formation heading.
PAPER_FORMATION_HEADING_RAD = 0.0


def check_offsets(offsets_m, n_aircraft: int | None = None, name: str = "offsets_m") -> np.ndarray:
    """Validate (N, 3) offsets: finite, distinct, one per aircraft. Returns a float copy."""
    off = np.asarray(offsets_m, dtype=float)
    if off.ndim != 2 or off.shape[1] != 3:
        raise ValueError(f"{name}: shape {off.shape}; expected (N, 3) (forward, right, up) in metres")
    if not np.all(np.isfinite(off)):
        i = int(np.argwhere(~np.isfinite(off))[0, 0])
        raise ValueError(f"{name}[{i}] = {off[i].tolist()}: expected finite numbers")
    if n_aircraft is not None and off.shape[0] != n_aircraft:
        raise ValueError(f"{name}: {off.shape[0]} offsets for {n_aircraft} aircraft; "
                         "expected one per aircraft")
    d = np.linalg.norm(off[:, None, :] - off[None, :, :], axis=-1) + np.eye(off.shape[0]) * 1e18
    i, j = np.unravel_index(np.argmin(d), d.shape)
    if off.shape[0] > 1 and d[i, j] < 1e-6:
        raise ValueError(f"{name}: offsets {min(i, j) + 1} and {max(i, j) + 1} are the same point "
                         f"{off[i].tolist()}; expected distinct offsets")
    return off.copy()


def offsets_to_world(offsets_m, heading_rad: float) -> np.ndarray:
    """Rotate (N, 3) (forward, right, up) offsets into (dx north, dy east, dh up)."""
    off = np.asarray(offsets_m, dtype=float)
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return np.column_stack([off[:, 0] * c - off[:, 1] * s, off[:, 0] * s + off[:, 1] * c, off[:, 2]])


def assembly_points(reference_point_m, offsets_m, heading_rad: float,
                    n_aircraft: int | None = None) -> np.ndarray:
    """Assembly points M_1..M_N, (N, 3) x, y, h in metres, whose geometric centre is M0.

    Parameters
    ----------
    reference_point_m : (3,) array, M0
    offsets_m : (N, 3) array, formation-frame (forward, right, up) offsets
    heading_rad : float, formation heading psi_f
    n_aircraft : int, optional; if given the number of offsets must equal it

    Raises
    ------
    ValueError
        Wrong shapes, NaN, duplicate offsets, or fewer/more offsets than aircraft.
    """
    m0 = np.asarray(reference_point_m, dtype=float).reshape(-1)
    if m0.shape != (3,) or not np.all(np.isfinite(m0)):
        raise ValueError(f"reference_point_m = {reference_point_m!r}; expected a finite (x, y, h) in metres")
    if not np.isfinite(heading_rad):
        raise ValueError(f"heading_rad = {heading_rad!r}; expected a finite formation heading")
    off = check_offsets(offsets_m, n_aircraft)
    return m0 + offsets_to_world(off - off.mean(axis=0), heading_rad)
