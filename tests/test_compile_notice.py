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


_SPECIALISATIONS = textwrap.dedent("""
    import collections, sys
    from numba.core import event
    compiled = collections.Counter()
    class Count(event.Listener):
        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            if f.__module__.split(".")[0] in ("aircraft", "assembly", "simbase"):
                compiled[f"{f.__module__}.{f.__name__}"] += 1
        def on_end(self, ev):
            pass
    event.register("numba:compile", Count())
    from assembly.mission import Mission, MissionOptions
    from assembly.scenario import load_scenario
    sc = load_scenario("paper")
    Mission(sc, MissionOptions(fdm=sys.argv[1], duration_s=3.0, seed=0, plots=False)).run(None)
    assert len(compiled) > 20, compiled  # the cache was cold: the mission's kernels were compiled
    for name, k in sorted(compiled.items()):
        if k > 1:
            print(f"{name}: compiled {k} times")
""")


def test_a_first_run_compiles_each_kernel_once(tmp_path):
    """A mission in a fresh process with an empty numba cache compiles each kernel it calls (and
    each kernel those call) for one type signature only, on either backend. Regression: read-only
    and writable packed parameter vectors, and a literal True, once compiled 14 kernels twice."""
    repo = Path(__file__).resolve().parents[1]
    for fdm in ("analytic", "jsbsim"):
        env = {**os.environ, "PYTHONPATH": str(repo), "NUMBA_CACHE_DIR": str(tmp_path / fdm)}
        r = subprocess.run([sys.executable, "-c", _SPECIALISATIONS, fdm], cwd=repo, capture_output=True,
                           text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        assert r.stdout == "", f"{fdm}:\n{r.stdout}"
