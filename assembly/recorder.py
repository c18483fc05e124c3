"""Mission recorder and the run's output files (issue 5, item 5: the stable contract).

:class:`Recorder` keeps one row per guidance step in preallocated numpy arrays (doubling
when full), so :meth:`Recorder.record_step` is a handful of array copies. :meth:`Recorder.write`
turns them into the output files, each written atomically (temporary file in the same
directory, then ``os.replace``), so an interrupted or failed run still leaves complete,
valid files:

``trajectory.csv``
    one row per aircraft per guidance step: ``TRAJECTORY_COLUMNS`` (SI, radians; aircraft
    numbered 1..N; phase by name).
``topology.csv``
    ``t, i, j, distance, weight, in_g1`` for every ordered pair i != j per step (1-based;
    ``in_g1`` 0/1). Row (i, j) holds entry ``[i-1, j-1]`` of the matrices given to
    :meth:`Recorder.record_step`, in the caller's convention (the mission's ``A[i, j]``:
    aircraft i receives from j).
``events.csv``
    ``t, aircraft, event, detail`` (aircraft 0 = ground station / fleet).
``summary.json``
    the caller's dict, sorted keys, floats through ``FLOAT_FORMAT``.

Every float is printed with ``FLOAT_FORMAT`` (10 significant digits: 0.01 mm at 100 km,
1e-10 rad on angles), so the same arrays always give the same bytes.
"""
from __future__ import annotations

import csv
import enum
import io
import json
import math
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from aircraft.files import atomic_write_text
from aircraft.state import CONTROL_NAMES, N_CONTROL, N_STATE, S

# Choice: one fixed float format for every CSV column and for summary.json.
FLOAT_FORMAT = "%.10g"
CMD_NAMES: tuple[str, ...] = ("V_cmd", "phi_cmd", "theta_cmd", "psi_cmd")
N_CMD = len(CMD_NAMES)
# The trajectory column order of the contract: position first, then the rest of eq. (1).
_STATE_ORDER: tuple[str, ...] = ("x", "y", "h", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi")
TRAJECTORY_COLUMNS: tuple[str, ...] = ("t", "aircraft", "phase") + _STATE_ORDER + CONTROL_NAMES + CMD_NAMES
TOPOLOGY_COLUMNS: tuple[str, ...] = ("t", "i", "j", "distance", "weight", "in_g1")
EVENT_COLUMNS: tuple[str, ...] = ("t", "aircraft", "event", "detail")
_ROWS_PER_CHUNK = 20000  # rows formatted per string join when writing (bounds memory)


class Recorder:
    """Per-guidance-step record of the mission.

    Parameters
    ----------
    n : int
        Number of aircraft.
    capacity_steps : int
        Initial number of steps preallocated (grows by doubling).
    """

    def __init__(self, n: int, capacity_steps: int = 1024):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"Recorder n = {n!r}; expected an integer number of aircraft >= 1")
        if isinstance(capacity_steps, bool) or not isinstance(capacity_steps, (int, np.integer)) or capacity_steps < 1:
            raise ValueError(f"Recorder capacity_steps = {capacity_steps!r}; expected an integer >= 1")
        self.n = int(n)
        self._k = 0
        self._alloc(int(capacity_steps))
        self._events: list[tuple[float, int, str, str]] = []

    def _alloc(self, cap: int) -> None:
        n = self.n
        new = {
            "_t": np.zeros(cap),
            "_phase": np.zeros((cap, n), dtype=np.int16),
            "_X": np.zeros((cap, n, N_STATE)),
            "_u": np.zeros((cap, n, N_CONTROL)),
            "_cmd": np.zeros((cap, n, N_CMD)),
            "_dist": np.zeros((cap, n, n)),
            "_w": np.zeros((cap, n, n)),
            "_g1": np.zeros((cap, n, n), dtype=bool),
        }
        for name, arr in new.items():
            old = getattr(self, name, None)
            if old is not None:
                arr[: self._k] = old[: self._k]
            setattr(self, name, arr)
        self._cap = cap

    # ------------------------------------------------------------------ recording
    def record_step(self, t_s, phase, X, controls, cmd, distance, weight, in_g1) -> None:
        """Append one guidance step.

        Parameters
        ----------
        t_s : float
            Time (s).
        phase : (N,) int
            Phase index of each aircraft (a key of ``phase_names`` at :meth:`write`).
        X : (N, 12) float
            Fleet state, columns ``aircraft.state.STATE_NAMES`` (SI, rad).
        controls : (N, 4) float
            [throttle, elevator, aileron, rudder] (1, rad).
        cmd : (N, 4) float
            Guidance commands [V_cmd (m/s), phi_cmd, theta_cmd, psi_cmd (rad)].
        distance, weight : (N, N) float
            Inter-aircraft distance (m) and topology weight.
        in_g1 : (N, N) bool
            Whether the pair is an edge of G1.
        """
        n = self.n
        for name, a, shape in (("phase", phase, (n,)), ("X", X, (n, N_STATE)), ("controls", controls, (n, N_CONTROL)),
                               ("cmd", cmd, (n, N_CMD)), ("distance", distance, (n, n)),
                               ("weight", weight, (n, n)), ("in_g1", in_g1, (n, n))):
            if np.shape(a) != shape:
                raise ValueError(f"Recorder.record_step {name}: expected shape {shape}, got {np.shape(a)}")
        if self._k == self._cap:
            self._alloc(2 * self._cap)
        k = self._k
        self._t[k] = t_s
        self._phase[k] = phase
        self._X[k] = X
        self._u[k] = controls
        self._cmd[k] = cmd
        self._dist[k] = distance
        self._w[k] = weight
        self._g1[k] = in_g1
        self._k = k + 1

    def event(self, t: float, aircraft: int, event: str, detail: str = "") -> None:
        """Log one event (aircraft 1..N, or 0 for the ground station / fleet)."""
        self._events.append((float(t), int(aircraft), str(event), str(detail)))

    def events_from(self, events: Iterable) -> None:
        """Log events: objects with ``t, aircraft, event, detail`` attributes (ground-station
        events) or ``(t, aircraft, event, detail)`` tuples (phase and topology events)."""
        for e in events:
            if isinstance(e, tuple):
                self.event(*e)
            else:
                self.event(e.t, e.aircraft, e.event, e.detail)

    # ------------------------------------------------------------------ views
    @property
    def n_steps(self) -> int:
        return self._k

    @property
    def t_s(self) -> np.ndarray:
        """(T,) time of each recorded step (s); a view, do not modify."""
        return self._t[: self._k]

    @property
    def phase(self) -> np.ndarray:
        """(T, N) phase index."""
        return self._phase[: self._k]

    @property
    def X(self) -> np.ndarray:
        """(T, N, 12) fleet state."""
        return self._X[: self._k]

    @property
    def controls(self) -> np.ndarray:
        """(T, N, 4) controls."""
        return self._u[: self._k]

    @property
    def cmd(self) -> np.ndarray:
        """(T, N, 4) guidance commands."""
        return self._cmd[: self._k]

    @property
    def distance(self) -> np.ndarray:
        """(T, N, N) recorded distances (m)."""
        return self._dist[: self._k]

    @property
    def weight(self) -> np.ndarray:
        """(T, N, N) topology weights."""
        return self._w[: self._k]

    @property
    def in_g1(self) -> np.ndarray:
        """(T, N, N) G1 membership."""
        return self._g1[: self._k]

    @property
    def events(self) -> list[tuple[float, int, str, str]]:
        """Logged events as (t, aircraft, event, detail) tuples (a copy)."""
        return list(self._events)

    # ------------------------------------------------------------------ output
    def write(self, out_dir, summary: Mapping, phase_names) -> dict[str, Path]:
        """Write the four output files into ``out_dir`` (created if needed), each atomically.

        Parameters
        ----------
        out_dir : path-like
        summary : mapping
            Written as ``summary.json`` (see :func:`write_summary`).
        phase_names : sequence, mapping or IntEnum class
            ``phase_names[k]`` is the name of phase index k (for an IntEnum, the member names).

        Returns
        -------
        dict
            ``{"trajectory": path, "topology": path, "events": path, "summary": path}``.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        names = _phase_name_table(phase_names, self.phase)
        paths = {
            "trajectory": out / "trajectory.csv",
            "topology": out / "topology.csv",
            "events": out / "events.csv",
            "summary": out / "summary.json",
        }
        atomic_write_text(paths["trajectory"], self._trajectory_chunks(names))
        atomic_write_text(paths["topology"], self._topology_chunks())
        atomic_write_text(paths["events"], [_events_text(self._events)])
        write_summary(paths["summary"], summary)
        return paths

    def _trajectory_chunks(self, names: np.ndarray):
        T, n = self._k, self.n
        yield ",".join(TRAJECTORY_COLUMNS) + "\n"
        if T == 0:
            return
        cols = [self._X[:T, :, S[name]] for name in _STATE_ORDER]
        cols += [self._u[:T, :, c] for c in range(N_CONTROL)] + [self._cmd[:T, :, c] for c in range(N_CMD)]
        floats = np.stack(cols, axis=-1).reshape(T * n, -1)  # rows: step-major, aircraft-minor
        t = np.repeat(self._t[:T], n)
        ac = np.tile(np.arange(1, n + 1), T)
        ph = names[self._phase[:T].reshape(-1).astype(np.intp)]
        fmt = ",".join([FLOAT_FORMAT, "%d", "%s"] + [FLOAT_FORMAT] * floats.shape[1]) + "\n"
        for a in range(0, T * n, _ROWS_PER_CHUNK):
            b = min(a + _ROWS_PER_CHUNK, T * n)
            rows = zip(t[a:b].tolist(), ac[a:b].tolist(), ph[a:b].tolist(), *floats[a:b].T.tolist())
            yield "".join(map(fmt.__mod__, rows))

    def _topology_chunks(self):
        T, n = self._k, self.n
        yield ",".join(TOPOLOGY_COLUMNS) + "\n"
        if T == 0 or n < 2:
            return
        ii, jj = np.nonzero(~np.eye(n, dtype=bool))  # ordered pairs i != j, row-major
        m = ii.size
        t = np.repeat(self._t[:T], m)
        i1 = np.tile(ii + 1, T)
        j1 = np.tile(jj + 1, T)
        d = self._dist[:T][:, ii, jj].reshape(-1)
        w = self._w[:T][:, ii, jj].reshape(-1)
        g = self._g1[:T][:, ii, jj].reshape(-1).astype(np.int8)
        fmt = ",".join([FLOAT_FORMAT, "%d", "%d", FLOAT_FORMAT, FLOAT_FORMAT, "%d"]) + "\n"
        for a in range(0, T * m, _ROWS_PER_CHUNK):
            b = min(a + _ROWS_PER_CHUNK, T * m)
            rows = zip(t[a:b].tolist(), i1[a:b].tolist(), j1[a:b].tolist(),
                       d[a:b].tolist(), w[a:b].tolist(), g[a:b].tolist())
            yield "".join(map(fmt.__mod__, rows))

    # ------------------------------------------------------------------ summaries
    def min_separation(self):
        """See :func:`min_separation` (on the recorded states)."""
        return min_separation(self.t_s, self.X)

    def pair_min_separation(self):
        """See :func:`pair_min_separation` (on the recorded states)."""
        return pair_min_separation(self.X)

    def collisions(self, z_min_m: float):
        """See :func:`collisions` (on the recorded states)."""
        return collisions(self.t_s, self.X, z_min_m)


# ---------------------------------------------------------------------------- files
# (files are written atomically through aircraft.files)
def summary_text(summary: Mapping) -> str:
    """``summary`` as JSON text: sorted keys, 2-space indent, floats via ``FLOAT_FORMAT``.

    numpy scalars and arrays become numbers and lists, tuples lists, mapping keys strings;
    NaN and infinities become ``null`` (strict JSON has no NaN).
    """
    return json.dumps(_jsonable(summary), sort_keys=True, indent=2, allow_nan=False) + "\n"


def write_summary(path, summary: Mapping) -> Path:
    """Write :func:`summary_text` of ``summary`` to ``path`` atomically."""
    return atomic_write_text(path, [summary_text(summary)])


def _jsonable(v):
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            return None
        return float(FLOAT_FORMAT % f)
    if isinstance(v, Path):
        return str(v)
    if v is None or isinstance(v, str):
        return v
    raise ValueError(f"summary value {v!r} of type {type(v).__name__} cannot be written as JSON")


def _events_text(events) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(EVENT_COLUMNS)
    for t, ac, ev, detail in events:
        w.writerow((FLOAT_FORMAT % t, ac, ev, detail))
    return buf.getvalue()


def _phase_name_table(phase_names, phase: np.ndarray) -> np.ndarray:
    """An object array ``table[k] = name of phase k`` covering every recorded index."""
    if isinstance(phase_names, type) and issubclass(phase_names, enum.Enum):
        items = {int(m.value): m.name for m in phase_names}  # an IntEnum of phases: its names
    elif isinstance(phase_names, Mapping):
        items = {int(k): str(v) for k, v in phase_names.items()}
    else:
        items = {k: str(v) for k, v in enumerate(phase_names)}
    used = np.unique(phase) if phase.size else np.array([], dtype=int)
    missing = [int(k) for k in used if int(k) not in items]
    if missing:
        raise ValueError(f"Recorder.write phase_names: no name for phase index {missing[0]} "
                         f"(names given for {sorted(items)})")
    size = max([0, *items, *(int(k) for k in used)]) + 1
    table = np.array([items.get(k, "") for k in range(size)], dtype=object)
    for k, name in items.items():
        if "," in name or "\n" in name or '"' in name:
            raise ValueError(f"Recorder.write phase_names[{k}] = {name!r}; a phase name may not contain , \" or newline")
    return table


# ---------------------------------------------------------------------------- metrics
def _pair_distances(X: np.ndarray) -> np.ndarray:
    """(T, N, N) 3-D distances between aircraft positions of ``X (T, N, 12)``."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 3 or X.shape[2] != N_STATE:
        raise ValueError(f"X must have shape (T, N, {N_STATE}), got {X.shape}")
    p = X[:, :, S.x: S.h + 1]
    return np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=-1)


def min_separation(t_s: np.ndarray, X: np.ndarray) -> tuple[float, str, float]:
    """Smallest 3-D distance between any two aircraft over the record.

    Parameters
    ----------
    t_s : (T,) float
    X : (T, N, 12) float
        Recorded fleet states (positions in columns x, y, h).

    Returns
    -------
    (min_separation_m, pair, t_s)
        ``pair`` is ``"i-j"`` with 1-based i < j; the first time of the minimum.
    """
    d = _pair_distances(X)
    T, n, _ = d.shape
    if T == 0 or n < 2:
        raise ValueError(f"min_separation needs at least one step and two aircraft, got T = {T}, N = {n}")
    iu, ju = np.triu_indices(n, 1)
    dd = d[:, iu, ju]  # (T, P)
    k, p = np.unravel_index(int(np.argmin(dd)), dd.shape)
    return float(dd[k, p]), f"{iu[p] + 1}-{ju[p] + 1}", float(np.asarray(t_s)[k])


def pair_min_separation(X: np.ndarray) -> dict[str, float]:
    """``{"i-j": smallest distance (m)}`` for every pair i < j (1-based) over the record."""
    d = _pair_distances(X)
    n = d.shape[1]
    iu, ju = np.triu_indices(n, 1)
    m = d[:, iu, ju].min(axis=0) if d.shape[0] else np.full(iu.size, np.nan)
    return {f"{i + 1}-{j + 1}": float(v) for i, j, v in zip(iu, ju, m)}


def collisions(t_s: np.ndarray, X: np.ndarray, z_min_m: float) -> list[dict]:
    """Pairs that came closer than ``z_min_m`` at some recorded step.

    Returns
    -------
    list of dict
        One per such pair, in pair order: ``{"pair": "i-j", "first_t_s": first time closer
        than z_min, "min_distance_m": smallest distance, "min_t_s": its time,
        "duration_s": recorded steps closer than z_min times the mean step}``.
    """
    z = float(z_min_m)
    if not math.isfinite(z) or z < 0:
        raise ValueError(f"collisions z_min_m = {z_min_m!r}; expected a distance >= 0 m")
    t = np.asarray(t_s, dtype=float)
    d = _pair_distances(X)
    n = d.shape[1]
    dt = float(np.mean(np.diff(t))) if t.size > 1 else 0.0
    out = []
    for i, j in zip(*np.triu_indices(n, 1)):
        dij = d[:, i, j]
        close = dij < z
        if close.any():
            k = int(np.argmin(dij))
            out.append({"pair": f"{i + 1}-{j + 1}", "first_t_s": float(t[np.argmax(close)]),
                        "min_distance_m": float(dij[k]), "min_t_s": float(t[k]),
                        "duration_s": float(close.sum()) * dt})
    return out
