"""Separation as a measurement (assembly.separation): exact in continuous time between samples.

Straight-line encounters have closed-form collision, NMAC and loss-of-separation intervals; the
monitor must find them from samples however coarse, where the sampled minimum misses a pass
between samples. Turning encounters agree with 120 Hz samples within the stated chord bound
a dt^2 / 8 per aircraft. The numba kernel is checked against the numpy reference.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft import S
from assembly.scenario import ScenarioError, load_scenario
from assembly.separation import COLLISION, LOS, NMAC, SafetyParams, SeparationMonitor

CRIT = SafetyParams(collision_radius_m=150.0, nmac_horizontal_m=152.4, nmac_vertical_m=30.48,
                    separation_horizontal_m=300.0, separation_vertical_m=300.0)


def states(P: np.ndarray) -> np.ndarray:
    X = np.zeros(P.shape[:-1] + (12,))
    X[..., [S.x, S.y, S.h]] = P
    return X


def fly(monitor: SeparationMonitor, t: np.ndarray, P: np.ndarray) -> SeparationMonitor:
    for k in range(t.size):
        monitor.add(t[k], states(P[k]))
    return monitor


def interval(r0, v, radius, T):
    """Closed form: the time in [0, T] where |r0 + v t| < radius (any dimension)."""
    a, b, c = v @ v, r0 @ v, r0 @ r0 - radius ** 2
    if a == 0.0:
        return (0.0, T) if c < 0 else None
    disc = b * b - a * c
    if disc <= 0:
        return None
    lo, hi = max((-b - math.sqrt(disc)) / a, 0.0), min((-b + math.sqrt(disc)) / a, T)
    return (lo, hi) if hi > lo else None


def box(r0, v, H, V, T):
    h = interval(r0[:2], v[:2], H, T)
    z = interval(r0[2:], v[2:], V, T)
    if h is None or z is None:
        return None
    lo, hi = max(h[0], z[0]), min(h[1], z[1])
    return (lo, hi) if hi > lo else None


@pytest.mark.parametrize("method", ["numpy", "numba"])
def test_straight_line_encounters_match_the_closed_form_at_any_sampling(method):
    rng = np.random.default_rng(23)
    hits = {COLLISION: 0, NMAC: 0, LOS: 0}
    for _ in range(300):
        dt = float(rng.choice([0.1, 0.7, 2.3]))
        T = 40.0
        t = np.arange(0.0, T + 1e-9, dt)
        T = float(t[-1])
        p0 = rng.normal(0.0, [600.0, 600.0, 60.0], size=(2, 3))
        v = rng.normal(0.0, [150.0, 150.0, 8.0], size=(2, 3))
        P = p0[None] + t[:, None, None] * v[None]
        m = fly(SeparationMonitor(2, CRIT, method=method), t, P)
        r0, dv = p0[1] - p0[0], v[1] - v[0]
        tc = float(np.clip(-(r0 @ dv) / (dv @ dv), 0.0, T))
        assert m.pair_min[0] == pytest.approx(np.linalg.norm(r0 + dv * tc), abs=1e-6)
        assert m.pair_min_t[0] == pytest.approx(tc, abs=1e-6)
        for kind, iv in ((COLLISION, interval(r0, dv, 150.0, T)), (NMAC, box(r0, dv, 152.4, 30.48, T)),
                         (LOS, box(r0, dv, 300.0, 300.0, T))):
            if iv is None:
                assert m.events[0, kind] == 0 and m.time_in[0, kind] == 0.0
            else:
                hits[kind] += 1
                assert m.events[0, kind] == 1
                assert m.first_t[0, kind] == pytest.approx(iv[0], abs=1e-6)
                assert m.time_in[0, kind] == pytest.approx(iv[1] - iv[0], abs=1e-6)
    assert min(hits.values()) >= 5  # every region was exercised


def test_a_pass_between_samples_is_found_where_the_samples_miss_it():
    # head-on at 300 m/s closing, 100 m apart laterally; the closest approach falls between samples
    t = np.arange(0.0, 20.0, 0.1)
    P = np.zeros((t.size, 2, 3))
    P[:, 0, 0] = 150.0 * t
    P[:, 1, 0] = 3015.0 - 150.0 * t
    P[:, 1, 1] = 100.0
    m = fly(SeparationMonitor(2, CRIT), t, P)
    sampled = np.linalg.norm(P[:, 1] - P[:, 0], axis=1).min()
    assert sampled > 101.0  # the samples pass 15 m ahead and behind the closest approach
    assert m.minimum()[0] == pytest.approx(100.0, abs=1e-9)
    assert m.minimum()[2] == pytest.approx(10.05, abs=1e-9)
    c = m.collisions()[0]
    half = math.sqrt(150.0 ** 2 - 100.0 ** 2) / 300.0  # inside the sphere for |t - 10.05| < half
    assert c["first_t_s"] == pytest.approx(10.05 - half, abs=1e-9)
    assert c["duration_s"] == pytest.approx(2 * half, abs=1e-9) and c["entries"] == 1


def test_a_turning_encounter_agrees_with_120_hz_samples_within_the_chord_bound():
    V, bank = 150.0, math.radians(40.0)
    a = 9.80665 * math.tan(bank)
    R = V * V / a
    w = V / R

    def positions(t):
        p = np.zeros((t.size, 2, 3))
        p[:, 0, 0], p[:, 0, 1] = R * np.sin(w * t), R * (1.0 - np.cos(w * t))  # turning right from north
        p[:, 1, 0], p[:, 1, 1] = 2200.0 - V * t, 900.0 + 0.0 * t  # straight, heading south
        p[:, 1, 2] = 20.0
        return p

    fine = np.arange(0.0, 30.0 + 1e-9, 1.0 / 1200.0)  # ten times the FDM rate
    d_fine = np.linalg.norm(np.diff(positions(fine), axis=1)[:, 0], axis=1)
    for dt in (0.1, 1.0 / 120.0):
        t = np.arange(0.0, 30.0 + 1e-9, dt)
        m = fly(SeparationMonitor(2, CRIT), t, positions(t))
        bound = 2 * a * dt * dt / 8.0  # both chords (only one aircraft turns: half of it is slack)
        assert abs(m.pair_min[0] - d_fine.min()) <= bound + 1e-6
    assert 2 * a * 0.01 / 8.0 < 0.021  # the docs' figure at 10 Hz


@pytest.mark.parametrize("method", ["numpy", "numba"])
def test_each_entry_counts_once_and_the_time_inside_adds_up(method):
    # a pair that closes, opens and closes again, staying inside over many samples each time
    t = np.arange(0.0, 60.0, 0.1)
    P = np.zeros((t.size, 2, 3))
    P[:, 1, 1] = 200.0 - 150.0 * np.cos(2 * np.pi * t / 30.0)  # lateral distance 50..350 m, 50 at t = 0
    m = fly(SeparationMonitor(2, CRIT, method=method), t, P)
    # inside at t = 0 (the first sample counts as an entry), again about t = 30 s and t = 60 s
    assert m.events[0, COLLISION] == 3 and m.events[0, LOS] == 3 and m.first_t[0, COLLISION] == 0.0
    inside = (P[:, 1, 1] < 150.0).mean() * t[-1]
    assert m.time_in[0, COLLISION] == pytest.approx(inside, abs=0.2)


def test_the_numba_kernel_is_the_numpy_reference_on_random_tracks_with_lost_aircraft():
    rng = np.random.default_rng(7)
    n, T = 6, 300
    t = np.cumsum(rng.uniform(0.05, 0.2, T))
    P = np.cumsum(rng.normal(0.0, 40.0, (T, n, 3)), axis=0) + rng.normal(0.0, 300.0, (1, n, 3))
    P[120:, 2] = np.nan  # aircraft 3 lost at step 120
    P[200:210, 4] = np.nan
    crit = SafetyParams(collision_radius_m=250.0, nmac_horizontal_m=300.0, nmac_vertical_m=80.0,
                        separation_horizontal_m=600.0, separation_vertical_m=200.0)
    a, b = (fly(SeparationMonitor(n, crit, method=m), t, P) for m in ("numpy", "numba"))
    for name in ("inside", "events"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("pair_min", "pair_min_t", "time_in", "first_t"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)
    assert a.events.sum() > 10 and (a.events[:, COLLISION] > 0).sum() >= 3


def test_a_lost_aircraft_counts_nothing_after_it_is_gone():
    t = np.arange(0.0, 10.0, 0.1)
    P = np.zeros((t.size, 2, 3))
    P[:, 1, 0] = 1000.0 - 100.0 * t  # would collide at t = 10 s
    P[50:, 1] = np.nan
    m = fly(SeparationMonitor(2, CRIT), t, P)
    assert m.events.sum() == 0 and m.pair_min[0] == pytest.approx(510.0)


def test_the_criteria_come_from_the_safety_section_not_the_field(tmp_path):
    sc = load_scenario("paper", overrides={"apf.z_min_m": 100.0})
    assert sc.safety.collision_radius_m == 150.0  # the paper's z_min, whatever the field says
    assert sc.safety.nmac_horizontal_m == pytest.approx(152.4)
    assert sc.safety.nmac_vertical_m == pytest.approx(30.48)
    with pytest.raises(ScenarioError, match=r"\[safety\] collision_radius_m"):
        load_scenario("paper", overrides={"safety.collision_radius_m": -1.0})
