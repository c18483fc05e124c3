"""The "Losing an aircraft" table of docs/results.md from a loss campaign's runs.csv.

    python -m assembly.campaign data/campaigns/loss.toml --out runs/loss --workers 2
    python scripts/loss_results.py runs/loss/runs.csv

Rows group the runs by the fleet phase the paper run is in at the time of the loss (its phase
starts, docs/results.md "The paper scenario": accompanying 136 s, tight 164 s, complete ~325 s;
before 136 s the fleet is in point assembly, some aircraft holding from ~120 s). Columns: runs,
completed (with the exact 95 % Clopper-Pearson interval over all runs), the time to re-form
(from the loss to the survivors' completion), the detection latency and the minimum separation
between aircraft still in the simulation, over the whole run and after the loss.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd
from scipy.stats import binomtest

PHASES = ((0.0, 136.0, "point assembly / holding"), (136.0, 164.0, "accompanying"),
          (164.0, 325.0, "tight"), (325.0, np.inf, "complete"))


def _q(s: pd.Series, fmt: str = "{:.0f}") -> str:
    v = s.dropna().to_numpy(dtype=float)
    if v.size == 0:
        return "-"
    return " / ".join(fmt.format(x) for x in (v.min(), np.median(v), v.max()))


def table(runs: pd.DataFrame) -> str:
    t = runs["faults[0].t_s"]
    rows = ["| loss at | runs | completed | time to re-form: min / median / max (s) | detection latency (s) "
            "| min separation, whole run / after the loss: min (m) |", "|---|---|---|---|---|---|"]
    groups = [(f"{lo:.0f}–{hi:.0f} s, {name}" if np.isfinite(hi) else f"after {lo:.0f} s, {name}",
               (t >= lo) & (t < hi)) for lo, hi, name in PHASES]
    groups.append(("all", np.ones(len(runs), dtype=bool)))
    for label, sel in groups:
        r = runs[sel]
        done = int((r["status"] == "completed").sum())
        rows.append(f"| {label} | {len(r)} | {done} | {_q(r['time_to_reform_s'])} | "
                    f"{_q(r['detection_latency_s'], '{:.1f}')} | {r['min_separation_m'].min():.0f} / "
                    f"{r['min_separation_after_loss_m'].min():.0f} |")
    n, k = len(runs), int((runs["status"] == "completed").sum())
    ci = binomtest(k, n).proportion_ci(method="exact")
    rows.append("")
    rows.append(f"completion rate {k / n:.3f} [{ci.low:.3f}, {ci.high:.3f}] ({k}/{n}); collisions "
                f"{int((runs['collisions'] > 0).sum())}; min separation after the loss: p05 "
                f"{runs['min_separation_after_loss_m'].quantile(0.05):.0f} m, median "
                f"{runs['min_separation_after_loss_m'].median():.0f} m")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs_csv", help="runs.csv of a campaign over [[faults]] (data/campaigns/loss.toml)")
    args = p.parse_args(argv)
    sys.stdout.write(table(pd.read_csv(args.runs_csv)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
