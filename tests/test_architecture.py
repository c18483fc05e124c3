"""The codebase's own rules, checked on its source: the fleet package uses only the vehicle
package's public interface, and no docstring or comment points outside the repository."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import aircraft

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("aircraft", "assembly", "simbase")


def _sources(*dirs):
    for d in dirs:
        yield from sorted((REPO / d).rglob("*.py"))


def test_assembly_imports_only_the_public_names_of_aircraft():
    bad = []
    for path in _sources("assembly"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "aircraft":
                if node.module != "aircraft":
                    bad.append(f"{path.name}: from {node.module} import ...")
                bad += [f"{path.name}: {a.name} is not in aircraft.__all__" for a in node.names
                        if a.name not in aircraft.__all__]
            if isinstance(node, ast.Import):
                bad += [f"{path.name}: import {a.name}" for a in node.names if a.name.startswith("aircraft")]
    assert not bad, bad


def test_every_public_name_of_aircraft_resolves():
    for name in aircraft.__all__:
        assert getattr(aircraft, name) is not None, name


# A project issue number, or a file outside the repository (the reading notes beside the checkout).
_OUTSIDE = re.compile(r"(?<!docs/)\b(NOTES\.md|JSBSIM\.md)\b|\bshared/(paper|notes)\b|(?i:\bissue\s+\d+\b)")


def test_no_docstring_or_comment_cites_an_issue_or_a_file_outside_the_repository():
    bad = []
    for path in _sources(*PACKAGES, "scripts", "tests"):
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if _OUTSIDE.search(line) and "_OUTSIDE" not in line:
                bad.append(f"{path.relative_to(REPO)}:{k}: {line.strip()}")
    for path in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md")),
                 *sorted((REPO / "data").rglob("*.toml"))]:
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if _OUTSIDE.search(line):
                bad.append(f"{path.relative_to(REPO)}:{k}: {line.strip()}")
    assert not bad, "\n".join(bad)
