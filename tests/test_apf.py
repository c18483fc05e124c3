"""Artificial potential field (Section 3.2)."""
import math

import numpy as np
import pytest

from assembly.apf import (
    ApfParams,
    blend_velocity,
    commands_from_force,
    force_magnitude,
    potential,
    repulsive_force,
)
from assembly.formation import PAPER_LOOSE_OFFSETS_M, PAPER_TIGHT_OFFSETS_M
from assembly.topology import TopologyParams

from conftest import fleet_at

METHODS = pytest.mark.parametrize("method", ["numpy", "numba"])

P = ApfParams()


def test_zero_beyond_zmax_and_continuous_there():
    z = np.array([P.z_max_m + 1e-6, P.z_max_m + 1.0, 5000.0])
    assert np.all(potential(z, P) == 0) and np.all(force_magnitude(z, P) == 0)
    eps = np.array([1e-3, 1e-2, 1e-1])
    f_in = force_magnitude(P.z_max_m - eps, P)
    phi_in = potential(P.z_max_m - eps, P)
    slope = abs(force_magnitude(P.z_max_m - 1.0, P) / 1.0)  # |df/dz| near z_max
    assert np.all(f_in >= 0) and np.all(f_in <= 2 * slope * eps)  # force -> 0 linearly
    assert np.all(phi_in >= 0) and np.all(phi_in <= slope * eps ** 2)  # potential -> 0 quadratically
    assert potential(P.z_max_m, P) == pytest.approx(0.0, abs=1e-12)


def test_force_is_minus_gradient_of_potential_and_grows_without_bound():
    z = np.linspace(P.z_min_m + 5, P.z_max_m - 5, 200)
    h = 1e-3
    num = -(potential(z + h, P) - potential(z - h, P)) / (2 * h)
    assert np.allclose(num, force_magnitude(z, P), rtol=1e-5)
    assert np.all(np.diff(force_magnitude(z, P)) < 0) and np.all(np.diff(potential(z, P)) < 0)
    near = P.z_min_m + np.array([1.0, 0.1, 0.01, 0.001])
    f = force_magnitude(near, P)
    assert np.all(np.diff(f) > 0) and f[-1] > 1e9
    assert np.isinf(potential(P.z_min_m, P)) and np.isinf(potential(P.z_min_m - 1, P))


@METHODS
def test_pair_forces_are_antisymmetric_and_point_away(method):
    rng = np.random.default_rng(5)
    for _ in range(50):
        a = rng.uniform(-300, 300, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        b = a + d * rng.uniform(P.z_min_m + 30, P.z_max_m)  # above the per-pair cap distance
        F = repulsive_force(fleet_at([a, b]), np.ones((2, 2)), P, method=method)
        assert np.allclose(F[0], -F[1])
        assert np.dot(F[0], a - b) > 0
        expected = min(float(force_magnitude(np.linalg.norm(a - b), P)), 1.0e4)  # the per-pair cap
        assert np.linalg.norm(F[0]) == pytest.approx(expected, rel=1e-9)


@METHODS
def test_resultant_is_sum_over_mask_only(method):
    pos = fleet_at(np.array([[0, 0, 0], [300, 0, 0], [0, 400, 0], [5000, 0, 0]], float))
    full = repulsive_force(pos, np.ones((4, 4)), P, method=method)
    expected0 = (-force_magnitude(300.0, P) * np.array([1, 0, 0])
                 - force_magnitude(400.0, P) * np.array([0, 1, 0]))
    assert np.allclose(full[0], expected0)
    assert np.allclose(full[3], 0)
    mask = np.ones((4, 4))
    mask[0, 1] = 0  # 0 does not hear 1: no push on 0 from 1, still on 1 from 0
    part = repulsive_force(pos, mask, P, method=method)
    assert np.allclose(part[0], -force_magnitude(400.0, P) * np.array([0, 1, 0]))
    assert np.allclose(part[1], full[1])


def test_commands_from_force():
    F = np.array([[3.0, 4.0, 0.0], [0.0, -2.0, 2.0], [0.0, 0.0, 0.0]])
    c = commands_from_force(F)
    assert np.allclose(c.speed_mps, [5.0, math.sqrt(8), 0.0])
    assert np.allclose(c.heading_rad, [math.atan2(4, 3), -math.pi / 2, 0.0])
    assert np.allclose(c.pitch_rad, [0.0, math.pi / 4, 0.0])
    b = blend_velocity([150.0], [0.3], [0.0], np.zeros((1, 3)))
    assert np.allclose([b.speed_mps[0], b.heading_rad[0], b.pitch_rad[0]], [150.0, 0.3, 0.0])


def test_default_range_below_formation_spacings_and_comm_radius():
    for off in (PAPER_TIGHT_OFFSETS_M, PAPER_LOOSE_OFFSETS_M):
        d = np.linalg.norm(off[:, None] - off[None], axis=-1) + np.eye(len(off)) * 1e9
        assert P.z_max_m < d.min()
    assert P.z_max_m <= TopologyParams().comm_radius_m
    # the magnitudes ApfParams' docstring states: ~772 m/s at 300 m, 113 at 500, 26 at 700, 0 at z_max
    for z, f in ((300.0, 772.0), (500.0, 113.0), (700.0, 26.0)):
        assert force_magnitude(z, P) == pytest.approx(f, abs=0.5)
    assert force_magnitude(P.z_max_m, P) == pytest.approx(0.0, abs=1e-9)


def test_beliefs_move_the_force_to_where_the_neighbour_is_believed_to_be():
    X = fleet_at([[0.0, 0.0, 3000.0], [5000.0, 0.0, 3000.0]])
    Xh = np.stack([X, X])
    Xh[0, 1, 9] = 400.0  # aircraft 1 believes aircraft 2 is 400 m north of it (it is 5 km away)
    for method in ("numpy", "numba"):
        F = repulsive_force(X, np.ones((2, 2)), P, Xh=Xh, method=method)
        assert F[0] == pytest.approx([-float(force_magnitude(400.0, P)), 0.0, 0.0])
        assert np.all(F[1] == 0.0)  # 2 believes the truth: 5 km, out of range


def test_bad_params():
    with pytest.raises(ValueError, match="z_max_m"):
        ApfParams(z_min_m=500.0, z_max_m=400.0)
    with pytest.raises(ValueError, match="c_m"):
        ApfParams(c_m=float("nan"))


@METHODS
def test_pair_at_or_inside_zmin_gets_the_finite_cap(method):
    pos = fleet_at(np.array([[0, 0, 0], [P.z_min_m * 0.5, 0, 0], [0, 0, 0.0]]))
    F = repulsive_force(pos[:2], np.ones((2, 2)), P, max_force_mps=777.0, method=method)
    assert np.all(np.isfinite(F)) and np.allclose(F[0], [-777.0, 0, 0]) and np.allclose(F[1], [777.0, 0, 0])
    G = repulsive_force(pos[[0, 2]], np.ones((2, 2)), P, max_force_mps=777.0, method=method)  # coincident
    assert np.all(np.isfinite(G)) and np.allclose(G[0], -G[1])
    assert np.linalg.norm(G[0]) == pytest.approx(777.0)


@METHODS
def test_the_papers_field_as_written_differs_by_the_edge_force_and_drops_at_z_max(method):
    """continuous_force = False: f = g(z), the continuous field plus g(z_max) (19.7 m/s with the defaults,
    as the module docstring states), and a drop from g(z_max) to 0 at z_max."""
    raw = ApfParams(continuous_force=False)
    z = np.linspace(P.z_min_m + 5.0, P.z_max_m, 50)
    g_max = float(force_magnitude(P.z_max_m, raw))
    assert g_max == pytest.approx(19.7, abs=0.05)
    np.testing.assert_allclose(force_magnitude(z, raw), force_magnitude(z, P) + g_max, rtol=1e-12)
    assert force_magnitude(P.z_max_m + 1e-6, raw) == 0.0
    for dist, f in ((300.0, 792.0), (500.0, 133.0)):  # the values paper_strict.toml states
        assert force_magnitude(dist, raw) == pytest.approx(f, abs=0.5)
    h = 1e-3
    zz = z[1:-1]
    num = -(potential(zz + h, raw) - potential(zz - h, raw)) / (2 * h)
    assert np.allclose(num, force_magnitude(zz, raw), rtol=1e-5)
    X = fleet_at([[0.0, 0.0, 3000.0], [500.0, 0.0, 3000.0]])
    F = repulsive_force(X, np.ones((2, 2)), raw, method=method)
    assert F[0, 0] == pytest.approx(-float(force_magnitude(500.0, P)) - g_max, rel=1e-12)
