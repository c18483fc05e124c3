"""One guidance step of every aircraft's phase machine, as arrays (docs/model.md §9, §13).

:class:`assembly.phases.PhaseMachine` holds the state and makes the events; the step itself is
two pure functions of arrays, each with a numpy reference and a numba twin (``method=``):

1. :func:`sense` (before the messages go out): each aircraft's own arrival, and its own entry
   of its coordination table;
2. :func:`decide` (after the messages came in): the merge of what it received, then its phase
   transitions in three stages, each on its own table only:

   - stage 1: POINT_ASSEMBLY/HOLDING -> ACCOMPANYING once it knows that every member has
     arrived, POINT_ASSEMBLY -> HOLDING on its own arrival otherwise;
   - stage 2: ACCOMPANYING -> TIGHT on its settle test (the speed spread it sees below
     ``settle_speed_mps`` for ``settle_time_s``) or a report that a member is TIGHT (its
     compression clock then starts at the earliest start it has heard);
   - stage 3: TIGHT -> COMPLETE on its completion test (compressed on its own clock, the
     formation error and the speed spread it sees below their bounds, held for ``hold_s``,
     after ``reform_until_s``) or a report, written at or after ``reformed_at_s``, that a member
     has completed.

The phases are returned after each stage, so that the caller reports each transition in order.
The constants are one vector declared by :data:`MACHINE_PARAMS`.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from aircraft import S
from assembly.consensus import TrackFrame, track_formation_rms, track_formation_rms_kernel
from assembly.onboard import coordination as co
from assembly.onboard.navigation import velocity_kernel
from simbase.layout import Layout

__all__ = ["MACHINE_PARAMS", "pack_machine_params", "sense", "sense_kernel", "decide", "decide_kernel"]

MACHINE_PARAMS = Layout("phase machine parameters", [
    ("arrival_radius_m", 1), ("path_end_tolerance_m", 1), ("settle_speed_mps", 1), ("settle_time_s", 1),
    ("complete_error_m", 1), ("complete_spread_mps", 1), ("complete_hold_s", 1), ("compression_time_s", 1),
    ("speed_average_s", 1), ("track_origin_m", 3), ("track_e_x", 2),
])
_RADIUS, _TOL = MACHINE_PARAMS.arrival_radius_m, MACHINE_PARAMS.path_end_tolerance_m
_SETTLE_V, _SETTLE_T = MACHINE_PARAMS.settle_speed_mps, MACHINE_PARAMS.settle_time_s
_ERR, _SPREAD, _HOLD_T = (MACHINE_PARAMS.complete_error_m, MACHINE_PARAMS.complete_spread_mps,
                          MACHINE_PARAMS.complete_hold_s)
_TC, _AVG = MACHINE_PARAMS.compression_time_s, MACHINE_PARAMS.speed_average_s
_ORIGIN, _EX = MACHINE_PARAMS.track_origin_m, MACHINE_PARAMS.track_e_x

_PA, _HOLDING, _ACC, _TIGHT, _COMPLETE = 1, 2, 3, 4, 5  # assembly.phases.Phase
_STAMP, _ARR, _PHASE, _REM, _TSTART = (co.COORD.stamp_s, co.COORD.arrival_s, co.COORD.phase,
                                       co.COORD.remaining_m, co.COORD.tight_start_s)
_POS, _VEL, _SPEED, _F = co.COORD.position_m, co.COORD.velocity_mps, co.COORD.speed_mps, co.COORD.size
_IX, _IY, _IH, _IV = int(S.x), int(S.y), int(S.h), int(S.V)


def pack_machine_params(phases, compression_time_s: float, speed_average_s: float, frame) -> np.ndarray:
    """The :data:`MACHINE_PARAMS` vector (read-only) from a scenario's ``[phases]``, the compression time,
    the speed averaging time constant and the track frame."""
    p = np.zeros(MACHINE_PARAMS.size)
    vals = {"arrival_radius_m": phases.arrival_radius_m, "path_end_tolerance_m": phases.path_end_tolerance_m,
            "settle_speed_mps": phases.accompany_settle_speed_mps,
            "settle_time_s": phases.accompany_settle_time_s,
            "complete_error_m": phases.complete_position_error_m,
            "complete_spread_mps": phases.complete_speed_spread_mps,
            "complete_hold_s": phases.complete_hold_s,
            "compression_time_s": compression_time_s, "speed_average_s": speed_average_s,
            "track_origin_m": frame.origin_m, "track_e_x": frame.e_x}
    for name in MACHINE_PARAMS.names:
        p[MACHINE_PARAMS.slice(name)] = vals[name]
    p.setflags(write=False)
    return p


# ---------------------------------------------------------------------------- stage 0: own sensing
def sense(t, X, L, d, phase, members, arrival, tight_start, table, pk, method: str = "numba"):
    """Own arrivals and own table entries (module docstring); ``arrival`` and ``table`` in place.

    Parameters
    ----------
    t : float, s
    X : (N, 12) own navigation states
    L : (N,) own remaining path length, m
    d : (N,) own distance to the assembly point, m
    phase : (N,) int64 phases
    members : (N,) bool
    arrival : (N,) s, own arrival times (NaN: not yet)
    tight_start : (N,) s, own compression starts
    table : (N, N, COORD.size)
    pk : (MACHINE_PARAMS.size,)
    method : {"numba", "numpy"}

    Returns
    -------
    (N,) bool, the aircraft that arrived now
    """
    if method == "numba":
        return sense_kernel(float(t), X, L, d, phase, members, arrival, tight_start, table, pk)
    if method != "numpy":
        raise ValueError(f"sense method = {method!r}; expected 'numba' or 'numpy'")
    now = members & (phase == _PA) & ((d <= pk[_RADIUS]) | (L <= pk[_TOL]))  # Section 3.3
    arrival[now] = t
    co.write_own(table, t, X, phase, arrival, L, tight_start)
    return now


@numba.njit(cache=True)
def sense_kernel(t, X, L, d, phase, members, arrival, tight_start, table, pk):
    """numba twin of :func:`sense`."""
    n = X.shape[0]
    now = np.zeros(n, dtype=np.bool_)
    vel = velocity_kernel(X)
    for i in range(n):
        if members[i] and phase[i] == _PA and (d[i] <= pk[_RADIUS] or L[i] <= pk[_TOL]):
            now[i] = True
            arrival[i] = t
        e = table[i, i]
        e[_STAMP] = t
        e[_ARR] = arrival[i]
        e[_PHASE] = phase[i]
        e[_REM] = L[i]
        e[_TSTART] = tight_start[i]
        e[_POS] = X[i, _IX]
        e[_POS + 1] = X[i, _IY]
        e[_POS + 2] = X[i, _IH]
        for k in range(3):
            e[_VEL + k] = vel[i, k]
        e[_SPEED] = X[i, _IV]
    return now


# ---------------------------------------------------------------------------- stages 1-3: decisions
def decide(t, table, tables, slot, broadcast, members, phase, arrival, tight_start, settle_since,
           complete_since, V_avg, avg_first, t_prev, reform_until, reformed_at, member_idx, off_members, pk,
           method: str = "numba"):
    """Merge the inbox, then each aircraft's transitions (module docstring).

    ``table``, ``tight_start``, ``settle_since``, ``complete_since`` and ``V_avg`` are updated
    in place; ``phase`` is not (the stages' phases are returned).

    Parameters
    ----------
    t : float, s
    table : (N, N, COORD.size), after :func:`sense`
    tables, slot, broadcast : the :class:`~assembly.onboard.coordination.Inbox` fields
    members : (N,) bool
    phase : (N,) int64, the phases before this step's transitions
    arrival : (N,) s, own arrival times
    tight_start : (N,) s, own compression starts (NaN before TIGHT)
    settle_since, complete_since : (N,) s, the timers (NaN: not running)
    V_avg : (N, N) m/s, the filtered speeds each aircraft sees (used when speed_average_s > 0)
    avg_first : bool, the first step of the filter (it starts at the speeds seen)
    t_prev : float, s, the previous step's time (for the filter)
    reform_until : float, s, the completion waits until then
    reformed_at : float, s, reports of COMPLETE older than this do not count
    member_idx : (M,) int64, the members' indices
    off_members : (M, 3) m, the members' tight offsets
    pk : (MACHINE_PARAMS.size,)
    method : {"numba", "numpy"}

    Returns
    -------
    ph1, ph2, ph3 : (N,) int64, the phases after stages 1, 2 and 3
    spread : (N,) m/s, the speed spread each aircraft sees (NaN: a member's speed unknown)
    rms : (N,) m, the formation error each TIGHT aircraft sees (inf elsewhere)
    held : (N,) bool, the completion test held for ``hold_s`` (stage 3 on its own test)
    n_arrived : (N,) int64, the members each aircraft knows to have arrived
    """
    if method == "numba":
        return decide_kernel(float(t), table, tables, slot, bool(broadcast), members, phase, arrival,
                             tight_start, settle_since, complete_since, V_avg, bool(avg_first), float(t_prev),
                             float(reform_until), float(reformed_at), member_idx, off_members, pk)
    if method != "numpy":
        raise ValueError(f"decide method = {method!r}; expected 'numba' or 'numpy'")
    co.merge(table, co.Inbox(tables, slot, bool(broadcast)), method="numpy")
    mem = members
    T = table
    known = np.isfinite(T[:, :, _ARR])
    n_arrived = (known & mem[None, :]).sum(axis=1).astype(np.int64)
    all_arrived = (known | ~mem[None, :]).all(axis=1)
    # stage 1 (Section 3.4)
    to_acc = mem & (phase < _ACC) & np.isfinite(arrival) & all_arrived
    now = mem & (phase == _PA) & np.isfinite(arrival) & ~to_acc  # arrived in this step (sense)
    ph1 = np.where(to_acc, _ACC, np.where(now, _HOLDING, phase)).astype(np.int64)
    # the speeds each aircraft sees
    V = T[:, :, _SPEED]
    if pk[_AVG] > 0.0:
        if avg_first:
            V_avg[:] = V
        else:
            V_avg += min((t - t_prev) / pk[_AVG], 1.0) * (V - V_avg)
            fresh = np.isnan(V_avg) & np.isfinite(V)  # heard of for the first time
            V_avg[fresh] = V[fresh]
        V = V_avg
    spread = np.max(V[:, mem], axis=1) - np.min(V[:, mem], axis=1)
    # stage 2
    ph2 = ph1.copy()
    if (ph1[mem] == _ACC).any():
        acc = mem & (ph1 == _ACC)
        ok = acc & (spread < pk[_SETTLE_V])
        settle_since[:] = np.where(ok, np.where(np.isnan(settle_since), t, settle_since), np.nan)
        settled = ok & (t - settle_since >= pk[_SETTLE_T])
        told = (T[:, :, _PHASE] >= _TIGHT) & mem[None, :]
        heard_start = np.where(told & np.isfinite(T[:, :, _TSTART]), T[:, :, _TSTART], np.inf).min(axis=1)
        go = acc & (settled | told.any(axis=1))
        tight_start[go] = np.minimum(np.where(settled, t, np.inf), heard_start)[go]
        ph2[go] = _TIGHT
    # stage 3
    ph3 = ph2.copy()
    rms = np.full(phase.shape[0], np.inf)
    held = np.zeros(phase.shape[0], dtype=bool)
    if (ph2[mem] == _TIGHT).any():
        tight = mem & (ph2 == _TIGHT)
        P = co.believed_positions(T, t)
        origin, e_x = pk[_ORIGIN:_ORIGIN + 3], pk[_EX:_EX + 2]
        frame = TrackFrame(origin, e_x, np.array([-e_x[1], e_x[0]]), math.nan, math.nan)
        rows = np.flatnonzero(tight)
        for i in rows[:1] if broadcast else rows:  # rows identical over a perfect network: once
            rms[i] = track_formation_rms(P[i, member_idx], frame, off_members, method="numpy")
        if broadcast:
            rms[rows] = rms[rows[0]]
        ok = (tight & (t - tight_start >= pk[_TC]) & (rms < pk[_ERR]) & (spread < pk[_SPREAD])
              & (t >= reform_until))
        complete_since[:] = np.where(ok, np.where(np.isnan(complete_since), t, complete_since), np.nan)
        held = ok & (t - complete_since >= pk[_HOLD_T])
        told = ((T[:, :, _PHASE] >= _COMPLETE) & (T[:, :, _STAMP] >= reformed_at) & mem[None, :]).any(axis=1)
        ph3[tight & (held | told)] = _COMPLETE
    return ph1, ph2, ph3, spread, rms, held, n_arrived


@numba.njit(cache=True)
def decide_kernel(t, table, tables, slot, broadcast, members, phase, arrival, tight_start, settle_since,
                  complete_since, V_avg, avg_first, t_prev, reform_until, reformed_at, member_idx,
                  off_members, pk):
    """numba twin of :func:`decide`."""
    n = phase.shape[0]
    # the merge (assembly.onboard.coordination.merge)
    if broadcast:
        own = np.empty((n, _F))
        for k in range(n):
            for f in range(_F):
                own[k, f] = tables[0, k, k, f]
        for i in range(n):
            for k in range(n):
                for f in range(_F):
                    table[i, k, f] = own[k, f]
    else:
        co.merge_kernel(table, tables, slot)
    n_arrived = np.zeros(n, dtype=np.int64)
    ph1 = phase.copy()
    any_acc = False
    for i in range(n):  # stage 1
        all_arr = True
        for k in range(n):
            if members[k]:
                if np.isfinite(table[i, k, _ARR]):
                    n_arrived[i] += 1
                else:
                    all_arr = False
        if members[i] and phase[i] < _ACC and np.isfinite(arrival[i]):
            if all_arr:
                ph1[i] = _ACC
            elif phase[i] == _PA:
                ph1[i] = _HOLDING
        if members[i] and ph1[i] == _ACC:
            any_acc = True
    # the speeds each aircraft sees, their spread over the members
    avg = pk[_AVG] > 0.0
    w = 0.0 if avg_first else min((t - t_prev) / pk[_AVG], 1.0) if avg else 0.0
    spread = np.empty(n)
    for i in range(n):
        lo, hi, nan = np.inf, -np.inf, False
        for k in range(n):
            v = table[i, k, _SPEED]
            if avg:
                if avg_first:
                    V_avg[i, k] = v
                else:
                    a = V_avg[i, k] + w * (v - V_avg[i, k])
                    V_avg[i, k] = v if (a != a and v == v) else a
                v = V_avg[i, k]
            if members[k]:
                if v != v:
                    nan = True
                lo = v if v < lo else lo
                hi = v if v > hi else hi
        spread[i] = np.nan if nan else hi - lo
    ph2 = ph1.copy()
    if any_acc:  # stage 2
        for i in range(n):
            acc = members[i] and ph1[i] == _ACC
            ok = acc and spread[i] < pk[_SETTLE_V]
            if ok:
                if settle_since[i] != settle_since[i]:
                    settle_since[i] = t
            else:
                settle_since[i] = np.nan
            settled = ok and t - settle_since[i] >= pk[_SETTLE_T]
            told, start = False, np.inf
            for k in range(n):
                if members[k] and table[i, k, _PHASE] >= _TIGHT:
                    told = True
                    s = table[i, k, _TSTART]
                    start = s if s < start else start
            if acc and (settled or told):
                tight_start[i] = min(t if settled else np.inf, start)
                ph2[i] = _TIGHT
    ph3 = ph2.copy()
    rms = np.full(n, np.inf)
    held = np.zeros(n, dtype=np.bool_)
    any_tight = False
    for i in range(n):
        if members[i] and ph2[i] == _TIGHT:
            any_tight = True
    if any_tight:  # stage 3
        m = member_idx.shape[0]
        P = np.empty((m, 3))
        origin, e_x = pk[_ORIGIN:_ORIGIN + 3], pk[_EX:_EX + 2]
        first = -1
        for i in range(n):
            if not (members[i] and ph2[i] == _TIGHT):
                continue
            if broadcast and first >= 0:
                rms[i] = rms[first]
            else:
                for r in range(m):
                    k = member_idx[r]
                    age = t - table[i, k, _STAMP]
                    for c in range(3):
                        p = table[i, k, _POS + c]
                        P[r, c] = p + age * table[i, k, _VEL + c] if age > 0.0 else p
                rms[i] = track_formation_rms_kernel(P, origin, e_x, off_members)
                first = i
        for i in range(n):
            tight = members[i] and ph2[i] == _TIGHT
            ok = (tight and t - tight_start[i] >= pk[_TC] and rms[i] < pk[_ERR]
                  and spread[i] < pk[_SPREAD] and t >= reform_until)
            if ok:
                if complete_since[i] != complete_since[i]:
                    complete_since[i] = t
            else:
                complete_since[i] = np.nan
            held[i] = ok and t - complete_since[i] >= pk[_HOLD_T]
            told = False
            for k in range(n):
                if members[k] and table[i, k, _PHASE] >= _COMPLETE and table[i, k, _STAMP] >= reformed_at:
                    told = True
            if tight and (held[i] or told):
                ph3[i] = _COMPLETE
    return ph1, ph2, ph3, spread, rms, held, n_arrived

