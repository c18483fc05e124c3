"""The per-aircraft phase machine (assembly.phases): order, single events, arrivals, timers."""
import numpy as np
import pytest

from aircraft.state import S
from assembly import consensus as cs
from assembly import kinematic_fleet as kf
from assembly.phases import Phase, PhaseMachine
from assembly.scenario import load_scenario


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


def _fleet(sc, V=150.0):
    return kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, np.full(sc.n, V))


def _at_tight_slots(sc, offsets, V=150.0):
    f = sc.formation
    fr = cs.track_frame(f.track_point_a_m, f.track_point_b_m)
    P = cs.from_track(offsets - offsets.mean(axis=0) + np.array([5000.0, 0.0, 0.0]), fr)
    return kf.initial_state(P, np.full(sc.n, fr.psi_l_rad), np.full(sc.n, V))


def test_phase_sequence_events_once_and_arrivals(sc):
    n = sc.n
    m = PhaseMachine(n, sc)
    assignment = np.array([0, 1, 2, 4, 3])
    far, L = np.full(n, 5000.0), np.full(n, 5000.0)
    X = _fleet(sc)
    assert m.update(0.5, X, L, far) == []  # STANDBY: nothing happens before the command
    ev = m.start_assembly(1.0, assignment)
    assert [e[2] for e in ev] == ["phase"] * n + ["fleet_phase"] and ev[-1][3] == "POINT_ASSEMBLY"
    assert m.start_assembly(1.5) == []  # already started: no repeat

    d = far.copy()
    d[1] = sc.phases.arrival_radius_m - 1.0  # aircraft 2 within the radius
    ev = m.update(10.0, X, L, d)
    assert [(e[1], e[2]) for e in ev] == [(2, "arrived"), (2, "phase")]
    assert ev[1][3] == "POINT_ASSEMBLY -> HOLDING"
    assert m.update(10.1, X, L, d) == []  # once only
    assert m.arrival_time_s[1] == 10.0 and np.isnan(m.arrival_time_s[[0, 2, 3, 4]]).all()
    assert m.fleet_phase == Phase.POINT_ASSEMBLY

    L2 = L.copy()
    L2[[0, 2, 3, 4]] = 0.5  # the others reach their paths' ends (far from the point)
    ev = m.update(20.0, X, L2, far)
    assert [e[1] for e in ev if e[2] == "arrived"] == [1, 3, 4, 5]
    assert all(m.phase == Phase.ACCOMPANYING) and m.fleet_phase_start_s[Phase.ACCOMPANYING] == 20.0
    assert ev[-1] == (20.0, 0, "fleet_phase", "ACCOMPANYING")
    assert Phase.HOLDING not in m.fleet_phase_start_s  # the fleet itself never held
    assert np.allclose(m.arrival_time_s, [20.0, 10.0, 20.0, 20.0, 20.0])

    # settle: speed spread below the threshold for accompany_settle_time_s, reset by a spread
    Xs = X.copy()
    Xs[:, S.V] = 150.0
    Xs[0, S.V] = 150.0 + 2 * sc.phases.accompany_settle_speed_mps
    t = 21.0
    assert m.update(t, Xs, L2, far) == []
    Xs[0, S.V] = 150.0
    t_settle = 22.0
    for t in np.arange(t_settle, t_settle + sc.phases.accompany_settle_time_s - 0.05, 0.1):
        assert m.update(t, Xs, L2, far) == []
    ev = m.update(t_settle + sc.phases.accompany_settle_time_s, Xs, L2, far)
    assert sum(e[2] == "phase" for e in ev) == n and ev[-1][3] == "TIGHT"
    t0 = m.tight_start_s
    assert t0 == pytest.approx(t_settle + sc.phases.accompany_settle_time_s)

    # complete: tight offsets of the ASSIGNED points, after compression, held complete_hold_s
    Xt = _at_tight_slots(sc, np.asarray(sc.formation.tight_offsets_m)[assignment])
    Xwrong = _at_tight_slots(sc, np.asarray(sc.formation.tight_offsets_m))
    tc = t0 + sc.formation.compression_time_s
    assert m.update(tc + 1.0, Xwrong, L2, far) == []  # not the allocated slots: error ~ 1300 m
    assert m.update(tc + 2.0, Xt, L2, far) == []
    ev = m.update(tc + 2.0 + sc.phases.complete_hold_s, Xt, L2, far)
    assert ev[-1] == (tc + 2.0 + sc.phases.complete_hold_s, 0, "fleet_phase", "COMPLETE")
    assert all(m.phase == Phase.COMPLETE)
    assert m.update(tc + 100.0, Xt, L2, far) == []
    starts = [m.fleet_phase_start_s[p]
              for p in (Phase.POINT_ASSEMBLY, Phase.ACCOMPANYING, Phase.TIGHT, Phase.COMPLETE)]
    assert starts == sorted(starts)
    assert np.all(np.diff(m.phase_start_s[:, [1, 3, 4, 5]], axis=1) >= 0)


def test_complete_needs_compression_done(sc):
    m = PhaseMachine(sc.n, sc)
    X = _at_tight_slots(sc, np.asarray(sc.formation.tight_offsets_m))
    m.start_assembly(0.0)
    m.update(1.0, X, np.zeros(sc.n), np.zeros(sc.n))
    for t in np.arange(1.0, 1.0 + sc.phases.accompany_settle_time_s + 0.2, 0.1):
        m.update(t, X, np.zeros(sc.n), np.zeros(sc.n))
    assert m.fleet_phase == Phase.TIGHT
    t0 = m.tight_start_s
    for t in np.arange(t0, t0 + sc.formation.compression_time_s - 1.0, 1.0):
        m.update(t, X, np.zeros(sc.n), np.zeros(sc.n))  # at the tight slots, but still compressing
    assert m.fleet_phase == Phase.TIGHT


def test_bad_input(sc):
    with pytest.raises(ValueError):
        PhaseMachine(sc.n + 1, sc)
    with pytest.raises(ValueError):
        PhaseMachine(sc.n, sc).start_assembly(0.0, [0, 0, 1, 2, 3])
