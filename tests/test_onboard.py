"""The onboard boundary: every aircraft decides from its own state and the messages it received.

* Architecture: the onboard modules (``assembly/onboard``, the phase machine, the guidance laws)
  import nothing of the world, directly or through another module: not the FDMs, the air, the
  network, the relay, the mission, the ground station or the loss handling.
* The coordination table: the numba merge against its numpy reference; a newer report is never
  overwritten by an older one, whatever the order of delivery.
* Latency, closed form: with latency L (no jitter) at the guidance step dt, an aircraft learns of
  another's arrival ceil(L / dt) steps after it, and of an aircraft two hops away (its direct
  link cut) twice that and one step (the relay forwards it in its next packet); nobody leaves
  HOLDING earlier.
* A perfect network through the relay is the broadcast: the same events and tables, bit for bit.
* Missions: with ``comms.latency_s = 2`` no aircraft reacts to another's arrival, TIGHT or
  COMPLETE sooner than 2 s after it; and while all of aircraft j's messages are lost, changing
  j's true state (a moment on it) leaves every other aircraft's commands unchanged, bit for bit.
* The ground station's messages: with latency L a command is received no sooner than L after it
  was sent, and no aircraft starts its point assembly sooner than L after the identifiers.
"""
from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from aircraft import make_fdm
from assembly import kinematic_fleet as kf
from assembly.comms import CommsParams, Network
from assembly.mission import Mission, MissionOptions
from assembly.onboard import coordination as co
from assembly.phases import Phase, PhaseMachine
from assembly.relay import TableRelay
from assembly.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
DT = 0.1

# what flies on each aircraft, and what it must never reach
ONBOARD = ("assembly/onboard/__init__.py", "assembly/onboard/navigation.py",
           "assembly/onboard/coordination.py", "assembly/phases.py", "assembly/guidance.py",
           "assembly/guidance_kernel.py", "assembly/consensus.py", "assembly/path_following.py",
           "assembly/avoidance.py", "assembly/onboard/law.py", "assembly/onboard/law_fleet.py",
           "assembly/onboard/external_law.py", "assembly/slot_assignment.py")
WORLD_MODULES = {"assembly.comms", "assembly.relay", "assembly.mission", "assembly.loss",
                 "assembly.ground_station", "assembly.heartbeat", "assembly.faults",
                 "assembly.kinematic_fleet", "assembly.recorder", "assembly.topology_field", "jsbsim"}
WORLD_NAMES = {"make_fdm", "FleetFDM", "IntervalFDM", "WindField", "WindSample", "DisturbanceInjector",
               "InnerLoop"}


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(modules, names imported from ``aircraft``) of one source file, function-level imports included."""
    mods, names = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            mods |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module)
            if node.module == "aircraft":
                names |= {a.name for a in node.names}
            else:  # "from assembly import consensus" imports the module assembly.consensus
                mods |= {f"{node.module}.{a.name}" for a in node.names}
    return mods, names


def _source(module: str) -> Path | None:
    p = REPO / (module.replace(".", "/") + ".py")
    if p.exists():
        return p
    p = REPO / module.replace(".", "/") / "__init__.py"
    return p if p.exists() else None


def test_onboard_modules_reach_nothing_of_the_world():
    seen, todo, bad = set(), [REPO / p for p in ONBOARD], []
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        mods, names = _imports(path)
        rel = path.relative_to(REPO)
        bad += [f"{rel}: imports {m}" for m in mods if m in WORLD_MODULES or m.split(".")[0] == "jsbsim"]
        bad += [f"{rel}: imports aircraft.{n}" for n in names & WORLD_NAMES]
        for m in mods:
            if m.split(".")[0] == "assembly" and (src := _source(m)) is not None:
                todo.append(src)
    assert len(seen) >= len(ONBOARD)
    assert not bad, "\n".join(sorted(bad))


def test_the_architecture_check_sees_a_world_import(tmp_path):
    """The check above fails on a module that imports the network (it is not vacuous)."""
    p = tmp_path / "x.py"
    p.write_text("def f():\n    from assembly.comms import Network\n    return Network\n")
    mods, _ = _imports(p)
    assert "assembly.comms" in mods and mods & WORLD_MODULES


# ---------------------------------------------------------------------------- the table
def _random_tables(rng, n, H):
    tables = rng.normal(size=(H, n, n, co.COORD.size))
    tables[..., co.COORD.stamp_s] = rng.integers(0, 50, size=(H, n, n)) * DT
    table = rng.normal(size=(n, n, co.COORD.size))
    table[..., co.COORD.stamp_s] = rng.integers(0, 50, size=(n, n)) * DT
    table[rng.uniform(size=(n, n)) < 0.2, co.COORD.stamp_s] = -np.inf
    slot = np.where(rng.uniform(size=(n, n)) < 0.6, rng.integers(0, H, size=(n, n)), -1).astype(np.int64)
    return table, co.Inbox(tables, slot, False)


@pytest.mark.parametrize("n", [1, 2, 5, 30])
def test_merge_kernel_matches_merge(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        table, inbox = _random_tables(rng, n, 4)
        a, b = table.copy(), table.copy()
        co.merge(a, inbox, method="numba")
        co.merge(b, inbox, method="numpy")
        assert np.array_equal(a, b, equal_nan=True)


def test_merge_keeps_the_newest_report_whatever_the_order():
    rng = np.random.default_rng(3)
    n = 6
    table, inbox = _random_tables(rng, n, 3)
    merged = table.copy()
    co.merge(merged, inbox, method="numpy")
    stamp = co.COORD.stamp_s
    for i in range(n):
        cands = [table[i]] + [inbox.tables[inbox.slot[i, j], j] for j in range(n)
                              if j != i and inbox.slot[i, j] >= 0]
        best = np.max([c[:, stamp] for c in cands], axis=0)
        assert np.array_equal(merged[i, :, stamp], best)
    # delivering the same tables again changes nothing
    again = merged.copy()
    co.merge(again, inbox, method="numba")
    assert np.array_equal(again, merged, equal_nan=True)


# ---------------------------------------------------------------------------- the machine on a network
def _drive(sc, comms, arrival_s, t_end_s, relay=True):
    """The phase machine over a Network: aircraft k is at its point from ``arrival_s[k]`` on.

    Returns (events, machine)."""
    n = sc.n
    X = kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, np.full(n, 150.0))
    net = Network(comms, n, 0, DT, short_circuit=False)
    rel = TableRelay(net, n, co.COORD.size) if relay else None
    m = PhaseMachine(n, sc)
    events = m.start_assembly(0.0)
    for k in range(1, int(round(t_end_s / DT)) + 1):
        t = k * DT
        net.exchange(t, X)
        d = np.where(t + 1e-9 >= np.asarray(arrival_s), 0.0, 5000.0)
        events += m.update(t, X, np.full(n, 5000.0), d, relay=rel)
    return events, m


def _entered(events, phase: Phase) -> dict[int, float]:
    return {e[1]: e[0] for e in events if e[2] == "phase" and e[3].endswith(f"-> {phase.name}")}


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


ARRIVALS = (30.0, 10.0, 12.0, 20.0, 25.0)  # aircraft 1 last


@pytest.mark.parametrize("latency_s", [0.25, 2.0])
def test_an_arrival_is_known_one_delay_later(paper, latency_s):
    comms = CommsParams(latency_s=latency_s, timeout_s=latency_s + 3.0)
    events, m = _drive(paper, comms, ARRIVALS, 35.0)  # before anyone has settled (10 s)
    steps = math.ceil(latency_s / DT - 1e-9)
    acc = _entered(events, Phase.ACCOMPANYING)
    t_last = max(ARRIVALS)
    assert acc[1] == pytest.approx(t_last)  # the last one already knows of the others
    for i in range(2, 6):
        assert acc[i] == pytest.approx(t_last + steps * DT)  # told of aircraft 1's arrival
    assert all(m.phase == Phase.ACCOMPANYING)


def test_a_report_two_hops_away_takes_two_delays(paper):
    latency_s = 1.0
    # aircraft 1 never hears aircraft 4 directly: 4's arrival reaches it through the others
    comms = CommsParams(latency_s=latency_s, timeout_s=4.0, link_outages=((4, 1, 0.0, math.inf),))
    arrivals = (10.0, 12.0, 14.0, 30.0, 16.0)  # aircraft 4 last
    events, m = _drive(paper, comms, arrivals, 40.0)
    acc = _entered(events, Phase.ACCOMPANYING)
    assert acc[4] == pytest.approx(30.0)
    for i in (2, 3, 5):
        assert acc[i] == pytest.approx(30.0 + latency_s)
    # store and forward: aircraft 2 forwards it in the packet after the one it received it in
    assert acc[1] == pytest.approx(30.0 + 2 * latency_s + DT)
    k = 3  # aircraft 1's entry of aircraft 4 is a relayed one: it never received a message from 4
    assert np.isfinite(m.table[0, k, co.COORD.arrival_s])


def test_a_silent_aircraft_holds_the_others_in_holding(paper):
    comms = CommsParams(latency_s=0.5, timeout_s=2.0, silent_intervals=((1, 0.0, math.inf),))
    events, m = _drive(paper, comms, ARRIVALS, 40.0)
    acc = _entered(events, Phase.ACCOMPANYING)
    assert list(acc) == [1]  # it hears everyone; nobody hears of its arrival
    assert all(m.phase[1:] == Phase.HOLDING)


def test_a_perfect_network_through_the_relay_is_the_broadcast(paper):
    a_ev, a = _drive(paper, CommsParams(), ARRIVALS, 60.0)
    b_ev, b = _drive(paper, CommsParams(), ARRIVALS, 60.0, relay=False)
    assert a_ev == b_ev
    assert np.array_equal(a.table, b.table, equal_nan=True)
    assert _entered(a_ev, Phase.ACCOMPANYING) == {i: max(ARRIVALS) for i in range(1, 6)}
    assert Phase.TIGHT in a.fleet_phase_start_s  # settled: the same speeds for all


# ---------------------------------------------------------------------------- missions
@pytest.fixture(scope="module")
def delayed_run():
    sc = load_scenario("paper", {"comms.latency_s": 2.0, "comms.timeout_s": 5.0})
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=450.0, seed=0, plots=False))
    s = m.run(None)
    return sc, m, s


def test_with_latency_nobody_reacts_to_an_event_sooner_than_the_delay(delayed_run):
    sc, m, s = delayed_run
    L, eps = 2.0, 1e-6
    ev = m.recorder.events
    arr = {e[1]: e[0] for e in ev if e[2] == "arrived"}
    acc, tight, done = (_entered(ev, p) for p in (Phase.ACCOMPANYING, Phase.TIGHT, Phase.COMPLETE))
    assert s["status"] == "completed" and len(arr) == len(acc) == len(tight) == len(done) == sc.n
    t_last = max(arr.values())
    for i in range(1, sc.n + 1):
        others = [arr[j] for j in arr if j != i]
        assert acc[i] >= max(max(others) + L, arr[i]) - eps, i
        # TIGHT on its own settle (10 s at least after ACCOMPANYING) or told by another
        told = min(tight[j] for j in tight if j != i) + L
        assert tight[i] >= min(acc[i] + sc.phases.accompany_settle_time_s, told) - eps, i
        own = tight[i] + sc.formation.compression_time_s + sc.phases.complete_hold_s
        told = min(done[j] for j in done if j != i) + L
        assert done[i] >= min(own, told) - eps, i
    # the measured case: aircraft 1 arrives last; the others leave HOLDING 2 s later, not at once
    last = max(arr, key=arr.get)
    assert all(acc[i] >= t_last + L - eps for i in acc if i != last)


class _Pushed:
    """The analytic fleet with an extra pitching moment on one aircraft from ``t0`` on (the ESO rejects
    most of it: 1e5 N m moves the aircraft by some 10 m in 50 s)."""

    fly_interval = None  # the mission steps the control loop, through :meth:`step`

    def __init__(self, moment_nm, aircraft, t0_s, *args, **kw):
        self._fdm = make_fdm(*args, **kw)
        self._M, self._j, self._t0 = moment_nm, aircraft, t0_s

    def __getattr__(self, name):
        return getattr(self._fdm, name)

    def step(self, controls, n_steps=1):
        if self._fdm.time_s >= self._t0:
            M = np.zeros((self._fdm.n, 3))
            M[self._j, 1] = self._M
            self._fdm.set_disturbance_moment(M)
        self._fdm.step(controls, n_steps)


def _commands_with_push(moment_nm, j=3, silent_from_s=30.0, push_from_s=40.0, duration_s=90.0):
    sc = load_scenario("paper", {"comms.silent_intervals": [[j + 1, silent_from_s, math.inf]],
                                 "comms.latency_s": 0.2, "comms.timeout_s": 1.0})
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=duration_s, seed=0, plots=False),
                fdm_factory=lambda *a, **k: _Pushed(moment_nm, j, push_from_s, *a, **k))
    s = m.run(None)
    assert s["status"] != "diverged", s["status_reason"] if "status_reason" in s else s["status"]
    return m.recorder.t_s.copy(), m.recorder.cmd.copy(), m.recorder.X.copy()


def test_a_silent_aircraft_cannot_change_the_others_commands():
    j = 3
    t, cmd_a, X_a = _commands_with_push(0.0, j)
    _, cmd_b, X_b = _commands_with_push(1.0e5, j)
    after = t >= 40.0
    assert not np.allclose(X_a[after, j], X_b[after, j])  # its true state moved
    assert not np.array_equal(cmd_a[after, j], cmd_b[after, j], equal_nan=True)  # and its own commands
    others = np.arange(cmd_a.shape[1]) != j
    assert np.array_equal(cmd_a[:, others], cmd_b[:, others], equal_nan=True)  # the others: bit for bit


def test_a_heard_aircraft_does_change_the_others_commands():
    """The same push on an aircraft that keeps talking reaches the others (the test above can fail)."""
    j = 3
    t, cmd_a, _ = _commands_with_push(0.0, j, silent_from_s=1e9)
    _, cmd_b, _ = _commands_with_push(1.0e5, j, silent_from_s=1e9)
    others = np.arange(cmd_a.shape[1]) != j
    assert not np.array_equal(cmd_a[:, others], cmd_b[:, others], equal_nan=True)


def test_the_ground_stations_command_arrives_no_sooner_than_the_latency():
    L = 1.5
    sc = load_scenario("paper", {"comms.latency_s": L, "comms.timeout_s": 3.0,
                                 "ground_station.link": "comms"})
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=20.0, seed=0, plots=False))
    m.run(None)
    sent, got = {}, {}
    for e in m.recorder.events:
        if e[2] == "command_sent":
            sent.setdefault(e[1], e[0])
        elif e[2] == "command_received":
            got.setdefault(e[1], e[0])
    assert sent and set(got) <= set(sent)
    assert all(got[i] >= sent[i] + L - 1e-9 for i in got)
    # the assignment message too: nobody starts its point assembly sooner than L after the identifiers
    ids = min(e[0] for e in m.recorder.events if e[2] == "ids_assigned")
    start = _entered(m.recorder.events, Phase.POINT_ASSEMBLY)
    assert len(start) == sc.n and min(start.values()) >= ids + L - 1e-9


# ---------------------------------------------------------------------------- the own sensors
def test_navigation_noise_has_the_stated_deviation_and_is_reproducible():
    from assembly.sensors import NavigationParams, NavigationSensors

    p = NavigationParams(position_noise_m=4.0, speed_noise_mps=0.5, heading_noise_rad=0.01)
    n, steps = 5, 4000
    X = kf.initial_state(np.zeros((n, 3)) + [0.0, 0.0, 3000.0], np.zeros(n), np.full(n, 150.0))
    sens = NavigationSensors(p, n, np.random.SeedSequence(1))
    err = np.array([sens.measure(X) - X for _ in range(steps)])  # (steps, N, 12)
    cols = {"x": 4.0, "y": 4.0, "h": 4.0, "V": 0.5, "psi": 0.01}
    from aircraft import S

    for name, sigma in cols.items():
        e = err[:, :, int(getattr(S, name))].ravel()
        # 20,000 draws: the sample deviation within 3 % (8 standard errors), the mean within 4 sigma/sqrt(n)
        assert abs(e.std() / sigma - 1.0) < 0.03, name
        assert abs(e.mean()) < 4.0 * sigma / np.sqrt(e.size), name
    untouched = [c for c in range(12) if c not in [int(getattr(S, k)) for k in cols]]
    assert not err[:, :, untouched].any()
    again = NavigationSensors(p, n, np.random.SeedSequence(1))
    assert np.array_equal(again.measure(X) - X, err[0])
    assert NavigationParams().is_perfect and not p.is_perfect


# ---------------------------------------------------------------------------- numba against numpy
def _random_machine_state(rng, n):
    from assembly.onboard import machine as mach

    t = 200.0
    table = co.empty_table(n)
    heard = rng.uniform(size=(n, n)) < 0.8
    np.fill_diagonal(heard, True)
    table[heard, co.COORD.stamp_s] = t - rng.integers(0, 30, size=heard.sum()) * DT
    table[heard, co.COORD.phase] = rng.integers(1, 6, size=heard.sum())
    table[heard, co.COORD.arrival_s] = np.where(rng.uniform(size=heard.sum()) < 0.7, 100.0, np.nan)
    table[heard, co.COORD.tight_start_s] = np.where(table[heard, co.COORD.phase] >= 4, 150.0, np.nan)
    table[heard, co.COORD.remaining_m] = rng.uniform(0, 5000, heard.sum())
    table[heard, co.COORD.position_m:co.COORD.position_m + 3] = rng.normal(0, 800, (heard.sum(), 3))
    table[heard, co.COORD.velocity_mps:co.COORD.velocity_mps + 3] = rng.normal(0, 5, (heard.sum(), 3))
    table[heard, co.COORD.speed_mps] = 150.0 + rng.normal(0, 0.4, heard.sum())
    H = 3
    tables = np.repeat(table[None], H, axis=0) + 0.0
    tables[..., co.COORD.stamp_s] += rng.integers(-5, 5, size=(H, n, n)) * DT
    slot = np.where(rng.uniform(size=(n, n)) < 0.5, rng.integers(0, H, (n, n)), -1).astype(np.int64)
    members = rng.uniform(size=n) < 0.9
    members[0] = True
    state = dict(
        table=table, tables=tables, slot=slot, members=members,
        phase=rng.integers(1, 6, n).astype(np.int64),
        arrival=np.where(rng.uniform(size=n) < 0.6, 100.0, np.nan),
        tight_start=np.where(rng.uniform(size=n) < 0.5, t - rng.uniform(0, 200, n), np.nan),
        settle_since=np.where(rng.uniform(size=n) < 0.5, t - rng.uniform(0, 20, n), np.nan),
        complete_since=np.where(rng.uniform(size=n) < 0.5, t - rng.uniform(0, 20, n), np.nan),
        V_avg=150.0 + rng.normal(0, 0.4, (n, n)))
    sc = load_scenario("paper")
    frame = co_frame(sc)
    pk = mach.pack_machine_params(sc.phases, sc.compression_time_s, float(rng.choice([0.0, 5.0])), frame)
    off = rng.normal(0, 500, (members.sum(), 3))
    return t, state, pk, np.flatnonzero(members).astype(np.int64), off


def co_frame(sc):
    from assembly.consensus import track_frame

    return track_frame(sc.formation.track_point_a_m, sc.formation.track_point_b_m)


@pytest.mark.parametrize("n", [1, 2, 5, 12])
@pytest.mark.parametrize("broadcast", [False, True])
def test_decide_kernel_matches_decide(n, broadcast):
    from assembly.onboard import machine as mach

    rng = np.random.default_rng(10 * n + broadcast)
    for trial in range(40):
        t, st, pk, idx, off = _random_machine_state(rng, n)
        outs, states = [], []
        for method in ("numba", "numpy"):
            s = {k: v.copy() for k, v in st.items()}
            tables = s["table"][None].copy() if broadcast else s["tables"]
            o = mach.decide(t, s["table"], tables, s["slot"], broadcast, s["members"], s["phase"],
                            s["arrival"], s["tight_start"], s["settle_since"], s["complete_since"],
                            s["V_avg"],
                            trial % 7 == 0, t - DT, -np.inf if trial % 2 else t - 5.0,
                            t - 20.0 * (trial % 3), idx, off, pk, method=method)
            outs.append(o)
            states.append(s)
        for a, b in zip(*outs):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-9, equal_nan=True), trial
        for k in ("table", "tight_start", "settle_since", "complete_since", "V_avg"):
            assert np.allclose(states[0][k], states[1][k], rtol=1e-12, atol=1e-9, equal_nan=True), (trial, k)


def test_the_random_states_exercise_every_stage():
    """The random states above take every kind of transition (the equivalence is not vacuous)."""
    from assembly.onboard import machine as mach

    rng = np.random.default_rng(77)
    seen = set()
    for _ in range(200):
        t, st, pk, idx, off = _random_machine_state(rng, 5)
        ph1, ph2, ph3, *_ = mach.decide(t, st["table"], st["tables"], st["slot"], False, st["members"],
                                        st["phase"], st["arrival"], st["tight_start"], st["settle_since"],
                                        st["complete_since"], st["V_avg"], False, t - DT, -np.inf, -np.inf,
                                        idx, off, pk)
        for new, old in ((ph1, st["phase"]), (ph2, ph1), (ph3, ph2)):
            seen |= {(int(a), int(b)) for a, b in zip(old, new) if a != b}
    assert {(1, 2), (1, 3), (2, 3), (3, 4), (4, 5)} <= seen


@pytest.mark.parametrize("lossy", [False, True])
def test_the_machine_on_a_network_is_the_same_on_both_paths(paper, lossy):
    comms = CommsParams(latency_s=0.5, jitter_s=0.3 if lossy else 0.0, loss_probability=0.3 if lossy else 0.0,
                        timeout_s=3.0)
    n = paper.n
    X0 = kf.initial_state(paper.aircraft.position_m, paper.aircraft.yaw_rad, np.full(n, 150.0))
    runs = {}
    for method in ("numba", "numpy"):
        net = Network(comms, n, 3, DT, method=method)
        rel = TableRelay(net, n, co.COORD.size)
        m = PhaseMachine(n, paper, method=method)
        ev = m.start_assembly(0.0)
        r = np.random.default_rng(5)
        for k in range(1, 600):
            t = k * DT
            X = X0.copy()
            X[:, 0] += r.normal(0, 0.1, n)  # speeds that differ a little
            net.exchange(t, X)
            d = np.where(t + 1e-9 >= np.asarray(ARRIVALS), 0.0, 5000.0)
            ev += m.update(t, X, np.full(n, 5000.0) - 50.0 * t, d, relay=rel)
        runs[method] = (ev, m)
    assert runs["numba"][0] == runs["numpy"][0]
    assert np.allclose(runs["numba"][1].table, runs["numpy"][1].table, rtol=1e-12, atol=1e-9, equal_nan=True)
    assert Phase.TIGHT in runs["numba"][1].fleet_phase_start_s  # the run went through the settle


def test_with_latency_nobody_reacts_to_a_loss_sooner_than_the_delay():
    """The station hears of a loss through the heartbeats, and the survivors through its notice: with
    latency L the detection and the survivors' switch (G1 repair, re-allocation) come at least L
    after the fault."""
    L, t0 = 2.0, 100.0
    sc = load_scenario("paper", {"faults[0].aircraft": 4, "faults[0].t_s": t0, "comms.latency_s": L,
                                 "comms.timeout_s": 5.0, "loss.heartbeat_timeout_s": 5.0})
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=120.0, seed=0, plots=False))
    m.run(None)
    first = {}
    for t, _, ev, _ in m.recorder.events:
        first.setdefault(ev, t)
    for ev in ("loss_detected", "g1_repaired", "reallocation"):
        assert first[ev] >= t0 + L - 1e-9, (ev, first[ev])


def test_the_machine_kernels_number_the_phases_as_the_phase_machine():
    from assembly.onboard import machine as mach

    assert (mach._PA, mach._HOLDING, mach._ACC, mach._TIGHT, mach._COMPLETE) == (
        Phase.POINT_ASSEMBLY, Phase.HOLDING, Phase.ACCOMPANYING, Phase.TIGHT, Phase.COMPLETE)
