"""The paper's figures from the recorded arrays (Figure 5 a–e and Figure 3 a–b), as PNG.

Each ``figure_*`` function builds and returns a :class:`matplotlib.figure.Figure` (no
pyplot, no global state, no display: the Agg canvas renders PNG), so tests can inspect
the plotted data; :func:`save_figure` writes one atomically and :func:`make_figures`
writes the whole set and returns the paths.

Axes conventions: the plan view puts y (east) horizontal and x (north) vertical, the
state axes of the paper; the 3-D view uses (east, north, up) so it is right-handed.
Angles are plotted in degrees, everything else in SI.

Losses (``losses``: (aircraft, fault time, kind) triples, 1-based aircraft): the 3-D and plan
views mark each lost aircraft's last recorded position with a black cross and its name, the
topology and state figures draw a dashed vertical line at each fault time. A removed
aircraft's states are NaN after its removal, so its line simply ends.
"""
from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from scipy.special import expit

from aircraft import N_STATE, S
from simbase.files import atomic_write_bytes
from simbase.units import RAD_TO_DEG

__all__ = [
    "DPI", "HIGHLIGHT_PAIR", "weight_function", "figure_3d", "figure_plan", "figure_profile",
    "MAX_LEGEND_ENTRIES", "MAX_PLOTTED_PAIRS", "select_pairs", "figure_topology", "STATE_PANELS",
    "figure_states", "figure_g1", "figure_weight_function", "save_figure", "FIGURE_FILES", "figure_builders",
    "build_figures", "make_figures",
]

DPI = 110
HIGHLIGHT_PAIR = (2, 3)  # Section 4: the close encounter of aircraft 2 and 3
_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
           "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def _color(i: int, n: int = len(_COLORS)):
    """Aircraft i's colour in a fleet of n: matplotlib's ten (tab10) up to ten aircraft, then n
    distinct colours of the ``turbo`` map (a colour never repeats within a fleet)."""
    if n <= len(_COLORS):
        return _COLORS[i % len(_COLORS)]
    from matplotlib import colormaps

    return colormaps["turbo"](0.05 + 0.9 * i / (n - 1))


def _last_positions(X, losses):
    """[(aircraft 1-based, kind, last finite (x, y, h) row)] of the lost aircraft."""
    out = []
    for a, _, kind in losses or ():
        P = X[:, a - 1, [S.x, S.y, S.h]]
        ok = np.flatnonzero(np.all(np.isfinite(P), axis=1))
        if ok.size:
            out.append((a, kind, P[ok[-1]]))
    return out


def _loss_lines(ax, losses, label: bool = False) -> None:
    """A dashed vertical line at each fault time (and its name)."""
    for a, tf, kind in losses or ():
        ax.axvline(tf, color="k", ls="--", lw=0.9, gid=f"loss-U{a}")
        if label:
            ax.annotate(f"U{a} {kind}", (tf, 0.02), xycoords=("data", "axes fraction"), fontsize=7,
                        rotation=90, va="bottom", ha="right")


def _check_X(t_s, X):
    t = np.asarray(t_s, dtype=float)
    X = np.asarray(X, dtype=float)
    if X.ndim != 3 or X.shape[2] != N_STATE or t.shape != (X.shape[0],):
        raise ValueError(f"figures: expected t_s (T,) and X (T, N, {N_STATE}), got {t.shape} and {X.shape}")
    return t, X


def weight_function(z_m, comm_radius_m: float, c0: float, h: float) -> np.ndarray:
    """Topology weight f(z) = 1 / (1 + exp(c0 z / R_c − h)) of Section 3.1 (docs/model.md §6)."""
    # expit(h − c0 z/R_c) is the same function without overflow for large z.
    return expit(h - c0 * np.asarray(z_m, dtype=float) / comm_radius_m)


# ---------------------------------------------------------------------------- Figure 5
def figure_3d(t_s, X, losses=None) -> Figure:
    """Figure 5a: 3-D trajectories (east, north, up), start and end marked (and each loss)."""
    t, X = _check_X(t_s, X)
    fig = Figure(figsize=(8, 6.5), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    for i in range(X.shape[1]):
        c = _color(i, X.shape[1])
        ax.plot(X[:, i, S.y], X[:, i, S.x], X[:, i, S.h], color=c, lw=1.2, label=f"U{i + 1}")
        ax.scatter([X[0, i, S.y]], [X[0, i, S.x]], [X[0, i, S.h]], color=c, marker="o", s=16)
    for a, kind, p in _last_positions(X, losses):
        ax.scatter([p[1]], [p[0]], [p[2]], color="k", marker="x", s=60, gid=f"lost-U{a}")
        ax.text(p[1], p[0], p[2], f" U{a} {kind}", fontsize=8)
    ax.set_xlabel("y east / m")
    ax.set_ylabel("x north / m")
    ax.set_zlabel("h / m")
    ax.set_title("(a) Assembly, 3-D view")
    if X.shape[1] <= MAX_LEGEND_ENTRIES:
        ax.legend(loc="upper left")
    return fig


def figure_plan(t_s, X, dubins_paths: Sequence[np.ndarray] | None = None,
                assembly_points_m: np.ndarray | None = None, losses=None) -> Figure:
    """Figure 5b: plan view, y east horizontal, x north vertical.

    Parameters
    ----------
    t_s : (T,) s, the recorded times
    X : (T, N, 12) the recorded states
    dubins_paths : sequence of (K_i, >=2) arrays, optional
        Planned paths, columns (x north, y east[, h]) in m, drawn dashed.
    assembly_points_m : (N, >=2) array, optional
        Assembly points (x, y[, h]) in m, drawn as crosses and numbered.
    losses : sequence of (aircraft 1-based, fault time s, kind), optional
        Lost aircraft: a black cross and the name at the last recorded position.
    """
    t, X = _check_X(t_s, X)
    fig = Figure(figsize=(7, 7), dpi=DPI)
    ax = fig.add_subplot()
    for i in range(X.shape[1]):
        ax.plot(X[:, i, S.y], X[:, i, S.x], color=_color(i, X.shape[1]), lw=1.2, label=f"U{i + 1}")
        ax.plot([X[0, i, S.y]], [X[0, i, S.x]], "o", color=_color(i, X.shape[1]), ms=4)
    if dubins_paths is not None:
        for i, p in enumerate(dubins_paths):
            p = np.asarray(p, dtype=float)
            ax.plot(p[:, 1], p[:, 0], "--", color=_color(i, X.shape[1]), lw=0.8, alpha=0.8,
                    gid=f"dubins-{i + 1}")
    if assembly_points_m is not None:
        m = np.asarray(assembly_points_m, dtype=float)
        ax.plot(m[:, 1], m[:, 0], "kx", ms=7, gid="assembly-points")
        for k, (x, y) in enumerate(m[:, :2]):
            ax.annotate(f"M{k + 1}", (y, x), textcoords="offset points", xytext=(4, 4), fontsize=8)
    for a, kind, p in _last_positions(X, losses):
        ax.plot([p[1]], [p[0]], "kx", ms=10, mew=2, gid=f"lost-U{a}")
        ax.annotate(f"U{a} {kind}", (p[1], p[0]), textcoords="offset points", xytext=(5, -10), fontsize=8)
    ax.set_xlabel("y east / m")
    ax.set_ylabel("x north / m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    ax.set_title("(b) Assembly, plan view")
    if X.shape[1] <= MAX_LEGEND_ENTRIES:
        ax.legend(loc="best", fontsize=8)
    return fig


def figure_profile(t_s, X) -> Figure:
    """Figure 5c: profile, altitude h against time."""
    t, X = _check_X(t_s, X)
    fig = Figure(figsize=(8, 4), dpi=DPI)
    ax = fig.add_subplot()
    for i in range(X.shape[1]):
        ax.plot(t, X[:, i, S.h], color=_color(i, X.shape[1]), lw=1.2, label=f"U{i + 1}")
    ax.set_xlabel("t / s")
    ax.set_ylabel("h / m")
    ax.grid(True, lw=0.3)
    ax.set_title("(c) Assembly, profile")
    if X.shape[1] <= MAX_LEGEND_ENTRIES:
        ax.legend(loc="best", fontsize=8)
    return fig


MAX_LEGEND_ENTRIES = 12  # above this many aircraft or pairs, figures carry no legend
MAX_PLOTTED_PAIRS = 12  # Figure 5d draws at most this many pairs (the closest, G1 edges, the highlight)


def select_pairs(n: int, g1_edges, pair_min_m: Mapping[str, float] | None = None,
                 highlight: tuple[int, int] = HIGHLIGHT_PAIR, limit: int = MAX_PLOTTED_PAIRS) -> list:
    """The pairs Figure 5d draws (1-based, i < j): every pair when there are at most ``limit``;
    otherwise the highlighted pair, then the closest pairs and the G1 edges by closeness."""
    every = [(i + 1, j + 1) for i, j in zip(*np.triu_indices(n, 1))]
    if len(every) <= limit:
        return every
    closeness = {p: (pair_min_m or {}).get(f"{p[0]}-{p[1]}", math.inf) for p in every}
    g1 = {tuple(sorted(e)) for e in g1_edges}
    chosen = [tuple(sorted(highlight))] if max(highlight) <= n else []
    ranked = sorted(every, key=lambda p: (closeness[p], p))
    for p in ranked[: limit // 2] + sorted(g1, key=lambda p: (closeness.get(p, math.inf), p)) + ranked:
        if p not in chosen:
            chosen.append(p)
        if len(chosen) == limit:
            break
    return chosen


def figure_topology(t_s, pairs, distance, weight, comm_radius_m: float, z_min_m: float,
                    highlight: tuple[int, int] = HIGHLIGHT_PAIR, losses=None) -> Figure:
    """Figure 5d: topology weight and distance of selected pairs over time.

    Parameters
    ----------
    t_s : (T,) s
    pairs : sequence of (i, j), 1-based
    distance, weight : (T, P) float
        Distance (m) and link weight (the larger of the two directions: a directed G1 edge
        counts for the pair) of each pair (:meth:`assembly.recorder.Recorder.pair_series`).
    comm_radius_m, z_min_m : float
        R_c and the potential field's z_min, drawn as horizontal lines.
    highlight : (int, int)
        1-based pair drawn thick and black (aircraft 2 and 3 in the paper).
    losses : sequence of (aircraft 1-based, fault time s, kind), optional
        Lost aircraft: a dashed vertical line at each fault time (module docstring).
    """
    t = np.asarray(t_s, dtype=float)
    d = np.asarray(distance, dtype=float)
    w = np.asarray(weight, dtype=float)
    pairs = [tuple(p) for p in pairs]
    if d.ndim != 2 or d.shape != w.shape or d.shape != (t.size, len(pairs)):
        raise ValueError(f"figure_topology: expected t_s (T,), distance and weight (T, {len(pairs)}) for "
                         f"{len(pairs)} pairs, got {t.shape}, {d.shape}, {w.shape}")
    hi = tuple(sorted(highlight))
    fig = Figure(figsize=(9, 7), dpi=DPI)
    ax_w, ax_d = fig.subplots(2, 1, sharex=True)
    for k, pair in enumerate(pairs):
        style = (dict(color="k", lw=2.2, zorder=3) if tuple(sorted(pair)) == hi
                 else dict(color=_color(k, len(pairs)), lw=0.9, alpha=0.8))
        label = f"{pair[0]}-{pair[1]}"
        ax_w.plot(t, w[:, k], label=label, gid=f"weight-{label}", **style)
        ax_d.plot(t, d[:, k], label=label, gid=f"distance-{label}", **style)
    ax_d.axhline(comm_radius_m, color="tab:blue", ls="--", lw=1.0, gid="R_c")
    ax_d.axhline(z_min_m, color="tab:red", ls="--", lw=1.0, gid="z_min")
    ax_d.annotate(f"R_c = {comm_radius_m:g} m", (t[0] if t.size else 0.0, comm_radius_m), fontsize=8,
                  xytext=(2, 2), textcoords="offset points", color="tab:blue")
    ax_d.annotate(f"z_min = {z_min_m:g} m", (t[0] if t.size else 0.0, z_min_m), fontsize=8,
                  xytext=(2, 2), textcoords="offset points", color="tab:red")
    ax_w.set_ylabel("link weight")
    ax_w.set_ylim(-0.05, 1.05)
    ax_d.set_ylabel("distance / m")
    ax_d.set_yscale("log")
    ax_d.set_xlabel("t / s")
    for ax in (ax_w, ax_d):
        ax.grid(True, lw=0.3)
        _loss_lines(ax, losses, label=ax is ax_w)
    if len(pairs) <= MAX_LEGEND_ENTRIES:
        ax_w.legend(loc="upper right", fontsize=7, ncol=5)
    title = "(d) Topology weights and inter-aircraft distances"
    if hi in {tuple(sorted(p)) for p in pairs}:
        title += f" (pair {hi[0]}-{hi[1]} in black)"
    ax_w.set_title(title)
    return fig


STATE_PANELS: tuple[tuple[int, str, float], ...] = (
    (S.V, "V / (m/s)", 1.0),
    (S.phi, "phi / deg", RAD_TO_DEG),
    (S.theta, "theta / deg", RAD_TO_DEG),
    (S.psi, "psi / deg", RAD_TO_DEG),
    (S.h, "h / m", 1.0),
)


def figure_states(t_s, X, phase_times_s: Mapping[str, float] | None = None, losses=None) -> Figure:
    """Figure 5e: V, φ, θ, ψ, h of every aircraft over time, phase changes as vertical lines.

    Parameters
    ----------
    t_s : (T,) s, the recorded times
    X : (T, N, 12) the recorded states
    phase_times_s : mapping name -> time (s), optional
        Fleet phase start times (e.g. accompanying, tight, complete); NaN/None skipped.
    losses : sequence of (aircraft 1-based, fault time s, kind), optional
        Lost aircraft: a dashed vertical line at each fault time (module docstring).
    """
    t, X = _check_X(t_s, X)
    fig = Figure(figsize=(9, 10), dpi=DPI)
    axes = fig.subplots(len(STATE_PANELS), 1, sharex=True)
    for ax, (col, label, scale) in zip(axes, STATE_PANELS):
        for i in range(X.shape[1]):
            y = X[:, i, col]
            if col == S.psi:
                y = np.unwrap(y)  # choice: heading drawn continuous, without the ±180° jumps
            ax.plot(t, y * scale, color=_color(i, X.shape[1]), lw=1.0, label=f"U{i + 1}")
        for name, tp in (phase_times_s or {}).items():
            if tp is not None and math.isfinite(tp):
                ax.axvline(tp, color="0.4", ls=":", lw=1.0, gid=f"phase-{name}")
        _loss_lines(ax, losses, label=ax is axes[-1])
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
    for name, tp in (phase_times_s or {}).items():
        if tp is not None and math.isfinite(tp):
            axes[0].annotate(name, (tp, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                             rotation=90, va="top", ha="right")
    axes[-1].set_xlabel("t / s")
    if X.shape[1] <= MAX_LEGEND_ENTRIES:  # above the panels, clear of the phase labels inside them
        axes[0].legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=7, ncol=X.shape[1],
                       frameon=False)
    fig.suptitle("(e) Aircraft states")
    return fig


# ---------------------------------------------------------------------------- Figure 3
def figure_g1(edges: Sequence[tuple[int, int]], n: int) -> Figure:
    """Figure 3a: the static graph G1, nodes on a circle, an arrow j -> i per edge (1-based)."""
    edges = [tuple(int(v) for v in e) for e in edges]
    for e in edges:
        if len(e) != 2 or not all(1 <= v <= n for v in e) or e[0] == e[1]:
            raise ValueError(f"figure_g1: edge {e!r}: expected (from, to) with distinct aircraft in 1..{n}")
    ang = math.pi / 2 - 2 * math.pi * np.arange(n) / n  # node 1 at the top, clockwise
    pos = np.column_stack([np.cos(ang), np.sin(ang)])
    fig = Figure(figsize=(5, 5), dpi=DPI)
    ax = fig.add_subplot()
    for a, b in edges:
        ax.annotate("", xy=pos[b - 1], xytext=pos[a - 1], gid=f"edge-{a}-{b}",
                    arrowprops=dict(arrowstyle="-|>", lw=1.4, color="k", shrinkA=14, shrinkB=14,
                                    connectionstyle="arc3,rad=0.08"))
    ax.scatter(pos[:, 0], pos[:, 1], s=600, c=[_color(i, n) for i in range(n)], zorder=3, gid="nodes")
    for i, (x, y) in enumerate(pos):
        ax.text(x, y, str(i + 1), ha="center", va="center", color="w", fontsize=12, weight="bold", zorder=4)
    ax.set_xlim(-1.4, 1.4)
    ax.set_ylim(-1.4, 1.4)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("(a) Communication topology G1")
    return fig


def figure_weight_function(comm_radius_m: float, c0: float, h: float, n_points: int = 400) -> Figure:
    """Figure 3b: f(z) = 1 / (1 + exp(c0 z / R_c − h)) over 0 … 1.2 R_c."""
    if not (math.isfinite(comm_radius_m) and comm_radius_m > 0):
        raise ValueError(f"figure_weight_function comm_radius_m = {comm_radius_m!r}; expected > 0 m")
    z = np.linspace(0.0, 1.2 * comm_radius_m, n_points)
    fig = Figure(figsize=(6, 4), dpi=DPI)
    ax = fig.add_subplot()
    ax.plot(z, weight_function(z, comm_radius_m, c0, h), color="k", lw=1.5, gid="f")
    ax.axvline(comm_radius_m, color="tab:blue", ls="--", lw=1.0, gid="R_c")
    ax.set_xlabel("z / m")
    ax.set_ylabel("f(z)")
    ax.grid(True, lw=0.3)
    ax.set_title(f"(b) Topology weight, c0 = {c0:g}, R_c = {comm_radius_m:g} m, h = {h:g}")
    return fig


# ---------------------------------------------------------------------------- output
def save_figure(fig: Figure, path) -> Path:
    """Render ``fig`` as PNG and write it atomically to ``path``."""
    buf = io.BytesIO()
    # No "Software" metadata: the bytes then depend on the data, not the matplotlib version string.
    fig.savefig(buf, format="png", metadata={"Software": None}, bbox_inches="tight")
    return atomic_write_bytes(Path(path), buf.getvalue())


FIGURE_FILES: tuple[str, ...] = (
    "fig5a_3d.png", "fig5b_plan.png", "fig5c_profile.png", "fig5d_topology.png", "fig5e_states.png",
    "fig3a_g1.png", "fig3b_weight_function.png",
)


def figure_builders(t_s, X, pairs, distance, weight, *, g1_edges, comm_radius_m: float, c0: float, h: float,
                    z_min_m: float, phase_times_s: Mapping[str, float] | None = None,
                    dubins_paths=None, assembly_points_m=None, losses=None) -> dict:
    """``{file name: callable returning the figure}`` for every file of ``FIGURE_FILES``."""
    X = np.asarray(X, dtype=float)
    builders = [
        lambda: figure_3d(t_s, X, losses),
        lambda: figure_plan(t_s, X, dubins_paths, assembly_points_m, losses),
        lambda: figure_profile(t_s, X),
        lambda: figure_topology(t_s, pairs, distance, weight, comm_radius_m, z_min_m, losses=losses),
        lambda: figure_states(t_s, X, phase_times_s, losses),
        lambda: figure_g1(g1_edges, X.shape[1]),
        lambda: figure_weight_function(comm_radius_m, c0, h),
    ]
    return dict(zip(FIGURE_FILES, builders))


def build_figures(*args, **kwargs) -> dict[str, Figure]:
    """Every figure, keyed by its file name (``FIGURE_FILES``); arguments of :func:`figure_builders`."""
    return {name: make() for name, make in figure_builders(*args, **kwargs).items()}


def make_figures(out_dir, t_s, X, pairs, distance, weight, *, g1_edges, comm_radius_m: float, c0: float,
                 h: float, z_min_m: float, phase_times_s: Mapping[str, float] | None = None,
                 dubins_paths=None, assembly_points_m=None, stop=None, losses=None) -> list[Path]:
    """Build and save every figure into ``out_dir``; returns the files written.

    Parameters
    ----------
    out_dir : path-like
        The folder the PNG files are written to.
    t_s, X : (T,) and (T, N, 12)
        The recorded times and states (``Recorder.t_s``, ``.X``).
    pairs, distance, weight : list of (i, j) 1-based, (T, P), (T, P)
        The pairs of Figure 5d (:func:`select_pairs`) and their series (``Recorder.pair_series``).
    g1_edges : sequence of (from, to), 1-based
    comm_radius_m, c0, h : float
        Topology parameters (Section 3.1).
    z_min_m : float
        The potential field's z_min.
    phase_times_s : mapping name -> s, optional
        Fleet phase start times, drawn on the state figure.
    dubins_paths, assembly_points_m : optional
        Overlaid on the plan view (see :func:`figure_plan`).
    stop : callable, optional
        Checked before each figure; when it returns True no further figure is drawn (an
        interrupted run keeps the figures already written, each whole).
    losses : sequence of (aircraft 1-based, fault time s, kind), optional
        Lost aircraft, marked on the figures (module docstring).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    builders = figure_builders(
        t_s, X, pairs, distance, weight, g1_edges=g1_edges, comm_radius_m=comm_radius_m,
        c0=c0, h=h, z_min_m=z_min_m, phase_times_s=phase_times_s,
        dubins_paths=dubins_paths, assembly_points_m=assembly_points_m, losses=losses)
    written = []
    for name, make in builders.items():
        if stop is not None and stop():
            break
        written.append(save_figure(make(), out / name))
    return written
