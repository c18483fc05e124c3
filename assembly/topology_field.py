"""The topology, the potential field and the link state of one guidance step in one call.

Every guidance step the mission forms the graphs of Section 3.1 from what each aircraft
knows (:func:`assembly.topology.adjacency`), the repulsion of Section 3.2 among the aircraft
each one weighs (:func:`assembly.apf.repulsive_force` with ``mask = A``: the information
the aircraft are told over their links) and which G2 links are made and which aircraft feel
the field (:func:`assembly.topology.link_state`, for the events). :func:`topology_and_field`
does the three in one compiled call on the three kernels, or composes the three numpy
references with ``method="numpy"``; ``tests/test_guidance_equivalence.py`` checks one against
the other at 1e-12. The scenario's constants go in once, as one vector declared by
:data:`FIELD_PARAMS` (:func:`pack_field_params`).
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from assembly.apf import MAX_PAIR_FORCE_MPS, repulsive_force, repulsive_force_kernel
from assembly.topology import Topology, adjacency, adjacency_kernel, link_state, link_state_kernel
from simbase.layout import Layout

__all__ = ["FIELD_PARAMS", "pack_field_params", "TopologyField", "topology_and_field",
           "topology_and_field_kernel"]

FIELD_PARAMS = Layout("topology and field parameters", [
    ("c0", 1), ("comm_radius_m", 1), ("h", 1), ("variable", 1),  # f(z) of Section 3.1, G2 on/off
    ("b", 1), ("c_m", 1), ("z_min_m", 1), ("z_max_m", 1), ("max_force_mps", 1), ("continuous_force", 1),
    ("link_event_weight", 1),  # a G2 link is "made" above this weight (the link events)
])
_C0, _RC, _H, _VAR = FIELD_PARAMS.c0, FIELD_PARAMS.comm_radius_m, FIELD_PARAMS.h, FIELD_PARAMS.variable
_B, _CM, _ZMIN, _ZMAX = FIELD_PARAMS.b, FIELD_PARAMS.c_m, FIELD_PARAMS.z_min_m, FIELD_PARAMS.z_max_m
_FMAX, _CONT, _THR = FIELD_PARAMS.max_force_mps, FIELD_PARAMS.continuous_force, FIELD_PARAMS.link_event_weight


def pack_field_params(topology_params, apf_params, variable: bool, link_event_weight: float,
                      max_force_mps: float = MAX_PAIR_FORCE_MPS) -> np.ndarray:
    """The :data:`FIELD_PARAMS` vector: the scenario's ``[topology]`` and ``[apf]`` sections, the
    variable (True) or static topology, and ``[outputs] link_event_weight``; float64 (size,)."""
    vals = {"c0": topology_params.c0, "comm_radius_m": topology_params.comm_radius_m, "h": topology_params.h,
            "variable": bool(variable), "b": apf_params.b, "c_m": apf_params.c_m,
            "z_min_m": apf_params.z_min_m, "z_max_m": apf_params.z_max_m, "max_force_mps": max_force_mps,
            "continuous_force": bool(apf_params.continuous_force), "link_event_weight": link_event_weight}
    p = np.zeros(FIELD_PARAMS.size)
    for name in FIELD_PARAMS.names:
        p[FIELD_PARAMS.slice(name)] = float(vals[name])
    return p


class TopologyField(NamedTuple):
    topo: Topology  # the graphs and the belief distances
    F: np.ndarray  # (N, 3) repulsion, m/s
    linked: np.ndarray  # (N, N) bool, G2 links made
    active: np.ndarray  # (N,) bool, aircraft feeling the field
    links_changed: bool  # linked differs from linked_prev
    field_changed: bool  # active differs from active_prev


def topology_and_field(X: np.ndarray, Xh: np.ndarray, g1: np.ndarray, heard: np.ndarray, pk: np.ndarray,
                       linked_prev: np.ndarray, active_prev: np.ndarray, topology_params=None,
                       apf_params=None, method: str = "numba") -> TopologyField:
    """Graphs, repulsion and link state of one step (module docstring).

    Parameters
    ----------
    X : (N, 12) fleet state
    Xh : (N, N, 12) what each aircraft knows of the others (:func:`assembly.topology.perfect_beliefs`
        for a perfect network)
    g1 : (N, N) bool, G1 (``g1[i, j]``: i receives from j)
    heard : (N, N) bool, the links that carry information
    pk : (FIELD_PARAMS.size,) from :func:`pack_field_params`
    linked_prev, active_prev : (N, N) and (N,) bool, the link state of the previous step
    topology_params, apf_params : the sections ``pk`` was packed from (read by ``method="numpy"`` only)
    method : {"numba", "numpy"}

    Returns
    -------
    TopologyField
    """
    if method == "numba":
        if not heard.flags.writeable:  # one compiled signature: a read-only array is another numba type
            heard = heard.copy()
        A1, A2, A, z, F, linked, active, lc, fc = topology_and_field_kernel(X, Xh, g1, heard, pk, linked_prev,
                                                                           active_prev)
        topo = Topology(A1=A1, A2=A2, A=A, distances_m=z)
        return TopologyField(topo, F, linked, active, bool(lc), bool(fc))
    if method != "numpy":
        raise ValueError(f"topology_and_field method = {method!r}; expected 'numba' or 'numpy'")
    topo = adjacency(X, g1, topology_params, variable=bool(pk[_VAR]), Xh=Xh, heard=heard, method="numpy")
    F = repulsive_force(X, topo.A, apf_params, Xh=Xh, max_force_mps=float(pk[_FMAX]), method="numpy")
    linked, active, lc, fc = link_state(topo.A2, float(pk[_THR]), F, linked_prev, active_prev, method="numpy")
    return TopologyField(topo, F, linked, active, lc, fc)


@numba.njit(cache=True)
def topology_and_field_kernel(X, Xh, g1, heard, pk, linked_prev, active_prev):
    """numba twin of :func:`topology_and_field`: A1, A2, A, z, F, linked, active, links_changed,
    field_changed."""
    A1, A2, A, z = adjacency_kernel(X, Xh, g1, heard, pk[_C0], pk[_RC], pk[_H], pk[_VAR] != 0.0)
    n = X.shape[0]
    mask = np.empty((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            mask[i, j] = A[i, j] != 0.0
    F = repulsive_force_kernel(X, Xh, mask, pk[_B], pk[_CM], pk[_ZMIN], pk[_ZMAX], pk[_FMAX],
                               pk[_CONT] != 0.0)
    linked, active, lc, fc = link_state_kernel(A2, pk[_THR], F, linked_prev, active_prev)
    return A1, A2, A, z, F, linked, active, lc, fc
