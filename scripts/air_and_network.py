"""The paper scenario in still air and a perfect network, against moderate turbulence with a
10 m/s crosswind (``data/scenarios/paper_turbulence.toml``) and against a lossy, delayed
network (``[comms] loss_probability = 0.2, latency_s = 0.3``), on both backends
(docs/results.md "Wind, turbulence and an imperfect network").

    python scripts/air_and_network.py [--fdm analytic jsbsim] [--out docs/results/air_and_network.json]

Prints a Markdown table: status and completion time, minimum separation (every pair, every
recorded step) and collisions (pairs closer than z_min), final formation RMS error and speed
spread.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from assembly.results import run_mission
from simbase.files import atomic_write_text

CASES = {
    "still air, perfect network (paper.toml)": ("paper", {}),
    "moderate turbulence + 10 m/s crosswind (paper_turbulence.toml)": ("paper_turbulence", {}),
    "loss 0.2, latency 0.3 s (paper.toml + [comms])": ("paper", {"comms.loss_probability": 0.2,
                                                                 "comms.latency_s": 0.3}),
}


def measure(fdm: str) -> list[dict]:
    rows = []
    for name, (scenario, ov) in CASES.items():
        s = run_mission(scenario, fdm, overrides=ov or None).summary
        rows.append({
            "fdm": fdm, "case": name, "status": s["status"], "reason": s.get("reason"),
            "complete_s": s["phase_start_s"].get("complete"), "min_separation_m": s["min_separation_m"],
            "min_separation_pair": s["min_separation_pair"], "collisions": len(s["collisions"]),
            "final_formation_rms_error_m": s["final_formation_rms_error_m"],
            "final_speed_spread_mps": s["final_speed_spread_mps"], "network": s.get("network")})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fdm", nargs="+", default=["analytic", "jsbsim"], choices=["analytic", "jsbsim"])
    ap.add_argument("--out", type=Path, default=Path("docs/results/air_and_network.json"))
    args = ap.parse_args(argv)
    rows = [r for fdm in args.fdm for r in measure(fdm)]
    atomic_write_text(args.out, json.dumps(rows, indent=1) + "\n")
    print("| backend | case | status (complete at) | min separation (pair) | collisions | final RMS error | "
          "final speed spread |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        done = f"completed ({r['complete_s']:.0f} s)" if r["complete_s"] is not None else r["status"]
        print(f"| {r['fdm']} | {r['case']} | {done} | "
              f"{r['min_separation_m']:.0f} m ({r['min_separation_pair']}) | {r['collisions']} | "
              f"{r['final_formation_rms_error_m']:.2f} m | {r['final_speed_spread_mps']:.2f} m/s |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
