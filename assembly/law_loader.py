"""``[guidance] law`` strings: their syntax, and the class each one names (docs/laws.md).

A law string is ``"paper"`` (the project's built-in laws) or ``"TARGET:Class"``:

* ``TARGET`` a dotted module name (``"examples.leader_follower"``): imported with
  :func:`importlib.import_module` when it is importable from ``sys.path``; otherwise, when
  the repository holds the file ``<repository>/examples/leader_follower.py``, loaded from
  that file (so the repository's ``examples`` and ``tests`` folders need no installation);
* or a path to a Python file (``"examples/leader_follower.py"``, ``"/abs/law.py"``): an absolute
  path, or a path relative to the current directory, else relative to the repository.

``Class`` names a class of that module with a method ``step(t_s, own, inbox)`` and a
constructor ``Class(index, n, context, params)`` (:mod:`assembly.onboard.law`). A module loaded
from a file is registered in ``sys.modules`` under a name made of its path (Python's own
module cache), so loading the same file again returns the same class.

Every problem raises :class:`LawSpecError` whose message says what was expected, in one line
(the scenario turns it into a :class:`assembly.scenario.ScenarioError` naming the file and key).
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from pathlib import Path

from assembly.onboard.law import PAPER_LAW

__all__ = ["LawSpecError", "REPOSITORY", "parse_law_spec", "load_law_class"]

REPOSITORY = Path(__file__).resolve().parents[1]
_IDENT = r"[A-Za-z_]\w*"
_MODULE = re.compile(rf"{_IDENT}(?:\.{_IDENT})*")
_SYNTAX = ('"paper", "package.module:Class" or "path/to/file.py:Class" (a Python file, relative to the '
           'current directory or the repository)')


class LawSpecError(ValueError):
    """A ``[guidance] law`` string that names no usable law; the message says what was expected."""


def parse_law_spec(spec) -> tuple[str, str] | None:
    """Split a law string into (module or file, class name); None for ``"paper"``.

    Parameters
    ----------
    spec : object, the ``[guidance] law`` value

    Raises
    ------
    LawSpecError
        ``spec`` is not a string of the form of the module docstring.
    """
    if not isinstance(spec, str):
        raise LawSpecError(f"a string: {_SYNTAX}")
    if spec == PAPER_LAW:
        return None
    target, sep, name = spec.rpartition(":")
    target = target.strip()
    if not sep or not target or not re.fullmatch(_IDENT, name):
        raise LawSpecError(_SYNTAX)
    if not _is_file(target) and not _MODULE.fullmatch(target):
        raise LawSpecError(_SYNTAX)
    return target, name


def _is_file(target: str) -> bool:
    return target.endswith(".py") or "/" in target or "\\" in target


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def _from_file(path: Path, name: str | None = None):
    """The module of a Python file (registered in ``sys.modules``; the cached one if already loaded)."""
    path = path.resolve()
    if name is None:
        digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
        stem = re.sub(r"\W", "_", path.stem)
        name = f"assembly_user_law_{stem}_{digest}"
    cached = sys.modules.get(name)
    if cached is not None and Path(getattr(cached, "__file__", "") or "").resolve() == path:
        return cached
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise LawSpecError(f"a Python file; {path} cannot be loaded as a module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # before running it: dataclasses and pickling look their module up
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # the user's module: any failure is the user's to see
        sys.modules.pop(name, None)
        raise LawSpecError(f"a module that imports; {path} raised {_first_line(exc)}") from None
    return module


def _module(target: str):
    if _is_file(target):
        p = Path(target).expanduser()
        candidates = [p] if p.is_absolute() else list(dict.fromkeys([Path.cwd() / p, REPOSITORY / p]))
        for c in candidates:
            if c.is_file():
                return _from_file(c)
        where = " or ".join(str(c) for c in candidates)
        raise LawSpecError(f"an existing Python file (no file {where})")
    try:
        return importlib.import_module(target)
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if missing and target != missing and not target.startswith(missing + "."):
            raise LawSpecError(f"a module that imports; {target} raised {_first_line(exc)}") from None
        parts = target.split(".")
        for c in (REPOSITORY.joinpath(*parts).with_suffix(".py"), REPOSITORY.joinpath(*parts, "__init__.py")):
            if c.is_file():
                return _from_file(c, target)
        raise LawSpecError(f"an importable module (no module named {target!r} on sys.path or in the "
                           f"repository)") from None
    except (Exception, SystemExit) as exc:
        raise LawSpecError(f"a module that imports; {target} raised {_first_line(exc)}") from None


def _binds(fn, *args) -> bool:
    try:
        inspect.signature(fn).bind(*args)
    except TypeError:
        return False
    except ValueError:  # no signature (a builtin): let the call decide
        return True
    return True


def load_law_class(spec: str) -> type | None:
    """The class a law string names, checked to implement the law interface; None for ``"paper"``.

    Parameters
    ----------
    spec : str, the ``[guidance] law`` value

    Raises
    ------
    LawSpecError
        A malformed string, a module or file that does not import, a missing name, or a name
        that is not a class with ``step(t_s, own, inbox)`` and ``Class(index, n, context, params)``.
    """
    parsed = parse_law_spec(spec)
    if parsed is None:
        return None
    target, name = parsed
    module = _module(target)
    cls = getattr(module, name, None)
    if cls is None:
        classes = sorted(k for k, v in vars(module).items()
                         if inspect.isclass(v) and callable(getattr(v, "step", None)))
        have = f" (it has: {', '.join(classes)})" if classes else ""
        raise LawSpecError(f"a class {name} in {target}{have}")
    if not inspect.isclass(cls):
        raise LawSpecError(f"a class; {target}:{name} is a {type(cls).__name__}")
    step = getattr(cls, "step", None)
    if not callable(step):
        raise LawSpecError(f"a class with a method step(t_s, own, inbox); {name} has none")
    if not _binds(step, None, 0.0, None, None):
        raise LawSpecError(f"a method step(self, t_s, own, inbox); {name}.step{inspect.signature(step)}")
    if not _binds(cls, 0, 1, None, {}):
        raise LawSpecError(f"a constructor {name}(index, n, context, params); {name}{inspect.signature(cls)}")
    return cls
