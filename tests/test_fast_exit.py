"""The command line's fast exit (simbase/fast_exit.py): the atexit handlers run, the streams are
flushed, the status is the command's, and ``python -m assembly.run`` writes the same files to the
bit with or without it."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

CHILD = """
import atexit, sys
from pathlib import Path
from simbase.fast_exit import exit_now
atexit.register(lambda: Path(sys.argv[1]).write_text("first registered, ran last"))
atexit.register(lambda: sys.stdout.write(" and the handler's"))
sys.stdout.write("unflushed text")
exit_now(3)
"""


@pytest.mark.parametrize("switch", ["1", "0"])
def test_handlers_run_streams_flush_and_the_status_is_kept(tmp_path, switch):
    marker = tmp_path / "marker"
    env = {**os.environ, "ASSEMBLY_FAST_EXIT": switch}
    p = subprocess.run([sys.executable, "-c", CHILD, str(marker)], capture_output=True, text=True, env=env)
    assert p.returncode == 3 and p.stderr == ""
    assert p.stdout == "unflushed text and the handler's"
    assert marker.read_text() == "first registered, ran last"


def test_a_profiler_gets_the_plain_exit():
    code = ("import sys\nfrom simbase.fast_exit import exit_now\nsys.setprofile(lambda *a: None)\n"
            "try:\n    exit_now(4)\nexcept SystemExit as e:\n"
            "    sys.setprofile(None)\n    print('plain', e.code)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.strip() == "plain 4"


def _run(out: Path, switch: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "ASSEMBLY_FAST_EXIT": switch}
    return subprocess.run([sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--no-plots", "--quiet",
                           "--out", str(out)], capture_output=True, text=True, env=env)


def test_a_run_writes_the_same_files_with_the_fast_exit(tmp_path):
    """The paper mission (it completes: exit 0) in two fresh processes."""
    fast, slow = _run(tmp_path / "fast", "1"), _run(tmp_path / "slow", "0")
    assert fast.returncode == slow.returncode == 0, (fast.stderr, slow.stderr)
    names = sorted(p.name for p in (tmp_path / "slow").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "fast").iterdir()) and "trajectory.csv" in names
    for name in names:
        if name in ("summary.json", "run.json"):  # wall-clock figures differ; the rest is compared below
            continue
        assert (tmp_path / "fast" / name).read_bytes() == (tmp_path / "slow" / name).read_bytes(), name


def test_a_bad_input_keeps_exit_status_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--duration", "-1",
                        "--out", str(tmp_path / "bad")], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr and p.stderr.count("\n") == 1
