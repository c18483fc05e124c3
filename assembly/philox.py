"""Counter-based random numbers for many independent streams at once (Philox4x64-10).

The message layer (:mod:`assembly.comms`) gives every directed link its own random stream
and must draw for all N (N - 1) links in one vectorised step. A per-link
``numpy.random.Generator`` would need a Python loop over the links; a counter-based
generator does not: Philox4x64-10 (Salmon, Moraes, Dror & Shaw, "Parallel random numbers:
as easy as 1, 2, 3", SC'11) maps a 128-bit key and a 256-bit counter to four 64-bit words
with no state, so block ``s`` of every stream is one independent evaluation.

This is numpy's own ``numpy.random.Philox`` bit generator, bit for bit (tested): numpy
increments the counter before each block, so block ``s`` (s = 0, 1, ...) of the stream with
key ``k`` is ``philox4x64_10(counter = (s + 1, 0, 0, 0), key = k)``, i.e. raw outputs
``4 s .. 4 s + 3`` of ``numpy.random.Philox(key=k)``; and ``numpy.random.Philox(seed_seq)``
takes its key from ``seed_seq.generate_state(2, numpy.uint64)`` (:func:`stream_keys`).
Uniform doubles are numpy's ``Generator.random`` conversion, ``(word >> 11) * 2**-53`` in
[0, 1).

One round maps the counter (c0, c1, c2, c3) with key (k0, k1) to
``(hi(M1 c2) ^ c1 ^ k0, lo(M1 c2), hi(M0 c0) ^ c3 ^ k1, lo(M0 c0))``, hi/lo the halves of
the 128-bit product; the key is bumped by the Weyl constants (W0, W1) between rounds.

``philox_uniforms`` (numpy) is the readable reference; ``philox_uniforms_kernel`` (numba)
is the fast path, bit-identical (integer arithmetic only).
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["ROUNDS", "stream_keys", "philox4x64", "philox_uniforms", "philox_uniforms_kernel"]

ROUNDS = 10  # Philox4x64-10, numpy's and Random123's default

# Random123 / numpy constants of Philox4x64
_M0 = np.uint64(0xD2E7470EE14C6C93)
_M1 = np.uint64(0xCA5A826395121157)
_W0 = np.uint64(0x9E3779B97F4A7C15)
_W1 = np.uint64(0xBB67AE8584CAA73B)
_LO32 = np.uint64(0xFFFFFFFF)
_SH32 = np.uint64(32)
_SH11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0  # 2**-53


def stream_keys(seed_seq: np.random.SeedSequence, spawn_keys) -> np.ndarray:
    """Philox keys (M, 2) uint64 of the child streams ``spawn_key = seed_seq.spawn_key + k``.

    Child ``k`` is ``SeedSequence(seed_seq.entropy, spawn_key=seed_seq.spawn_key + k)``, the
    sequence ``seed_seq.spawn`` would build, so a stream depends only on the root seed and
    its own spawn key (never on how many other streams exist). Its key is
    ``child.generate_state(2, uint64)``, the key ``numpy.random.Philox(child)`` uses.

    Parameters
    ----------
    seed_seq : numpy.random.SeedSequence
    spawn_keys : sequence of M tuples of non-negative ints
    """
    base = tuple(seed_seq.spawn_key)
    out = np.empty((len(spawn_keys), 2), dtype=np.uint64)
    for m, k in enumerate(spawn_keys):
        child = np.random.SeedSequence(seed_seq.entropy, spawn_key=base + tuple(int(v) for v in k),
                                       pool_size=seed_seq.pool_size)
        out[m] = child.generate_state(2, np.uint64)
    return out


def _mulhilo(a, b):
    """(hi, lo) 64-bit halves of the 128-bit product of uint64 arrays a, b."""
    a0, a1 = a & _LO32, a >> _SH32
    b0, b1 = b & _LO32, b >> _SH32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _SH32) + (p01 & _LO32) + (p10 & _LO32)
    return p11 + (p01 >> _SH32) + (p10 >> _SH32) + (mid >> _SH32), a * b


def philox4x64(counter: np.ndarray, key: np.ndarray, rounds: int = ROUNDS) -> np.ndarray:
    """Philox4x64-R block function (numpy reference).

    Parameters
    ----------
    counter : (..., 4) uint64
    key : (..., 2) uint64 (broadcast against ``counter``)
    rounds : int, the number of rounds R

    Returns
    -------
    (..., 4) uint64
    """
    c = np.asarray(counter, dtype=np.uint64)
    k = np.asarray(key, dtype=np.uint64)
    c0, c1, c2, c3 = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
    k0, k1 = k[..., 0], k[..., 1]
    with np.errstate(over="ignore"):
        for r in range(rounds):
            if r:
                k0, k1 = k0 + _W0, k1 + _W1
            hi0, lo0 = _mulhilo(_M0, c0)
            hi1, lo1 = _mulhilo(_M1, c2)
            c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    return np.stack(np.broadcast_arrays(c0, c1, c2, c3), axis=-1)


def philox_uniforms(keys: np.ndarray, block: int) -> np.ndarray:
    """Four uniforms in [0, 1) per stream: block ``block`` of every stream (numpy reference).

    Parameters
    ----------
    keys : (M, 2) uint64, from :func:`stream_keys`
    block : int >= 0, the block index (the message layer uses its step counter)

    Returns
    -------
    (M, 4) float64, equal to ``Generator(Philox(key=keys[m])).random(4 (block + 1))[4 block:]``
    """
    keys = np.asarray(keys, dtype=np.uint64)
    ctr = np.zeros((keys.shape[0], 4), dtype=np.uint64)
    ctr[:, 0] = np.uint64(block + 1)
    return (philox4x64(ctr, keys) >> _SH11).astype(np.float64) * _TWO_M53


@numba.njit(cache=True)
def _mulhilo_scalar(a, b):
    lo32 = np.uint64(0xFFFFFFFF)
    s32 = np.uint64(32)
    a0, a1 = a & lo32, a >> s32
    b0, b1 = b & lo32, b >> s32
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> s32) + (p01 & lo32) + (p10 & lo32)
    return p11 + (p01 >> s32) + (p10 >> s32) + (mid >> s32), a * b


@numba.njit(cache=True)
def philox_uniforms_kernel(keys, block):
    """numba fast path of :func:`philox_uniforms` (bit-identical): keys (M, 2) uint64, block int."""
    m0 = np.uint64(0xD2E7470EE14C6C93)
    m1 = np.uint64(0xCA5A826395121157)
    w0 = np.uint64(0x9E3779B97F4A7C15)
    w1 = np.uint64(0xBB67AE8584CAA73B)
    s11 = np.uint64(11)
    scale = 1.0 / 9007199254740992.0
    n = keys.shape[0]
    out = np.empty((n, 4))
    start = np.uint64(block + 1)
    zero = np.uint64(0)
    for m in range(n):
        c0, c1, c2, c3 = start, zero, zero, zero
        k0, k1 = keys[m, 0], keys[m, 1]
        for r in range(ROUNDS):
            if r > 0:
                k0 += w0
                k1 += w1
            hi0, lo0 = _mulhilo_scalar(m0, c0)
            hi1, lo1 = _mulhilo_scalar(m1, c2)
            c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
        out[m, 0] = np.float64(c0 >> s11) * scale
        out[m, 1] = np.float64(c1 >> s11) * scale
        out[m, 2] = np.float64(c2 >> s11) * scale
        out[m, 3] = np.float64(c3 >> s11) * scale
    return out
