"""Consensus laws of Sections 3.4 and 3.5 (assembly.consensus) on closed forms and a kinematic fleet."""
import dataclasses
import math

import numpy as np
import pytest

from aircraft.state import S
from assembly import consensus as cs
from assembly import kinematic_fleet as kf
from assembly import topology
from assembly.graphs import adjacency_from_edges
from assembly.scenario import Gains, GuidanceParams

V_MIN, V_MAX = 130.0, 170.0
# Track A -> B: heading 30 deg, climbing, so the frame is not the identity.
A_PT = np.array([1000.0, -2000.0, 3000.0])
B_PT = A_PT + np.array([50000.0 * math.cos(math.radians(30)), 50000.0 * math.sin(math.radians(30)), 500.0])
TIGHT = np.array([[0.0, 0.0, 0.0], [-650.0, -650.0, 100.0], [-650.0, 650.0, 100.0],
                  [-1300.0, -1300.0, 100.0], [-1300.0, 1300.0, 100.0]])
LOOSE = np.array([[0.0, 0.0, 0.0], [-1500.0, -1500.0, 0.0], [-1500.0, 1500.0, 0.0],
                  [-3000.0, -3000.0, 0.0], [-3000.0, 3000.0, 0.0]])
RING = adjacency_from_edges([(1, 2), (2, 4), (4, 5), (5, 3), (3, 1)], 5)
STABLE = Gains()  # the documented defaults: K_psi = 1 (the K_psi study), K_x = 0.05
LIMITS = GuidanceParams()


def test_reference_speed_schedule_section_3_4():
    assert cs.reference_speed(2, 5, V_MIN, V_MAX) == pytest.approx(V_MAX / 6 + 5 * V_MIN / 6)
    assert cs.reference_speed(3, 5, V_MIN, V_MAX) == pytest.approx(V_MAX / 4 + 3 * V_MIN / 4)
    assert cs.reference_speed(4, 5, V_MIN, V_MAX) == pytest.approx(V_MAX / 3 + 2 * V_MIN / 3)
    assert cs.reference_speed(5, 5, V_MIN, V_MAX) == pytest.approx(150.0)
    assert cs.reference_speed(1, 5, V_MIN, V_MAX) == V_MIN
    assert cs.reference_speed(0, 5, V_MIN, V_MAX) == V_MIN
    big = [cs.reference_speed(k, 12, V_MIN, V_MAX) for k in range(13)]
    assert np.all(np.diff(big) >= 0) and big[-1] == pytest.approx(150.0)  # monotone for larger fleets
    with pytest.raises(ValueError):
        cs.reference_speed(6, 5, V_MIN, V_MAX)


def test_accompany_speed_consensus_converges_to_V_h():
    """First-order speed response on the directed G1 ring: V -> V_h (L 1 = 0 fixed point)."""
    rng = np.random.default_rng(3)
    V = rng.uniform(V_MIN, V_MAX, 5)
    V_h = cs.reference_speed(5, 5, V_MIN, V_MAX)
    for _ in range(3000):  # 300 s, tau = 3 s, dt = 0.1 s
        V = V + 0.1 * (cs.accompany_speed(V, np.ones(5, bool), RING, V_h, 0.2) - V) / 3.0
    assert np.max(np.abs(V - V_h)) < 1e-6


def test_accompany_speed_ignores_aircraft_not_arrived():
    V = np.array([140.0, 150.0, 160.0, 135.0, 165.0])
    arrived = np.array([True, True, False, True, False])
    a = cs.accompany_speed(V, arrived, np.ones((5, 5)) - np.eye(5), 140.0, 0.2)
    V2 = V.copy()
    V2[~arrived] = 100.0
    b = cs.accompany_speed(V2, arrived, np.ones((5, 5)) - np.eye(5), 140.0, 0.2)
    assert np.allclose(a[arrived], b[arrived])
    # aircraft 1: neighbours 2 and 4 arrived -> 140 - 0.2 ((140-150) + (140-135))
    assert a[0] == pytest.approx(140.0 - 0.2 * (-10.0 + 5.0))


def test_coordinated_arrival_equal_times_when_feasible():
    L = np.array([15000.0, 16000.0, 17000.0])
    V, T = cs.coordinated_arrival_speed(L, np.ones(3, bool), V_MIN, V_MAX)
    assert T == pytest.approx(17000.0 / 150.0)
    assert np.allclose(L / V, T)  # everyone arrives together
    # window empty: the latest flies V_max, the nearest V_min (least early arrival)
    L = np.array([10000.0, 16000.0])
    V, T = cs.coordinated_arrival_speed(L, np.ones(2, bool), V_MIN, V_MAX)
    assert T == pytest.approx(16000.0 / V_MAX) and V[0] == V_MIN and V[1] == pytest.approx(V_MAX)


def _fleet_at_slots(offsets, V=150.0, trim=0.02):
    fr = cs.track_frame(A_PT, B_PT)
    P = cs.from_track(offsets - offsets.mean(axis=0), fr)
    X = kf.initial_state(P, np.full(len(P), fr.psi_l_rad), np.full(len(P), V), trim)
    X[:, S.theta] = trim + fr.theta_l_rad
    return X, fr


def test_tight_commands_equilibrium_at_the_slots():
    X, fr = _fleet_at_slots(TIGHT)
    cmd = cs.tight_commands(X, np.ones((5, 5)) - np.eye(5), TIGHT, cs.track_frame(A_PT, B_PT),
                            np.full(5, 0.02), 150.0, Gains(), LIMITS)
    assert np.allclose(cmd[:, 0], 150.0, atol=1e-9)
    assert np.allclose(cmd[:, 1], 0.0, atol=1e-12)
    assert np.allclose(cmd[:, 2], 0.02 + fr.theta_l_rad, atol=1e-9)
    assert np.allclose(cs.wrap_pi(cmd[:, 3] - fr.psi_l_rad), 0.0, atol=1e-9)


@pytest.mark.parametrize("axis,col,sign", [(0, 0, -1), (1, 3, -1), (2, 2, -1)])
def test_tight_command_signs(axis, col, sign):
    """Ahead of the slot -> slower; right of it -> heading to the left; above -> pitch down."""
    X0, fr = _fleet_at_slots(TIGHT)
    A = np.ones((5, 5)) - np.eye(5)
    base = cs.tight_commands(X0, A, TIGHT, cs.track_frame(A_PT, B_PT), np.full(5, 0.02), 150.0, Gains(),
                             LIMITS)
    dq = np.zeros((1, 3))
    dq[0, axis] = 40.0  # +40 m along / right / up of the slot, in the track frame
    X = X0.copy()
    X[2, S.x:S.h + 1] = cs.from_track(cs.to_track(X0[2:3, S.x:S.h + 1], fr) + dq, fr)
    cmd = cs.tight_commands(X, A, TIGHT, cs.track_frame(A_PT, B_PT), np.full(5, 0.02), 150.0, Gains(), LIMITS)
    delta = cs.wrap_pi(cmd[2, col] - base[2, col]) if col == 3 else cmd[2, col] - base[2, col]
    assert sign * delta > 1e-4
    # and the others react the other way (consensus: they move towards the displaced one)
    others = np.array([0, 1, 3, 4])
    d_o = cmd[others, col] - base[others, col]
    if col == 3:
        d_o = cs.wrap_pi(d_o)
    assert np.all(-sign * d_o >= -1e-12) and np.any(-sign * d_o > 1e-5)


def test_heading_consensus_wraps_across_pi():
    A = np.array([[0.0, 1.0], [1.0, 0.0]])
    d = cs.angle_laplacian_apply(A, np.array([math.pi - 0.01, -math.pi + 0.01]))
    assert d == pytest.approx([-0.02, 0.02])


def test_compression_monotone_and_exact():
    ts = np.linspace(-5.0, 130.0, 271)
    traj = np.array([cs.compressed_offsets(LOOSE, TIGHT, t, 120.0) for t in ts])
    steps = np.diff(traj, axis=0) * np.sign(TIGHT - LOOSE)[None]
    assert np.all(steps >= -1e-12)  # every coordinate moves monotonically towards tight
    assert np.array_equal(cs.compressed_offsets(LOOSE, TIGHT, 120.0, 120.0), TIGHT)
    assert np.array_equal(cs.compressed_offsets(LOOSE, TIGHT, 500.0, 120.0), TIGHT)
    assert np.array_equal(cs.compressed_offsets(LOOSE, TIGHT, 0.0, 120.0), LOOSE)
    mid = cs.compressed_offsets(LOOSE, TIGHT, 60.0, 120.0)
    assert np.allclose(mid, 0.5 * (LOOSE + TIGHT))  # smoothstep(1/2) = 1/2


def test_formation_error_closed_form():
    X, fr = _fleet_at_slots(TIGHT)
    X[:, S.x:S.h + 1] += np.array([300.0, -200.0, 50.0])  # common translation: no error
    assert cs.formation_error(X, TIGHT, A_PT, B_PT)[0] == pytest.approx(0.0, abs=1e-9)
    d = 30.0
    X[4, S.h] += d  # one aircraft off by d: rms = d sqrt(N - 1) / N
    rms, e = cs.formation_error(X, TIGHT, A_PT, B_PT)
    assert rms == pytest.approx(d * math.sqrt(4) / 5)
    assert e[4, 2] == pytest.approx(d * 4 / 5)


def _fly_tight(gains, T=200.0, seed=1):
    rng = np.random.default_rng(seed)
    fr = cs.track_frame(A_PT, B_PT)
    Q = TIGHT - TIGHT.mean(axis=0) + rng.normal(0.0, 50.0, TIGHT.shape)
    X = kf.initial_state(cs.from_track(Q, fr), fr.psi_l_rad + rng.normal(0, 0.05, 5),
                         150.0 + rng.normal(0, 3.0, 5))
    tp = topology.TopologyParams()
    hist = []
    for _ in range(int(T / 0.1)):
        A = topology.adjacency(X, RING, tp).A
        cmd = cs.tight_commands(X, A, TIGHT, cs.track_frame(A_PT, B_PT), np.zeros(5), 150.0, gains, LIMITS)
        X = kf.step(X, cmd, 0.1)
        hist.append((cs.formation_error(X, TIGHT, A_PT, B_PT)[0], np.ptp(X[:, S.V]),
                     np.max(np.abs(X[:, S.phi]))))
    return X, np.array(hist)


def test_tight_laws_converge_on_kinematic_fleet():
    """Relative positions -> desired offsets and speeds -> consensus (measured bounds)."""
    X, h = _fly_tight(STABLE)
    assert h[0, 0] > 30.0
    assert h[-1, 0] < 1.0  # m (measured ~0.1 m)
    assert h[-1, 1] < 0.05  # m/s
    fr = cs.track_frame(A_PT, B_PT)
    xi = cs.slot_errors(X, TIGHT, fr)
    assert np.max(np.abs(cs.track_errors(xi, fr))) < 5.0  # the centre is on the track A -> B


def test_paper_K_psi_150_does_not_settle():
    """Table 2's K_psi = 150 drives a bank limit cycle; K_psi = 1 settles (the report's finding)."""
    _, h150 = _fly_tight(dataclasses.replace(STABLE, K_psi=150.0))
    _, h1 = _fly_tight(STABLE)
    last = slice(-500, None)  # last 50 s
    assert np.max(h150[last, 2]) > math.radians(10.0)
    assert np.max(h1[last, 2]) < math.radians(0.5)
