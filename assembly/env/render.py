"""``render()`` of the environment: a plan view of the fleet as an RGB array (docs/laws.md §8).

East horizontal, north vertical (km, equal aspect): each aircraft's recorded track over the
last ``trail_s`` seconds, its present position coloured by its phase
(:data:`assembly.animation.PHASE_COLORS`) and labelled, the allocated assembly points as
crosses; the clock and the fleet phase in the title. matplotlib's object interface on the Agg
renderer (no pyplot, no display); matplotlib is imported when a frame is drawn.
"""
from __future__ import annotations

import numpy as np

from aircraft import S
from assembly.phases import Phase

__all__ = ["plan_view_rgb"]


def plan_view_rgb(mission, size_px: int = 480, trail_s: float = 60.0) -> np.ndarray:
    """The fleet's plan view now, as an image.

    Parameters
    ----------
    mission : assembly.mission.Mission, started
    size_px : int, the image's width and height in pixels
    trail_s : float, s, the length of the tracks drawn

    Returns
    -------
    (size_px, size_px, 3) uint8 RGB
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from assembly.animation import PHASE_COLORS

    dpi = 80
    fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    rec = mission.recorder
    X = mission.fdm.state()
    present = np.ones(mission.n, bool) if mission.loss is None else mission.loss.present
    if rec.n_steps:
        t = rec.t_s
        keep = t >= t[-1] - trail_s
        P = rec.X[keep][:, :, [S.x, S.y]] / 1000.0
        for i in range(mission.n):
            ax.plot(P[:, i, 1], P[:, i, 0], lw=0.8, color="0.6")
    phase = mission.guidance.machine.phase
    for i in np.flatnonzero(present):
        c = PHASE_COLORS.get(Phase(int(phase[i])).name, "k")
        ax.plot(X[i, S.y] / 1000.0, X[i, S.x] / 1000.0, "o", color=c, ms=6)
        ax.annotate(f"U{i + 1}", (X[i, S.y] / 1000.0, X[i, S.x] / 1000.0), fontsize=7,
                    xytext=(3, 3), textcoords="offset points")
    if mission.guidance.points_m is not None:
        pts = mission.guidance.points_m / 1000.0
        ax.plot(pts[:, 1], pts[:, 0], "x", color="k", ms=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    fleet = Phase(int(mission.guidance.machine.fleet_phase)).name
    ax.set_title(f"t = {mission.fdm.time_s:.1f} s, {fleet}", fontsize=9)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
