"""Benchmark of the guidance building blocks (not a test; prints measured numbers).

    python scripts/bench_guidance.py

Topology + APF for N = 100 aircraft per guidance step (target < 1 ms), the path follower for
the 5 aircraft of the paper at 10 Hz, one shortest Dubins path, and the Table 1 allocation.
"""
from __future__ import annotations

import math
import time

import numpy as np

from aircraft import S
from assembly.allocation import PathTable, allocate_optimal, allocate_paper
from assembly.apf import ApfParams, commands_from_force, repulsive_force
from assembly.dubins import planning_radius_m, shortest_path
from assembly.formation import PAPER_LOOSE_OFFSETS_M, PAPER_REFERENCE_POINT_M, assembly_points
from assembly.path_following import PathFollowerGains, build_tracks, follow
from assembly.topology import TopologyParams, adjacency, perfect_beliefs
from assembly.topology_field import pack_field_params, topology_and_field


def timeit(fn, repeat: int) -> float:
    """Median seconds per call over ``repeat`` calls (after 3 warm-up calls)."""
    for _ in range(3):
        fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main() -> None:
    rng = np.random.default_rng(0)
    tp, ap = TopologyParams(), ApfParams()
    for n in (5, 100, 200):
        X = np.zeros((n, 12))
        X[:, S.V] = 150.0
        X[:, S.x:S.h + 1] = rng.uniform(-5000, 5000, (n, 3))
        g1 = np.roll(np.eye(n), 1, axis=0) != 0
        heard, links = np.ones((n, n), dtype=bool), np.zeros((n, n), dtype=bool)
        active = np.zeros(n, dtype=bool)
        pk = pack_field_params(tp, ap, True, 0.5)

        def step(X=X, g1=g1):  # this iteration's fleet, bound (the step is timed right here)
            topo = adjacency(X, g1, tp)
            commands_from_force(repulsive_force(X, topo.A, ap))

        def fused(X=X, g1=g1, heard=heard, links=links, active=active, pk=pk):  # as the mission calls it
            topology_and_field(X, perfect_beliefs(X), g1, heard, pk, links, active)

        print(f"topology + APF, N = {n:3d}: {timeit(step, 200) * 1e3:.3f} ms per guidance step; "
              f"topology, field and link state in one call (the mission's, beliefs included): "
              f"{timeit(fused, 200) * 1e3:.3f} ms")

    P = np.array([[-9000, -500, 3000], [-10000, 1000, 3000], [-10000, -1000, 3000],
                  [7000, 6000, 3000], [7000, -6000, 3000]], float)
    yaw = np.radians([100.0, 45.0, -45.0, 150.0, -150.0])
    pts = assembly_points(PAPER_REFERENCE_POINT_M, PAPER_LOOSE_OFFSETS_M, 0.0, 5)
    R = planning_radius_m(math.radians(30))
    t_path = timeit(lambda: shortest_path((0, 0, 0.3), (4000, -2500, 2.0), R), 2000)
    print(f"shortest_path (6 words): {t_path * 1e6:.1f} us")
    t0 = time.perf_counter()
    table = PathTable(P, yaw, pts, 0.0, R, math.radians(5))
    res = allocate_paper(P, yaw, pts, 0.0, R, math.radians(5), {2: 2, 3: 3}, table=table)
    allocate_optimal(P, yaw, pts, 0.0, R, math.radians(5), {2: 2, 3: 3}, table=table)
    print("Table 1 allocation, paper + optimal (25 paths, crossing checks): "
          f"{time.perf_counter() - t0:.3f} s")
    tr = build_tracks(list(res.paths), 20.0)
    g = PathFollowerGains()
    poses = np.array([p.pose_at(3000.0) for p in res.paths])
    pos = np.column_stack([poses[:, :2] + 30.0, np.full(5, 3000.0)])
    s_prev = np.full(5, 3000.0)
    t_windowed = timeit(lambda: follow(tr, pos, poses[:, 2], np.full(5, 150.0), g, s_prev), 2000)
    print(f"path follower, 5 aircraft, windowed: {t_windowed * 1e6:.1f} us per call")
    t_global = timeit(lambda: follow(tr, pos, poses[:, 2], np.full(5, 150.0), g), 500)
    print(f"path follower, 5 aircraft, global search: {t_global * 1e6:.1f} us per call")


if __name__ == "__main__":
    main()
