"""Variable communication topology (Section 3.1): G = G1 + G2.

Convention (the paper's): ``A[i, j] = a_ji`` is the weight with which aircraft i receives
from aircraft j, i.e. the directed edge j -> i. A scenario lists G1 as 1-based
``(from, to)`` pairs, so edge (j, i) sets ``A1[i-1, j-1] = 1``. Degrees are in-degrees,
``D = diag(sum_j A[i, j])`` and ``L = D - A``, so every row of L sums to zero and the
consensus protocol ``xdot_i = sum_j a_ji (x_j - x_i)`` reads ``xdot = -L x``.

G2 links every pair within the communication radius R_c that has no G1 edge, with weight
``f(z) = 1 / (1 + exp(c0 z / R_c - h))`` (f ~ 1 close by, 0.5 at z = 0.6 R_c with the paper's
c0 = 15, h = 9, and 0.0025 at R_c). The text's bracket "c0 (z/R_c - h)" would make f == 1
over the whole range; it is read as above (docs/model.md §6).

Each aircraft builds its own row of the graph from what it knows of the others
(``Xh[i, j]``, the beliefs of :func:`perfect_beliefs` or of a network model): its distances
are z_ij = |p_i - p_hat_ij| and a link that carries no message has weight 0.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from aircraft import S
from simbase.schema import FieldError, Section, param

__all__ = [
    "S_POS", "G1_GENERATORS", "TopologyParams", "Topology", "link_weight", "pairwise_distances",
    "perfect_beliefs", "belief_distances", "adjacency", "adjacency_kernel", "link_state", "link_state_kernel",
]

_IX, _IY, _IH = int(S.x), int(S.y), int(S.h)
S_POS = slice(_IX, _IH + 1)



def _parse_g1(value):
    """G1 as written in a scenario: a generator name or explicit 1-based [from, to] edges."""
    if isinstance(value, str):
        base = value[:-len("+hub")] if value.endswith("+hub") else value
        if base not in G1_GENERATORS and not (base.startswith("nearest:") and base[8:].isdigit()):
            raise ValueError(f"one of {', '.join(repr(g) for g in G1_GENERATORS)}, 'nearest:K', any of them "
                             "followed by '+hub', or a list of "
                             "[from, to] edges")
        return value
    if not isinstance(value, (list, tuple)) or not value:
        raise ValueError("a list of [from, to] edges (1-based aircraft numbers) or a generator name")
    edges = []
    for k, e in enumerate(value):
        if (not isinstance(e, (list, tuple)) or len(e) != 2
                or not all(isinstance(a, (int, np.integer)) and not isinstance(a, bool) for a in e)):
            raise FieldError(f"[{k}]", e, "[from, to] with two aircraft numbers")
        if e[0] == e[1]:
            raise FieldError(f"[{k}]", e, "two different aircraft (no self-loops)")
        edges.append((int(e[0]), int(e[1])))
    return tuple(edges)


G1_GENERATORS: tuple[str, ...] = ("paper", "ring", "chain_ring")  # and "nearest:K" (assembly.graphs)


@dataclass(frozen=True)
class TopologyParams(Section):
    """The communication topology of Section 3.1: G1 and the distance-based weight f(z)."""

    mode: str = param("variable", "variable: G1 + distance-based G2 (paper); static: G1 only (ablation)",
                      choices=("variable", "static"), source="paper")
    g1_edges: Any = param("paper", "G1 as [from, to] edges (1-based), or a generator (assembly.graphs): "
                          "\"paper\" (the ring 1->2->4->5->3->1 for 5 aircraft, 2 and 3 not linked; any N), "
                          "\"ring\", \"chain_ring\" or \"nearest:K\" (the K nearest tight slots), each "
                          "optionally \"+hub\" (aircraft 1 also broadcasts to all)",
                          kind="custom", parse=_parse_g1,
                          type_text="edges or string", default_text='"paper"')
    c0: float = param(15.0, "steepness c0 of f(z) (Section 4)", unit="1", lo=0.0, lo_open=True,
                      source="paper")
    comm_radius_m: float = param(1800.0, "communication radius R_c (Section 4)", unit="m", lo=0.0,
                                 lo_open=True, source="paper")
    h: float = param(9.0, "offset h of f(z) (Section 4)", unit="1", source="paper")


@dataclass(frozen=True)
class Topology:
    """The graphs at one instant; all (N, N) except ``distances_m``' diagonal (zero).

    ``A1, A2, A`` adjacency (``A[i, j]``: i receives from j), ``D`` in-degree (diagonal
    matrix), ``L = D - A``, ``distances_m`` pairwise 3-D distances. ``D`` and ``L`` are
    computed on first access (the guidance loop never reads them).
    """

    A1: np.ndarray
    A2: np.ndarray
    A: np.ndarray
    distances_m: np.ndarray

    @functools.cached_property
    def D(self) -> np.ndarray:
        return np.diag(self.A.sum(axis=1))

    @functools.cached_property
    def L(self) -> np.ndarray:
        return self.D - self.A

    @property
    def L1(self) -> np.ndarray:
        return np.diag(self.A1.sum(axis=1)) - self.A1

    @property
    def L2(self) -> np.ndarray:
        return np.diag(self.A2.sum(axis=1)) - self.A2


def link_weight(z_m, params: TopologyParams) -> np.ndarray:
    """f(z) = 1 / (1 + exp(c0 z / R_c - h)), the G2 weight at distance z (m)."""
    z = np.asarray(z_m, dtype=float)
    return 1.0 / (1.0 + np.exp(params.c0 * z / params.comm_radius_m - params.h))


def pairwise_distances(positions_m: np.ndarray) -> np.ndarray:
    """(N, N) Euclidean distances between the rows of an (N, 3) position array."""
    p = np.asarray(positions_m, dtype=float)
    d = p[:, None, :] - p[None, :, :]
    return np.sqrt(np.einsum("ijk,ijk->ij", d, d))


def perfect_beliefs(X: np.ndarray) -> np.ndarray:
    """Beliefs of a perfect network: ``Xh[i, j] = X[j]`` for every receiver i, (N, N, 12) C-contiguous.

    The laws take what each aircraft i knows of every j as ``Xh[i, j]`` (its own row
    ``Xh[i, i]`` is its true state); :mod:`assembly.comms` builds them from messages.
    """
    X = np.asarray(X, dtype=float)
    Xh = np.empty((X.shape[0],) + X.shape)
    Xh[:] = X
    return Xh


def belief_distances(X: np.ndarray, Xh: np.ndarray) -> np.ndarray:
    """z_ij = |p_i - p_hat_ij|: distance from each aircraft to where it believes each other is, (N, N) m."""
    d = np.asarray(X, dtype=float)[:, None, S_POS] - np.asarray(Xh, dtype=float)[:, :, S_POS]
    z = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
    np.fill_diagonal(z, 0.0)
    return z


def adjacency(X: np.ndarray, g1: np.ndarray, params: TopologyParams, variable: bool = True,
              Xh: np.ndarray | None = None, heard: np.ndarray | None = None,
              method: str = "numba") -> Topology:
    """The graphs G1, G2 and G = G1 + G2 at one instant (Section 3.1).

    Parameters
    ----------
    X : (N, 12) fleet state (``aircraft.state.S`` columns); positions x, y, h in m
    g1 : (N, N) array, nonzero where i receives from j in G1 (diagonal ignored)
    params : TopologyParams
    variable : bool
        False gives the static topology (A2 = 0), the ablation of Section 4.
    Xh : (N, N, 12), optional
        What each aircraft knows of the others (``Xh[i, j]``, :func:`perfect_beliefs` when None):
        distances are z_ij = |p_i - p_hat_ij|.
    heard : (N, N) bool, optional
        Links that currently carry information (all when None); a link not heard has weight 0,
        in G1 too.
    method : {"numba", "numpy"}
        :func:`adjacency_kernel` or the numpy code of this function (its reference).

    Returns
    -------
    Topology
        ``A2[i, j] = f(z_ij)`` where ``z_ij <= R_c``, ``i != j``, ``A1[i, j] == 0`` and heard.
    """
    X = np.ascontiguousarray(X, dtype=float)
    n = X.shape[0]
    if X.ndim != 2 or X.shape[1] != 12:
        raise ValueError(f"adjacency X: shape {X.shape}; expected (N, 12) fleet states")
    if np.shape(g1) != (n, n):
        raise ValueError(f"adjacency g1: shape {np.shape(g1)}; expected ({n}, {n}) for {n} aircraft")
    Xh = perfect_beliefs(X) if Xh is None else np.ascontiguousarray(Xh, dtype=float)
    heard = np.ones((n, n), dtype=np.bool_) if heard is None else np.ascontiguousarray(heard, dtype=np.bool_)
    g = np.ascontiguousarray(np.asarray(g1) != 0)
    if method == "numba":
        A1, A2, A, z = adjacency_kernel(X, Xh, g, heard, float(params.c0), float(params.comm_radius_m),
                                        float(params.h), bool(variable))
        return Topology(A1=A1, A2=A2, A=A, distances_m=z)
    if method != "numpy":
        raise ValueError(f"adjacency method = {method!r}; expected 'numba' or 'numpy'")
    z = belief_distances(X, Xh)
    off = ~np.eye(n, dtype=bool)
    A1 = (g & heard & off).astype(float)
    if variable:
        mask = (z <= params.comm_radius_m) & (A1 == 0.0) & heard & off
        A2 = np.where(mask, link_weight(z, params), 0.0)
    else:
        A2 = np.zeros((n, n))
    return Topology(A1=A1, A2=A2, A=A1 + A2, distances_m=z)


@numba.njit(cache=True)
def adjacency_kernel(X, Xh, g1, heard, c0, R, h, variable):
    """numba twin of :func:`adjacency`: returns A1, A2, A and the belief distances z, each (N, N)."""
    n = X.shape[0]
    A1 = np.zeros((n, n))
    A2 = np.zeros((n, n))
    A = np.zeros((n, n))
    z = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dx = X[i, _IX] - Xh[i, j, _IX]
            dy = X[i, _IY] - Xh[i, j, _IY]
            dh = X[i, _IH] - Xh[i, j, _IH]
            zij = math.sqrt(dx * dx + dy * dy + dh * dh)
            z[i, j] = zij
            if not heard[i, j]:
                continue
            if g1[i, j]:
                A1[i, j] = 1.0
            elif variable and zij <= R:
                A2[i, j] = 1.0 / (1.0 + math.exp(c0 * zij / R - h))
            A[i, j] = A1[i, j] + A2[i, j]
    return A1, A2, A, z


def link_state(A2: np.ndarray, threshold: float, F: np.ndarray, linked_prev: np.ndarray,
               active_prev: np.ndarray, method: str = "numba"):
    """Which G2 links are made and which aircraft feel the potential field, and whether either
    changed since the previous step (the link and field events are formed only then).

    Parameters
    ----------
    A2 : (N, N) G2 weights
    threshold : float, a link is made above it (either direction)
    F : (N, 3) repulsion, m/s
    linked_prev : (N, N) bool, ``linked`` of the previous step
    active_prev : (N,) bool, ``active`` of the previous step
    method : {"numba", "numpy"}

    Returns
    -------
    linked (N, N) bool = (A2 > threshold) | (A2 > threshold).T, active (N,) bool = any(F != 0, axis=1),
    links_changed bool (linked != linked_prev anywhere), field_changed bool (active != active_prev anywhere).
    """
    if method == "numba":
        return link_state_kernel(np.ascontiguousarray(A2, dtype=float), float(threshold),
                                 np.ascontiguousarray(F, dtype=float), linked_prev, active_prev)
    if method != "numpy":
        raise ValueError(f"link_state method = {method!r}; expected 'numba' or 'numpy'")
    over = np.asarray(A2) > threshold
    linked, active = over | over.T, np.any(np.asarray(F) != 0.0, axis=1)
    return linked, active, not np.array_equal(linked, linked_prev), not np.array_equal(active, active_prev)


@numba.njit(cache=True)
def link_state_kernel(A2, thr, F, linked_prev, active_prev):
    """numba twin of :func:`link_state`."""
    n = A2.shape[0]
    linked = np.empty((n, n), dtype=np.bool_)
    links_changed = False
    for i in range(n):
        for j in range(n):
            v = A2[i, j] > thr or A2[j, i] > thr
            linked[i, j] = v
            if v != linked_prev[i, j]:
                links_changed = True
    active = np.zeros(n, dtype=np.bool_)
    field_changed = False
    for i in range(n):
        for k in range(F.shape[1]):
            if F[i, k] != 0.0:
                active[i] = True
        if active[i] != active_prev[i]:
            field_changed = True
    return linked, active, links_changed, field_changed
