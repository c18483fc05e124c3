"""Heartbeat detection (assembly.heartbeat): a silent aircraft is declared lost within the stated
latency bound, timeout - period < latency <= timeout + dt, for every fault time on the guidance
grid and off it, with and without link delay; an engine failure is declared within
period + largest delay + 2 dt; a live aircraft is never declared on a lossless link however long
it flies; heartbeat losses follow the loss probability (binomial bound); the station's belief is
the last heartbeat dead-reckoned along a straight line (closed form); the same seed gives the
same declarations."""
import math

import numpy as np
import pytest
from scipy.stats import binom

from aircraft import N_STATE, S
from assembly.heartbeat import HeartbeatMonitor, detection_latency_bound

DT = 0.1


def _fleet(n: int, t: float) -> np.ndarray:
    """n aircraft flying north at 150 m/s, level, 1 km apart (a closed-form trajectory)."""
    X = np.zeros((n, N_STATE))
    X[:, S.V] = 150.0
    X[:, S.x] = 150.0 * t
    X[:, S.y] = 1000.0 * np.arange(n)
    X[:, S.h] = 3000.0
    return X


def _run(monitor: HeartbeatMonitor, t_fault: float, kind: str, aircraft: int = 1, t_end: float = 30.0):
    """Step the monitor on the guidance grid; the fault takes effect at the first step >= t_fault.
    Returns {aircraft index: declaration time}."""
    declared = {}
    done = False
    for k in range(int(round(t_end / DT)) + 1):
        t = k * DT
        if not done and t >= t_fault - 1e-9:
            done = True
            if kind == "engine":
                monitor.engine_out[aircraft] = True
            else:
                monitor.sending[aircraft] = False
        for i, _ in monitor.update(t, _fleet(monitor.n, t)):
            declared[i] = t
    return declared


@pytest.mark.parametrize("latency_s, jitter_s", [(0.0, 0.0), (0.3, 0.0), (0.2, 0.25)])
@pytest.mark.parametrize("kind", ["lost", "engine"])
def test_detection_within_the_stated_latency_bound(kind, latency_s, jitter_s):
    period, timeout = 0.5, 2.0
    rng = np.random.default_rng(3)
    for t_fault in np.concatenate([np.arange(5.0, 6.01, DT), rng.uniform(5.0, 15.0, 12)]):
        mon = HeartbeatMonitor(4, period, timeout, 0.0, latency_s, jitter_s, DT, seed=7)
        declared = _run(mon, float(t_fault), kind)
        assert set(declared) == {1}, (t_fault, declared)  # only the faulty aircraft, once
        latency = declared[1] - t_fault
        bound = detection_latency_bound(kind, period, timeout, DT, latency_s + jitter_s)
        assert latency <= bound + 1e-9, (t_fault, latency, bound)
        if kind == "lost":
            assert latency > timeout - period - 1e-9, (t_fault, latency)  # not before its time-out
        else:
            assert latency >= -1e-9


def test_a_live_aircraft_is_never_declared_on_a_lossless_link():
    mon = HeartbeatMonitor(5, 0.5, 0.5 + 0.45 + DT + 0.01, 0.0, 0.2, 0.25, DT, seed=1)  # just above the bound
    for k in range(20000):  # 2000 s
        assert mon.update(k * DT, _fleet(5, k * DT)) == []
    # the bound is the one that matters: with a time-out below period + largest delay, a live
    # aircraft whose heartbeat is delayed most is declared lost
    mon = HeartbeatMonitor(5, 0.5, 0.5 + 0.25, 0.0, 0.2, 0.25, DT, seed=1)
    assert any(mon.update(k * DT, _fleet(5, k * DT)) for k in range(20000))


def test_heartbeat_losses_follow_the_loss_probability():
    p, n, steps = 0.2, 5, 4000
    mon = HeartbeatMonitor(n, 0.5, 600.0, p, 0.0, 0.0, DT, seed=5)
    for k in range(steps):
        mon.update(k * DT, _fleet(n, k * DT))
    sent, lost = int(mon.sent.sum()), int(mon.lost.sum())
    assert sent == n * steps // 5
    lo, hi = binom.ppf(0.0005, sent, p), binom.ppf(0.9995, sent, p)
    assert lo <= lost <= hi, (lost, sent)


def test_the_belief_is_the_last_heartbeat_dead_reckoned():
    mon = HeartbeatMonitor(3, 0.5, 2.0, 0.0, 0.0, 0.0, DT, seed=2)
    _run(mon, 10.0, "lost", aircraft=2, t_end=11.0)
    b = mon.belief(11.0, 2)
    t_last = 9.5  # the last heartbeat before the fault at 10.0 s
    assert mon.last_send_t_s[2] == pytest.approx(t_last)
    truth = _fleet(3, 11.0)[2]  # the straight, level flight continued: exact for dead reckoning
    np.testing.assert_allclose(b[[S.x, S.y, S.h]], truth[[S.x, S.y, S.h]], atol=1e-6)


def test_the_same_seed_gives_the_same_declarations():
    def declarations(seed):
        mon = HeartbeatMonitor(6, 0.5, 1.2, 0.35, 0.0, 0.2, DT, seed=seed)  # lossy: false declarations occur
        out = []
        for k in range(3000):
            out += [(k, i) for i, _ in mon.update(k * DT, _fleet(6, k * DT))]
        return out

    a = declarations(9)
    assert a == declarations(9) and a  # identical, and the lossy link did declare live aircraft
    assert a != declarations(10)


def test_a_period_that_is_not_a_whole_number_of_steps_is_refused():
    with pytest.raises(ValueError, match="whole number"):
        HeartbeatMonitor(3, 0.25, 2.0, 0.0, 0.0, 0.0, DT, seed=0)
    assert math.isclose(detection_latency_bound("radio", 0.5, 2.0, DT, 0.0), 2.1)
