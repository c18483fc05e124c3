"""The fleet's commands from the phases in one compiled call (the fast path of
:meth:`assembly.guidance.FleetGuidance.step`).

After the path follower and the phase machine, a guidance step forms each aircraft's
command by the law of its phase and blends in the potential field (docs/model.md §9):

1. the point-assembly speed: time-coordinated arrival on each aircraft's view
   (:func:`assembly.consensus.coordinated_arrival_speed_seen`) or V_h, and at least V_h once
   the aircraft knows that someone has arrived;
2. the accompanying speed V_ig2 = V_h - sum_{j arrived} a_ij K_V (V_i - V_hat_ij), j over the
   arrivals aircraft i knows of (:func:`assembly.consensus.accompany_speed`);

V_h, the arrivals, the remaining path lengths and the compression clock are each aircraft's
own view (its coordination table, :mod:`assembly.onboard.coordination`).
3. the tight laws of Section 3.5 (:func:`assembly.consensus.tight_commands`);
4. the phase laws (:func:`assembly.guidance.phase_laws`), the field's vector sum
   (:func:`assembly.guidance.blend_field`) and the bounds and speed slew
   (:func:`assembly.guidance.finish_commands`).

In Python these are about ten array calls of 1-10 µs each, most of it call overhead for a
5-aircraft fleet. :func:`command_step_kernel` runs all of them in one call on the same
kernels (``name_kernel`` of each piece), so it computes what the piecewise step computes;
``tests/test_guidance_equivalence.py`` checks the whole step against the numpy references
at 1e-12. The scenario's constants go in once, as one vector declared by :data:`COMMAND_PARAMS`.

With the layered method, the tactical layer's resolution of the step (computed first, from the
states and beliefs alone: :class:`assembly.avoidance.TacticalAvoidance`) goes in as four (N,)
arrays and edits the phase laws before the field, as the piecewise step does. It serves the fleet
while all aircraft are members; the step falls back to the piecewise path otherwise (a loss: the
tight laws run on the survivors' sub-arrays).
"""
from __future__ import annotations

import numba
import numpy as np

from assembly.consensus import coordinated_arrival_speed_kernel, tight_commands_kernel
from assembly.guidance import blend_field_kernel, finish_commands_kernel, phase_laws_kernel
from assembly.onboard.coordination import COORD
from assembly.phases import Phase
from simbase.layout import Layout

__all__ = ["COMMAND_PARAMS", "pack_command_params", "command_step_kernel"]

COMMAND_PARAMS = Layout("fleet command parameters", [
    ("V_min_mps", 1), ("V_max_mps", 1), ("V_plan_mps", 1),  # the arrival law's envelope and V_plan
    ("coordinated", 1),  # 1: time-coordinated arrival, 0: V_h alone (the paper's)
    ("K_V", 1), ("K_dd", 1), ("K_y", 1), ("K_psi", 1), ("K_h", 1), ("K_theta", 1), ("K_phi", 1), ("K_x", 1),
    ("track_error_unit_m", 1), ("formation_centre", 1), ("track_correction_limit_rad", 1),
    ("heading_deviation_limit_rad", 1), ("pitch_deviation_limit_rad", 1),
    ("track_origin_m", 3), ("track_e_x", 2), ("track_psi_rad", 1), ("track_theta_rad", 1),
    ("climb_limit_rad", 1), ("altitude_tau_s", 1), ("wings_level", 1), ("standby_field", 1),
    ("right_of_way_gain", 1), ("cap_fraction", 1), ("V_lo_mps", 1), ("V_hi_mps", 1),
    ("max_flight_path_rad", 1),
    ("resolution_owns_vertical", 1),  # 1: a resolving aircraft's field never pushes it into its group
])
_L = COMMAND_PARAMS
_VMIN, _VMAX, _VPLAN, _COORD = _L.V_min_mps, _L.V_max_mps, _L.V_plan_mps, _L.coordinated
_KV, _KDD, _KY, _KPSI = _L.K_V, _L.K_dd, _L.K_y, _L.K_psi
_KH, _KTH, _KPHI, _KX = _L.K_h, _L.K_theta, _L.K_phi, _L.K_x
_UNIT, _CENTRE, _LIMD = _L.track_error_unit_m, _L.formation_centre, _L.track_correction_limit_rad
_LIMPSI, _LIMTH = _L.heading_deviation_limit_rad, _L.pitch_deviation_limit_rad
_ORIGIN, _EX, _PSIL, _THL = _L.track_origin_m, _L.track_e_x, _L.track_psi_rad, _L.track_theta_rad
_CLIMB, _TAU, _WINGS, _SBF = _L.climb_limit_rad, _L.altitude_tau_s, _L.wings_level, _L.standby_field
_GAIN, _FRAC, _VLO, _VHI, _MAXFP = (_L.right_of_way_gain, _L.cap_fraction, _L.V_lo_mps, _L.V_hi_mps,
                                    _L.max_flight_path_rad)
_OWNV = _L.resolution_owns_vertical

_PA, _HOLD = int(Phase.POINT_ASSEMBLY), int(Phase.HOLDING)
_ACC, _TIGHT = int(Phase.ACCOMPANYING), int(Phase.TIGHT)
_IV = 0  # aircraft.state.S.V
_CSTAMP, _CARR, _CPHASE = COORD.stamp_s, COORD.arrival_s, COORD.phase
_CREM, _CSPEED = COORD.remaining_m, COORD.speed_mps


def pack_command_params(guidance) -> np.ndarray:
    """The :data:`COMMAND_PARAMS` vector of a :class:`assembly.guidance.FleetGuidance` (its scenario's
    gains, limits, track frame and choices), float64 (COMMAND_PARAMS.size,)."""
    sc, gd, g, fr = guidance.sc, guidance.sc.guidance, guidance.sc.gains, guidance.frame
    p = np.zeros(COMMAND_PARAMS.size)
    vals = {
        "V_min_mps": guidance.V_min, "V_max_mps": guidance.V_max,
        "V_plan_mps": 0.5 * (guidance.V_min + guidance.V_max),
        "coordinated": gd.arrival_speed == "coordinated", "K_V": g.K_V, "K_dd": g.K_dd, "K_y": g.K_y,
        "K_psi": g.K_psi, "K_h": g.K_h, "K_theta": g.K_theta, "K_phi": g.K_phi, "K_x": g.K_x,
        "track_error_unit_m": gd.track_error_unit_m,
        "formation_centre": gd.track_error_form == "formation_centre",
        "track_correction_limit_rad": gd.track_correction_limit_rad,
        "heading_deviation_limit_rad": gd.heading_deviation_limit_rad,
        "pitch_deviation_limit_rad": gd.pitch_deviation_limit_rad,
        "track_origin_m": fr.origin_m, "track_e_x": fr.e_x, "track_psi_rad": fr.psi_l_rad,
        "track_theta_rad": fr.theta_l_rad, "climb_limit_rad": sc.dubins.max_climb_angle_rad,
        "altitude_tau_s": guidance.altitude_tau_s, "wings_level": gd.accompany_lateral == "wings_level",
        "standby_field": gd.standby_field, "right_of_way_gain": guidance.right_of_way_gain,
        "cap_fraction": guidance.cap_fraction, "V_lo_mps": guidance.V_lo, "V_hi_mps": guidance.V_hi,
        "max_flight_path_rad": guidance.max_flight_path_rad,
        "resolution_owns_vertical": sc.avoidance.resolution_owns_vertical,
    }
    for name in COMMAND_PARAMS.names:
        p[COMMAND_PARAMS.slice(name)] = vals[name]
    return p


@numba.njit(cache=True)
def _arrival_row(table, i, t, members, arrived):
    """Aircraft i's view for the coordinated arrival: the remaining lengths it has heard, each shortened
    by the report's speed times its age, and the members it knows to be en route."""
    n = table.shape[0]
    L_row = np.empty(n)
    en_row = np.empty(n, dtype=np.bool_)
    for k in range(n):
        age = t - table[i, k, _CSTAMP]
        L = table[i, k, _CREM]
        if age > 0.0:
            L = L - age * table[i, k, _CSPEED]
        L_row[k] = L
        en_row[k] = members[k] and table[i, k, _CPHASE] >= _PA and not arrived[i, k] and np.isfinite(L)
    return L_row, en_row


@numba.njit(cache=True)
def _apply_resolution(law, Fm, active, climb, turn, sense, owns_vertical):
    """The tactical layer's resolution on the phase laws (``FleetGuidance._resolve`` and the field's
    vertical part in ``_commands_piecewise``): the flight-path angle of a vertical resolution; a
    starboard turn of the commanded direction (held by a path-following aircraft, whose bank
    command then goes); with ``owns_vertical``, no vertical push of the field against the spread.
    Returns (law, Fm), copies where changed."""
    n = active.shape[0]
    any_active = False
    for i in range(n):
        any_active = any_active or active[i]
    if not any_active:
        return law, Fm
    law = law.copy()
    for i in range(n):
        if not active[i]:
            continue
        law[2, i] = climb[i]
        if turn[i] > 0.0:
            law[4, i] += turn[i]
            if np.isnan(law[3, i]):  # a path-following aircraft holds the turned direction
                law[3, i], law[1, i] = law[4, i], 0.0
            else:
                law[3, i] += turn[i]
    if owns_vertical:
        Fm = Fm.copy()
        for i in range(n):
            if active[i] and Fm[i, 2] * sense[i] <= 0.0:
                Fm[i, 2] = 0.0
    return law, Fm


@numba.njit(cache=True)
def command_step_kernel(ph, have, n_arrived, V_h, bank, head, fpa, t, table, members, same_rows, X, A, Xh,
                        known, offsets, th0, standby, F, slew, V0, step, pk, res_active, res_climb, res_turn,
                        res_sense):
    """The commands of one guidance step from the phases: see the module docstring.

    Parameters
    ----------
    ph : (N,) int phases (after this step's transitions)
    have : bool, paths allocated
    n_arrived : (N,) int, the members each aircraft knows to have arrived
    V_h : (N,) each aircraft's Section 3.4 reference speed (m/s)
    bank, head, fpa : (N,) the path follower's bank (rad), vector-field heading (rad) and flight path (rad)
    t : float, s, the present time
    table : (N, N, COORD.size), each aircraft's coordination table (:mod:`assembly.onboard.coordination`):
        the arrivals it knows of, and the remaining path lengths of those it knows to be en route,
        each shortened by its speed times the report's age (:meth:`FleetGuidance._arrival_views`)
    members : (N,) bool
    same_rows : bool, the rows of the table are all the same (a perfect network)
    X : (N, 12) fleet state
    A : (N, N) adjacency
    Xh : (N, N, 12) beliefs
    known : (N, N) bool, the links heard (diagonal True)
    offsets : (N, N, 3) desired (forward, right, up) offsets, row i as i knows them (m; read in TIGHT and
        COMPLETE)
    th0 : (N,) trim pitch (rad)
    standby : (3, N) STANDBY speed (m/s), heading (rad), altitude (m)
    F : (N, 3) repulsion (m/s)
    slew : bool, slew the speed command
    V0 : (N,) previous speed command (m/s)
    step : float, the speed command's largest change (m/s)
    pk : (COMMAND_PARAMS.size,) the scenario's constants
    res_active : (N,) bool, the aircraft resolving a conflict (the tactical layer's
        :class:`assembly.avoidance.Resolution`; all False when the layer is off)
    res_climb : (N,) the flight-path angle of a resolving aircraft (rad)
    res_turn : (N,) its heading offset to starboard (rad, 0: no turn)
    res_sense : (N,) +1 / -1 / 0: above / below its group's mean altitude, or the middle one

    Returns
    -------
    cmd (N, 4) [V_cmd, phi_cmd, theta_cmd, psi_cmd], T_star (N,) (s, 0 where nobody is en route in the
    aircraft's view)
    """
    n = ph.shape[0]
    pmin, pmax = ph[0], ph[0]
    for i in range(n):
        pmin = ph[i] if ph[i] < pmin else pmin
        pmax = ph[i] if ph[i] > pmax else pmax
    arrived = np.empty((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            arrived[i, j] = np.isfinite(table[i, j, _CARR])
    nan_n = np.full(n, np.nan)
    V_arr = nan_n
    V_acc = nan_n
    T_star = np.zeros(n)
    tc = np.zeros((n, 4))
    if have:
        if pmin <= _PA <= pmax:
            if pk[_COORD] != 0.0:
                V_arr = np.empty(n)
                for i in range(1 if same_rows else n):  # each aircraft's arrival on its own view
                    L_row, en_row = _arrival_row(table, i, t, members, arrived)
                    V_all, T_i = coordinated_arrival_speed_kernel(L_row, en_row, pk[_VMIN], pk[_VMAX],
                                                                  pk[_VPLAN])
                    if same_rows:  # one view for all: the centralised law's
                        for k in range(n):
                            V_arr[k] = V_all[k]
                            T_star[k] = T_i
                    else:
                        V_arr[i] = V_all[i]
                        T_star[i] = T_i
            else:
                V_arr = V_h.copy()
            for i in range(n):
                if n_arrived[i] > 0:
                    V_arr[i] = max(V_arr[i], V_h[i])
        if pmin <= _ACC and pmax >= _HOLD:
            V_acc = np.empty(n)
            for i in range(n):
                s = 0.0
                for j in range(n):
                    if arrived[i, j]:
                        s += A[i, j] * (X[i, _IV] - Xh[i, j, _IV])
                V_acc[i] = V_h[i] - pk[_KV] * s
        if pmax >= _TIGHT:
            oc = np.empty((n, n, 3))  # each row's offsets about their centre
            for r in range(n):
                for k in range(3):
                    m = 0.0
                    for i in range(n):
                        m += offsets[r, i, k]
                    m /= n
                    for i in range(n):
                        oc[r, i, k] = offsets[r, i, k] - m
            tc = tight_commands_kernel(X, Xh, A, known, oc, pk[_ORIGIN:_ORIGIN + 3], pk[_EX:_EX + 2],
                                       pk[_PSIL], pk[_THL], th0, V_h, pk[_KDD], pk[_KY], pk[_KPSI], pk[_KH],
                                       pk[_KTH], pk[_KPHI], pk[_KX], pk[_KV], pk[_UNIT], pk[_CENTRE] != 0.0,
                                       pk[_LIMD], pk[_LIMPSI], pk[_LIMTH])
    law, Fm = phase_laws_kernel(ph, have, standby[0], standby[1], standby[2], X, pk[_CLIMB], pk[_TAU], bank,
                                head, fpa, V_arr, V_acc, tc, th0, F, pk[_WINGS] != 0.0, pk[_SBF] != 0.0)
    law, Fm = _apply_resolution(law, Fm, res_active, res_climb, res_turn, res_sense, pk[_OWNV] != 0.0)
    V_law = np.empty(n)
    for i in range(n):  # a negative speed command is the slowest speed before the field (guidance.step)
        V_law[i] = pk[_VLO] if law[0, i] < 0.0 else law[0, i]
    b = blend_field_kernel(V_law, law[4], law[2], Fm, pk[_GAIN], pk[_FRAC])
    V_prev = V0 if slew else b[0]
    cmd = finish_commands_kernel(b[0], b[1], b[2], Fm, law, th0, pk[_VLO], pk[_VHI], pk[_MAXFP], slew, V_prev,
                                 step)
    return cmd, T_star
