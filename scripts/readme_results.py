"""Regenerate the results shown in docs/results.md (figures and summary tables).

    python scripts/readme_results.py [--out docs/results]

Runs the paper scenario on JSBSim and on the analytic model, and the static-topology
ablation on both, each into a temporary folder; copies the JSBSim run's figures and every
run's summary.json into ``--out``, and prints the Markdown table of docs/results.md's "The paper
scenario". Also flies the inner-loop check on JSBSim and keeps its Figures 1 and 2.
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario

RUNS = (  # (name, fdm, topology)
    ("jsbsim", "jsbsim", "variable"),
    ("analytic", "analytic", "variable"),
    ("jsbsim_static", "jsbsim", "static"),
    ("analytic_static", "analytic", "static"),
)
ROWS = (  # (label, key or callable, format)
    ("status", lambda s: s["status"], "{}"),
    ("sim time / wall time (s)", lambda s: f"{s['sim_time_s']:.0f} / {s['wall_time_s']:.1f}", "{}"),
    ("real-time factor", lambda s: s["realtime_factor"], "{:.0f}x"),
    ("assignment", lambda s: " ".join(f"U{a}→M{p}" for a, p in s["assignment"].items()), "{}"),
    ("arrivals (s)", lambda s: " ".join(f"{v:.1f}" for v in s["arrival_times_s"].values()), "{}"),
    ("accompanying / tight / complete (s)",
     lambda s: " / ".join("–" if s["phase_start_s"][k] is None else f"{s['phase_start_s'][k]:.1f}"
                          for k in ("accompanying", "tight", "complete")), "{}"),
    ("min separation (m), pair, t (s)",
     lambda s: f"{s['min_separation_m']:.0f}, {s['min_separation_pair']}, {s['min_separation_t']:.1f}", "{}"),
    ("collisions (< z_min)", lambda s: len(s["collisions"]), "{}"),
    ("U2–U3 closest (m)", lambda s: s["pair_2_3"]["min_distance_m"], "{:.0f}"),
    ("U2–U3 max G2 weight", lambda s: s["pair_2_3"]["max_weight"], "{:.3f}"),
    ("final formation RMS error (m)", lambda s: s["final_formation_rms_error_m"], "{:.3f}"),
    ("final speed spread (m/s)", lambda s: s["final_speed_spread_mps"], "{:.4f}"),
    ("final attitude spread (rad)", lambda s: s["final_attitude_spread_rad"], "{:.5f}"),
    ("ESO RMS error on w1 (rad/s)", lambda s: (s["eso_rms_error"] or {}).get("w1_rps"), "{:.4f}"),
)


def table(summaries: dict) -> str:
    names = list(summaries)
    lines = ["| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for label, get, fmt in ROWS:
        cells = []
        for n in names:
            try:
                v = get(summaries[n])
                cells.append("–" if v is None else fmt.format(v))
            except (KeyError, TypeError):
                cells.append("–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("docs/results"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    sc = load_scenario("paper")
    summaries = {}
    for name, fdm, topo in RUNS:
        with tempfile.TemporaryDirectory() as tmp:
            opts = MissionOptions(fdm=fdm, duration_s=sc.duration_s, seed=sc.seed, topology=topo,
                                  plots=(name == "jsbsim"))
            s = Mission(sc, opts).run(tmp)
            summaries[name] = s
            if name == "jsbsim":
                for png in sorted(Path(tmp).glob("*.png")):
                    shutil.copy(png, args.out / png.name)
            keep = {k: v for k, v in s.items() if k != "out_dir"}
            (args.out / f"summary_{name}.json").write_text(json.dumps(keep, indent=1, sort_keys=True) + "\n")
        print(f"{name}: {s['status']} in {s['wall_time_s']:.1f} s", flush=True)
    # the inner loop alone on JSBSim: the paper's Figures 1 and 2
    from aircraft.inner_loop_check import run_inner_loop, write_outputs

    with tempfile.TemporaryDirectory() as tmp:
        rec = run_inner_loop("jsbsim")
        write_outputs(rec, tmp)
        for png in sorted(Path(tmp).glob("fig*.png")):
            shutil.copy(png, args.out / f"inner_loop_{png.name}")
        shutil.copy(Path(tmp) / "summary.json", args.out / "summary_inner_loop_jsbsim.json")
    print()
    print(table(summaries))


if __name__ == "__main__":
    main()
