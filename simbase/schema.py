"""Declared parameters: each field's type, unit, range, default and meaning, stated once.

A parameter section is a frozen dataclass derived from :class:`Section` whose fields are
made with :func:`param`. The declaration is the whole contract:

* :meth:`Section.__post_init__` validates every field (exact type: a bool is not a number
  and a string is not a bool; finiteness; range; fixed lengths) and then the section's own
  cross-field rules (:meth:`Section.check`), so an invalid section cannot be built, from a
  file or from Python;
* :func:`load_section` builds a section from one table of a TOML file, strictly: a key that
  is not declared, a value of the wrong type or out of range raises :class:`ConfigError`
  with ONE line naming the file, ``[section] key``, the value and what was expected;
* :func:`describe` lists every field for the documentation (type, unit, range, default,
  meaning), so the documented table is generated from the code and cannot drift.

Angles are declared in radians (field ``name_rad``) and written in files in degrees (key
``name_deg``, ``file_unit="deg"``); either key is accepted, never both.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

__all__ = [
    "ConfigError", "FieldError", "Section", "param", "load_section", "describe", "FieldDoc",
    "format_value", "section_fields", "Described",
]

DEG_PER_RAD = 180.0 / math.pi


class ConfigError(ValueError):
    """A configuration file or value is invalid; the message is one line saying where and why."""


class FieldError(ValueError):
    """A field of a section is invalid (raised while building a section).

    Attributes
    ----------
    key : str
        The field's key as written in files (``bank_limit_deg``), possibly with an index.
    value : object
        The offending value, in file units.
    expected : str
        What was expected, in words.
    """

    def __init__(self, key: str, value: Any, expected: str):
        self.key, self.value, self.expected = key, value, expected
        super().__init__(f"{key} = {format_value(value)}: expected {expected}")


class Described(str):
    """A value described in words in a message (``"4 rows"``), printed without quotes."""


def _toml_like(v) -> str:
    if isinstance(v, Described):
        return str(v)
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, (float, np.floating)):
        return f"{float(v):g}"
    if isinstance(v, np.ndarray):
        return _toml_like(v.tolist())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_like(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_like(x)}" for k, x in v.items()) + " }"
    return repr(v)


def format_value(v: Any) -> str:
    """A short, one-line, TOML-like rendering of a value for messages."""
    text = _toml_like(v).replace("\n", " ")
    return text if len(text) <= 80 else text[:77] + "..."


# ---------------------------------------------------------------------------- declaration
_KINDS = ("float", "int", "bool", "str", "vector", "array", "custom")


def param(default: Any = dataclasses.MISSING, doc: str = "", *, unit: str = "", kind: str | None = None,
          lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
          choices: tuple | None = None, length: int | None = None, shape: tuple | None = None,
          file_unit: str | None = None, parse: Callable | None = None, type_text: str | None = None,
          default_text: str | None = None, source: str = "choice", required: bool = False,
          optional: bool = False, allow_inf: bool = False):
    """Declare one field of a :class:`Section`.

    Parameters
    ----------
    default : object
        The default value, in internal (SI, radian) units. Omit with ``required=True``.
    doc : str
        One line: what the field means (and, for a paper value, which table or section).
    unit : str
        Internal unit of the value (``"m/s"``, ``"rad"``, ``"1"``); ``""`` for none.
    kind : {"float", "int", "bool", "str", "vector", "array", "custom"}, optional
        Inferred from the default when omitted (a tuple of floats is a "vector").
    lo, hi : float, optional
        Range bounds in internal units.
    lo_open, hi_open : bool
        Make the bounds strict.
    choices : tuple of str, optional
        Allowed strings (kind "str").
    length : int, optional
        Fixed length of a "vector".
    shape : tuple, optional
        Shape of an "array"; ``"N"`` stands for the number of aircraft (checked by the caller).
    file_unit : {"deg"}, optional
        The unit written in files: a ``name_rad`` field is read from ``name_deg`` in degrees.
    parse : callable, optional
        For kind "custom": ``parse(value) -> value`` raising :class:`FieldError` (or
        ``ValueError``) for a bad value; applied on loading and on construction.
    type_text, default_text : str, optional
        How the type and the default read in the documentation (custom kinds, derived defaults).
    source : {"paper", "choice", "standard", "data"}
        Where the default comes from (documentation).
    required : bool
        The field has no default: a file must give it.
    optional : bool
        ``None`` is a valid value (the default is then derived from other fields; say how in
        ``default_text``).
    allow_inf : bool
        ``inf`` is a valid value of a "float" field (e.g. "never", "no limit").
    """
    if kind is None:
        kind = _infer_kind(default)
    if kind not in _KINDS:
        raise ValueError(f"param kind {kind!r}; expected one of {_KINDS}")
    meta = dict(doc=doc, unit=unit, kind=kind, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open,
                choices=choices, length=length, shape=shape, file_unit=file_unit, parse=parse,
                type_text=type_text, default_text=default_text, source=source, optional=optional,
                allow_inf=allow_inf)
    if required or default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, (list, dict, np.ndarray)):
        value = default
        return dataclasses.field(default_factory=lambda: _copy(value), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _copy(v):
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, dict):
        return dict(v)
    return list(v)


def _infer_kind(default) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "str"
    if isinstance(default, tuple):
        return "vector"
    if isinstance(default, np.ndarray):
        return "array"
    return "custom"


def section_fields(cls) -> list[dataclasses.Field]:
    """The declared fields of a section class (those made with :func:`param`)."""
    return [f for f in dataclasses.fields(cls) if "kind" in f.metadata]


def file_key(f: dataclasses.Field) -> str:
    """The key of a field as written in files (``bank_limit_deg`` for ``bank_limit_rad``)."""
    if f.metadata.get("file_unit") == "deg" and f.name.endswith("_rad"):
        return f.name[: -len("_rad")] + "_deg"
    return f.name


def _to_file_units(f: dataclasses.Field, v):
    if f.metadata.get("file_unit") == "deg":
        if isinstance(v, tuple):
            return tuple(x * DEG_PER_RAD for x in v)
        if isinstance(v, np.ndarray):
            return v * DEG_PER_RAD
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return v * DEG_PER_RAD
    return v


def _range_text(f: dataclasses.Field) -> str:
    m = f.metadata
    lo, hi = m["lo"], m["hi"]
    if lo is None and hi is None:
        return ""
    scale = DEG_PER_RAD if m.get("file_unit") == "deg" else 1.0
    a = "(-inf" if lo is None else ("(" if m["lo_open"] else "[") + f"{lo * scale:g}"
    b = "inf)" if hi is None else f"{hi * scale:g}" + (")" if m["hi_open"] else "]")
    return f"{a}, {b}"


def _unit_text(f: dataclasses.Field) -> str:
    return "deg" if f.metadata.get("file_unit") == "deg" else f.metadata.get("unit", "")


# ---------------------------------------------------------------------------- validation
def _check_number(f, key, v, integer: bool):
    m = f.metadata
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise FieldError(key, _to_file_units(f, v), "an integer" if integer else "a number")
    if integer and not isinstance(v, (int, np.integer)):
        raise FieldError(key, v, "an integer")
    if math.isnan(v) or (math.isinf(v) and not m.get("allow_inf")):
        raise FieldError(key, _to_file_units(f, v), "a finite number")
    lo, hi = m["lo"], m["hi"]
    bad = ((lo is not None and (v < lo or (m["lo_open"] and v == lo)))
           or (hi is not None and (v > hi or (m["hi_open"] and v == hi))))
    if bad:
        unit = _unit_text(f)
        raise FieldError(key, _to_file_units(f, v), f"a value in {_range_text(f)}"
                         + (f" {unit}" if unit not in ("", "1") else ""))
    return int(v) if integer else float(v)


def _check_value(f: dataclasses.Field, v, n: int | None = None):
    """Validate and normalise one value (internal units); raise FieldError naming the file key."""
    m = f.metadata
    key = file_key(f)
    kind = m["kind"]
    if v is None and m["optional"]:
        return None
    if kind == "float":
        return _check_number(f, key, v, integer=False)
    if kind == "int":
        return _check_number(f, key, v, integer=True)
    if kind == "bool":
        if not isinstance(v, (bool, np.bool_)):
            raise FieldError(key, v, "true or false")
        return bool(v)
    if kind == "str":
        if not isinstance(v, str):
            one_of = f": one of {', '.join(m['choices'])}" if m["choices"] else ""
            raise FieldError(key, v, "a string" + one_of)
        if m["choices"] and v not in m["choices"]:
            raise FieldError(key, v, f"one of {', '.join(repr(c) for c in m['choices'])}")
        return v
    if kind == "vector":
        if isinstance(v, (str, bytes, Mapping)) or not hasattr(v, "__len__"):
            raise FieldError(key, _to_file_units(f, v), _vector_text(f))
        out = []
        for k, x in enumerate(v):
            out.append(_check_number(f, f"{key}[{k}]", x, integer=False))
        if m["length"] is not None and len(out) != m["length"]:
            raise FieldError(key, _to_file_units(f, tuple(v)), _vector_text(f))
        return tuple(out)
    if kind == "array":
        return _check_array(f, key, v, n)
    if kind == "custom":
        parse = m["parse"]
        if parse is None:
            return v
        try:
            return parse(v)
        except FieldError as exc:  # exc.key is a suffix of the field's key: "", "[2]", ".drag"
            raise FieldError(key + exc.key, exc.value, exc.expected) from None
        except (TypeError, ValueError) as exc:  # the message says what was expected
            raise FieldError(key, v, str(exc)) from None
    raise AssertionError(kind)


def _vector_text(f) -> str:
    n = f.metadata["length"]
    return f"a list of {n} numbers" if n is not None else "a list of numbers"


def _shape_text(shape) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ")"


def _check_array(f, key, v, n):
    shape = tuple(n if (s == "N" and n is not None) else s for s in f.metadata["shape"])
    expected = (f"numbers of shape {_shape_text(f.metadata['shape'])}"
                + (f" with N = {n}" if n is not None else ""))

    def walk(x, depth, path):
        if depth == len(shape):
            _check_number(f, key + path, x, integer=False)
            return
        if isinstance(x, (str, bytes, Mapping)) or not isinstance(x, (list, tuple, np.ndarray)):
            raise FieldError(key + path, x, expected)
        want = shape[depth]
        if isinstance(want, int) and len(x) != want:
            raise FieldError(key + path, x, f"{want} entries ({expected})")
        for k, xk in enumerate(x):
            walk(xk, depth + 1, f"{path}[{k}]")

    if isinstance(v, np.ndarray):
        a = np.array(v, dtype=float)
        if a.ndim != len(shape) or any(isinstance(s, int) and s != d for s, d in zip(shape, a.shape)):
            raise FieldError(key, v, expected)
        for idx in zip(*np.nonzero(~np.isfinite(a))):
            raise FieldError(key + "".join(f"[{k}]" for k in idx), float(a[idx]), "a finite number")
        lohi = (f.metadata["lo"], f.metadata["hi"])
        if lohi != (None, None):
            for idx in np.ndindex(a.shape):
                _check_number(f, key + "".join(f"[{k}]" for k in idx), float(a[idx]), integer=False)
    else:
        walk(v, 0, "")
        a = np.array(v, dtype=float)
        if a.ndim != len(shape):
            raise FieldError(key, v, expected)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Section:
    """Base of every declared parameter section (see the module docstring).

    Subclasses are frozen dataclasses whose fields are made with :func:`param`; they may
    override :meth:`check` for rules across fields, raising :class:`FieldError`.
    """

    def __post_init__(self):
        n = self._n_aircraft()
        for f in section_fields(type(self)):
            v = getattr(self, f.name)
            object.__setattr__(self, f.name, _check_value(f, v, n))
        self.check()

    def _n_aircraft(self) -> int | None:
        """The fleet size arrays of shape ("N", ...) must have (None: any)."""
        return None

    def check(self) -> None:
        """Cross-field rules of the section (override); raise :class:`FieldError`."""

    def replace(self, **changes):
        """A copy with fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def field_doc(cls, name: str) -> str:
        for f in section_fields(cls):
            if f.name == name:
                return f.metadata["doc"]
        raise KeyError(name)


# ---------------------------------------------------------------------------- loading
def load_section(cls, table: Any, section: str, file: Path | str, *, n: int | None = None,
                 exclude: Mapping[str, str] | None = None, extra: Mapping[str, Any] | None = None):
    """Build section ``cls`` from one TOML table, strictly.

    Parameters
    ----------
    cls : Section subclass
    table : object
        The parsed TOML value of ``[section]`` (must be a table; absent = ``{}``).
    section : str
        The section's name in files (for messages).
    file : path
        The file (for messages).
    n : int, optional
        Number of aircraft, for arrays of shape ("N", ...).
    exclude : {key: reason}, optional
        Declared fields a file may not set in this section, with the reason (the message).
    extra : mapping, optional
        Values for fields that are not read from the table (set by the caller).

    Raises
    ------
    ConfigError
        One line: ``FILE: [section] key = value: expected ...``.
    """
    where = f"{file}: [{section}]"
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table of keys, got {format_value(table)} "
                          f"({type(table).__name__})")
    fields = {f.name: f for f in section_fields(cls)}
    by_key = {}
    for f in fields.values():
        by_key[file_key(f)] = f
        by_key.setdefault(f.name, f)
    kwargs: dict[str, Any] = {}
    given: dict[str, str] = {}
    for key, value in table.items():
        f = by_key.get(key)
        if f is None:
            valid = ", ".join(sorted(file_key(g) for g in fields.values()
                                     if file_key(g) not in (exclude or {})))
            raise ConfigError(f"{where} {key}: unknown key (expected one of: {valid})")
        if exclude and (key in exclude or f.name in exclude):
            raise ConfigError(f"{where} {key}: {exclude.get(key) or exclude.get(f.name)}")
        if f.name in given:
            raise ConfigError(f"{where} {key}: given together with {given[f.name]}; "
                              "expected only one of them")
        given[f.name] = key
        if key != f.name and f.metadata.get("file_unit") == "deg":
            value = _from_degrees(f, key, value, where)
        kwargs[f.name] = value
    kwargs.update(extra or {})
    missing = [file_key(f) for f in fields.values()
               if f.name not in kwargs and f.default is dataclasses.MISSING
               and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{where} {missing[0]}: missing (required)")
    try:
        if n is not None and "n_aircraft" in {g.name for g in dataclasses.fields(cls)}:
            kwargs.setdefault("n_aircraft", n)
        return cls(**kwargs)
    except FieldError as exc:
        raise ConfigError(f"{where} {exc}") from None


def _from_degrees(f, key, value, where):
    """Convert a ``_deg`` value to radians after checking it is numeric (messages in degrees)."""
    kind = f.metadata["kind"]

    def num(x, k):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ConfigError(f"{where} {k} = {format_value(x)}: expected a number (degrees)")
        if not math.isfinite(x):
            raise ConfigError(f"{where} {k} = {format_value(x)}: expected a finite number (degrees)")
        return x / DEG_PER_RAD

    if kind == "float":
        return num(value, key)
    if kind == "vector":
        if not isinstance(value, list):
            raise ConfigError(f"{where} {key} = {format_value(value)}: expected a list of numbers (degrees)")
        return tuple(num(x, f"{key}[{i}]") for i, x in enumerate(value))
    if kind == "array":
        def walk(x, k):
            if isinstance(x, list):
                return [walk(xi, f"{k}[{i}]") for i, xi in enumerate(x)]
            return num(x, k)
        return walk(value, key)
    return value


# ---------------------------------------------------------------------------- documentation
@dataclass(frozen=True)
class FieldDoc:
    """One documented field: how it reads in the generated table."""

    section: str
    key: str
    type: str
    unit: str
    range: str
    default: str
    meaning: str
    source: str
    default_is_value: bool = True  # False: the default is a rule in words (derived or required)


def _type_text(f) -> str:
    m = f.metadata
    if m["type_text"]:
        return m["type_text"]
    kind = m["kind"]
    if kind == "vector":
        return f"{m['length']} numbers" if m["length"] else "numbers"
    if kind == "array":
        return "array " + _shape_text(m["shape"]).replace("'", "")
    if kind == "str" and m["choices"]:
        return " \\| ".join(f'"{c}"' for c in m["choices"])
    return {"float": "number", "int": "integer", "bool": "bool", "str": "string"}.get(kind, kind)


def _default_text(f) -> str:
    m = f.metadata
    if m["default_text"] is not None:
        return m["default_text"]
    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
        return "required"
    v = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    v = _to_file_units(f, v)
    return _toml_text(v)


def _toml_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (tuple, list, np.ndarray)):
        return "[" + ", ".join(_toml_text(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_text(x)}" for k, x in v.items()) + "}"
    return str(v)


def _is_required(f) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def describe(cls, section: str) -> list[FieldDoc]:
    """Every field of section ``cls`` as it reads in the documentation, in declaration order."""
    out = []
    for f in section_fields(cls):
        m = f.metadata
        out.append(FieldDoc(section=section, key=file_key(f), type=_type_text(f), unit=_unit_text(f),
                            range=_range_text(f) or (", ".join(m["choices"]) if m["choices"] else ""),
                            default=_default_text(f), meaning=m["doc"], source=m["source"],
                            default_is_value=m["default_text"] is None and not _is_required(f)))
    return out
