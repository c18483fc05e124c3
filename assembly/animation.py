"""The assembly as a moving picture: a finished run rendered into an animated GIF (or MP4).

:func:`animate_run` reads a run folder written by ``python -m assembly.run``
(docs/outputs.md: ``trajectory.csv``, ``topology.csv``, ``events.csv`` and, if present,
``summary.json``) and draws one frame every ``frame_step_s`` of simulated time:

* **plan view** (east horizontal, north vertical, km, equal aspect): each aircraft's recent
  track as a trail fading out over ``trail_s``, in the aircraft's colour of Figure 5, and its
  present position as a marker coloured by its phase (:data:`PHASE_COLORS`, the names of the
  ``phase`` column), labelled U1..UN;
* **the variable topology** (``topology.csv``, ``A[i,j]``: the weight with which i uses j's
  information, Section 3.1 and docs/outputs.md): a G2 link i-j is drawn while its G2 weight
  (the larger of the two directions' weights that are not G1 edges, f(z)) exceeds the link
  threshold, in black, its width and opacity growing with the weight. The threshold
  (:func:`link_threshold`) is the run's ``[outputs] link_event_weight``, the weight at which
  the ``link_made`` / ``link_lost`` events are written, else :data:`DEFAULT_LINK_WEIGHT`, so a
  link appears and vanishes with those events. The pairs with a G1 edge (weight 1) are drawn
  thin, dashed and grey;
* **altitude against time** up to the present, a cursor at the present time;
* **a clock** (simulated time) and **the fleet phase** (the newest ``fleet_phase`` event of
  ``events.csv``; STANDBY before the first);
* **lost aircraft**: a black X where each aircraft was lost (its last finite position at or
  before its ``aircraft_lost`` event, :mod:`assembly.loss`), from that time on, in both panels;
  an aircraft removed from the simulation has NaN rows and is no longer drawn.

Frames are taken at whole record steps (10 Hz by default): every ``k``-th record step from the
first, ``k = round(frame_step_s / dt)`` (at least 1), and the last record step as a final frame
when it is not already one (:func:`frame_indices`). The default frame step is the record's span
divided by :data:`TARGET_FRAMES`, so that the paper's 450 s run gives 226 frames at 2 s.

The figure is matplotlib's object interface (no pyplot, no display: the Agg renderer); what
does not change between frames (the legend, the altitude axes) is drawn once, as an image. The
frames are written by :class:`matplotlib.animation.PillowWriter` (GIF; every frame mapped onto
one palette of the drawn colours) or :class:`matplotlib.animation.FFMpegWriter` (MP4, when
ffmpeg is installed), and the file is
written to a temporary name and renamed into place (:mod:`simbase.files`): an interrupted
rendering leaves no half file. Nothing here imports matplotlib at module level.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = [
    "DEFAULT_LINK_WEIGHT", "TARGET_FRAMES", "MAX_FRAMES", "MAX_FPS", "PHASE_COLORS", "LOST_EVENT",
    "FLEET_PHASE_EVENT", "AnimationError", "RunRecord", "AnimationResult", "read_run", "link_threshold",
    "frame_indices", "check_output_path", "animate_run", "describe_result",
]

DEFAULT_LINK_WEIGHT = 0.5  # = the default of [outputs] link_event_weight (docs/scenario_keys.md)
TARGET_FRAMES = 225  # default frame step: the record's span / this (450 s -> 2 s, 226 frames)
MAX_FRAMES = 1500  # more frames than this is refused (every frame is held in memory until written:
#   230 kB each at the default size)
MAX_FPS = 50.0  # a GIF frame lasts a whole number of hundredths of a second, and at least 2 (browsers
#   slow shorter frames down)
# Marker colours by phase (the names of trajectory.csv's ``phase`` column, docs/outputs.md):
# a light-to-dark progression through the mission, then the two phases of a loss.
PHASE_COLORS: dict[str, str] = {
    "STANDBY": "#bdbdbd",
    "POINT_ASSEMBLY": "#fde725",
    "HOLDING": "#7ad151",
    "ACCOMPANYING": "#22a884",
    "TIGHT": "#2a788e",
    "COMPLETE": "#440154",
    "LEFT_FORMATION": "#f781bf",
    "REMOVED": "#000000",  # never drawn: a removed aircraft has NaN positions
}
_OTHER_PHASE_COLOR = "#ff7f00"  # a phase name not listed above
# always in the legend (the phases of a run without a loss, assembly.phases.Phase)
_MISSION_PHASES = ("STANDBY", "POINT_ASSEMBLY", "HOLDING", "ACCOMPANYING", "TIGHT", "COMPLETE")
LOST_EVENT = "aircraft_lost"  # written by assembly.loss at the fault (docs/outputs.md, events.csv)
FLEET_PHASE_EVENT = "fleet_phase"  # the fleet's phase changes (aircraft 0, detail: the phase name)
_FIRST_PHASE = "STANDBY"
_AIRCRAFT_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                    "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")  # as assembly.figures
_TIME_TOL_S = 1e-6  # two recorded times closer than this are the same step
_NEEDED = {"trajectory.csv": ("t", "aircraft", "phase", "x", "y", "h"),
           "topology.csv": ("t", "i", "j", "weight", "in_g1"),
           "events.csv": ("t", "aircraft", "event", "detail")}


class AnimationError(ValueError):
    """A run folder, file or parameter the animation cannot use (the message is one line naming
    the file or parameter, the value and what was expected)."""


@dataclass(frozen=True)
class RunRecord:
    """What the animation reads of a run folder (:func:`read_run`).

    Attributes
    ----------
    run_dir : Path
    t_s : (T,) float array, s
        The recorded times (one per guidance step), increasing.
    dt_s : float, s
        The record's step (the median step).
    north_m, east_m, h_m : (T, N) float arrays, m
        Positions x (north), y (east) and h (up) of aircraft 1..N; NaN once removed.
    phase : (T, N) object array of str
        Each aircraft's phase by name.
    topo_k : (M,) int array
        Record step of each topology row.
    topo_i, topo_j : (M,) int arrays
        The 1-based aircraft of each row.
    topo_weight : (M,) float array
        ``A[i, j]``.
    topo_g1 : (M,) bool array
        The row is a G1 edge.
    events : list of (t s, aircraft, event, detail)
    summary : dict
        ``summary.json`` ({} when the folder has none).
    """

    run_dir: Path
    t_s: np.ndarray
    dt_s: float
    north_m: np.ndarray
    east_m: np.ndarray
    h_m: np.ndarray
    phase: np.ndarray
    topo_k: np.ndarray
    topo_i: np.ndarray
    topo_j: np.ndarray
    topo_weight: np.ndarray
    topo_g1: np.ndarray
    events: list
    summary: dict

    @property
    def n(self) -> int:
        """Number of aircraft."""
        return int(self.north_m.shape[1])

    def losses(self) -> list[tuple[int, float, float, float, float]]:
        """The lost aircraft: ``[(aircraft 1-based, t_s, north m, east m, h m)]``, one per
        ``aircraft_lost`` event, at the aircraft's last finite position at or before that time
        (its first finite one if it has none before)."""
        out, seen = [], set()
        for t, a, ev, _ in self.events:
            if ev != LOST_EVENT or not 1 <= a <= self.n or a in seen:
                continue
            seen.add(a)
            P = np.stack([self.north_m[:, a - 1], self.east_m[:, a - 1], self.h_m[:, a - 1]], axis=1)
            ok = np.flatnonzero(np.all(np.isfinite(P), axis=1))
            if not ok.size:
                continue
            before = ok[self.t_s[ok] <= t + _TIME_TOL_S]
            k = int(before[-1]) if before.size else int(ok[0])
            out.append((int(a), float(t), float(P[k, 0]), float(P[k, 1]), float(P[k, 2])))
        return out

    def fleet_phase_at(self, t_s: float) -> str:
        """The fleet's phase at ``t_s``: the detail of the newest ``fleet_phase`` event at or
        before it, STANDBY before the first.

        Parameters
        ----------
        t_s : float, s
        """
        phase = _FIRST_PHASE
        for t, _, ev, detail in self.events:
            if ev == FLEET_PHASE_EVENT and t <= t_s + _TIME_TOL_S and detail:
                phase = detail
        return phase


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate_run` wrote and drew.

    Attributes
    ----------
    path : Path
        The file written.
    n_frames : int
    frame_indices : tuple of int
        The record step of each frame.
    frame_times_s : tuple of float, s
        The simulated time of each frame (the first is the record's first time, 0 s for a run).
    frame_step_s : float, s
        The frame step used (a whole number of record steps).
    fps : float
        Frames per second of the file.
    link_weight : float
        The link threshold.
    link_weight_source : str
        Where the threshold came from (see :func:`link_threshold`).
    clock_texts, fleet_phases : tuple of str
        The clock and the fleet phase as drawn on each frame.
    links : tuple of tuple of str
        Per frame, the G2 links drawn (G2 weight above the threshold), ``"i-j"`` with i < j.
    g1_links : tuple of tuple of str
        Per frame, the pairs with a G1 edge drawn (``show_g1``).
    lost_markers : tuple of tuple of (int, float, float)
        Per frame, the lost-aircraft markers drawn inside the plan view: (aircraft, east m,
        north m).
    lost_marker_pixels : tuple of tuple of (int, float, float)
        The same markers in image pixels: (aircraft, column, row from the top).
    image_size_px : (int, int)
        Width and height of a frame.
    """

    path: Path
    n_frames: int
    frame_indices: tuple
    frame_times_s: tuple
    frame_step_s: float
    fps: float
    link_weight: float
    link_weight_source: str
    clock_texts: tuple
    fleet_phases: tuple
    links: tuple
    g1_links: tuple
    lost_markers: tuple
    lost_marker_pixels: tuple
    image_size_px: tuple = field(default=(0, 0))


# ---------------------------------------------------------------------------- reading
def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _read_csv(path: Path):
    """A CSV file of the run as a DataFrame of strings-or-numbers, its needed columns checked."""
    import pandas as pd

    if not path.is_file():
        what = "is not a file" if path.exists() else "not found"
        raise AnimationError(f"{path}: {what}; expected the {path.name} of a run written by "
                             f"python -m assembly.run (docs/outputs.md)")
    try:
        df = pd.read_csv(path, keep_default_na=True, dtype={"phase": str, "event": str, "detail": str})
    except pd.errors.EmptyDataError:
        raise AnimationError(f"{path}: empty; expected a header line with the columns "
                             f"{', '.join(_NEEDED[path.name])}") from None
    except (UnicodeDecodeError, pd.errors.ParserError, ValueError, OSError) as exc:
        raise AnimationError(f"{path}: cannot be read as CSV ({_one_line(exc)}); expected the "
                             f"{path.name} of a run written by python -m assembly.run") from None
    missing = [c for c in _NEEDED[path.name] if c not in df.columns]
    if missing:
        raise AnimationError(f"{path}: no column {missing[0]!r}; expected the columns "
                             f"{', '.join(_NEEDED[path.name])} (docs/outputs.md)")
    return df


def _numbers(df, path: Path, column: str, finite: bool, integer: bool = False) -> np.ndarray:
    """Column ``column`` as floats; a value that is not a number is named with its data row."""
    import pandas as pd

    raw = df[column]
    num = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = np.isnan(num) & raw.notna().to_numpy()  # text that is not a number ("nan" is read as NaN)
    if finite:
        bad |= ~np.isfinite(num)
    if integer:
        bad |= np.isfinite(num) & (num != np.round(num))
    if bad.any():
        k = int(np.argmax(bad))
        expected = "an integer" if integer else ("a finite number" if finite else "a number")
        raise AnimationError(f"{path}: data row {k + 1}, column {column} = {raw.iloc[k]!r}; "
                             f"expected {expected}")
    return num


def read_run(run_dir) -> RunRecord:
    """Read what the animation needs of a run folder.

    Parameters
    ----------
    run_dir : path-like
        A folder written by ``python -m assembly.run`` (or ``assembly.run_mission(out_dir=...)``).

    Returns
    -------
    RunRecord

    Raises
    ------
    AnimationError
        A missing folder or file, a file that is not the CSV of the output contract (a missing
        column, text where a number belongs, rows that are not one per aircraft per step), or
        a ``summary.json`` that is not JSON. The message is one line naming the file.
    """
    run = Path(run_dir)
    if not run.is_dir():
        what = "is not a folder" if run.exists() else "no such folder"
        raise AnimationError(f"{run}: {what}; expected a run folder written by python -m assembly.run")
    path = run / "trajectory.csv"
    df = _read_csv(path)
    if len(df) == 0:
        raise AnimationError(f"{path}: no data rows; expected one row per aircraft per guidance step")
    t = _numbers(df, path, "t", finite=True)
    ac = _numbers(df, path, "aircraft", finite=True, integer=True).astype(np.int64)
    if ac.min() < 1:
        k = int(np.argmin(ac))
        raise AnimationError(f"{path}: data row {k + 1}, column aircraft = {ac[k]}; expected 1..N")
    pos = {c: _numbers(df, path, c, finite=False) for c in ("x", "y", "h")}
    n = int(ac.max())
    times = np.unique(t)
    T = times.size
    if len(df) != T * n:
        raise AnimationError(f"{path}: {len(df)} data rows for {T} times and {n} aircraft; expected one "
                             f"row per aircraft per guidance step ({T * n} rows)")
    k = np.searchsorted(times, t)
    cell = k * n + (ac - 1)
    if np.unique(cell).size != cell.size:
        dup = np.flatnonzero(np.bincount(cell) > 1)[0]
        raise AnimationError(f"{path}: aircraft {dup % n + 1} appears twice at t = {times[dup // n]:g} s; "
                             "expected one row per aircraft per guidance step")
    grid = {}
    for c, v in pos.items():
        a = np.full(T * n, np.nan)
        a[cell] = v
        grid[c] = a.reshape(T, n)
    if not (np.isfinite(grid["x"]) & np.isfinite(grid["y"]) & np.isfinite(grid["h"])).any():
        raise AnimationError(f"{path}: no finite position (x, y, h) in any row; expected at least one")
    ph = np.empty(T * n, dtype=object)
    ph[cell] = df["phase"].fillna("").astype(str).to_numpy()
    dt = float(np.median(np.diff(times))) if T > 1 else 1.0
    tk, ti, tj, tw, tg = _read_topology(run / "topology.csv", times, n)
    events = _read_events(run / "events.csv")
    summary = _read_summary(run / "summary.json")
    return RunRecord(run_dir=run, t_s=times, dt_s=dt, north_m=grid["x"], east_m=grid["y"], h_m=grid["h"],
                     phase=ph.reshape(T, n), topo_k=tk, topo_i=ti, topo_j=tj, topo_weight=tw, topo_g1=tg,
                     events=events, summary=summary)


def _read_topology(path: Path, times: np.ndarray, n: int):
    df = _read_csv(path)
    t = _numbers(df, path, "t", finite=True)
    i = _numbers(df, path, "i", finite=True, integer=True).astype(np.int64)
    j = _numbers(df, path, "j", finite=True, integer=True).astype(np.int64)
    w = _numbers(df, path, "weight", finite=False)
    g = _numbers(df, path, "in_g1", finite=True, integer=True) != 0
    bad = (i < 1) | (i > n) | (j < 1) | (j > n)
    if bad.any():
        r = int(np.argmax(bad))
        raise AnimationError(f"{path}: data row {r + 1}, pair ({i[r]}, {j[r]}); expected aircraft in 1..{n} "
                             "(the aircraft of trajectory.csv)")
    k = np.clip(np.searchsorted(times, t - _TIME_TOL_S), 0, max(times.size - 1, 0))
    off = np.abs(times[k] - t) > _TIME_TOL_S if times.size else np.ones(t.shape, bool)
    if off.any():
        r = int(np.argmax(off))
        raise AnimationError(f"{path}: data row {r + 1}, t = {t[r]:g} s is not a time of trajectory.csv; "
                             "expected the topology of the same run")
    return k.astype(np.int64), i, j, w, g


def _read_events(path: Path) -> list:
    df = _read_csv(path)
    t = _numbers(df, path, "t", finite=True)
    a = _numbers(df, path, "aircraft", finite=True, integer=True).astype(np.int64)
    ev = df["event"].fillna("").astype(str).tolist()
    detail = df["detail"].fillna("").astype(str).tolist()
    return [(float(x), int(y), e, d) for x, y, e, d in zip(t, a, ev, detail)]


def _read_summary(path: Path) -> dict:
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise AnimationError(f"{path}: not readable as JSON ({_one_line(exc)}); expected the summary.json "
                             "of a run (or no such file)") from None
    if not isinstance(data, dict):
        raise AnimationError(f"{path}: a JSON {type(data).__name__}; expected an object")
    return data


# ---------------------------------------------------------------------------- choices
def link_threshold(summary: dict, link_weight: float | None = None) -> tuple[float, str]:
    """The weight above which a link is drawn, and where it came from.

    Parameters
    ----------
    summary : dict
        The run's ``summary.json``.
    link_weight : float, optional
        Given by the caller (``python -m assembly.run --animate`` passes the scenario's
        ``[outputs] link_event_weight``): used as it is.

    Returns
    -------
    (weight, source)
        In order: ``link_weight`` ("argument"); a ``link_event_weight`` key of the summary,
        at its top level or under ``outputs`` ("summary.json"); the ``[outputs]
        link_event_weight`` of the scenario the summary names, when that name is a scenario
        of ``data/scenarios`` ("scenario NAME"; a run flown with ``--set
        outputs.link_event_weight=...`` is not seen this way: pass ``link_weight``); else
        :data:`DEFAULT_LINK_WEIGHT` ("default").

    Raises
    ------
    AnimationError
        ``link_weight`` not in (0, 1).
    """
    if link_weight is not None:
        w = float(link_weight)
        if not (math.isfinite(w) and 0.0 < w < 1.0):
            raise AnimationError(f"link_weight = {link_weight!r}; expected a weight in (0, 1)")
        return w, "argument"
    for where in (summary, summary.get("outputs") if isinstance(summary.get("outputs"), dict) else {}):
        v = where.get("link_event_weight")
        if isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 < v < 1.0:
            return float(v), "summary.json"
    name = summary.get("scenario")
    if isinstance(name, str) and name and Path(name).name == name:
        from assembly.scenario import SCENARIO_DIR, ScenarioError, load_scenario

        if (SCENARIO_DIR / f"{name}.toml").is_file():
            try:
                return float(load_scenario(name).outputs.link_event_weight), f"scenario {name}"
            except ScenarioError:
                pass
    return DEFAULT_LINK_WEIGHT, "default"


def frame_indices(n_steps: int, step: int) -> list[int]:
    """The record steps drawn: every ``step``-th from 0, and the last when it is not one of them.

    Parameters
    ----------
    n_steps : int
        Number of recorded steps T (>= 1).
    step : int
        Record steps between frames (>= 1).

    Returns
    -------
    list of int
        ``ceil(T / step)`` indices, plus one when ``(T - 1) % step != 0``.
    """
    if n_steps < 1 or step < 1:
        raise AnimationError(f"frame_indices: n_steps = {n_steps}, step = {step}; expected both >= 1")
    idx = list(range(0, n_steps, step))
    if idx[-1] != n_steps - 1:
        idx.append(n_steps - 1)
    return idx


def check_output_path(out) -> tuple[Path, str]:
    """The output file and its writer ("pillow" for .gif, "ffmpeg" for .mp4), checked before drawing.

    Parameters
    ----------
    out : path-like
        Ends in ``.gif`` or ``.mp4``; its folder must exist.

    Returns
    -------
    (Path, writer name)

    Raises
    ------
    AnimationError
        Another suffix, a missing folder, an existing folder of that name, or ``.mp4`` without
        ffmpeg (matplotlib's :class:`~matplotlib.animation.FFMpegWriter` not available).
    """
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise AnimationError(f"{path}: suffix {path.suffix or '(none)'!r}; "
                             "expected .gif (or .mp4 with ffmpeg)")
    if path.is_dir():
        raise AnimationError(f"{path}: is an existing folder; expected a file name ending in {suffix}")
    if not path.parent.is_dir():
        raise AnimationError(f"{path}: the folder {path.parent} does not exist; expected an existing folder")
    if suffix == ".gif":
        return path, "pillow"
    from matplotlib.animation import FFMpegWriter

    if not FFMpegWriter.isAvailable():
        raise AnimationError(f"{path}: an MP4 needs ffmpeg (matplotlib's FFMpegWriter), which is not "
                             "installed; expected a .gif path, or install ffmpeg")
    return path, "ffmpeg"


def _check_number(name: str, value, lo: float, hi: float, lo_open: bool = True) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not math.isfinite(v) or v > hi or (v <= lo if lo_open else v < lo):
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise AnimationError(f"{name} = {value!r}; expected a number in {rng}")
    return v


# ---------------------------------------------------------------------------- drawing
def _aircraft_color(i: int, n: int):
    if n <= len(_AIRCRAFT_COLORS):
        return _AIRCRAFT_COLORS[i % len(_AIRCRAFT_COLORS)]
    from matplotlib import colormaps

    return colormaps["turbo"](0.05 + 0.9 * i / (n - 1))


def _moving_average(a: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` samples (edges padded with the end values)."""
    if width <= 1 or a.size < 2:
        return a
    half = width // 2
    p = np.concatenate([np.full(half, a[0]), a, np.full(half, a[-1])])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.convolve(p, kernel, mode="valid")


def _view_limits(rec: RunRecord, frames: Sequence[int], view: str, aspect: float, margin_m: float,
                 min_span_m: float, smoothing_frames: int, lost: Sequence = (), lost_view_s: float = 0.0
                 ) -> np.ndarray:
    """(F, 4) plan-view limits (east min, east max, north min, north max) in m, of height/width
    ``aspect`` (so that the axes keep an equal aspect); the followed view also holds each lost
    aircraft's marker (``lost``: :meth:`RunRecord.losses`) for ``lost_view_s`` after its loss."""
    E, N = rec.east_m, rec.north_m
    if view == "fixed":
        e0, e1 = np.nanmin(E), np.nanmax(E)
        n0, n1 = np.nanmin(N), np.nanmax(N)
        ce, cn = 0.5 * (e0 + e1), 0.5 * (n0 + n1)
        he = np.full(len(frames), 0.5 * (e1 - e0) + margin_m)
        hn = np.full(len(frames), 0.5 * (n1 - n0) + margin_m)
        ce, cn = np.full(len(frames), ce), np.full(len(frames), cn)
    else:  # follow the fleet: its bounding box, smoothed over a few frames
        ce, cn, he, hn = (np.empty(len(frames)) for _ in range(4))
        last = (0.0, 0.0, 0.0, 0.0)
        for f, k in enumerate(frames):
            ok = np.isfinite(E[k]) & np.isfinite(N[k])
            held = [(e, n) for _, tl, n, e, _ in lost if tl <= rec.t_s[k] <= tl + lost_view_s]
            if ok.any() or held:
                e = np.concatenate([E[k, ok], [p[0] for p in held]])
                n = np.concatenate([N[k, ok], [p[1] for p in held]])
                last = (0.5 * (e.min() + e.max()), 0.5 * (n.min() + n.max()),
                        0.5 * (e.max() - e.min()) + margin_m, 0.5 * (n.max() - n.min()) + margin_m)
            ce[f], cn[f], he[f], hn[f] = last
        ce, cn = _moving_average(ce, smoothing_frames), _moving_average(cn, smoothing_frames)
        he = _moving_average(he, smoothing_frames)
        hn = _moving_average(hn, smoothing_frames)
    half_w = np.maximum(np.maximum(he, hn / aspect), 0.5 * min_span_m)
    half_h = half_w * aspect
    return np.stack([ce - half_w, ce + half_w, cn - half_h, cn + half_h], axis=1)


_PALETTE_ALPHAS = (1.0, 0.75, 0.5, 0.3, 0.15)  # each drawn colour over white at these opacities (fades,
#   anti-aliased edges) gets a palette entry of its own
_PALETTE_GREYS = 24  # a grey ramp from black to white
_PALETTE_NEAR = 8  # colours of the frame closer than this (any channel, 0..255) to a drawn one are left out


def _palette(base_colors: Sequence, frame):
    """A 256-colour palette for every frame of a GIF: the drawn colours (and their blends with
    white) exactly, the rest filled from ``frame`` (a PIL RGB image). One palette for all frames
    keeps a colour from changing between frames (a GIF's own adaptive palette per frame can lose
    a colour that covers few pixels) and lets the GIF store only what changed."""
    from PIL import Image

    entries: list[tuple[int, int, int]] = []

    def add(rgb) -> None:
        c = tuple(int(round(255 * float(v))) for v in rgb[:3])
        if c not in entries:
            entries.append(c)

    for g in np.linspace(0.0, 1.0, _PALETTE_GREYS):
        add((g, g, g))
    for c in base_colors:
        for a in _PALETTE_ALPHAS:
            add(tuple(a * float(v) + (1.0 - a) for v in c[:3]))
    entries = entries[:224]  # at least 32 entries from the frame itself
    fixed = np.array(entries, dtype=int)
    rest = frame.quantize(colors=256 - len(entries), method=Image.Quantize.MEDIANCUT).getpalette()
    for c in np.array(rest[: 3 * (256 - len(entries))], dtype=int).reshape(-1, 3):
        # not beside a drawn colour: Pillow maps a pixel to a palette entry through a cache of
        # reduced precision, and would take a near neighbour for the exact colour
        if np.abs(fixed - c).max(axis=1).min() > _PALETTE_NEAR:
            entries.append(tuple(int(v) for v in c))
    flat = [v for c in entries[:256] for v in c]
    flat += [0] * (768 - len(flat))
    pal = Image.new("P", (1, 1))
    pal.putpalette(flat)
    return pal


def _shared_palette_writer(base_colors: Sequence, fps: float):
    """A :class:`matplotlib.animation.PillowWriter` whose frames are mapped, as they are grabbed,
    onto one palette (:func:`_palette`, made at the first frame): one byte per pixel held in
    memory instead of three, and a smaller GIF."""
    from matplotlib.animation import PillowWriter
    from PIL import Image

    class SharedPaletteWriter(PillowWriter):
        palette = None

        def grab_frame(self, **savefig_kwargs):
            super().grab_frame(**savefig_kwargs)
            im = self._frames[-1].convert("RGB")
            if self.palette is None:
                self.palette = _palette(base_colors, im)
            self._frames[-1] = im.quantize(palette=self.palette, dither=Image.Dither.NONE)

        def finish(self):
            # a GIF stores frame durations in hundredths of a second: the nearest to 1 / fps
            self._frames[0].save(self.outfile, save_all=True, append_images=self._frames[1:],
                                 duration=_gif_frame_ms(self.fps), loop=0)

    return SharedPaletteWriter(fps=fps)


def _gif_frame_ms(fps: float) -> int:
    """The duration of a GIF frame in ms: 1 / fps to the nearest 10 ms (GIF's unit), at least 20 ms
    (browsers slow shorter frames down)."""
    return max(20, 10 * int(round(100.0 / fps)))


def _freeze_static(fig, moving: Sequence, static: Sequence, decorated: Sequence) -> None:
    """Draw what does not change between frames once, as an image behind the figure.

    The figure is drawn without the ``moving`` artists; that picture becomes a figure image
    (:meth:`matplotlib.figure.Figure.figimage`, pixel for pixel), the ``static`` artists are
    hidden and the ``decorated`` axes keep only their data artists (no patch, ticks, labels
    or spines: they are in the picture, and their limits stay as they are). Every frame then
    draws one image and the moving artists instead of the whole figure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    shown = [a.get_visible() for a in moving]
    for a in moving:
        a.set_visible(False)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    picture = np.asarray(canvas.buffer_rgba()).copy()
    for a, v in zip(moving, shown):
        a.set_visible(v)
    for a in static:
        a.set_visible(False)
    for a in decorated:
        a.set_axis_off()
        a.patch.set_visible(False)
    fig.patch.set_visible(False)
    fig.figimage(picture, xo=0, yo=0, origin="upper", zorder=-100)


def animate_run(run, out=None, *, frame_step_s: float | None = None, fps: float = 15.0,
                trail_s: float = 60.0, trail_step_s: float = 1.0, view: str = "follow",
                view_margin_m: float = 1500.0, view_min_span_m: float = 5000.0,
                view_smoothing_s: float = 20.0, lost_view_s: float = 60.0,
                link_weight: float | None = None, show_g1: bool = True, figsize_in: tuple = (8.0, 4.5),
                dpi: int = 80, max_frames: int = MAX_FRAMES, title: str | None = None) -> AnimationResult:
    """Render a finished run into an animated GIF (or MP4).

    Parameters
    ----------
    run : path-like or RunRecord
        The run folder (read by :func:`read_run`) or what was read of it.
    out : path-like, optional
        The file to write, ending in ``.gif`` (PillowWriter) or ``.mp4`` (FFMpegWriter, needs
        ffmpeg). Default: ``assembly.gif`` in the run folder.
    frame_step_s : float, optional, s
        Simulated time between frames, rounded to a whole number of record steps (at least
        one). Default: the record's span / :data:`TARGET_FRAMES` (2 s for a 450 s run).
    fps : float, frames per second
        Frames per second of the file, in (0, :data:`MAX_FPS`] (15: a 450 s run at 2 s per
        frame plays in about 15 s, 30 times faster than it flew). A GIF frame lasts 1 / fps
        rounded to 10 ms (15 fps: 70 ms).
    trail_s : float, s
        Length of the fading trail behind each aircraft (0: none).
    trail_step_s : float, s
        Sampling of the trails (whole record steps, at least one).
    view : {"follow", "fixed"}
        Plan view following the fleet's bounding box (smoothed; the scale changes as the fleet
        closes up), or fixed on the whole record's extent.
    view_margin_m : float, m
        Space around the fleet (or the record) in the plan view.
    view_min_span_m : float, m
        Smallest width of the followed plan view.
    view_smoothing_s : float, s
        Moving-average window of the followed view's centre and size.
    lost_view_s : float, s
        The followed view keeps each lost aircraft's marker in sight this long after the loss.
    link_weight : float, optional
        Links are drawn above this weight; default: :func:`link_threshold` of the summary.
    show_g1 : bool
        Draw the pairs with a G1 edge (always above the threshold: weight 1), thin and dashed.
    figsize_in : (float, float), in
        Figure size; with ``dpi`` it gives the frame size in pixels (rounded to whole pixels).
    dpi : int, dots per inch
        Resolution (80: 640 x 360 pixel frames at the default size).
    max_frames : int
        More frames than this is refused (:class:`AnimationError`): choose a longer frame step.
    title : str, optional
        Text at the top left; default: the scenario and backend of the summary.

    Returns
    -------
    AnimationResult
        The file, the frame times and what each frame drew (clock, fleet phase, links, lost
        markers and their pixels).

    Raises
    ------
    AnimationError
        An unusable run folder (:func:`read_run`), output path (:func:`check_output_path`) or
        parameter value; the message is one line naming it.
    """
    rec = run if isinstance(run, RunRecord) else read_run(run)
    path, writer_name = check_output_path(rec.run_dir / "assembly.gif" if out is None else out)
    fps = _check_number("fps", fps, 0.0, MAX_FPS)
    trail_s = _check_number("trail_s", trail_s, 0.0, math.inf, lo_open=False)
    view_margin_m = _check_number("view_margin_m", view_margin_m, 0.0, math.inf, lo_open=False)
    view_min_span_m = _check_number("view_min_span_m", view_min_span_m, 0.0, math.inf)
    view_smoothing_s = _check_number("view_smoothing_s", view_smoothing_s, 0.0, math.inf, lo_open=False)
    lost_view_s = _check_number("lost_view_s", lost_view_s, 0.0, math.inf, lo_open=False)
    dpi = int(_check_number("dpi", dpi, 0.0, 1000.0))
    if view not in ("follow", "fixed"):
        raise AnimationError(f"view = {view!r}; expected 'follow' or 'fixed'")
    if len(figsize_in) != 2:
        raise AnimationError(f"figsize_in = {figsize_in!r}; expected (width, height) in inches")
    width_px, height_px = (int(round(_check_number("figsize_in", v, 0.0, 100.0) * dpi)) for v in figsize_in)
    T, dt = rec.t_s.size, rec.dt_s
    if frame_step_s is None:
        step = max(1, int(round((rec.t_s[-1] - rec.t_s[0]) / TARGET_FRAMES / dt))) if T > 1 else 1
    else:
        fs = _check_number("frame_step_s", frame_step_s, 0.0, math.inf)
        if fs < dt * (1.0 - 1e-6):
            raise AnimationError(f"frame_step_s = {frame_step_s!r} s: shorter than the record step of "
                                 f"{rec.run_dir / 'trajectory.csv'}; expected at least {dt:g} s")
        step = max(1, int(round(fs / dt)))
    frames = frame_indices(T, step)
    if len(frames) > int(max_frames):
        raise AnimationError(f"frame_step_s = {step * dt:g} s gives {len(frames)} frames; expected at most "
                             f"max_frames = {max_frames} (choose a frame step of at least "
                             f"{(rec.t_s[-1] - rec.t_s[0]) / max(int(max_frames) - 1, 1):.3g} s)")
    trail_stride = max(1, int(round(_check_number("trail_step_s", trail_step_s, 0.0, math.inf) / dt)))
    thr, thr_source = link_threshold(rec.summary, link_weight)

    import matplotlib.animation as manimation
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    n = rec.n
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    fig.set_facecolor("white")
    plan_rect = (0.075, 0.11, 0.44, 0.76)
    ax = fig.add_axes(plan_rect)
    alt = fig.add_axes((0.615, 0.45, 0.365, 0.42))
    leg = fig.add_axes((0.585, 0.0, 0.415, 0.34))
    leg.set_axis_off()
    aspect = (plan_rect[3] * height_px) / (plan_rect[2] * width_px)  # height / width of the plan box
    lost = rec.losses()
    limits = _view_limits(rec, frames, view, aspect, view_margin_m, view_min_span_m,
                          max(1, int(round(view_smoothing_s / (step * dt)))), lost, lost_view_s)

    # plan view
    ax.set_xlabel("east / km", fontsize=8)
    ax.set_ylabel("north / km", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3, color="0.85")
    ax.set_aspect("auto")
    km = 1e-3
    colors = [to_rgba(_aircraft_color(i, n)) for i in range(n)]
    colors_a = np.array(colors)
    g1_lines = LineCollection([], colors="0.55", linewidths=0.7, linestyles=(0, (3, 2)), zorder=1)
    g2_lines = LineCollection([], colors="k", zorder=2)
    trails = LineCollection([], linewidths=1.3, zorder=3, capstyle="round")
    for c in (g1_lines, g2_lines, trails):
        ax.add_collection(c)
    dots = ax.scatter([], [], s=42, edgecolors="k", linewidths=0.7, zorder=5)
    names = [ax.annotate(f"U{i + 1}", (0.0, 0.0), xytext=(4, 4), textcoords="offset points", fontsize=7,
                         fontweight="bold", color=colors[i], zorder=6, annotation_clip=True)
             for i in range(n)]
    lost_plan = ax.scatter([], [], marker="x", s=70, c="k", linewidths=2.0, zorder=7)
    lost_names = [ax.annotate(f"U{a} lost", (e * km, nn * km), xytext=(5, -10), textcoords="offset points",
                              fontsize=7, zorder=7, visible=False, annotation_clip=True)
                  for a, _, nn, e, _ in lost]

    # altitude panel
    alt.set_xlabel("t / s", fontsize=8)
    alt.set_ylabel("h / m", fontsize=8)
    alt.tick_params(labelsize=7)
    alt.grid(True, lw=0.3, color="0.85")
    t = rec.t_s
    alt.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    h_lo, h_hi = np.nanmin(rec.h_m), np.nanmax(rec.h_m)
    pad = max(20.0, 0.08 * (h_hi - h_lo))
    alt.set_ylim(h_lo - pad, h_hi + pad)
    h_lines = [alt.plot([], [], color=colors[i], lw=1.0)[0] for i in range(n)]
    cursor = alt.axvline(t[0], color="0.3", lw=0.8)
    lost_alt = alt.scatter([], [], marker="x", s=40, c="k", linewidths=1.6, zorder=7)

    # texts and legend
    summary = rec.summary
    if title is None:
        title = " / ".join(str(summary[k]) for k in ("scenario", "fdm") if summary.get(k))
    title_text = fig.text(0.075, 0.94, title, fontsize=9, ha="left", va="center", color="0.3")
    clock = fig.text(0.33, 0.94, "", fontsize=11, ha="left", va="center", fontweight="bold",
                     family="monospace")
    fleet = fig.text(0.615, 0.94, "", fontsize=9, ha="left", va="center")
    present = {str(p) for p in rec.phase.ravel()}
    used = [p for p in PHASE_COLORS if p in _MISSION_PHASES or (p in present and p != "REMOVED")]
    others = sorted(present - set(PHASE_COLORS) - {""})
    handles = [Patch(facecolor=PHASE_COLORS[p], edgecolor="k", lw=0.5, label=p.lower().replace("_", " "))
               for p in used]
    handles += [Patch(facecolor=_OTHER_PHASE_COLOR, edgecolor="k", lw=0.5, label=p.lower()) for p in others]
    handles += [Line2D([], [], color="k", lw=2.0, label=f"G2 link (weight > {thr:g})")]
    if show_g1:
        handles.append(Line2D([], [], color="0.55", lw=0.8, ls=(0, (3, 2)), label="G1 edge"))
    if lost:
        handles.append(Line2D([], [], color="k", marker="x", ls="", ms=7, mew=2, label="lost"))
    leg.legend(handles=handles, loc="center", ncol=2, fontsize=7, frameon=False, handlelength=1.6,
               columnspacing=1.0, title="phase (marker) / links", title_fontsize=7)

    _freeze_static(fig, moving=[ax, *h_lines, cursor, lost_alt, clock, fleet],
                   static=[leg, title_text], decorated=[alt])

    # per-frame links, from the topology log grouped by record step
    order = np.argsort(rec.topo_k, kind="stable")
    tk = rec.topo_k[order]

    def links_at(k: int):
        a, b = np.searchsorted(tk, k, side="left"), np.searchsorted(tk, k, side="right")
        rows = order[a:b]
        pairs: dict[tuple[int, int], list] = {}
        for r in rows:
            i, j = int(rec.topo_i[r]), int(rec.topo_j[r])
            key = (min(i, j), max(i, j))
            w = float(rec.topo_weight[r])
            cur = pairs.setdefault(key, [0.0, False])  # [G2 weight, G1 edge]
            if rec.topo_g1[r]:
                cur[1] = True  # A[i, j] = 1: the G1 edge, not the G2 weight
            elif math.isfinite(w):
                cur[0] = max(cur[0], w)
        return pairs

    def position(k: int, i: int):
        e, nn = rec.east_m[k, i], rec.north_m[k, i]
        return (e * km, nn * km) if math.isfinite(e) and math.isfinite(nn) else None

    clock_texts, fleet_phases, links_drawn, g1_links, markers, marker_px = [], [], [], [], [], []
    trail_n = int(round(trail_s / (trail_stride * dt))) if trail_s > 0 else 0

    def draw(f: int, k: int) -> None:
        e0, e1, n0, n1 = limits[f] * km
        ax.set_xlim(e0, e1)
        ax.set_ylim(n0, n1)
        now = [position(k, i) for i in range(n)]
        # trails: segments from (k - trail_s) to k, sampled every trail_stride steps, fading out
        segs, cols = np.empty((0, 2, 2)), np.empty((0, 4))
        if trail_n:
            first = max(k - trail_n * trail_stride, 0)
            ks = np.arange(k, first - 1, -trail_stride)[::-1]
            if ks[0] != first:
                ks = np.concatenate([[first], ks])
            E, N = rec.east_m[ks] * km, rec.north_m[ks] * km  # (S, n)
            P = np.stack([E, N], axis=-1)  # (S, n, 2)
            seg = np.stack([P[:-1], P[1:]], axis=2)  # (S - 1, n, 2, 2)
            ok = np.isfinite(seg).all(axis=(2, 3))
            fade = np.clip(1.0 - (k - ks[1:]) / (trail_n * trail_stride), 0.0, 1.0) * 0.9  # (S - 1,)
            rgba = np.broadcast_to(colors_a[None, :, :], seg.shape[:2] + (4,)).copy()
            rgba[..., 3] = fade[:, None]
            segs, cols = seg[ok], rgba[ok]
        trails.set_segments(segs)
        trails.set_color(cols if len(cols) else "none")
        # links
        g1s, g2s, g2c, g2w, drawn, g1_drawn = [], [], [], [], [], []
        for (i, j), (w, g1) in sorted(links_at(k).items()):
            pi, pj = now[i - 1], now[j - 1]
            if pi is None or pj is None:
                continue
            if g1 and show_g1:
                g1s.append((pi, pj))
                g1_drawn.append(f"{i}-{j}")
            if w > thr:
                s = min(1.0, (w - thr) / (1.0 - thr))
                g2s.append((pi, pj))
                g2c.append((0.0, 0.0, 0.0, 0.35 + 0.65 * s))
                g2w.append(0.8 + 2.2 * s)
                drawn.append(f"{i}-{j}")
        g1_lines.set_segments(g1s)
        g2_lines.set_segments(g2s)
        g2_lines.set_color(g2c if g2c else "none")
        g2_lines.set_linewidths(g2w if g2w else [1.0])
        # aircraft
        pts = [p for p in now if p is not None]
        faces = [PHASE_COLORS.get(rec.phase[k, i], _OTHER_PHASE_COLOR)
                 for i in range(n) if now[i] is not None]
        dots.set_offsets(np.array(pts) if pts else np.empty((0, 2)))
        dots.set_facecolors(faces if faces else "none")
        for i, ann in enumerate(names):
            if now[i] is None:
                ann.set_visible(False)
            else:
                ann.xy = now[i]
                ann.set_visible(True)
        # losses
        tk_now = t[k]
        shown = [(a, e, nn, h, tl) for a, tl, nn, e, h in lost if tl <= tk_now + _TIME_TOL_S]
        in_view = [m for m in shown if e0 <= m[1] * km <= e1 and n0 <= m[2] * km <= n1]
        lost_plan.set_offsets(np.array([(e * km, nn * km) for _, e, nn, _, _ in shown]) if shown
                              else np.empty((0, 2)))
        lost_alt.set_offsets(np.array([(tl, h) for _, _, _, h, tl in shown]) if shown else np.empty((0, 2)))
        for (_, tl, _, _, _), ann in zip(lost, lost_names):
            ann.set_visible(tl <= tk_now + _TIME_TOL_S)
        # altitude
        for i, line in enumerate(h_lines):
            line.set_data(t[:k + 1], rec.h_m[:k + 1, i])
        cursor.set_xdata([tk_now, tk_now])
        # texts
        clock_texts.append(f"t = {tk_now:.1f} s")
        clock.set_text(clock_texts[-1])
        fleet_phases.append(rec.fleet_phase_at(tk_now))
        fleet.set_text(f"fleet phase: {fleet_phases[-1]}")
        links_drawn.append(tuple(drawn))
        g1_links.append(tuple(g1_drawn))
        markers.append(tuple((a, e, nn) for a, e, nn, _, _ in in_view))

    def pixels() -> tuple:
        out_px = []
        for a, e, nn in markers[-1]:
            x, y = ax.transData.transform((e * km, nn * km))
            out_px.append((a, float(x), float(height_px - y)))
        return tuple(out_px)

    if writer_name == "pillow":
        base = [*colors, *(to_rgba(c) for c in PHASE_COLORS.values()), to_rgba(_OTHER_PHASE_COLOR)]
        writer = _shared_palette_writer(base, fps)
    else:
        writer = manimation.FFMpegWriter(fps=fps)

    from simbase.files import atomic_write

    def write(tmp: str) -> None:
        target = tmp + path.suffix  # the writers choose the format by the suffix
        try:
            with writer.saving(fig, target, dpi=dpi):
                for f, k in enumerate(frames):
                    draw(f, k)
                    writer.grab_frame()
                    marker_px.append(pixels())
            os.replace(target, tmp)
        finally:
            if os.path.exists(target):
                os.unlink(target)

    atomic_write(path, write)
    return AnimationResult(
        path=path, n_frames=len(frames), frame_indices=tuple(frames),
        frame_times_s=tuple(float(t[k]) for k in frames), frame_step_s=step * dt, fps=fps, link_weight=thr,
        link_weight_source=thr_source, clock_texts=tuple(clock_texts), fleet_phases=tuple(fleet_phases),
        links=tuple(links_drawn), g1_links=tuple(g1_links), lost_markers=tuple(markers),
        lost_marker_pixels=tuple(marker_px),
        image_size_px=(width_px, height_px))


def describe_result(result: AnimationResult) -> str:
    """One line for the screen: the file, its frames, their step and rate, its size.

    Parameters
    ----------
    result : AnimationResult
    """
    size = result.path.stat().st_size if result.path.exists() else 0
    return (f"{result.path} ({result.n_frames} frames every {result.frame_step_s:g} s at {result.fps:g} fps, "
            f"{size / 1e6:.1f} MB)")

