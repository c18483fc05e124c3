"""``python -m assembly.campaign``: a Monte Carlo campaign of assembly missions on Dask.

Examples
--------
    python -m assembly.campaign dispersed --out runs/dispersed        # 200 dispersed runs
    python -m assembly.campaign ablation --out runs/ablation --workers 2
    python -m assembly.campaign my_spec.toml --out runs/x --scheduler tcp://10.0.0.5:8786
    python -m assembly.campaign dispersed --out runs/dispersed --resume   # after Ctrl-C

Exit status: 0 when every run has a row and none raised; 1 when the campaign was
interrupted (Ctrl-C: every finished row is kept, ``--resume`` finishes it) or a run raised
(status "error" in runs.csv); 2 for a user's mistake found before anything runs (a bad
spec, an unknown dotted key, bad distribution parameters, a bad argument or output folder,
an unreachable scheduler), with one line on stderr and no traceback.
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime, timezone
from pathlib import Path

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m assembly.campaign",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", help="campaign spec: a name in data/campaigns or a TOML path")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: a new folder under runs/)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="workers of the local Dask cluster, one thread each (default: one per core)",
    )
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler to submit to")
    p.add_argument(
        "--connect-timeout", type=float, default=5.0, help="seconds to wait for --scheduler (default 5)"
    )
    p.add_argument(
        "--keep",
        choices=("failed", "all", "none"),
        default="failed",
        help="which runs keep their full outputs (default: failed, i.e. not completed or collided)",
    )
    p.add_argument(
        "--runs", type=int, default=None, help="draws per cell (default: the spec's [campaign] runs)"
    )
    p.add_argument(
        "--resume", action="store_true", help="finish the campaign in --out: run only what is missing"
    )
    p.add_argument("--no-report", action="store_true", help="no figures, no report.md")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary screen")
    return p


def default_out_dir(name: str) -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-campaign-{Path(name).stem}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def summary_screen(outcome) -> str:
    """A few lines for the terminal at the end of a campaign."""
    s = outcome.statistics
    if not s:
        return "nothing finished"
    a = s["all"]
    col, comp = a["collision"], a["completion"]

    def rate(r):
        return (
            "-"
            if r["rate"] is None
            else f"{r['rate']:.3f} [{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}] ({r['runs']}/{r['of']})"
        )

    lines = [
        f"campaign          {s['campaign']}: {s['finished_runs']}/{s['total_runs']} runs"
        + ("  (interrupted)" if s["interrupted"] else ""),
        "status            " + ", ".join(f"{k} {v}" for k, v in a["status"].items()),
        f"collision rate    {rate(col)}",
        f"NMAC rate         {rate(a['nmac'])}",
        f"loss of sep. rate {rate(a['loss_of_separation'])}",
        f"completion rate   {rate(comp)}",
    ]
    if len(s["variants"]) > 1:
        for v, g in s["variants"].items():
            lines.append(f"  {v:<16}collisions {rate(g['collision'])}, completion {rate(g['completion'])}")
    ms = a["min_separation_m"]
    if ms:
        lines.append(
            f"min separation    min {ms['min']:.1f} m, p05 {ms['p05']:.1f} m, median {ms['median']:.1f} m"
        )
    th = s["throughput"]
    if th["runs_per_minute"]:
        lines.append(f"throughput        {th['runs_per_minute']:.1f} runs/min on {th['workers']} workers")
    lines.append(f"outputs           {outcome.out_dir}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _main(args)
    except KeyboardInterrupt:
        print("interrupted before the campaign started; nothing was run", file=sys.stderr)
        return 1


def _main(args) -> int:
    from assembly.campaign.spec import MAX_RUNS, CampaignError, load_campaign

    try:
        if args.runs is not None and not 1 <= args.runs <= MAX_RUNS:
            raise CampaignError(f"--runs {args.runs}: expected an integer in [1, {MAX_RUNS}]")
        spec = load_campaign(args.spec)
        if args.runs is not None:
            spec = spec.with_runs(args.runs)
    except CampaignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from assembly.campaign.runner import CampaignOptions, UsageError, run_campaign

    try:
        options = CampaignOptions(
            workers=args.workers,
            scheduler=args.scheduler,
            connect_timeout_s=args.connect_timeout,
            keep=args.keep,
            resume=args.resume,
            progress=not args.quiet,
            report=not args.no_report,
        )
        out = args.out if args.out is not None else default_out_dir(spec.name)
        outcome = run_campaign(spec, out, options)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(summary_screen(outcome))
    return 1 if (outcome.interrupted or outcome.errors) else 0
