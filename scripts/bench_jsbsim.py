"""Wall time of the JSBSim fleet: bare ``run()`` versus ``JSBSimFleet.step`` + ``state()``.

Run from the repository root::

    python -m scripts.bench_jsbsim [--n 5] [--seconds 60] [--repeat 3]

Each measurement is a function ``(fleet, trim_controls, n_steps) -> None`` that advances a
freshly trimmed fleet by ``n_steps`` FDM steps; each in :data:`MEASUREMENTS` appears in the
table with its ratio to the bare figure (target: inner-loop-driven / bare <= 2.0).
The inner-loop rows fly the full inner loop at 40 Hz (ESO + backstepping + speed law,
measured state with the rate-sensor disturbance, w1 as the equivalent moment): once with
the numpy disturbance functions exactly as ``assembly.mission`` calls them, once with the
numba :class:`aircraft.disturbance_kernel.DisturbanceInjector`. The best of ``--repeat``
round-robin runs is shown.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Callable

import numpy as np

from aircraft.disturbance import DisturbanceConfig, equivalent_moment_nm
from aircraft.disturbance_kernel import DisturbanceInjector
from aircraft.fdm import FDMError
from aircraft.inner_loop import InnerLoop
from aircraft.jsbsim_fdm import JSBSimFleet
from aircraft.params import load_aircraft
from aircraft.state import RATES, S
from simbase.units import DEG_TO_RAD

Measurement = Callable[[JSBSimFleet, np.ndarray, int], None]

SPEED_MPS = 150.0  # benchmark flight condition: the paper's mid-envelope, level
ALTITUDE_M = 3000.0
SPACING_M = 200.0  # aircraft side by side along y, far enough not to matter (no coupling)
INNER_LOOP_HZ = 40  # the mission's control rate (scenario rates: 120 Hz FDM, 40 Hz control)
BANK_CMD_RAD = 30.0 * DEG_TO_RAD  # odd aircraft bank +30 deg, even ones hold wings level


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


def _inner_loop_setup(fleet: JSBSimFleet, u: np.ndarray):
    """InnerLoop at 40 Hz reset at the trim, commands and the Section-4 disturbances."""
    ratio = int(round(1.0 / (INNER_LOOP_HZ * fleet.dt_s)))
    params = load_aircraft("a4")
    dist = DisturbanceConfig()
    n = fleet.n
    loop = InnerLoop(n, params, ratio * fleet.dt_s)
    X = fleet.state()
    Xm = X.copy()
    Xm[:, RATES] += dist.rate_sensor_rps(0.0)
    loop.reset(Xm, u)
    cmd = np.column_stack([np.full(n, SPEED_MPS), BANK_CMD_RAD * (np.arange(n) % 2), X[:, S.theta],
                           np.full(n, np.nan)])
    return ratio, params, dist, loop, cmd


def inner_loop_driven(fleet: JSBSimFleet, u: np.ndarray, n_steps: int) -> None:
    """The full inner loop at 40 Hz driving the fleet, disturbances injected with numpy.

    Every control step: read the state, hold the Section-4 w1 as the equivalent body moment
    over the interval (numpy ``disturbance.equivalent_moment_nm``), add the rate-sensor
    disturbance to the measured p, q, r, run ESO + backstepping + speed law
    (:meth:`InnerLoop.update`, model terms included) and step the fleet 3 FDM frames.
    Commands: 150 m/s, bank +30 deg on every second aircraft, trim pitch.
    """
    ratio, params, dist, loop, cmd = _inner_loop_setup(fleet, u)
    n, inertia = fleet.n, params.inertia_kgm2
    done = 0
    while done < n_steps:
        t = fleet.time_s
        X = fleet.state()
        w1 = np.broadcast_to(dist.w1_rps(t), (n, 3))
        fleet.set_disturbance_moment(equivalent_moment_nm(w1, X[:, S.phi], X[:, S.theta], inertia))
        X[:, RATES] += dist.rate_sensor_rps(t)  # state() is a fresh array: measure in place
        U = loop.update(t, X, cmd, check=False)
        k = min(ratio, n_steps - done)
        fleet.step(U, k)
        done += k


def inner_loop_driven_kernel(fleet: JSBSimFleet, u: np.ndarray, n_steps: int) -> None:
    """As :func:`inner_loop_driven`, the disturbance injection by one numba call
    (:class:`aircraft.disturbance_kernel.DisturbanceInjector`, equal to the numpy to 1e-12):
    what ``assembly.mission`` does each control step in wind or after an engine failure."""
    ratio, params, dist, loop, cmd = _inner_loop_setup(fleet, u)
    inj = DisturbanceInjector(dist, params.inertia_kgm2, fleet.n)
    done = 0
    while done < n_steps:
        t = fleet.time_s
        Xm = inj.apply(t, fleet.state(), check=False)
        fleet.set_disturbance_moment(inj.moment_nm)
        U = loop.update(t, Xm, cmd, check=False)
        k = min(ratio, n_steps - done)
        fleet.step(U, k)
        done += k


def inner_loop_interval(fleet: JSBSimFleet, u: np.ndarray, n_steps: int) -> None:
    """As :func:`inner_loop_driven_kernel`, a guidance interval (4 control steps) per call of
    :meth:`JSBSimFleet.fly_interval` (injection and inner loop in one numba call per control step):
    what ``assembly.mission`` does in still air."""
    ratio, params, dist, loop, cmd = _inner_loop_setup(fleet, u)
    inj = DisturbanceInjector(dist, params.inertia_kgm2, fleet.n)
    done = 0
    while done < n_steps:
        k = max(min(4, (n_steps - done) // ratio), 1)
        fleet.fly_interval(loop, inj, cmd, k, ratio)
        done += k * ratio


MEASUREMENTS: dict[str, Measurement] = {
    "bare run()": bare_run,
    "JSBSimFleet.step + state()": fleet_step_state,
    "inner loop 40 Hz, numpy disturbances": inner_loop_driven,
    "inner loop 40 Hz, numba injection": inner_loop_driven_kernel,
    "inner loop 40 Hz, fly_interval (as the mission)": inner_loop_interval,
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
    best = {name: float("inf") for name in table}
    for fn in table.values():  # warm-up: numba cache loads / first-call costs stay out of the timing
        measure(fn, n, 0.1, 1, cache_dir)
    # Round robin (each repeat times every measurement once) so that a load change on a
    # shared machine hits the numerator and the denominator of a ratio alike.
    for _ in range(repeat):
        for name, fn in table.items():
            best[name] = min(best[name], measure(fn, n, seconds, 1, cache_dir))
    return best


def format_table(times: dict[str, float], n: int, seconds: float) -> str:
    frames = seconds * 120.0
    base = times.get(BASELINE)
    w = max([34] + [len(k) for k in times])
    lines = [f"{n} JSBSim A4 instances, {seconds:g} s simulated at 120 Hz ({frames:.0f} frames)",
             f"{'measurement':{w}s} {'wall s':>8s} {'us/frame':>9s} {'frames/s':>10s} {'x real':>8s} "
             f"{'/ bare':>7s}"]
    for name, t in times.items():
        ratio = f"{t / base:7.2f}" if base else "      -"
        lines.append(f"{name:{w}s} {t:8.3f} {t / frames * 1e6:9.1f} {frames / t:10.0f} {seconds / t:8.1f} "
                     f"{ratio}")
    lines.append("target: inner-loop-driven / bare <= 2.0")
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
