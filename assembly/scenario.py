"""Scenario files: loading and validation (``data/scenarios/*.toml``).

A scenario is a TOML file read with the standard library. Every key is checked: an
unknown key, a wrong length, a NaN, a speed outside [V_min, V_max], aircraft starting
closer than the potential field's z_min, or rates that do not divide evenly raise
:class:`ScenarioError`, whose message names the file and the key.

Keys ending in ``_deg`` are converted to the field ``<name>_rad`` on loading: files are
written for people, everything inside is SI and radians.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.units import DEG_TO_RAD

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "data" / "scenarios"


class ScenarioError(ValueError):
    """A scenario file is missing, unreadable or invalid (the message says where)."""


@dataclass(frozen=True)
class Rates:
    fdm_hz: int = 120
    control_hz: int = 40
    guidance_hz: int = 10

    @property
    def fdm_dt_s(self) -> float:
        return 1.0 / self.fdm_hz

    @property
    def fdm_per_control(self) -> int:
        return self.fdm_hz // self.control_hz

    @property
    def control_per_guidance(self) -> int:
        return self.control_hz // self.guidance_hz


@dataclass(frozen=True)
class AircraftSet:
    position_m: np.ndarray  # (N, 3) x north, y east, h up
    yaw_rad: np.ndarray  # (N,)
    speed_mps: np.ndarray  # (N,)
    model: str = "a4"

    @property
    def n(self) -> int:
        return int(self.position_m.shape[0])


@dataclass(frozen=True)
class Speeds:
    V_min_mps: float = 130.0
    V_max_mps: float = 170.0


@dataclass(frozen=True)
class GroundStation:
    loss_probability: float = 0.2
    retransmit_interval_s: float = 1.0
    max_retransmissions: int = 10
    id_assignment_delay_s: float = 0.5


@dataclass(frozen=True)
class Formation:
    reference_point_m: np.ndarray  # M0 (3,)
    loose_offsets_m: np.ndarray  # (N, 3) forward, right, up
    tight_offsets_m: np.ndarray  # (N, 3)
    track_point_a_m: np.ndarray  # (3,)
    track_point_b_m: np.ndarray  # (3,)
    heading_rad: float = 0.0
    compression_time_s: float = 120.0


@dataclass(frozen=True)
class Phases:
    arrival_radius_m: float = 300.0
    accompany_settle_speed_mps: float = 1.0
    accompany_settle_time_s: float = 10.0
    complete_position_error_m: float = 20.0
    complete_speed_spread_mps: float = 1.0
    complete_hold_s: float = 10.0


@dataclass(frozen=True)
class Allocation:
    method: str = "paper"
    fixed: dict = field(default_factory=dict)  # aircraft (1-based) -> point (1-based)


@dataclass(frozen=True)
class Dubins:
    bank_limit_rad: float = 30.0 * DEG_TO_RAD
    max_climb_angle_rad: float = 5.0 * DEG_TO_RAD


@dataclass(frozen=True)
class Gains:
    """Table 2 of the paper (K_x is not listed there: a choice)."""

    K_V: float = 0.2
    K_theta: float = 0.1
    K_h: float = 0.001
    K_y: float = 0.001
    K_x: float = 0.001
    K_dd: float = 0.1
    K_psi: float = 150.0
    K_psi_phi: float = 3.0
    K_phi: float = 0.5


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    description: str
    duration_s: float
    seed: int
    rates: Rates
    aircraft: AircraftSet
    speeds: Speeds
    ground_station: GroundStation
    formation: Formation
    phases: Phases
    allocation: Allocation
    dubins: Dubins
    gains: Gains
    topology_mode: str
    g1_edges: tuple  # ((from, to), ...) 1-based
    topology: Any  # assembly.topology.TopologyParams
    apf: Any  # assembly.apf.ApfParams
    path_following: Any  # assembly.path_following.PathFollowerGains
    extra: dict  # [disturbance] and [inner_loop] tables, validated where they are built

    @property
    def n(self) -> int:
        return self.aircraft.n

    def g1_matrix(self) -> np.ndarray:
        """G1 adjacency, (N, N) with ``A[i, j] = 1`` when i receives from j (edge j -> i)."""
        A = np.zeros((self.n, self.n))
        for j, i in self.g1_edges:
            A[i - 1, j - 1] = 1.0
        return A

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------------- helpers
class _Reader:
    """Pulls typed, validated values out of one TOML table, naming file and key on error."""

    def __init__(self, table: dict, where: str, file: Path):
        if not isinstance(table, dict):
            raise ScenarioError(f"{file}: [{where}] must be a table, got {type(table).__name__}")
        self.table, self.where, self.file = dict(table), where, file
        self.used: set[str] = set()

    def _err(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.file}: [{self.where}] {key}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.table

    def number(self, key: str, default=None, *, positive=False, lo=None, hi=None, integer=False):
        if key not in self.table:
            if default is None:
                raise self._err(key, "missing")
            return default
        self.used.add(key)
        v = self.table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self._err(key, f"{v!r} is not a number")
        if integer and not (isinstance(v, int) or float(v).is_integer()):
            raise self._err(key, f"{v!r}: expected an integer")
        if not math.isfinite(v):
            raise self._err(key, f"{v!r}: expected a finite number")
        if positive and v <= 0:
            raise self._err(key, f"{v!r}: expected a value > 0")
        if lo is not None and v < lo:
            raise self._err(key, f"{v!r}: expected a value >= {lo}")
        if hi is not None and v > hi:
            raise self._err(key, f"{v!r}: expected a value <= {hi}")
        return int(v) if integer else float(v)

    def string(self, key: str, default=None, choices=None) -> str:
        if key not in self.table:
            if default is None:
                raise self._err(key, "missing")
            return default
        self.used.add(key)
        v = self.table[key]
        if not isinstance(v, str):
            raise self._err(key, f"{v!r} is not a string")
        if choices and v not in choices:
            raise self._err(key, f"{v!r}: expected one of {', '.join(choices)}")
        return v

    def array(self, key: str, shape: tuple, default=None) -> np.ndarray:
        """A numeric array; ``-1`` in ``shape`` matches any length."""
        if key not in self.table:
            if default is None:
                raise self._err(key, "missing")
            return np.asarray(default, dtype=float)
        self.used.add(key)
        raw = self.table[key]
        try:
            a = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise self._err(key, f"expected numbers of shape {_shape_text(shape)}, got {raw!r}") from None
        if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape)):
            raise self._err(key, f"expected shape {_shape_text(shape)}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise self._err(key, f"contains a non-finite value: {raw!r}")
        return a

    def angle(self, key_rad: str, default=None) -> float:
        """Read ``<name>_deg`` (converted) or ``<name>_rad``."""
        key_deg = key_rad[: -len("_rad")] + "_deg"
        if key_deg in self.table:
            return self.number(key_deg) * DEG_TO_RAD
        return self.number(key_rad, default)

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self._err(unknown[0], "unknown key" + (f" (also: {', '.join(unknown[1:])})" if unknown[1:] else ""))


def _shape_text(shape: tuple) -> str:
    return "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ")"


def build_dataclass(cls, table: dict, where: str, file: Path):
    """Construct a frozen parameter dataclass from a TOML table, strictly.

    Unknown keys are errors; ``name_deg`` fills field ``name_rad``; numbers must be finite;
    list values become float tuples (or arrays when the field default is an array).
    """
    names = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in table.items():
        fname = key
        if key.endswith("_deg") and key[:-4] + "_rad" in names:
            fname = key[:-4] + "_rad"
        if fname not in names:
            raise ScenarioError(
                f"{file}: [{where}] {key}: unknown key (expected one of {', '.join(sorted(names))})")
        kwargs[fname] = _convert(value, key, where, file, to_rad=key != fname)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{file}: [{where}]: {exc}") from None


def _convert(value, key, where, file, to_rad):
    if isinstance(value, bool) or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise ScenarioError(f"{file}: [{where}] {key}: {value!r}: expected a finite number")
        return value * DEG_TO_RAD if to_rad else value
    if isinstance(value, list):
        a = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(a)):
            raise ScenarioError(f"{file}: [{where}] {key}: contains a non-finite value: {value!r}")
        a = a * DEG_TO_RAD if to_rad else a
        return tuple(a.tolist()) if a.ndim == 1 else a
    return value


def resolve_path(name_or_path: str | Path) -> Path:
    """A bare name is looked up in ``data/scenarios``; anything else is a path."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and p.parent == Path("."):
        p = SCENARIO_DIR / f"{name_or_path}.toml"
    if not p.is_file():
        available = ", ".join(sorted(q.stem for q in SCENARIO_DIR.glob("*.toml")))
        raise ScenarioError(f"scenario {str(name_or_path)!r}: no file {p} (available: {available})")
    return p


SECTIONS = ("scenario", "rates", "aircraft", "speeds", "ground_station", "formation", "phases",
            "allocation", "dubins", "topology", "gains", "apf", "path_following",
            "disturbance", "inner_loop")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by name (``data/scenarios/<name>.toml``) or path."""
    from assembly.apf import ApfParams
    from assembly.path_following import PathFollowerGains
    from assembly.topology import TopologyParams

    path = resolve_path(name_or_path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    unknown = sorted(set(doc) - set(SECTIONS))
    if unknown:
        raise ScenarioError(f"{path}: unknown section [{unknown[0]}] (expected: {', '.join(SECTIONS)})")

    def reader(section: str) -> _Reader:
        return _Reader(doc.get(section, {}), section, path)

    r = reader("scenario")
    name = r.string("name", path.stem)
    description = r.string("description", "")
    duration_s = r.number("duration_s", positive=True)
    seed = r.number("seed", 0, integer=True, lo=0)
    r.finish()

    r = reader("rates")
    rates = Rates(r.number("fdm_hz", 120, integer=True, positive=True),
                  r.number("control_hz", 40, integer=True, positive=True),
                  r.number("guidance_hz", 10, integer=True, positive=True))
    r.finish()
    if rates.fdm_hz % rates.control_hz:
        raise ScenarioError(f"{path}: [rates] control_hz: {rates.control_hz} does not divide fdm_hz = {rates.fdm_hz}")
    if rates.control_hz % rates.guidance_hz:
        raise ScenarioError(f"{path}: [rates] guidance_hz: {rates.guidance_hz} does not divide control_hz = {rates.control_hz}")

    r = reader("speeds")
    speeds = Speeds(r.number("V_min_mps", positive=True), r.number("V_max_mps", positive=True))
    r.finish()
    if speeds.V_min_mps >= speeds.V_max_mps:
        raise ScenarioError(f"{path}: [speeds] V_max_mps: {speeds.V_max_mps} must exceed V_min_mps = {speeds.V_min_mps}")

    r = reader("aircraft")
    pos = r.array("position_m", (-1, 3))
    n = pos.shape[0]
    if n < 2:
        raise ScenarioError(f"{path}: [aircraft] position_m: {n} aircraft; expected at least 2")
    yaw = r.array("yaw_deg", (n,)) * DEG_TO_RAD if r.has("yaw_deg") else r.array("yaw_rad", (n,))
    spd = r.array("speed_mps", (n,))
    model = r.string("model", "a4")
    r.finish()
    for i, v in enumerate(spd):
        if not speeds.V_min_mps <= v <= speeds.V_max_mps:
            raise ScenarioError(f"{path}: [aircraft] speed_mps[{i}] (aircraft {i + 1}): {v} m/s is outside "
                                f"[V_min, V_max] = [{speeds.V_min_mps}, {speeds.V_max_mps}]")
    aircraft = AircraftSet(pos, yaw, spd, model)

    r = reader("ground_station")
    ground = GroundStation(r.number("loss_probability", 0.2, lo=0.0, hi=0.99),
                           r.number("retransmit_interval_s", 1.0, positive=True),
                           r.number("max_retransmissions", 10, integer=True, lo=0),
                           r.number("id_assignment_delay_s", 0.5, lo=0.0))
    r.finish()

    r = reader("formation")
    m0 = r.array("reference_point_m", (3,))
    formation = Formation(
        reference_point_m=m0,
        loose_offsets_m=r.array("loose_offsets_m", (n, 3)),
        tight_offsets_m=r.array("tight_offsets_m", (n, 3)),
        track_point_a_m=r.array("track_point_a_m", (3,), m0),
        track_point_b_m=r.array("track_point_b_m", (3,)),
        heading_rad=r.angle("heading_rad", 0.0),
        compression_time_s=r.number("compression_time_s", 120.0, positive=True),
    )
    r.finish()
    for key in ("loose_offsets_m", "tight_offsets_m"):
        off = getattr(formation, key)
        d = np.linalg.norm(off[:, None, :] - off[None, :, :], axis=-1)
        i, j = np.unravel_index(np.argmin(d + np.eye(n) * 1e18), d.shape)
        if d[i, j] < 1e-6:
            raise ScenarioError(f"{path}: [formation] {key}: aircraft {i + 1} and {j + 1} have the same offset")
    ab = formation.track_point_b_m - formation.track_point_a_m
    if np.hypot(ab[0], ab[1]) < 1.0:
        raise ScenarioError(f"{path}: [formation] track_point_b_m: must differ horizontally from track_point_a_m")

    r = reader("phases")
    phases = Phases(**{f.name: r.number(f.name, f.default, positive=True) for f in dataclasses.fields(Phases)})
    r.finish()

    r = reader("allocation")
    method = r.string("method", "paper", choices=("paper", "optimal"))
    fixed_raw = doc.get("allocation", {}).get("fixed", {})
    r.used.add("fixed")
    r.finish()
    fixed = {}
    if not isinstance(fixed_raw, dict):
        raise ScenarioError(f"{path}: [allocation] fixed: expected a table aircraft = point, got {fixed_raw!r}")
    for k, v in fixed_raw.items():
        if not (str(k).isdigit() and 1 <= int(k) <= n and isinstance(v, int) and 1 <= v <= n):
            raise ScenarioError(f"{path}: [allocation] fixed.{k} = {v!r}: expected aircraft and point numbers in 1..{n}")
        fixed[int(k)] = int(v)
    if len(set(fixed.values())) != len(fixed):
        raise ScenarioError(f"{path}: [allocation] fixed: two aircraft are fixed to the same point: {fixed}")
    allocation = Allocation(method, fixed)

    r = reader("dubins")
    dubins = Dubins(r.angle("bank_limit_rad", 30 * DEG_TO_RAD), r.angle("max_climb_angle_rad", 5 * DEG_TO_RAD))
    r.finish()
    if not 0 < dubins.bank_limit_rad < math.pi / 2:
        raise ScenarioError(f"{path}: [dubins] bank_limit_deg: {dubins.bank_limit_rad / DEG_TO_RAD} must be in (0, 90)")

    topo_table = dict(doc.get("topology", {}))
    topology_mode = topo_table.pop("mode", "variable")
    if topology_mode not in ("variable", "static"):
        raise ScenarioError(f"{path}: [topology] mode: {topology_mode!r}: expected 'variable' or 'static'")
    edges_raw = topo_table.pop("g1_edges", None)
    if edges_raw is None:
        raise ScenarioError(f"{path}: [topology] g1_edges: missing")
    edges = []
    for e in edges_raw:
        if not (isinstance(e, list) and len(e) == 2 and all(isinstance(k, int) and 1 <= k <= n for k in e) and e[0] != e[1]):
            raise ScenarioError(f"{path}: [topology] g1_edges: {e!r}: expected [from, to] with distinct aircraft in 1..{n}")
        edges.append((e[0], e[1]))
    topology = build_dataclass(TopologyParams, topo_table, "topology", path)

    r = reader("gains")
    gains = Gains(**{f.name: r.number(f.name, f.default, lo=0.0) for f in dataclasses.fields(Gains)})
    r.finish()

    apf = build_dataclass(ApfParams, doc.get("apf", {}), "apf", path)
    path_following = build_dataclass(PathFollowerGains, doc.get("path_following", {}), "path_following", path)
    extra = {k: dict(doc.get(k, {})) for k in ("disturbance", "inner_loop")}

    sc = Scenario(name=name, path=path, description=description, duration_s=duration_s, seed=seed,
                  rates=rates, aircraft=aircraft, speeds=speeds, ground_station=ground,
                  formation=formation, phases=phases, allocation=allocation, dubins=dubins,
                  gains=gains, topology_mode=topology_mode, g1_edges=tuple(edges), topology=topology,
                  apf=apf, path_following=path_following, extra=extra)
    _check_g1_strongly_connected(sc)
    _check_start_separation(sc)
    return sc


def _check_g1_strongly_connected(sc: Scenario) -> None:
    from scipy.sparse.csgraph import connected_components

    ncomp, _ = connected_components(sc.g1_matrix(), directed=True, connection="strong")
    if ncomp != 1:
        raise ScenarioError(f"{sc.path}: [topology] g1_edges: G1 is not strongly connected "
                            f"({ncomp} strongly connected components); Section 3.1 requires it")


def _check_start_separation(sc: Scenario) -> None:
    p = sc.aircraft.position_m
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1) + np.eye(sc.n) * 1e18
    i, j = np.unravel_index(np.argmin(d), d.shape)
    z_min = float(sc.apf.z_min_m)
    if d[i, j] <= z_min:
        raise ScenarioError(f"{sc.path}: [aircraft] position_m: aircraft {min(i, j) + 1} and {max(i, j) + 1} start "
                            f"{d[i, j]:.1f} m apart, closer than the potential field's z_min = {z_min} m")
