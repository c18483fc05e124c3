"""Conflict detection on constant-turn arcs (assembly.turn_prediction, ``[avoidance] detector = "arcs"``).

* Closed form: the arc positions are the coordinated turn's, x'' = -ω y', |v| constant, radius V / ω.
* Wings level, the arcs are the straight lines: the intervals equal the straight-line detector's
  (assembly.conflict_detection) to rounding, cut to the horizon.
* Property: on random turning encounters the intervals are those a fine sampling of the exact arcs
  finds, to the chord bound a step^2 / 8 (module docstring).
* The numba twin against the numpy reference, on beliefs that differ from the own states.
* The turning encounter: an aircraft banked into the path of another loses separation with it; the
  straight-line (tangent) prediction sees no conflict, the arcs do, and the tactical layer with
  ``detector = "arcs"`` resolves it while ``"intervals"`` does not.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft import S
from assembly.avoidance import TacticalAvoidance, relative_motion
from assembly.conflict_detection import conflicts, loss_intervals
from assembly.scenario import AvoidanceParams, load_scenario
from assembly.topology import perfect_beliefs
from assembly.turn_prediction import G_MPS2, arc_loss_intervals, arc_positions, turn_rates

R, H, T, STEP = 300.0, 300.0, 20.6, 0.25  # the layered defaults for the paper scenario, the arc step


def _state(x, y, h, V, psi, phi=0.0, gamma=0.0):
    s = np.zeros(12)
    s[S.x], s[S.y], s[S.h], s[S.V], s[S.psi], s[S.phi], s[S.theta] = x, y, h, V, psi, phi, gamma
    return s


def _random_fleet(rng, n, bank_deg=40.0, spread_m=2500.0):
    return np.array([_state(*rng.uniform(-spread_m, spread_m, 2), 3000 + rng.uniform(-300, 300),
                            rng.uniform(130, 170),
                            rng.uniform(-math.pi, math.pi), math.radians(rng.uniform(-bank_deg, bank_deg)),
                            math.radians(rng.uniform(-3, 3))) for _ in range(n)])


def test_the_arc_is_the_coordinated_turn():
    X = np.array([_state(100.0, -50.0, 3000.0, 150.0, 0.3, math.radians(30.0), math.radians(2.0))])
    t = np.linspace(0.0, 60.0, 6001)
    p = arc_positions(X, t)[0]
    w = G_MPS2 * math.tan(math.radians(30.0)) / 150.0
    assert turn_rates(X)[0] == pytest.approx(w, rel=1e-12)
    v = np.gradient(p, t, axis=0)
    a = np.gradient(v, t, axis=0)
    Vh = 150.0 * math.cos(math.radians(2.0))
    inner = slice(2, -2)
    np.testing.assert_allclose(np.hypot(v[inner, 0], v[inner, 1]), Vh, rtol=1e-6)
    np.testing.assert_allclose(v[inner, 2], 150.0 * math.sin(math.radians(2.0)), rtol=1e-6)
    # starboard turn, x north / y east: the velocity turns clockwise seen from above
    np.testing.assert_allclose(a[inner, 0], -w * v[inner, 1], atol=1e-3)
    np.testing.assert_allclose(a[inner, 1], w * v[inner, 0], atol=1e-3)
    centre = p[0, :2] + (Vh / w) * np.array([-math.sin(0.3), math.cos(0.3)])
    np.testing.assert_allclose(np.hypot(*(p[:, :2] - centre).T), Vh / w, rtol=1e-9)


def test_wings_level_the_arcs_are_the_straight_line_intervals():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        X = _random_fleet(rng, 6, bank_deg=0.0)
        arcs = arc_loss_intervals(X, perfect_beliefs(X), R, H, T, STEP)
        r, v = relative_motion(X, perfect_beliefs(X))
        line = loss_intervals(r, v, R, H)
        off = ~np.eye(6, dtype=bool)
        found = conflicts(line, T) & off
        assert (np.isfinite(arcs.t_in_s) == found).all()
        np.testing.assert_allclose(arcs.t_in_s[found], np.maximum(line.t_in_s[found], 0.0), atol=1e-6)
        ends_inside = found & (line.t_out_s < T - 1e-6)
        np.testing.assert_allclose(arcs.t_out_s[ends_inside], line.t_out_s[ends_inside], atol=1e-6)
        assert np.isinf(arcs.t_out_s[found & (line.t_out_s > T + 1e-6)]).all()
        checked += int(found.sum())
    assert checked > 10


def test_the_intervals_are_the_sampled_loss_of_separation_on_the_exact_arcs():
    rng = np.random.default_rng(11)
    dt = 0.005
    horizon = math.ceil(T / STEP) * STEP  # the horizon is a whole number of steps (rounded up)
    t = np.arange(0.0, horizon + dt / 2, dt)
    tol_m = 0.5  # well above the chord bound a step^2 / 8 <= 6.4 cm per aircraft (40 deg, 130 m/s)
    checked = 0
    for _ in range(60):
        X = _random_fleet(rng, 5, spread_m=1200.0)
        li = arc_loss_intervals(X, perfect_beliefs(X), R, H, T, STEP)
        p = arc_positions(X, t)  # (N, K, 3)
        for i in range(5):
            for j in range(5):
                if i == j:
                    continue
                d = p[j] - p[i]
                margin = np.maximum(np.hypot(d[:, 0], d[:, 1]) - R, np.abs(d[:, 2]) - H)
                if min(abs(margin.min()), abs(margin[0]), abs(margin[-1])) < tol_m:
                    continue  # a graze, or a start or end on the boundary, within the chord bound
                los = margin < 0.0
                if not los.any():
                    assert not np.isfinite(li.t_in_s[i, j]), (i, j)
                    continue
                k0 = int(np.argmax(los))
                k1 = k0 + int(np.argmin(los[k0:])) if not los[k0:].all() else None
                assert li.t_in_s[i, j] == pytest.approx(t[k0], abs=0.05), (i, j)
                if k1 is None:
                    assert li.t_out_s[i, j] == math.inf
                else:
                    assert li.t_out_s[i, j] == pytest.approx(t[k1], abs=0.05), (i, j)
                checked += 1
    assert checked > 30


def test_the_numba_twin_equals_the_numpy_reference():
    rng = np.random.default_rng(5)
    X = _random_fleet(rng, 7)
    Xh = perfect_beliefs(X) + rng.normal(0.0, 1.0, (7, 7, 12)) * np.r_[20, 20, 5, 0, 0, 0, 0.01, 0.005,
                                                                         0.01, 2, 0.005, 0.005]
    for H_m in (H, math.inf):
        a = arc_loss_intervals(X, Xh, R, H_m, T, STEP, method="numpy")
        b = arc_loss_intervals(X, Xh, R, H_m, T, STEP, method="numba")
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-9)


def test_bad_horizon_or_method_is_refused():
    X = _random_fleet(np.random.default_rng(0), 2)
    with pytest.raises(ValueError, match="expected both > 0"):
        arc_loss_intervals(X, perfect_beliefs(X), R, H, 0.0, STEP)
    with pytest.raises(ValueError, match="method"):
        arc_loss_intervals(X, perfect_beliefs(X), R, H, T, STEP, method="cuda")


def _turning_encounter():
    """U1 banked 30 deg to starboard from heading north; U2 wings level heading west, at U1's arc
    point 15 s ahead in 15 s (the same altitude). U1's tangent passes 522 m from U2's line."""
    V, phi = 150.0, math.radians(30.0)
    w = G_MPS2 * math.tan(phi) / V
    meet = np.array([V / w * math.sin(w * 15.0), V / w * (1.0 - math.cos(w * 15.0))])
    return np.array([_state(0.0, 0.0, 3000.0, V, 0.0, phi), _state(meet[0], meet[1] + 15.0 * V, 3000.0, V,
                                                                    -math.pi / 2)])


def test_a_turning_encounter_the_tangent_misses_is_caught_on_the_arcs():
    X = _turning_encounter()
    B = perfect_beliefs(X)
    r, v = relative_motion(X, B)
    assert not conflicts(loss_intervals(r, v, R, H), T)[0, 1]  # the tangent: clear
    arcs = arc_loss_intervals(X, B, R, H, T, STEP)
    assert 10.0 < arcs.t_in_s[0, 1] < 15.0 and arcs.t_in_s[1, 0] == arcs.t_in_s[0, 1]
    t = np.linspace(0.0, 20.0, 2001)
    p = arc_positions(X, t)
    assert np.hypot(*(p[1, :, :2] - p[0, :, :2]).T).min() < 1.0  # the truth: they meet at 15 s


@pytest.mark.parametrize("detector, resolves", [("intervals", False), ("arcs", True)])
def test_the_tactical_layer_resolves_the_turning_encounter_on_arcs_only(detector, resolves):
    p = AvoidanceParams(detector=detector).resolved(150.0, 1800.0, 130.0, 170.0)
    X = _turning_encounter()
    res = TacticalAvoidance(2, p).step(0.0, X, perfect_beliefs(X), np.ones((2, 2), dtype=bool))
    assert res.active.tolist() == [resolves, resolves]


@pytest.mark.parametrize("method", ["numba", "numpy"])
def test_the_arc_step_reaches_the_tactical_prediction(monkeypatch, method):
    """``[avoidance] arc_step_s`` is the step the tactical layer samples the arcs at, on the compiled
    detection (its sample times) and on the numpy reference (both of its arc predictions)."""
    import assembly.avoidance as av

    seen = []
    name = "arc_sample_times" if method == "numba" else "arc_loss_intervals"
    real = getattr(av, name)

    def spy(*args, **kwargs):
        seen.append(args[-1] if method == "numba" else args[5])
        return real(*args, **kwargs)

    monkeypatch.setattr(av, name, spy)
    p = AvoidanceParams(detector="arcs", arc_step_s=0.5).resolved(150.0, 1800.0, 130.0, 170.0)
    X = _turning_encounter()
    TacticalAvoidance(2, p, method=method).step(0.0, X, perfect_beliefs(X), np.ones((2, 2), dtype=bool))
    assert seen == ([0.5] if method == "numba" else [0.5, 0.5])
    sc = load_scenario("paper", {"avoidance.method": "layered", "avoidance.detector": "arcs",
                                 "avoidance.arc_step_s": 0.5})
    assert (sc.avoidance.detector, sc.avoidance.arc_step_s) == ("arcs", 0.5)
