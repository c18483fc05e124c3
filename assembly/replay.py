"""``python -m assembly.replay``: replay a finished run's folder as a moving picture.

Examples
--------
    python -m assembly.replay runs/a --animate                    # runs/a/assembly.gif
    python -m assembly.replay runs/a --animate --out a.gif --fps 20 --frame-step 1

The folder is one written by ``python -m assembly.run`` (docs/outputs.md); the picture is
:func:`assembly.animation.animate_run`'s: the plan view with trails, phases and the variable
topology's links, the altitudes, the clock, the fleet phase and the lost aircraft.

Exit status: 0 when the file is written; 1 when it could not be written (Ctrl-C, a write
error), with one line on stderr; 2 for a user's mistake (a missing folder, a missing or garbled
``trajectory.csv``, ``topology.csv``, ``events.csv`` or ``summary.json``, a bad ``--out``,
``--fps`` or ``--frame-step``), with one line on stderr naming the file or flag, the value and
what was expected, and no traceback (as ``python -m assembly.run``).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from assembly.run import UsageError

__all__ = ["DEFAULT_FPS", "build_parser", "check_args", "main"]

DEFAULT_FPS = 15.0  # = assembly.animation.animate_run's default (a 450 s run plays in 15 s)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m assembly.replay``."""
    from assembly.animation import MAX_FPS

    p = argparse.ArgumentParser(prog="python -m assembly.replay", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                   help="a run folder written by python -m assembly.run")
    p.add_argument("--animate", action="store_true",
                   help="write an animated GIF of the run (plan view, links, altitudes, clock, losses)")
    p.add_argument("--out", type=Path, default=None,
                   help="the file: .gif, or .mp4 when ffmpeg is installed (default: RUN_DIR/assembly.gif)")
    p.add_argument("--fps", default=None, metavar="N",
                   help=f"frames per second of the file, in (0, {MAX_FPS:g}] (default: {DEFAULT_FPS:g})")
    p.add_argument("--frame-step", default=None, metavar="S",
                   help="simulated time between frames, s, a whole number of record steps (default: the "
                        "run's duration / 225, 2 s for a 450 s run)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    return p


def check_args(args) -> tuple[float, float | None]:
    """The flags checked before anything is read (exit status 2 on a mistake).

    Parameters
    ----------
    args : argparse.Namespace
        From :func:`build_parser`.

    Returns
    -------
    (fps, frame_step_s)
        ``frame_step_s`` None: the default.

    Raises
    ------
    UsageError
        One line naming the flag, the value and what was expected.
    """
    from assembly.animation import MAX_FPS

    if not args.animate:
        raise UsageError("nothing to do: expected --animate (write an animation of the run)")
    fps = DEFAULT_FPS
    if args.fps is not None:
        fps = _number(args.fps)
        if not (math.isfinite(fps) and 0.0 < fps <= MAX_FPS):
            raise UsageError(f"--fps {args.fps}: expected frames per second, a number in (0, {MAX_FPS:g}]")
    step = None
    if args.frame_step is not None:
        step = _number(args.frame_step)
        if not (math.isfinite(step) and step > 0.0):
            raise UsageError(f"--frame-step {args.frame_step}: expected a simulated time > 0 s")
    if args.out is not None and args.out.suffix.lower() not in (".gif", ".mp4"):
        raise UsageError(f"--out {args.out}: expected a file name ending in .gif (or .mp4 with ffmpeg)")
    return fps, step


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).
    """
    args = build_parser().parse_args(argv)
    try:
        return _main(args)
    except KeyboardInterrupt:
        print("interrupted; no animation was written", file=sys.stderr)
        return 1


def _main(args) -> int:
    from assembly.animation import AnimationError, animate_run, check_output_path, describe_result, read_run

    try:
        fps, step = check_args(args)
        rec = read_run(args.run_dir)
        if step is not None and step < rec.dt_s * (1.0 - 1e-6):
            raise UsageError(f"--frame-step {args.frame_step}: shorter than the record step of "
                             f"{args.run_dir / 'trajectory.csv'}; expected at least {rec.dt_s:g} s")
        out = args.out if args.out is not None else rec.run_dir / "assembly.gif"
        try:
            check_output_path(out)
        except AnimationError as exc:
            raise UsageError(f"--out {exc}") from None
        result = animate_run(rec, out, frame_step_s=step, fps=fps)
    except (UsageError, AnimationError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {getattr(exc, 'filename', None) or args.out}: cannot be written: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(describe_result(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
