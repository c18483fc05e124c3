"""Inner-loop figures: the paper's Figure 1 (ESO observation errors) and Figure 2
(disturbances and their ESO estimates), from a record of :func:`aircraft.inner_loop_check.run_inner_loop`.

Uses matplotlib's non-interactive Agg backend (no display needed).
"""
from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from simbase.units import RAD_TO_DEG

__all__ = ["close", "figure1_observation_error", "figure2_disturbances"]

matplotlib.use("Agg")  # with pyplot imported, this switches it to Agg (pyplot loads no backend on import)


def close(fig) -> None:
    plt.close(fig)


def figure1_observation_error(rec):
    """Figure 1: z1 - x1 (deg) and z2 - x2 (deg/s), x as measured, per axis."""
    t = rec["t"]
    fig, ax = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    for j, n in enumerate(("phi", "theta", "psi")):
        ax[0, j].plot(t, rec["z1_err"][:, j] * RAD_TO_DEG, lw=0.8)
        ax[0, j].set_title(f"z1 - {n}")
        ax[0, j].set_ylabel("deg")
    for j, n in enumerate(("p", "q", "r")):
        ax[1, j].plot(t, rec["z2_err"][:, j] * RAD_TO_DEG, lw=0.8, color="C1")
        ax[1, j].set_title(f"z2 - {n} (measured)")
        ax[1, j].set_ylabel("deg/s")
        ax[1, j].set_xlabel("t (s)")
    for a in ax.ravel():
        a.grid(alpha=0.3)
    law = "ESO-backstepping" if rec["use_eso"] else "plain backstepping"
    fig.suptitle(f"ESO observation error ({rec['fdm']}, {law})")
    fig.tight_layout()
    return fig


def figure2_disturbances(rec):
    """Figure 2: true w1 (injected and as seen through the disturbed rates) with z3,
    and the lumped w2 with z4, per axis."""
    t = rec["t"]
    fig, ax = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    for j, n in enumerate(("phi", "theta", "psi")):
        a = ax[0, j]
        a.plot(t, rec["w1"][:, j] * RAD_TO_DEG, lw=1.0, label="w1 injected")
        a.plot(t, rec["w1_seen"][:, j] * RAD_TO_DEG, lw=0.7, ls=":", label="w1 - g d_sensor")
        a.plot(t, rec["w1_hat"][:, j] * RAD_TO_DEG, lw=0.9, ls="--", label="z3 = w1_hat")
        a.set_title(f"w1 on {n}_dot")
        a.set_ylabel("deg/s")
    for j, n in enumerate(("p", "q", "r")):
        a = ax[1, j]
        a.plot(t, rec["w2"][:, j] * RAD_TO_DEG, lw=1.0, label="w2 (lumped)")
        a.plot(t, rec["w2_hat"][:, j] * RAD_TO_DEG, lw=0.9, ls="--", label="z4 = w2_hat")
        a.set_title(f"w2 on {n}_dot")
        a.set_ylabel("deg/s^2")
        a.set_xlabel("t (s)")
        lim = np.nanpercentile(np.abs(rec["w2"][:, j]), 99) * RAD_TO_DEG if len(t) else 1.0
        if np.isfinite(lim) and lim > 0:
            a.set_ylim(-1.5 * lim, 1.5 * lim)
    ax[0, 0].legend(fontsize=7)
    ax[1, 0].legend(fontsize=7)
    for a in ax.ravel():
        a.grid(alpha=0.3)
    fig.suptitle("Disturbances and their ESO estimates")
    fig.tight_layout()
    return fig
