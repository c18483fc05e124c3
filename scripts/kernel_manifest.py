"""Write ``data/kernels.json``: the top-level numba kernels a run compiles, in order, per run.

    python scripts/kernel_manifest.py [--out data/kernels.json] [--check]

Each run is ``python -m assembly.run ... --quiet --no-plots`` in a new process (the helper of
``simbase/kernel_warmup.py`` switched off), with numba's ``"numba:compile"`` events recorded:
each top-level compilation (not the kernels it calls, which it compiles inside) with its type
signature and its time. ``jsbsim`` and ``analytic`` are the paper scenario on an empty cache
each; ``wind`` (``paper_turbulence``) and ``faults`` (U4 lost at 150 s) run on both backends'
caches after them and record only what they add. The helper process of a first run compiles,
from this file, the kernels the run reaches last while the run compiles the first ones, then
the other backend's and the features' (docs/speed.md). ``--check`` compares instead of writing
(exit status 1 if the file is out of date).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from simbase.kernel_warmup import ENV_SWITCH, MANIFEST

REPO = Path(__file__).resolve().parents[1]

# Inside the child: the CLI's main with the top-level compilations recorded.
_CHILD = r"""
import json, sys, time
from numba.core import event
from simbase.kernel_warmup import type_spec
rows, stack = [], []
class Rec(event.Listener):
    def on_start(self, ev):
        stack.append(time.perf_counter())
    def on_end(self, ev):
        t0 = stack.pop()
        if stack:
            return
        f = ev.data["dispatcher"].py_func
        try:
            sig = [type_spec(t) for t in ev.data["args"]]
        except TypeError as exc:
            sys.stderr.write(f"skipped {f.__module__}.{f.__name__}: {exc}\n")
            return
        rows.append(dict(module=f.__module__, name=f.__name__, signature=sig,
                         seconds=round(time.perf_counter() - t0, 2)))
event.register("numba:compile", Rec())
from assembly.run import main
code = main(sys.argv[1:])
print("KERNELS " + json.dumps(rows))
sys.exit(0 if code in (0, 1) else code)
"""

# (run name, scenario arguments); the backends' runs first, each on its own empty cache.
RUNS = [
    ("jsbsim", []),
    ("analytic", []),
    ("wind", ["--scenario", "paper_turbulence"]),
    ("faults", ["--set", "faults[0].aircraft=4", "--set", "faults[0].t_s=150.0"]),
]


def record(args: list[str], cache_dir: Path, out_dir: Path) -> list[dict]:
    """The top-level compilations of one ``assembly.run`` in a new process."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), ENV_SWITCH: "0",
           "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", _CHILD, *args, "--quiet", "--no-plots", "--out", str(out_dir)],
                       cwd=REPO, env=env, capture_output=True, text=True)
    lines = [x for x in r.stdout.splitlines() if x.startswith("KERNELS ")]
    if r.returncode != 0 or not lines:
        raise RuntimeError(f"{args}: exit status {r.returncode}\n{r.stderr[-3000:]}")
    return json.loads(lines[-1][len("KERNELS "):])


def build() -> dict:
    """The manifest: every run's top-level compilations, in order, as indices into ``kernels``."""
    kernels: list[dict] = []
    runs: dict[str, list[int]] = {}

    def index(row: dict) -> int:
        for i, k in enumerate(kernels):
            if (k["module"], k["name"], k["signature"]) == (row["module"], row["name"], row["signature"]):
                k["seconds"] = max(k["seconds"], row["seconds"])
                return i
        kernels.append(row)
        return len(kernels) - 1

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, extra in RUNS:
            fdms = [name] if name in ("jsbsim", "analytic") else ["jsbsim", "analytic"]
            order = runs.setdefault(name, [])
            for fdm in fdms:
                rows = record(["--fdm", fdm, *extra], tmp / f"cache_{fdm}", tmp / f"out_{name}_{fdm}")
                print(f"{name} ({fdm}): {len(rows)} kernels, {sum(r['seconds'] for r in rows):.1f} s",
                      file=sys.stderr)
                order += [i for i in map(index, rows) if i not in order]
    return {"about": "written by scripts/kernel_manifest.py; read by simbase/kernel_warmup.py",
            "kernels": kernels, "runs": runs}


def _shape(manifest: dict) -> dict:
    """What --check compares: the kernels and signatures of each run (not their times)."""
    ks = manifest["kernels"]
    return {name: sorted((ks[i]["module"], ks[i]["name"], tuple(ks[i]["signature"])) for i in order)
            for name, order in manifest["runs"].items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=MANIFEST)
    p.add_argument("--check", action="store_true", help="compare with --out instead of writing it")
    args = p.parse_args(argv)
    manifest = build()
    if args.check:
        old = json.loads(args.out.read_text()) if args.out.exists() else {"kernels": [], "runs": {}}
        same = _shape(old) == _shape(manifest)
        print(f"{args.out}: {'up to date' if same else 'OUT OF DATE'}")
        return 0 if same else 1
    args.out.write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"wrote {args.out}: {len(manifest['kernels'])} kernels")
    return 0


if __name__ == "__main__":
    sys.exit(main())
