"""Assembly points from M0 and the formation offsets (Section 3.3)."""
import math

import numpy as np
import pytest

from assembly.formation import (
    PAPER_FORMATION_HEADING_RAD,
    PAPER_LOOSE_OFFSETS_M,
    PAPER_REFERENCE_POINT_M,
    assembly_points,
    offsets_to_world,
)


def test_m0_is_the_geometric_centre_and_the_paper_points():
    pts = assembly_points(PAPER_REFERENCE_POINT_M, PAPER_LOOSE_OFFSETS_M, PAPER_FORMATION_HEADING_RAD, 5)
    assert np.allclose(pts.mean(axis=0), PAPER_REFERENCE_POINT_M)
    # mean offset is (-1800, 0, 0): the leader's point is 1800 m ahead of M0
    assert np.allclose(pts, [[6800, 0, 3000], [5300, -1500, 3000], [5300, 1500, 3000],
                             [3800, -3000, 3000], [3800, 3000, 3000]])
    assert pts[1, 1] < 0 < pts[2, 1]  # point 2 west (left), point 3 east (right) of a north-heading V


def test_rotation_forward_right_up():
    off = np.array([[100.0, 0, 0], [0, 100.0, 0], [0, 0, 100.0]])
    east = offsets_to_world(off, math.pi / 2)  # formation heading east
    assert np.allclose(east, [[0, 100, 0], [-100, 0, 0], [0, 0, 100]])  # forward = east, right = south
    rng = np.random.default_rng(2)
    o = rng.normal(size=(6, 3)) * 1000
    for psi in rng.uniform(-4, 4, 5):  # distances preserved, rotation about the vertical only
        w = offsets_to_world(o, psi)
        assert np.allclose(np.linalg.norm(w[:, None] - w[None], axis=-1),
                           np.linalg.norm(o[:, None] - o[None], axis=-1))
        assert np.allclose(w[:, 2], o[:, 2])


def test_bad_offsets():
    with pytest.raises(ValueError, match="4 offsets for 5 aircraft"):
        assembly_points(PAPER_REFERENCE_POINT_M, PAPER_LOOSE_OFFSETS_M[:4], 0.0, 5)
    dup = PAPER_LOOSE_OFFSETS_M.copy()
    dup[3] = dup[1]
    with pytest.raises(ValueError, match="offsets 2 and 4 are the same"):
        assembly_points(PAPER_REFERENCE_POINT_M, dup, 0.0)
    nan = PAPER_LOOSE_OFFSETS_M.copy()
    nan[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"offsets_m\[2\]"):
        assembly_points(PAPER_REFERENCE_POINT_M, nan, 0.0)
    with pytest.raises(ValueError, match="reference_point_m"):
        assembly_points([0.0, np.nan, 0.0], PAPER_LOOSE_OFFSETS_M, 0.0)
