"""Fleet guidance: phase laws + path following + potential field -> inner-loop commands.

Each guidance step :meth:`FleetGuidance.step` (1) runs the path follower for every aircraft
(the Dubins path to the assembly point, continued straight along the formation heading:
the loose-formation route), (2) advances the :class:`~assembly.phases.PhaseMachine`, (3)
forms each aircraft's command by the law of its phase (:func:`phase_laws`), (4) adds the
repulsion F of the potential field to the commanded velocity vector (Section 3.2,
:func:`blend_field`) and (5) bounds and slews the result (:func:`finish_commands`).

Command layout (the inner loop's): ``cmd (N, 4) = [V_cmd m/s, phi_cmd rad, theta_cmd rad,
psi_cmd rad]``; the inner loop banks ``phi_ref = clip(phi_cmd + K_psi_phi wrap(psi_cmd -
psi), +-bank_limit)`` and ``psi_cmd = NaN`` means bank only.

Phase laws (docs/model.md §9)
-----------------------------
STANDBY         straight and level: initial speed and heading, altitude held (phi_cmd 0).
POINT_ASSEMBLY  path follower (bank command, psi_cmd NaN; flight path from the follower);
                speed: time-coordinated arrival (``[guidance] arrival_speed = "coordinated"``,
                the project's) or V_h alone (``"paper"``), and at least V_h once someone
                has arrived (Section 3.4: the aircraft behind catch up).
HOLDING,        loose-formation route = the path's straight continuation through the own
ACCOMPANYING    assembly point along the formation heading, phi_cmd = 0 and altitude held
                (Section 3.4); laterally either the follower's vector-field heading
                (``accompany_lateral = "route_heading"``, the project's) or wings level
                (``"wings_level"``, the paper's phi_ig2 = 0); speed
                V_ig2 = V_h - sum_{j arrived} a K_V (V_i - V_j).
TIGHT,          Section 3.5 virtual-centre laws (:func:`assembly.consensus.tight_commands`)
COMPLETE        with the desired offsets compressed loose -> tight over the compression time.

Every piece has a numpy reference ``name`` and a numba twin ``name_kernel``; the
``method`` of :class:`FleetGuidance` picks one path for the whole step. On the numba path
steps (3)-(5), after the phase machine, are one compiled call
(:func:`assembly.guidance_kernel.command_step_kernel`) while every aircraft is a member, with
the layered method's tactical resolution (one compiled detection call,
:func:`assembly.avoidance.detect_kernel`) handed in; the pieces run one by one otherwise.

After a loss (:meth:`FleetGuidance.set_members`) only the survivors are members: the
reference speed counts them, the time-coordinated arrival and the tight laws run on them
alone (the tight laws on their sub-arrays, so the offsets are centred on the survivors), and
the phase machine reads them only; the commands of the others are computed as before and
ignored by the mission. :meth:`FleetGuidance.replan` gives aircraft new paths mid-flight.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numba
import numpy as np

from aircraft import S
from assembly import consensus
from assembly import path_following as pf
from assembly.apf import blend_velocity
from assembly.avoidance import TacticalAvoidance
from assembly.onboard import coordination as coord
from assembly.onboard import intent as intent_mod
from assembly.phases import Phase, PhaseMachine
from assembly.slot_assignment import assign_slots
from simbase.angles import clip_scalar as _clip
from simbase.angles import wrap_pi
from simbase.angles import wrap_pi_scalar as _wrap

__all__ = ["FleetGuidance", "GuidanceOutput", "right_of_way_force", "blend_field", "blend_field_kernel",
           "phase_laws", "phase_laws_kernel", "finish_commands", "finish_commands_kernel"]

_PA, _HOLD = int(Phase.POINT_ASSEMBLY), int(Phase.HOLDING)
_ACC, _TIGHT = int(Phase.ACCOMPANYING), int(Phase.TIGHT)
_IV, _IALPHA, _IPHI, _IPSI = int(S.V), int(S.alpha), int(S.phi), int(S.psi)
_INTENT = slice(coord.COORD.segment_kind, coord.COORD.segment_kind + intent_mod.INTENT.size)  # in an entry
_IX, _IH = int(S.x), int(S.h)
_CREM, _CSPEED = coord.COORD.remaining_m, coord.COORD.speed_mps
_CPHASE, _CARR = coord.COORD.phase, coord.COORD.arrival_s


class GuidanceOutput(NamedTuple):
    cmd: np.ndarray  # (N, 4) [V_cmd, phi_cmd, theta_cmd, psi_cmd]
    events: list  # [(t_s, aircraft 1..N or 0 = fleet, event, detail)]
    remaining_m: np.ndarray  # (N,) remaining Dubins length (NaN before allocation)
    T_star_s: np.ndarray  # (N,) each aircraft's coordinated arrival time to go (0: nobody en route)
    V_h_mps: np.ndarray  # (N,) each aircraft's Section 3.4 reference speed, by the arrivals it knows


def right_of_way_force(F: np.ndarray, gain: float) -> np.ndarray:
    """The starboard ("rule of the air") component added to the repulsion, (N, 3) m/s.

    Rotation is linear, so adding ``gain`` times F_xy turned by -90 deg equals turning every
    pair's repulsion: the two pushes of a pair stay opposite (no net drift), a head-on pair
    both turn right, and a mirror-symmetric pair circulates round each other.

    Parameters
    ----------
    F : (N, 3) repulsion (m/s), x north, y east, h up
    gain : float, 0 = no starboard push

    Returns
    -------
    (N, 3): ``gain [F_y, -F_x, 0]``, F_xy turned by -90 deg of heading (a repulsion pointing
    south, from an aircraft ahead of a north-flying one, gives a push east: to its right).
    """
    F = np.asarray(F, dtype=float)
    return gain * np.column_stack([F[:, 1], -F[:, 0], np.zeros(F.shape[0])])


def blend_field(V_cmd, psi_dir, gamma_cmd, F, gain: float, cap_fraction: float, method: str = "numba"):
    """Blend the repulsion into a commanded velocity vector (Section 3.2; choice: vector sum).

    v = V_cmd [cos g cos psi, cos g sin psi, sin g] + F_a, with F_a = F + F_right capped at
    ``cap_fraction * V_cmd`` (``inf``: no cap); returns |v|, its heading and its flight-path
    angle. Where F = 0 the inputs come back unchanged (heading wrapped).

    The cap is why a close encounter always turns each aircraft to its right: without it a
    repulsion much larger than V (the field grows without bound towards z_min) commands a
    near-reversal of heading whose turn direction flips with round-off.

    Parameters
    ----------
    V_cmd, psi_dir, gamma_cmd : (N,) m/s, rad, rad
    F : (N, 3) m/s
    gain : float, the starboard push (:func:`right_of_way_force`)
    cap_fraction : float
    method : {"numba", "numpy"}

    Returns
    -------
    V (N,) m/s (not clipped), psi (N,) rad, gamma (N,) rad
    """
    V = np.ascontiguousarray(V_cmd, dtype=float)
    psi = np.ascontiguousarray(psi_dir, dtype=float)
    gam = np.ascontiguousarray(gamma_cmd, dtype=float)
    F = np.ascontiguousarray(F, dtype=float)
    if method == "numba":
        o = blend_field_kernel(V, psi, gam, F, float(gain), float(cap_fraction))
        return o[0], o[1], o[2]
    if method != "numpy":
        raise ValueError(f"blend_field method = {method!r}; expected 'numba' or 'numpy'")
    active = np.any(F != 0.0, axis=1)
    psi_w = wrap_pi(psi)
    if not active.any():
        return V.copy(), psi_w, gam.copy()
    Ft = F + right_of_way_force(F, gain)
    mag = np.linalg.norm(Ft, axis=1)
    cap = cap_fraction * V
    Ft = Ft * np.where(mag > cap, cap / np.where(mag > 0.0, mag, 1.0), 1.0)[:, None]
    b = blend_velocity(V, psi_w, gam, Ft)
    return (np.where(active, b.speed_mps, V), np.where(active, b.heading_rad, psi_w),
            np.where(active, b.pitch_rad, gam))


@numba.njit(cache=True)
def blend_field_kernel(V, psi_dir, gam, F, gain, frac):
    """numba twin of :func:`blend_field`: (3, N) rows V, psi, gamma."""
    n = V.shape[0]
    out = np.empty((3, n))
    for i in range(n):
        f0, f1, f2 = F[i, 0], F[i, 1], F[i, 2]
        p = _wrap(psi_dir[i])
        if f0 == 0.0 and f1 == 0.0 and f2 == 0.0:
            out[0, i], out[1, i], out[2, i] = V[i], p, gam[i]
            continue
        t0 = f0 + gain * f1
        t1 = f1 - gain * f0
        t2 = f2
        mag = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        cap = frac * V[i]
        s = cap / mag if mag > cap else 1.0
        vc = V[i] * math.cos(gam[i])
        w0 = vc * math.cos(p) + t0 * s
        w1 = vc * math.sin(p) + t1 * s
        w2 = V[i] * math.sin(gam[i]) + t2 * s
        h = math.hypot(w0, w1)
        out[0, i] = math.sqrt(h * h + w2 * w2)
        out[1, i] = math.atan2(w1, w0)
        out[2, i] = math.atan2(w2, h)
    return out


def phase_laws(ph, have_paths, V_sb, psi_sb, h_sb, X, climb, tau, bank, head, fpa, V_arr, V_acc, tc, th0, F,
               wings_level: bool, standby_field: bool, method: str = "numba"):
    """Each aircraft's phase law (see the module docstring) and the repulsion it feels.

    Parameters
    ----------
    ph : (N,) int phases
    have_paths : bool, paths allocated
    V_sb, psi_sb, h_sb : (N,) STANDBY speed (m/s), heading (rad), altitude (m)
    X : (N, 12) fleet state
    climb : float, flight-path bound (rad)
    tau : float, altitude-hold time constant (s)
    bank, head, fpa : (N,) follower bank (rad), vector-field heading (rad), flight path (rad)
    V_arr, V_acc : (N,) point-assembly and accompanying speed laws (m/s)
    tc : (N, 4) tight commands (only read in TIGHT and COMPLETE)
    th0 : (N,) trim pitch (rad)
    F : (N, 3) repulsion (m/s)
    wings_level : bool, HOLDING/ACCOMPANYING fly wings level (bank only) instead of the route heading
    standby_field : bool, the field acts in STANDBY too
    method : {"numba", "numpy"}

    Returns
    -------
    law (5, N) rows [V_c, phi_c, gamma_c, psi_c (NaN = bank only), psi_dir], the masked F (N, 3).
    """
    if method == "numba":
        return phase_laws_kernel(
            ph, have_paths, V_sb, psi_sb, h_sb, X, climb, tau, bank, head, fpa, V_arr, V_acc,
            tc, th0, F, wings_level, standby_field)
    if method != "numpy":
        raise ValueError(f"phase_laws method = {method!r}; expected 'numba' or 'numpy'")
    n = ph.shape[0]
    V = X[:, S.V]
    law = np.empty((5, n))
    law[0] = V_sb
    law[1] = 0.0
    law[2] = np.clip((h_sb - X[:, S.h]) / (np.maximum(V, 1.0) * tau), -climb, climb)
    law[3] = psi_sb
    law[4] = psi_sb
    if have_paths:
        m = ph == _PA
        law[:, m] = np.stack([V_arr, bank, fpa, np.full(n, np.nan), head])[:, m]
        m = (ph == _HOLD) | (ph == _ACC)
        lat = np.full(n, np.nan) if wings_level else head
        law[:, m] = np.stack([V_acc, np.zeros(n), fpa, lat, head])[:, m]
        m = ph >= _TIGHT
        law[:, m] = np.stack([tc[:, 0], tc[:, 1], tc[:, 2] - th0, tc[:, 3], tc[:, 3]])[:, m]
    on = (ph > int(Phase.STANDBY)) | standby_field
    return law, np.where(on[:, None], F, 0.0)


@numba.njit(cache=True)
def phase_laws_kernel(ph, have, V_sb, psi_sb, h_sb, X, climb, tau, bank, head, fpa, V_arr, V_acc, tc, th0, F,
                      wings_level, standby_field):
    """numba twin of :func:`phase_laws`."""
    n = ph.shape[0]
    law = np.empty((5, n))
    Fm = np.zeros((n, 3))
    for i in range(n):
        p = ph[i]
        if not have or p < _PA:  # STANDBY: straight and level at the initial speed and heading
            V = X[i, _IV] if X[i, _IV] >= 1.0 else 1.0
            law[0, i] = V_sb[i]
            law[1, i] = 0.0
            law[2, i] = _clip((h_sb[i] - X[i, _IH]) / (V * tau), -climb, climb)
            law[3, i] = psi_sb[i]
            law[4, i] = psi_sb[i]
        elif p == _PA:
            law[0, i] = V_arr[i]
            law[1, i] = bank[i]
            law[2, i] = fpa[i]
            law[3, i] = np.nan
            law[4, i] = head[i]
        elif p < _TIGHT:  # HOLDING, ACCOMPANYING
            law[0, i] = V_acc[i]
            law[1, i] = 0.0
            law[2, i] = fpa[i]
            law[3, i] = np.nan if wings_level else head[i]
            law[4, i] = head[i]
        else:  # TIGHT, COMPLETE
            law[0, i] = tc[i, 0]
            law[1, i] = tc[i, 1]
            law[2, i] = tc[i, 2] - th0[i]
            law[3, i] = tc[i, 3]
            law[4, i] = tc[i, 3]
        if p > 0 or standby_field:
            for k in range(3):
                Fm[i, k] = F[i, k]
    return law, Fm


def finish_commands(V_b, psi_b, gam_b, Fm, law, th0, V_lo, V_hi, max_fp, V0, step, method: str = "numba"):
    """Heading and bank after the field, flight-path and speed bounds, speed slew -> cmd (N, 4).

    A bank-only aircraft (psi_c NaN) under the field flies the blended heading itself:
    adding the deflection to its bank would turn the wrong way whenever its heading
    differs from the path's direction (in a turn).

    Parameters
    ----------
    V_b, psi_b, gam_b : (N,) blended speed (m/s), heading and flight path (rad)
    Fm : (N, 3) the repulsion that acted
    law : (5, N) from :func:`phase_laws`
    th0 : (N,) trim pitch (rad)
    V_lo, V_hi : float, speed bounds (m/s)
    max_fp : float, flight-path bound (rad)
    V0 : (N,) previous speed command (m/s) or None (no slew)
    step : float, largest change (m/s)
    method : {"numba", "numpy"}
    """
    slew = V0 is not None
    V0 = V_b if V0 is None else V0
    if method == "numba":
        return finish_commands_kernel(
            V_b, psi_b, gam_b, Fm, law, th0, float(V_lo), float(V_hi), float(max_fp),
            slew, V0, float(step))
    if method != "numpy":
        raise ValueError(f"finish_commands method = {method!r}; expected 'numba' or 'numpy'")
    phi_c, psi_c, psi_dir = law[1], law[3], wrap_pi(law[4])
    bank_only = np.isnan(psi_c)
    avoiding = bank_only & np.any(Fm != 0.0, axis=1)
    dpsi = wrap_pi(psi_b - psi_dir)
    psi_out = np.where(avoiding, psi_b,
                       np.where(bank_only, np.nan, wrap_pi(np.where(bank_only, 0.0, psi_c) + dpsi)))
    V = np.clip(V_b, V_lo, V_hi)
    if slew:
        V = V0 + np.clip(V - V0, -step, step)
    return np.column_stack([V, np.where(avoiding, 0.0, phi_c), th0 + np.clip(gam_b, -max_fp, max_fp),
                            psi_out])


@numba.njit(cache=True)
def finish_commands_kernel(V_b, psi_b, gam_b, Fm, law, th0, V_lo, V_hi, max_fp, slew, V0, step):
    """numba twin of :func:`finish_commands`."""
    n = th0.shape[0]
    cmd = np.empty((n, 4))
    for i in range(n):
        phi_c, psi_c = law[1, i], law[3, i]
        bank_only = psi_c != psi_c
        avoiding = bank_only and (Fm[i, 0] != 0.0 or Fm[i, 1] != 0.0 or Fm[i, 2] != 0.0)
        cmd[i, 1] = 0.0 if avoiding else phi_c
        if avoiding:
            cmd[i, 3] = psi_b[i]
        elif bank_only:
            cmd[i, 3] = np.nan
        else:
            cmd[i, 3] = _wrap(psi_c + _wrap(psi_b[i] - _wrap(law[4, i])))
        cmd[i, 2] = th0[i] + _clip(gam_b[i], -max_fp, max_fp)
        V = _clip(V_b[i], V_lo, V_hi)
        cmd[i, 0] = V0[i] + _clip(V - V0[i], -step, step) if slew else V
    return cmd


class FleetGuidance:
    """The guidance layer of the whole fleet (state: follower arc lengths, phase machine, slew).

    Parameters
    ----------
    scenario : assembly.scenario.Scenario
        Uses its ``[guidance]`` and ``[avoidance]`` choices (speed bounds and slew,
        flight-path bound, starboard turn, avoidance cap, the accompanying and arrival laws).
    method : {"numba", "numpy"}
        The kernels or their numpy references, for every piece of the step.
    relay : callable ``(t, table) -> Inbox``, optional
        Carries each aircraft's coordination table to the others (:class:`assembly.relay.TableRelay`);
        None: a perfect network, every table reaches everyone in the step it is sent.

    Usage
    -----
    ``g = FleetGuidance(sc)``; once allocation is done ``events = g.start_assembly(t, paths)``;
    every guidance step ``out = g.step(t, X, A, F)`` (``A`` the (N, N) adjacency, ``F`` the
    (N, 3) repulsion in m/s, optionally the beliefs ``Xh``) and send ``out.cmd`` to the inner loop.
    """

    def __init__(self, scenario, method: str = "numba", relay=None):
        if method not in ("numba", "numpy"):
            raise ValueError(f"FleetGuidance method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        self.relay = relay  # the message layer's carriage of the coordination tables (None: perfect)
        self.sc = scenario
        self.n = scenario.n
        self.machine = PhaseMachine(self.n, scenario, method=method)
        self.compression_time_s = scenario.compression_time_s  # docs/model.md §9.4
        av, gd = scenario.avoidance, scenario.guidance
        self.right_of_way_gain = float(av.starboard_turn_gain) if av.starboard_turn else 0.0
        self.cap_fraction = float(av.cap_fraction) if av.cap_avoidance else math.inf
        self.max_flight_path_rad = float(av.flight_path_bound_rad) if av.bound_flight_path else 0.5 * math.pi
        self.speed_rate_mps2 = float(gd.speed_command_rate_mps2) if gd.slew_speed_command else math.inf
        self.altitude_tau_s = float(gd.standby_altitude_time_constant_s)
        self.V_min = scenario.speeds.V_min_mps
        self.V_max = scenario.speeds.V_max_mps
        if gd.speed_limits == "formation":
            self.V_lo, self.V_hi = self.V_min, self.V_max
        else:  # "aircraft": only the aircraft data's envelope (a mixed fleet's common one) bounds it
            from aircraft import common_envelope, load_aircraft

            self.V_lo, self.V_hi = common_envelope(load_aircraft(m).envelope for m in scenario.aircraft.types)
        # the STANDBY law's speed, heading and altitude: rows of one (3, N) array (the fused step reads it)
        self._standby = np.stack([np.asarray(scenario.aircraft.speed_mps, dtype=float),
                                  np.asarray(scenario.aircraft.yaw_rad, dtype=float),
                                  np.asarray(scenario.aircraft.position_m, dtype=float)[:, 2]])
        self.standby_speed_mps = self._standby[0]
        self.standby_heading_rad = self._standby[1]
        self.standby_altitude_m = self._standby[2]
        self.tracks: pf.FleetTracks | None = None
        self.points_m: np.ndarray | None = None
        self._s_prev: np.ndarray | None = None
        self._V_prev: tuple[float, np.ndarray] | None = None  # (t, V_cmd) of the last step
        self.loose_offsets_m = np.asarray(scenario.formation.loose_offsets_m, dtype=float).copy()
        self.tight_offsets_m = np.asarray(scenario.formation.tight_offsets_m, dtype=float).copy()
        f = scenario.formation
        self.frame = consensus.track_frame(f.track_point_a_m, f.track_point_b_m)
        self.tactical = None  # the layered method's in-flight layer (assembly.avoidance)
        self._segments = None  # detector "intent": the paths' segments (assembly.onboard.intent)
        self._states_intent = False
        if av.method == "layered":
            self.avoidance = av.resolved(scenario.apf.z_min_m, scenario.topology.comm_radius_m, self.V_min,
                                         self.V_max)
            self.tactical = TacticalAvoidance(self.n, self.avoidance, method=method)
            self._states_intent = self.avoidance.detector == "intent"
        self._zeros4 = np.zeros((self.n, 4))
        self._nan_n = np.full(self.n, np.nan)
        self.members = np.ones(self.n, dtype=bool)  # the aircraft in the formation (all until a loss)
        self._all = True
        self._reform: tuple[float, float, np.ndarray] | None = None  # (t0, duration, offsets at t0)
        self._slots_pending = False  # [formation] tight_slots = "positions": not yet re-assigned
        self.slot_permutation: dict[int, int] = {}  # aircraft -> the aircraft whose tight slot it took
        self.paths: list | None = None  # each aircraft's path (DubinsPath) and altitude profile (or None)
        self.profiles: list | None = None
        self.assignment: np.ndarray | None = None  # (N,) int, each aircraft's 0-based point, once allocated
        self.follow: pf.FollowCommand | None = None  # the path follower's output of the last step (or None)
        # the fused command step (assembly.guidance_kernel) on the numba path, with its constants
        self._command_params = None
        if method == "numba":
            from assembly.guidance_kernel import command_step_kernel, pack_command_params

            self._command_params = pack_command_params(self)
            self._command_step_kernel = command_step_kernel
            self._no_resolution = (np.zeros(self.n, dtype=np.bool_), np.zeros(self.n), np.zeros(self.n),
                                   np.zeros(self.n))
        self._all_known = np.ones((self.n, self.n), dtype=np.bool_)
        self._zeros33 = np.zeros((self.n, self.n, 3))
        self._V_h_tables: dict[int, np.ndarray] = {}
        self._zeros_n = np.zeros(self.n)

    # ------------------------------------------------------------------ set-up
    @property
    def phase(self) -> np.ndarray:
        return self.machine.phase

    def start_assembly(self, t: float, paths: Sequence, assignment=None, altitude_profiles=None,
                       aircraft=None) -> list:
        """Points allocated, paths planned: the aircraft that have the assignment start POINT_ASSEMBLY.

        Parameters
        ----------
        t : float, s, the time of the start (of the events)
        paths : N ``DubinsPath`` (aircraft order), each ending at its assembly point
        assignment : (N,) int, 0-based point of each aircraft (``AllocationResult.assignment``);
            None = identity. Offsets are per point, so aircraft i flies offset[assignment[i]].
        altitude_profiles : N functions of the arc length, optional: the altitude to fly along
            each path (the strategic layer's transit layers); None: the paths' own profiles.
        aircraft : (N,) bool, optional, the aircraft that have received the assignment (None: all);
            the others start when they receive it (:meth:`start_aircraft`)
        """
        if len(paths) != self.n:
            raise ValueError(f"start_assembly: {len(paths)} paths for {self.n} aircraft")
        a = np.arange(self.n) if assignment is None else np.asarray(assignment, dtype=int)
        if sorted(a.tolist()) != list(range(self.n)):
            raise ValueError(f"start_assembly: assignment {a.tolist()}: "
                             f"expected a permutation of 0..{self.n - 1}")
        self.assignment = a.copy()
        self.loose_offsets_m = np.asarray(self.sc.formation.loose_offsets_m, dtype=float)[a]
        self.tight_offsets_m = np.asarray(self.sc.formation.tight_offsets_m, dtype=float)[a]
        self._slots_pending = self.sc.formation.tight_slots == "positions"
        self.tracks = pf.build_tracks(paths, self.sc.path_following.sample_step_m, altitude_profiles)
        if self._states_intent:
            self._segments = intent_mod.segment_table(paths)
        ends = np.array([p.end for p in paths])
        self.points_m = np.column_stack([ends[:, 0], ends[:, 1], [p.h_goal_m for p in paths]])
        self._s_prev = None
        self.paths = list(paths)
        self.profiles = [None] * self.n if altitude_profiles is None else list(altitude_profiles)
        return self.machine.start_assembly(t, a, aircraft)

    def start_aircraft(self, t: float, aircraft) -> list:
        """``aircraft`` (N,) bool have received the assignment now: they start POINT_ASSEMBLY."""
        return self.machine.start_aircraft(t, aircraft)

    def replan(self, aircraft, paths: Sequence, altitude_profiles=None) -> None:
        """New paths for some aircraft (0-based ``aircraft``) from where they are now.

        Each new path is followed from its start (arc length 0); the others keep their paths
        and their place on them. ``altitude_profiles``: one function of the arc length (or None)
        per new path, as in :meth:`start_assembly`.
        """
        idx = [int(i) for i in aircraft]
        if self.paths is None:
            raise ValueError("replan: no paths yet (start_assembly first)")
        if len(paths) != len(idx):
            raise ValueError(f"replan: {len(paths)} paths for {len(idx)} aircraft")
        prof = [None] * len(idx) if altitude_profiles is None else list(altitude_profiles)
        for k, i in enumerate(idx):
            self.paths[i] = paths[k]
            self.profiles[i] = prof[k]
            e = paths[k].end
            self.points_m[i] = (e[0], e[1], paths[k].h_goal_m)
        have = any(p is not None for p in self.profiles)
        self.tracks = pf.build_tracks(self.paths, self.sc.path_following.sample_step_m,
                                      self.profiles if have else None)
        if self._states_intent:
            self._segments = intent_mod.segment_table(self.paths)
        if self._s_prev is not None:
            self._s_prev = self._s_prev.copy()
            self._s_prev[idx] = 0.0

    def _assign_slots(self, t: float) -> list:
        """``[formation] tight_slots = "positions"`` at the first TIGHT entry
        (:mod:`assembly.slot_assignment`): the members' tight offsets permuted by position, on the
        table of the first to enter; returns the event."""
        self._slots_pending = False
        mach = self.machine
        m = np.flatnonzero(self.members)
        first = int(m[np.argmin(np.where(np.isfinite(mach.tight_start_own_s[m]), mach.tight_start_own_s[m],
                                         np.inf))])
        P = coord.believed_positions(mach.table, t)[first][m]
        perm = assign_slots(P, self.tight_offsets_m[m], self.frame)
        if np.array_equal(perm, np.arange(m.size)):
            return []
        tight = self.tight_offsets_m.copy()
        tight[m] = self.tight_offsets_m[m][perm]
        self.tight_offsets_m = tight
        mach.set_tight_offsets(tight)
        moved = ", ".join(f"U{m[a] + 1} -> the slot of U{m[perm[a]] + 1}" for a in range(m.size)
                          if perm[a] != a)
        self.slot_permutation = {int(m[a]) + 1: int(m[perm[a]]) + 1 for a in range(m.size)}
        return [(t, 0, "slots_reassigned", f"by position, on the table of U{first + 1}: {moved}")]

    def set_members(self, t: float, members: np.ndarray, assignment=None,
                    reform_time_s: float | None = None) -> list:
        """Only ``members`` (N,) bool form the formation from now on (a loss); returns the events.

        Parameters
        ----------
        t : float, s
        members : (N,) bool
        assignment : (N,) int, optional, the 0-based point (slot) of each member; the offsets of
            the members are those of their points (None: unchanged)
        reform_time_s : float, optional, the desired offsets blend from the present ones to the
            new ones by smoothstep over this time (None: at once), and the completion waits for it
        """
        before = self.desired_offsets_seen(t)
        if assignment is not None:
            a = np.asarray(assignment, dtype=int)
            m = np.asarray(members, dtype=bool)
            loose = np.asarray(self.sc.formation.loose_offsets_m, dtype=float)
            tight = np.asarray(self.sc.formation.tight_offsets_m, dtype=float)
            self.loose_offsets_m = self.loose_offsets_m.copy()
            self.tight_offsets_m = self.tight_offsets_m.copy()
            self.loose_offsets_m[m] = loose[a[m]]
            self.tight_offsets_m[m] = tight[a[m]]
        self.members = np.asarray(members, dtype=bool).copy()
        self._all = bool(self.members.all())
        until = None
        if reform_time_s is not None:
            self._reform = (float(t), float(reform_time_s), before)
            until = float(t) + float(reform_time_s)
        return self.machine.set_members(t, self.members, self.tight_offsets_m, until)

    # ------------------------------------------------------------------ one step
    def step(self, t: float, X: np.ndarray, A: np.ndarray, F: np.ndarray | None = None,
             theta_trim_rad: np.ndarray | None = None, Xh: np.ndarray | None = None,
             heard: np.ndarray | None = None, known: np.ndarray | None = None) -> GuidanceOutput:
        """Advance the phases and compute the fleet's commands.

        Parameters
        ----------
        t : float, s
        X : (N, 12) fleet state (the FDM's; checked there)
        A : (N, N) adjacency (``A[i, j]``: i uses j)
        F : (N, 3) repulsion, m/s (None = 0)
        theta_trim_rad : (N,), trim pitch theta_i0. Default (choice): alpha cos(phi), the
            pitch of level flight at the current alpha, so theta_cmd = that + gamma_cmd is a
            flight-path command at any speed.
        Xh : (N, N, 12), optional, what each aircraft knows of the others (None: a perfect network)
        heard : (N, N) bool, optional, the links that carry information (None: all)
        known : (N, N) bool, optional, the aircraft each one knows of for the tactical layer
            (None: those it weighs, A > 0)

        Returns
        -------
        GuidanceOutput
        """
        n, method = self.n, self.method
        X = np.ascontiguousarray(X, dtype=float)
        A = np.ascontiguousarray(A, dtype=float)
        F = np.zeros((n, 3)) if F is None else np.ascontiguousarray(F, dtype=float)
        th0 = (X[:, _IALPHA] * np.cos(X[:, _IPHI]) if theta_trim_rad is None
               else np.ascontiguousarray(theta_trim_rad, dtype=float))
        mach = self.machine
        events: list = []
        remaining = self._nan_n
        have = self.tracks is not None
        fc = None
        if have:
            P = np.ascontiguousarray(X[:, _IX:_IH + 1])
            fc = pf.follow(self.tracks, P, X[:, _IPSI], X[:, _IV], self.sc.path_following, self._s_prev,
                           method=method)
            self._s_prev = fc.s_m
            self.follow = fc
            remaining = fc.remaining_m
            dP = P - self.points_m
            if self._segments is not None:  # the intent each aircraft states in its entry (detector intent)
                self._state_intent(X, fc)
            events += mach.update(t, X, remaining, np.sqrt(np.einsum("ij,ij->i", dP, dP)), frame=self.frame,
                                  relay=self.relay)
            if self._slots_pending and np.isfinite(mach.tight_start_own_s[self.members]).any():
                events += self._assign_slots(t)
        ph = mach.phase
        n_arr = mach.n_arrived_believed
        V_h = self._reference_speeds(mach.n_members)[n_arr]
        V0, step = None, 0.0
        if self._V_prev is not None and math.isfinite(self.speed_rate_mps2):
            t0, V0 = self._V_prev
            step = self.speed_rate_mps2 * max(t - t0, 0.0)
        cmd, T_star, res_events = self.commands(t, ph, have, n_arr, V_h, fc, X, A, F, th0, Xh, heard, known,
                                                V0, step)
        events += res_events
        self._V_prev = (t, cmd[:, 0].copy())
        return GuidanceOutput(cmd, events, remaining if have else np.full(n, np.nan), T_star, V_h)

    def commands(self, t, ph, have, n_arr, V_h, fc, X, A, F, th0, Xh, heard, known, V0, step):
        """Steps (3)-(5) of :meth:`step` after the phase machine: the commands from the phases.

        The fused compiled call while every aircraft is a member (the tactical layer's resolution
        computed first and handed in), the pieces one by one otherwise. Row i is formed from row i
        of every input and from aircraft i's rows of the guidance's own state (its coordination
        table, its compression clock, its resolution): what ``assembly.onboard.paper_law`` relies on.

        Parameters
        ----------
        t : float, s
        ph : (N,) int64 phases
        have : bool, paths allocated
        n_arr : (N,) int64 arrivals each knows of
        V_h : (N,) m/s reference speeds
        fc : the path follower's output (``bank_rad``, ``heading_rad``, ``flight_path_rad`` read), or None
        X, A, F, th0, Xh, heard, known : as in :meth:`step`
        V0 : (N,) m/s previous speed commands or None (no slew)
        step : float, m/s, the slew's bound

        Returns
        -------
        (cmd (N, 4), T_star (N,) s, the tactical layer's events)
        """
        if self._command_params is not None and self._all:
            res = None
            if self.tactical is not None:  # the resolutions first: they read the states, not the laws
                res = self._tactical_step(t, X, Xh, A if known is None else known)
            cmd, T_star = self._commands_fused(t, ph, have, n_arr, V_h, fc, X, A, F, th0, Xh, heard, V0, step,
                                               res)
            return cmd, T_star, ([] if res is None else res.events)
        return self._commands_piecewise(t, ph, have, n_arr, V_h, fc, X, A, F, th0, Xh, heard, known, V0, step)

    def _reference_speeds(self, n_members: int) -> np.ndarray:
        """(n_members + 1,) m/s: V_h by the number of arrivals known (Section 3.4), cached per fleet size."""
        tab = self._V_h_tables.get(n_members)
        if tab is None:
            tab = consensus.reference_speeds(np.arange(n_members + 1), n_members, self.V_min, self.V_max)
            self._V_h_tables[n_members] = tab
        return tab

    def _arrival_views(self, t: float):
        """What each aircraft knows for the coordinated arrival, from its coordination table:
        ((N, N) remaining path lengths, dead-reckoned along the path by the report's age and speed;
        (N, N) bool, the members it knows to be en route)."""
        T = self.machine.table
        age = coord.entry_ages(T, t)
        L = T[:, :, _CREM]
        old = age > 0.0
        if old.any():
            L = np.where(old, L - np.where(old, age, 0.0) * T[:, :, _CSPEED], L)
        en = ((T[:, :, _CPHASE] >= _PA) & ~np.isfinite(T[:, :, _CARR]) & self.members[None, :]
              & np.isfinite(L))
        return L, en

    def _commands_piecewise(self, t, ph, have, n_arr, V_h, fc, X, A, F, th0, Xh, heard, known, V0, step):
        """The commands from the phases, piece by piece (the numpy references, a loss's sub-fleet, the
        tactical layer): returns (cmd, T_star (N,), the tactical layer's events)."""
        n, method, gd = self.n, self.method, self.sc.guidance
        T_star = np.zeros(n)
        bank = head = fpa = V_arr = V_acc = self._nan_n
        tc = self._zeros4
        if have:
            bank, head, fpa = fc.bank_rad, fc.heading_rad, fc.flight_path_rad
            phm = ph if self._all else ph[self.members]
            pmin, pmax = int(phm.min()), int(phm.max())
            if pmin <= _PA <= pmax:
                if gd.arrival_speed == "coordinated":
                    L_seen, en_seen = self._arrival_views(t)
                    V_arr, T_star = consensus.coordinated_arrival_speed_seen(
                        L_seen, en_seen, self.V_min, self.V_max, same_rows=self.machine.same_tables,
                        method=method)
                else:  # "paper": V_h alone
                    V_arr = V_h.copy()
                # Section 3.4: once it knows of an arrival, an aircraft behind stays at least at V_h
                V_arr = np.where(n_arr > 0, np.maximum(V_arr, V_h), V_arr)
            if pmin <= _ACC and pmax >= _HOLD:
                V_hat = None if Xh is None else Xh[:, :, S.V]
                V_acc = consensus.accompany_speed(X[:, S.V], self.machine.believed_arrived, A, V_h,
                                                  self.sc.gains.K_V, V_hat)
            if pmax >= _TIGHT:
                off = self.desired_offsets_seen(t)
                if self._all:
                    tc = consensus.tight_commands(X, A, off, self.frame, th0, V_h, self.sc.gains, gd, Xh=Xh,
                                                  heard=heard, method=method)
                else:  # the survivors alone: their offsets centred on them
                    m = np.flatnonzero(self.members)
                    mm = np.ix_(m, m)
                    tc = np.zeros((n, 4))
                    tc[m] = consensus.tight_commands(
                        X[m], A[mm], off[mm], self.frame, th0[m], V_h[m], self.sc.gains, gd,
                        Xh=None if Xh is None else Xh[mm], heard=None if heard is None else heard[mm],
                        method=method)
        law, Fm = phase_laws(
            ph, have, self.standby_speed_mps, self.standby_heading_rad, self.standby_altitude_m, X,
            self.sc.dubins.max_climb_angle_rad, self.altitude_tau_s, bank, head, fpa, V_arr, V_acc,
            tc, th0, F, gd.accompany_lateral == "wings_level", gd.standby_field, method=method)
        res_events: list = []
        if self.tactical is not None:
            law, res_events, res = self._resolve(t, X, Xh, A if known is None else known, law)
            if res.active.any() and self.sc.avoidance.resolution_owns_vertical:
                # the group's vertical spread is the tactical layer's: the field's vertical part
                # may widen it, never push a member towards the others (docs/model.md §12)
                against = res.active & (Fm[:, 2] * res.sense <= 0.0)
                if against.any():
                    Fm = Fm.copy()
                    Fm[against, 2] = 0.0
        # a negative speed command (the tight law's V_c far ahead of the slot) is the slowest
        # speed before the field is added: a negative magnitude would reverse the blended
        # vector's heading and flight-path angle (docs/model.md, the potential field). Positive
        # commands below the envelope blend as they are (the paper's vector sum).
        V_law = np.where(law[0] < 0.0, self.V_lo, law[0])
        V_b, psi_b, gam_b = blend_field(V_law, law[4], law[2], Fm, self.right_of_way_gain, self.cap_fraction,
                                        method=method)
        cmd = finish_commands(V_b, psi_b, gam_b, Fm, law, th0, self.V_lo, self.V_hi, self.max_flight_path_rad,
                              V0, step, method=method)
        return cmd, T_star, res_events

    def _commands_fused(self, t, ph, have, n_arr, V_h, fc, X, A, F, th0, Xh, heard, V0, step, res=None):
        """:meth:`_commands_piecewise` in one compiled call (:mod:`assembly.guidance_kernel`), for the
        whole fleet, with the tactical layer's resolution ``res`` of this step (None: the layer is
        off): returns (cmd, T_star (N,))."""
        if Xh is None:
            from assembly.topology import perfect_beliefs

            Xh = perfect_beliefs(X)
        if heard is None:
            known = self._all_known
        else:
            known = np.array(heard, dtype=np.bool_)
            np.fill_diagonal(known, True)
        tight = have and (ph >= _TIGHT).any()
        off = np.ascontiguousarray(self.desired_offsets_seen(t), dtype=float) if tight else self._zeros33
        nan = self._nan_n
        bank, head, fpa = (nan, nan, nan) if fc is None else (fc.bank_rad, fc.heading_rad, fc.flight_path_rad)
        slew = V0 is not None
        cmd, T_star = self._command_step_kernel(
            ph, have, np.ascontiguousarray(n_arr, dtype=np.int64), np.ascontiguousarray(V_h, dtype=float),
            bank, head, fpa, float(t), self.machine.table, self.members, self.machine.same_tables, X, A,
            np.ascontiguousarray(Xh, dtype=float), known, off, th0, self._standby, F, slew,
            V0 if slew else self._zeros_n, float(step), self._command_params,
            *(self._no_resolution if res is None else (res.active, res.climb_rad, res.turn_rad, res.sense)))
        return cmd, T_star

    def _tactical_step(self, t: float, X: np.ndarray, Xh, known: np.ndarray):
        """The tactical layer's step (:meth:`assembly.avoidance.TacticalAvoidance.step`) on the
        beliefs (None: a perfect network), the aircraft each one knows of (nonzero entries) and,
        for the ``intent`` detector, the intents in each one's coordination table."""
        from assembly.topology import perfect_beliefs

        intent = self.machine.table[:, :, _INTENT] if self._states_intent else None
        return self.tactical.step(t, X, perfect_beliefs(X) if Xh is None else Xh, np.asarray(known) != 0,
                                  intent)

    def _state_intent(self, X: np.ndarray, fc) -> None:
        """Write each aircraft's flight intent (:func:`assembly.onboard.intent.own_intent`: its path
        segment, its planned altitude a look-ahead ahead or its resolution's target) into its own
        coordination-table entry, which its next message carries (module ``assembly.onboard.intent``)."""
        av, tr, mach = self.avoidance, self.tracks, self.machine
        following = (mach.phase == _PA) & self.members
        ahead = np.maximum(X[:, _IV], 1.0) * av.lookahead_s
        q = intent_mod.own_intent(self._segments, fc.s_m, tr.s, tr.h, ahead, following,
                                  self.tactical.target_h_m, av.resolution_climb_angle_rad, method=self.method)
        d = np.arange(self.n)
        mach.table[d, d, _INTENT] = q

    def _resolve(self, t: float, X: np.ndarray, Xh, known: np.ndarray, law: np.ndarray):
        """The tactical layer (:mod:`assembly.avoidance`) on the phase laws: the flight-path angle of
        a vertical resolution, a starboard turn of the commanded direction for a lateral one."""
        res = self._tactical_step(t, X, Xh, known)
        if not res.active.any():
            return law, res.events, res
        law = law.copy()
        a = res.active
        law[2, a] = res.climb_rad[a]
        tn = a & (res.turn_rad > 0.0)
        if tn.any():
            law[4, tn] += res.turn_rad[tn]
            bank_only = np.isnan(law[3])
            hold = tn & bank_only  # a path-following aircraft holds the turned direction
            law[3, hold], law[1, hold] = law[4, hold], 0.0
            law[3, tn & ~bank_only] += res.turn_rad[tn & ~bank_only]
        return law, res.events, res

    def desired_offsets_seen(self, t: float) -> np.ndarray:
        """(N, N, 3) desired (forward, right, up) offsets at time t, row i as aircraft i knows them:
        loose until it enters TIGHT, then compressed on its own clock
        (:attr:`PhaseMachine.tight_start_own_s`); after a re-assignment (:meth:`set_members`) blended
        from the offsets of that time."""
        n = self.n
        t0 = self.machine.tight_start_own_s
        out = np.empty((n, n, 3))
        c0 = t0[0]
        if (t0 == c0).all():  # one clock for all (a perfect network): consensus.compressed_offsets, inline
            s = min(max((t - c0) / self.compression_time_s, 0.0), 1.0)
            w = s * s * (3.0 - 2.0 * s)
            out[:] = (self.tight_offsets_m if w >= 1.0
                      else (1.0 - w) * self.loose_offsets_m + w * self.tight_offsets_m)
        else:
            out[:] = self.loose_offsets_m
            for c in np.unique(t0[np.isfinite(t0)]):  # rows by compression clock
                out[t0 == c] = consensus.compressed_offsets(self.loose_offsets_m, self.tight_offsets_m, t - c,
                                                            self.compression_time_s)
        if self._reform is not None:
            tr, dur, start = self._reform
            w = float(consensus.smoothstep((t - tr) / dur))
            if w >= 1.0:
                self._reform = None
            else:
                out = (1.0 - w) * start + w * out
        return out

    def desired_offsets(self, t: float) -> np.ndarray:
        """(N, 3) each aircraft's own desired offset at time t (the diagonal of
        :meth:`desired_offsets_seen`)."""
        d = np.arange(self.n)
        return self.desired_offsets_seen(t)[d, d]
