"""The code base stays lint-clean and its public interface documented.

* ``ruff check`` (the rules of ``[tool.ruff]`` in pyproject.toml: E, F, W, B, I at 110
  characters) reports nothing over aircraft/, assembly/, simbase/, scripts/ and tests/;
  a probe line one character too long is reported, so the check reads that configuration.
* Every public module of aircraft/, assembly/ and simbase/ (packages too; a module is public
  when no part of its dotted name starts with ``_``) has a module docstring and an
  ``__all__`` whose names are unique and all exist.
* numpydoc's parameter checks PR01/PR02 on every public function and class named in those
  ``__all__`` lists and on the public methods (and ``__init__``) of those classes: where a
  docstring has a "Parameters" section, it names only parameters of the signature, and every
  parameter of the signature but ``self``/``cls``/``*args``/``**kwargs`` is in it. The checker
  itself is shown to flag a missing and an unknown parameter.
"""
from __future__ import annotations

import importlib
import inspect
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from numpydoc.docscrape import get_doc_object
from numpydoc.validate import Validator

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("aircraft", "assembly", "simbase")
LINTED = (*PACKAGES, "scripts", "tests")
LINE_LENGTH = 110  # [tool.ruff] line-length


def _ruff(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", *args], cwd=REPO,
                          input=stdin, capture_output=True, text=True, timeout=120)


def test_ruff_reports_nothing():
    proc = _ruff(*LINTED)
    assert proc.returncode == 0, f"ruff check {' '.join(LINTED)}:\n{proc.stdout}{proc.stderr}"


def test_ruff_reads_the_project_configuration():
    """A line of exactly the limit passes, one character more is E501."""
    probe = "x = 1\n"
    fits = f'y = "{"a" * (LINE_LENGTH - 6)}"\n'
    too_long = f'y = "{"a" * (LINE_LENGTH - 5)}"\n'
    assert len(fits) - 1 == LINE_LENGTH
    assert _ruff("--stdin-filename", "tests/lint_probe.py", "-", stdin=probe + fits).returncode == 0
    proc = _ruff("--stdin-filename", "tests/lint_probe.py", "-", stdin=probe + too_long)
    assert proc.returncode == 1 and "E501" in proc.stdout, proc.stdout + proc.stderr


def _public_modules() -> list[str]:
    names = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if not any(p.startswith("_") for p in parts):
                names.append(".".join(parts))
    return names


MODULES = _public_modules()


def test_the_module_list_covers_every_package():
    assert set(PACKAGES) <= set(MODULES)
    assert all(any(m.startswith(f"{pkg}.") for m in MODULES) for pkg in PACKAGES)


@pytest.mark.parametrize("name", MODULES)
def test_public_module_has_a_docstring_and_a_complete_all(name):
    module = importlib.import_module(name)
    assert (module.__doc__ or "").strip(), f"{name}: no module docstring"
    assert "__all__" in vars(module), f"{name}: no __all__"
    names = list(module.__all__)
    assert all(isinstance(n, str) for n in names), f"{name}.__all__: {names}"
    assert len(set(names)) == len(names), f"{name}.__all__ lists a name twice"
    missing = [n for n in names if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names what the module does not have: {missing}"


def _unwrap(obj):
    """The Python function behind a numba dispatcher (its docstring and signature)."""
    return getattr(obj, "py_func", obj)


def parameter_errors(obj) -> list[str]:
    """numpydoc PR01 (signature parameter not documented) and PR02 (documented parameter not in
    the signature) of ``obj``, when its docstring has a "Parameters" section.

    The documented names are numpydoc's (``a, b : type`` documents ``a`` and ``b``); the
    signature's are :func:`inspect.signature`'s, without ``self``/``cls`` and the variadic
    parameters, which need not be documented (they may be, as ``*args``/``**kwargs``).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpydoc warns on sections it does not know
        documented = list(Validator(get_doc_object(obj)).doc_parameters)
    if not documented:
        return []
    params = inspect.signature(obj).parameters
    stars = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    required = [p for p, v in params.items() if p not in ("self", "cls") and v.kind not in stars]
    known = set(params) | {stars[v.kind] + p for p, v in params.items() if v.kind in stars}
    errors = [f"PR01 {p!r} not documented" for p in required if p not in documented]
    errors += [f"PR02 {p!r} documented but not a parameter" for p in documented if p not in known]
    return errors


def _documented_objects():
    """(qualified name, object) of every public function/class in an ``__all__`` and of the
    public methods of those classes, each object once."""
    seen, out = set(), []

    def add(qualname, obj):
        if id(obj) not in seen:
            seen.add(id(obj))
            out.append((qualname, obj))

    for name in MODULES:
        module = importlib.import_module(name)
        for attr in module.__all__:
            obj = _unwrap(getattr(module, attr))
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            add(f"{obj.__module__}.{obj.__qualname__}", obj)
            if inspect.isclass(obj):
                for key, member in vars(obj).items():
                    if key.startswith("_") and key != "__init__":
                        continue
                    if isinstance(member, (staticmethod, classmethod)):
                        member = member.__func__
                    member = _unwrap(member)
                    if inspect.isfunction(member):
                        add(f"{obj.__module__}.{obj.__qualname__}.{key}", member)
    return out


def test_documented_parameters_match_the_signatures():
    objects = _documented_objects()
    bad = [f"{qualname}: {e}" for qualname, obj in objects for e in parameter_errors(obj)]
    assert not bad, "\n".join(bad)
    # not vacuous: every package has documented parameters that were compared
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compared = {q.split(".")[0] for q, obj in objects if Validator(get_doc_object(obj)).doc_parameters}
    assert compared == set(PACKAGES), compared


def _probe(a, b, *args, c=1, **kwargs):
    """Probe.

    Parameters
    ----------
    a : int
    d : int
    """


def _probe_ok(self, a, b, *args, **kwargs):
    """Probe.

    Parameters
    ----------
    a, b : int
    **kwargs
        Passed on.
    """


def _probe_no_section(a, b):
    """Probe without a Parameters section: nothing to compare."""


def test_the_parameter_check_flags_missing_and_unknown_names():
    assert parameter_errors(_probe) == ["PR01 'b' not documented", "PR01 'c' not documented",
                                        "PR02 'd' documented but not a parameter"]
    assert parameter_errors(_probe_ok) == []
    assert parameter_errors(_probe_no_section) == []
