"""End a command-line process once its work is done, without the interpreter's teardown.

When ``python -m assembly.run`` has written its files, CPython's finalisation still tears down
every module and object before the process ends. With numba's kernels, LLVM and JSBSim loaded
this took 0.35–0.5 s on the 2-core machine, a fifth of what a fresh analytic run pays beyond the
same mission in a warm process (docs/speed.md, "A fresh process against a warm one").
:func:`exit_now` does what that
finalisation does for the outside world, then ends the process at once:

1. runs the ``atexit`` handlers (the kernel helper's stop, tqdm's, the standard library's) in
   their usual order, last registered first;
2. flushes ``sys.stdout`` and ``sys.stderr`` (a closed pipe is not an error here);
3. ``os._exit(code)``.

What it skips: destructors of objects still alive and the modules' teardown, which write nothing
the project relies on (every output goes through :mod:`simbase.files`' atomic writes, closed
before the command returns). It is a plain ``sys.exit`` when ``ASSEMBLY_FAST_EXIT=0`` or when
a profiler or tracer is active (``python -m cProfile``, coverage, a debugger: they write their
results after the module returns). Only the command lines' ``__main__`` blocks call it; a test
calling ``main()`` gets its return value as before.
"""
from __future__ import annotations

import atexit
import os
import sys
from typing import NoReturn

__all__ = ["ENV_SWITCH", "exit_now"]

ENV_SWITCH = "ASSEMBLY_FAST_EXIT"


def exit_now(code: int | None) -> NoReturn:
    """End the process with ``code`` (None: 0) after the atexit handlers and a flush (module docstring).

    Parameters
    ----------
    code : int or None, the exit status
    """
    status = 0 if code is None else int(code)
    if os.environ.get(ENV_SWITCH, "1") == "0" or sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(status)
    atexit._run_exitfuncs()  # CPython's own call at shutdown; the handlers run once
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more can reach it
            pass
    os._exit(status)
