"""Tactical avoidance in flight: closest-point-of-approach prediction and resolution manoeuvres
(the ``layered`` avoidance method, docs/results.md "Safe assembly").

Each aircraft i predicts, for every aircraft j it knows of (its beliefs ``Xh[i, j]``, among
the aircraft it hears within R_c or through G1), the closest point of approach of the two
straight-line motions:

    r = p_j - p_i,  v = v_j - v_i,  t_cpa = max(0, -(r . v) / |v|^2),
    d_h = horizontal distance at t_cpa,  d_z = vertical distance at t_cpa,

with v = V [cos(gamma) cos(psi), cos(gamma) sin(psi), sin(gamma)], gamma = theta - alpha. A
conflict is predicted when t_cpa < ``lookahead_s``, d_h < ``separation_m`` and
|d_z| < ``vertical_separation_m`` (as airborne collision avoidance predicts from the time to
the closest approach, e.g. TCAS II; ``detector = "cpa"``), or, with ``detector = "intervals"``,
when the loss-of-separation interval of the two straight-line motions is entered within
``lookahead_s`` (the state-based standard, :mod:`assembly.conflict_detection`), or, with
``detector = "arcs"``, the same on the constant-turn arcs the aircraft's banks predict
(:mod:`assembly.turn_prediction`: an aircraft in a turn is predicted on its arc, not its tangent),
or, with ``detector = "intent"``, the same on each aircraft's stated plan (its path segment and
planned altitude, :mod:`assembly.onboard.intent`, as its messages carry them) where it flies one.
The resolution, against the most urgent conflict:

* vertical first: the aircraft in conflict with each other spread vertically, at
  ``resolution_climb_angle_rad``, to altitudes ``resolution_spread_m`` apart about their mean
  altitude, in the order of their altitudes (equal altitudes within ``sense_tolerance_m``: the
  lower number above), a deterministic rule every aircraft of the group reaches from the same
  information. For a pair, the higher one climbs and the lower one descends by half the
  standard each; of three converging at one altitude, the middle one holds. The order is fixed
  when the group forms or grows; the target follows the group's mean altitude every step (the
  spread is its fixed point), so aircraft that learn of each other at different times still
  agree once they are spread;
* lateral too when the vertical manoeuvre cannot open the vertical separation in time
  (t_cpa below the time it needs to reach its target altitude): a turn to starboard by
  ``resolution_turn_rad`` from the commanded direction (the rule of the air);
* the speed and bank stay those of the phase laws and the inner loop's limits.

The aircraft holds its target altitude once there. A resolution lasts while the pair's horizontal
geometry is still a conflict (converging, within the horizon, closer than ``separation_m``
at the closest approach: a vertical manoeuvre does not change it, so a resolution is not
ended by its own effect), then ``clear_hold_s`` more; the aircraft then rejoins its phase law
(its altitude returns through the path follower's altitude hold). The paper's
potential field stays underneath as the last layer.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from aircraft import S
from assembly.conflict_detection import conflicts, loss_interval_scalar, loss_intervals
from assembly.onboard.intent import INTENT
from assembly.onboard.navigation import velocity, velocity_kernel
from assembly.turn_prediction import (
    arc_loss_intervals,
    arc_loss_intervals_kernel,
    arc_sample_times,
    plan_loss_intervals,
    plan_loss_intervals_kernel,
)

__all__ = ["DETECTORS", "relative_motion", "closest_approach", "Detection", "detect", "detect_kernel",
           "Resolution", "TacticalAvoidance"]

_IV, _IALPHA, _ITHETA, _IPSI = int(S.V), int(S.alpha), int(S.theta), int(S.psi)
_IX, _IY, _IH = int(S.x), int(S.y), int(S.h)
DETECTORS = ("cpa", "intervals", "arcs", "intent")  # ``[avoidance] detector``; codes in detect_kernel
_PREDICTED_ON = {"intervals": "on straight lines", "arcs": "on the banks' arcs",
                 "intent": "on the stated intents"}


def relative_motion(X: np.ndarray, Xh: np.ndarray):
    """((N, N, 3) relative positions p_j - p_i, (N, N, 3) relative velocities), [north, east, up],
    of every belief ``Xh[i, j]`` against the own state ``X[i]``."""
    p = X[:, [int(S.x), int(S.y), int(S.h)]]
    ph = Xh[..., [int(S.x), int(S.y), int(S.h)]]
    return ph - p[:, None, :], velocity(Xh) - velocity(X)[:, None, :]


def closest_approach(X: np.ndarray, Xh: np.ndarray):
    """Each aircraft's predicted closest approach to every other it has a belief of.

    Parameters
    ----------
    X : (N, 12) own states
    Xh : (N, N, 12) beliefs (row i: what i knows of every j)

    Returns
    -------
    t_cpa (N, N) s (>= 0), d_h (N, N) horizontal and d_z (N, N) signed vertical (j above i > 0)
    distances at the closest approach, m; the diagonal is inf / inf / 0.
    """
    r, v = relative_motion(X, Xh)
    vv = np.einsum("ijk,ijk->ij", v, v)
    t = np.where(vv > 1e-9, -np.einsum("ijk,ijk->ij", r, v) / np.where(vv > 1e-9, vv, 1.0), 0.0)
    t = np.maximum(t, 0.0)
    c = r + v * t[..., None]
    d_h = np.hypot(c[..., 0], c[..., 1])
    d_z = c[..., 2]
    n = X.shape[0]
    idx = np.arange(n)
    t[idx, idx], d_h[idx, idx], d_z[idx, idx] = np.inf, np.inf, 0.0
    return t, d_h, d_z


def _horizontal_miss(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(K,) horizontal distance at the closest approach (t >= 0) of relative motions r + v t, (K, 2)."""
    vv = np.einsum("ij,ij->i", v, v)
    t = np.maximum(np.where(vv > 1e-9, -np.einsum("ij,ij->i", r, v) / np.where(vv > 1e-9, vv, 1.0), 0.0), 0.0)
    return np.linalg.norm(r + v * t[:, None], axis=1)


def _turn_widens_miss(X: np.ndarray, Xh: np.ndarray, i: int, live: list, turn_rad: float) -> bool:
    """Whether aircraft i's velocity turned ``turn_rad`` to starboard makes the smallest predicted
    horizontal miss against the aircraft ``live`` (its beliefs, straight lines) larger."""
    vi = velocity(X[i])[:2]
    c, s = math.cos(turn_rad), math.sin(turn_rad)  # starboard: heading + turn (x north, y east)
    turned = np.array([c * vi[0] - s * vi[1], s * vi[0] + c * vi[1]])
    pos = [int(S.x), int(S.y)]
    r = Xh[i, live][:, pos] - X[i, pos]
    vj = velocity(Xh[i, live])[:, :2]
    return float(_horizontal_miss(r, vj - turned).min()) > float(_horizontal_miss(r, vj - vi).min())


class Detection(NamedTuple):
    """What the tactical layer predicts in one guidance step, each (N, N) (row i: aircraft i's view)."""

    t_act_s: np.ndarray  # time left to act: to the closest approach (cpa) or to the entry (the others)
    d_h_m: np.ndarray  # horizontal distance at the 3-D closest approach of the straight-line motions
    d_z_m: np.ndarray  # signed vertical distance then (j above i > 0)
    close: np.ndarray  # bool: the horizontal geometry alone is a threat (the resolution is kept while it is)
    conflict: np.ndarray  # bool: a conflict


def detect(X: np.ndarray, Xh: np.ndarray, known: np.ndarray, separation_m: float,
           vertical_separation_m: float, lookahead_s: float, detector: str, arc_step_s: float,
           method: str = "numba", intent: np.ndarray | None = None, heading_tolerance_rad: float = 0.0,
           track_tolerance_m: float = 0.0) -> Detection:
    """Every aircraft's conflicts with the aircraft it knows of, by ``detector`` (module docstring).

    ``"cpa"``: the closest approach inside the horizon, horizontally closer than the standard,
    and vertically at that instant; the time to act is t_cpa. ``"intervals"``: the
    loss-of-separation interval entered inside the horizon (:mod:`assembly.conflict_detection`),
    the horizontal one alone for the threat; the time to act is the time to the entry.
    ``"arcs"``: the same on the constant-turn arcs each aircraft's bank predicts
    (:mod:`assembly.turn_prediction`), for its own motion and every belief. ``"intent"``: the
    same on each aircraft's stated intent where it is used, the arcs otherwise.

    Parameters
    ----------
    X : (N, 12) own states
    Xh : (N, N, 12) beliefs (row i: what i knows of every j)
    known : (N, N) bool, the aircraft each one knows of
    separation_m : float, m, the horizontal standard
    vertical_separation_m : float, m, the vertical standard
    lookahead_s : float, s, the horizon
    detector : {"cpa", "intervals", "arcs", "intent"}
    arc_step_s : float, s, the sampling of the arcs (read by ``"arcs"`` and ``"intent"``)
    method : {"numba", "numpy"}, the compiled call (:func:`detect_kernel`) or the numpy reference
    intent : (N, N, INTENT.size), optional, row i: the intents aircraft i knows (the diagonal its
        own; :mod:`assembly.onboard.intent`); read by ``"intent"`` (None: nobody states one)
    heading_tolerance_rad : float, rad, ``"intent"``: an intent is used within this heading error
    track_tolerance_m : float, m, ``"intent"``: and within this distance of its segment

    Returns
    -------
    Detection
    """
    if detector not in DETECTORS:
        raise ValueError(f"detect detector = {detector!r}; expected one of {DETECTORS}")
    R, H, T = float(separation_m), float(vertical_separation_m), float(lookahead_s)
    n = X.shape[0]
    if intent is None or detector != "intent":  # nobody states an intent, or the detector reads none
        intent = np.full((n, n, INTENT.size) if detector == "intent" else (0, 0, INTENT.size), np.nan)
    if method == "numba":
        t = arc_sample_times(T, arc_step_s) if detector in ("arcs", "intent") else np.zeros(2)
        return Detection(*detect_kernel(
            np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(Xh, dtype=float),
            np.ascontiguousarray(known, dtype=np.bool_), R, H, T, DETECTORS.index(detector), t,
            np.ascontiguousarray(intent, dtype=float), float(heading_tolerance_rad),
            float(track_tolerance_m)))
    if method != "numpy":
        raise ValueError(f"detect method = {method!r}; expected 'numba' or 'numpy'")
    t_cpa, d_h, d_z = closest_approach(X, Xh)
    if detector == "cpa":
        close = known & (t_cpa > 0.0) & (t_cpa < T) & (d_h < R)
        np.fill_diagonal(close, False)
        return Detection(t_cpa, d_h, d_z, close, close & (np.abs(d_z) < H))
    if detector == "arcs":
        both = arc_loss_intervals(X, Xh, R, H, T, arc_step_s)
        horizontal = arc_loss_intervals(X, Xh, R, math.inf, T, arc_step_s)
    elif detector == "intent":
        tol = (heading_tolerance_rad, track_tolerance_m)
        both = plan_loss_intervals(X, Xh, intent, R, H, T, arc_step_s, *tol)
        horizontal = plan_loss_intervals(X, Xh, intent, R, math.inf, T, arc_step_s, *tol)
    else:
        r, v = relative_motion(X, Xh)
        both = loss_intervals(r, v, R, H)
        horizontal = loss_intervals(r, v, R, math.inf)
    close = known & conflicts(horizontal, T)
    np.fill_diagonal(close, False)
    conflict = close & conflicts(both, T)
    t_act = np.maximum(np.where(conflict, both.t_in_s, horizontal.t_in_s), 0.0)
    return Detection(t_act, d_h, d_z, close, conflict)


@numba.njit(cache=True)
def detect_kernel(X, Xh, known, R, H, T, detector, t_arc, intent, heading_tol, track_tol):
    """numba twin of :func:`detect`: (t_act, d_h, d_z, close, conflict), each (N, N).

    Parameters
    ----------
    X : (N, 12) own states
    Xh : (N, N, 12) beliefs
    known : (N, N) bool
    R : float, m, the horizontal standard
    H : float, m, the vertical standard
    T : float, s, the horizon
    detector : int, the index of the detector in :data:`DETECTORS`
    t_arc : (K + 1,) s, the arcs' sample times (read by ``"arcs"`` and ``"intent"``)
    intent : (N, N, INTENT.size), the intents each aircraft knows (read by ``"intent"``)
    heading_tol : float, rad, ``"intent"``'s heading tolerance
    track_tol : float, m, ``"intent"``'s distance tolerance
    """
    n = X.shape[0]
    t_act = np.empty((n, n))
    d_h = np.empty((n, n))
    d_z = np.empty((n, n))
    close = np.zeros((n, n), dtype=np.bool_)
    conflict = np.zeros((n, n), dtype=np.bool_)
    if detector == 2:
        both = arc_loss_intervals_kernel(X, Xh, R, H, t_arc)
        horizontal = arc_loss_intervals_kernel(X, Xh, R, np.inf, t_arc)
    elif detector == 3:
        both = plan_loss_intervals_kernel(X, Xh, intent, R, H, t_arc, heading_tol, track_tol)
        horizontal = plan_loss_intervals_kernel(X, Xh, intent, R, np.inf, t_arc, heading_tol, track_tol)
    else:  # not read: typed for numba
        both = horizontal = (t_act, t_act, t_act, t_act)
    v_own = velocity_kernel(X)
    for i in range(n):
        v_of = velocity_kernel(Xh[i])
        for j in range(n):
            rx, ry, rz = Xh[i, j, _IX] - X[i, _IX], Xh[i, j, _IY] - X[i, _IY], Xh[i, j, _IH] - X[i, _IH]
            vx, vy, vz = v_of[j, 0] - v_own[i, 0], v_of[j, 1] - v_own[i, 1], v_of[j, 2] - v_own[i, 2]
            vv = vx * vx + vy * vy + vz * vz
            tc = -(rx * vx + ry * vy + rz * vz) / vv if vv > 1e-9 else 0.0
            tc = max(tc, 0.0)
            if i == j:
                tc, d_h[i, j], d_z[i, j] = np.inf, np.inf, 0.0
            else:
                d_h[i, j], d_z[i, j] = math.hypot(rx + vx * tc, ry + vy * tc), rz + vz * tc
            if detector == 0:
                c = i != j and known[i, j] and 0.0 < tc < T and d_h[i, j] < R
                close[i, j] = c
                conflict[i, j] = c and abs(d_z[i, j]) < H
                t_act[i, j] = tc
                continue
            if detector >= 2:
                b_in, b_out = both[0][i, j], both[1][i, j]
                h_in, h_out = horizontal[0][i, j], horizontal[1][i, j]
            else:
                b_in, b_out, _, _ = loss_interval_scalar(rx, ry, rz, vx, vy, vz, R, H)
                h_in, h_out, _, _ = loss_interval_scalar(rx, ry, rz, vx, vy, vz, R, np.inf)
            c = i != j and known[i, j] and h_in < h_out and h_out > 0.0 and h_in < T
            close[i, j] = c
            conflict[i, j] = c and b_in < b_out and b_out > 0.0 and b_in < T
            t_act[i, j] = max(b_in if conflict[i, j] else h_in, 0.0)
    return t_act, d_h, d_z, close, conflict


class Resolution(NamedTuple):
    """The tactical layer's changes to the commands of one guidance step, each (N,)."""

    active: np.ndarray  # bool: the aircraft is resolving a conflict
    climb_rad: np.ndarray  # the flight-path angle to fly where active (rad)
    turn_rad: np.ndarray  # heading offset to starboard where turning (rad, 0 if none)
    events: list  # (t, aircraft, event, detail)
    sense: np.ndarray  # +1 / -1: above / below its group's mean altitude in the spread, 0 the middle or none


class TacticalAvoidance:
    """The state of every aircraft's resolution (whom it resolves against, its target altitude,
    since when).

    Parameters
    ----------
    n : int
    params : AvoidanceParams (``separation_m``, ``vertical_separation_m``, ``resolution_spread_m``,
        ``lookahead_s``, ``resolution_climb_angle_rad``, ``resolution_turn_rad``, ``sense_tolerance_m``,
        ``clear_hold_s``, ``response_time_s``) with the derived defaults resolved
    method : {"numba", "numpy"}, the detection's compiled call or its numpy reference (:func:`detect`)
    """

    def __init__(self, n: int, params, method: str = "numba"):
        if method not in ("numba", "numpy"):
            raise ValueError(f"TacticalAvoidance method = {method!r}; expected 'numba' or 'numpy'")
        self.n = int(n)
        self.p = params
        self.method = method
        self._quiet = Resolution(np.zeros(self.n, dtype=bool), np.zeros(self.n), np.zeros(self.n), [],
                                 np.zeros(self.n))
        self.against: list[set[int]] = [set() for _ in range(self.n)]
        self.order: list[list[int]] = [[] for _ in range(self.n)]  # i's group, bottom to top
        self.target_h_m = np.full(self.n, np.nan)
        self.turning = np.zeros(self.n, dtype=bool)
        self.clear_since = np.full(self.n, np.nan)
        self.started_s = np.full(self.n, np.nan)
        self.time_off_path_s = np.zeros(self.n)
        self.resolutions = 0
        self.predicted_cpa: dict[tuple[int, int], float] = {}  # pair -> predicted miss distance at the start
        self._t_prev: float | None = None

    def _order(self, group: list[int], h_belief: np.ndarray) -> list[int]:
        """A conflict group bottom to top: by altitude, and within ``sense_tolerance_m`` the lower
        number above (a deterministic rule every member reaches from the same information)."""
        tol = self.p.sense_tolerance_m

        def below(a: int, b: int) -> bool:
            return h_belief[a] < h_belief[b] - tol or (abs(h_belief[a] - h_belief[b]) <= tol and a > b)

        return sorted(group, key=lambda a: sum(below(b, a) for b in group if b != a))

    def _target(self, i: int, h_belief: np.ndarray) -> float:
        """Aircraft i's altitude in its group's vertical spread: ``resolution_spread_m`` apart in
        the group's order, about the group's mean altitude now."""
        order = self.order[i]
        rank = order.index(i)
        return (float(np.mean(h_belief[order]))
                + (rank - 0.5 * (len(order) - 1)) * self.p.resolution_spread_m)

    def _detect(self, X: np.ndarray, Xh: np.ndarray, known: np.ndarray, intent=None) -> Detection:
        """:func:`detect` with the layer's parameters. Either way a vertical manoeuvre does not
        change the horizontal threat, so a resolution is kept while it lasts."""
        p = self.p
        return detect(X, Xh, known, p.separation_m, p.vertical_separation_m, p.lookahead_s, p.detector,
                      p.arc_step_s, method=self.method, intent=intent,
                      heading_tolerance_rad=p.intent_heading_tolerance_rad,
                      track_tolerance_m=p.intent_track_tolerance_m)

    def step(self, t: float, X: np.ndarray, Xh: np.ndarray, known: np.ndarray,
             intent: np.ndarray | None = None) -> Resolution:
        """One guidance step: conflicts predicted from what each aircraft knows, resolutions started,
        widened, kept or ended.

        Parameters
        ----------
        t : float, s
        X : (N, 12) own states
        Xh : (N, N, 12) beliefs
        known : (N, N) bool, the aircraft each one knows of (heard, within R_c or through G1)
        intent : (N, N, INTENT.size), optional, the intents each one knows (``detector = "intent"``)
        """
        p = self.p
        n = self.n
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        t_cpa, d_h, d_z, close, conflict = self._detect(X, Xh, known, intent)
        if not conflict.any() and not any(self.against):  # nobody resolves: the phase laws as they are
            return self._quiet._replace(events=[])
        events = []
        h = X[:, int(S.h)]
        climb = np.zeros(n)
        for i in np.flatnonzero(conflict.any(axis=1) | np.array([bool(a) for a in self.against])):
            new = set(np.flatnonzero(conflict[i]).tolist()) - self.against[i]
            if new:  # a new threat: (re)place the aircraft in its group's vertical spread
                fresh = not self.against[i]
                if fresh:
                    self.started_s[i] = t
                    self.resolutions += 1
                self.against[i] |= new
                h_belief = Xh[i, :, int(S.h)].copy()
                h_belief[i] = h[i]
                self.order[i] = self._order(sorted(self.against[i] | {int(i)}), h_belief)
                self.target_h_m[i] = self._target(int(i), h_belief)
                for j in sorted(new):
                    self.predicted_cpa.setdefault((min(i, j), max(i, j)),
                                                  float(math.hypot(d_h[i, j], d_z[i, j])))
                worst = min(new, key=lambda j: t_cpa[i, j])
                names = ", ".join(f"U{j + 1}" for j in sorted(new))
                if p.detector == "cpa":
                    what = (f"predicted closest approach to U{worst + 1} {d_h[i, worst]:.0f} m horizontally, "
                            f"{d_z[i, worst]:+.0f} m vertically in {t_cpa[i, worst]:.1f} s")
                else:  # the time is the detector's entry into the loss; the distances the straight lines'
                    what = (f"loss of separation with U{worst + 1} predicted in {t_cpa[i, worst]:.1f} s "
                            f"({_PREDICTED_ON[p.detector]}); straight-line closest approach "
                            f"{d_h[i, worst]:.0f} m horizontally, {d_z[i, worst]:+.0f} m vertically")
                events.append((t, int(i) + 1, "resolution_start" if fresh else "resolution_widened",
                               f"against {names}: to {self.target_h_m[i]:.0f} m; {what}"))
            if self.against[i]:  # the target follows the group's altitudes (a fixed point once spread)
                h_belief = Xh[i, :, int(S.h)].copy()
                h_belief[i] = h[i]
                self.target_h_m[i] = self._target(int(i), h_belief)
            live = [j for j in self.against[i] if close[i, j]]
            if live:  # still converging: go to the target altitude and hold it
                self.clear_since[i] = np.nan
                short = self.target_h_m[i] - h[i]
                if abs(short) > p.sense_tolerance_m:
                    climb[i] = math.copysign(p.resolution_climb_angle_rad, short)
                vz = max(X[i, _IV], 1.0) * math.sin(p.resolution_climb_angle_rad)
                # the turn is for a vertical STANDARD out of reach in time; the spread's margin
                # above it (resolution_spread_m - vertical_separation_m per rank) is not needed for it
                order = self.order[i]
                margin = (abs(order.index(i) - 0.5 * (len(order) - 1))
                          * max(p.resolution_spread_m - p.vertical_separation_m, 0.0))
                need = max(abs(short) - margin, 0.0) / vz + p.response_time_s
                late = bool(min(t_cpa[i, j] for j in live) < need)
                # a turn only where it widens the predicted horizontal miss (a crossing pair both
                # turning starboard can close it: tests/test_avoidance.py)
                self.turning[i] = late and _turn_widens_miss(X, Xh, int(i), live, p.resolution_turn_rad)
            else:  # diverging or horizontally clear: hold the altitude, end after clear_hold_s
                if np.isnan(self.clear_since[i]):
                    self.clear_since[i] = t
                self.turning[i] = False
                if t - self.clear_since[i] >= p.clear_hold_s:
                    names = ", ".join(f"U{j + 1}" for j in sorted(self.against[i]))
                    events.append((t, int(i) + 1, "resolution_end",
                                   f"against {names} after {t - self.started_s[i]:.1f} s"))
                    self.against[i] = set()
                    self.order[i] = []
                    self.target_h_m[i] = np.nan
                    self.clear_since[i] = np.nan
        active = np.array([bool(a) for a in self.against])
        self.time_off_path_s += dt * active
        turn = np.where(self.turning & active, p.resolution_turn_rad, 0.0)
        sense = np.zeros(n)
        for i in np.flatnonzero(active):
            order = self.order[i]
            sense[i] = np.sign(order.index(i) - 0.5 * (len(order) - 1))
        return Resolution(active, climb, turn, events, sense)
