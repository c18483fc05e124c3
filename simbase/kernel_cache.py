"""numba's on-disk kernel cache, kept in step with the project's sources.

The kernels are ``numba.njit(cache=True)``. numba invalidates a cached kernel only when the
source file that defines it changes: a kernel keeps the values of the globals it read at
compile time (a layout's offsets and sizes, :class:`simbase.layout.Layout`) and the code of the
kernels it calls from other files, even after those files change (numba's documentation,
"Cache invalidation"; numba issue #1833). A change to, say, the fields of a message entry
would then leave the kernels of an unchanged file reading the old layout: a wrong result,
silently. (This happened: a kernel that copies coordination-table entries kept copying the
old number of fields after the entry grew.)

:func:`refresh` closes the gap for the whole project at once: it keys the project's sources by
the size and modification time of every ``.py`` file of its packages and, when the key differs
from the one stored beside the cache, removes the project's cached kernels (numba's ``.nbi``
index and ``.nbc`` data files) before any is loaded, then stores the new key. An edit of any
source file therefore recompiles every kernel once (about the time of a first run,
docs/speed.md); an installed, unedited copy never does. It runs once per process, on the
first import of ``aircraft`` or ``assembly``; ``ASSEMBLY_KERNEL_CACHE_CHECK=0`` switches it off.
"""
from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

__all__ = ["PACKAGES", "STAMP_NAME", "ENV_SWITCH", "sources_key", "cache_folders", "refresh", "refresh_once"]

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("aircraft", "assembly", "simbase")  # the packages whose kernels numba caches
STAMP_NAME = "assembly-sources.stamp"  # the key of the sources the cached kernels were compiled from
ENV_SWITCH = "ASSEMBLY_KERNEL_CACHE_CHECK"


def _sources(root: Path, packages) -> list[Path]:
    return sorted(p for pkg in packages for p in (root / pkg).rglob("*.py") if "__pycache__" not in p.parts)


def sources_key(root: Path = REPO, packages=PACKAGES) -> str:
    """A hex key of the packages' ``.py`` files: their paths, sizes and modification times (ns)."""
    h = hashlib.sha1()
    for p in _sources(root, packages):
        st = p.stat()
        h.update(f"{p.relative_to(root).as_posix()}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def cache_folders(root: Path = REPO, packages=PACKAGES) -> list[Path]:
    """Where numba keeps the packages' cached kernels: the ``__pycache__`` folder beside each source
    folder, or, with ``NUMBA_CACHE_DIR`` set, the folder numba derives for it there (its
    ``UserProvidedCacheLocator``: the folder's name and the SHA-1 of its absolute path)."""
    dirs = sorted({p.parent for p in _sources(root, packages)})
    user = os.environ.get("NUMBA_CACHE_DIR")
    if not user:
        return [d / "__pycache__" for d in dirs]
    out = []
    for d in dirs:
        sub = os.path.abspath(d)
        out.append(Path(user) / f"{os.path.split(sub)[-1]}_{hashlib.sha1(sub.encode()).hexdigest()}")
    return out


def refresh(root: Path = REPO, packages=PACKAGES) -> bool:
    """Remove the packages' cached kernels if the sources changed since they were cached.

    Parameters
    ----------
    root : Path, the folder holding the packages
    packages : sequence of str, the package folders under ``root``

    Returns
    -------
    bool, True if cached kernels were removed (a read-only or missing cache: False, nothing done)
    """
    folders = cache_folders(root, packages)
    stamp = folders[0] / STAMP_NAME
    key = sources_key(root, packages)
    try:
        if stamp.is_file() and stamp.read_text() == key:
            return False
        removed = False
        for folder in folders:
            if folder.is_dir():
                for f in list(folder.glob("*.nbi")) + list(folder.glob("*.nbc")):
                    f.unlink(missing_ok=True)
                    removed = True
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_name(f"{STAMP_NAME}.{os.getpid()}")
        tmp.write_text(key)
        os.replace(tmp, stamp)
        return removed
    except OSError:  # a read-only install: numba then caches elsewhere, per its own rules
        return False


@functools.cache
def refresh_once() -> bool:
    """:func:`refresh` of this checkout, once per process (unless ``ASSEMBLY_KERNEL_CACHE_CHECK=0``):
    whether cached kernels were removed."""
    return os.environ.get(ENV_SWITCH, "1") != "0" and refresh()
