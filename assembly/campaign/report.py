"""The campaign report: ``report.md`` and its figures (PNG, matplotlib Agg, no pyplot).

Figures (``OUT/figures/``), each built by a ``figure_*`` function that returns a
:class:`matplotlib.figure.Figure` (no global state, so tests can inspect the data):

* ``min_separation_ecdf.png``: the ECDF of the minimum separation per variant, the collision radius marked;
* ``time_to_complete_hist.png``: the histogram of the time to complete per variant;
* ``min_separation_vs_<dispersion>.png``: the minimum separation against each drawn value
  (one panel per aircraft or axis), the collision radius marked;
* ``variants.png`` (two or more variants): collision and completion rates with their 95 %
  intervals and the minimum separation per variant, side by side;
* ``sweep.png`` (a sweep): over one key, the collision rate per cell (a line with
  intervals); over two, heat maps of the collision and completion rates, the smallest
  separation and the median time to complete, per variant.

The report lists the statistics of ``campaign.json``, the worst runs (smallest minimum
separation) and every run that raised, each with the command that replays it.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from assembly.campaign import adapter
from assembly.campaign.plan import run_folder_name
from assembly.campaign.spec import CampaignSpec
from assembly.campaign.stats import flown, number
from simbase.files import atomic_write_bytes, atomic_write_text

__all__ = [
    "write_report",
    "figure_ecdf",
    "figure_time_hist",
    "figure_scatter",
    "figure_variants",
    "figure_sweep",
    "worst_runs",
    "N_WORST",
    "DPI",
]

DPI = 110
N_WORST = 10  # worst runs listed in the report
_COLORS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
)


def _color(k: int) -> str:
    return _COLORS[k % len(_COLORS)]


def _save(fig: Figure, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None}, bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def _by_variant(rows, variants):
    return {v: [r for r in rows if r["variant"] == v] for v in variants}


def figure_ecdf(rows: Sequence[Mapping], variants: Sequence[str], collision_radius_m: float) -> Figure:
    """ECDF of the minimum separation (flown runs), one step line per variant, the collision radius marked."""
    fig = Figure(figsize=(7, 4.2))
    ax = fig.add_subplot()
    for k, (v, sel) in enumerate(_by_variant(rows, variants).items()):
        d = np.sort([number(r, "min_separation_m") for r in sel if flown(r)])
        if d.size:
            ax.step(
                np.concatenate([[d[0]], d]),
                np.arange(d.size + 1) / d.size,
                where="post",
                color=_color(k),
                label=f"{v} (n = {d.size})",
            )
    ax.axvline(collision_radius_m, color="k", ls="--", lw=1,
               label=f"collision radius {collision_radius_m:g} m")
    ax.set_xlabel("minimum separation over the run (m)")
    ax.set_ylabel("fraction of runs")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("ECDF of the minimum separation")
    return fig


def figure_time_hist(rows: Sequence[Mapping], variants: Sequence[str]) -> Figure:
    """Histogram of the time to complete (completed runs), per variant."""
    fig = Figure(figsize=(7, 4.2))
    ax = fig.add_subplot()
    data = {
        v: [
            number(r, "time_to_complete_s")
            for r in sel
            if r["status"] == "completed" and number(r, "time_to_complete_s") is not None
        ]
        for v, sel in _by_variant(rows, variants).items()
    }
    allv = [x for xs in data.values() for x in xs]
    if allv:
        bins = np.histogram_bin_edges(allv, bins=min(30, max(5, len(allv) // 5)))
        for k, (v, xs) in enumerate(data.items()):
            if xs:
                ax.hist(xs, bins=bins, histtype="step", lw=1.5, color=_color(k), label=f"{v} (n = {len(xs)})")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no run completed", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("time to complete the formation (s)")
    ax.set_ylabel("runs")
    ax.grid(alpha=0.3)
    ax.set_title("Time to complete")
    return fig


def figure_scatter(
    rows: Sequence[Mapping], variants: Sequence[str], columns: Sequence[str], title: str,
    collision_radius_m: float
) -> Figure:
    """Minimum separation against drawn values: one panel per column, colour by variant."""
    n = len(columns)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig = Figure(figsize=(3.6 * ncol, 2.9 * nrow))
    for i, col in enumerate(columns):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        for k, (v, sel) in enumerate(_by_variant(rows, variants).items()):
            pts = [(number(r, col), number(r, "min_separation_m")) for r in sel if flown(r)]
            pts = [(x, y) for x, y in pts if x is not None]
            if pts:
                x, y = np.array(pts).T
                ax.scatter(x, y, s=9, alpha=0.6, color=_color(k), label=v if i == 0 else None)
        ax.axhline(collision_radius_m, color="k", ls="--", lw=1)
        ax.set_xlabel(col, fontsize=8)
        ax.set_ylabel("min separation (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.locator_params(axis="x", nbins=4)
        ax.grid(alpha=0.3)
    if len(variants) > 1:
        fig.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Minimum separation against {title} (dashed: the collision radius)", fontsize=10)
    fig.tight_layout()
    return fig


def figure_variants(
    statistics: Mapping, rows: Sequence[Mapping], variants: Sequence[str], collision_radius_m: float
) -> Figure:
    """Variants side by side: collision rate, completion rate (95 % intervals), minimum separation."""
    fig = Figure(figsize=(12, 4))
    x = np.arange(len(variants))
    for i, (key, label) in enumerate((("collision", "collision rate"), ("completion", "completion rate"))):
        ax = fig.add_subplot(1, 3, i + 1)
        for k, v in enumerate(variants):
            s = statistics["variants"][v][key]
            if s["rate"] is None:
                continue
            lo, hi = s["ci95"]
            ax.bar(k, s["rate"], color=_color(k), alpha=0.75)
            ax.errorbar(k, s["rate"], yerr=[[s["rate"] - lo], [hi - s["rate"]]], color="k", capsize=5)
            ax.text(k, hi + 0.02, f"{s['runs']}/{s['of']}", ha="center", fontsize=8)
        ax.set_xticks(x, variants)
        ax.set_ylim(0, 1.1)
        ax.set_ylabel(label)
        ax.set_title(f"{label} (95 % Clopper-Pearson)", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    ax = fig.add_subplot(1, 3, 3)
    data = [[number(r, "min_separation_m") for r in rows if r["variant"] == v and flown(r)] for v in variants]
    ax.boxplot([d if d else [np.nan] for d in data], positions=x, widths=0.5)
    for k, d in enumerate(data):
        if d:
            jitter = (np.random.default_rng(k).random(len(d)) - 0.5) * 0.3  # presentation only, seeded
            ax.scatter(k + jitter, d, s=6, alpha=0.4, color=_color(k))
    ax.axhline(collision_radius_m, color="k", ls="--", lw=1, label="collision radius")
    ax.set_xticks(x, variants)
    ax.set_ylabel("minimum separation (m)")
    ax.set_title("minimum separation per run", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def figure_sweep(statistics: Mapping, variants: Sequence[str]) -> Figure:
    """The sweep: the collision rate as a line with 95 % intervals (one key), or heat maps (two keys)
    of the collision and completion rates, the smallest separation and the median time to
    complete (:data:`SWEEP_MAPS`, one row each, one column per variant)."""
    sweep = statistics["sweep"]
    keys, cells = sweep["keys"], sweep["cells"]
    if len(keys) == 1:
        fig = Figure(figsize=(7, 4.2))
        ax = fig.add_subplot()
        labels = [str(c["values"][keys[0]]) for c in cells]
        xs = np.arange(len(cells))
        for k, v in enumerate(variants):
            rate = [c["variants"][v]["collision"]["rate"] for c in cells]
            ci = [c["variants"][v]["collision"]["ci95"] for c in cells]
            ok = [i for i, r in enumerate(rate) if r is not None]
            if not ok:
                continue
            r = np.array([rate[i] for i in ok])
            lo = np.array([ci[i][0] for i in ok])
            hi = np.array([ci[i][1] for i in ok])
            ax.errorbar(
                xs[ok] + 0.05 * k, r, yerr=[r - lo, hi - r], marker="o", capsize=4, color=_color(k), label=v
            )
        ax.set_xticks(xs, labels)
        ax.set_xlabel(keys[0])
        ax.set_ylabel("collision rate (95 % interval)")
        ax.set_ylim(-0.02, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        return fig
    v0 = [_hashable(c["values"][keys[0]]) for c in cells]  # a swept value may be a vector
    v1 = [_hashable(c["values"][keys[1]]) for c in cells]
    rows_v = list(dict.fromkeys(v0))
    cols_v = list(dict.fromkeys(v1))
    fig = Figure(figsize=(4.6 * len(variants), 3.6 * len(SWEEP_MAPS)))
    for m, (label, value, fixed_range, fmt) in enumerate(SWEEP_MAPS):
        for k, v in enumerate(variants):
            ax = fig.add_subplot(len(SWEEP_MAPS), len(variants), m * len(variants) + k + 1)
            grid = np.full((len(rows_v), len(cols_v)), np.nan)
            for c in cells:
                x = value(c["variants"][v])
                i = rows_v.index(_hashable(c["values"][keys[0]]))
                j = cols_v.index(_hashable(c["values"][keys[1]]))
                grid[i, j] = np.nan if x is None else x
            finite = grid[np.isfinite(grid)]
            vmin, vmax = fixed_range if fixed_range else (
                (finite.min(), finite.max()) if finite.size else (0.0, 1.0))
            im = ax.imshow(grid, origin="lower", vmin=vmin, vmax=vmax, cmap="viridis", aspect="auto")
            mid = 0.5 * (vmin + vmax)
            for i in range(len(rows_v)):
                for j in range(len(cols_v)):
                    if np.isfinite(grid[i, j]):
                        ax.text(j, i, fmt.format(grid[i, j]), ha="center", va="center", fontsize=8,
                                color="w" if grid[i, j] < mid else "k")
            ax.set_xticks(range(len(cols_v)), [_label(x) for x in cols_v],
                          rotation=20 if max(len(_label(x)) for x in cols_v) > 6 else 0)
            ax.set_yticks(range(len(rows_v)), [_label(x) for x in rows_v])
            ax.set_xlabel(keys[1])
            ax.set_ylabel(keys[0])
            ax.set_title(f"{label}, {v}", fontsize=9)
            fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return fig


def _hashable(value):
    """A swept value as a dictionary key: lists (a vector such as a steady wind) as tuples."""
    return tuple(_hashable(v) for v in value) if isinstance(value, (list, tuple)) else value


def _label(value) -> str:
    """A tick label: vectors compactly (``[0, 10, 0]``), numbers by ``%g``."""
    if isinstance(value, tuple):
        return "[" + ", ".join(_label(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _stat(name: str, q: str):
    return lambda g: (g.get(name) or {}).get(q)


# The heat maps of a two-key sweep, one row each: (title, value of a cell x variant, colour range
# or None for the data's own, label format). The rates on [0, 1]; the others on their range.
SWEEP_MAPS = (
    ("collision rate", lambda g: g["collision"]["rate"], (0.0, 1.0), "{:.2f}"),
    ("completion rate", lambda g: g["completion"]["rate"], (0.0, 1.0), "{:.2f}"),
    ("min separation: min (m)", _stat("min_separation_m", "min"), None, "{:.0f}"),
    ("time to complete: median (s)", _stat("time_to_complete_s", "median"), None, "{:.0f}"),
)


def worst_runs(rows: Sequence[Mapping], n: int = N_WORST) -> list[Mapping]:
    """The ``n`` flown runs with the smallest minimum separation (ties: lower run number)."""
    fl = [r for r in rows if flown(r)]
    return sorted(fl, key=lambda r: (number(r, "min_separation_m"), int(number(r, "run"))))[:n]


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def _rate_text(s: Mapping) -> str:
    if s["rate"] is None:
        return "–"
    lo, hi = s["ci95"]
    return f"{s['rate']:.3f} [{lo:.3f}, {hi:.3f}] ({s['runs']}/{s['of']})"


def _stat_rows(name: str, s: Mapping) -> str:
    ms = s["min_separation_m"] or {}
    tc = s["time_to_complete_s"] or {}
    status = ", ".join(f"{k} {v}" for k, v in s["status"].items())
    return (
        f"| {name} | {s['runs']} | {status} | {_rate_text(s['collision'])} | {_rate_text(s['nmac'])} | "
        f"{_rate_text(s['loss_of_separation'])} | {_rate_text(s['completion'])} | "
        f"{_fmt(ms.get('min'))} / {_fmt(ms.get('p05'))} / {_fmt(ms.get('median'))} | "
        f"{_fmt(tc.get('median'))} / {_fmt(tc.get('p95'))} |"
    )


_TABLE_HEAD = (
    "| group | runs | status | collision rate [95 % CI] | NMAC rate [95 % CI] | loss-of-separation rate "
    "[95 % CI] | completion rate [95 % CI] | min separation min / p05 / median (m) | "
    "time to complete median / p95 (s) |\n"
    "|---|---|---|---|---|---|---|---|---|"
)


def _scenario_file(out_dir: Path, run: int, total: int) -> Path:
    return out_dir / "runs" / run_folder_name(run, total) / "scenario.toml"


def write_report(
    out_dir: Path,
    spec: CampaignSpec,
    rows: Sequence[Mapping],
    statistics: Mapping,
    stop: Callable[[], bool] = lambda: False,
) -> Path:
    """Draw the figures into ``out_dir/figures`` and write ``out_dir/report.md``.

    ``stop()`` true skips the figures not drawn yet (a figure is whole or absent).
    """
    out_dir = Path(out_dir)
    figdir = out_dir / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    variants = [v.name for v in spec.variants]
    total = statistics["total_runs"]
    builders: dict[str, Callable[[], Figure]] = {
        "min_separation_ecdf.png": lambda: figure_ecdf(rows, variants, spec.collision_radius_m),
        "time_to_complete_hist.png": lambda: figure_time_hist(rows, variants),
    }
    for d in spec.dispersions:
        cols = [t.column for t in d.targets]
        builders[f"min_separation_vs_{d.name.replace('.', '_')}.png"] = lambda cols=cols, name=d.name: (
            figure_scatter(rows, variants, cols, name, spec.collision_radius_m)
        )
    if len(variants) > 1:
        builders["variants.png"] = lambda: figure_variants(statistics, rows, variants,
                                                           spec.collision_radius_m)
    if spec.sweep is not None:
        builders["sweep.png"] = lambda: figure_sweep(statistics, variants)
    drawn = []
    for name, build in builders.items():
        if stop():
            break
        if not any(flown(r) for r in rows):
            break
        _save(build(), figdir / name)
        drawn.append(name)

    s = statistics
    lines = [f"# Campaign `{spec.name}`", ""]
    if spec.settings.description:
        lines += [spec.settings.description, ""]
    lines += [
        f"- spec: `{spec.shown_path()}`; base scenario: `{spec.shown_path('base')}`",
        f"- backend: {spec.settings.backend}; duration {spec.duration_s:g} s; "
        f"campaign seed {spec.settings.seed}; "
        f"{spec.runs} draws x {len(spec.cells())} cell(s) x {len(variants)} variant(s) = {total} runs",
        f"- finished: {s['finished_runs']} of {total}" + (" (interrupted)" if s["interrupted"] else ""),
        f"- a run collides if a pair came closer than the collision radius "
        f"{spec.collision_radius_m:g} m ([safety]) at "
        "any time (continuous between the recorded steps); "
        f"rates over flown runs, 95 % Clopper-Pearson intervals",
    ]
    rd = s.get("redraws")
    if rd:
        why = ", ".join(f"{k} {v}" for k, v in rd["by_reason"].items())
        lines.append(f"- redraws: {rd['draws_redrawn']} of {rd['draws']} draws redrawn, "
                     f"{rd['rejected_attempts']} rejected attempts ({why})")
    th = s["throughput"]
    if th["runs_per_minute"]:
        lines.append(
            f"- throughput: {th['runs_per_minute']:.1f} runs/min ({th['runs']} runs in "
            f"{th['elapsed_s']:.0f} s on {th['workers']} workers)"
        )
    lines += ["", "## Statistics", "", _TABLE_HEAD, _stat_rows("all", s["all"])]
    if len(variants) > 1:
        lines += [_stat_rows(f"variant {v}", s["variants"][v]) for v in variants]
    lines.append("")
    for p in s.get("paired", []):
        a, b = p["variants"]
        pv = p["mcnemar_exact_p"]
        diff = p.get(f"min_separation_m_{b}_minus_{a}") or {}
        lines.append(
            f"Paired on the same draws ({p['pairs']} pairs): both collided {p['both_collided']}, only {a} "
            f"{p[f'only_{a}_collided']}, only {b} {p[f'only_{b}_collided']}, neither "
            f"{p['neither_collided']}; exact McNemar p = {_fmt(pv)}; min separation {b} − {a}: median "
            f"{_fmt(diff.get('median'))} m."
        )
        dt = p.get(f"time_to_complete_s_{b}_minus_{a}")
        dd = p.get(f"mean_distance_to_arrival_m_{b}_minus_{a}")
        if dt or dd:
            lines.append(
                f"Where both have the value, time to complete {b} − {a}: "
                f"median {_fmt((dt or {}).get('median'))} s (p95 {_fmt((dt or {}).get('p95'))} s); "
                f"mean distance flown to the assembly points {b} − {a}: "
                f"median {_fmt((dd or {}).get('median'))} m (p95 {_fmt((dd or {}).get('p95'))} m).")
        lines.append("")
    if spec.sweep is not None:
        lines += ["## Sweep", "", _TABLE_HEAD.replace("| group |", "| cell |")]
        for c in s["sweep"]["cells"]:
            label = ", ".join(f"{k} = {v}" for k, v in c["values"].items())
            for v in variants:
                lines.append(
                    _stat_rows(f"{label}" + (f", {v}" if len(variants) > 1 else ""), c["variants"][v])
                )
        lines.append("")
    lines += [
        "## Worst runs (smallest minimum separation)",
        "",
        "| run | variant | min separation (m) | pair | collisions | status | replay |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in worst_runs(rows):
        run = int(number(r, "run"))
        cmd = adapter.replay_command(
            _scenario_file(out_dir, run, total), int(number(r, "seed")), spec.settings.backend
        )
        lines.append(
            f"| {run} | {r['variant']} | {_fmt(number(r, 'min_separation_m'), 4)} | "
            f"{r['min_separation_pair']} | {r['collisions']} | {r['status']} | `{cmd}` |"
        )
    errors = [r for r in rows if r["status"] in ("error", "invalid")]
    if errors:
        lines += [
            "",
            "## Runs that raised or had no valid draw",
            "",
            "| run | status | reason | replay |",
            "|---|---|---|---|",
        ]
        for r in errors:
            run = int(number(r, "run"))
            cmd = (
                adapter.replay_command(
                    _scenario_file(out_dir, run, total), int(number(r, "seed")), spec.settings.backend
                )
                if r["status"] == "error"
                else ""
            )
            reason = r["reason"].replace("|", "\\|")
            lines.append(f"| {run} | {r['status']} | {reason} | {'`' + cmd + '`' if cmd else '–'} |")
    if drawn:
        lines += ["", "## Figures", ""]
        lines += [f"![{name[:-4]}](figures/{name})" for name in drawn]
    lines.append("")
    return atomic_write_text(out_dir / "report.md", "\n".join(lines))
