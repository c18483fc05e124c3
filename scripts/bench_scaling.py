"""How the mission's cost grows with the fleet: wall time, time per aircraft-step and memory.

Run from the repository root (on a quiet machine: the load average is printed with the table)::

    python scripts/bench_scaling.py [--n 5 10 20 50 100] [--fdm analytic jsbsim] [--duration 120]
                                    [--memory-n 100 --memory-duration 600] [--plot FILE] [--json FILE]

For each fleet size N and backend, one generated scenario (``python -m assembly.scenario
generate --n N --layout paper_like --formation v --seed 0``, every default of the project) is
flown in a fresh process, after a short warm-up run of the same size in that process (numba's
kernels loaded, JSBSim's model files read). Each row gives the wall time of a run of
``--duration`` simulated seconds (from the mission's start to the end of its loop, no files),
its real-time factor, and the process's peak resident memory.

The cost of flying is separated from the start-up (the allocation and the path planning, at
the assembly command) by a second run of half the length: the marginal cost per simulated
second is (wall(D) - wall(D/2)) / (D/2), given per aircraft and guidance step (10 Hz: one step
of guidance, 4 of the inner loop and 12 of the FDM); the start-up is what remains of wall(D).
The allocation's own time (the mission's call of :func:`assembly.allocation.allocate`, the N^2
Dubins paths and the matching) is given too.

``--memory-n`` adds one run of that size and length with its record kept (the memory a
600 s, 100-aircraft run needs: the recorder's arrays grow with N x steps, the topology log
with the pairs within R_c). ``--plot`` writes a log-log plot of the flying cost per simulated
second against N, with lines of slope 1 and 2 for reference.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def measure(n: int, fdm: str, duration_s: float, warmup_s: float) -> dict:
    """One size on one backend, in this process (the child of :func:`main`)."""
    import time
    import tomllib

    import assembly.mission as mission_module
    from assembly.mission import Mission, MissionOptions
    from assembly.scenario import scenario_from_document
    from assembly.scenario.generate import generate

    sc = scenario_from_document(tomllib.loads(generate(n, "paper_like", "v", 0)), Path(f"bench_n{n}.toml"))
    allocate, allocation_s = mission_module.allocate, []

    def timed_allocate(*args, **kwargs):  # the mission's own call, timed (the N^2 paths and the matching)
        t0 = time.perf_counter()
        out = allocate(*args, **kwargs)
        allocation_s.append(time.perf_counter() - t0)
        return out

    mission_module.allocate = timed_allocate

    def fly(d):
        m = Mission(sc, MissionOptions(fdm=fdm, duration_s=d, seed=sc.seed, plots=False))
        t0 = time.perf_counter()
        c0 = time.process_time()
        s = m.run(None)
        return s, time.perf_counter() - t0, time.process_time() - c0, m

    fly(warmup_s)
    s_half, wall_half, _, _ = fly(0.5 * duration_s)
    s, wall, cpu, m = fly(duration_s)
    sim = float(s["sim_time_s"])
    marginal = (wall - wall_half) / (sim - float(s_half["sim_time_s"]))  # wall s per simulated s
    rec = m.recorder
    record_mb = sum(getattr(rec, a).nbytes for a in ("X", "controls", "cmd") if hasattr(rec, a)) / 2**20
    return {"n": n, "fdm": fdm, "sim_s": sim, "wall_s": wall, "cpu_s": cpu, "realtime_factor": sim / wall,
            "us_per_aircraft_s": 1e6 * marginal / n, "marginal_realtime_factor": 1.0 / marginal,
            "startup_s": wall - marginal * sim, "allocation_s": allocation_s[-1] if allocation_s else None,
            "us_per_aircraft_step": 1e6 * marginal / (n * sc.rates.guidance_hz), "status": s["status"],
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "record_mb": record_mb}


def _child(n: int, fdm: str, duration_s: float, warmup_s: float) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", str(n), fdm, str(duration_s), str(warmup_s)],
                         cwd=REPO, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"N = {n} on {fdm}: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def table(rows: list[dict]) -> str:
    lines = ["| backend | N | simulated (s) | wall (s) | real-time factor | start-up (s) "
             "| of it, allocation (s) | flying: real-time factor "
             "| flying: µs per aircraft-step (10 Hz guidance step) | peak memory (MB) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        alloc = "-" if r["allocation_s"] is None else f"{r['allocation_s']:.2f}"
        lines.append(f"| {r['fdm']} | {r['n']} | {r['sim_s']:.0f} | {r['wall_s']:.1f} "
                     f"| {r['realtime_factor']:.1f} | {r['startup_s']:.1f} | {alloc} "
                     f"| {r['marginal_realtime_factor']:.1f} "
                     f"| {r['us_per_aircraft_step']:.0f} | {r['peak_rss_mb']:.0f} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import numpy as np
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.2))
    ax = fig.add_subplot()
    for fdm in dict.fromkeys(r["fdm"] for r in rows):
        rr = [r for r in rows if r["fdm"] == fdm]
        n = np.array([r["n"] for r in rr], dtype=float)
        y = np.array([1.0 / r["marginal_realtime_factor"] for r in rr])
        ax.loglog(n, y, "o-", label=fdm)
        for slope, ls in ((1, ":"), (2, "--")):
            ax.loglog(n, y[0] * (n / n[0]) ** slope, ls, color="grey", lw=0.8)
    ax.set_xlabel("aircraft N")
    ax.set_ylabel("wall time per simulated second, flying (s)")
    ax.set_title("mission cost against fleet size (grey: slopes 1 and 2)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, nargs="+", default=[5, 10, 20, 50, 100])
    p.add_argument("--fdm", nargs="+", default=["analytic", "jsbsim"], choices=["analytic", "jsbsim"])
    p.add_argument("--duration", type=float, default=120.0, help="simulated seconds per measured run")
    p.add_argument("--warmup", type=float, default=5.0, help="simulated seconds of the warm-up run")
    p.add_argument("--memory-n", type=int, default=None)
    p.add_argument("--memory-duration", type=float, default=600.0)
    p.add_argument("--plot", type=Path, default=None)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f}", file=sys.stderr)
    rows = []
    for fdm in args.fdm:
        for n in args.n:
            rows.append(_child(n, fdm, args.duration, args.warmup))
            print(f"{fdm} N = {n}: {rows[-1]['wall_s']:.1f} s", file=sys.stderr)
    if args.memory_n:
        r = _child(args.memory_n, "analytic", args.memory_duration, args.warmup)
        r["memory_run"] = True
        rows.append(r)
    print(table(rows))
    print(f"load average after: {os.getloadavg()[0]:.2f}", file=sys.stderr)
    if args.plot:
        plot([r for r in rows if not r.get("memory_run")], args.plot)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        n_, fdm_, d_, w_ = sys.argv[2:6]
        print(json.dumps(measure(int(n_), fdm_, float(d_), float(w_))))
        sys.exit(0)
    sys.exit(main())
