"""The paper scenario under ``[avoidance] method = "paper"`` with and without each of the project's
additions to the potential field (docs/results.md "Safe assembly"), on both backends.

    python scripts/paper_additions.py [--fdm analytic jsbsim] [--out docs/results/paper_additions.json]

Prints a Markdown table: the minimum separation (every pair, every recorded step), the 2-3
encounter's closest approach, collisions (pairs closer than z_min) and whether the formation
completes, for the paper scenario as shipped and with each addition switched off alone.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from assembly.results import run_mission
from simbase.files import atomic_write_text

VARIANTS = {
    "as shipped (all three additions)": {},
    "no starboard turn": {"avoidance.starboard_turn": False},
    "no 0.9 V cap": {"avoidance.cap_avoidance": False},
    "no ±10° flight-path bound": {"avoidance.bound_flight_path": False},
    "none of the three": {"avoidance.starboard_turn": False, "avoidance.cap_avoidance": False,
                          "avoidance.bound_flight_path": False},
}


def measure(fdm: str) -> list[dict]:
    rows = []
    for name, ov in VARIANTS.items():
        s = run_mission("paper", fdm, overrides=ov or None).summary
        rows.append({
            "fdm": fdm, "variant": name, "overrides": ov, "status": s["status"],
            "min_separation_m": s["min_separation_m"], "min_separation_pair": s["min_separation_pair"],
            "pair_2_3_m": s["pair_min_separation_m"].get("2-3"), "collisions": len(s["collisions"]),
            "complete_s": s["phase_start_s"].get("complete")})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fdm", nargs="+", default=["analytic", "jsbsim"], choices=["analytic", "jsbsim"])
    ap.add_argument("--out", type=Path, default=Path("docs/results/paper_additions.json"))
    args = ap.parse_args(argv)
    rows = [r for fdm in args.fdm for r in measure(fdm)]
    atomic_write_text(args.out, json.dumps(rows, indent=1) + "\n")
    print("| backend | variant | min separation (pair) | 2-3 closest | collisions | complete at |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        done = f"{r['complete_s']:.0f} s" if r["complete_s"] is not None else f"not ({r['status']})"
        print(f"| {r['fdm']} | {r['variant']} | {r['min_separation_m']:.0f} m ({r['min_separation_pair']}) | "
              f"{r['pair_2_3_m']:.0f} m | {r['collisions']} | {done} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
