"""Benchmark: analytic A4 model + ESO + inner loop, microseconds per aircraft-step.

One "step" is one 120 Hz FDM frame; the inner loop runs every ``120 / control-hz`` frames
(60 Hz as in ``python -m aircraft.inner_loop_check``; ``--control-hz 40`` as in the mission).
Target: closed loop (model + ESO + inner loop) <= 10 us per aircraft-step at N = 100.
Also reports the pieces per call for the whole fleet: the FDM step alone, ``update``
(one fused numba call: model terms + ESO/backstepping/speed law + throttle map), the same
with input checks, the allocating ``model_terms`` and the kernel path given the terms.
Best of ``--repeat`` timings.

Usage: python scripts/bench_inner_loop.py [--frames 1200] [--control-hz 60] [--repeat 5]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from aircraft.analytic_fdm import AnalyticFleet
from aircraft.inner_loop import InnerLoop, InnerLoopGains
from aircraft.params import load_aircraft

FDM_HZ = 120


def _setup(n, ctrl_hz):
    params = load_aircraft("a4")
    fdm = AnalyticFleet(n, 1 / FDM_HZ, aero_scale=1.5)
    trim = fdm.reset(np.full(n, 150.0), np.full(n, 3000.0), np.zeros(n), np.arange(n) * 500.0, np.zeros(n))
    loop = InnerLoop(n, params, 1 / ctrl_hz, gains=InnerLoopGains())
    loop.reset(fdm.state(), trim)
    X = fdm.state()
    cmd = np.column_stack([np.full(n, 150.0), np.full(n, 0.2), X[:, 7], np.full(n, np.nan)])
    return fdm, loop, trim, cmd


def _time(fn, reps, repeat):
    fn()  # warm-up (numba compile / cache load)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def bench(n, frames, ctrl_hz, repeat):
    fdm, loop, trim, cmd = _setup(n, ctrl_hz)
    ratio = FDM_HZ // ctrl_hz
    state = {"k": 0, "U": trim}

    def closed_loop_frame():
        if state["k"] % ratio == 0:
            state["U"] = loop.update(state["k"] / FDM_HZ, fdm.state(), cmd, check=False)
        fdm.step(state["U"], 1)
        state["k"] += 1

    t_cl = _time(closed_loop_frame, frames, repeat)
    fdm2, loop2, trim2, _ = _setup(n, ctrl_hz)
    t_fdm = _time(lambda: fdm2.step(trim2, 1), frames, repeat)
    X = fdm2.state()
    t_loop = _time(lambda: loop2.update(0.0, X, cmd, check=False), frames, repeat)
    t_loop_checked = _time(lambda: loop2.update(0.0, X, cmd), frames, repeat)
    terms = loop2.model_terms(X)
    t_terms = _time(lambda: loop2.model_terms(X), frames, repeat)
    t_kernel = _time(lambda: loop2.update(0.0, X, cmd, check=False, terms=terms), frames, repeat)
    return t_cl, t_fdm, t_loop, t_loop_checked, t_terms, t_kernel


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=1200)
    ap.add_argument("--control-hz", type=int, default=60, choices=(20, 24, 30, 40, 60, 120))
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    print(f"inner loop at {a.control_hz} Hz, FDM at {FDM_HZ} Hz")
    print(f"{'N':>4} | {'closed loop us/ac-step':>22} | {'FDM step us/call':>16} | {'update us/call':>14} | "
          f"{'(checked)':>9} | {'model_terms':>11} | {'given terms':>11}")
    for n in (1, 5, 100):
        t_cl, t_fdm, t_loop, t_chk, t_terms, t_k = bench(n, a.frames if n < 100 else max(200, a.frames // 4),
                                                         a.control_hz, a.repeat)
        print(f"{n:>4} | {t_cl * 1e6 / n:22.2f} | {t_fdm * 1e6:16.1f} | {t_loop * 1e6:14.1f} | "
              f"{t_chk * 1e6:9.1f} | {t_terms * 1e6:11.1f} | {t_k * 1e6:11.1f}")
    print("closed loop = FDM frame at 120 Hz + inner loop every (120 / control-hz) frames, per aircraft"
          " (target <= 10 us at N = 100); other columns per call for the whole fleet")


if __name__ == "__main__":
    main()
