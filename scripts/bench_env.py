"""Steps per second of the PettingZoo environment (``assembly.env.AssemblyEnv``, docs/laws.md §8).

Run from the repository root (on a quiet machine: the load average is printed with the figures)::

    python -m scripts.bench_env [--steps 600] [--repeat 3] [--n 5 20] [--fdm analytic jsbsim]

For each fleet size and backend: one episode is reset (its wall time printed: the mission's
construction, the trim and, on JSBSim, the fleet's instances), then ``--steps`` environment
steps (guidance steps of 0.1 s) are taken with a random policy (each agent's action space
sampled, seeded; the sampling is not timed, only ``env.step``; an episode that ends early, a
random policy's collision, is reset, untimed, and the steps go on), ``--repeat`` times on fresh
episodes; the best and the median steps per second are printed, with the process's CPU time
per step (it varies less than the wall time on a shared machine) and the simulated-time
factor (steps x 0.1 s / wall time). The steps include the mission's one-off work inside them:
the allocation, the Dubins paths and their stretching at the ground station's assignment
(about 2.6 s into the paper scenario), so short episodes of a large fleet read slower; the
rate "after 5 s" counts only the steps from :data:`SETTLED_AFTER_S` on (best episode).
N = 5 is the paper scenario; other sizes are generated (``assembly.scenario.generate``:
``paper_like`` layout, V formation, seed 1), as ``python -m assembly.scenario generate`` does.
The first reset of a process also loads numba's compiled kernels (not counted in the steps).
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from assembly.env import AssemblyEnv
from assembly.scenario import load_scenario
from assembly.scenario.generate import generate

SETTLED_AFTER_S = 5.0  # the "after the allocation" rate counts the steps from this time on


def scenario_for(n: int, folder: Path):
    """The paper scenario for N = 5, else a generated one (written into ``folder``)."""
    if n == 5:
        return load_scenario("paper")
    path = folder / f"generated_{n}.toml"
    path.write_text(generate(n, layout="paper_like", formation="v", seed=1))
    return load_scenario(path)


def bench(sc, fdm: str, steps: int, repeat: int) -> dict:
    """Best and median steps/s of ``repeat`` episodes of ``steps`` random-policy steps."""
    dt = sc.rates.guidance_dt_s
    env = AssemblyEnv(sc, fdm=fdm, duration_s=min(steps * dt + 1.0, sc.duration_s))
    skip = int(round(SETTLED_AFTER_S / dt))
    rates, settled, cpu, resets = [], [], [], []
    for r in range(repeat):
        w0 = time.perf_counter()
        env.reset(seed=r)
        resets.append(time.perf_counter() - w0)
        for i, a in enumerate(env.possible_agents):
            env.action_space(a).seed(1000 * r + i)
        wall, c, first = [], 0.0, None
        while len(wall) < steps:
            if not env.agents:  # an episode that ended early (a random policy collides): go on
                first = len(wall) if first is None else first
                env.reset(seed=r + 100 * len(wall))
            actions = {a: env.action_space(a).sample() for a in env.agents}  # the policy: not timed
            c0, w0 = time.process_time(), time.perf_counter()
            env.step(actions)
            wall.append(time.perf_counter() - w0)
            c += time.process_time() - c0
        rates.append(len(wall) / sum(wall))
        end = len(wall) if first is None else first  # the first episode's steps after SETTLED_AFTER_S
        if end > skip:
            settled.append((end - skip) / sum(wall[skip:end]))
        cpu.append(c / len(wall))
    return {"best": max(rates), "median": statistics.median(rates), "cpu_ms": 1e3 * min(cpu),
            "settled": max(settled) if settled else float("nan"), "reset_s": min(resets),
            "realtime": max(rates) * dt}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600, help="steps per episode (default 600: 60 s)")
    ap.add_argument("--repeat", type=int, default=3, help="episodes per case (default 3)")
    ap.add_argument("--n", type=int, nargs="+", default=[5, 20], help="fleet sizes (default 5 20)")
    ap.add_argument("--fdm", nargs="+", default=["analytic", "jsbsim"], choices=["analytic", "jsbsim"])
    args = ap.parse_args(argv)
    la = os.getloadavg()
    print(f"load average before: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.n:
            sc = scenario_for(n, Path(tmp))
            for fdm in args.fdm:
                r = bench(sc, fdm, args.steps, args.repeat)
                print(f"N = {n:3d} {fdm:8s}: {r['best']:7.0f} steps/s best, {r['median']:7.0f} median "
                      f"({r['cpu_ms']:.2f} ms CPU per step, {r['realtime']:.0f}x real time), "
                      f"{r['settled']:.0f} after {SETTLED_AFTER_S:g} s; reset {r['reset_s']:.2f} s",
                      flush=True)
    la = os.getloadavg()
    print(f"load average after: {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
