"""The pieces of the loss handling outside the mission loop: the phase machine restricted to the
survivors (completion judged on them alone, COMPLETE -> TIGHT to re-form and the re-forming
wait), the ground station's withdrawal of a declared aircraft (Section 2.1 completes without
it), the ACMI removal of a destroyed aircraft (Tacview's Event=Destroyed and the removal line,
no position afterwards), the [[faults]] dotted keys, and a campaign spec drawing faults."""
from __future__ import annotations

import numpy as np
import pytest

from aircraft import S
from assembly import consensus as cs
from assembly import kinematic_fleet as kf
from assembly.acmi import acmi_text
from assembly.campaign.spec import CampaignError, load_campaign
from assembly.ground_station import GroundStation
from assembly.phases import Phase, PhaseMachine
from assembly.scenario import ScenarioError, load_scenario, scenario_from_document


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


def _at_slots(sc, offsets, error_m=None, V=150.0):
    """Aircraft exactly on the given (centred) tight offsets about a point of the track, plus errors."""
    f = sc.formation
    fr = cs.track_frame(f.track_point_a_m, f.track_point_b_m)
    q = offsets - offsets.mean(axis=0) + np.array([5000.0, 0.0, 0.0])
    if error_m is not None:
        q = q + error_m
    return kf.initial_state(cs.from_track(q, fr), np.full(len(q), fr.psi_l_rad), np.full(len(q), V))


DT = 0.1


def _tight_machine(sc):
    """A machine driven to TIGHT with the aircraft on their tight slots; returns (machine, step k)."""
    m = PhaseMachine(sc.n, sc)
    far = np.full(sc.n, 5000.0)
    X = _at_slots(sc, sc.formation.tight_offsets_m)
    m.start_assembly(0.0)
    k = 10
    m.update(k * DT, X, np.zeros(sc.n), far)  # all at their paths' ends: ACCOMPANYING
    while m.fleet_phase < Phase.TIGHT:
        k += 1
        m.update(k * DT, X, np.zeros(sc.n), far)
    return m, k


def _until(m, sc, X, k, k_end, event="complete"):
    """Step to k_end; the step of the first ``event`` (None if none)."""
    far = np.full(sc.n, 5000.0)
    while k < k_end:
        k += 1
        if any(e[2] == event for e in m.update(k * DT, X, np.zeros(sc.n), far)):
            return k
    return None


def test_completion_is_judged_on_the_survivors_alone(sc):
    m, k = _tight_machine(sc)
    off = sc.formation.tight_offsets_m
    err = np.zeros((sc.n, 3))
    err[3] = (400.0, -300.0, 50.0)  # aircraft 4 far off its slot: the full formation is not complete
    X = _at_slots(sc, off, err)
    k_switch = k + int(round((sc.formation.compression_time_s + 3 * sc.phases.complete_hold_s) / DT))
    assert _until(m, sc, X, k, k_switch) is None and m.fleet_phase == Phase.TIGHT
    members = np.ones(sc.n, bool)
    members[3] = False  # aircraft 4 is lost: the survivors are on their slots (re-centred on them)
    Xs = X.copy()
    Xs[members] = _at_slots(sc, off[members])
    m.set_members(k_switch * DT, members)
    assert m.n_members == 4 and m.fleet_phase == Phase.TIGHT
    done = _until(m, sc, Xs, k_switch, k_switch + 400)
    hold = int(round(sc.phases.complete_hold_s / DT))
    assert done is not None and hold <= done - k_switch <= hold + 2
    # the lost one is left as it was
    assert m.phase[3] == Phase.TIGHT and all(m.phase[members] == Phase.COMPLETE)
    assert m.fleet_phase == Phase.COMPLETE


def test_complete_survivors_re_form_and_wait_for_the_blend(sc):
    m, k = _tight_machine(sc)
    X = _at_slots(sc, sc.formation.tight_offsets_m)
    first = _until(m, sc, X, k, k + 3000)
    assert first is not None
    members = np.array([True, True, True, True, False])
    ev = m.set_members(first * DT, members, reform_until_s=first * DT + 30.0)
    assert [e[1] for e in ev if e[2] == "phase"] == [1, 2, 3, 4]  # COMPLETE -> TIGHT, the survivors
    assert ev[-1][2] == "fleet_phase" and m.fleet_phase == Phase.TIGHT
    assert Phase.COMPLETE not in m.fleet_phase_start_s
    Xs = X.copy()
    Xs[members] = _at_slots(sc, sc.formation.tight_offsets_m[members])
    again = _until(m, sc, Xs, first, first + 1000)
    # on the slots at once, but complete only once the re-forming blend has ended, then held
    wait = int(round((30.0 + sc.phases.complete_hold_s) / DT))
    assert again is not None and wait <= again - first <= wait + 2
    assert m.completions_s == [first * DT, again * DT] and m.fleet_phase_start_s[Phase.COMPLETE] == again * DT


def test_the_ground_station_completes_without_a_withdrawn_aircraft():
    cfg = load_scenario("paper").ground_station.replace(loss_probability=0.0)
    gs = GroundStation(cfg, 4, np.random.default_rng(0))
    gs.update(0.0)
    gs.withdraw(2)  # declared lost before its acknowledgement arrived
    t = 0.0
    events = []
    while not gs.ready and t < 5.0:
        t += 0.1
        events += gs.update(t)
    assert gs.ready
    assert sorted(e.aircraft for e in events if e.event == "ids_assigned") == [1, 2, 4]
    # without the withdrawal, a station whose command never reaches aircraft 3 gives up (Section 2.1)
    deaf = cfg.replace(loss_probability=0.99, max_retransmissions=2)
    for withdraw in (False, True):
        gs = GroundStation(deaf, 1, np.random.default_rng(1))
        gs.update(0.0)
        if withdraw:
            gs.withdraw(0)
        for k in range(1, 60):
            gs.update(0.1 * k)
        assert (gs.ready, gs.failed) == ((True, False) if withdraw else (False, True))


def test_acmi_marks_the_destroyed_aircraft_and_removes_it():
    T, n = 50, 3
    t = np.arange(T) * 0.1
    X = np.zeros((T, n, 12))
    X[:, :, S.h] = 3000.0
    X[:, :, S.V] = 150.0
    X[:, :, S.x] = 150.0 * t[:, None]
    X[:, :, S.y] = 1000.0 * np.arange(n)[None, :]
    X[20:, 1] = np.nan  # aircraft 2 removed at t = 2.0 s
    with pytest.raises(ValueError, match="aircraft 2"):
        acmi_text(t, X, 40.0, 0.0)  # NaN without a removal is refused
    text = acmi_text(t, X, 40.0, 0.0, removals={1: (2.0, "Destroyed")})
    lines = text.splitlines()
    k = lines.index("#2.000")
    assert lines[k + 1].startswith("101,T=") and lines[k + 2] == "0,Event=Destroyed|102|U2 destroyed"
    assert lines[k + 3] == "-102" and lines[k + 4].startswith("103,T=")
    after = lines[k + 3:]
    assert not any(ln.startswith("102,") for ln in after) and text.count("-102") == 1
    assert sum(ln.startswith("102,T=") for ln in lines) == 20  # its 20 frames before the removal
    left = acmi_text(t, X, 40.0, 0.0, removals={1: (2.0, "LeftArea")})
    assert "0,Event=LeftArea|102|U2 left the area" in left


def test_fault_dotted_keys(tmp_path):
    sc = load_scenario("paper", {"faults[0].aircraft": 3, "faults[0].t_s": 120.0, "faults[0].kind": "radio",
                                 "faults[1].aircraft": 5, "faults[1].t_s": 60.0})
    assert [(f.aircraft, f.t_s, f.kind) for f in sc.faults] == [(3, 120.0, "radio"), (5, 60.0, "lost")]
    with pytest.raises(ScenarioError, match=r"index 2 is outside \[\[faults\]\]"):
        load_scenario("paper", {"faults[2].aircraft": 3})
    doc = dict(sc.document)
    again = scenario_from_document(doc, sc.path)
    assert again.faults == sc.faults


def test_a_campaign_draws_the_aircraft_and_the_time_of_a_loss(tmp_path):
    spec = load_campaign("loss")
    keys = {t.key for t in spec.targets}
    assert keys == {"faults[0].aircraft", "faults[0].t_s", "faults[0].kind"}
    bad = tmp_path / "bad.toml"
    bad.write_text('[campaign]\nscenario = "paper"\nruns = 2\n[dispersion."faults[0].aircraft"]\n'
                   'dist = "choice"\nvalues = [1, 2]\n')
    with pytest.raises(CampaignError, match=r"faults\[0\]\.aircraft.*t_s: missing"):
        load_campaign(bad)  # a new fault needs its time drawn too
    late = tmp_path / "late.toml"
    late.write_text('[campaign]\nscenario = "paper"\nruns = 2\n[dispersion."faults[0].aircraft"]\n'
                    'dist = "choice"\nvalues = [1, 9]\n[dispersion."faults[0].t_s"]\ndist = "uniform"\n'
                    'lo = 10.0\nhi = 20.0\n')
    with pytest.raises(CampaignError, match=r"faults\[0\]\.aircraft = 9"):
        load_campaign(late)  # every choice is checked
