"""Separation as a measurement: every pair's distance in continuous time, collisions, near
mid-air collisions (NMAC) and losses of separation (docs/model.md §12, "Separation as a
measurement").

Between two consecutive recorded samples t_k and t_k+1 = t_k + dt each aircraft is taken on the
straight segment between its two sampled positions, so the relative position of a pair is

    r(s) = r_k + s (r_k+1 - r_k),  s in [0, 1],

and everything below is exact for that motion (closed form, no sub-sampling):

* the smallest distance |r(s)| on the segment (the closest approach of the two segments);
* the interval where |r(s)| < ``collision_radius_m`` (a collision: a sphere);
* the interval where the horizontal distance is below ``nmac_horizontal_m`` AND the vertical
  one below ``nmac_vertical_m`` (a near mid-air collision, ACAS X's NMAC: 500 ft and 100 ft);
* the same box with ``separation_horizontal_m`` and ``separation_vertical_m`` (a loss of
  separation against the project's standard).

An event is one entry into a region (a pair that stays inside over several samples counts once);
its time is the summed length of the intervals inside. The straight segments differ from the
flown curve by at most a dt^2 / 8 per aircraft for an acceleration a: at the 10 Hz guidance
rate and the A4's 40 deg bank limit (a = g tan 40 deg = 8.2 m/s^2), 1.0 cm per aircraft and 2.1
cm per pair, far below every radius here (the bound is asserted against 120 Hz samples of a
turning encounter in the tests). The criteria are the ``[safety]`` section's, independent of the
potential field's parameters: a campaign that varies ``[apf] z_min_m`` does not move them.

Positions that are NaN (an aircraft no longer simulated) end that pair's intervals and count
nothing. ``separation_step`` is the numpy reference, ``separation_step_kernel`` its numba twin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from aircraft import S
from assembly.conflict_detection import loss_interval_scalar, loss_intervals
from simbase.schema import Section, param

__all__ = [
    "SafetyParams", "KINDS", "COLLISION", "NMAC", "LOS", "SeparationMonitor",
    "segment_closest_approach", "sphere_interval", "box_interval", "separation_step",
    "separation_step_kernel",
]

FT = 0.3048
# The three regions a pair can be inside, in the order of the accumulators' last axis.
COLLISION, NMAC, LOS = 0, 1, 2
KINDS = ("collision", "nmac", "loss_of_separation")


@dataclass(frozen=True)
class SafetyParams(Section):
    """``[safety]``: the criteria every safety figure counts against (summary, ``runs.csv``)."""

    collision_radius_m: float = param(
        150.0, "a pair closer than this (3-D) collides; the paper's z_min, set here so that the field's "
        "[apf] z_min_m does not move the criterion", unit="m", lo=0.0, lo_open=True)
    nmac_horizontal_m: float = param(500.0 * FT, "near mid-air collision: closer than this horizontally "
                                     "(ACAS X: 500 ft) ...", unit="m", lo=0.0, lo_open=True)
    nmac_vertical_m: float = param(100.0 * FT, "... and than this vertically (ACAS X: 100 ft)", unit="m",
                                   lo=0.0, lo_open=True)
    separation_horizontal_m: float = param(
        300.0, "loss of separation: closer than this horizontally (the layered method's default "
        "standard, 2 z_min) ...", unit="m", lo=0.0, lo_open=True)
    separation_vertical_m: float = param(300.0, "... and than this vertically", unit="m", lo=0.0,
                                         lo_open=True)


# ---------------------------------------------------------------------------- closed forms
def segment_closest_approach(r0: np.ndarray, r1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest approach of the relative motion r(s) = r0 + s (r1 - r0), s in [0, 1].

    Parameters
    ----------
    r0, r1 : (..., D) relative positions at the segment's ends (m)

    Returns
    -------
    s : (...) the fraction of the segment at the closest approach
    d : (...) the smallest distance |r(s)| (m)
    """
    dr = r1 - r0
    a = np.einsum("...k,...k->...", dr, dr)
    b = np.einsum("...k,...k->...", r0, dr)
    s = np.where(a > 0.0, np.clip(-b / np.where(a > 0.0, a, 1.0), 0.0, 1.0), 0.0)
    return s, np.linalg.norm(r0 + s[..., None] * dr, axis=-1)


def sphere_interval(r0: np.ndarray, r1: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The part of s in [0, 1] where |r0 + s (r1 - r0)| < ``radius``: (lo, hi), empty where hi <= lo.

    ``r0``, ``r1`` are (..., D) (D = 3: a sphere; D = 2: a horizontal disc).
    """
    dr = r1 - r0
    a = np.einsum("...k,...k->...", dr, dr)
    b = np.einsum("...k,...k->...", r0, dr)
    c = np.einsum("...k,...k->...", r0, r0) - radius * radius
    disc = b * b - a * c
    moving = a > 0.0
    sq = np.sqrt(np.where(disc > 0.0, disc, 0.0))
    aa = np.where(moving, a, 1.0)
    lo = np.where(moving, (-b - sq) / aa, np.where(c < 0.0, 0.0, 1.0))
    hi = np.where(moving, (-b + sq) / aa, np.where(c < 0.0, 1.0, 0.0))
    empty = moving & (disc <= 0.0)
    lo, hi = np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0)
    return np.where(empty, 1.0, lo), np.where(empty, 0.0, hi)


def box_interval(r0: np.ndarray, r1: np.ndarray, horizontal: float, vertical: float):
    """The part of s in [0, 1] where the horizontal distance is below ``horizontal`` and the
    vertical one below ``vertical``: (lo, hi), empty where hi <= lo. ``r0``, ``r1``: (..., 3).

    The segment is the straight-line motion r0 + s (r1 - r0) over unit time, so this is the
    loss-of-separation interval of :func:`assembly.conflict_detection.loss_intervals`, clipped.
    """
    iv = loss_intervals(r0, r1 - r0, horizontal, vertical)
    return np.clip(iv.t_in_s, 0.0, 1.0), np.clip(iv.t_out_s, 0.0, 1.0)


# ---------------------------------------------------------------------------- one step
def separation_step(P0, P1, t0, dt, first, criteria, pair_min, pair_min_t, inside, events, time_in,
                    first_t) -> None:
    """Fold one segment of the record into the accumulators (numpy reference).

    Parameters
    ----------
    P0, P1 : (N, 3) positions [north, east, up] at the segment's start and end (m); NaN rows are
        aircraft no longer simulated. With ``first`` only ``P1`` is read: the record's first sample.
    t0, dt : float, the segment's start time and length (s)
    first : bool
    criteria : (5,) float, [collision radius, NMAC horizontal, NMAC vertical, separation
        horizontal, separation vertical] (m)
    pair_min, pair_min_t : (P,) smallest distance (m) and its time (s) of every pair i < j
        (row-major), updated in place
    inside : (P, 3) bool, inside each region (:data:`KINDS`) at the last sample, updated in place
    events, time_in, first_t : (P, 3) entries, time inside (s) and first entry time (s, NaN: none),
        updated in place
    """
    n = P1.shape[0]
    iu, ju = np.triu_indices(n, 1)
    r1 = P1[ju] - P1[iu]
    if first:
        r0, dt = r1, 0.0
    else:
        r0 = P0[ju] - P0[iu]
    ok = np.isfinite(r0).all(axis=1) & np.isfinite(r1).all(axis=1)
    r0 = np.where(ok[:, None], r0, 0.0)
    r1 = np.where(ok[:, None], r1, 0.0)
    s, d = segment_closest_approach(r0, r1)
    closer = ok & (d < pair_min)
    pair_min[closer] = d[closer]
    pair_min_t[closer] = t0 + s[closer] * dt
    R, nh, nv, sh, sv = criteria
    for kind, (lo, hi) in enumerate((sphere_interval(r0, r1, R), box_interval(r0, r1, nh, nv),
                                     box_interval(r0, r1, sh, sv))):
        hit = ok & (hi > lo)  # for the first sample (r0 = r1) a point: [0, 1] inside, else empty
        entry = hit & ((lo > 0.0) | ~inside[:, kind])
        events[:, kind] += entry
        time_in[:, kind] += np.where(hit, (hi - lo) * dt, 0.0)
        new = entry & np.isnan(first_t[:, kind])
        first_t[new, kind] = t0 + lo[new] * dt
        inside[:, kind] = hit & (hi >= 1.0)


@numba.njit(cache=True)
def _interval_sphere(x0, y0, z0, dx, dy, dz, radius):
    a = dx * dx + dy * dy + dz * dz
    b = x0 * dx + y0 * dy + z0 * dz
    c = x0 * x0 + y0 * y0 + z0 * z0 - radius * radius
    if a > 0.0:
        disc = b * b - a * c
        if disc <= 0.0:
            return 1.0, 0.0
        sq = math.sqrt(disc)
        lo, hi = (-b - sq) / a, (-b + sq) / a
    elif c < 0.0:
        lo, hi = 0.0, 1.0
    else:
        lo, hi = 1.0, 0.0
    return min(max(lo, 0.0), 1.0), min(max(hi, 0.0), 1.0)


@numba.njit(cache=True)
def _interval_box(x0, y0, z0, dx, dy, dz, horizontal, vertical):
    lo, hi, _, _ = loss_interval_scalar(x0, y0, z0, dx, dy, dz, horizontal, vertical)
    return min(max(lo, 0.0), 1.0), min(max(hi, 0.0), 1.0)


@numba.njit(cache=True)
def separation_step_kernel(P0, P1, t0, dt, first, criteria, pair_min, pair_min_t, inside, events, time_in,
                           first_t):
    """numba twin of :func:`separation_step` (same arguments, same results)."""
    n = P1.shape[0]
    if first:
        dt = 0.0
    p = 0
    for i in range(n):
        for j in range(i + 1, n):
            x1, y1, z1 = P1[j, 0] - P1[i, 0], P1[j, 1] - P1[i, 1], P1[j, 2] - P1[i, 2]
            if first:
                x0, y0, z0 = x1, y1, z1
            else:
                x0, y0, z0 = P0[j, 0] - P0[i, 0], P0[j, 1] - P0[i, 1], P0[j, 2] - P0[i, 2]
            if not (math.isfinite(x0 + y0 + z0) and math.isfinite(x1 + y1 + z1)):
                for kind in range(3):
                    inside[p, kind] = False
                p += 1
                continue
            dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
            a = dx * dx + dy * dy + dz * dz
            s = 0.0
            if a > 0.0:
                s = min(max(-(x0 * dx + y0 * dy + z0 * dz) / a, 0.0), 1.0)
            cx, cy, cz = x0 + s * dx, y0 + s * dy, z0 + s * dz
            d = math.sqrt(cx * cx + cy * cy + cz * cz)
            if d < pair_min[p]:
                pair_min[p] = d
                pair_min_t[p] = t0 + s * dt
            for kind in range(3):
                if kind == 0:
                    lo, hi = _interval_sphere(x0, y0, z0, dx, dy, dz, criteria[0])
                elif kind == 1:
                    lo, hi = _interval_box(x0, y0, z0, dx, dy, dz, criteria[1], criteria[2])
                else:
                    lo, hi = _interval_box(x0, y0, z0, dx, dy, dz, criteria[3], criteria[4])
                hit = hi > lo  # the first sample is a point (x0 = x1): [0, 1] inside, else empty
                if hit:
                    if lo > 0.0 or not inside[p, kind]:
                        events[p, kind] += 1
                        if math.isnan(first_t[p, kind]):
                            first_t[p, kind] = t0 + lo * dt
                    time_in[p, kind] += (hi - lo) * dt
                inside[p, kind] = hit and hi >= 1.0
            p += 1


# ---------------------------------------------------------------------------- the monitor
class SeparationMonitor:
    """Every pair's separation over a record, folded in one sample at a time.

    Parameters
    ----------
    n : int, number of aircraft
    safety : SafetyParams or None, the criteria (None: the defaults)
    method : {"numba", "numpy"}, :func:`separation_step_kernel` or :func:`separation_step`
    """

    def __init__(self, n: int, safety: SafetyParams | None = None, method: str = "numba"):
        if method not in ("numba", "numpy"):
            raise ValueError(f"SeparationMonitor method = {method!r}; expected 'numba' or 'numpy'")
        safety = SafetyParams() if safety is None else safety
        self.n, self.safety, self.method = int(n), safety, method
        self.criteria = np.array([safety.collision_radius_m, safety.nmac_horizontal_m, safety.nmac_vertical_m,
                                  safety.separation_horizontal_m, safety.separation_vertical_m])
        self.iu, self.ju = np.triu_indices(self.n, 1)
        P = self.iu.size
        self.pair_min = np.full(P, np.inf)
        self.pair_min_t = np.full(P, np.nan)
        self.inside = np.zeros((P, 3), dtype=np.bool_)
        self.events = np.zeros((P, 3), dtype=np.int64)
        self.time_in = np.zeros((P, 3))
        self.first_t = np.full((P, 3), np.nan)
        self._P = np.full((self.n, 3), np.nan)
        self._t = math.nan
        self.samples = 0

    def add(self, t_s: float, X: np.ndarray) -> None:
        """Fold in the sample at ``t_s`` of the true fleet state ``X`` (N, 12): the segment from
        the previous sample (or, for the first, the point)."""
        P1 = np.ascontiguousarray(X[:, [S.x, S.y, S.h]], dtype=float)
        step = separation_step_kernel if self.method == "numba" else separation_step
        first = self.samples == 0
        t0 = float(t_s) if first else self._t
        step(self._P, P1, t0, float(t_s) - t0, first, self.criteria, self.pair_min, self.pair_min_t,
             self.inside, self.events, self.time_in, self.first_t)
        self._P, self._t = P1, float(t_s)
        self.samples += 1

    def _name(self, p: int) -> str:
        return f"{self.iu[p] + 1}-{self.ju[p] + 1}"

    def minimum(self) -> tuple[float, str, float]:
        """The smallest distance of any pair: (m, "i-j", t_s)."""
        if self.samples == 0 or self.n < 2:
            raise ValueError(f"SeparationMonitor.minimum needs a sample and two aircraft, got "
                             f"{self.samples} samples, N = {self.n}")
        p = int(np.argmin(self.pair_min))
        return float(self.pair_min[p]), self._name(p), float(self.pair_min_t[p])

    def pair_minimum(self) -> dict[str, float]:
        """``{"i-j": smallest distance (m)}`` for every pair i < j (1-based)."""
        return {self._name(p): float(v) for p, v in enumerate(self.pair_min)}

    def collisions(self) -> list[dict]:
        """The pairs that came closer than the collision radius: ``{"pair", "first_t_s" (first
        entry), "min_distance_m", "min_t_s", "duration_s" (time inside), "entries"}``."""
        return [{"pair": self._name(p), "first_t_s": float(self.first_t[p, COLLISION]),
                 "min_distance_m": float(self.pair_min[p]), "min_t_s": float(self.pair_min_t[p]),
                 "duration_s": float(self.time_in[p, COLLISION]), "entries": int(self.events[p, COLLISION])}
                for p in np.flatnonzero(self.events[:, COLLISION] > 0)]

    def summary(self) -> dict:
        """The ``safety`` block of the summary: the criteria, and per region the events, the time
        inside (s) and the pairs."""
        sf = self.safety
        out = {"collision_radius_m": sf.collision_radius_m,
               "nmac_box_m": [sf.nmac_horizontal_m, sf.nmac_vertical_m],
               "separation_box_m": [sf.separation_horizontal_m, sf.separation_vertical_m],
               "method": "continuous: straight segments between recorded samples"}
        for kind, name in enumerate(KINDS):
            hit = np.flatnonzero(self.events[:, kind] > 0)
            out[name] = {"events": int(self.events[:, kind].sum()),
                         "time_s": float(self.time_in[:, kind].sum()),
                         "pairs": [self._name(p) for p in hit]}
        if self.samples and self.n >= 2:
            d, pair, t = self.minimum()
            out.update(min_distance_m=d, min_distance_pair=pair, min_distance_t_s=t)
        return out
