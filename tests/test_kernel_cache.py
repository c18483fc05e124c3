"""numba's on-disk cache kept in step with the sources (simbase/kernel_cache.py).

Regression: numba invalidates a cached kernel only when its own file changes, and freezes the
globals it read (numba's documentation, "Cache invalidation"; numba issue #1833). When the
coordination-table entry grew, the phase machine's cached merge kept copying the old number of
fields, and the new fields never travelled. The first test shows numba's behaviour on two small
modules in fresh processes; the second that :func:`refresh` removes the stale kernels.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

from simbase.kernel_cache import STAMP_NAME, cache_folders, refresh, sources_key

_KERNEL = textwrap.dedent("""
    import numba
    from pkg.lay import SIZE

    @numba.njit(cache=True)
    def size():
        return SIZE
""")


def _tree(root, size: int):
    pkg = root / "pkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "lay.py").write_text(f"SIZE = {size}\n")
    if not (pkg / "kern.py").exists():
        (pkg / "kern.py").write_text(_KERNEL)
    later = time.time() + 10.0 * size  # a new modification time, whatever the clock's resolution
    os.utime(pkg / "lay.py", (later, later))


def _size(root, check: bool) -> int:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    first = "refresh(Path(sys.argv[1]), ('pkg',)); " if check else ""
    code = ("import sys; from pathlib import Path; from simbase.kernel_cache import refresh; " + first
            + "sys.path.insert(0, sys.argv[1]); from pkg.kern import size; print(size())")
    out = subprocess.run([sys.executable, "-c", code, str(root)], env=env, capture_output=True, text=True,
                         check=True, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return int(out.stdout.strip())


def test_a_changed_global_in_another_file_is_stale_without_the_refresh_and_fresh_with_it(tmp_path):
    _tree(tmp_path, 2)
    assert _size(tmp_path, check=False) == 2
    _tree(tmp_path, 3)
    assert _size(tmp_path, check=False) == 2  # numba: the cached kernel kept SIZE = 2
    assert _size(tmp_path, check=True) == 3


def test_refresh_removes_the_cached_kernels_once_per_change_of_the_sources(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    _tree(tmp_path, 2)
    cache = tmp_path / "pkg" / "__pycache__"
    cache.mkdir()
    assert cache_folders(tmp_path, ("pkg",)) == [cache]
    kept = [cache / "kern.size-5.py311.nbi", cache / "kern.size-5.py311.0.nbc", cache / "lay.cpython-311.pyc"]
    for f in kept:
        f.write_text("x")
    assert refresh(tmp_path, ("pkg",))  # no key yet: the cached kernels go
    assert not kept[0].exists() and not kept[1].exists() and kept[2].exists()
    assert (cache / STAMP_NAME).read_text() == sources_key(tmp_path, ("pkg",))
    for f in kept[:2]:
        f.write_text("x")
    assert not refresh(tmp_path, ("pkg",))  # the same sources: kept
    assert kept[0].exists() and kept[1].exists()
    _tree(tmp_path, 4)
    assert refresh(tmp_path, ("pkg",))
    assert not kept[0].exists() and not kept[1].exists()
