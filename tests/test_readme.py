"""The README leads to things that exist: its commands run, its links resolve, its example works.

* every command of the README's ``bash`` blocks names an existing module or script, and its
  arguments parse: the command's own ``main`` is called with its ``sys.argv``, and
  ``argparse.ArgumentParser.parse_args`` stops it right after parsing (nothing is flown);
* what a command names exists and loads: a scenario with its ``--set`` overrides
  (``load_scenario``), a campaign spec (``load_campaign``), a generated fleet's arguments, a trim
  speed, every file path (or it is written by an earlier command, ``--out``), ``pip``'s extras,
  ``pytest``'s options (a ``--collect-only`` run of this file);
* the README starts with the install-and-run and install-and-test commands, and the second is
  exactly the command CI runs (``.ci/run``);
* every relative link and image of the README and of ``docs/*.md`` points at an existing file,
  and at an existing heading or anchor; every repository path the README quotes exists;
* the README's Python example runs as written, and prints what it says it prints.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import io
import re
import shlex
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path
from unittest import mock

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = REPO / "docs"
FDMS = ("analytic", "jsbsim")
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.M | re.S)
SEPARATORS = ("&&", "||", ";", "|")
PATH_SUFFIXES = (".toml", ".csv", ".json", ".py", ".md", ".acmi", ".png")
REPO_DIRS = ("aircraft", "assembly", "simbase", "data", "docs", "scripts", "tests")
OUTPUT_OPTIONS = ("--out",)  # what a command writes, not what it reads


# ---------------------------------------------------------------------------- the README's commands
def code_blocks(text: str) -> list[tuple[str, str]]:
    """``[(info string, body)]`` of every fenced code block of a Markdown text."""
    return [(m.group(1).strip(), m.group(2)) for m in FENCE.finditer(text)]


def shell_commands(text: str) -> list[list[str]]:
    """Every command of the ``bash`` blocks, split into words as the shell would (``&&``,
    ``||``, ``;`` and ``|`` separate commands; comments and line continuations are honoured)."""
    out = []
    for lang, body in code_blocks(text):
        if lang not in ("bash", "sh", "shell"):
            continue
        for line in body.replace("\\\n", " ").splitlines():
            cmd: list[str] = []
            for word in [*shlex.split(line, comments=True), "&&"]:
                if word in SEPARATORS:
                    if cmd:
                        out.append(cmd)
                    cmd = []
                else:
                    cmd.append(word)
    return out


class CommandError(AssertionError):
    """A README command that would not run as written."""


class _Parsed(BaseException):
    """Raised right after a CLI's parser has read its arguments, so that nothing else runs (a
    BaseException, so that no ``except Exception`` of the CLI can swallow it)."""

    def __init__(self, namespace=None, error: str | None = None):
        super().__init__(error)
        self.namespace, self.error = namespace, error


@contextlib.contextmanager
def _stop_after_parsing():
    original = argparse.ArgumentParser.parse_args

    def parse_args(self, args=None, namespace=None):
        said = io.StringIO()
        try:
            with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
                ns = original(self, args, namespace)
        except SystemExit as exc:  # argparse's error() (usage and message) or --help
            raise _Parsed(error=said.getvalue().strip() or f"exit status {exc.code}") from None
        except Exception as exc:  # a parser whose error() raises (aircraft.trim)
            raise _Parsed(error=f"{type(exc).__name__}: {exc}") from None
        raise _Parsed(ns)

    with mock.patch.object(argparse.ArgumentParser, "parse_args", parse_args):
        yield


def parse_command(main, prog: str, args: list[str]) -> argparse.Namespace:
    """The namespace ``main`` parses from ``args`` (as ``prog ARGS`` on the command line)."""
    with _stop_after_parsing(), mock.patch.object(sys, "argv", [prog, *args]):
        try:
            main()
        except _Parsed as parsed:
            if parsed.error is not None:
                raise CommandError(f"{prog} {shlex.join(args)}: {parsed.error}") from None
            return parsed.namespace
    raise CommandError(f"{prog}: main() returned without parsing its arguments")


def module_main(name: str):
    """The ``main`` that ``python -m name`` runs (a package runs its ``__main__``)."""
    try:
        spec = importlib.util.find_spec(name)
    except ModuleNotFoundError:
        spec = None
    if spec is None:
        raise CommandError(f"python -m {name}: no such module")
    if spec.submodule_search_locations is not None:
        name += ".__main__"
    main = getattr(importlib.import_module(name), "main", None)
    if main is None:
        raise CommandError(f"python -m {name}: the module has no main() to check its arguments with")
    return main


def script_main(path: Path, args: list[str]):
    """The ``main`` of a script, or None for a script without arguments to parse."""
    if not path.is_file():
        raise CommandError(f"python {path.relative_to(REPO)}: no such script")
    if "argparse" not in path.read_text(encoding="utf-8"):
        if args:
            raise CommandError(f"python {path.relative_to(REPO)}: takes no arguments, given {args}")
        return None
    name = f"_readme_script_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses resolve annotations through the module
    spec.loader.exec_module(mod)
    if not hasattr(mod, "main"):
        raise CommandError(f"python {path.relative_to(REPO)}: the script has no main() to check with")
    return mod.main


class Produced(dict):
    """``{path: stand-in}`` of what earlier commands write (``--out``): a generated scenario's
    stand-in is the same file written into a temporary folder; an output folder has none."""

    def __init__(self, tmp: Path):
        super().__init__()
        self.tmp = tmp

    def covers(self, path: Path) -> bool:
        return any(path == p or p in path.parents for p in self)

    def add_output(self, value) -> None:
        if value is not None:
            self.setdefault((REPO / value).resolve(), None)


def _input(value, produced: Produced, cmd: str) -> Path | None:
    """The file a command reads: the repository's, or an earlier command's stand-in (None: an
    earlier command writes it, but the check cannot tell what)."""
    path = (REPO / value).resolve()
    if path.exists():
        return path
    if produced.covers(path):
        return produced.get(path)
    raise CommandError(f"{cmd}: {value}: no such file, and no earlier command writes it")


def _is_path(value: str) -> bool:
    return "/" in value or value.endswith(PATH_SUFFIXES)


def _check_paths(words: list[str], produced: Produced, cmd: str) -> None:
    """Every word that is a file path names an existing file, or one an earlier command writes
    (the values of the output options are what this command writes)."""
    previous = None
    for word in words:
        option, eq, value = word.partition("=") if word.startswith("--") else ("", "", word)
        if not eq:
            option, value = (previous or ""), word
        previous = word
        if option in OUTPUT_OPTIONS or value.startswith("-") or "://" in value:
            continue
        if _is_path(value):
            _input(value, produced, cmd)


def _check_python_module(name: str, args: list[str], produced: Produced, cmd: str) -> None:
    if name == "pytest":  # the suite's own runner: its options are checked by collecting this file
        if args:
            _check_pytest(args, cmd)
        return
    ns = parse_command(module_main(name), f"python -m {name}", args)
    if name == "assembly.run":
        from assembly import run
        from assembly.scenario import load_scenario

        run.check_args(ns)
        overrides = run.parse_overrides(ns.set)
        if ns.turbulence is not None:
            overrides["wind.severity"] = ns.turbulence
        scenario = _input(ns.scenario, produced, cmd) if _is_path(ns.scenario) else ns.scenario
        if scenario is not None:
            load_scenario(scenario, overrides)
    elif name == "assembly.plan":
        from assembly.scenario import load_scenario

        scenario = _input(ns.scenario, produced, cmd) if _is_path(ns.scenario) else ns.scenario
        if scenario is not None:
            load_scenario(scenario)
    elif name == "assembly.campaign":
        from assembly.campaign.spec import load_campaign

        spec = _input(ns.spec, produced, cmd) if _is_path(ns.spec) else ns.spec
        if spec is not None:
            load_campaign(spec)
    elif name == "assembly.scenario":
        from assembly.scenario import load_scenario

        if ns.command == "generate":
            from assembly.scenario.generate import generate

            stand_in = produced.tmp / f"{len(produced)}" / Path(ns.out).name
            stand_in.parent.mkdir()
            stand_in.write_text(generate(ns.n, ns.layout, ns.formation, ns.seed, ns.g1), encoding="utf-8")
            load_scenario(stand_in)  # what is written must load, as the command checks
            produced[(REPO / ns.out).resolve()] = stand_in
            return
        scenario = _input(ns.file, produced, cmd)
        if scenario is not None:
            load_scenario(scenario)
    elif name == "aircraft.trim":
        from aircraft.trim import parse_speeds

        if ns.fdm not in FDMS:
            raise CommandError(f"{cmd}: --fdm {ns.fdm}: expected one of {FDMS}")
        parse_speeds(ns.speed)
    produced.add_output(getattr(ns, "out", None))


def _check_pytest(args: list[str], cmd: str) -> None:
    collect = ["--collect-only", "-q", "-p", "no:cacheprovider", str(Path(__file__).relative_to(REPO))]
    r = subprocess.run([sys.executable, "-m", "pytest", *args, *collect],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    if r.returncode not in (0, 5):  # 5: nothing collected (e.g. -m slow on this file)
        said = (r.stderr or r.stdout).strip()[-500:]
        raise CommandError(f"{cmd}: pytest exit status {r.returncode}: {said}")


def _check_pip(args: list[str], cmd: str) -> None:
    if args[:1] != ["install"] or not args[1:]:
        raise CommandError(f"{cmd}: only `pip install [-e] .[extras]` is checked")
    targets = [a for a in args[1:] if not a.startswith("-")]
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"].get("optional-dependencies", {})
    for target in targets:
        m = re.fullmatch(r"\.(?:\[([\w,-]+)\])?", target)
        if not m:
            raise CommandError(f"{cmd}: {target}: expected the project itself, . or .[extras]")
        for extra in filter(None, (m.group(1) or "").split(",")):
            if extra not in extras:
                raise CommandError(f"{cmd}: [{extra}]: no such extra in pyproject.toml")
    if not set(args[1:]) - set(targets) <= {"-e", "--editable"}:
        raise CommandError(f"{cmd}: unexpected pip options")


def check_command(words: list[str], produced: Produced) -> None:
    """Raise CommandError (or the loader's own error) if the command would not run as written;
    nothing is run."""
    cmd = shlex.join(words)
    program, args = words[0], words[1:]
    if program == "pip":
        _check_pip(args, cmd)
        return
    if program != "python":
        raise CommandError(f"{cmd}: no check for the program {program!r}; add one to tests/test_readme.py")
    if args[:1] == ["-m"] and len(args) >= 2:
        _check_paths(args[2:], produced, cmd)
        _check_python_module(args[1], args[2:], produced, cmd)
        return
    if not args or not args[0].endswith(".py"):
        raise CommandError(f"{cmd}: expected python -m MODULE ... or python SCRIPT.py ...")
    _check_paths(args[1:], produced, cmd)
    main = script_main(REPO / args[0], args[1:])
    if main is not None:
        ns = parse_command(main, f"python {args[0]}", args[1:])
        produced.add_output(getattr(ns, "out", None))


def check_commands(text: str) -> int:
    """Check every command of a README text in order; returns how many there are."""
    commands = shell_commands(text)
    with tempfile.TemporaryDirectory() as tmp:
        produced = Produced(Path(tmp))
        for words in commands:
            check_command(words, produced)
    return len(commands)


def test_every_code_block_of_the_readme_is_bash_or_python():
    """So that no command can hide from the checks below in an unlabelled block."""
    langs = [lang for lang, _ in code_blocks(README.read_text(encoding="utf-8"))]
    assert langs and set(langs) <= {"bash", "python"}, langs


def test_the_readme_starts_with_install_and_run_and_install_and_test_and_ci_runs_the_second():
    text = README.read_text(encoding="utf-8")
    lang, body = code_blocks(text)[0]
    assert text.startswith("```bash\n") and lang == "bash"
    assert body.splitlines() == ["pip install -e . && python -m assembly.run --fdm jsbsim",
                                 'pip install -e ".[test]" && python -m pytest']
    ci = [line for line in (REPO / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.startswith("#") and not line.startswith(("set ", "cd "))]
    assert ci == [body.splitlines()[1]]


def test_every_readme_command_names_what_exists_and_its_arguments_parse():
    assert check_commands(README.read_text(encoding="utf-8")) >= 15


@pytest.mark.parametrize("command, why", [
    ("python -m assembly.run --fdm analytic --no-such-flag", "unrecognized arguments"),
    ("python -m assembly.run --fdm fast", "invalid choice"),
    ("python -m assembly.run --scenario data/scenarios/no_such.toml", "no such file"),
    ("python -m assembly.run --scenario no_such_scenario", "no_such_scenario"),
    ("python -m assembly.run --set comms.no_such_key=1", "no_such_key"),
    ("python -m assembly.campaign no_such_campaign --out runs/x", "no_such_campaign"),
    ("python -m assembly.scenario generate --n 20 --layout spiral --out x.toml", "invalid choice"),
    ("python -m assembly.scenario check never_written.toml", "no such file"),
    ("python -m aircraft.trim --fdm analytic --speed fast", "fast"),
    ("python -m aircraft.trim --fdm analytic --mach 0.5", "unrecognized arguments"),
    ("python -m assembly.no_such_module", "no such module"),
    ("python scripts/no_such_script.py", "no such script"),
    ("python scripts/scenario_keys.py --no-such-flag", "unrecognized arguments"),
    ('pip install -e ".[no_such_extra]"', "no such extra"),
    ("python -m pytest --no-such-pytest-option", "exit status 4"),
    ("ruff check .", "no check for the program"),
])
def test_a_command_naming_an_unknown_flag_or_a_missing_file_fails_the_check(command, why):
    """The check catches what it is for: each command here is broken in one way."""
    with pytest.raises(Exception, match=re.escape(why)):
        check_commands(f"```bash\n{command}\n```\n")


def test_a_file_written_by_an_earlier_command_counts_as_existing():
    text = ("```bash\npython -m assembly.scenario generate --n 8 --out runs/readme_check/eight.toml\n"
            "python -m assembly.scenario check runs/readme_check/eight.toml\n"
            "python -m assembly.run --fdm analytic --scenario runs/readme_check/eight.toml\n```\n")
    assert check_commands(text) == 3
    assert not (REPO / "runs" / "readme_check").exists()  # nothing was run


# ---------------------------------------------------------------------------- links and paths
def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: its text, lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip())
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def _without_code(text: str) -> str:
    return re.sub(r"`[^`\n]*`", "", FENCE.sub("", text))


def anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file: its headings' (with GitHub's -1, -2 for repeats) and its ids."""
    text = path.read_text(encoding="utf-8")
    seen: dict[str, int] = {}
    out = set(re.findall(r"<a (?:id|name)=\"([^\"]+)\"", text))
    for heading in re.findall(r"^#{1,6} (.+)$", FENCE.sub("", text), re.M):
        slug = _slug(heading)
        out.add(slug if slug not in seen else f"{slug}-{seen[slug]}")
        seen[slug] = seen.get(slug, 0) + 1
    return out


def broken_links(path: Path) -> list[str]:
    bad = []
    for target in re.findall(r"\]\(([^)\s]+)\)", _without_code(path.read_text(encoding="utf-8"))):
        if re.match(r"[a-z]+:", target):
            continue  # an absolute URL
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            bad.append(f"{path.relative_to(REPO)}: {target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{path.relative_to(REPO)}: {target}: no such heading or anchor")
    return bad


def test_every_link_and_image_of_the_readme_and_the_docs_resolves():
    pages = [README, *sorted(DOCS.glob("*.md"))]
    bad = [b for page in pages for b in broken_links(page)]
    assert not bad, "\n".join(bad)


def test_every_repository_path_the_readme_quotes_exists():
    text = FENCE.sub("", README.read_text(encoding="utf-8"))
    quoted = [q for q in re.findall(r"`([^`\s]+)`", text) if q.split("/", 1)[0] in REPO_DIRS and "/" in q]
    assert len(quoted) >= 5
    missing = [q for q in quoted if not list(REPO.glob(q.rstrip("/")))]
    assert not missing, missing


def test_the_readme_links_the_index_of_the_docs_and_the_index_every_page():
    assert "](docs/README.md)" in README.read_text(encoding="utf-8")
    linked = set(re.findall(r"\]\(([\w.]+\.md)\)", (DOCS / "README.md").read_text(encoding="utf-8")))
    pages = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert pages <= linked, f"docs/README.md does not list {sorted(pages - linked)}"


def test_the_readme_stays_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 300


# ---------------------------------------------------------------------------- the Python example
def test_the_readme_python_example_runs():
    text = README.read_text()
    m = re.search(r"<!-- api-example:start -->\s*```python\n(.*?)```\s*<!-- api-example:end -->", text, re.S)
    assert m, "README: the api-example block is missing"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(m.group(1), "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    status, sep, unit = lines[0].split()
    assert status == "completed" and unit == "m" and float(sep) >= 300.0  # layered: 2 z_min
    assert len(eval(lines[1])) == 5  # one maximum altitude per aircraft
