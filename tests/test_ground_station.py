"""Ground-station protocol (Section 2.1): command, acknowledgement, loss, retransmission,
failure after the limit, identifiers only after every acknowledgement."""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from assembly.comms import CommsParams, StationLinks
from assembly.ground_station import EVENT_NAMES, Event, GroundStation
from assembly.scenario import GroundStationParams as GroundStationConfig

DT = 0.1  # guidance step (s)


def run(config, n=5, seed=0, steps=2000):
    """Drive the protocol until ready/failed; return (station, events)."""
    gs = GroundStation(config, n, np.random.default_rng(seed))
    events = []
    for k in range(steps):
        events += gs.update(round(k * DT, 10))
        if gs.ready or gs.failed:
            break
    return gs, events


def of(events, name, aircraft=None):
    return [e for e in events if e.event == name and (aircraft is None or e.aircraft == aircraft)]


@pytest.mark.parametrize("delay_steps", [1, 3])
def test_no_loss_every_aircraft_acknowledges_the_configured_steps_after_the_broadcast(delay_steps):
    cfg = GroundStationConfig(loss_probability=0.0, id_assignment_delay_s=0.5, ack_delay_steps=delay_steps)
    gs, ev = run(cfg)
    assert gs.ready and not gs.failed
    np.testing.assert_allclose(gs.ack_time_s, np.full(5, delay_steps * DT))
    assert [e.aircraft for e in of(ev, "command_sent")] == [1, 2, 3, 4, 5]
    assert all(e.t == 0.0 for e in of(ev, "command_sent"))
    assert not of(ev, "retransmit") and not of(ev, "command_lost") and not of(ev, "ack_lost")
    ids = of(ev, "ids_assigned")
    assert [e.aircraft for e in ids] == [1, 2, 3, 4, 5]
    assert [e.detail for e in ids] == [f"identifier {i}" for i in range(1, 6)]
    # identifiers exactly id_assignment_delay_s after the last acknowledgement
    assert ids[0].t == pytest.approx(delay_steps * DT + 0.5)
    assert {e.event for e in ev} <= set(EVENT_NAMES)


def test_seeded_loss_gives_the_same_event_list_and_another_seed_a_different_one():
    cfg = GroundStationConfig(loss_probability=0.4, max_retransmissions=30)
    _, a = run(cfg, seed=7)
    _, b = run(cfg, seed=7)
    _, c = run(cfg, seed=8)
    assert a == b
    assert a != c
    assert of(a, "command_lost") or of(a, "ack_lost")  # loss 0.4 on >= 10 messages: some lost


def test_losses_match_the_probability_over_many_messages():
    # Each message is lost independently with p: the observed fraction over many runs is
    # within 4 standard errors of p (binomial).
    p = 0.3
    cfg = GroundStationConfig(loss_probability=p, max_retransmissions=50)
    lost = sent = 0
    for seed in range(60):
        _, ev = run(cfg, seed=seed)
        sent += len(of(ev, "command_sent")) + len(of(ev, "ack_sent"))
        lost += len(of(ev, "command_lost")) + len(of(ev, "ack_lost"))
    se = np.sqrt(p * (1 - p) / sent)
    assert abs(lost / sent - p) < 4 * se


def test_high_loss_and_few_retransmissions_fail_naming_the_silent_aircraft():
    cfg = GroundStationConfig(loss_probability=0.99, max_retransmissions=2, retransmit_interval_s=1.0)
    gs, ev = run(cfg, n=3, seed=3)
    assert gs.failed and not gs.ready and gs.status == "failed"
    silent = [i + 1 for i in np.flatnonzero(np.isnan(gs.ack_time_s))]
    assert silent  # with p = 0.99 and 3 attempts, someone stays silent for this seed
    fail = of(ev, "assembly_failed")
    assert len(fail) == 1 and fail[0].aircraft == 0
    assert f"aircraft {', '.join(map(str, silent))}" in fail[0].detail
    assert gs.detail == fail[0].detail
    assert len(of(ev, "retransmit")) == 2
    # the failure is declared one interval after the last retransmission
    assert fail[0].t == pytest.approx(of(ev, "retransmit")[-1].t + 1.0)
    assert not of(ev, "ids_assigned")
    assert gs.update(1000.0) == []  # terminal


def test_zero_retransmissions_fail_after_one_interval_if_the_command_is_lost():
    cfg = GroundStationConfig(loss_probability=0.99, max_retransmissions=0, retransmit_interval_s=2.0)
    gs, ev = run(cfg, n=2, seed=0)
    assert gs.failed
    assert of(ev, "assembly_failed")[0].t == pytest.approx(2.0)


def test_every_aircraft_acknowledged_before_identifiers_are_assigned():
    cfg = GroundStationConfig(loss_probability=0.5, max_retransmissions=40, id_assignment_delay_s=0.3)
    for seed in range(20):
        gs, ev = run(cfg, seed=seed)
        assert gs.ready
        first_id = of(ev, "ids_assigned")[0].t
        for i in range(1, 6):
            acks = of(ev, "ack_received", i)
            assert acks and acks[0].t <= first_id - 0.3 + 1e-9
            assert gs.ack_time_s[i - 1] == acks[0].t
        # nothing is sent after the identifiers
        assert max(e.t for e in ev if e.event != "ids_assigned") <= first_id


def test_retransmissions_are_spaced_by_the_interval_and_go_only_to_silent_aircraft():
    cfg = GroundStationConfig(loss_probability=0.6, max_retransmissions=40, retransmit_interval_s=1.5)
    gs, ev = run(cfg, seed=11)
    assert gs.ready
    rt = of(ev, "retransmit")
    assert len(rt) >= 2
    times = np.array([0.0] + [e.t for e in rt])
    np.testing.assert_allclose(np.diff(times), 1.5, atol=1e-9)
    for e in rt:
        sent = {s.aircraft for s in of(ev, "command_sent") if s.t == e.t}
        acked_before = {a.aircraft for a in of(ev, "ack_received") if a.t <= e.t}
        assert sent and not (sent & acked_before)
        assert e.detail.endswith("aircraft " + ", ".join(map(str, sorted(sent))))


def test_an_aircraft_whose_ack_was_lost_receives_a_duplicate_and_re_acknowledges():
    cfg = GroundStationConfig(loss_probability=0.5, max_retransmissions=40)
    seen = False
    for seed in range(50):
        _, ev = run(cfg, seed=seed)
        for e in of(ev, "ack_lost"):
            later = [r for r in of(ev, "command_received", e.aircraft) if r.t > e.t]
            if later:
                assert later[0].detail == "duplicate"
                assert of(ev, "ack_sent", e.aircraft)[-1].detail == "duplicate"
                seen = True
    assert seen


def test_event_is_an_immutable_record():
    e = Event(1.0, 2, "ack_sent", "")
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.t = 2.0


@pytest.mark.parametrize("change, key", [
    (dict(loss_probability=1.0), "loss_probability"),
    (dict(loss_probability=float("nan")), "loss_probability"),
    (dict(retransmit_interval_s=0.0), "retransmit_interval_s"),
    (dict(max_retransmissions=-1), "max_retransmissions"),
    (dict(max_retransmissions=1.5), "max_retransmissions"),
    (dict(id_assignment_delay_s=-0.1), "id_assignment_delay_s"),
    (dict(ack_delay_steps=0), "ack_delay_steps"),
    (dict(max_retransmissions=True), "max_retransmissions"),
])
def test_bad_configuration_is_a_value_error_naming_the_key(change, key):
    with pytest.raises(ValueError, match=key):
        dataclasses.replace(GroundStationConfig(), **change)


def test_bad_fleet_size_or_rng_is_a_value_error():
    with pytest.raises(ValueError, match="n = 0"):
        GroundStation(GroundStationConfig(), 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        GroundStation(GroundStationConfig(), 3, 42)


# ---------------------------------------------------------------- link = "comms"
def run_comms(config, comms=None, n=5, seed=0, steps=2000):
    """The protocol over the message layer's station links (default CommsParams())."""
    comms = CommsParams() if comms is None else comms
    cfg = dataclasses.replace(config, link="comms")
    gs = GroundStation(cfg, n, np.random.default_rng(seed),
                       StationLinks(comms, n, seed, cfg.loss_probability))
    events = []
    for k in range(steps):
        events += gs.update(round(k * DT, 10))
        if gs.ready or gs.failed:
            break
    return gs, events


@pytest.mark.parametrize("latency_s, delay_steps", [(0.0, 1), (0.3, 1), (0.25, 2)])
def test_over_the_message_layer_acks_arrive_after_both_link_delays(latency_s, delay_steps):
    # command at 0, received at the first step >= latency, acknowledged delay_steps later,
    # which arrives latency later and is read at the first step at or after its arrival
    cfg = GroundStationConfig(loss_probability=0.0, ack_delay_steps=delay_steps)
    gs, ev = run_comms(cfg, CommsParams(latency_s=latency_s, timeout_s=10.0))
    received = np.ceil(latency_s / DT - 1e-9) * DT
    expected = np.ceil((received + delay_steps * DT + latency_s) / DT - 1e-9) * DT
    assert gs.ready
    np.testing.assert_allclose(gs.ack_time_s, np.full(5, expected), atol=1e-9)
    assert all(e.t == pytest.approx(received) for e in of(ev, "command_received"))


def test_over_the_message_layer_losses_combine_the_layer_and_the_station():
    # independent losses: 1 - (1 - p_comms)(1 - p_station), within 4 standard errors
    p_c, p_s = 0.2, 0.25
    p = 1 - (1 - p_c) * (1 - p_s)
    lost = sent = 0
    for seed in range(60):
        _, ev = run_comms(GroundStationConfig(loss_probability=p_s, max_retransmissions=60),
                          CommsParams(loss_probability=p_c), seed=seed)
        sent += len(of(ev, "command_sent")) + len(of(ev, "ack_sent"))
        lost += len(of(ev, "command_lost")) + len(of(ev, "ack_lost"))
    assert abs(lost / sent - p) < 4 * np.sqrt(p * (1 - p) / sent)


def test_a_silent_aircraft_never_acknowledges_and_the_protocol_fails_naming_it():
    comms = CommsParams(silent_intervals=((3, 0.0, 1000.0),))
    gs, ev = run_comms(GroundStationConfig(loss_probability=0.0, max_retransmissions=3), comms)
    assert gs.failed and "aircraft 3" in gs.detail
    assert np.isnan(gs.ack_time_s[2]) and np.all(np.isfinite(np.delete(gs.ack_time_s, 2)))


def test_station_links_are_seeded_per_link_and_independent_of_the_fleet_size():
    a = StationLinks(CommsParams(loss_probability=0.5, jitter_s=0.2), 5, 11)
    b = StationLinks(CommsParams(loss_probability=0.5, jitter_s=0.2), 9, 11)
    c = StationLinks(CommsParams(loss_probability=0.5, jitter_s=0.2), 5, 12)
    ra = [a.send(d, i, 0.0) for _ in range(20) for d in ("down", "up") for i in range(5)]
    rb = [b.send(d, i, 0.0) for _ in range(20) for d in ("down", "up") for i in range(5)]
    rc = [c.send(d, i, 0.0) for _ in range(20) for d in ("down", "up") for i in range(5)]
    assert ra == rb and ra != rc
    assert all(r is None or 0.0 <= r < 0.2 for r in ra)


def test_retransmissions_and_failures_name_the_fleets_aircraft_numbers():
    """The loss notice runs the protocol over the survivors: its details name their fleet numbers
    (U2, U3, U5 after U4's loss), not the protocol's own 1..M."""
    from assembly.scenario import load_scenario

    cfg = load_scenario("paper", {"ground_station.loss_probability": 0.9,
                                  "ground_station.max_retransmissions": 2}).ground_station
    gs = GroundStation(cfg, 4, np.random.default_rng(3), labels=[1, 2, 3, 5])
    details = []
    for k in range(60):
        details += [e.detail for e in gs.update(0.1 * k) if e.event in ("retransmit", "assembly_failed")]
        if gs.failed:
            break
    assert gs.failed and details
    named = {int(x) for d in details for m in re.findall(r"aircraft ([\d, ]+)", d) for x in m.split(",")}
    assert 5 in named and named <= {1, 2, 3, 5}  # aircraft 4 is not among the survivors
