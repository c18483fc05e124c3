"""State-based conflict detection (assembly.conflict_detection) against the straight-line definition.

* Property: on random encounters the exact loss-of-separation interval is the one a fine sampling
  of the relative motion finds (to the sampling step), and no interval is reported where the
  samples show none.
* A second, independent detector (the tcpa / dcpa algebra of the open air-traffic simulators'
  state-based detection, written out here) flags the same conflicts on 20,000 random encounters
  and finds the same entry times.
* The two faults of the closest-approach-only test: a pair that loses separation before its
  closest approach while still closing vertically, and a slow overtake whose loss of separation
  begins inside the look-ahead but whose closest approach lies beyond it. Both are conflicts; the
  closest-approach test misses both.
* The numba twin against the numpy reference.
"""
from __future__ import annotations

import numpy as np
import pytest

from assembly.conflict_detection import conflicts, loss_intervals

R, H, T = 300.0, 300.0, 20.6  # the layered method's defaults for the paper scenario: 2 z_min, R, look-ahead


def _random_encounters(rng, n):
    r = np.column_stack([rng.uniform(-4000, 4000, n), rng.uniform(-4000, 4000, n), rng.uniform(-600, 600, n)])
    v = np.column_stack([rng.uniform(-340, 340, n), rng.uniform(-340, 340, n), rng.uniform(-40, 40, n)])
    return r, v


def test_the_interval_is_the_sampled_loss_of_separation():
    rng = np.random.default_rng(1)
    r, v = _random_encounters(rng, 3000)
    dt = 0.005
    t = np.arange(-60.0, 60.0, dt)
    li = loss_intervals(r, v, R, H)
    checked = 0
    for k in range(len(r)):
        p = r[k][None, :] + t[:, None] * v[k][None, :]
        los = (np.hypot(p[:, 0], p[:, 1]) < R) & (np.abs(p[:, 2]) < H)
        t_in, t_out = li.t_in_s[k], li.t_out_s[k]
        if not np.isfinite(t_in) or t_in < t[0] + dt or t_out > t[-1] - dt:
            if not (t_in < t_out):
                assert not los.any(), k  # nothing reported: nothing sampled
            continue  # an interval beyond the sampled window
        if t_out - t_in > 2 * dt:
            idx = np.flatnonzero(los)
            assert idx.size, k
            assert abs(t[idx[0]] - t_in) <= dt and abs(t[idx[-1]] - t_out) <= dt, k
            assert los[idx[0]:idx[-1] + 1].all()  # one interval
            checked += 1
    assert checked > 100  # enough encounters do lose separation inside the window


def _independent_detector(r, v, R, H, T):
    """The tcpa / dcpa form of state-based detection (horizontal closest approach, then the
    half-width of the horizontal interval from dcpa, the vertical crossings), written independently."""
    dx, dy, dalt = r[:, 0], r[:, 1], r[:, 2]
    du, dv, dvs = v[:, 0], v[:, 1], v[:, 2]
    vrel2 = np.maximum(du * du + dv * dv, 1e-12)
    tcpa = -(du * dx + dv * dy) / vrel2
    dist2 = dx * dx + dy * dy
    dcpa2 = np.maximum(dist2 - tcpa * tcpa * vrel2, 0.0)
    hor = dcpa2 < R * R
    dtinhor = np.sqrt(np.maximum(R * R - dcpa2, 0.0) / vrel2)
    tinhor = np.where(hor, tcpa - dtinhor, 1e9)
    touthor = np.where(hor, tcpa + dtinhor, -1e9)
    dvs_s = np.where(np.abs(dvs) < 1e-9, 1e-9, dvs)
    tcrosshi = (H - dalt) / dvs_s
    tcrosslo = (-H - dalt) / dvs_s
    tinver = np.minimum(tcrosshi, tcrosslo)
    toutver = np.maximum(tcrosshi, tcrosslo)
    tin = np.maximum(tinver, tinhor)
    tout = np.minimum(toutver, touthor)
    return (tin <= tout) & (tout > 0.0) & (tin < T), tin


def test_an_independent_state_based_detector_agrees_on_random_encounters():
    rng = np.random.default_rng(2)
    r, v = _random_encounters(rng, 20000)
    li = loss_intervals(r, v, R, H)
    ours = conflicts(li, T)
    theirs, tin = _independent_detector(r, v, R, H, T)
    # grazing encounters (an entry within a microsecond of the horizon or of the present) may differ
    edge = (np.abs(tin - T) < 1e-6) | (np.abs(li.t_out_s) < 1e-6)
    assert ours.sum() > 300
    assert np.array_equal(ours[~edge], theirs[~edge])
    both = ours & theirs
    assert np.allclose(li.t_in_s[both], tin[both], rtol=0, atol=1e-6)


def _cpa_only(r, v, R, H, T):
    """The closest-approach-only test (assembly.avoidance, detector = "cpa"): separation tested at the
    3-D closest approach only, and that closest approach required inside the look-ahead."""
    vv = np.einsum("ij,ij->i", v, v)
    t = np.maximum(-np.einsum("ij,ij->i", r, v) / vv, 0.0)
    c = r + v * t[:, None]
    return (t > 0.0) & (t < T) & (np.hypot(c[:, 0], c[:, 1]) < R) & (np.abs(c[:, 2]) < H)


def test_a_pair_losing_separation_before_its_closest_approach_is_a_conflict():
    # 53 m apart horizontally and 307 m vertically at the horizontal closest approach (2.3 s), still
    # closing vertically at 21 m/s: the vertical standard is crossed at 2.3 + 7/21 s
    v = np.array([[-150.0, 0.0, -21.0]])
    r = np.array([[150.0 * 2.3, 53.0, 307.0 + 21.0 * 2.3]])
    li = loss_intervals(r, v, R, H)
    assert li.t_cpa_s[0] == pytest.approx(2.3) and li.d_cpa_m[0] == pytest.approx(53.0)
    assert li.t_in_s[0] == pytest.approx(2.3 + 7.0 / 21.0)
    assert conflicts(li, T)[0]
    assert not _cpa_only(r, v, R, H, T)[0]  # the closest-approach test passes it as clear


def test_a_slow_overtake_losing_separation_inside_the_look_ahead_is_a_conflict():
    # 10 m/s of closing speed from 495 m behind: separation lost at 19.5 s, closest approach at 49.5 s
    r, v = np.array([[495.0, 0.0, 0.0]]), np.array([[-10.0, 0.0, 0.0]])
    li = loss_intervals(r, v, R, H)
    assert li.t_in_s[0] == pytest.approx(19.5) and li.t_cpa_s[0] == pytest.approx(49.5)
    assert conflicts(li, T)[0] and not conflicts(li, 19.0)[0]
    assert not _cpa_only(r, v, R, H, T)[0]


def test_pairs_already_in_loss_and_parallel_motions():
    li = loss_intervals(np.array([[100.0, 0.0, 50.0], [100.0, 0.0, 500.0], [1000.0, 0.0, 0.0]]),
                        np.zeros((3, 3)), R, H)
    assert li.t_in_s[0] == -np.inf and li.t_out_s[0] == np.inf  # together for ever: a conflict
    assert li.t_in_s[1] == np.inf and li.t_in_s[2] == np.inf  # apart for ever: none
    assert conflicts(li, T).tolist() == [True, False, False]
    li = loss_intervals(np.array([[-500.0, 0.0, 0.0]]), np.array([[-150.0, 0.0, 0.0]]), R, H)
    assert li.t_out_s[0] < 0.0 and not conflicts(li, T)[0]  # a pair that has passed


@pytest.mark.parametrize("n", [1, 3, 12])
def test_the_kernel_matches_the_reference(n):
    rng = np.random.default_rng(n)
    r, v = (a.reshape(n, n, 3) for a in _random_encounters(rng, n * n))
    r[0, 0] = 0.0
    v[0, 0] = 0.0
    a, b = loss_intervals(r, v, R, H, method="numba"), loss_intervals(r, v, R, H, method="numpy")
    for x, y in zip(a, b):
        assert np.allclose(x, y, rtol=1e-12, atol=1e-9, equal_nan=True)
