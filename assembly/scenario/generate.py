"""Scenario files for any fleet size: start layouts around the assembly geometry, sized for N.

:func:`generate` writes a commented, valid scenario (TOML text) for N aircraft:

* start positions on a layout, at least :data:`MIN_START_SPACING_M` apart, within a bounded
  spread of the formation:
  - ``paper_like``: as Table 1, about three fifths of the fleet behind the formation heading
    for it, the rest ahead of it flying back past it;
  - ``ring``: on a circle round M0, each heading roughly at M0;
  - ``random``: uniform in an annulus round M0, random headings;
* headings and speeds inside the envelope (speeds in [V_min + 5, V_max - 5] m/s, altitudes
  within +-``altitude_spread_m`` of the formation's); no two starts on straight lines come
  within ``start_clearance_m`` sooner than ``start_conflict_horizon_s`` (the later aircraft's
  heading is drawn again from a stream of its own);
* the assembly geometry sized for N: the formation shape (``v`` by default), the track, the
  start distance (the formation's extent plus ``clearance_m``) and the duration (the longest
  straight line to a point at V_min, plus the compression time the scenario's defaults give
  for N (docs/model.md §9.4) and the settle, convergence and completion times, with a margin).

Everything not written keeps the documented defaults (docs/scenario_keys.md). The same
arguments and seed give the same text.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import tomli_w

from assembly.consensus import compression_time_s
from assembly.formation import assembly_points
from assembly.scenario import Formation, GuidanceParams
from assembly.shapes import SHAPES, formation_offsets
from simbase.angles import wrap_pi_scalar

__all__ = ["LAYOUTS", "PAPER_G1_MAX_N", "LARGE_FLEET_G1", "GeneratorParams", "generate"]

LAYOUTS = ("paper_like", "ring", "random")
PAPER_G1_MAX_N = 6  # up to this many aircraft the default G1 is the paper's ring
LARGE_FLEET_G1 = "nearest:2+hub"  # the default G1 beyond (docs/results.md "Fleet size")
MIN_START_SPACING_M = 600.0  # four times the default collision radius z_min = 150 m
SETTLE_AND_FORM_S = 330.0  # after the last arrival, besides the compression: settling, convergence, hold
_MAX_DRAWS = 20000


@dataclass(frozen=True)
class GeneratorParams:
    """Knobs of :func:`generate` (all choices of the generator; the scenario states the result)."""

    altitude_m: float = 3000.0  # the formation's altitude (the paper's), m
    altitude_spread_m: float = 150.0  # start altitudes within +- this, m
    clearance_m: float = 8000.0  # start distance beyond the formation's extent, m
    spread_m: float = 6000.0  # radial spread of the starts, m
    loose_spacing_m: float = 1500.0 * math.sqrt(2.0)  # the paper's loose V (1500 m steps)
    tight_spacing_m: float = 650.0 * math.sqrt(2.0)  # the paper's tight V (650 m steps)
    tight_vertical_step_m: float = 100.0
    V_min_mps: float = 130.0
    V_max_mps: float = 170.0
    start_clearance_m: float = 300.0  # no two starts on straight lines come closer than this (2 z_min), m
    start_conflict_horizon_s: float = 12.0  # ... sooner than this (twice the loader's default 6 s), s


def _behind(k: int, n: int) -> bool:
    """paper_like: aircraft k (0-based) starts behind the formation (the first 3/5 of the fleet)."""
    return k < math.ceil(0.6 * n)


def _heading(rng, layout: str, k: int, n: int, xy, m0) -> float:
    """A start heading of the layout (rad): at M0 +-30 deg (ring), any (random), north or south +-60 deg."""
    if layout == "ring":
        return math.atan2(m0[1] - xy[1], m0[0] - xy[0]) + rng.uniform(-math.pi / 6, math.pi / 6)
    if layout == "random":
        return rng.uniform(-math.pi, math.pi)
    return rng.uniform(-math.pi / 3, math.pi / 3) + (0.0 if _behind(k, n) else math.pi)


def _first_start_conflict(pos, yaw, speed, horizon_s: float, distance_m: float):
    """The first pair (i < j) whose level straight-line motions at the start come within ``distance_m``
    sooner than ``horizon_s``, or None (the rule the scenario loader applies with z_min and
    ``[aircraft] start_conflict_horizon_s``)."""
    n = len(yaw)
    v = np.stack([speed * np.cos(yaw), speed * np.sin(yaw)], axis=1)
    r = pos[None, :, :2] - pos[:, None, :2]
    dv = v[None, :, :] - v[:, None, :]
    vv = np.einsum("ijk,ijk->ij", dv, dv)
    tc = np.clip(-np.einsum("ijk,ijk->ij", r, dv) / np.where(vv > 0.0, vv, 1.0), 0.0, horizon_s)
    dc = np.hypot(*(r + dv * tc[..., None]).transpose(2, 0, 1)) + np.eye(n) * 1e18
    bad = np.argwhere(np.triu(dc < distance_m, 1))
    return None if bad.size == 0 else (int(bad[0, 0]), int(bad[0, 1]))


def _separate_starts(rng, layout, m0, pos, yaw, speed, p: GeneratorParams):
    """Redraw the heading of the later aircraft of each pair in conflict at the start (from ``rng``,
    a stream of its own, so that conflict-free draws are unchanged)."""
    n = len(yaw)
    for _ in range(_MAX_DRAWS):
        pair = _first_start_conflict(pos, yaw, speed, p.start_conflict_horizon_s, p.start_clearance_m)
        if pair is None:
            return yaw
        j = pair[1]
        yaw[j] = wrap_pi_scalar(_heading(rng, layout, j, n, pos[j, :2], m0))
    raise ValueError(f"generate: could not draw start headings free of conflicts on the {layout!r} layout")


def _starts(rng, n, layout, m0, extent_m, p: GeneratorParams):
    """(N, 3) positions and (N,) headings of the layout, spaced by MIN_START_SPACING_M."""
    pos = np.empty((n, 3))
    yaw = np.empty(n)
    r0 = extent_m + p.clearance_m
    k = 0
    for _ in range(_MAX_DRAWS):
        if k == n:
            break
        if layout == "ring":
            a = 2.0 * math.pi * (k + rng.uniform(-0.3, 0.3)) / n
            r = r0 + rng.uniform(0.0, 0.3 * p.spread_m)
            xy = m0[:2] + r * np.array([math.cos(a), math.sin(a)])
        elif layout == "random":
            a = rng.uniform(-math.pi, math.pi)
            r = r0 + rng.uniform(0.0, p.spread_m)
            xy = m0[:2] + r * np.array([math.cos(a), math.sin(a)])
        else:  # paper_like: 3/5 behind (south of) the formation heading north, the rest ahead flying south
            x = m0[0] + (-1.0 if _behind(k, n) else 1.0) * (r0 + rng.uniform(0.0, p.spread_m))
            y = m0[1] + rng.uniform(-1.0, 1.0) * (0.5 * extent_m + p.spread_m)
            xy = np.array([x, y])
        head = _heading(rng, layout, k, n, xy, m0)
        h = p.altitude_m + rng.uniform(-p.altitude_spread_m, p.altitude_spread_m)
        cand = np.array([xy[0], xy[1], h])
        if k and np.min(np.linalg.norm(pos[:k] - cand, axis=1)) < MIN_START_SPACING_M:
            continue
        pos[k], yaw[k] = cand, wrap_pi_scalar(head)
        k += 1
    if k < n:
        raise ValueError(f"generate: could not place {n} aircraft {MIN_START_SPACING_M:g} m apart on the "
                         f"{layout!r} layout")
    return pos, yaw


def _toml(value) -> str:
    """One TOML value; a list of numbers on one line."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def generate(n: int, layout: str = "paper_like", formation: str = "v", seed: int = 0,
             g1: str | None = None, params: GeneratorParams = GeneratorParams()) -> str:
    """A scenario file (TOML text) for ``n`` aircraft.

    Parameters
    ----------
    n : int, 2..200
    layout : one of :data:`LAYOUTS`
    formation : one of ``assembly.shapes.SHAPES``
    seed : int >= 0, the draws of the layout (and the scenario's own seed)
    g1 : str, optional, the G1 generator; default "paper" up to 6 aircraft, else "nearest:2+hub"
    params : GeneratorParams

    Returns
    -------
    str, the file's text (it loads with :func:`assembly.scenario.load_scenario`)
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= 200:
        raise ValueError(f"generate: n = {n!r}; expected 2 to 200 aircraft")
    if layout not in LAYOUTS:
        raise ValueError(f"generate: layout = {layout!r}; expected one of {', '.join(LAYOUTS)}")
    if formation not in SHAPES:
        raise ValueError(f"generate: formation = {formation!r}; expected one of {', '.join(SHAPES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"generate: seed = {seed!r}; expected an integer >= 0")
    n = int(n)
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(n, LAYOUTS.index(layout))))
    m0 = np.array([0.0, 0.0, params.altitude_m])
    loose = formation_offsets(formation, n, params.loose_spacing_m)
    pts = assembly_points(m0, loose, 0.0, n)
    extent = float(np.max(np.linalg.norm(pts[:, :2] - m0[:2], axis=1)))
    pos, yaw = _starts(rng, n, layout, m0, extent, params)
    speed = rng.uniform(params.V_min_mps + 5.0, params.V_max_mps - 5.0, n)
    separate_rng = np.random.default_rng(np.random.SeedSequence(int(seed),
                                                                spawn_key=(n, LAYOUTS.index(layout), 1)))
    yaw = _separate_starts(separate_rng, layout, m0, pos, yaw, speed, params)
    far = float(np.max(np.linalg.norm(pos[:, None, :2] - pts[None, :, :2], axis=-1)))
    # G1: the paper's ring up to 6; beyond, the 2 nearest tight slots and aircraft 1's broadcast,
    # which keeps lambda_2 of G1 at ~1 for any N (docs/model.md §9.3, assembly.graphs)
    g1 = g1 or ("paper" if n <= PAPER_G1_MAX_N else LARGE_FLEET_G1)
    tight = formation_offsets(formation, n, params.tight_spacing_m, params.tight_vertical_step_m)
    f, gd = Formation(), GuidanceParams()  # the defaults the file keeps
    t_c = compression_time_s(
        loose, tight, f.compression_time_s, params.V_min_mps, params.V_max_mps,
        gd.heading_deviation_limit_rad, gd.pitch_deviation_limit_rad, f.compression_speed_fraction)
    # the longest straight line at V_min, its Dubins detour (x1.5), the compression, then settle,
    # convergence, hold
    duration = math.ceil((1.5 * far / params.V_min_mps + t_c + SETTLE_AND_FORM_S) / 50.0) * 50.0
    d = np.linalg.norm(tight[:, None] - tight[None], axis=-1) + np.eye(n) * 1e18
    z_max = min(900.0, 0.98 * float(d.min()))
    rows = ",\n".join("  " + _toml([round(float(v), 1) for v in p]) for p in pos)
    lines = [
        f"# Generated by python -m assembly.scenario generate --n {n} --layout {layout} "
        f"--formation {formation} --seed {seed}",
        "# Every key not written here keeps its documented default (docs/scenario_keys.md).",
        "",
        "[scenario]",
        f'name = "generated_{layout}_{formation}_n{n}_s{seed}"',
        f'description = "{n} aircraft, {layout} start, {formation} formation (generated, seed {seed})"',
        f"duration_s = {duration:.1f}   # the longest line to a point at V_min (x1.5 for the Dubins detour), "
        f"the compression ({t_c:.0f} s) and SETTLE_AND_FORM_S = {SETTLE_AND_FORM_S:.0f} s "
        "to settle and converge, rounded up to 50 s",
        f"seed = {int(seed)}",
        "",
        "[aircraft]          # the state when the assembly command is confirmed",
        "position_m = [",
        rows + ",",
        "]",
        f"yaw_deg = {_toml([round(math.degrees(float(a)), 2) for a in yaw])}",
        f"speed_mps = {_toml([round(float(v), 2) for v in speed])}",
        "",
        "[speeds]",
        f"V_min_mps = {params.V_min_mps:.1f}",
        f"V_max_mps = {params.V_max_mps:.1f}",
        "",
        "[formation]         # generated shapes; the formation flies north from M0",
        f"reference_point_m = {_toml([float(v) for v in m0])}",
        f'shape = "{formation}"',
        f"loose_spacing_m = {params.loose_spacing_m:.3f}   "
        "# nearest-neighbour spacing (the paper's 1500 m steps)",
        f"tight_spacing_m = {params.tight_spacing_m:.3f}    # (the paper's 650 m steps)",
        f"tight_vertical_step_m = {params.tight_vertical_step_m:.1f}",
        "",
        "[topology]",
        f'g1_edges = "{g1}"   # strongly connected for every N; "+hub": aircraft 1 broadcasts to all, which '
        "keeps lambda_2 at ~1 (assembly.graphs)",
        "",
        "[apf]",
        f"z_max_m = {z_max:.1f}   "
        f"# below the tight formation's nearest spacing ({float(d.min()):.1f} m) and R_c",
        "",
        "[inner_loop]",
        "bank_limit_deg = 40.0   # the path follower may ask 36.6 deg to fly 150 m/s Dubins arcs at 170 m/s",
        "",
    ]
    return "\n".join(lines)
