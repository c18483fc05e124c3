"""Writing a mission's outputs: every file whole, Ctrl-C deferred while they are written.

:func:`write_outputs` writes ``trajectory.csv``, ``topology.csv``, ``events.csv``,
``assembly.acmi``, the figures and, last, ``summary.json`` (docs/outputs.md), each through a
temporary file renamed into place, so an interrupted or failed run never leaves half a file.
"""
from __future__ import annotations

import signal
import threading
from pathlib import Path

from simbase.files import atomic_write_text

__all__ = ["DeferredInterrupt", "write_outputs"]

PATH_PLOT_STEP_M = 100.0  # sampling of the planned Dubins paths drawn in Figure 5b (presentation only)


class DeferredInterrupt:
    """Context manager: Ctrl-C (SIGINT) sets :attr:`hit` instead of raising.

    Only in the main thread (signal handlers cannot be installed elsewhere, e.g. in a Dask
    worker's task thread, where there is no Ctrl-C to defer).
    """

    def __init__(self):
        self.hit = False
        self._previous = None

    def _handler(self, signum, frame):
        self.hit = True

    def __enter__(self) -> "DeferredInterrupt":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)



def write_outputs(mission, out_dir: Path, summary: dict, interrupt: DeferredInterrupt) -> dict:
    """Write every output of ``mission`` into ``out_dir``; returns the final summary.

    Ctrl-C while writing (``interrupt.hit``) does not stop the data files: the figures not
    yet drawn are skipped, and the run ends "interrupted". The summary is written last, so it
    says what the folder holds. One output failing does not lose the others; its error is
    listed under ``output_errors``.
    """
    from assembly.acmi import tacview_names, write_acmi
    from assembly.loss import PHASE_NAMES
    from assembly.phases import Phase
    from assembly.recorder import write_summary
    from simbase.units import RAD_TO_DEG

    out_dir.mkdir(parents=True, exist_ok=True)
    rec, sc, n = mission.recorder, mission.sc, mission.n
    errors = []

    def guarded(what, fn):
        try:
            fn()
        except Exception as exc:  # one output failing must not lose the others
            errors.append(f"{what}: {type(exc).__name__}: {exc}")

    loss = mission.loss  # after a fault: the extra phases, the removals and the losses (assembly.loss)
    phase_names = Phase if loss is None else PHASE_NAMES
    guarded("trajectory/topology/events", lambda: rec.write(out_dir, None, phase_names))
    for name, text in mission.extra_outputs().items():
        guarded(name, lambda name=name, text=text: atomic_write_text(out_dir / name, [text]))
    if rec.n_steps:
        guarded("assembly.acmi", lambda: write_acmi(
            out_dir / "assembly.acmi", rec.t_s, rec.X, sc.frame.origin_lat_rad * RAD_TO_DEG,
            sc.frame.origin_lon_rad * RAD_TO_DEG, names=[f"U{i + 1}" for i in range(n)],
            model_name=tacview_names(sc.aircraft.models), removals=None if loss is None else loss.removals))
    if mission.opt.plots and rec.n_steps > 1 and not interrupt.hit:
        from assembly.figures import make_figures, select_pairs  # matplotlib: only when drawing (0.5 s)

        mach = mission.guidance.machine
        phase_times = {p.name.lower(): v for p, v in mach.fleet_phase_start_s.items()}
        pairs = select_pairs(n, sc.g1_edges, summary.get("pair_min_separation_m"))
        dist, weight = rec.pair_series([(i - 1, j - 1) for i, j in pairs])
        guarded("figures", lambda: make_figures(
            out_dir, rec.t_s, rec.X, pairs, dist, weight, g1_edges=sc.g1_edges,
            comm_radius_m=sc.topology.comm_radius_m, c0=sc.topology.c0, h=sc.topology.h,
            z_min_m=sc.apf.z_min_m, phase_times_s=phase_times,
            dubins_paths=([p.sample(PATH_PLOT_STEP_M) for p in mission.paths]
                          if mission.paths is not None else None),
            assembly_points_m=mission.points_m, stop=lambda: interrupt.hit,
            losses=None if loss is None else loss.losses))
    if interrupt.hit and summary["status"] != "interrupted":
        before = f" (the run itself had ended {summary['status']}" + (
            f": {summary['reason']})" if summary.get("reason") else ")")
        summary["status"] = "interrupted"
        summary["reason"] = "interrupted by the user while the outputs were written" + before
    if errors:
        summary["output_errors"] = errors
    write_summary(out_dir / "summary.json", summary)
    return summary
