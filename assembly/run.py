"""``python -m assembly.run``: fly the paper's collaborative assembly end to end.

Examples
--------
    python -m assembly.run --fdm jsbsim               # the paper scenario on JSBSim
    python -m assembly.run --fdm analytic --out runs/a --seed 3
    python -m assembly.run --topology static          # ablation: G1 only, no G2 links
    python -m assembly.run --fdm analytic --animate   # and assembly.gif, the run as a moving picture

Exit status: 0 when the run ends "completed"; 1 when it ends "interrupted", "diverged"
or "failed" (every file recorded so far is still written); 2 for a user's mistake (bad
argument or scenario), with one line on stderr and no traceback.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

__all__ = [
    "MAX_DURATION_S", "UsageError", "build_parser", "default_out_dir", "ProgressBar", "summary_screen",
    "check_out_dir", "parse_overrides", "check_args", "main",
]

# Nothing heavy is imported at module level: the scenario, numpy and the FDMs are imported
# inside main(), so Ctrl-C during start-up is caught there too (no traceback).
MAX_DURATION_S = 86400.0  # = assembly.scenario.MAX_DURATION_S (checked equal in the tests)


class UsageError(ValueError):
    """A command-line argument is invalid."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m assembly.run", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fdm", choices=("jsbsim", "analytic"), default="jsbsim",
                   help="flight-dynamics backend (default: jsbsim)")
    p.add_argument("--scenario", default="paper",
                   help="scenario name in data/scenarios or a TOML path (default: paper)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: a new folder under runs/)")
    p.add_argument("--duration", type=float, default=None, help="simulated time, s (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed for message loss (default: the scenario's)")
    p.add_argument("--topology", choices=("variable", "static"), default=None,
                   help="variable: G1 + distance-based G2 (paper); static: G1 only (ablation)")
    p.add_argument("--turbulence", choices=("none", "light", "moderate", "severe"), default=None,
                   help="MIL-F-8785C Dryden turbulence (sets [wind] severity, and unless --set otherwise "
                        "the phase tests of data/scenarios/paper_turbulence.toml and at least its 600 s; "
                        "default: the scenario's)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="change one scenario value, e.g. --set comms.loss_probability=0.2 (a TOML value; "
                        "a bare word is a string); repeatable")
    p.add_argument("--no-disturbance", action="store_true", help="switch off every Section-4 disturbance")
    p.add_argument("--no-eso", action="store_true", help="plain backstepping: no ESO compensation")
    p.add_argument("--no-plots", action="store_true", help="do not draw the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary screen")
    p.add_argument("--animate", action="store_true",
                   help="after the outputs, also write assembly.gif into the output folder: the run as a "
                        "moving picture (assembly.animation; python -m assembly.replay redraws it)")
    return p


def default_out_dir(scenario: str, fdm: str) -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stamp}-{Path(scenario).stem}-{fdm}"
    out, k = base, 1
    while out.exists():
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


class ProgressBar:
    """A one-line progress bar on stderr for the simulated time (redrawn at most 10 times/s)."""

    def __init__(self, total_s: float, stream=sys.stderr, width: int = 30):
        self.total_s, self.stream, self.width = total_s, stream, width
        self._last = 0.0
        self._t0 = time.perf_counter()

    def __call__(self, t_s: float, phase: str) -> None:
        now = time.perf_counter()
        if now - self._last < 0.1 and t_s < self.total_s:
            return
        self._last = now
        frac = min(1.0, t_s / self.total_s) if self.total_s > 0 else 1.0
        fill = int(round(frac * self.width))
        rate = t_s / max(now - self._t0, 1e-9)
        self.stream.write(f"\r[{'#' * fill}{'.' * (self.width - fill)}] {t_s:7.1f}/{self.total_s:.0f} s "
                          f"{rate:6.0f}x real time  {phase:<14}")
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def summary_screen(summary: dict) -> str:
    """The one-screen human summary printed at the end of a run."""
    reason = f"  ({summary['reason']})" if summary.get("reason") else ""
    lines = [f"status            {summary['status']}" + reason,
             f"fdm / scenario    {summary['fdm']} / {summary['scenario']}   seed {summary['seed']}",
             f"sim / wall time   {summary['sim_time_s']:.1f} s / {summary['wall_time_s']:.1f} s"
             f"  ({summary['realtime_factor']:.0f}x real time)"]
    if summary.get("guidance_law"):  # a user law (docs/laws.md)
        lines.append(f"guidance law      {summary['guidance_law']['law']}")
    if summary.get("assignment"):
        lines.append("assignment        "
                     + ", ".join(f"U{k}->M{v}" for k, v in summary["assignment"].items()))
    lines += _condition_lines(summary)
    lost = {str(f["aircraft"]): f for f in summary.get("faults") or ()}
    arr = summary.get("arrival_times_s") or {}
    if arr:
        def arrival(k, v):
            text = f"U{k} {v:.1f}" if v is not None else f"U{k} -"
            f = lost.get(str(k))
            return text + (f" ({f['kind']} at {f['t_s']:.1f} s)" if f else "")

        lines.append("arrivals (s)      " + ", ".join(arrival(k, v) for k, v in arr.items()))
    ps = summary.get("phase_start_s") or {}
    lines.append("phase starts (s)  "
                 + ", ".join(f"{k} {v:.1f}" if v is not None else f"{k} -" for k, v in ps.items()))
    if summary.get("min_separation_m") is not None:
        lines.append(
            f"min separation    {summary['min_separation_m']:.1f} m  (pair {summary['min_separation_pair']}"
            f" at t = {summary['min_separation_t']:.1f} s); collisions: {len(summary.get('collisions', []))}")
        sf = summary.get("safety")
        if sf:
            h, v = sf["nmac_box_m"]
            sh, sv = sf["separation_box_m"]
            los = sf["loss_of_separation"]
            lines.append(f"safety            collision radius {sf['collision_radius_m']:g} m; "
                         f"NMACs ({h:.0f} m / {v:.0f} m): {sf['nmac']['events']}; losses of separation "
                         f"({sh:g} m / {sv:g} m): {los['events']}, {los['time_s']:.1f} s")
    for key, label, unit in (("final_formation_rms_error_m", "formation RMS err", "m"),
                             ("final_speed_spread_mps", "speed spread", "m/s"),
                             ("final_attitude_spread_rad", "attitude spread", "rad")):
        if summary.get(key) is not None:
            lines.append(f"{label:<18}{summary[key]:.3g} {unit}")
    lines.append(f"outputs           {summary.get('out_dir', '')}")
    return "\n".join(lines)


def _condition_lines(summary: dict) -> list[str]:
    """One line each for the wind, the network and the faults of a run, only when present."""
    lines = []
    w = summary.get("wind")
    if w:
        from assembly.scenario.conditions import wind_parts

        parts = wind_parts(w.get("steady_wind_mps") or (), w.get("severity", "none"), w.get("gusts") or 0,
                           w.get("source", "project"))
        lines.append("wind              " + ("; ".join(parts) or "still air"))
    net = summary.get("network")
    if net and net.get("sent"):
        lines.append(f"network           {net['lost']} of {net['sent']} messages lost "
                     f"({100.0 * net['lost'] / net['sent']:.1f} %), {net['link_timeouts']} link time-outs, "
                     f"information age mean {net['aoi_mean_s']:.2f} s, max {net['aoi_max_s']:.2f} s")
    for f in summary.get("faults") or ():
        det = f.get("detected_t_s")
        text = (f"faults            U{f['aircraft']} {f['kind']} at {f['t_s']:.1f} s; "
                + (f"detected at {det:.1f} s ({f['detection_latency_s']:.1f} s later)" if det is not None
                   else "never detected"))
        lines.append(text)
    if summary.get("faults"):
        surv = summary.get("survivors") or []
        reform = summary.get("time_to_reform_s")
        lines.append("survivors         " + " ".join(f"U{k}" for k in surv)
                     + (f": re-formed {reform:.1f} s after the fault" if reform is not None
                        else ": not re-formed"))
    return lines


def check_out_dir(out: Path) -> Path:
    """Create the output folder now, before anything runs (a bad ``--out`` must not cost a run)."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: is an existing file; expected a folder (new or existing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the folder: {exc.strerror}") from None
    probe = out / ".write-check"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write into the folder: {exc.strerror}") from None
    return out


def parse_overrides(items) -> dict:
    """``--set SECTION.KEY=VALUE`` arguments -> {dotted key: value} (values read as TOML)."""
    import tomllib

    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set {item!r}: expected SECTION.KEY=VALUE")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()  # a bare word: a string
        out[key.strip()] = value
    return out


def check_args(args) -> None:
    """Every argument checked before anything runs (exit status 2 on a mistake)."""
    if args.duration is not None and not (math.isfinite(args.duration)
                                          and 0 < args.duration <= MAX_DURATION_S):
        raise UsageError(f"--duration {args.duration}: "
                         f"expected a simulated time in (0, {MAX_DURATION_S:g}] s")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: expected an integer >= 0")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _main(args)
    except KeyboardInterrupt:
        print("interrupted before the run started; nothing was written", file=sys.stderr)
        return 1


# What --turbulence brings with it unless --set says otherwise: data/scenarios/paper_turbulence.toml's
# phase tests (20 s speed averages, 2 m/s spreads; the paper's instantaneous 1 m/s cannot hold: the
# airspeeds spread ~9 m/s in moderate turbulence) and at least its duration.
TURBULENCE_PHASE_TESTS = {"phases.speed_average_s": 20.0, "phases.accompany_settle_speed_mps": 2.0,
                          "phases.complete_speed_spread_mps": 2.0}
TURBULENCE_MIN_DURATION_S = 600.0


def _main(args) -> int:
    from simbase.kernel_warmup import Warmup

    # A first run (the kernels not cached): the notice, and a helper process that compiles the
    # kernels the run needs last while the run compiles the first ones (simbase/kernel_warmup.py).
    with Warmup(args.fdm) as warmup:
        return _run(args, warmup)


def _run(args, warmup) -> int:
    from assembly.scenario import ScenarioError, load_scenario

    try:
        check_args(args)
        overrides = parse_overrides(args.set)
        notice = ""
        if args.turbulence is not None:
            overrides["wind.severity"] = args.turbulence
            if args.turbulence != "none":  # the still-air phase tests cannot hold in turbulence
                brought = {k: v for k, v in TURBULENCE_PHASE_TESTS.items() if k not in overrides}
                overrides.update(brought)
                if brought:
                    notice = (f"--turbulence {args.turbulence}: the phase tests read "
                              + ", ".join(f"{k.split('.', 1)[1]} = {v:g}" for k, v in brought.items())
                              + " (as data/scenarios/paper_turbulence.toml; --set them to change)")
        scenario = load_scenario(args.scenario, overrides)
        if (args.turbulence not in (None, "none") and args.duration is None
                and "scenario.duration_s" not in overrides
                and scenario.duration_s < TURBULENCE_MIN_DURATION_S):
            args.duration = TURBULENCE_MIN_DURATION_S  # turbulence: the formation completes later
            notice += f"; the run lasts {TURBULENCE_MIN_DURATION_S:g} s (--duration to change)"
        if notice:  # even with --quiet: the run is not the one the scenario file describes
            print(notice, file=sys.stderr)
        from assembly.mission import Mission, MissionOptions, check_compatible

        options = MissionOptions(
            fdm=args.fdm,
            duration_s=args.duration if args.duration is not None else scenario.duration_s,
            seed=args.seed if args.seed is not None else scenario.seed,
            topology=args.topology or scenario.topology_mode,
            disturbance=not args.no_disturbance,
            eso=not args.no_eso,
            plots=not args.no_plots,
        )
        out_dir = check_out_dir(args.out if args.out is not None
                                else default_out_dir(args.scenario, args.fdm))
        check_compatible(scenario, options)
    except (ScenarioError, UsageError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from simbase.compile_notice import compile_notice

    with compile_notice(message=warmup.notice):  # one line if a first run compiles the kernels
        try:
            mission = Mission(scenario, options)
        except ScenarioError as exc:  # a user law that refuses its [guidance.params] (docs/laws.md)
            print(f"error: {exc}", file=sys.stderr)
            return 2
        progress = None if args.quiet else ProgressBar(options.duration_s)
        try:
            summary = mission.run(out_dir, progress=progress)
        finally:
            if progress is not None:
                progress.close()
    if summary.get("traceback"):
        print(summary["traceback"], file=sys.stderr, end="")
    if not args.quiet:
        print(summary_screen(summary))
    animated = _animate(out_dir, scenario, summary, args.quiet) if args.animate else True
    return 0 if summary["status"] == "completed" and animated else 1


def _animate(out_dir: Path, scenario, summary: dict, quiet: bool) -> bool:
    """``--animate``: ``assembly.gif`` into the run folder; False (and one line) if not written."""
    if summary["status"] == "interrupted":
        print("assembly.gif not written: the run was interrupted", file=sys.stderr)
        return False
    from assembly.animation import AnimationError, animate_run, describe_result  # matplotlib: only here

    try:
        result = animate_run(out_dir, out_dir / "assembly.gif",
                             link_weight=scenario.outputs.link_event_weight)
    except KeyboardInterrupt:
        print("assembly.gif not written: interrupted", file=sys.stderr)
        return False
    except (AnimationError, OSError) as exc:
        print(f"assembly.gif not written: {exc}", file=sys.stderr)
        return False
    if not quiet:
        print(f"animation         {describe_result(result)}")
    return True


if __name__ == "__main__":
    from simbase.fast_exit import exit_now

    exit_now(main())  # the files are written: skip the interpreter's teardown (simbase/fast_exit.py)
