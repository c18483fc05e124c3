"""Mission recorder and the run's output files (docs/outputs.md: the stable contract).

:class:`Recorder` keeps one row per guidance step in numpy arrays that grow by doubling
(memory proportional to the simulated time), so :meth:`Recorder.record_step` is a handful
of array copies; the separation of every pair is reduced online, in continuous time between
the steps (:class:`assembly.separation.SeparationMonitor`). :meth:`Recorder.write`
turns them into the output files, each written atomically (temporary file in the same
directory, then ``os.replace``), so an interrupted or failed run still leaves complete,
valid files:

``trajectory.csv``
    one row per aircraft per guidance step: ``TRAJECTORY_COLUMNS`` (SI, radians; aircraft
    numbered 1..N; phase by name).
``topology.csv``
    ``t, i, j, distance, weight, in_g1`` (distance: the true distance of the pair) per step
    for every ordered pair i != j that is in G1 or within R_c (``topology_log="sparse"``, the
    default) or for every pair (``"all"``); 1-based, ``in_g1`` 0/1. Row (i, j) holds entry
    ``[i-1, j-1]`` of the matrices given to :meth:`Recorder.record_step`, in the caller's
    convention (the mission's ``A[i, j]``: aircraft i receives from j).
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

import numba
import numpy as np

from aircraft import CONTROL_NAMES, N_CONTROL, N_STATE, S
from assembly.separation import SafetyParams, SeparationMonitor
from simbase.files import atomic_write_text

__all__ = [
    "FLOAT_FORMAT", "CMD_NAMES", "N_CMD", "AIR_NAMES", "N_AIR", "TRAJECTORY_COLUMNS", "TOPOLOGY_COLUMNS",
    "EVENT_COLUMNS", "GrowingArray", "Recorder", "record_pairs", "record_pairs_kernel", "summary_text",
    "write_summary", "min_separation", "pair_min_separation", "collisions",
]

# Choice: one fixed float format for every CSV column and for summary.json.
FLOAT_FORMAT = "%.10g"
CMD_NAMES: tuple[str, ...] = ("V_cmd", "phi_cmd", "theta_cmd", "psi_cmd")
N_CMD = len(CMD_NAMES)
# The trajectory column order of the contract: position first, then the rest of eq. (1).
_STATE_ORDER: tuple[str, ...] = ("x", "y", "h", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi")
AIR_NAMES: tuple[str, ...] = ("wind_n", "wind_e", "wind_d", "ground_speed")  # m/s: the total wind at the
#   aircraft (north, east, down) and its horizontal speed over the ground
N_AIR = len(AIR_NAMES)
TRAJECTORY_COLUMNS: tuple[str, ...] = (("t", "aircraft", "phase") + _STATE_ORDER + CONTROL_NAMES + CMD_NAMES
                                       + AIR_NAMES)
TOPOLOGY_COLUMNS: tuple[str, ...] = ("t", "i", "j", "distance", "weight", "in_g1")
EVENT_COLUMNS: tuple[str, ...] = ("t", "aircraft", "event", "detail")
_ROWS_PER_CHUNK = 20000  # rows formatted per string join when writing (bounds memory)
_IX, _IY, _IH = int(S.x), int(S.y), int(S.h)


class GrowingArray:
    """Rows of a fixed shape appended to an array that grows by doubling.

    Memory is proportional to the rows appended (at most twice that), so a run's record
    grows with its simulated time; nothing is preallocated from the scenario's duration.
    """

    def __init__(self, row_shape: tuple = (), dtype=float, capacity: int = 256):
        self._a = np.zeros((max(int(capacity), 1),) + tuple(row_shape), dtype=dtype)
        self._k = 0

    def __len__(self) -> int:
        return self._k

    def _grow(self, need: int) -> None:
        cap = self._a.shape[0]
        while cap < need:
            cap *= 2
        new = np.zeros((cap,) + self._a.shape[1:], dtype=self._a.dtype)
        new[: self._k] = self._a[: self._k]
        self._a = new

    def reserve(self, extra: int) -> None:
        """Make room for ``extra`` more rows (for a kernel that writes into :attr:`buffer`)."""
        if self._k + extra > self._a.shape[0]:
            self._grow(self._k + extra)

    @property
    def buffer(self) -> np.ndarray:
        """The whole backing array (rows beyond :attr:`size` are free)."""
        return self._a

    @property
    def size(self) -> int:
        """Rows in use."""
        return self._k

    @size.setter
    def size(self, k: int) -> None:
        if not 0 <= k <= self._a.shape[0]:
            raise ValueError(f"GrowingArray size {k} outside 0..{self._a.shape[0]}")
        self._k = int(k)

    def append(self, row) -> None:
        """Append one row."""
        if self._k == self._a.shape[0]:
            self._grow(self._k + 1)
        self._a[self._k] = row
        self._k += 1

    def extend(self, rows: np.ndarray) -> None:
        """Append ``len(rows)`` rows."""
        m = len(rows)
        if self._k + m > self._a.shape[0]:
            self._grow(self._k + m)
        self._a[self._k: self._k + m] = rows
        self._k += m

    @property
    def capacity(self) -> int:
        return int(self._a.shape[0])

    def view(self) -> np.ndarray:
        """The rows appended so far (a view: do not modify)."""
        return self._a[: self._k]


class Recorder:
    """Per-guidance-step record of the mission, with every pair's separation checked online.

    Memory is O(T N) for the states and O(links) for the topology log; the separation of
    EVERY pair is reduced online, exactly on the straight segments between the recorded steps,
    to per-pair minima, collisions, NMACs and losses of separation (:attr:`separation`,
    :meth:`min_separation`, :meth:`collisions`).

    Parameters
    ----------
    n : int
        Number of aircraft.
    safety : assembly.separation.SafetyParams or None
        The criteria (None: the defaults): collision radius, NMAC box, separation standard (``[safety]``).
    comm_radius_m : float
        R_c; with ``topology_log="sparse"`` only pairs in G1 or within R_c are logged.
    topology_log : {"sparse", "all"}
        Which ordered pairs ``topology.csv`` holds at each step.
    capacity_steps : int
        Initial capacity (steps); the arrays grow by doubling.
    method : {"numba", "numpy"}
        The per-step pair bookkeeping: :func:`record_pairs_kernel` or its numpy
        reference :func:`record_pairs`.
    """

    def __init__(self, n: int, safety: SafetyParams | None = None, comm_radius_m: float = math.inf,
                 topology_log: str = "sparse", capacity_steps: int = 256, method: str = "numba"):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"Recorder n = {n!r}; expected an integer number of aircraft >= 1")
        if (isinstance(capacity_steps, bool) or not isinstance(capacity_steps, (int, np.integer))
                or capacity_steps < 1):
            raise ValueError(f"Recorder capacity_steps = {capacity_steps!r}; expected an integer >= 1")
        if topology_log not in ("sparse", "all"):
            raise ValueError(f"Recorder topology_log = {topology_log!r}; expected 'sparse' or 'all'")
        if method not in ("numba", "numpy"):
            raise ValueError(f"Recorder method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        self.n = int(n)
        self.safety = SafetyParams() if safety is None else safety
        self.comm_radius_m = float(comm_radius_m)
        self.topology_log = topology_log
        cap = int(capacity_steps)
        self._t = GrowingArray((), float, cap)
        self._phase = GrowingArray((n,), np.int16, cap)
        self._X = GrowingArray((n, N_STATE), float, cap)
        self._u = GrowingArray((n, N_CONTROL), float, cap)
        self._cmd = GrowingArray((n, N_CMD), float, cap)
        self._air = GrowingArray((n, N_AIR), float, cap)
        # topology log: one row per logged ordered pair and step
        self._log_k = GrowingArray((), np.int32, cap)
        self._log_ij = GrowingArray((2,), np.int16, cap)
        self._log_dw = GrowingArray((2,), float, cap)
        self._log_g1 = GrowingArray((), np.bool_, cap)
        # Steps and log rows are committed at the end of record_step: a Ctrl-C can land between
        # its appends, and the record is then what was committed before it.
        self._steps = 0
        self._log_rows = 0
        # online separation metrics over the pairs i < j, in continuous time
        self.separation = SeparationMonitor(n, self.safety, method=method)
        self._w_max = np.zeros((n, n))
        self._events: list[tuple[float, int, str, str]] = []

    # ------------------------------------------------------------------ recording
    def record_step(self, t_s, phase, X, controls, cmd, weight, in_g1, air=None, check: bool = True) -> None:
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
        weight : (N, N) float
            Topology weight ``A[i, j]``.
        in_g1 : (N, N) bool
            Whether the pair is an edge of G1.
        air : (N, 4) float, optional
            [wind north, east, down, ground speed] (m/s); None: still air (the ground speed is
            then the horizontal airspeed V cos(theta - alpha)).
        check : bool
            Validate the shapes (False on the mission's hot path, which builds them itself).
        """
        n = self.n
        if check:
            for name, a, shape in (("phase", phase, (n,)), ("X", X, (n, N_STATE)),
                                   ("controls", controls, (n, N_CONTROL)), ("cmd", cmd, (n, N_CMD)),
                                   ("weight", weight, (n, n)),
                                   ("in_g1", in_g1, (n, n))):
                if np.shape(a) != shape:
                    raise ValueError(f"Recorder.record_step {name}: expected shape {shape}, "
                                     f"got {np.shape(a)}")
        k = self._steps
        if len(self._t) != k:  # an interrupted step left part of its rows: drop them
            for a in (self._t, self._phase, self._X, self._u, self._cmd, self._air):
                a.size = k
        self._t.append(t_s)
        self._phase.append(phase)
        self._X.append(X)
        self._u.append(controls)
        self._cmd.append(cmd)
        if air is None:
            air = np.zeros((n, N_AIR))
            air[:, 3] = X[:, S.V] * np.cos(X[:, S.theta] - X[:, S.alpha])
        self._air.append(air)
        m_max = n * (n - 1)
        self._log_k.reserve(m_max)
        self._log_ij.reserve(m_max)
        self._log_dw.reserve(m_max)
        self._log_g1.reserve(m_max)
        pos = self._log_rows
        method = record_pairs_kernel if self.method == "numba" else record_pairs
        X = np.ascontiguousarray(X, dtype=float)
        new_pos = method(X, np.ascontiguousarray(weight, dtype=float),
                         np.ascontiguousarray(in_g1, dtype=np.bool_), k, self.comm_radius_m,
                         self.topology_log == "all", self._w_max, self._log_k.buffer, self._log_ij.buffer,
                         self._log_dw.buffer, self._log_g1.buffer, pos)
        for a in (self._log_k, self._log_ij, self._log_dw, self._log_g1):
            a.size = new_pos
        self._steps = k + 1  # the step first: a Ctrl-C before the next line drops its log rows only
        self._log_rows = new_pos
        # after the commit: a Ctrl-C before this line leaves the record whole and the separation
        # without its last segment (one compiled call: all or nothing)
        self.separation.add(t_s, X)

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
    def _logged(self, a: GrowingArray) -> np.ndarray:
        """The committed rows of a topology-log column."""
        return a.view()[: self._log_rows]

    @property
    def n_steps(self) -> int:
        return self._steps

    @property
    def t_s(self) -> np.ndarray:
        """(T,) time of each recorded step (s); a view, do not modify."""
        return self._t.view()[: self._steps]

    @property
    def phase(self) -> np.ndarray:
        """(T, N) phase index."""
        return self._phase.view()[: self._steps]

    @property
    def X(self) -> np.ndarray:
        """(T, N, 12) fleet state."""
        return self._X.view()[: self._steps]

    @property
    def controls(self) -> np.ndarray:
        """(T, N, 4) controls."""
        return self._u.view()[: self._steps]

    @property
    def cmd(self) -> np.ndarray:
        """(T, N, 4) guidance commands."""
        return self._cmd.view()[: self._steps]

    @property
    def air(self) -> np.ndarray:
        """(T, N, 4) [wind north, east, down, ground speed], m/s."""
        return self._air.view()[: self._steps]

    @property
    def topology_rows(self) -> int:
        """Number of (step, ordered pair) rows in the topology log."""
        return self._log_rows

    @property
    def max_weight(self) -> np.ndarray:
        """(N, N) the largest recorded weight of each ordered pair."""
        return self._w_max.copy()

    @property
    def events(self) -> list[tuple[float, int, str, str]]:
        """Logged events as (t, aircraft, event, detail) tuples (a copy)."""
        return list(self._events)

    def pair_series(self, pairs) -> tuple[np.ndarray, np.ndarray]:
        """Distance and link weight of selected pairs over time.

        Parameters
        ----------
        pairs : sequence of (i, j), 0-based aircraft

        Returns
        -------
        distance (T, P) m, from the recorded positions; weight (T, P), the larger of the two
        directions of the logged weights (0 at steps where the pair was not logged).
        """
        X = self.X
        P = len(pairs)
        T = self.n_steps
        d = np.empty((T, P))
        w = np.zeros((T, P))
        kk, ij, dw = self._logged(self._log_k), self._logged(self._log_ij), self._logged(self._log_dw)
        for p, (i, j) in enumerate(pairs):
            d[:, p] = np.linalg.norm(X[:, i, S.x:S.h + 1] - X[:, j, S.x:S.h + 1], axis=-1)
            rows = ((ij[:, 0] == i) & (ij[:, 1] == j)) | ((ij[:, 0] == j) & (ij[:, 1] == i))
            np.maximum.at(w[:, p], kk[rows], dw[rows, 1])
        return d, w

    # ------------------------------------------------------------------ data frames
    def trajectory_frame(self, phase_names):
        """``trajectory.csv`` as a pandas DataFrame (the same columns; phase by name)."""
        import pandas as pd

        T, n = self.n_steps, self.n
        names = _phase_name_table(phase_names, self.phase)
        data = {"t": np.repeat(self.t_s, n), "aircraft": np.tile(np.arange(1, n + 1), T),
                "phase": names[self.phase.reshape(-1).astype(np.intp)] if T else np.array([], dtype=object)}
        for name in _STATE_ORDER:
            data[name] = self.X[:, :, S[name]].reshape(-1)
        for c, name in enumerate(CONTROL_NAMES):
            data[name] = self.controls[:, :, c].reshape(-1)
        for c, name in enumerate(CMD_NAMES):
            data[name] = self.cmd[:, :, c].reshape(-1)
        for c, name in enumerate(AIR_NAMES):
            data[name] = self.air[:, :, c].reshape(-1)
        return pd.DataFrame(data, columns=list(TRAJECTORY_COLUMNS))

    def topology_frame(self):
        """``topology.csv`` as a pandas DataFrame (1-based i, j; in_g1 0/1)."""
        import pandas as pd

        ij = self._logged(self._log_ij).astype(np.int64) + 1
        dw = self._logged(self._log_dw)
        g1 = self._logged(self._log_g1).astype(np.int8)
        return pd.DataFrame({"t": self.t_s[self._logged(self._log_k)], "i": ij[:, 0], "j": ij[:, 1],
                             "distance": dw[:, 0], "weight": dw[:, 1], "in_g1": g1},
                            columns=list(TOPOLOGY_COLUMNS))

    def events_frame(self):
        """``events.csv`` as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self._events, columns=list(EVENT_COLUMNS))

    # ------------------------------------------------------------------ output
    def write(self, out_dir, summary: Mapping, phase_names) -> dict[str, Path]:
        """Write the four output files into ``out_dir`` (created if needed), each atomically.

        Parameters
        ----------
        out_dir : path-like
        summary : mapping or None
            Written as ``summary.json`` (see :func:`write_summary`); None: not written here.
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
        if summary is not None:
            write_summary(paths["summary"], summary)
        return paths

    def _trajectory_chunks(self, names: np.ndarray):
        T, n = self.n_steps, self.n
        yield ",".join(TRAJECTORY_COLUMNS) + "\n"
        if T == 0:
            return
        Xv, uv, cv = self.X, self.controls, self.cmd
        cols = [Xv[:, :, S[name]] for name in _STATE_ORDER]
        av = self.air
        cols += [uv[:, :, c] for c in range(N_CONTROL)] + [cv[:, :, c] for c in range(N_CMD)]
        cols += [av[:, :, c] for c in range(N_AIR)]
        floats = np.stack(cols, axis=-1).reshape(T * n, -1)  # rows: step-major, aircraft-minor
        t = np.repeat(self.t_s, n)
        ac = np.tile(np.arange(1, n + 1), T)
        ph = names[self.phase.reshape(-1).astype(np.intp)]
        fmt = ",".join([FLOAT_FORMAT, "%d", "%s"] + [FLOAT_FORMAT] * floats.shape[1]) + "\n"
        for a in range(0, T * n, _ROWS_PER_CHUNK):
            b = min(a + _ROWS_PER_CHUNK, T * n)
            rows = zip(t[a:b].tolist(), ac[a:b].tolist(), ph[a:b].tolist(), *floats[a:b].T.tolist())
            yield "".join(map(fmt.__mod__, rows))

    def _topology_chunks(self):
        yield ",".join(TOPOLOGY_COLUMNS) + "\n"
        m = self.topology_rows
        if m == 0:
            return
        t = self.t_s[self._logged(self._log_k)]
        ij = self._logged(self._log_ij).astype(np.int64) + 1
        dw = self._logged(self._log_dw)
        g = self._logged(self._log_g1).astype(np.int8)
        fmt = ",".join([FLOAT_FORMAT, "%d", "%d", FLOAT_FORMAT, FLOAT_FORMAT, "%d"]) + "\n"
        for a in range(0, m, _ROWS_PER_CHUNK):
            b = min(a + _ROWS_PER_CHUNK, m)
            rows = zip(t[a:b].tolist(), ij[a:b, 0].tolist(), ij[a:b, 1].tolist(),
                       dw[a:b, 0].tolist(), dw[a:b, 1].tolist(), g[a:b].tolist())
            yield "".join(map(fmt.__mod__, rows))

    # ------------------------------------------------------------------ summaries
    def min_separation(self) -> tuple[float, str, float]:
        """Smallest distance between any two aircraft over the record, in continuous time:
        (m, "i-j", t_s)."""
        if self.n_steps == 0 or self.n < 2:
            raise ValueError(f"min_separation needs at least one step and two aircraft, got T = "
                             f"{self.n_steps}, N = {self.n}")
        return self.separation.minimum()

    def pair_min_separation(self) -> dict[str, float]:
        """``{"i-j": smallest distance (m)}`` for every pair i < j (1-based) over the record."""
        return self.separation.pair_minimum()

    def collisions(self) -> list[dict]:
        """Pairs closer than the collision radius at some time (:meth:`SeparationMonitor.collisions`)."""
        return self.separation.collisions()


def record_pairs(X, w, g, k, comm_radius, log_all, w_max, log_k, log_ij, log_dw, log_g1, pos) -> int:
    """One step of the recorder's topology bookkeeping (numpy reference of :func:`record_pairs_kernel`).

    Parameters
    ----------
    X : (N, 12) float
        The true fleet state: distances d_ij are taken between its positions (never between
        what aircraft believe).
    w : (N, N) float
        Weights of this step.
    g : (N, N) bool
        G1 membership.
    k : int
        Index of the step.
    comm_radius : float
        R_c (m).
    log_all : bool
        Log every ordered pair, else the pairs in G1 or within R_c.
    w_max : (N, N), updated in place: the largest weight of each ordered pair.
    log_k, log_ij, log_dw, log_g1 : buffers of the topology log, written from row ``pos``.
    pos : int, the number of rows already in the log

    Returns
    -------
    int, the new number of rows in the log.
    """
    n = X.shape[0]
    P = X[:, S.x:S.h + 1]
    diff = P[:, None, :] - P[None, :, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    np.maximum(w_max, w, out=w_max)
    sel = ~np.eye(n, dtype=bool) & (log_all | g | (d <= comm_radius))
    ii, jj = np.nonzero(sel)
    m = ii.size
    log_k[pos:pos + m] = k
    log_ij[pos:pos + m, 0], log_ij[pos:pos + m, 1] = ii, jj
    log_dw[pos:pos + m, 0], log_dw[pos:pos + m, 1] = d[ii, jj], w[ii, jj]
    log_g1[pos:pos + m] = g[ii, jj]
    return pos + m


@numba.njit(cache=True)
def record_pairs_kernel(X, w, g, k, comm_radius, log_all, w_max, log_k, log_ij, log_dw, log_g1, pos):
    """numba twin of :func:`record_pairs` (same arguments and results)."""
    n = X.shape[0]
    d = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            dx = X[i, _IX] - X[j, _IX]
            dy = X[i, _IY] - X[j, _IY]
            dh = X[i, _IH] - X[j, _IH]
            d[i, j] = d[j, i] = math.sqrt(dx * dx + dy * dy + dh * dh)
    for i in range(n):
        for j in range(n):
            if w[i, j] > w_max[i, j]:
                w_max[i, j] = w[i, j]
            if i != j and (log_all or g[i, j] or d[i, j] <= comm_radius):
                log_k[pos] = k
                log_ij[pos, 0] = i
                log_ij[pos, 1] = j
                log_dw[pos, 0] = d[i, j]
                log_dw[pos, 1] = w[i, j]
                log_g1[pos] = g[i, j]
                pos += 1
    return pos


# ---------------------------------------------------------------------------- files
# (files are written atomically through simbase.files)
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
            raise ValueError(f"Recorder.write phase_names[{k}] = {name!r}; "
                             "a phase name may not contain , \" or newline")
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
