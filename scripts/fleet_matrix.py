"""Generated fleets of any size: run N x layout x seed and tabulate how each assembly ended.

Each case is the scenario ``python -m assembly.scenario generate --n N --layout L --formation v
--seed S`` writes, flown on the chosen backend for its generated duration (with its own seed
and every default, e.g. ``[avoidance] method = "layered"``, ``[dubins] stretch = "detour"``).
The table gives the status, the time the formation completed, the smallest distance between
any two aircraft, the pairs closer than z_min and the real-time factor.

    python scripts/fleet_matrix.py [--n 10 20 50] [--layouts paper_like ring] [--seeds 0 1 2]
                                   [--fdm analytic] [--workers 1] [--csv FILE]
"""
from __future__ import annotations

import argparse
import csv
import sys
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

COLUMNS = ("n", "layout", "seed", "status", "complete_s", "duration_s", "min_separation_m", "z_min_m",
           "collisions", "realtime_factor", "reason")


def run_case(n: int, layout: str, seed: int, fdm: str = "analytic", formation: str = "v") -> dict:
    """Fly one generated scenario for its duration; one row of the table (times s, distances m)."""
    from assembly.mission import Mission, MissionOptions
    from assembly.scenario import scenario_from_document
    from assembly.scenario.generate import generate

    name = f"generated_{layout}_{formation}_n{n}_s{seed}"
    sc = scenario_from_document(tomllib.loads(generate(n, layout, formation, seed)), Path(f"{name}.toml"))
    opt = MissionOptions(fdm=fdm, duration_s=sc.duration_s, seed=sc.seed, topology=sc.topology_mode,
                         plots=False)
    s = Mission(sc, opt).run(None)
    return {"n": n, "layout": layout, "seed": seed, "status": s["status"],
            "complete_s": (s.get("phase_start_s") or {}).get("complete"), "duration_s": sc.duration_s,
            "min_separation_m": s.get("min_separation_m"), "z_min_m": sc.apf.z_min_m,
            "collisions": len(s.get("collisions") or []), "realtime_factor": s.get("realtime_factor"),
            "reason": s.get("reason", "")}


def _fmt(v, digits=1):
    return "-" if v is None else (f"{v:.{digits}f}" if isinstance(v, float) else str(v))


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    out = ["| N | layout | seed | status | complete (s) | duration (s) | min separation (m) | collisions "
           "| real-time factor |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['n']} | {r['layout']} | {r['seed']} | {r['status']} | {_fmt(r['complete_s'])} | "
                   f"{_fmt(r['duration_s'], 0)} | {_fmt(r['min_separation_m'])} | {r['collisions']} | "
                   f"{_fmt(r['realtime_factor'], 0)} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 20, 50])
    ap.add_argument("--layouts", nargs="+", default=["paper_like", "ring"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--fdm", choices=("analytic", "jsbsim"), default="analytic")
    ap.add_argument("--workers", type=int, default=1, help="processes (each case is one process)")
    ap.add_argument("--csv", type=Path, help="also write the rows here")
    args = ap.parse_args(argv)
    cases = [(n, lay, s) for n in args.n for lay in args.layouts for s in args.seeds]
    rows = []
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            futures = [pool.submit(run_case, n, lay, s, args.fdm) for n, lay, s in cases]
            for f in futures:
                rows.append(f.result())
                print(table(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    else:
        for n, lay, s in cases:
            rows.append(run_case(n, lay, s, args.fdm))
            print(table(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    print(table(rows))
    for r in rows:
        if r["status"] != "completed":
            print(f"N = {r['n']} {r['layout']} seed {r['seed']}: {r['reason']}")
    if args.csv:
        with args.csv.open("w", newline="") as fh:
            w = csv.DictWriter(fh, COLUMNS)
            w.writeheader()
            w.writerows(rows)
    return 0 if all(r["status"] == "completed" and r["collisions"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
