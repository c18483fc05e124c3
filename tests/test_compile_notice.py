"""The first-run notice (simbase.compile_notice): one line at the first numba compilation inside
the block, none when nothing is compiled, and a cached kernel loaded in a fresh process compiles
nothing (so a warm run prints nothing). The first run's helper (simbase.kernel_warmup): the notice
only when the run's kernels are not cached, the helper's kernels then loaded by a new process
without a compilation, and data/kernels.json the kernels and signatures a mission compiles."""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

from simbase import kernel_warmup
from simbase.compile_notice import MESSAGE, compile_notice, notice_text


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
    import collections, json, sys
    from numba.core import event
    from simbase.kernel_warmup import type_spec
    compiled = collections.Counter()
    top = []
    class Count(event.Listener):
        depth = 0
        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            if f.__module__.split(".")[0] in ("aircraft", "assembly", "simbase"):
                compiled[f"{f.__module__}.{f.__name__}"] += 1
                if self.depth == 0:
                    top.append([f.__module__, f.__name__, [type_spec(t) for t in ev.data["args"]]])
            self.depth += 1
        def on_end(self, ev):
            self.depth -= 1
    event.register("numba:compile", Count())
    from assembly.mission import Mission, MissionOptions
    from assembly.scenario import load_scenario
    sc = load_scenario("paper")
    Mission(sc, MissionOptions(fdm=sys.argv[1], duration_s=3.0, seed=0, plots=False)).run(None)
    assert len(compiled) > 20, compiled  # the cache was cold: the mission's kernels were compiled
    for name, k in sorted(compiled.items()):
        if k > 1:
            print(f"{name}: compiled {k} times")
    sys.stderr.write("TOP " + json.dumps(top) + "\\n")
""")


def test_a_first_run_compiles_each_kernel_once(tmp_path):
    """A mission in a fresh process with an empty numba cache compiles each kernel it calls (and
    each kernel those call) for one type signature only, on either backend. Regression: read-only
    and writable packed parameter vectors, and a literal True, once compiled 14 kernels twice.
    Every top-level kernel it compiles is in data/kernels.json's run of that backend with the same
    signature (else: python scripts/kernel_manifest.py), so a first run's helper compiles it."""
    repo = Path(__file__).resolve().parents[1]
    manifest = kernel_warmup.load_manifest()
    for fdm in ("analytic", "jsbsim"):
        env = {**os.environ, "PYTHONPATH": str(repo), "NUMBA_CACHE_DIR": str(tmp_path / fdm)}
        r = subprocess.run([sys.executable, "-c", _SPECIALISATIONS, fdm], cwd=repo, capture_output=True,
                           text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        assert r.stdout == "", f"{fdm}:\n{r.stdout}"
        top = json.loads([x for x in r.stderr.splitlines() if x.startswith("TOP ")][-1][4:])
        listed = [manifest["kernels"][i] for i in manifest["runs"][fdm]]
        listed = {(k["module"], k["name"], tuple(k["signature"])) for k in listed}
        stale = [(m, n) for m, n, sig in top if (m, n, tuple(sig)) not in listed]
        assert not stale, f"{fdm}: not in data/kernels.json (python scripts/kernel_manifest.py): {stale}"


def test_the_notice_says_how_long():
    assert notice_text(None) == MESSAGE
    assert "about 15 s" in notice_text(12.3) and "first run after an install or an edit" in notice_text(12.3)
    out = io.StringIO()
    with compile_notice(out, message=None) as quiet:
        numba.njit(lambda x: x - 1)(2)
    assert quiet.compilations == 1 and out.getvalue() == ""


_KERNELS = ("import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1.0\n\n\n"
            "@numba.njit(cache=True)\ndef g(a):\n    return a.sum()\n")


def test_the_helper_fills_the_cache_and_the_notice_goes(tmp_path, monkeypatch):
    """A run whose kernels are not cached gets the notice and a helper; the helper compiles the
    manifest's kernels into the cache, a new process then loads them without a compilation, and
    a run after that gets no notice and no helper."""
    (tmp_path / "kern_w.py").write_text(_KERNELS)
    manifest = tmp_path / "kernels.json"
    manifest.write_text(json.dumps({"kernels": [
        {"module": "kern_w", "name": "f", "signature": ["float64"], "seconds": 3.0},
        {"module": "kern_w", "name": "g", "signature": ["array(float64, 1, C)"], "seconds": 4.0}],
        "runs": {"t": [0, 1]}}))
    repo = Path(__file__).resolve().parents[1]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), str(repo)]))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.syspath_prepend(str(tmp_path))
    with kernel_warmup.Warmup("t", manifest, helper=True) as w:
        assert len(w.missing) == 2 and "about 5 s" in w.notice  # 7 s on one core, shared
        assert w.process is not None
        assert w.process.wait(timeout=300) == 0
    assert all(kernel_warmup.is_cached(k) for k in kernel_warmup.load_manifest(manifest)["kernels"])
    script = textwrap.dedent("""
        import numpy as np, kern_w
        from simbase.compile_notice import compile_notice
        with compile_notice() as n:
            kern_w.f(1.0); kern_w.g(np.ones(3))
        print(n.compilations)
    """)
    r = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "0", r.stderr
    with kernel_warmup.Warmup("t", manifest) as again:
        assert again.missing == [] and again.notice is None and again.process is None
