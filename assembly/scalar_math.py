"""Scalar helpers for the guidance layer's numba kernels, with numpy's exact rules.

The kernels replace numpy array expressions bit for bit (``tests/test_guidance_equivalence.py``),
so these reproduce ``np.clip`` (NaN passes through) and ``consensus.wrap_pi`` on one float;
they are inlined into the kernels (``inline="always"``), as a call per element would cost.
Numba's on-disk cache does not track calls across modules: after editing this file, clear
the ``__pycache__`` folders of the modules that call it.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["clip", "wrap"]


@numba.njit(cache=True, inline="always")
def clip(x, lo, hi):
    """np.clip's scalar rule: NaN passes, else min(max(x, lo), hi) with numpy's comparisons."""
    if x != x:
        return x
    m = x if x > lo else lo
    return m if m < hi else hi


@numba.njit(cache=True, inline="always")
def wrap(a):
    """(a + pi) % 2 pi - pi: :func:`assembly.consensus.wrap_pi` for one float, in [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi
