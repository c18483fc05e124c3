"""User guidance laws for tests/test_laws.py, selected as ``"tests/law_cases.py:Name"`` (docs/laws.md).

Each keeps what it saw or returned on its instance (the mission's ``laws.laws[i]``).
"""
from __future__ import annotations

import math

from assembly.law_loader import load_law_class
from assembly.onboard import Commands

LeaderFollower = load_law_class("examples.leader_follower:LeaderFollower")  # importable or not


class Level:
    """Straight and level at the speed and heading it first had; records its inbox's ages."""

    def __init__(self, index, n, context, params):
        self.i, self.ctx = index, context
        self.fail_at_s = float(params.get("fail_at_s", math.inf))
        self.fail_aircraft = int(params.get("fail_aircraft", 2)) - 1
        self.start = None
        self.entry_ages: list[tuple[float, float]] = []  # (t, age) of every neighbour entry heard
        self.payload_ages: list[tuple[float, float]] = []
        self.payloads: list[tuple[float, int, float]] = []  # (t, from, payload[0])

    def payload(self):
        return [self.i + 1.0]

    def step(self, t_s, own, inbox):
        for k, r in inbox.reports.items():
            if math.isfinite(r.age_s):
                self.entry_ages.append((t_s, r.age_s))
            if math.isfinite(r.payload_age_s):
                self.payload_ages.append((t_s, r.payload_age_s))
                self.payloads.append((t_s, k, float(r.payload[0])))
        if self.start is None:
            self.start = (own.V_mps, own.psi_rad, own.position_m[2])
        V, psi, h = self.start
        cmd = Commands(min(max(V, self.ctx.V_min_mps), self.ctx.V_max_mps), 0.0,
                       own.theta_trim_rad + max(min((h - own.position_m[2]) / 1500.0, 0.05), -0.05), psi)
        if self.i == self.fail_aircraft and t_s >= self.fail_at_s - 1e-9:
            return self.fail(cmd)
        return cmd

    def fail(self, cmd):
        return cmd


class Raises(Level):
    def fail(self, cmd):
        raise ValueError("the law gave up")


class ReturnsNaN(Level):
    def fail(self, cmd):
        return cmd._replace(V_cmd_mps=math.nan)


class OverBanks(Level):
    def fail(self, cmd):
        return cmd._replace(phi_cmd_rad=self.ctx.bank_limit_rad + 0.1)


class ThreeValues(Level):
    def fail(self, cmd):
        return list(cmd)[:3]


class PicksParams(Level):
    """Refuses unknown parameters (a constructor that raises)."""

    def __init__(self, index, n, context, params):
        unknown = set(params) - {"fail_at_s", "fail_aircraft"}
        if unknown:
            raise TypeError(f"unknown parameters {sorted(unknown)}")
        super().__init__(index, n, context, params)


class RecordingLeaderFollower(LeaderFollower):
    """The example law, keeping every command it returned: ``returned[t] = (V, phi, theta, psi)``."""

    def __init__(self, index, n, context, params):
        super().__init__(index, n, context, params)
        self.returned: dict[float, tuple] = {}

    def step(self, t_s, own, inbox):
        cmd = super().step(t_s, own, inbox)
        self.returned[round(t_s, 6)] = tuple(cmd)
        return cmd


class NoStep:
    def __init__(self, index, n, context, params):
        pass


class StepTakesTime:
    def __init__(self, index, n, context, params):
        pass

    def step(self, t_s):
        return (150.0, 0.0, 0.0, math.nan)
