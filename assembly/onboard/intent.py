"""Flight intent: the path segment an aircraft flies and the altitude it plans, for its messages.

The tactical layer's ``intent`` detector (docs/model.md §12) predicts every aircraft on its
plan, not on its tangent or its bank's circle. Each aircraft states that plan in a few numbers
that travel in its coordination-table entry (:mod:`assembly.onboard.coordination`), so they
reach the others with the state message's loss, latency, jitter and relaying:

=====================  =======  ===============================================================
field                  unit     meaning
=====================  =======  ===============================================================
segment_kind           1        +1 a starboard turn, -1 a port turn, 0 straight (NaN: no path)
segment_centre_m       m (2)    the turn's centre (x north, y east); straight: its start point
segment_radius_m       m        the turn's radius (0 straight)
segment_end_m          m (2)    where the segment ends (x, y)
planned_altitude_m     m        the altitude the plan holds a look-ahead ahead (NaN: none)
planned_climb_rad      rad      the flight-path angle it changes altitude at (>= 0)
=====================  =======  ===============================================================

The segment is geometry, not timing: a receiver predicts from the sender's position as its state
packet reports it (:mod:`assembly.turn_prediction`), so an old report of the segment stays
right until the segment is flown. The planned altitude is that of the aircraft's altitude
profile (the path's own, or the strategic layer's transit layer, :mod:`assembly.deconfliction`)
at the arc length it will have flown after the look-ahead at its speed, and the climb the mean
slope of the profile up to there (so that a receiver, moving it towards that altitude at that
angle, has it there at the horizon); while it resolves a conflict, the target altitude of its
resolution and the resolution's climb angle.

An aircraft states an intent only while it follows its path (POINT_ASSEMBLY); the segments
of the path are read from the path itself (:func:`segment_table`), and the segment flown
from the arc length the path follower reports (:func:`own_intent`). :func:`own_intent` has a
numpy reference and a numba twin (``method=``).
"""
from __future__ import annotations

import math
from typing import Sequence

import numba
import numpy as np

from simbase.layout import Layout

__all__ = ["INTENT", "INTENT_SIZE", "SEGMENT", "FAR_M", "segment_table", "own_intent", "own_intent_kernel"]

INTENT = Layout("flight intent", [
    ("segment_kind", 1), ("segment_centre_m", 2), ("segment_radius_m", 1), ("segment_end_m", 2),
    ("planned_altitude_m", 1), ("planned_climb_rad", 1),
])
# one row of :func:`segment_table`: the segment's arc-length range and its intent fields
SEGMENT = Layout("path segment", [
    ("s_start_m", 1), ("s_end_m", 1), ("kind", 1), ("centre_m", 2), ("radius_m", 1), ("end_m", 2),
])
INTENT_SIZE = INTENT.size
FAR_M = 1.0e5  # the straight continuation after the path's end is stated as a segment this long
_KIND, _CEN, _RAD, _END = (INTENT.segment_kind, INTENT.segment_centre_m, INTENT.segment_radius_m,
                           INTENT.segment_end_m)
_HPLAN, _CLIMB = INTENT.planned_altitude_m, INTENT.planned_climb_rad
_S0, _S1, _SK, _SC, _SR, _SE = (SEGMENT.s_start_m, SEGMENT.s_end_m, SEGMENT.kind, SEGMENT.centre_m,
                                SEGMENT.radius_m, SEGMENT.end_m)


def segment_table(paths: Sequence) -> np.ndarray:
    """Every aircraft's path segments, then the straight continuation beyond its end.

    Parameters
    ----------
    paths : sequence of N paths with ``segment_lengths_m``, ``pose_at`` and ``curvature_at``
        (:class:`assembly.dubins.DubinsPath`, :class:`assembly.stretch.DetourPath`)

    Returns
    -------
    (N, K, SEGMENT.size) float: row k of aircraft i is its k-th segment of non-zero length
    (:data:`SEGMENT`: arc-length range, kind, centre or start point, radius, end point); the
    last valid row is the continuation (s_end = inf), rows after it are NaN.
    """
    rows = []
    for p in paths:
        bounds = np.cumsum((0.0,) + tuple(p.segment_lengths_m))
        segs = []
        for k in range(len(bounds) - 1):
            s0, s1 = float(bounds[k]), float(bounds[k + 1])
            if s1 - s0 <= 1e-9:
                continue
            x0, y0, psi0 = p.pose_at(s0)
            x1, y1, _ = p.pose_at(s1)
            kappa = float(p.curvature_at(0.5 * (s0 + s1)))
            row = np.full(SEGMENT.size, np.nan)
            row[_S0], row[_S1] = s0, s1
            if kappa == 0.0:
                row[_SK], row[_SC], row[_SC + 1], row[_SR] = 0.0, x0, y0, 0.0
            else:  # the centre is 1 / kappa to starboard (kappa > 0) or port of the heading
                row[_SK], row[_SR] = math.copysign(1.0, kappa), 1.0 / abs(kappa)
                row[_SC], row[_SC + 1] = x0 - math.sin(psi0) / kappa, y0 + math.cos(psi0) / kappa
            row[_SE], row[_SE + 1] = x1, y1
            segs.append(row)
        xe, ye, pe = p.pose_at(p.length)
        cont = np.full(SEGMENT.size, np.nan)
        cont[_S0], cont[_S1], cont[_SK], cont[_SR] = p.length, np.inf, 0.0, 0.0
        cont[_SC], cont[_SC + 1] = xe, ye
        cont[_SE], cont[_SE + 1] = xe + FAR_M * math.cos(pe), ye + FAR_M * math.sin(pe)
        segs.append(cont)
        rows.append(segs)
    K = max(len(r) for r in rows)
    out = np.full((len(rows), K, SEGMENT.size), np.nan)
    for i, segs in enumerate(rows):
        out[i, :len(segs)] = segs
    return out


def own_intent(segments: np.ndarray, s_m: np.ndarray, track_s_m: np.ndarray, track_h_m: np.ndarray,
               ahead_m: np.ndarray, following: np.ndarray, target_h_m: np.ndarray, target_climb_rad: float,
               method: str = "numba") -> np.ndarray:
    """Every aircraft's intent (module docstring) from its own path and its place on it.

    Parameters
    ----------
    segments : (N, K, SEGMENT.size), :func:`segment_table` of the paths flown
    s_m : (N,) m, each aircraft's arc length on its path (the path follower's)
    track_s_m : (N, M) m, the sampled arc lengths of the altitude profiles (increasing per row)
    track_h_m : (N, M) m, the profiles' altitudes there
    ahead_m : (N,) m, how far ahead the planned altitude is read (speed times the look-ahead; > 0)
    following : (N,) bool, the aircraft that follow their paths (the others state none)
    target_h_m : (N,) m, a resolution's target altitude (NaN: not resolving)
    target_climb_rad : float, rad, a resolution's flight-path angle
    method : {"numba", "numpy"}

    Returns
    -------
    (N, INTENT.size) float, NaN rows for the aircraft that state no intent
    """
    args = (np.ascontiguousarray(segments, dtype=float), np.ascontiguousarray(s_m, dtype=float),
            np.ascontiguousarray(track_s_m, dtype=float), np.ascontiguousarray(track_h_m, dtype=float),
            np.ascontiguousarray(ahead_m, dtype=float), np.ascontiguousarray(following, dtype=np.bool_),
            np.ascontiguousarray(target_h_m, dtype=float), float(target_climb_rad))
    if method == "numba":
        return own_intent_kernel(*args)
    if method != "numpy":
        raise ValueError(f"own_intent method = {method!r}; expected 'numba' or 'numpy'")
    seg, s, ts, th, ahead, fol, tgt, tclimb = args
    n = seg.shape[0]
    out = np.full((n, INTENT.size), np.nan)
    for i in np.flatnonzero(fol):
        valid = np.isfinite(seg[i, :, _S0])
        k = int(np.searchsorted(seg[i, valid, _S1], s[i], side="right"))
        row = seg[i, valid][min(k, int(valid.sum()) - 1)]
        out[i, _KIND] = row[_SK]
        out[i, _CEN:_CEN + 2] = row[_SC:_SC + 2]
        out[i, _RAD] = row[_SR]
        out[i, _END:_END + 2] = row[_SE:_SE + 2]
        if np.isfinite(tgt[i]):
            out[i, _HPLAN], out[i, _CLIMB] = tgt[i], tclimb
        else:
            h0, h1 = np.interp(s[i], ts[i], th[i]), np.interp(s[i] + ahead[i], ts[i], th[i])
            out[i, _HPLAN], out[i, _CLIMB] = h1, math.atan2(abs(h1 - h0), ahead[i])
    return out


@numba.njit(cache=True)
def own_intent_kernel(seg, s, ts, th, ahead, fol, tgt, tclimb):
    """numba twin of :func:`own_intent` (its arguments in order, as arrays and floats)."""
    n, K = seg.shape[0], seg.shape[1]
    out = np.full((n, INTENT_SIZE), np.nan)
    for i in range(n):
        if not fol[i]:
            continue
        last = 0
        for k in range(K):
            if np.isfinite(seg[i, k, _S0]):
                last = k
        k = 0
        while k < last and seg[i, k, _S1] <= s[i]:
            k += 1
        out[i, _KIND] = seg[i, k, _SK]
        out[i, _CEN] = seg[i, k, _SC]
        out[i, _CEN + 1] = seg[i, k, _SC + 1]
        out[i, _RAD] = seg[i, k, _SR]
        out[i, _END] = seg[i, k, _SE]
        out[i, _END + 1] = seg[i, k, _SE + 1]
        if np.isfinite(tgt[i]):
            out[i, _HPLAN], out[i, _CLIMB] = tgt[i], tclimb
            continue
        h0 = np.interp(s[i], ts[i], th[i])
        h1 = np.interp(s[i] + ahead[i], ts[i], th[i])
        out[i, _HPLAN], out[i, _CLIMB] = h1, math.atan2(abs(h1 - h0), ahead[i])
    return out

