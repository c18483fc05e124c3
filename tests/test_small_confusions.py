"""What a new user reads: the progress bar's columns, the help texts, colours, report headers.

Each test names the confusion it removes: the real-time factor had no label, ``--g1``'s help named
an old default, colours repeated beyond ten aircraft, a shipped campaign's description gave a run
count that ``--runs`` overrides.
"""
from __future__ import annotations

import io
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgba

from assembly.figures import _color
from assembly.run import ProgressBar
from assembly.scenario.generate import LARGE_FLEET_G1, PAPER_G1_MAX_N, generate

REPO = Path(__file__).resolve().parents[1]


def test_the_progress_bar_labels_the_real_time_factor():
    out = io.StringIO()
    bar = ProgressBar(100.0, stream=out)
    bar(100.0, "tight")
    line = out.getvalue()
    assert re.search(r"\d+x real time\s+tight", line), line


def test_g1_help_names_the_default_the_generator_uses():
    text = subprocess.run([sys.executable, "-m", "assembly.scenario", "generate", "--help"], cwd=REPO,
                          capture_output=True, text=True, check=True).stdout
    assert LARGE_FLEET_G1 in " ".join(text.split())
    for n, expected in ((PAPER_G1_MAX_N, "paper"), (PAPER_G1_MAX_N + 1, LARGE_FLEET_G1)):
        line = next(x for x in generate(n).splitlines() if x.startswith("g1_edges"))
        assert line.split("#")[0].strip() == f'g1_edges = "{expected}"'


def test_no_colour_repeats_within_a_fleet():
    for n in (5, 10, 11, 30, 200):
        cols = [to_rgba(_color(i, n)) for i in range(n)]
        assert len(set(cols)) == n, n
    assert [_color(i, 5) for i in range(5)] == [_color(i) for i in range(5)]  # small fleets: unchanged
    rgb = np.array([to_rgba(_color(i, 30))[:3] for i in range(30)])
    assert np.min(np.linalg.norm(np.diff(rgb, axis=0), axis=1)) > 0.01  # neighbours distinguishable


def test_shipped_campaign_descriptions_give_no_run_count():
    for spec in sorted((REPO / "data" / "campaigns").glob("*.toml")):
        desc = tomllib.loads(spec.read_text())["campaign"].get("description", "")
        assert not re.search(r"\b\d+\s+(\w+\s+)?runs?\b", desc), (spec.name, desc)
