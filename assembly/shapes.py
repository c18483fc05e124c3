"""Formation shapes for any number of aircraft: slot offsets in the formation frame (Section 3.3).

:func:`formation_offsets` returns (N, 3) offsets (forward, right, up) in metres in the
formation frame of :mod:`assembly.formation` (forward along the formation heading, right
to starboard, up), relative to slot 1, the leader at the front, at (0, 0, 0). Every shape is
built so that each slot's nearest neighbour is exactly ``spacing_m`` away horizontally
(tested for N = 2..100): ``spacing_m`` is the nearest-neighbour distance, not the step
along each axis.

Shapes (``rank`` is the number used by the vertical rule "per_row"):

* ``"v"``: two straight arms behind the leader at ``v_half_angle_rad`` either side of the
  rearward axis. Slots 2, 4, 6, ... go down the left arm and 3, 5, 7, ... down the right
  arm (the paper's numbering: point 2 left, point 3 right); arm position r (rank r) is at
  forward ``-r s cos(angle)``, right ``-+r s sin(angle)``. Needs angle in [pi/6, pi/2] (below
  pi/6 the two arms are closer than s). The paper's Section 4 offsets are this V with
  angle pi/4 and s = 1500 sqrt(2) m (loose: 1500 m back and 1500 m out per row) and
  s = 650 sqrt(2) m with a 100 m "wingmen" step (tight).
* ``"echelon"``: one straight line behind the leader to ``echelon_side`` ("right" or
  "left") at ``echelon_angle_rad`` from the rearward axis (0: a trail column, pi/2: a line
  abreast to that side); slot k + 1 at k s along it (rank k).
* ``"line_abreast"``: the leader in the middle; slots 2, 4, ... to the left and 3, 5, ... to
  the right, r s out (rank r).
* ``"diamond"``: the lattice spanned by the two V arm directions (``v_half_angle_rad``, in
  [pi/6, pi/3] so that the lattice's shortest vectors are the arm steps), points (a, b) =
  a steps down the left arm plus b down the right, 0 <= a, b < ceil(sqrt(N)): a full
  diamond for N = 1, 4, 9, 16, ... Filled by row a + b (the rank) from the front, in a row
  the centre first, then outwards, left before right.
* ``"grid"``: rows of ``grid_columns`` slots (default ceil(sqrt(N))), s apart across and s
  from row to row (rank = row); the front row holds the leader at the centre (left of
  centre for an even column count, so that row has one more slot to the right); every row
  is filled from the centre outwards, left before right, the last row possibly partly.

Vertical rule (``vertical_rule``): ``"wingmen"`` puts every slot but the leader
``vertical_step_m`` above the leader (the paper's tight formation: the wingmen step up
100 m); ``"per_row"`` puts a slot of rank r at ``r * vertical_step_m``.

:func:`check_tight_spacing` checks a tight formation against the potential field:
z_min < z_max < the nearest 3-D spacing of the slots.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["SHAPES", "VERTICAL_RULES", "formation_offsets", "nearest_spacing_m", "check_tight_spacing"]

SHAPES: tuple[str, ...] = ("v", "echelon", "line_abreast", "diamond", "grid")
VERTICAL_RULES: tuple[str, ...] = ("wingmen", "per_row")


def _number(v, name: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> float:
    number = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    if not number or not math.isfinite(v):
        raise ValueError(f"{name} = {v!r}; expected a finite number")
    v = float(v)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"{name} = {v!r}; expected {'>' if lo_open else '>='} {lo:g}"
                         + ("" if hi is None else f" and <= {hi:g}"))
    if hi is not None and v > hi:
        raise ValueError(f"{name} = {v!r}; expected a value in [{lo:g}, {hi:g}]")
    return v


def _centre_out(values) -> np.ndarray:
    """Indices of ``values`` (lateral positions, right positive) from the centre outwards, left first."""
    v = np.asarray(values, dtype=float)
    return np.lexsort((v, np.round(np.abs(v), 9)))


def _v(n, s, half):
    k = np.arange(n)
    rank = (k + 1) // 2
    side = np.where(k % 2 == 1, -1.0, 1.0)  # slots 2, 4, ... (k odd) on the left
    return np.column_stack([-rank * s * math.cos(half), side * rank * s * math.sin(half)]), rank


def _echelon(n, s, angle, side):
    k = np.arange(n)
    sign = 1.0 if side == "right" else -1.0
    return np.column_stack([-k * s * math.cos(angle), sign * k * s * math.sin(angle)]), k


def _line_abreast(n, s):
    k = np.arange(n)
    rank = (k + 1) // 2
    return np.column_stack([np.zeros(n), np.where(k % 2 == 1, -1.0, 1.0) * rank * s]), rank


def _diamond(n, s, half):
    m = max(1, math.ceil(math.sqrt(n)))
    a, b = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    a, b = a.ravel(), b.ravel()
    order = np.lexsort((-(a - b), np.abs(a - b), a + b))[:n]  # row, then centre out, left (a > b) first
    a, b = a[order], b[order]
    fwd = -(a + b) * s * math.cos(half)
    right = (b - a) * s * math.sin(half)
    return np.column_stack([fwd, right]), a + b


def _grid(n, s, columns):
    c = columns if columns is not None else max(1, math.ceil(math.sqrt(n)))
    lateral = (np.arange(c) - (c - 1) / 2.0) * s
    row_order = lateral[_centre_out(lateral)]
    row_order = row_order - row_order[0]  # the leader (centre, or left of centre) at 0
    k = np.arange(n)
    row, pos = k // c, k % c
    return np.column_stack([-row * s, row_order[pos]]), row


def formation_offsets(shape: str, n: int, spacing_m: float, vertical_step_m: float = 0.0, *,
                      vertical_rule: str = "wingmen", v_half_angle_rad: float = math.pi / 4,
                      echelon_side: str = "right", echelon_angle_rad: float = math.pi / 4,
                      grid_columns: int | None = None) -> np.ndarray:
    """Slot offsets (forward, right, up) of an N-aircraft formation, slot 1 the leader at the front.

    Parameters
    ----------
    shape : one of :data:`SHAPES` (see the module docstring)
    n : int, number of slots, >= 1
    spacing_m : float, > 0, horizontal distance from every slot to its nearest neighbour
    vertical_step_m : float, m, the step of the vertical rule (any sign; 0: all level)
    vertical_rule : "wingmen" (every slot but the leader at +step) or "per_row" (rank x step)
    v_half_angle_rad : float, angle of each V arm from the rearward axis; "v": [pi/6, pi/2],
        "diamond": [pi/6, pi/3]
    echelon_side : "right" or "left"
    echelon_angle_rad : float in [0, pi/2], from the rearward axis
    grid_columns : int >= 1, optional, slots per grid row (default ceil(sqrt(N)))

    Returns
    -------
    (N, 3) float array, m
    """
    if shape not in SHAPES:
        raise ValueError(f"shape = {shape!r}; expected one of {', '.join(SHAPES)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n = {n!r}; expected a number of slots >= 1")
    s = _number(spacing_m, "spacing_m", 0.0, lo_open=True)
    step = _number(vertical_step_m, "vertical_step_m")
    if vertical_rule not in VERTICAL_RULES:
        raise ValueError(f"vertical_rule = {vertical_rule!r}; expected one of {', '.join(VERTICAL_RULES)}")
    n = int(n)
    if shape == "v":
        xy, rank = _v(n, s, _number(v_half_angle_rad, "v_half_angle_rad", math.pi / 6, math.pi / 2))
    elif shape == "echelon":
        if echelon_side not in ("right", "left"):
            raise ValueError(f"echelon_side = {echelon_side!r}; expected 'right' or 'left'")
        angle = _number(echelon_angle_rad, "echelon_angle_rad", 0.0, math.pi / 2)
        xy, rank = _echelon(n, s, angle, echelon_side)
    elif shape == "line_abreast":
        xy, rank = _line_abreast(n, s)
    elif shape == "diamond":
        xy, rank = _diamond(n, s, _number(v_half_angle_rad, "v_half_angle_rad", math.pi / 6, math.pi / 3))
    else:
        c = grid_columns
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1):
            raise ValueError(f"grid_columns = {grid_columns!r}; expected an integer >= 1 (or None)")
        xy, rank = _grid(n, s, None if grid_columns is None else int(grid_columns))
    if vertical_rule == "wingmen":
        up = np.where(np.arange(n) == 0, 0.0, step)
    else:
        up = rank * step
    out = np.column_stack([xy, up]).astype(float)
    return out + 0.0  # no negative zeros


def nearest_spacing_m(offsets_m, horizontal: bool = False) -> np.ndarray:
    """(N,) distance (m) from each slot to its nearest other slot: 3-D, or horizontal only."""
    off = np.asarray(offsets_m, dtype=float)
    if off.ndim != 2 or off.shape[1] != 3 or off.shape[0] < 2:
        raise ValueError(f"offsets_m: shape {off.shape}; expected (N, 3) with N >= 2")
    x = off[:, :2] if horizontal else off
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def check_tight_spacing(tight_offsets_m, z_min_m: float, z_max_m: float) -> float:
    """Check a tight formation against the potential field: ``z_min < z_max < nearest spacing``.

    The potential field (Section 3.2) repels every pair closer than z_max, and z_min is the
    collision radius. A tight formation whose nearest slots are within z_max of each other
    would be pushed apart by the field in its own slots.

    Parameters
    ----------
    tight_offsets_m : (N, 3) slot offsets, N >= 2 (3-D distances are used, as by the field)
    z_min_m, z_max_m : float, m (``assembly.apf.ApfParams``)

    Returns
    -------
    float, the nearest 3-D spacing of the slots (m)

    Raises
    ------
    ValueError
        Naming what is wrong: z_min not positive, z_max not above z_min, or the nearest
        spacing (and the two slots, 1-based) not above z_max.
    """
    zmin = _number(z_min_m, "z_min_m")
    zmax = _number(z_max_m, "z_max_m")
    if zmin <= 0.0:
        raise ValueError(f"z_min_m = {zmin:g} m; expected a collision radius > 0 m")
    if not zmin < zmax:
        raise ValueError(f"z_max_m = {zmax:g} m is not above z_min_m = {zmin:g} m; "
                         f"expected z_min_m < z_max_m (the potential field acts between them)")
    off = np.asarray(tight_offsets_m, dtype=float)
    if off.ndim != 2 or off.shape[1] != 3 or off.shape[0] < 2 or not np.all(np.isfinite(off)):
        raise ValueError(f"tight_offsets_m: shape {off.shape}; expected finite (N, 3) offsets with N >= 2")
    d = np.linalg.norm(off[:, None, :] - off[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    near = float(d[i, j])
    if not zmax < near:
        worse = (f", even within the collision radius z_min_m = {zmin:g} m" if near <= zmin else "")
        raise ValueError(f"tight formation: slots {min(i, j) + 1} and {max(i, j) + 1} are {near:.1f} m "
                         f"apart, not more than the potential field's z_max_m = {zmax:g} m{worse}: the field "
                         f"would push the aircraft out of their slots; expected "
                         f"z_min_m < z_max_m < {near:.1f} m "
                         f"(lower z_max_m or widen the tight spacing)")
    return near
