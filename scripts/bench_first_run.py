"""The first run in a fresh checkout: its wall time, and which numba kernels it compiles.

    python scripts/bench_first_run.py [--fdm jsbsim analytic] [--duration 450] [--top 15]

For each backend: ``git clone`` of this checkout's HEAD into a temporary folder (no
``__pycache__``, so numba compiles every kernel the run calls), then the README's command
``python -m assembly.run --fdm FDM`` in a new process from that clone (figures included),
timed from the process's start to its exit. In the same process numba's ``"numba:compile"``
events are recorded: each compilation's own time (its nested compilations of the functions it
calls subtracted), summed per kernel. A second run in the same clone (the kernels now cached)
gives the warm wall time.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Run inside the clone: the mission's main, with numba's compile events timed (self time).
_CHILD = r"""
import collections, json, sys, time
from numba.core import event
own = collections.defaultdict(float)
stack = []
class Timer(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), 0.0])
    def on_end(self, ev):
        t0, child = stack.pop()
        dt = time.perf_counter() - t0
        f = ev.data["dispatcher"].py_func
        own[f"{f.__module__}.{f.__name__}"] += dt - child
        if stack:
            stack[-1][1] += dt
event.register("numba:compile", Timer())
from assembly.run import main
code = main(sys.argv[1:])
sys.stderr.write("\nCOMPILE " + json.dumps(own) + "\n")
sys.exit(code)
"""


def first_run(fdm: str, duration_s: float | None, workdir: Path) -> dict:
    clone = workdir / f"clone_{fdm}"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    env = {**os.environ, "PYTHONPATH": str(clone)}
    args = ["--fdm", fdm, "--quiet", "--out", str(workdir / f"out_{fdm}")]
    if duration_s is not None:
        args += ["--duration", str(duration_s)]
    out = {}
    for label in ("first", "warm"):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", _CHILD, *args], cwd=clone, env=env, capture_output=True,
                           text=True)
        out[f"{label}_wall_s"] = time.perf_counter() - t0
        if r.returncode not in (0, 1):
            raise RuntimeError(f"{fdm}: exit status {r.returncode}: {r.stderr[-2000:]}")
        line = [x for x in r.stderr.splitlines() if x.startswith("COMPILE ")][-1]
        out[f"{label}_compile"] = json.loads(line[len("COMPILE "):])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fdm", nargs="+", default=["jsbsim", "analytic"], choices=["jsbsim", "analytic"])
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--top", type=int, default=15)
    args = p.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f}", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        for fdm in args.fdm:
            r = first_run(fdm, args.duration, Path(tmp))
            comp = r["first_compile"]
            total = sum(comp.values())
            print(f"## {fdm}: first run {r['first_wall_s']:.1f} s (numba compiling {total:.1f} s, "
                  f"{len(comp)} functions), warm run {r['warm_wall_s']:.1f} s "
                  f"(compiling {sum(r['warm_compile'].values()):.1f} s)")
            print("| kernel | own compile time (s) |\n|---|---|")
            for name, s in sorted(comp.items(), key=lambda kv: -kv[1])[: args.top]:
                print(f"| `{name}` | {s:.2f} |")
    print(f"load average after: {os.getloadavg()[0]:.2f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
