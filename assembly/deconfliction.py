"""Strategic deconfliction at allocation time: 4-D conflict detection on the planned paths and
transit altitude layers (the ``layered`` avoidance method, docs/results.md "Safe assembly").

Once the allocation has planned every aircraft's Dubins path, :func:`predict_positions`
flies each path in space and time as the guidance will: at the time-coordinated speed
V_i = clip(L_i / T*, V_min, V_max) (:func:`assembly.consensus.coordinated_arrival_speed`)
along the path, then straight on along the formation heading at the accompanying reference
speed, on the path's altitude profile. :func:`find_conflicts` lists every pair whose predicted
horizontal distance falls below ``separation_m`` while they are less than
``vertical_separation_m`` apart vertically. :func:`assign_layers` resolves them before anyone
flies: it colours the conflict graph greedily (earliest conflict first), and each colour k is a
transit altitude layer offset by ``offset(k) vertical_separation_m`` (0, +1, -1, +2, -2, ...)
from the assembly altitude; an aircraft climbs or descends to its layer at the path's
flight-path bound after the start and back to its point's altitude before the end
(:func:`layered_altitude`). The check is repeated with the layers and the pairs still in
conflict are coloured again, a bounded number of times; what is left is reported.

With ``basis = "space"`` (:func:`find_crossings`) the conflicts are found in space and not in
planned time: every pair whose planned paths come within ``separation_m`` of each other
horizontally anywhere, at altitudes less than ``vertical_separation_m`` apart there, is a
conflict, whenever each flies that part of its path. The layers then separate the crossing
itself, so a change of timing in flight (the speed laws, the field, a tactical manoeuvre) cannot
bring the pair back into conflict there; the timing basis only separates the pairs predicted to
be there at the same time.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from assembly.consensus import coordinated_arrival_speed, reference_speed

__all__ = ["Conflict", "predict_positions", "find_conflicts", "find_crossings", "layer_offset",
           "layered_altitude", "assign_layers", "StrategicPlan", "plan_layers", "STRATEGIC_BASES"]

STRATEGIC_BASES = ("timing", "space")


class Conflict(NamedTuple):
    """A predicted loss of separation between aircraft i and j (0-based), first at ``t_s``."""

    i: int
    j: int
    t_s: float
    horizontal_m: float  # the smallest predicted horizontal distance while vertically close
    vertical_m: float  # the vertical distance then


def layered_altitude(s_m: np.ndarray, length_m: float, h_start_m: float, h_goal_m: float, h_layer_m: float,
                     climb_angle_rad: float) -> np.ndarray:
    """Altitude along a path flown through a transit layer: from ``h_start_m`` to ``h_layer_m`` at
    the flight-path bound, level, then to ``h_goal_m`` at the bound so as to arrive on time
    (where the path is too short to reach the layer, the profile is the highest one that can).

    Parameters
    ----------
    s_m : (M,) arc lengths, m
    length_m : float, the path's length, m
    h_start_m, h_goal_m, h_layer_m : altitudes, m
    climb_angle_rad : float, the flight-path bound, rad

    Returns
    -------
    (M,) altitudes, m
    """
    s = np.clip(np.asarray(s_m, dtype=float), 0.0, length_m)
    k = math.tan(climb_angle_rad)
    up = h_start_m + np.sign(h_layer_m - h_start_m) * k * s  # leaving the start at the bound
    down = h_goal_m + np.sign(h_layer_m - h_goal_m) * k * (length_m - s)  # reaching the goal at the bound
    if h_layer_m >= max(h_start_m, h_goal_m):
        return np.minimum(np.minimum(up, down), h_layer_m)
    if h_layer_m <= min(h_start_m, h_goal_m):
        return np.maximum(np.maximum(up, down), h_layer_m)
    return h_start_m + (h_goal_m - h_start_m) * (s / max(length_m, 1e-9))  # a layer between the ends: none


def layer_offset(k: int) -> int:
    """The signed layer of colour k: 0, +1, -1, +2, -2, ..."""
    return 0 if k == 0 else ((k + 1) // 2) * (1 if k % 2 else -1)


def predict_positions(paths, start_speed_mps: np.ndarray, V_min: float, V_max: float, heading_rad: float,
                      t_s: np.ndarray, altitude_fn=None) -> np.ndarray:
    """Planned positions of every aircraft at times ``t_s``: (N, T, 3) m.

    Each aircraft flies its path at V_i = clip(L_i / T*, V_min, V_max) (the time-coordinated
    arrival of the point-assembly law, reached from its start speed at 1 m/s^2), then
    straight on along ``heading_rad`` at the accompanying reference speed V_h of the number of
    aircraft that have arrived by then. ``altitude_fn(i, s)`` gives aircraft i's altitude at arc
    length s (default: the path's own profile).
    """
    n = len(paths)
    L = np.array([p.length for p in paths])
    V, _ = coordinated_arrival_speed(L, np.ones(n, dtype=bool), V_min, V_max, method="numpy")
    t = np.asarray(t_s, dtype=float)
    v0 = np.asarray(start_speed_mps, dtype=float)
    ramp = np.abs(V - v0)[:, None]  # s to reach V at 1 m/s^2
    sgn = np.sign(V - v0)[:, None]
    tt = t[None, :]
    s = np.where(tt < ramp, v0[:, None] * tt + 0.5 * sgn * tt ** 2,
                 v0[:, None] * ramp + 0.5 * sgn * ramp ** 2 + V[:, None] * (tt - ramp))
    t_arr = np.array([np.interp(L[i], s[i], t) if s[i, -1] >= L[i] else np.inf for i in range(n)])
    out = np.empty((n, t.size, 3))
    order = np.sort(t_arr)
    for i, p in enumerate(paths):
        on = s[i] <= L[i]
        s_i = np.minimum(s[i], L[i])
        pose = p.pose_at(s_i)
        out[i, :, 0], out[i, :, 1] = pose[:, 0], pose[:, 1]
        h = p.altitude_at(s_i) if altitude_fn is None else altitude_fn(i, s_i)
        out[i, :, 2] = h
        if not on.all():  # after the point: straight on at V_h of the number arrived by then
            after = ~on
            k_arr = np.searchsorted(order, t[after], side="right")
            Vh = np.array([reference_speed(int(k), n, V_min, V_max) for k in k_arr])
            dt = np.diff(np.concatenate([[t_arr[i]], t[after]]))
            d = np.cumsum(Vh * dt)
            end = np.asarray(p.pose_at(L[i])).reshape(-1)
            out[i, after, 0] = end[0] + d * math.cos(heading_rad)
            out[i, after, 1] = end[1] + d * math.sin(heading_rad)
    return out


def find_conflicts(P: np.ndarray, t_s: np.ndarray, separation_m: float, vertical_separation_m: float,
                   pairs=None) -> list[Conflict]:
    """Every pair (i < j) whose predicted positions ``P`` (N, T, 3) come closer than
    ``separation_m`` horizontally while less than ``vertical_separation_m`` apart vertically."""
    n = P.shape[0]
    iu, ju = np.triu_indices(n, 1) if pairs is None else (np.array([p[0] for p in pairs], dtype=int),
                                                           np.array([p[1] for p in pairs], dtype=int))
    out = []
    chunk = max(1, 2_000_000 // max(P.shape[1], 1))
    for a in range(0, iu.size, chunk):
        i, j = iu[a:a + chunk], ju[a:a + chunk]
        dh = np.hypot(P[i, :, 0] - P[j, :, 0], P[i, :, 1] - P[j, :, 1])
        dz = np.abs(P[i, :, 2] - P[j, :, 2])
        bad = (dh < separation_m) & (dz < vertical_separation_m)
        for k in np.flatnonzero(bad.any(axis=1)):
            m = int(np.argmax(bad[k]))
            w = np.flatnonzero(bad[k])
            worst = w[int(np.argmin(dh[k, w]))]
            out.append(Conflict(int(i[k]), int(j[k]), float(t_s[m]), float(dh[k, worst]),
                                float(dz[k, worst])))
    return sorted(out, key=lambda c: (c.t_s, c.i, c.j))


def find_crossings(paths, ds_m: float, separation_m: float, vertical_separation_m: float, speed_mps,
                   altitude_fn=None) -> list[Conflict]:
    """Every pair (i < j) whose planned paths come closer than ``separation_m`` horizontally at
    points less than ``vertical_separation_m`` apart vertically, at any times (module docstring).

    Parameters
    ----------
    paths : the planned paths (``length``, ``pose_at``, ``altitude_at``)
    ds_m : float, m, the arc-length step the paths are sampled at (> 0)
    separation_m, vertical_separation_m : the separation standard, m
    speed_mps : (N,) m/s, each aircraft's planned speed: a conflict's ``t_s`` is the time the earlier
        of the two reaches the crossing, for the order of the colouring
    altitude_fn : ``altitude_fn(i, s)``, aircraft i's altitude at arc lengths s (default: the path's own)

    Returns
    -------
    list of Conflict, ordered by ``t_s``; ``horizontal_m`` the closest horizontal approach of the two
    paths where they are vertically close, ``vertical_m`` the vertical distance there.
    """
    if not ds_m > 0.0:
        raise ValueError(f"ds_m = {ds_m!r}; expected > 0 m")
    n = len(paths)
    samples = []
    for i, p in enumerate(paths):
        s_i = np.append(np.arange(0.0, p.length, ds_m), p.length)
        pose = np.asarray(p.pose_at(s_i))
        h = p.altitude_at(s_i) if altitude_fn is None else altitude_fn(i, s_i)
        samples.append((s_i, pose[:, 0], pose[:, 1], np.asarray(h, dtype=float)))
    V = np.broadcast_to(np.asarray(speed_mps, dtype=float), (n,))
    out = []
    for i, j in zip(*np.triu_indices(n, 1)):
        si, xi, yi, hi = samples[i]
        sj, xj, yj, hj = samples[j]
        dh = np.hypot(xi[:, None] - xj[None, :], yi[:, None] - yj[None, :])
        dz = np.abs(hi[:, None] - hj[None, :])
        bad = (dh < separation_m) & (dz < vertical_separation_m)
        if not bad.any():
            continue
        a, b = np.unravel_index(int(np.argmin(np.where(bad, dh, np.inf))), dh.shape)
        t = min(si[a] / max(V[i], 1.0), sj[b] / max(V[j], 1.0))
        out.append(Conflict(int(i), int(j), float(t), float(dh[a, b]), float(dz[a, b])))
    return sorted(out, key=lambda c: (c.t_s, c.i, c.j))


def assign_layers(conflicts: list[Conflict], n: int, colours: np.ndarray | None = None,
                  max_colour: np.ndarray | None = None) -> np.ndarray:
    """Greedy colouring of the conflict graph, earliest conflict first: (N,) colour per aircraft
    (0 = the nominal altitude); ``colours`` continues an earlier colouring.

    ``max_colour`` (N,) bounds each aircraft's colours (its layers must stay inside the
    aircraft's altitude envelope); where every allowed colour is taken by a neighbour, the one
    shared with the fewest neighbours is kept and the conflict is left to the tactical layer.
    """
    c = np.zeros(n, dtype=int) if colours is None else np.array(colours, dtype=int)
    top = np.full(n, 10 ** 6) if max_colour is None else np.asarray(max_colour, dtype=int)
    adj: dict[int, set[int]] = {}
    for cf in conflicts:
        adj.setdefault(cf.i, set()).add(cf.j)
        adj.setdefault(cf.j, set()).add(cf.i)
    for cf in conflicts:
        for a in (cf.j, cf.i):  # move the later-numbered aircraft first
            taken = [int(c[b]) for b in adj[a]]
            if c[a] in taken:
                free = [k for k in range(int(top[a]) + 1) if k not in taken]
                c[a] = free[0] if free else min(range(int(top[a]) + 1), key=lambda k: (taken.count(k), k))
    return c


class StrategicPlan(NamedTuple):
    """The outcome of :func:`plan_layers`."""

    layers_m: np.ndarray  # (N,) transit altitude offset of each aircraft, m
    predicted: list  # conflicts found on the nominal plan
    remaining: list  # conflicts left after the layers
    rounds: int


def plan_layers(paths, start_speed_mps, V_min, V_max, heading_rad, separation_m, vertical_separation_m,
                climb_angle_rad, horizon_s: float, dt_s: float = 0.5, max_rounds: int = 4,
                layer_spacing_m: float | None = None,
                altitude_range_m=(-math.inf, math.inf), basis: str = "timing") -> StrategicPlan:
    """Detect the conflicts of the nominal plan and resolve them with altitude layers (module docstring).

    Parameters
    ----------
    paths : the planned paths (``length``, ``pose_at``, ``altitude_at``, ``h_start_m``, ``h_goal_m``)
    start_speed_mps : (N,) m/s
    V_min, V_max : m/s, the formation's speed bounds
    heading_rad : the formation heading, rad
    separation_m, vertical_separation_m : the separation standard, m
    climb_angle_rad : the flight-path bound of the layer climbs, rad
    horizon_s, dt_s : the prediction's span and step, s
    max_rounds : colourings of the remaining conflicts, at most
    layer_spacing_m : spacing of the layers, m (default: ``vertical_separation_m``)
    altitude_range_m : (lo, hi) every layer stays inside, m
    basis : {"timing", "space"}, the conflicts of the planned 4-D motion (:func:`find_conflicts`) or
        of the paths in space, whenever flown (:func:`find_crossings`, sampled every dt_s V_min)
    """
    if basis not in STRATEGIC_BASES:
        raise ValueError(f"plan_layers basis = {basis!r}; expected one of {STRATEGIC_BASES}")
    n = len(paths)
    spacing = vertical_separation_m if layer_spacing_m is None else float(layer_spacing_m)
    lo, hi = altitude_range_m
    goal = np.array([p.h_goal_m for p in paths])
    max_colour = np.zeros(n, dtype=int)
    for i in range(n):
        k = 0
        while k < 2 * n and lo <= goal[i] + layer_offset(k + 1) * spacing <= hi:
            k += 1
        max_colour[i] = k
    t = np.arange(0.0, horizon_s + dt_s, dt_s)
    L = np.array([p.length for p in paths])
    V, _ = coordinated_arrival_speed(L, np.ones(n, dtype=bool), V_min, V_max, method="numpy")

    def detect(altitude_fn=None):
        if basis == "space":
            return find_crossings(paths, dt_s * V_min, separation_m, vertical_separation_m, V, altitude_fn)
        P = predict_positions(paths, start_speed_mps, V_min, V_max, heading_rad, t, altitude_fn=altitude_fn)
        return find_conflicts(P, t, separation_m, vertical_separation_m)

    predicted = detect()
    colours = np.zeros(n, dtype=int)
    remaining, rounds = predicted, 0
    while remaining and rounds < max_rounds:
        colours = assign_layers(remaining, n, colours, max_colour)
        offsets = np.array([layer_offset(int(k)) for k in colours]) * spacing

        def alt(i, s, offsets=offsets):
            p = paths[i]
            return layered_altitude(s, p.length, p.h_start_m, p.h_goal_m, p.h_goal_m + offsets[i],
                                    climb_angle_rad)

        remaining = detect(alt)
        rounds += 1
    offsets = np.array([layer_offset(int(k)) for k in colours]) * spacing
    return StrategicPlan(offsets.astype(float), predicted, remaining, rounds)
