"""Wall time of the JSBSim fleet: bare ``run()`` versus ``JSBSimFleet.step`` + ``state()``.

Run from the repository root::

    python -m scripts.bench_jsbsim [--n 5] [--seconds 60] [--repeat 3]

Each measurement is a function ``(fleet, trim_controls, n_steps) -> None`` that advances a
freshly trimmed fleet by ``n_steps`` FDM steps; add one to :data:`MEASUREMENTS` (e.g. the
inner-loop-driven fleet) and it appears in the table with its ratio to the bare figure
(issue 3 target: inner-loop-driven / bare <= 2.0). The best of ``--repeat`` runs is shown.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Callable

import numpy as np

from aircraft.fdm import FDMError
from aircraft.jsbsim_fdm import JSBSimFleet

Measurement = Callable[[JSBSimFleet, np.ndarray, int], None]

SPEED_MPS = 150.0  # benchmark flight condition: the paper's mid-envelope, level
ALTITUDE_M = 3000.0
SPACING_M = 200.0  # aircraft side by side along y, far enough not to matter (no coupling)


def bare_run(fleet: JSBSimFleet, u: np.ndarray, n_steps: int) -> None:
    """Only ``FGFDMExec.run()`` on each instance, in lockstep: the floor of any co-simulation."""
    runs = [fleet.exec_instance(i).run for i in range(fleet.n)]
    for _ in range(n_steps):
        for run in runs:
            run()


def fleet_step_state(fleet: JSBSimFleet, u: np.ndarray, n_steps: int) -> None:
    """``JSBSimFleet.step`` (4 command writes, run, failure checks) and ``state()`` every step."""
    for _ in range(n_steps):
        fleet.step(u)
        fleet.state()


MEASUREMENTS: dict[str, Measurement] = {
    "bare run()": bare_run,
    "JSBSimFleet.step + state()": fleet_step_state,
}
BASELINE = "bare run()"


def measure(fn: Measurement, n: int, seconds: float, repeat: int, cache_dir=None) -> float:
    """Best wall time (s) of ``fn`` over ``repeat`` freshly trimmed fleets of ``n`` aircraft."""
    best = float("inf")
    for _ in range(repeat):
        fleet = JSBSimFleet(n, cache_dir=cache_dir)
        u = fleet.reset(SPEED_MPS, ALTITUDE_M, 0.0, 0.0, SPACING_M * np.arange(n))
        n_steps = int(round(seconds / fleet.dt_s))
        t0 = time.perf_counter()
        fn(fleet, u, n_steps)
        best = min(best, time.perf_counter() - t0)
    return best


def run(n: int = 5, seconds: float = 60.0, repeat: int = 3, cache_dir=None,
        measurements: dict[str, Measurement] | None = None) -> dict[str, float]:
    """Time every measurement; return {name: wall time s}."""
    table = measurements if measurements is not None else MEASUREMENTS
    return {name: measure(fn, n, seconds, repeat, cache_dir) for name, fn in table.items()}


def format_table(times: dict[str, float], n: int, seconds: float) -> str:
    frames = seconds * 120.0
    base = times.get(BASELINE)
    lines = [f"{n} JSBSim A4 instances, {seconds:g} s simulated at 120 Hz ({frames:.0f} frames)",
             f"{'measurement':34s} {'wall s':>8s} {'frames/s':>10s} {'x real':>8s} {'/ bare':>7s}"]
    for name, t in times.items():
        ratio = f"{t / base:7.2f}" if base else "      -"
        lines.append(f"{name:34s} {t:8.3f} {frames / t:10.0f} {seconds / t:8.1f} {ratio}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=5, help="number of aircraft (default 5)")
    p.add_argument("--seconds", type=float, default=60.0, help="simulated seconds (default 60)")
    p.add_argument("--repeat", type=int, default=3, help="runs per measurement, best shown")
    p.add_argument("--cache-dir", default=None, help="JSBSim model cache folder")
    a = p.parse_args(argv)
    try:
        if a.n < 1 or a.seconds <= 0 or a.repeat < 1:
            raise ValueError(f"--n {a.n}, --seconds {a.seconds}, --repeat {a.repeat}: "
                             "expected n >= 1, seconds > 0, repeat >= 1")
        times = run(a.n, a.seconds, a.repeat, a.cache_dir)
    except (ValueError, FDMError) as exc:
        print(f"bench_jsbsim: error: {exc}", file=sys.stderr)
        return 2
    print(format_table(times, a.n, a.seconds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
