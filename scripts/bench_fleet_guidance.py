"""Time one guidance step (FleetGuidance.step, and the mission's whole guidance step) for N = 5 and 100.

    python scripts/bench_fleet_guidance.py

Point assembly and tight phases; synthetic fleet: a grid of aircraft flying north with
straight-ish Dubins paths to a grid of points; the scenario's gains, tight offsets from a
grid. Prints microseconds per step.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from aircraft.state import S
from assembly import apf, dubins, topology
from assembly import kinematic_fleet as kf
from assembly.guidance import FleetGuidance
from assembly.phases import Phase
from assembly.scenario import AircraftSet, load_scenario
from assembly.topology_field import pack_field_params, topology_and_field


def fleet_scenario(n: int):
    sc = load_scenario("paper")
    k = int(np.ceil(np.sqrt(n)))
    grid = np.array([(i // k, i % k) for i in range(n)], dtype=float)
    start = np.column_stack([-20000.0 + 600.0 * grid[:, 0], 600.0 * (grid[:, 1] - k / 2), np.full(n, 3000.0)])
    off = np.column_stack([-300.0 * grid[:, 0], 300.0 * (grid[:, 1] - k / 2), np.zeros(n)])
    form = dataclasses.replace(sc.formation, loose_offsets_m=2 * off, tight_offsets_m=off)
    acs = AircraftSet(position_m=start, yaw_rad=np.zeros(n), speed_mps=np.full(n, 150.0))
    edges = tuple((i + 1, (i + 1) % n + 1) for i in range(n))
    return sc.replace(aircraft=acs, formation=form, g1_edges=edges), start


def bench(n: int, reps: int = 200) -> dict:
    sc, start = fleet_scenario(n)
    g = FleetGuidance(sc)
    pts = start + np.array([15000.0, 0.0, 0.0])
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    paths = [dubins.plan_path(start[i], 0.0, pts[i], 0.0, R, sc.dubins.max_climb_angle_rad) for i in range(n)]
    g.start_assembly(0.0, paths)
    X = kf.initial_state(start, np.zeros(n), np.full(n, 150.0))
    topo = topology.adjacency(X, sc.g1_matrix(), sc.topology)
    F = apf.repulsive_force(X, topo.A, sc.apf)
    out = {}
    for label in ("point_assembly", "tight"):
        if label == "tight":
            g.machine.phase[:] = int(Phase.TIGHT)
            g.machine.fleet_phase_start_s[Phase.TIGHT] = 0.0
            g.machine.tight_start_own_s[:] = 0.0
        g.step(0.1, X, topo.A, F)
        t0 = time.perf_counter()
        for r in range(reps):
            g.step(0.1 + 0.1 * r, X, topo.A, F)
        out[label] = 1e6 * (time.perf_counter() - t0) / reps
    return out


def bench_whole(n: int, reps: int = 200) -> dict:
    """The mission's whole guidance step over a perfect network, as ``Mission._guidance_step`` makes it:
    the beliefs, topology + field + link state in one call, FleetGuidance.step, the topology events."""
    from assembly.mission import Mission
    sc, start = fleet_scenario(n)
    m = Mission.__new__(Mission)  # only the state _topology_events needs
    m.sc = sc
    m._links = np.zeros((n, n), bool)
    m._apf_active = np.zeros(n, bool)
    g = FleetGuidance(sc)
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    pts = start + np.array([15000.0, 0.0, 0.0])
    g.start_assembly(0.0, [dubins.plan_path(start[i], 0.0, pts[i], 0.0, R, sc.dubins.max_climb_angle_rad)
                           for i in range(n)])
    X = kf.initial_state(start, np.zeros(n), np.full(n, 150.0))
    th = X[:, S.theta].copy()
    g1, heard = sc.g1_matrix() != 0, np.ones((n, n), dtype=bool)
    pk = pack_field_params(sc.topology, sc.apf, True, sc.outputs.link_event_weight)
    out = {}
    for label in ("point_assembly", "tight"):
        if label == "tight":
            g.machine.phase[:] = int(Phase.TIGHT)
            g.machine.fleet_phase_start_s[Phase.TIGHT] = 0.0
            g.machine.tight_start_own_s[:] = 0.0

        def one(t):
            Xh = topology.perfect_beliefs(X)
            tf = topology_and_field(X, Xh, g1, heard, pk, m._links, m._apf_active)
            g.step(t, X, tf.topo.A, tf.F, theta_trim_rad=th, Xh=Xh)
            Mission._topology_events(m, t, tf.topo, tf.F, (tf.linked, tf.active, tf.links_changed,
                                                            tf.field_changed))
        one(0.1)
        t0 = time.perf_counter()
        for r in range(reps):
            one(0.1 + 0.1 * r)
        out[label] = 1e6 * (time.perf_counter() - t0) / reps
    return out


def main():
    for n in (5, 100):
        w = bench_whole(n)
        print(f"N = {n:3d} whole guidance step: " + ", ".join(f"{k} {v:7.0f} us" for k, v in w.items()))
    for n in (5, 100):
        r = bench(n)
        print(f"N = {n:3d}: " + ", ".join(f"{k} {v:7.0f} us/step" for k, v in r.items()))


if __name__ == "__main__":
    main()
