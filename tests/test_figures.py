"""Figures: each PNG is valid and non-trivial, and the plotted data are the inputs (read
back from the Line2D objects of the built figures, before saving)."""
from __future__ import annotations

import math
import struct

import matplotlib.image as mpimg
import numpy as np
import pytest

from aircraft.state import S
from assembly.figures import (
    FIGURE_FILES,
    build_figures,
    figure_3d,
    figure_g1,
    figure_plan,
    figure_profile,
    figure_states,
    figure_topology,
    figure_weight_function,
    make_figures,
    select_pairs,
    weight_function,
)

G1 = ((1, 2), (2, 4), (4, 5), (5, 3), (3, 1))
RC, C0, H, ZMIN = 1800.0, 15.0, 9.0, 150.0


def record(T=200, n=5, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(T) * 0.5
    X = np.zeros((T, n, 12))
    for i in range(n):
        X[:, i, S.x] = -9000 + 150 * t + 300 * i + rng.normal(size=T)
        X[:, i, S.y] = 2000 * np.sin(0.01 * t + i)
        X[:, i, S.h] = 3000 + 10 * i + rng.normal(size=T)
        X[:, i, S.V] = 150 + i
        X[:, i, S.phi] = 0.3 * np.sin(0.1 * t + i)
        X[:, i, S.theta] = 0.05 * np.cos(0.1 * t)
        X[:, i, S.psi] = np.angle(np.exp(1j * (0.05 * t + i)))  # wraps through ±pi
    p = X[:, :, S.x: S.h + 1]
    d = np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1)
    w = weight_function(d, RC, C0, H) * (1 - np.eye(n))
    w[:, 1, 0] = 1.0  # a directed G1 edge 1 -> 2: only w[2, 1] (0-based [1, 0]) is set
    return t, X, d, w


def pair_data(d, w):
    """Every pair (1-based, i < j), its distance and its weight (larger direction), (T, P)."""
    n = d.shape[1]
    pairs = [(i + 1, j + 1) for i, j in zip(*np.triu_indices(n, 1))]
    dd = np.stack([d[:, i - 1, j - 1] for i, j in pairs], axis=1)
    ww = np.stack([np.maximum(w[:, i - 1, j - 1], w[:, j - 1, i - 1]) for i, j in pairs], axis=1)
    return pairs, dd, ww


def lines_by_label(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_plan_view_is_east_horizontal_north_vertical_with_optional_overlays():
    t, X, _, _ = record()
    paths = [np.column_stack([np.linspace(0, 100, 5), np.linspace(0, 50, 5)])] * 5
    points = np.arange(15.0).reshape(5, 3)
    fig = figure_plan(t, X, paths, points)
    ax = fig.axes[0]
    lines = lines_by_label(ax)
    for i in range(5):
        ln = lines[f"U{i + 1}"]
        np.testing.assert_array_equal(ln.get_xdata(), X[:, i, S.y])
        np.testing.assert_array_equal(ln.get_ydata(), X[:, i, S.x])
    assert "east" in ax.get_xlabel() and "north" in ax.get_ylabel()
    dub = [ln for ln in ax.get_lines() if (ln.get_gid() or "").startswith("dubins")]
    assert len(dub) == 5
    np.testing.assert_array_equal(dub[0].get_xdata(), paths[0][:, 1])
    pts = [ln for ln in ax.get_lines() if ln.get_gid() == "assembly-points"][0]
    np.testing.assert_array_equal(pts.get_xdata(), points[:, 1])
    np.testing.assert_array_equal(pts.get_ydata(), points[:, 0])


def test_3d_and_profile_plot_the_recorded_positions():
    t, X, _, _ = record()
    ax = figure_3d(t, X).axes[0]
    lines = lines_by_label(ax)
    for i in range(5):
        xs, ys, zs = lines[f"U{i + 1}"].get_data_3d()
        np.testing.assert_array_equal(xs, X[:, i, S.y])
        np.testing.assert_array_equal(ys, X[:, i, S.x])
        np.testing.assert_array_equal(zs, X[:, i, S.h])
    ax = figure_profile(t, X).axes[0]
    for i, ln in enumerate(ax.get_lines()):
        np.testing.assert_array_equal(ln.get_xdata(), t)
        np.testing.assert_array_equal(ln.get_ydata(), X[:, i, S.h])


def test_topology_figure_plots_every_pair_highlights_2_3_and_marks_rc_and_zmin():
    t, X, d, w = record()
    fig = figure_topology(t, *pair_data(d, w), RC, ZMIN)
    ax_w, ax_d = fig.axes
    wl = {ln.get_gid(): ln for ln in ax_w.get_lines()}
    dl = {ln.get_gid(): ln for ln in ax_d.get_lines()}
    pairs = [f"{i}-{j}" for i in range(1, 6) for j in range(i + 1, 6)]
    assert sorted(k[len("weight-"):] for k in wl) == sorted(pairs)
    for p in pairs:
        i, j = (int(s) - 1 for s in p.split("-"))
        np.testing.assert_array_equal(dl[f"distance-{p}"].get_ydata(), d[:, i, j])
        np.testing.assert_array_equal(wl[f"weight-{p}"].get_ydata(), np.maximum(w[:, i, j], w[:, j, i]))
    # the directed G1 edge counts for its pair
    np.testing.assert_array_equal(wl["weight-1-2"].get_ydata(), np.ones(t.size))
    hi, other = wl["weight-2-3"], wl["weight-1-4"]
    assert hi.get_color() == "k" and hi.get_linewidth() > 2 * other.get_linewidth()
    assert dl["R_c"].get_ydata()[0] == RC and dl["z_min"].get_ydata()[0] == ZMIN


def test_large_fleets_plot_a_readable_subset_of_pairs_without_legends():
    n = 40
    edges = [(k, k % n + 1) for k in range(1, n + 1)]
    every = [(i, j) for i in range(1, n + 1) for j in range(i + 1, n + 1)]
    closeness = {f"{i}-{j}": float(1000 + 7 * i + 13 * j) for i, j in every}
    closeness["17-30"] = 5.0  # the closest pair must be drawn
    pairs = select_pairs(n, edges, closeness)
    assert len(pairs) == 12 and len(set(pairs)) == 12
    assert (2, 3) in pairs and (17, 30) in pairs
    assert select_pairs(5, G1) == [(i, j) for i in range(1, 6) for j in range(i + 1, 6)]  # few: all
    t, X, _, _ = record(T=30, n=n)
    assert figure_3d(t, X).axes[0].get_legend() is None
    assert figure_3d(*record(T=30, n=5)[:2]).axes[0].get_legend() is not None


def test_states_figure_plots_v_phi_theta_psi_h_and_phase_lines():
    t, X, _, _ = record()
    phases = {"accompanying": 30.0, "tight": 60.0, "complete": float("nan")}
    fig = figure_states(t, X, phases)
    assert len(fig.axes) == 5
    expect = [X[:, :, S.V], np.degrees(X[:, :, S.phi]), np.degrees(X[:, :, S.theta]),
              np.degrees(np.unwrap(X[:, :, S.psi], axis=0)), X[:, :, S.h]]
    for ax, exp in zip(fig.axes, expect):
        data = [ln for ln in ax.get_lines() if not (ln.get_gid() or "").startswith("phase-")]
        assert len(data) == 5
        for i, ln in enumerate(data):
            np.testing.assert_allclose(ln.get_ydata(), exp[:, i], rtol=1e-12)
            np.testing.assert_array_equal(ln.get_xdata(), t)
        vl = {ln.get_gid(): ln.get_xdata()[0] for ln in ax.get_lines()
              if (ln.get_gid() or "").startswith("phase-")}
        assert vl == {"phase-accompanying": 30.0, "phase-tight": 60.0}  # NaN skipped
    # the unwrapped heading is continuous although the input wraps
    psi = fig.axes[3].get_lines()[0].get_ydata()
    assert np.abs(np.diff(psi)).max() < 5.0 and np.abs(np.diff(np.degrees(X[:, 0, S.psi]))).max() > 300


def test_g1_figure_draws_one_arrow_per_edge_from_source_to_target():
    fig = figure_g1(G1, 5)
    ax = fig.axes[0]
    arrows = {a.get_gid(): a for a in ax.texts if (a.get_gid() or "").startswith("edge-")}
    assert set(arrows) == {f"edge-{a}-{b}" for a, b in G1}
    nodes = [c for c in ax.collections if c.get_gid() == "nodes"][0].get_offsets()
    assert len(nodes) == 5
    np.testing.assert_allclose(np.hypot(nodes[:, 0], nodes[:, 1]), 1.0)  # circle layout
    for (a, b) in G1:
        arr = arrows[f"edge-{a}-{b}"]
        np.testing.assert_allclose(arr.xy, nodes[b - 1])  # head at the target
        np.testing.assert_allclose(arr.xyann, nodes[a - 1])  # tail at the source
    with pytest.raises(ValueError, match="edge"):
        figure_g1([(1, 6)], 5)


def test_weight_function_figure_is_the_closed_form_over_0_to_1_2_rc():
    ax = figure_weight_function(RC, C0, H).axes[0]
    ln = [ln for ln in ax.get_lines() if ln.get_gid() == "f"][0]
    z, f = ln.get_xdata(), ln.get_ydata()
    assert z[0] == 0.0 and z[-1] == pytest.approx(1.2 * RC)
    np.testing.assert_allclose(f, 1.0 / (1.0 + np.exp(C0 * z / RC - H)), rtol=1e-12)
    # docs/model.md §6 landmarks: f(0.6 R_c) = 0.5, f(R_c) ~ 0.0025, f(0) ~ 1
    assert weight_function(0.6 * RC, RC, C0, H) == pytest.approx(0.5)
    assert weight_function(RC, RC, C0, H) == pytest.approx(1 / (1 + math.exp(6)))
    assert weight_function(0.0, RC, C0, H) == pytest.approx(1 / (1 + math.exp(-9)))
    assert weight_function(1e7, RC, C0, H) == 0.0  # no overflow warning: expit form


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR" and data[-8:-4] == b"IEND"
    return struct.unpack(">II", data[16:24]), len(data)


def test_make_figures_writes_valid_non_trivial_pngs(tmp_path):
    t, X, d, w = record(T=120)
    files = make_figures(tmp_path, t, X, *pair_data(d, w), g1_edges=G1, comm_radius_m=RC, c0=C0, h=H,
                         z_min_m=ZMIN, phase_times_s={"tight": 30.0})
    assert [p.name for p in files] == list(FIGURE_FILES)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FIGURE_FILES)  # no temp files left
    for p in files:
        (width, height), nbytes = png_size(p)
        assert width > 300 and height > 300 and nbytes > 10_000
        # Non-trivial: data were drawn. Axes, ticks, text and grid are grey; only the data
        # (and the R_c / z_min marks) are coloured, so an empty figure has ~0 coloured pixels.
        img = mpimg.imread(p)[..., :3]
        coloured = (img.max(axis=-1) - img.min(axis=-1)) > 0.25
        assert coloured.mean() > 5e-4, p.name


def test_an_empty_figure_fails_the_coloured_pixel_check(tmp_path):
    # The check above discriminates: an axes without data has no coloured pixels.
    from matplotlib.figure import Figure

    from assembly.figures import save_figure

    fig = Figure(figsize=(6, 4), dpi=110)
    ax = fig.add_subplot()
    ax.grid(True)
    ax.set_title("empty")
    img = mpimg.imread(save_figure(fig, tmp_path / "empty.png"))[..., :3]
    assert ((img.max(axis=-1) - img.min(axis=-1)) > 0.25).mean() < 1e-5


def test_build_figures_returns_one_figure_per_file():
    t, X, d, w = record(T=50)
    figs = build_figures(t, X, *pair_data(d, w), g1_edges=G1, comm_radius_m=RC, c0=C0, h=H, z_min_m=ZMIN)
    assert list(figs) == list(FIGURE_FILES)
    assert len(figs["fig5e_states.png"].axes) == 5


def test_bad_shapes_are_value_errors():
    t, X, d, w = record(T=20)
    with pytest.raises(ValueError, match="X"):
        figure_plan(t[:-1], X)
    with pytest.raises(ValueError, match="distance"):
        pairs, dd, ww = pair_data(d, w)
        figure_topology(t, pairs, dd[:, :2], ww, RC, ZMIN)


def test_the_states_figures_phase_labels_stay_clear_of_the_legend():
    """A phase label near the end of the run ("complete") once sat under the legend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    t, X, _, _ = record()
    phases = {"accompanying": 0.3 * t[-1], "tight": 0.6 * t[-1], "complete": 0.97 * t[-1]}
    fig = figure_states(t, X, phases)
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    legend = fig.axes[0].get_legend().get_window_extent(r)
    labels = [a.get_window_extent(r) for a in fig.axes[0].texts]
    assert len(labels) == 3
    assert not any(legend.overlaps(b) for b in labels)
