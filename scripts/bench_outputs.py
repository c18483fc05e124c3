"""Benchmark of the mission's output layer: Recorder.record_step, Recorder.write, the ACMI
export and the figures, for the paper's size (5 aircraft, 900 s at 10 Hz = 9000 steps).

Run: ``python scripts/bench_outputs.py [--steps 9000] [--aircraft 5]``; prints the times.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from aircraft.state import S
from assembly.acmi import write_acmi
from assembly.figures import make_figures, select_pairs, weight_function
from assembly.recorder import Recorder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=9000)
    ap.add_argument("--aircraft", type=int, default=5)
    args = ap.parse_args()
    T, n = args.steps, args.aircraft
    rng = np.random.default_rng(0)
    t = np.arange(T) * 0.1
    X = rng.normal(size=(T, n, 12))  # full-precision values: worst case for the text size
    X[:, :, S.x] = -9000 + 150 * t[:, None] + 500 * np.arange(n)
    X[:, :, S.y] = 3000 * np.sin(0.01 * t[:, None] + np.arange(n))
    X[:, :, S.h] = 3000 + rng.normal(size=(T, n))
    p = X[:, :, S.x: S.h + 1]
    D = np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1)
    W = weight_function(D, 1800.0, 15.0, 9.0)
    U, C = rng.normal(size=(T, n, 4)), rng.normal(size=(T, n, 4))
    G = np.broadcast_to(rng.random((n, n)) < 0.3, (T, n, n))

    rec = Recorder(n, z_min_m=150.0, comm_radius_m=1800.0)
    t0 = time.perf_counter()
    for k in range(T):
        rec.record_step(t[k], np.zeros(n, int), X[k], U[k], C[k], W[k], G[k])
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        paths = rec.write(out, {"status": "completed"}, ["assembly"])
        t2 = time.perf_counter()
        write_acmi(out / "assembly.acmi", t, X, 34.9, -117.9)
        t3 = time.perf_counter()
        pairs = select_pairs(n, [(1, 2), (2, 1)], rec.pair_min_separation())
        dist, weight = rec.pair_series([(i - 1, j - 1) for i, j in pairs])
        make_figures(out, rec.t_s, rec.X, pairs, dist, weight, g1_edges=[(1, 2), (2, 1)],
                     comm_radius_m=1800.0, c0=15.0, h=9.0, z_min_m=150.0)
        t4 = time.perf_counter()
        sizes = {p.name: p.stat().st_size for p in paths.values()}
        sizes["assembly.acmi"] = (out / "assembly.acmi").stat().st_size
    print(f"{n} aircraft x {T} steps")
    print(f"record_step   {1e6 * (t1 - t0) / T:8.1f} us/step  ({t1 - t0:.3f} s total)")
    print(f"Recorder.write {t2 - t1:7.3f} s   sizes: "
          + ", ".join(f"{k} {v / 1e6:.1f} MB" for k, v in sizes.items()))
    print(f"write_acmi     {t3 - t2:7.3f} s")
    print(f"make_figures   {t4 - t3:7.3f} s")


if __name__ == "__main__":
    main()
