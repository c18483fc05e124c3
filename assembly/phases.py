"""The per-aircraft phase machine of the assembly mission (Sections 2.1, 3.3-3.5).

Phases advance one way only; each transition is an event ``(t_s, aircraft, event, detail)``
returned by :meth:`PhaseMachine.update` (aircraft 1..N as in the paper; 0 = the fleet).
The fleet phase is the least advanced aircraft's.

    STANDBY --start_assembly--> POINT_ASSEMBLY --arrived--> HOLDING (some still en route)
    HOLDING / POINT_ASSEMBLY --all arrived--> ACCOMPANYING
    ACCOMPANYING (every aircraft) --speed spread < accompany_settle_speed_mps for
        accompany_settle_time_s--> TIGHT (all together)
    TIGHT --compression done and RMS error < complete_position_error_m and
        speed spread < complete_speed_spread_mps for complete_hold_s--> COMPLETE

Members (the project's loss handling, :meth:`PhaseMachine.set_members`): after a loss only the
survivors are members. Every rule above then reads the members only (arrivals, "all arrived",
the speed spread, the formation error, the fleet phase); the phases of the others are kept as
they were. Survivors that had completed go back to TIGHT (COMPLETE -> TIGHT, re-forming) and
complete again once the re-formed formation holds; the completion also waits for the end of
the re-forming blend (``reform_until_s``).
"""
from __future__ import annotations

from enum import IntEnum

import numba
import numpy as np

from aircraft import S
from assembly import consensus

__all__ = ["Phase", "Event", "PhaseMachine", "phase_scan", "phase_scan_kernel"]


class Phase(IntEnum):
    STANDBY = 0
    POINT_ASSEMBLY = 1
    HOLDING = 2
    ACCOMPANYING = 3
    TIGHT = 4
    COMPLETE = 5


Event = tuple  # (t_s: float, aircraft: int (0 = fleet), event: str, detail: str)


class PhaseMachine:
    """Phase of every aircraft, arrival times, phase start times and the settle timers.

    Parameters
    ----------
    n : int, number of aircraft
    scenario : ``assembly.scenario.Scenario`` (uses ``phases``, ``formation``)
    method : {"numba", "numpy"}, the fleet scan (:func:`phase_scan`)

    Attributes
    ----------
    phase : (N,) int array of :class:`Phase`
    arrival_time_s : (N,) float, NaN until the aircraft arrives at its assembly point
    phase_start_s : (N, len(Phase)) float, NaN for phases not (yet) entered
    fleet_phase_start_s : dict Phase -> float, when the fleet phase first reached each phase
    """

    def __init__(self, n: int, scenario, method: str = "numba"):
        if method not in ("numba", "numpy"):
            raise ValueError(f"PhaseMachine method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        if int(n) != scenario.n:
            raise ValueError(f"PhaseMachine: n = {n} but scenario {scenario.name!r} "
                             f"has {scenario.n} aircraft")
        self.n = int(n)
        self.cfg = scenario.phases
        self.formation = scenario.formation
        self.compression_time_s = scenario.compression_time_s  # docs/model.md §9.4
        self.phase = np.full(self.n, int(Phase.STANDBY))
        self.arrival_time_s = np.full(self.n, np.nan)
        self.phase_start_s = np.full((self.n, len(Phase)), np.nan)
        self.fleet_phase_start_s: dict[Phase, float] = {}
        self._settle_since_s: float | None = None
        self._complete_since_s: float | None = None
        self._fleet_phase = Phase.STANDBY
        avg = scenario.phases.speed_average_s
        if avg is None:  # turbulence makes the instantaneous speeds of the aircraft differ at random
            w = scenario.wind
            avg = 5.0 if (w.severity != "none") else 0.0
        self.speed_average_s = float(avg)
        self._V_avg: np.ndarray | None = None
        self._t_prev: float | None = None
        self.tight_offsets_m = np.asarray(scenario.formation.tight_offsets_m, dtype=float).copy()
        self.members = np.ones(self.n, dtype=bool)  # aircraft in the formation (all until a loss)
        self._all = True
        self.reform_until_s = -np.inf  # completion waits for the survivors' re-forming blend
        self.completions_s: list[float] = []  # every time the formation completed (again after a loss)

    # ------------------------------------------------------------------ queries
    @property
    def fleet_phase(self) -> Phase:
        """The least advanced member's phase."""
        return Phase(int(self.phase.min() if self._all else self.phase[self.members].min()))

    @property
    def arrived(self) -> np.ndarray:
        """(N,) bool: has reached its assembly point."""
        return np.isfinite(self.arrival_time_s)

    @property
    def n_arrived(self) -> int:
        """Members that have reached their assembly points."""
        a = np.isfinite(self.arrival_time_s)
        return int(a.sum() if self._all else a[self.members].sum())

    @property
    def n_members(self) -> int:
        return int(self.members.sum())

    @property
    def tight_start_s(self) -> float | None:
        return self.fleet_phase_start_s.get(Phase.TIGHT)

    def mask(self, *phases: Phase) -> np.ndarray:
        """(N,) bool: aircraft in any of ``phases``."""
        return np.isin(self.phase, [int(p) for p in phases])

    # ------------------------------------------------------------------ transitions
    def _set(self, t: float, idx: np.ndarray, new: Phase, events: list) -> None:
        if not idx.any():
            return
        for i in np.flatnonzero(idx):
            old = Phase(int(self.phase[i]))
            if old >= new:
                continue
            self.phase[i] = int(new)
            self.phase_start_s[i, int(new)] = t
            events.append((t, int(i) + 1, "phase", f"{old.name} -> {new.name}"))

    def _fleet_events(self, t: float, events: list, fp: int | None = None) -> None:
        fp = int(self.fleet_phase) if fp is None else fp
        if fp <= self._fleet_phase:
            return
        while self._fleet_phase < fp:  # one event per fleet phase entered, in order
            self._fleet_phase = Phase(int(self._fleet_phase) + 1)
            if self._fleet_phase == Phase.HOLDING and fp > Phase.HOLDING:
                continue  # the fleet skips HOLDING when the last aircraft arrives directly
            self.fleet_phase_start_s[self._fleet_phase] = t
            events.append((t, 0, "fleet_phase", self._fleet_phase.name))

    def start_assembly(self, t: float, assignment=None) -> list[Event]:
        """Assembly command acknowledged and points allocated: STANDBY -> POINT_ASSEMBLY.

        Parameters
        ----------
        t : float, s, the time of the start (of the events)
        assignment : (N,) int, 0-based point of each aircraft (None = identity). The
            formation offsets are listed per POINT; aircraft i's offset is that of its point.
        """
        if assignment is not None:
            a = np.asarray(assignment, dtype=int)
            if sorted(a.tolist()) != list(range(self.n)):
                raise ValueError(f"assignment {a.tolist()}: expected a permutation of 0..{self.n - 1}")
            self.tight_offsets_m = np.asarray(self.formation.tight_offsets_m, dtype=float)[a]
        events: list = []
        self._set(t, self.phase == Phase.STANDBY, Phase.POINT_ASSEMBLY, events)
        self._fleet_events(t, events)
        return events

    def update(self, t: float, X: np.ndarray, remaining_length_m: np.ndarray,
               distance_to_point_m: np.ndarray, frame: consensus.TrackFrame | None = None) -> list[Event]:
        """Advance the phases at time ``t``.

        Parameters
        ----------
        t : float, s
        X : (N, 12) fleet state
        remaining_length_m : (N,) remaining Dubins path length, m (ignored once arrived)
        distance_to_point_m : (N,) 3-D distance to the allocated assembly point, m
        frame : TrackFrame of the track A -> B, optional (built from the scenario when None)

        Returns
        -------
        list of events ``(t, aircraft, event, detail)``; each transition is reported once.
        """
        L = np.ascontiguousarray(remaining_length_m, dtype=float)
        d = np.ascontiguousarray(distance_to_point_m, dtype=float)
        events: list = []
        t = float(t)
        ph = self.phase
        V = np.ascontiguousarray(X[:, S.V])
        if self._all:
            pmin, pmax, now, all_arrived, spread = phase_scan(
                ph, d, L, self.arrival_time_s, V, float(self.cfg.arrival_radius_m),
                float(self.cfg.path_end_tolerance_m), method=self.method)
        else:  # the same scan over the members only
            m = np.flatnonzero(self.members)
            pmin, pmax, now_m, all_arrived, spread = phase_scan(
                np.ascontiguousarray(ph[m]), np.ascontiguousarray(d[m]), np.ascontiguousarray(L[m]),
                np.ascontiguousarray(self.arrival_time_s[m]), np.ascontiguousarray(V[m]),
                float(self.cfg.arrival_radius_m), float(self.cfg.path_end_tolerance_m), method=self.method)
            now = np.zeros(self.n, dtype=bool)
            now[m] = now_m
        if self.speed_average_s > 0.0:  # the spread of the low-pass filtered speeds
            if self._V_avg is None:
                self._V_avg = V.copy()
            else:
                self._V_avg += min((t - self._t_prev) / self.speed_average_s, 1.0) * (V - self._V_avg)
            self._t_prev = t
            Va = self._V_avg if self._all else self._V_avg[self.members]
            spread = float(Va.max() - Va.min())
        any_now = pmin <= _PA <= pmax and bool(now.any())
        if any_now:
            for i in np.flatnonzero(now):  # Section 3.3: arrival within the radius, or at the path's end
                self.arrival_time_s[i] = t
                events.append((t, int(i) + 1, "arrived", f"distance {d[i]:.1f} m, remaining path "
                                                         f"{max(L[i], 0.0):.1f} m, "
                                                         f"{self.n_arrived} of {self.n_members} arrived"))
        if pmin >= _ACC:
            pass  # everyone arrived and already accompanying or beyond: no transition here
        elif all_arrived:  # Section 3.4: all arrived -> the accompanying phase for everyone
            self._set(t, (ph < _ACC) & self.members, Phase.ACCOMPANYING, events)
        elif any_now:
            self._set(t, now, Phase.HOLDING, events)
        if events:
            phm = ph if self._all else ph[self.members]
            pmin, pmax = int(phm.min()), int(phm.max())
        if pmin == pmax == _ACC:
            self._settle(t, spread, events)
        elif pmin == pmax == _TIGHT:
            self._completion(t, X, spread, events, frame)
        # the fleet phase is the members' least advanced: pmin, unless this step's events changed it
        self._fleet_events(t, events, fp=None if events else pmin)
        return events

    def set_members(self, t: float, members: np.ndarray, tight_offsets_m: np.ndarray | None = None,
                    reform_until_s: float | None = None) -> list[Event]:
        """Only ``members`` (N,) bool form the formation from now on (a loss; module docstring).

        Parameters
        ----------
        t : float, s
        members : (N,) bool, a subset of the present members (at least one)
        tight_offsets_m : (N, 3), optional, the members' new tight offsets (rows of the others unused)
        reform_until_s : float, optional, the completion waits until this time (the re-forming blend)

        Returns
        -------
        list of events: ``phase`` COMPLETE -> TIGHT for members that had completed (re-forming),
        and ``fleet_phase`` if the fleet phase changes.
        """
        members = np.asarray(members, dtype=bool).copy()
        if members.shape != (self.n,) or not members.any() or (members & ~self.members).any():
            raise ValueError(f"set_members: {members.tolist()}; expected a non-empty subset of the members "
                             f"{self.members.tolist()}")
        self.members = members
        self._all = bool(members.all())
        if tight_offsets_m is not None:
            self.tight_offsets_m = np.asarray(tight_offsets_m, dtype=float).copy()
        if reform_until_s is not None:
            self.reform_until_s = float(reform_until_s)
        events: list = []
        back = members & (self.phase == int(Phase.COMPLETE))
        for i in np.flatnonzero(back):
            self.phase[i] = int(Phase.TIGHT)
            events.append((t, int(i) + 1, "phase", "COMPLETE -> TIGHT (re-forming without the lost "
                                                   "aircraft)"))
        self._complete_since_s = None
        self._settle_since_s = None
        fp = self.fleet_phase
        if fp < self._fleet_phase:  # the survivors re-form: the fleet is back in TIGHT
            self._fleet_phase = fp
            self.fleet_phase_start_s.pop(Phase.COMPLETE, None)
            events.append((t, 0, "fleet_phase", f"{fp.name} (re-forming)"))
        self._fleet_events(t, events)
        return events

    def _settle(self, t: float, spread: float, events: list) -> None:
        """ACCOMPANYING -> TIGHT once the speed spread has stayed below the settle bound (Section 3.4)."""
        if spread < self.cfg.accompany_settle_speed_mps:
            if self._settle_since_s is None:
                self._settle_since_s = t
            if t - self._settle_since_s >= self.cfg.accompany_settle_time_s:
                self._set(t, self.members, Phase.TIGHT, events)
        else:
            self._settle_since_s = None

    def _completion(self, t: float, X: np.ndarray, spread: float, events: list,
                    frame: consensus.TrackFrame | None) -> None:
        """TIGHT -> COMPLETE once compressed, on the offsets and at a common speed (held)."""
        f = self.formation
        if frame is None:
            frame = consensus.track_frame(f.track_point_a_m, f.track_point_b_m)
        if self._all:
            rms = consensus.track_formation_rms(X[:, S.x:S.h + 1], frame, self.tight_offsets_m,
                                                method=self.method)
        else:
            m = self.members
            rms = consensus.track_formation_rms(X[m, S.x:S.h + 1], frame, self.tight_offsets_m[m],
                                                method=self.method)
        t0 = self.fleet_phase_start_s.get(Phase.TIGHT, t)
        ok = (t - t0 >= self.compression_time_s and rms < self.cfg.complete_position_error_m
              and spread < self.cfg.complete_speed_spread_mps and t >= self.reform_until_s)
        if ok:
            if self._complete_since_s is None:
                self._complete_since_s = t
            if t - self._complete_since_s >= self.cfg.complete_hold_s:
                self._set(t, self.members, Phase.COMPLETE, events)
                self.completions_s.append(t)
                events.append((t, 0, "complete",
                               f"formation RMS error {rms:.2f} m, speed spread {spread:.3f} m/s"))
        else:
            self._complete_since_s = None



def phase_scan(ph, d, L, arrival, V, radius, tol, method: str = "numba"):
    """One pass over the fleet for :meth:`PhaseMachine.update`.

    Parameters
    ----------
    ph : (N,) int phases
    d : (N,) distance to the point (m)
    L : (N,) remaining path (m)
    arrival : (N,) arrival times (NaN: not arrived)
    V : (N,) airspeeds (m/s)
    radius : float, arrival radius (m)
    tol : float, path-end tolerance (m)
    method : {"numba", "numpy"}

    Returns
    -------
    (phase min, phase max, arrivals now (N,) bool: in POINT_ASSEMBLY and within ``radius``
    of the point or ``tol`` of the path's end, whether everyone has arrived counting those,
    max(V) - min(V) (NaN if any V is NaN)).
    """
    if method == "numba":
        return phase_scan_kernel(ph, d, L, arrival, V, radius, tol)
    if method != "numpy":
        raise ValueError(f"phase_scan method = {method!r}; expected 'numba' or 'numpy'")
    now = (ph == _PA) & ((d <= radius) | (L <= tol))
    all_arrived = bool(np.all(np.isfinite(arrival) | now))
    return int(ph.min()), int(ph.max()), now, all_arrived, float(V.max() - V.min())


@numba.njit(cache=True)
def phase_scan_kernel(ph, d, L, arrival, V, radius, tol):
    """numba twin of :func:`phase_scan`."""
    n = ph.shape[0]
    lo, hi = ph[0], ph[0]
    now = np.zeros(n, dtype=np.bool_)
    all_arrived = True
    vmax, vmin = V[0], V[0]
    nan = False
    for i in range(n):
        p = ph[i]
        lo = p if p < lo else lo
        hi = p if p > hi else hi
        if p == _PA and (d[i] <= radius or L[i] <= tol):
            now[i] = True
        if not (np.isfinite(arrival[i]) or now[i]):
            all_arrived = False
        v = V[i]
        if v != v:
            nan = True
        vmax = v if v > vmax else vmax
        vmin = v if v < vmin else vmin
    spread = np.nan if nan else vmax - vmin
    return int(lo), int(hi), now, all_arrived, spread


_PA = int(Phase.POINT_ASSEMBLY)
_ACC = int(Phase.ACCOMPANYING)
_TIGHT = int(Phase.TIGHT)
