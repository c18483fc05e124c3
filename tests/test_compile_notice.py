"""The first-run notice (simbase.compile_notice): one line at the first numba compilation inside
the block, none when nothing is compiled, and a cached kernel loaded in a fresh process compiles
nothing (so a warm run prints nothing)."""
from __future__ import annotations

import io
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

from simbase.compile_notice import MESSAGE, compile_notice


def test_one_line_at_the_first_compilation_only():
    @numba.njit  # a new function: compiled at its first call for each type signature
    def twice(x):
        return 2 * x

    out = io.StringIO()
    with compile_notice(out) as notice:
        assert twice(1.5) == 3.0 and twice(2) == 4  # two signatures: two compilations
    assert notice.compilations == 2
    assert out.getvalue().splitlines() == [MESSAGE]
    out2 = io.StringIO()
    with compile_notice(out2) as again:
        assert twice(2.5) == 5.0  # compiled already
    assert again.compilations == 0 and out2.getvalue() == ""


def test_a_cached_kernel_is_loaded_without_a_compilation(tmp_path):
    kernel = "import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1.0\n"
    (tmp_path / "kern.py").write_text(kernel)
    script = textwrap.dedent("""
        import io, kern
        from simbase.compile_notice import compile_notice
        out = io.StringIO()
        with compile_notice(out) as n:
            kern.f(1.0)
        print(n.compilations, repr(out.getvalue()))
    """)
    repo = Path(__file__).resolve().parents[1]  # simbase, whether installed or not
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(repo)])}
    runs = [subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True,
                           env=env) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    first, second = (r.stdout.split(" ", 1) for r in runs)
    assert int(first[0]) >= 1 and MESSAGE in first[1]  # cold: compiled, and said so
    assert int(second[0]) == 0 and second[1].strip() == "''"  # warm: loaded from __pycache__, silent
