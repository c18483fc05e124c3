"""One line on the terminal when numba compiles kernels: the first run of a fresh checkout, or the
first after an edit of the sources (which removes every cached kernel, :mod:`simbase.kernel_cache`).

The project's kernels are ``numba.njit(cache=True)``: the first call in a checkout compiles
them into ``__pycache__`` (tens of seconds in all), every later run loads them. Without a
word, that first run looks stalled. :func:`compile_notice` listens to numba's
``"numba:compile"`` event (``numba.core.event``), which fires when a function is compiled and
not when it is loaded from the cache, and writes :data:`MESSAGE` once, at the first compilation.

``python -m assembly.run`` passes the message of :class:`simbase.kernel_warmup.Warmup`: the
notice with the expected time (:func:`notice_text`) on a first run, when the run's kernels are
not cached, and no message otherwise, so a later run that compiles a kernel or two (for a
feature such as wind) says nothing.
"""
from __future__ import annotations

import math
import sys
from contextlib import contextmanager
from typing import Callable, Iterator, TextIO

from numba.core import event

__all__ = ["MESSAGE", "notice_text", "CompileNotice", "compile_notice"]

MESSAGE = "compiling kernels (first run after an install or an edit: numba caches them in __pycache__)"


def notice_text(expected_s: float | None) -> str:
    """:data:`MESSAGE` with the expected compile time, rounded up to 5 s (none if None).

    Parameters
    ----------
    expected_s : float or None, s

    Returns
    -------
    str
    """
    if expected_s is None:
        return MESSAGE
    about = max(5, 5 * math.ceil(expected_s / 5.0))
    return (f"compiling kernels (first run after an install or an edit, about {about} s: numba caches them "
            "in __pycache__)")


class CompileNotice(event.Listener):
    """A numba event listener that calls ``write(message)`` at the first compilation only.

    Parameters
    ----------
    write : callable taking the line
    message : str or None, default :data:`MESSAGE`; None counts the compilations silently

    Attributes
    ----------
    compilations : int, the compilations seen (each function and type signature is one)
    """

    def __init__(self, write: Callable[[str], None], message: str | None = MESSAGE):
        self._write = write
        self._message = message
        self.compilations = 0

    def on_start(self, ev) -> None:
        """A compilation starts: write the message if it is the first.

        Parameters
        ----------
        ev : numba.core.event.Event, the ``"numba:compile"`` event
        """
        if self.compilations == 0 and self._message is not None:
            self._write(self._message)
        self.compilations += 1

    def on_end(self, ev) -> None:
        """A compilation ends: nothing to do.

        Parameters
        ----------
        ev : numba.core.event.Event, the ``"numba:compile"`` event
        """


def _tqdm_write(stream: TextIO) -> Callable[[str], None]:
    from tqdm import tqdm

    return lambda text: tqdm.write(text, file=stream)  # above a progress bar, if one is shown


@contextmanager
def compile_notice(stream: TextIO | None = None, message: str | None = MESSAGE) -> Iterator[CompileNotice]:
    """Within the block, the first numba compilation writes one line to ``stream`` (stderr).

    Parameters
    ----------
    stream : text stream, optional, default ``sys.stderr``
    message : str or None, the line (default :data:`MESSAGE`); None writes nothing

    Yields
    ------
    CompileNotice : its ``compilations`` count is readable after the block
    """
    listener = CompileNotice(_tqdm_write(sys.stderr if stream is None else stream), message)
    with event.install_listener("numba:compile", listener):
        yield listener
