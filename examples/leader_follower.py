"""A leader-follower guidance law for ``[guidance] law`` (docs/laws.md); not the paper's method.

Until it arrives, each aircraft flies its allocated Dubins path (the path follower's bank command
in ``own``) at its remaining length over the longest remaining length it has heard of, times
V_max; odd-numbered aircraft fly ``layer_m`` higher until 3 km before their point (the
paths of U2 and U3 cross). Then the leader (``leader``, U1 by default) flies along the formation
heading through its point at ``speed_mps`` (an early follower waits at V_min), and every other
aircraft keeps its slot (loose, then tight over the compression time once it is TIGHT) relative
to the leader's last received position, dead-reckoned by its age: desired velocity = leader's +
``k_pos_per_s`` x slot error, altitude held through the flight-path angle. The leader sends its
slot in its payload. No avoidance beyond the layer.

    python -m assembly.run --fdm analytic --set guidance.law=examples.leader_follower:LeaderFollower
"""
import math

import numpy as np

from assembly.onboard import Commands

HOLDING, TIGHT = 2, 4  # assembly.phases.Phase


class LeaderFollower:
    """One aircraft's law: ``LeaderFollower(index, n, context, params)``."""

    def __init__(self, index, n, context, params):
        self.i, self.ctx = index, context
        self.leader = int(params.get("leader", 1)) - 1
        self.speed = float(params.get("speed_mps", 150.0))
        self.k_pos = float(params.get("k_pos_per_s", 0.1))
        self.tau_h = float(params.get("altitude_time_constant_s", 10.0))
        self.layer = float(params.get("layer_m", 200.0)) if index % 2 else 0.0
        self.max_gamma = math.radians(float(params.get("max_flight_path_deg", 5.0)))
        self.slot, self.start = -1, None

    def payload(self):
        return [self.slot]

    def step(self, t_s, own, inbox):
        c = self.ctx
        self.slot = own.slot
        if self.start is None:
            self.start = (own.V_mps, own.psi_rad, own.position_m[2])
        if own.slot < 0:  # STANDBY: straight and level at the start speed, heading and altitude
            V, psi, h = self.start
            return self._cmd(own, V, 0.0, psi, h - own.position_m[2], 0.0)
        h_point = own.assembly_point_m[2]
        if own.phase < HOLDING:  # en route: the path, at a speed that spreads the arrivals
            L = [own.remaining_m] + [r.remaining_m - r.age_s * r.speed_mps for r in inbox.reports.values()
                                     if r.phase == 1 and math.isnan(r.arrival_s)]
            V = c.V_max_mps * own.remaining_m / max(max(L), 1.0)  # the longest path flies V_max
            dh = h_point + (self.layer if own.remaining_m > 3000.0 else 0.0) - own.position_m[2]
            return self._cmd(own, V, own.path_bank_rad, math.nan, dh, 0.0)
        lead = inbox.reports.get(self.leader)
        lead_slot = np.nan if lead is None else lead.payload[0]
        if self.i == self.leader or lead is None or math.isnan(lead.arrival_s) or not lead_slot >= 0:
            V = self.speed if self.i == self.leader else c.V_min_mps  # an early follower waits
            return self._cmd(own, V, 0.0, own.path_heading_rad, h_point - own.position_m[2], 0.0)
        off = c.loose_offsets_m
        if own.phase >= TIGHT:  # compress loose -> tight on the own clock (smoothstep)
            s = min(max((t_s - own.tight_start_s) / c.compression_time_s, 0.0), 1.0)
            w = s * s * (3.0 - 2.0 * s)
            off = (1.0 - w) * c.loose_offsets_m + w * c.tight_offsets_m
        f, r, u = off[own.slot] - off[int(lead_slot)]
        ch, sh = math.cos(c.formation_heading_rad), math.sin(c.formation_heading_rad)
        e = lead.dead_reckoned_m() + np.array([f * ch - r * sh, f * sh + r * ch, u]) - own.position_m
        v = lead.velocity_mps[:2] + self.k_pos * e[:2]
        V = math.hypot(v[0], v[1])
        return self._cmd(own, V, 0.0, math.atan2(v[1], v[0]), e[2], lead.velocity_mps[2])

    def _cmd(self, own, V, phi, psi, dh, climb_mps):
        c = self.ctx
        V = min(max(V, c.V_min_mps), c.V_max_mps)
        gamma = min(max(dh / (V * self.tau_h) + climb_mps / V, -self.max_gamma), self.max_gamma)
        phi = min(max(phi, -c.bank_limit_rad), c.bank_limit_rad)
        return Commands(V, phi, own.theta_trim_rad + gamma, psi)
