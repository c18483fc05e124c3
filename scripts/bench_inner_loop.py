"""Benchmark: analytic A4 model + ESO + inner loop, microseconds per aircraft-step.

One "step" is one 120 Hz FDM frame; the inner loop runs at 60 Hz (every second frame),
as in ``python -m aircraft.inner_loop``. Also reports the pieces: the FDM step alone,
the inner loop alone (model terms + fused kernel + throttle map) and the kernel alone.

Usage: python scripts/bench_inner_loop.py [--frames 1200]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from aircraft.analytic_fdm import AnalyticFleet
from aircraft.inner_loop import InnerLoop, InnerLoopGains
from aircraft.params import load_aircraft

FDM_HZ, CTRL_HZ = 120, 60


def _setup(n):
    params = load_aircraft("a4")
    fdm = AnalyticFleet(n, 1 / FDM_HZ, aero_scale=1.5)
    trim = fdm.reset(np.full(n, 150.0), np.full(n, 3000.0), np.zeros(n), np.arange(n) * 500.0, np.zeros(n))
    loop = InnerLoop(n, params, 1 / CTRL_HZ, gains=InnerLoopGains())
    loop.reset(fdm.state(), trim)
    X = fdm.state()
    cmd = np.column_stack([np.full(n, 150.0), np.full(n, 0.2), X[:, 7], np.full(n, np.nan)])
    return fdm, loop, trim, cmd


def _time(fn, reps):
    fn()  # warm-up (numba compile / cache load)
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def bench(n, frames):
    fdm, loop, trim, cmd = _setup(n)
    ratio = FDM_HZ // CTRL_HZ
    state = {"k": 0, "U": trim}

    def closed_loop_frame():
        if state["k"] % ratio == 0:
            state["U"] = loop.update(state["k"] / FDM_HZ, fdm.state(), cmd, check=False)
        fdm.step(state["U"], 1)
        state["k"] += 1

    t_cl = _time(closed_loop_frame, frames)
    fdm2, loop2, trim2, _ = _setup(n)
    t_fdm = _time(lambda: fdm2.step(trim2, 1), frames)
    X = fdm2.state()
    t_loop = _time(lambda: loop2.update(0.0, X, cmd, check=False), frames)
    t_loop_checked = _time(lambda: loop2.update(0.0, X, cmd), frames)
    terms = loop2.model_terms(X)
    t_terms = _time(lambda: loop2.model_terms(X), frames)
    t_kernel = _time(lambda: loop2.update(0.0, X, cmd, check=False, terms=terms), frames)
    return t_cl, t_fdm, t_loop, t_loop_checked, t_terms, t_kernel


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=1200)
    a = ap.parse_args()
    print(f"{'N':>4} | {'closed loop us/ac-frame':>23} | {'FDM step us/call':>16} | {'inner loop us/call':>18} | "
          f"{'(checked)':>9} | {'model terms':>11} | {'kernel+throttle':>15}")
    for n in (1, 5, 100):
        t_cl, t_fdm, t_loop, t_chk, t_terms, t_k = bench(n, a.frames if n < 100 else max(200, a.frames // 4))
        print(f"{n:>4} | {t_cl * 1e6 / n:23.2f} | {t_fdm * 1e6:16.1f} | {t_loop * 1e6:18.1f} | {t_chk * 1e6:9.1f} | "
              f"{t_terms * 1e6:11.1f} | {t_k * 1e6:15.1f}")
    print("closed loop = FDM frame at 120 Hz + inner loop every 2nd frame (60 Hz), per aircraft;"
          " other columns per call for the whole fleet")


if __name__ == "__main__":
    main()
