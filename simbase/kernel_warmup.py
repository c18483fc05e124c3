"""The first run's numba compilation on two cores: a helper process compiles the kernels the run
will need last while the run compiles the ones it needs first.

numba's compiler lock is per process, so one process compiles one kernel at a time however
many cores there are. The kernels are ``numba.njit(cache=True)``: each process checks numba's
on-disk cache (``__pycache__``, or ``NUMBA_CACHE_DIR``) before compiling a kernel and writes
what it compiled there, so a second process that compiles kernels the run has not reached yet
turns the run's later compilations into cache loads. What a cached kernel computes does not
depend on the process that compiled it (the same function for the same types is the same
code), so the results are the same bits either way.

``data/kernels.json`` (written by ``scripts/kernel_manifest.py``) lists the top-level kernels
that a run of the paper scenario compiles on an empty cache, each with its one type signature
and in the order the run reaches them, per backend, and the further kernels that wind,
turbulence and a fault bring. :class:`Warmup` (used by ``python -m assembly.run``):

* tells whether the run's kernels are cached (their index files exist): if not, the run is a
  first run, the compile notice is written (:attr:`Warmup.notice`, with the expected time) and
  the helper is started; otherwise nothing happens (a later run that compiles a kernel or two,
  after an edit or for a feature, says nothing);
* records each kernel the run starts compiling itself (a "claim" file), so the helper, which
  walks the run's list from its end, stops where the two meet, then, at a lower priority (nice
  10: on a core the run leaves idle, without slowing it on a busy machine), compiles the kernels
  of the other backend and of the features (so that their first runs compile nothing), until
  the run ends and stops it;
* serialises the two processes' reads and writes of numba's index files (an ``flock`` around
  numba's ``IndexDataCacheFile.load`` and ``save``: numba writes an index before its data
  file, and two processes adding entries at once could otherwise pair an index entry with the
  other's data).

A stale manifest (a kernel's signature changed since it was written) costs time, not results:
the helper compiles a signature the run does not call, and the run compiles its own.
``tests/test_compile_notice.py`` checks the manifest against what a mission compiles.

``ASSEMBLY_KERNEL_WARMUP=0`` switches the helper off (the notice stays);
``ASSEMBLY_KERNEL_WARMUP_LOG=path`` makes the helper append one line per kernel (what it did and
how long it took) to ``path``.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["MANIFEST", "ENV_SWITCH", "ENV_LOG", "load_manifest", "type_spec", "parse_type_spec",
           "index_path_glob", "is_cached", "expected_seconds", "Warmup", "main"]

REPO = Path(__file__).resolve().parents[1]
MANIFEST = REPO / "data" / "kernels.json"
ENV_SWITCH = "ASSEMBLY_KERNEL_WARMUP"
ENV_LOG = "ASSEMBLY_KERNEL_WARMUP_LOG"
_LOCK = "cache.lock"  # in the claims folder: the flock of numba's index reads and writes
_HELPER_SHARE = 0.55  # the first run's expected compile time with the helper, as a share of one core's


def load_manifest(path: Path | str = MANIFEST) -> dict:
    """The kernel manifest, or an empty one if the file is missing or unreadable.

    Parameters
    ----------
    path : path of the JSON file (default ``data/kernels.json``)

    Returns
    -------
    dict : ``kernels`` (list of {module, name, signature, seconds}) and ``runs`` ({run name:
        list of indices into ``kernels``, in the order the run compiles them})
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {"kernels": [], "runs": {}}
    data.setdefault("kernels", [])
    data.setdefault("runs", {})
    return data


def type_spec(t) -> str:
    """A numba argument type as the manifest's text: ``float64``, ``int64``, ``bool`` or, for an
    array, ``array(float64, 2, C)`` with ``, readonly`` for a read-only one.

    Parameters
    ----------
    t : numba type (scalars and arrays only)

    Returns
    -------
    str
    """
    from numba.core import types

    if isinstance(t, types.Array):
        return f"array({t.dtype}, {t.ndim}, {t.layout}{'' if t.mutable else ', readonly'})"
    if isinstance(t, (types.Boolean, types.Integer, types.Float)):
        return str(t)
    raise TypeError(f"type {t!r}: the manifest holds scalars and arrays only")


def parse_type_spec(text: str):
    """The numba type of :func:`type_spec`'s text.

    Parameters
    ----------
    text : str

    Returns
    -------
    numba type
    """
    import numpy as np
    from numba.core import types
    from numba.np.numpy_support import from_dtype

    if text.startswith("array(") and text.endswith(")"):
        parts = [p.strip() for p in text[len("array("):-1].split(",")]
        dtype, ndim, layout = parts[:3]
        readonly = parts[3:] == ["readonly"]
        return types.Array(from_dtype(np.dtype(dtype)), int(ndim), layout, readonly=readonly)
    return from_dtype(np.dtype(text))


def index_path_glob(module: str, name: str) -> tuple[Path, str]:
    """Where numba keeps the cache index of kernel ``module.name``: (folder, file-name pattern).

    The in-tree ``__pycache__`` beside the module's source, or the folder numba derives from
    ``NUMBA_CACHE_DIR`` when it is set; the pattern leaves the function's line number open.

    Parameters
    ----------
    module : dotted module name (``aircraft.inner_loop``)
    name : function name

    Returns
    -------
    (Path, str)
    """
    source = REPO.joinpath(*module.split(".")).with_suffix(".py")
    if not source.is_file():  # not one of the project's modules
        import importlib.util

        spec = importlib.util.find_spec(module)
        if spec is not None and spec.origin:
            source = Path(spec.origin)
    pattern = f"{source.stem}.{name}-*.py{sys.version_info[0]}{sys.version_info[1]}.nbi"
    cache_dir = os.environ.get("NUMBA_CACHE_DIR")
    if cache_dir:  # numba's UserProvidedCacheLocator
        sub = os.path.dirname(os.path.abspath(source))
        folder = Path(cache_dir) / f"{os.path.split(sub)[-1]}_{hashlib.sha1(sub.encode()).hexdigest()}"
    else:
        folder = source.parent / "__pycache__"
    return folder, pattern


def is_cached(entry: dict) -> bool:
    """Whether the kernel of a manifest entry has a cache index (without importing numba).

    Parameters
    ----------
    entry : one of the manifest's ``kernels``

    Returns
    -------
    bool
    """
    folder, pattern = index_path_glob(entry["module"], entry["name"])
    return folder.is_dir() and any(folder.glob(pattern))


def expected_seconds(entries: list[dict], helper: bool) -> float:
    """The expected compile time of ``entries`` (the manifest's measured seconds), shared with a
    helper process or not.

    Parameters
    ----------
    entries : manifest entries
    helper : bool, a helper process compiles beside the run

    Returns
    -------
    float, s
    """
    total = sum(float(e.get("seconds", 0.0)) for e in entries)
    return total * (_HELPER_SHARE if helper else 1.0)


def _claim_name(module: str, name: str) -> str:
    return f"{module}.{name}"


@contextmanager
def _locked_cache_files(lock_path: Path) -> Iterator[None]:
    """numba's index reads (shared) and writes (exclusive) under an ``flock`` of ``lock_path``."""
    import fcntl

    from numba.core import caching

    cls = caching.IndexDataCacheFile
    load, save = cls.load, cls.save

    def locked(method, mode):
        def wrapper(self, *args):
            with open(lock_path, "a") as f:
                fcntl.flock(f, mode)
                try:
                    return method(self, *args)
                finally:
                    fcntl.flock(f, fcntl.LOCK_UN)

        return wrapper

    cls.load, cls.save = locked(load, fcntl.LOCK_SH), locked(save, fcntl.LOCK_EX)
    try:
        yield
    finally:
        cls.load, cls.save = load, save


def _claims_listener(folder: Path):
    """A numba compile listener: each top-level kernel the run starts compiling becomes a file in
    ``folder`` (nested compilations, of the kernels it calls, are not claimed)."""
    from numba.core import event

    class Claims(event.Listener):
        depth = 0

        def on_start(self, ev) -> None:
            if self.depth == 0:
                f = ev.data["dispatcher"].py_func
                (folder / _claim_name(f.__module__, f.__name__)).touch()
            self.depth += 1

        def on_end(self, ev) -> None:
            self.depth -= 1

    return Claims()


class Warmup:
    """Context manager around a run's compilations: the notice to write, the helper process.

    Parameters
    ----------
    run : name of the manifest's run (the backend: ``"jsbsim"`` or ``"analytic"``)
    manifest : path of the manifest, default :data:`MANIFEST`
    helper : bool or None, start the helper process when the run's kernels are not cached
        (default: unless ``ASSEMBLY_KERNEL_WARMUP=0``, on a POSIX machine with 2 cores or more)

    Attributes
    ----------
    missing : list of the run's manifest entries without a cache index
    expected_s : float, s, their expected compile time (the manifest's figures)
    process : the helper's ``subprocess.Popen`` or None
    """

    def __init__(self, run: str, manifest: Path | str | None = None, helper: bool | None = None):
        self.run = run
        self.manifest_path = Path(MANIFEST if manifest is None else manifest)
        self.manifest = load_manifest(self.manifest_path)
        kernels = self.manifest["kernels"]
        order = self.manifest["runs"].get(run, [])
        self.missing = [kernels[i] for i in order if not is_cached(kernels[i])]
        if helper is None:
            helper = (os.environ.get(ENV_SWITCH, "1") != "0" and os.name == "posix"
                      and (os.cpu_count() or 1) > 1)
        self.helper = bool(helper and self.missing)
        self._known = bool(order)
        self.expected_s = expected_seconds(self.missing, self.helper)
        self.process = None
        self._folder = None
        self._stack = None

    @property
    def notice(self) -> str | None:
        """The line to write at the run's first compilation: None when the run's kernels are
        cached; the plain notice for a run the manifest does not list."""
        from simbase.compile_notice import notice_text

        if not self._known:
            return notice_text(None)
        return notice_text(self.expected_s) if self.missing else None

    def __enter__(self) -> "Warmup":
        if not self.helper:
            return self
        from contextlib import ExitStack

        from numba.core import event

        self._folder = Path(tempfile.mkdtemp(prefix="kernel-warmup-"))
        self._stack = ExitStack()
        try:
            self._stack.enter_context(_locked_cache_files(self._folder / _LOCK))
            self._stack.enter_context(event.install_listener("numba:compile", _claims_listener(self._folder)))
            self.process = subprocess.Popen(
                [sys.executable, "-m", "simbase.kernel_warmup", self.run, str(self._folder),
                 str(self.manifest_path)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except Exception:
            self._close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._close()

    def _close(self) -> None:
        if self.process is not None:
            if self.process.poll() is None:
                self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self._stack is not None:
            self._stack.close()
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)


def _helper_order(manifest: dict, run: str) -> tuple[list[int], list[int]]:
    """The run's kernels from its last, and then every other kernel of the manifest."""
    own = list(manifest["runs"].get(run, []))
    rest = []
    for name, order in manifest["runs"].items():
        rest += [i for i in order if name != run and i not in own and i not in rest]
    return own[::-1], rest


def _compile(entry: dict) -> str:
    import importlib

    disp = getattr(importlib.import_module(entry["module"]), entry["name"])
    sig = tuple(parse_type_spec(s) for s in entry["signature"])
    if disp.py_func.__code__.co_argcount != len(sig):
        return "skipped (the manifest is stale)"
    hits = sum(disp.stats.cache_hits.values())
    disp.compile(sig)
    return "loaded" if sum(disp.stats.cache_hits.values()) > hits else "compiled"


def main(argv: list[str] | None = None) -> int:
    """The helper process: ``python -m simbase.kernel_warmup RUN CLAIMS_FOLDER [MANIFEST]``.

    Parameters
    ----------
    argv : [run name, claims folder, optionally the manifest's path] (default ``sys.argv[1:]``)

    Returns
    -------
    int : exit status 0
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    run, folder = argv[:2]
    folder = Path(folder)
    parent = os.getppid()
    manifest = load_manifest(*argv[2:3])
    own, rest = _helper_order(manifest, run)
    log_path = os.environ.get(ENV_LOG)
    log = open(log_path, "a") if log_path else None
    t_start = time.perf_counter()
    with _locked_cache_files(folder / _LOCK):
        for k, i in enumerate(own + rest):
            if os.getppid() != parent or not folder.is_dir():
                break  # the run has ended
            if k == len(own) and hasattr(os, "nice"):
                os.nice(10)  # the other backend's and the features' kernels: only on a core left idle
            entry = manifest["kernels"][i]
            if k < len(own) and (folder / _claim_name(entry["module"], entry["name"])).exists():
                continue  # the run compiles this one (and the ones before it) itself
            if is_cached(entry):
                continue
            t0 = time.perf_counter()
            try:
                what = _compile(entry)
            except Exception as exc:  # a stale entry: the run compiles what it needs itself
                what = f"failed ({type(exc).__name__})"
            if log is not None:
                log.write(f"{t0 - t_start:.2f} {time.perf_counter() - t0:.2f} {what} "
                          f"{entry['module']}.{entry['name']}\n")
                log.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
