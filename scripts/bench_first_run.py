"""The first run in a fresh checkout: its wall time, and which numba kernels it compiles.

    python scripts/bench_first_run.py [--fdm jsbsim analytic] [--duration 450] [--top 15]
                                      [--repeat 2] [--warmup on off] [--source worktree|head]
    python scripts/bench_first_run.py --fresh-vs-warm [--repeat 3]

For each backend: a copy of this checkout in a temporary folder (``--source worktree``, the
default: the tracked and untracked files of the working tree, what a commit of it would hold;
``head``: ``git clone`` of HEAD), without ``__pycache__``, so numba compiles every kernel the
run calls; then the README's command ``python -m assembly.run --fdm FDM`` in a new process from
that copy (figures included), timed from the process's start to its exit. In the same process
numba's ``"numba:compile"`` events are recorded: each compilation's own time (its nested
compilations of the functions it calls subtracted), summed per kernel, and the breakdown of
the wall time: start-up until the first compilation, the compilations of the run's own process
(top-level, so nested ones counted once), the rest of the run (the mission, its files and
figures). With ``--warmup on`` (the default) the run's helper process (simbase/kernel_warmup.py)
compiles beside it; its log says how many kernels it compiled before the run reached them.
``--warmup off`` measures the run alone (``ASSEMBLY_KERNEL_WARMUP=0``). A second run in the same
copy (the kernels now cached) gives the warm wall time. ``--repeat`` copies afresh each time and
keeps every figure (report the best: the machine is shared).

``--fresh-vs-warm``: in this checkout (its cache warm), ``python -m assembly.run --fdm FDM
--no-plots --quiet`` in a new process against ``run_mission("paper", fdm=FDM)`` in one process
after a first call, best of ``--repeat`` each, and their ratio.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Run inside the clone: the mission's main, with numba's compile events timed (self time).
_CHILD = r"""
import collections, json, sys, time
T0 = time.perf_counter()
from numba.core import event
own = collections.defaultdict(float)
stack = []
span = dict(first=None, top=0.0, n_top=0)
class Timer(event.Listener):
    def on_start(self, ev):
        now = time.perf_counter()
        if span["first"] is None:
            span["first"] = now - T0
        stack.append([now, 0.0])
    def on_end(self, ev):
        t0, child = stack.pop()
        dt = time.perf_counter() - t0
        f = ev.data["dispatcher"].py_func
        own[f"{f.__module__}.{f.__name__}"] += dt - child
        if stack:
            stack[-1][1] += dt
        else:
            span["top"] += dt
            span["n_top"] += 1
event.register("numba:compile", Timer())
from assembly.run import main
code = main(sys.argv[1:])
span["total"] = time.perf_counter() - T0
sys.stderr.write("\nCOMPILE " + json.dumps(dict(own=own, span=span)) + "\n")
sys.exit(code)
"""


def _copy_checkout(dest: Path, source: str) -> None:
    """This checkout into ``dest`` without any ``__pycache__``: HEAD, or the working tree."""
    if source == "head":
        subprocess.run(["git", "clone", "-q", str(REPO), str(dest)], check=True)
        return
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = REPO / rel
        if src.is_file() and "__pycache__" not in Path(rel).parts:
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def _helper_log(path: Path) -> dict:
    """The helper's log: kernels compiled (and their seconds), loaded, failed."""
    out = {"compiled": 0, "compiled_s": 0.0, "loaded": 0, "other": 0}
    if path.exists():
        for line in path.read_text().splitlines():
            _, dt, what, *_ = line.split()
            if what == "compiled":
                out["compiled"] += 1
                out["compiled_s"] += float(dt)
            elif what == "loaded":
                out["loaded"] += 1
            else:
                out["other"] += 1
    return out


def first_run(fdm: str, duration_s: float | None, workdir: Path, source: str = "worktree",
              warmup: bool = True) -> dict:
    clone = workdir / f"clone_{fdm}"
    if clone.exists():
        shutil.rmtree(clone)
    _copy_checkout(clone, source)
    log = workdir / f"helper_{fdm}.log"
    log.unlink(missing_ok=True)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update({"PYTHONPATH": str(clone), "ASSEMBLY_KERNEL_WARMUP": "1" if warmup else "0",
                "ASSEMBLY_KERNEL_WARMUP_LOG": str(log)})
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
        data = json.loads(line[len("COMPILE "):])
        out[f"{label}_compile"], out[f"{label}_span"] = data["own"], data["span"]
        out[f"{label}_notice"] = [x for x in r.stderr.splitlines() if x.startswith("compiling kernels")]
        if label == "first":
            out["helper"] = _helper_log(log)
    return out


def fresh_vs_warm(fdm: str, repeat: int, workdir: Path) -> dict:
    """Best wall time of the command line in new processes, and of ``run_mission`` in one."""
    cli = []
    for k in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "assembly.run", "--fdm", fdm, "--no-plots", "--quiet",
                        "--out", str(workdir / f"cli_{fdm}_{k}")], cwd=REPO, check=False,
                       capture_output=True)
        cli.append(time.perf_counter() - t0)
    code = ("import sys, time\nfrom assembly import run_mission\nrun_mission('paper', fdm=sys.argv[1])\n"
            "for _ in range(int(sys.argv[2])):\n    t0 = time.perf_counter()\n"
            "    run_mission('paper', fdm=sys.argv[1])\n    print(time.perf_counter() - t0)\n")
    r = subprocess.run([sys.executable, "-c", code, fdm, str(repeat)], cwd=REPO, capture_output=True,
                       text=True, check=True)
    warm = [float(x) for x in r.stdout.split()]
    return {"cli": cli, "warm": warm, "ratio": min(cli) / min(warm)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fdm", nargs="+", default=["jsbsim", "analytic"], choices=["jsbsim", "analytic"])
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--top", type=int, default=15)
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--warmup", nargs="+", default=["on"], choices=["on", "off"])
    p.add_argument("--source", choices=["worktree", "head"], default="worktree")
    p.add_argument("--fresh-vs-warm", action="store_true")
    args = p.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f}", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        if args.fresh_vs_warm:
            for fdm in args.fdm:
                r = fresh_vs_warm(fdm, args.repeat, Path(tmp))
                runs = ", ".join(f"{x:.2f}" for x in r["cli"])
                print(f"## {fdm}: command line {min(r['cli']):.2f} s best ({runs}); "
                      f"run_mission in a warm process {min(r['warm']):.2f} s best "
                      f"({', '.join(f'{x:.2f}' for x in r['warm'])}): **{r['ratio']:.2f}x**")
            print(f"load average after: {os.getloadavg()[0]:.2f}", file=sys.stderr)
            return 0
        for fdm in args.fdm:
            for mode in args.warmup:
                for k in range(args.repeat):
                    r = first_run(fdm, args.duration, Path(tmp), args.source, warmup=mode == "on")
                    _report(fdm, mode, r, args.top if k == 0 else 0)
    print(f"load average after: {os.getloadavg()[0]:.2f}", file=sys.stderr)
    return 0


def _report(fdm: str, mode: str, r: dict, top: int) -> None:
    comp, span = r["first_compile"], r["first_span"]
    total = sum(comp.values())
    first = span["first"] or 0.0
    h = r["helper"]
    print(f"## {fdm}, helper {mode}: first run {r['first_wall_s']:.1f} s (numba compiling {total:.1f} s, "
          f"{len(comp)} functions), warm run {r['warm_wall_s']:.1f} s "
          f"(compiling {sum(r['warm_compile'].values()):.1f} s); load average {os.getloadavg()[0]:.2f}")
    print(f"   breakdown: start-up to the first compilation {first:.1f} s; compiling in the run's process "
          f"{span['top']:.1f} s ({span['n_top']} top-level kernels); "
          f"the rest {span['total'] - first - span['top']:.1f} s; "
          f"helper: {h['compiled']} kernels compiled ({h['compiled_s']:.1f} s), {h['loaded']} loaded, "
          f"{h['other']} other; notice {r['first_notice']} / warm {r['warm_notice']}")
    if top:
        print("| kernel | own compile time (s) |\n|---|---|")
        for name, s in sorted(comp.items(), key=lambda kv: -kv[1])[:top]:
            print(f"| `{name}` | {s:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
