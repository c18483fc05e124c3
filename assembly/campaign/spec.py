"""Campaign specification files (TOML): declared, loaded strictly, one-line errors.

A spec names a base scenario and says what varies from run to run::

    [campaign]
    scenario = "paper"          # a name in data/scenarios, or a path relative to this file
    runs = 200                  # dispersed runs (per sweep cell)
    seed = 2026                 # numpy SeedSequence(seed).spawn(runs): one stream per run
    backend = "analytic"        # or "jsbsim"
    duration_s = 450.0          # default: the base scenario's

    [dispersion.x_m]            # per-aircraft shorthand: each aircraft drawn independently
    dist = "uniform"
    half_width = 1000.0         # base value +- 1000 m

    [dispersion.aero_k]         # C_act = k C_nom, each of the six axes drawn independently
    dist = "uniform"
    lo = 1.0
    hi = 1.5

    [dispersion."apf.b"]        # any scenario field by its dotted key
    dist = "normal"
    sigma = 1.0e4               # mean: the base value unless given

    [sweep]                     # a grid over one or two dotted keys: runs per cell
    "gains.K_V" = [0.1, 0.2, 0.4]

    [variant.variable]          # the same draws under each named setting
    "topology.mode" = "variable"
    [variant.static]
    "topology.mode" = "static"

Dispersion shorthands (:data:`SHORTHANDS`): ``x_m``, ``y_m``, ``h_m`` (start position),
``heading_deg`` and ``speed_mps`` per aircraft, and ``aero_k`` per aerodynamic axis. Any
other name is a dotted scenario key (``section.key``, ``section.key[i][j]`` or
``section.key.sub``), checked against the scenario schema, or a field of a ``[[faults]]``
table, ``faults[k].aircraft`` / ``faults[k].t_s`` / ``faults[k].kind`` (k = the base
scenario's number of faults adds a fault: then aircraft and t_s must both be drawn, and they
are checked together, each value with the others' centres). Distribution parameters are in
the units of the variable (degrees for ``heading_deg`` and ``*_deg`` keys).

Distributions (:class:`Distribution`):

* ``uniform``: ``half_width`` (base +- half_width) or ``lo`` and ``hi`` (absolute bounds);
* ``normal``: ``sigma``, with ``mean`` (absolute) or, without it, the base value;
* ``choice``: ``values`` (any TOML scalars), optionally ``weights`` (non-negative).

A key whose base value is an integer gets integer draws (uniform and normal draws are
rounded). Every key is checked when the spec is loaded: an unknown key, a key given twice
(a dispersion, a sweep and a variant may not touch the same field), bad distribution
parameters, or a sweep value, variant setting or distribution centre that makes the base
scenario invalid is a :class:`CampaignError`, one line naming the file, the ``[section]
key``, the value and what was expected.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from assembly.campaign import adapter
from simbase.schema import ConfigError, Described, FieldError, Section, format_value, load_section, param

__all__ = [
    "CampaignError",
    "CampaignSettings",
    "Distribution",
    "Target",
    "Dispersion",
    "Sweep",
    "Variant",
    "CampaignSpec",
    "load_campaign",
    "SHORTHANDS",
    "CAMPAIGN_DIR",
    "MAX_RUNS",
    "BASE_VARIANT",
    "SPEC_SECTIONS",
]

CAMPAIGN_DIR = Path(__file__).resolve().parents[2] / "data" / "campaigns"
MAX_RUNS = 100_000  # runs of one campaign (per sweep cell); a sane bound on the folder count
MAX_SWEEP_KEYS = 2  # a sweep is a grid over one or two fields
BASE_VARIANT = "base"  # the name of the one implicit variant of a spec without [variant.*]
SPEC_SECTIONS = ("campaign", "dispersion", "sweep", "variant")
_VARIANT_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")

# shorthand -> (dotted-key template, what it runs over); {i} is the 0-based aircraft index.
SHORTHANDS: dict[str, tuple[str, str]] = {
    "x_m": ("aircraft.position_m[{i}][0]", "aircraft"),
    "y_m": ("aircraft.position_m[{i}][1]", "aircraft"),
    "h_m": ("aircraft.position_m[{i}][2]", "aircraft"),
    "heading_deg": ("aircraft.yaw_deg[{i}]", "aircraft"),
    "speed_mps": ("aircraft.speed_mps[{i}]", "aircraft"),
    "aero_k": ("disturbance.aero_k.{axis}", "axis"),
}


class CampaignError(ConfigError):
    """A campaign spec is missing, unreadable or invalid (one line: file, key, value, expected)."""


# ---------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class CampaignSettings(Section):
    """``[campaign]``: the base scenario, the number of runs, the seed, the backend."""

    runs: int = param(
        doc="dispersed runs (in each sweep cell, under each variant)",
        unit="1",
        kind="int",
        lo=1,
        hi=MAX_RUNS,
        required=True,
    )
    name: str = param("", "name of the campaign (reports)", default_text="the file's name")
    description: str = param("", "one line for people")
    scenario: str = param("paper", "base scenario: a name in data/scenarios or a path relative to the spec")
    seed: int = param(
        0,
        "campaign seed: run r's stream is numpy SeedSequence(seed).spawn(runs)[r]",
        unit="1",
        lo=0,
        hi=2**63 - 1,
    )
    backend: str = param("analytic", "flight-dynamics backend of every run", choices=("analytic", "jsbsim"))
    duration_s: float | None = param(
        None,
        "simulated time of every run",
        unit="s",
        kind="float",
        lo=0.0,
        hi=86400.0,
        lo_open=True,
        optional=True,
        default_text="the base scenario's",
    )
    max_redraws: int = param(
        100,
        "a draw that makes a scenario invalid is redrawn up to this many times, "
        'then the run is recorded as "invalid"',
        unit="1",
        lo=0,
        hi=100_000,
    )
    retries: int = param(
        2, "a run lost with its worker is resubmitted this many times (Dask retries)", unit="1", lo=0, hi=100
    )


def _parse_values(value):
    if not isinstance(value, list) or not value:
        raise ValueError("a non-empty list of values")
    for k, v in enumerate(value):
        if isinstance(v, (list, dict)) or (isinstance(v, float) and not math.isfinite(v)):
            raise FieldError(f"[{k}]", v, "a number, string or bool (a finite scalar)")
    return tuple(value)


def _parse_weights(value):
    if not isinstance(value, list) or not value:
        raise ValueError("a non-empty list of non-negative numbers")
    out = []
    for k, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise FieldError(f"[{k}]", v, "a finite number >= 0")
        out.append(float(v))
    if sum(out) <= 0:
        raise ValueError("weights that do not all vanish")
    return tuple(out)


_DIST_PARAMS = {
    "uniform": ("half_width", "lo", "hi"),
    "normal": ("sigma", "mean"),
    "choice": ("values", "weights"),
}
_DIST_TEXT = {
    "uniform": "uniform takes half_width, or lo and hi",
    "normal": "normal takes sigma and an optional mean",
    "choice": "choice takes values and optional weights",
}


@dataclass(frozen=True)
class Distribution(Section):
    """``[dispersion.NAME]``: one distribution, parameters in the units of the variable."""

    dist: str = param(doc="the distribution", kind="str", choices=tuple(_DIST_PARAMS), required=True)
    half_width: float | None = param(
        None,
        "uniform: base value +- half_width",
        kind="float",
        lo=0.0,
        lo_open=True,
        optional=True,
        default_text="none",
    )
    lo: float | None = param(
        None, "uniform: lowest value (with hi)", kind="float", optional=True, default_text="none"
    )
    hi: float | None = param(
        None, "uniform: highest value (with lo)", kind="float", optional=True, default_text="none"
    )
    sigma: float | None = param(
        None,
        "normal: standard deviation",
        kind="float",
        lo=0.0,
        lo_open=True,
        optional=True,
        default_text="none",
    )
    mean: float | None = param(
        None, "normal: mean", kind="float", optional=True, default_text="the base value"
    )
    values: tuple | None = param(
        None,
        "choice: the values",
        kind="custom",
        parse=_parse_values,
        optional=True,
        type_text="list",
        default_text="none",
    )
    weights: tuple | None = param(
        None,
        "choice: relative weights of the values",
        kind="custom",
        parse=_parse_weights,
        optional=True,
        type_text="list of numbers",
        default_text="equal",
    )

    def check(self):
        allowed = _DIST_PARAMS[self.dist]
        for name in ("half_width", "lo", "hi", "sigma", "mean", "values", "weights"):
            if getattr(self, name) is not None and name not in allowed:
                raise FieldError(
                    name, getattr(self, name), f"no {name} for dist = {self.dist!r} ({_DIST_TEXT[self.dist]})"
                )
        if self.dist == "uniform":
            bounds = (self.lo is not None, self.hi is not None)
            if self.half_width is not None and any(bounds):
                raise FieldError("half_width", self.half_width, "either half_width or lo and hi, not both")
            if self.half_width is None and bounds != (True, True):
                missing = "hi" if bounds[0] else "lo"
                raise FieldError(missing, Described("missing"), "lo and hi together (or half_width alone)")
            if self.lo is not None and not self.lo < self.hi:
                raise FieldError("hi", self.hi, f"a value above lo = {self.lo:g}")
        elif self.dist == "normal":
            if self.sigma is None:
                raise FieldError("sigma", Described("missing"), "a standard deviation > 0")
        else:
            if self.values is None:
                raise FieldError("values", Described("missing"), "a non-empty list of values")
            if self.weights is not None and len(self.weights) != len(self.values):
                raise FieldError("weights", list(self.weights), f"{len(self.values)} weights, one per value")

    @property
    def needs_base(self) -> bool:
        """The draws are centred on the base value (half_width, or normal without mean)."""
        return self.half_width is not None or (self.dist == "normal" and self.mean is None)

    @property
    def numeric(self) -> bool:
        return self.dist != "choice"

    def centre(self, base):
        """A representative value (the spec is checked with it): the centre of the range."""
        if self.dist == "uniform":
            return base if self.half_width is not None else 0.5 * (self.lo + self.hi)
        if self.dist == "normal":
            return base if self.mean is None else self.mean
        return self.values[0]

    def sample(self, rng, base):
        """One draw (a Python scalar) from ``rng`` (:class:`numpy.random.Generator`)."""
        if self.dist == "uniform":
            if self.half_width is not None:
                v = base + rng.uniform(-self.half_width, self.half_width)
            else:
                v = rng.uniform(self.lo, self.hi)
        elif self.dist == "normal":
            v = rng.normal(base if self.mean is None else self.mean, self.sigma)
        else:
            p = None
            if self.weights is not None:
                total = sum(self.weights)
                p = [w / total for w in self.weights]
            return self.values[int(rng.choice(len(self.values), p=p))]
        if isinstance(base, int) and not isinstance(base, bool):
            return int(round(float(v)))
        return float(v)


# ---------------------------------------------------------------------------- resolved spec
@dataclass(frozen=True)
class Target:
    """One drawn value: its ``runs.csv`` column, the dotted scenario key it sets, its base value."""

    column: str
    key: str
    base: Any


@dataclass(frozen=True)
class Dispersion:
    """A named dispersion and the scenario values it draws (one per aircraft or axis, or one)."""

    name: str
    distribution: Distribution
    targets: tuple[Target, ...]


@dataclass(frozen=True)
class Sweep:
    """A grid over one or two dotted keys; :meth:`cells` lists every combination."""

    keys: tuple[str, ...]
    values: tuple[tuple, ...]

    def cells(self) -> list[dict]:
        return [dict(zip(self.keys, combo)) for combo in itertools.product(*self.values)]


@dataclass(frozen=True)
class Variant:
    """A named setting: dotted key -> value, applied on top of the same draws."""

    name: str
    overrides: Mapping[str, Any]


@dataclass(frozen=True)
class CampaignSpec:
    """A loaded, validated campaign spec.

    Attributes
    ----------
    path : Path
        The spec file.
    document : dict
        The parsed TOML.
    settings : CampaignSettings
    base_path : Path
        The base scenario file.
    base_document : dict
        The base scenario's parsed TOML.
    n_aircraft : int
    dispersions : tuple of Dispersion
    sweep : Sweep or None
    variants : tuple of Variant
        At least one (``base``, no settings, when the spec has none).
    duration_s : float
        Simulated time of every run.
    collision_radius_m : float
        The base scenario's [safety] collision radius (reports).
    """

    path: Path
    document: dict
    settings: CampaignSettings
    base_path: Path
    base_document: dict
    base_name: str
    n_aircraft: int
    dispersions: tuple[Dispersion, ...]
    sweep: Sweep | None
    variants: tuple[Variant, ...]
    duration_s: float
    collision_radius_m: float

    @property
    def name(self) -> str:
        return self.settings.name

    @property
    def runs(self) -> int:
        return self.settings.runs

    @property
    def targets(self) -> tuple[Target, ...]:
        return tuple(t for d in self.dispersions for t in d.targets)

    def cells(self) -> list[dict]:
        """The sweep cells (one empty cell without a sweep)."""
        return self.sweep.cells() if self.sweep is not None else [{}]

    def shown_path(self, which: str = "spec") -> str:
        """The spec's (or the base scenario's) path for reports: relative to the working folder
        when it lies below it."""
        path = self.path if which == "spec" else self.base_path
        try:
            return str(path.resolve().relative_to(Path.cwd().resolve()))
        except ValueError:
            return str(path)

    def with_runs(self, runs: int) -> "CampaignSpec":
        """The same campaign with another number of runs (run r's draws do not depend on it)."""
        return dataclasses.replace(self, settings=self.settings.replace(runs=runs))

    def digest(self) -> str:
        """What identifies the campaign's draws and settings (not its number of runs): a resumed
        campaign must have the same digest."""
        doc = json.loads(json.dumps(self.document, sort_keys=True, default=str))
        doc.get("campaign", {}).pop("runs", None)
        for key in ("name", "description"):
            doc.get("campaign", {}).pop(key, None)
        doc.get("campaign", {})["scenario"] = "resolved"
        text = json.dumps(
            {"spec": doc, "base": self.base_document, "duration_s": self.duration_s},
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------- loading
def resolve_spec_path(name_or_path: str | Path) -> Path:
    """A bare name is looked up in ``data/campaigns``; anything else is a path to a file."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and p.parent == Path(".") and not p.exists():
        p = CAMPAIGN_DIR / f"{name_or_path}.toml"
    if p.is_dir():
        raise CampaignError(f"campaign {str(name_or_path)!r}: {p} is a folder; expected a TOML file")
    if not p.is_file():
        available = ", ".join(sorted(q.stem for q in CAMPAIGN_DIR.glob("*.toml")))
        raise CampaignError(f"campaign {str(name_or_path)!r}: no file {p} (available by name: {available})")
    return p


def _read(path: Path) -> dict:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise CampaignError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise CampaignError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8); expected a TOML campaign spec"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: not valid TOML: {str(exc).splitlines()[0]}") from None


def _section(cls, table, name, path):
    try:
        return load_section(cls, table, name, path)
    except ConfigError as exc:
        raise CampaignError(str(exc)) from None


def _label(key: str) -> str:
    """A TOML-style table label for a dispersion or variant key (quoted when dotted)."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else f'"{key}"'


def load_campaign(name_or_path: str | Path) -> CampaignSpec:
    """Load and validate a campaign spec by name (``data/campaigns/<name>.toml``) or path.

    Raises
    ------
    CampaignError
        One line naming the file, the ``[section] key``, the value and what was expected.
    """
    path = resolve_spec_path(name_or_path)
    doc = _read(path)
    for name, value in doc.items():
        if name not in SPEC_SECTIONS:
            raise CampaignError(
                f"{path}: unknown section [{name}] (expected one of: {', '.join(SPEC_SECTIONS)})"
            )
        if not isinstance(value, dict):
            raise CampaignError(f"{path}: [{name}] must be a table, got {format_value(value)}")
    if "campaign" not in doc:
        raise CampaignError(f"{path}: [campaign] runs: missing (a spec needs at least [campaign] runs)")
    settings = _section(CampaignSettings, doc["campaign"], "campaign", path)
    if not settings.name:
        settings = settings.replace(name=path.stem)
    base_ref = settings.scenario
    candidate = (
        (path.parent / base_ref) if (base_ref.endswith(".toml") or "/" in base_ref) else Path(base_ref)
    )
    try:
        base_path, base_doc, base = adapter.read_base(candidate)
    except adapter.ScenarioError as exc:
        raise CampaignError(f"{path}: [campaign] scenario = {format_value(base_ref)}: {exc}") from None
    checker = _Checker(path, base_doc, base)
    dispersions = tuple(checker.dispersion(name, table) for name, table in doc.get("dispersion", {}).items())
    variants = checker.variants(doc.get("variant"))
    sweep = checker.sweep(doc.get("sweep"), variants)
    checker.conflicts(dispersions, sweep, variants)
    checker.fault_trials()
    duration = settings.duration_s if settings.duration_s is not None else base.duration_s
    spec = CampaignSpec(
        path=path,
        document=doc,
        settings=settings,
        base_path=base_path,
        base_document=base_doc,
        base_name=base.name,
        n_aircraft=base.n,
        dispersions=dispersions,
        sweep=sweep,
        variants=variants,
        duration_s=float(duration),
        collision_radius_m=float(base.safety.collision_radius_m),
    )
    checker.combinations(spec)
    return spec


class _Checker:
    """The checks of a spec against its base scenario; each error names the spec key."""

    def __init__(self, path: Path, base_doc: dict, base):
        self.path, self.base_doc, self.base = path, base_doc, base
        self.new_faults: list = []  # (where, target, distribution) of fields of faults to be added

    def err(self, where: str, key: str, value, expected: str) -> CampaignError:
        val = "" if value is None else f" = {format_value(value)}"
        return CampaignError(f"{self.path}: [{where}] {key}{val}: {expected}")

    def key(self, where: str, key: str) -> None:
        why = adapter.check_key(key)
        if why is not None:
            raise CampaignError(f"{self.path}: [{where}] {_label(key)}: {why}")

    def trial(self, where: str, key: str, overrides: Mapping, expected: str) -> None:
        """Apply ``overrides`` to the base scenario; an invalid result is a spec error."""
        try:
            adapter.resolve(self.base_doc, overrides, where=str(self.base.path), path=self.base.path)
        except adapter.ScenarioError as exc:
            raise CampaignError(
                f"{self.path}: [{where}] {key}: {expected}, but the base scenario then fails: {exc}"
            ) from None

    # -- dispersions
    def dispersion(self, name: str, table) -> Dispersion:
        where = f"dispersion.{_label(name)}"
        if not isinstance(table, dict):
            raise CampaignError(
                f"{self.path}: [dispersion] {name} = {format_value(table)}: expected a table "
                f"{{ dist = ..., ... }}"
            )
        dist = _section(Distribution, table, where, self.path)
        if name in SHORTHANDS:
            template, over = SHORTHANDS[name]
            if over == "aircraft":
                if name == "heading_deg" and "yaw_deg" not in self.base_doc.get("aircraft", {}):
                    raise CampaignError(
                        f"{self.path}: [{where}]: the base scenario must give [aircraft] yaw_deg "
                        f"for the heading_deg shorthand"
                    )
                items = [(f"{name}_{i + 1}", template.format(i=i)) for i in range(self.base.n)]
            else:
                items = [(f"{name}_{axis}", template.format(axis=axis)) for axis in adapter.AERO_AXES]
        else:
            why = adapter.check_key(name)
            if why is not None:
                short = ", ".join(SHORTHANDS)
                raise CampaignError(f"{self.path}: [{where}]: {why} (or a shorthand: {short})")
            items = [(name, name)]
        targets = []
        for column, key in items:
            base = adapter.base_value(self.base_doc, self.base, key)
            if dist.numeric and dist.needs_base and not _is_number(base):
                raise CampaignError(
                    f"{self.path}: [{where}] dist = {format_value(dist.dist)}: {key} has "
                    f"{'no value' if base is None else 'the value ' + format_value(base)} in the "
                    f"base scenario; expected a number to centre on (or give lo/hi or mean)"
                )
            if dist.numeric and base is not None and not _is_number(base):
                raise CampaignError(
                    f"{self.path}: [{where}] dist = {format_value(dist.dist)}: {key} is "
                    f"{format_value(base)} in the base scenario; expected a numeric key "
                    f'(use dist = "choice")'
                )
            targets.append(Target(column, key, base))
        # each target alone (the others at their base values): the centre, or every choice; the
        # fields of a fault the base scenario does not have are checked together (fault_trials)
        for t in targets:
            if adapter.is_fault_key(t.key) and t.base is None:
                self.new_faults.append((where, t, dist))
                continue
            for v in dist.values if dist.dist == "choice" else (dist.centre(t.base),):
                self.trial(
                    where,
                    "dist",
                    {t.key: v},
                    f"{t.key} = {format_value(v)} (a value of the distribution) must be valid",
                )
        return Dispersion(name, dist, tuple(targets))

    def fault_trials(self) -> None:
        """The fields of a fault the base scenario does not have, drawn together: every value of each
        (its centre, or every choice) with the others at their centres must be valid."""
        if not self.new_faults:
            return
        centre = {t.key: d.centre(t.base) for _, t, d in self.new_faults}
        for where, t, d in self.new_faults:
            for v in d.values if d.dist == "choice" else (d.centre(t.base),):
                self.trial(where, "dist", {**centre, t.key: v},
                           f"{t.key} = {format_value(v)} (a value of the distribution, with the other drawn "
                           f"fields of the fault at their centres) must be valid")

    # -- sweep
    def sweep(self, table, variants=()) -> Sweep | None:
        """The ``[sweep]`` table; each value must give a valid scenario under every variant."""
        if table is None:
            return None
        if not 1 <= len(table) <= MAX_SWEEP_KEYS:
            raise CampaignError(
                f"{self.path}: [sweep]: {len(table)} keys; expected 1 or {MAX_SWEEP_KEYS} "
                f"dotted keys, each with a list of values"
            )
        keys, values = [], []
        for key, vals in table.items():
            self.key("sweep", key)
            if not isinstance(vals, list) or not vals:
                raise self.err("sweep", _label(key), vals, "expected a non-empty list of values")
            seen = []
            for v in vals:
                if v in seen:
                    raise self.err(
                        "sweep",
                        _label(key),
                        vals,
                        f"expected distinct values ({format_value(v)} is given twice)",
                    )
                seen.append(v)
                for var in variants or (Variant(BASE_VARIANT, {}),):
                    under = "" if not var.overrides else f" under variant {var.name}"
                    self.trial("sweep", _label(key), {**var.overrides, key: v},
                               f"{key} = {format_value(v)} must be valid{under}")
            keys.append(key)
            values.append(tuple(vals))
        return Sweep(tuple(keys), tuple(values))

    # -- variants
    def variants(self, table) -> tuple[Variant, ...]:
        if table is None:
            return (Variant(BASE_VARIANT, {}),)
        if not table:
            raise CampaignError(f"{self.path}: [variant]: empty; expected [variant.NAME] tables of settings")
        out = []
        for name, settings in table.items():
            where = f"variant.{_label(name)}"
            if not _VARIANT_NAME.fullmatch(name):
                raise CampaignError(
                    f"{self.path}: [{where}]: expected a variant name of letters, digits, _ and -"
                )
            if not isinstance(settings, dict):
                raise CampaignError(
                    f"{self.path}: [variant] {name} = {format_value(settings)}: expected a table "
                    f'of dotted keys, e.g. [variant.{name}] "topology.mode" = "static"'
                )
            for key in settings:
                self.key(where, key)
            self.trial(
                where,
                ", ".join(_label(k) for k in settings) or "(no settings)",
                settings,
                "the variant's settings must be valid",
            )
            out.append(Variant(name, dict(settings)))
        return tuple(out)

    # -- across sections
    def conflicts(self, dispersions, sweep, variants) -> None:
        owners = []
        for d in dispersions:
            owners += [(t.key, f"dispersion.{_label(d.name)}") for t in d.targets]
        if sweep is not None:
            owners += [(k, "sweep") for k in sweep.keys]
        for v in variants:
            keys = [(k, f"variant.{_label(v.name)}") for k in v.overrides]
            owners += keys
        for (a, wa), (b, wb) in itertools.combinations(owners, 2):
            if wa.startswith("variant.") and wb.startswith("variant.") and wa != wb:
                continue  # two variants set the same field: that is what variants are for
            if _overlap(a, b):
                raise CampaignError(
                    f"{self.path}: [{wb}] {_label(b)}: sets the same scenario field as [{wa}] "
                    f"{_label(a)}; expected each field varied in one place only"
                )

    def combinations(self, spec: CampaignSpec) -> None:
        """Every sweep cell under every variant must be a valid scenario (without draws)."""
        if spec.sweep is None:
            return  # each variant was checked alone
        for cell in spec.cells():
            for v in spec.variants:
                what = ", ".join(f"{k} = {format_value(x)}" for k, x in cell.items())
                self.trial(
                    "sweep",
                    "(cell)",
                    {**cell, **v.overrides},
                    f"the cell {what} under variant {v.name!r} must be valid",
                )


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _overlap(a: str, b: str) -> bool:
    """Two dotted keys touch the same scenario value (one is the other or contains it)."""

    def parts(k):
        return re.findall(r"[A-Za-z_]\w*|\[\d+\]", k)

    pa, pb = parts(a), parts(b)
    n = min(len(pa), len(pb))
    return pa[:n] == pb[:n]
