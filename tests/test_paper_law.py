"""The built-in methods as onboard laws (``assembly.onboard.paper_law``, docs/laws.md §9).

* flown through the law interface, each aircraft forming its commands from its own state and
  inbox alone, the paper scenario is the built-in mission bit for bit: over a perfect network
  to completion, and over a lossy, late network with the station's assignment on the message
  layer (every aircraft then holds a different view, so row i of the fleet's step must be
  aircraft i's alone);
* the layered method's law flies the three-way crossing (its tactical layer resolving) as the
  built-in layered mission, bit for bit;
* rolled out through the PettingZoo environment with the law as the policy, it is the same
  trajectory again;
* scenarios it does not wrap are refused with one line.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aircraft import S
from assembly import run_mission
from assembly.env import AssemblyEnv
from assembly.onboard.paper_law import LAYERED_LAW_SPEC, PAPER_LAW_SPEC, PaperLaw
from assembly.scenario import ScenarioError, load_scenario

LAW = {"guidance.law": PAPER_LAW_SPEC}
LOSSY = {"comms.loss_probability": 0.3, "comms.latency_s": 0.3, "ground_station.link": "comms"}


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    num = a.select_dtypes("number").columns
    assert len(a) == len(b) > 0
    assert a[num].equals(b[num]), (a[num] - b[num]).abs().max().max()


def test_the_paper_law_flies_the_built_in_mission_bit_for_bit(paper_run, tmp_path):
    _, _, ref, ref_dir = paper_run
    law = run_mission("paper", fdm="analytic", out_dir=tmp_path, overrides=LAW)
    assert ref["status"] == law.status == "completed"
    for name in ("trajectory.csv", "events.csv", "topology.csv"):
        assert (tmp_path / name).read_bytes() == (ref_dir / name).read_bytes(), name
    assert ref["safety"] == law.summary["safety"]


def test_on_a_lossy_late_network_each_aircraft_decides_on_its_own_view(paper_run):
    ref = run_mission("paper", fdm="analytic", duration_s=80.0, overrides=LOSSY)
    law = run_mission("paper", fdm="analytic", duration_s=80.0, overrides={**LOSSY, **LAW})
    _same(ref.trajectory, law.trajectory)
    # the network acted: the flight differs from the perfect network's over the same time
    perfect = pd.read_csv(paper_run[3] / "trajectory.csv")
    perfect = perfect[perfect.t <= ref.trajectory.t.max() + 1e-9]
    assert len(perfect) == len(ref.trajectory)
    assert not np.allclose(perfect.x.to_numpy(), ref.trajectory.x.to_numpy(), rtol=0.0, atol=1.0)


def test_the_paper_law_as_the_envs_policy_is_the_mission_run():
    ref = run_mission("paper", fdm="analytic", duration_s=60.0)
    env = AssemblyEnv("paper", fdm="analytic", duration_s=60.0)
    env.reset(seed=1)
    laws = {a: PaperLaw(i, env.context.n, env.context, {}) for i, a in enumerate(env.possible_agents)}
    while env.agents:
        acts = {}
        for a in env.agents:
            own, inbox = env.own_state(a), env.inbox(a)
            acts[a] = laws[a].step(own.t_s, own, inbox)
        env.step(acts)
    from assembly.loss import PHASE_NAMES

    _same(ref.trajectory, env.mission.recorder.trajectory_frame(PHASE_NAMES))


def test_the_layered_law_flies_the_built_in_layered_mission_bit_for_bit():
    case = Path(__file__).parent / "cases" / "three_way_crossing.toml"
    ref = run_mission(case, fdm="analytic", duration_s=40.0)
    law = run_mission(case, fdm="analytic", duration_s=40.0, overrides={"guidance.law": LAYERED_LAW_SPEC})
    # both layers acted: the station's transit layers and the tactical resolutions
    assert {"transit_layer", "resolution_start", "resolution_end"} <= set(ref.events.event)
    _same(ref.trajectory, law.trajectory)
    sc = load_scenario(case, overrides={"guidance.law": LAYERED_LAW_SPEC, "avoidance.method": "paper"})
    from assembly.mission import Mission, MissionOptions

    with pytest.raises(ScenarioError, match="fly it with PaperLaw"):
        Mission(sc, MissionOptions(fdm="analytic"))


@pytest.mark.parametrize("over, what", [
    ({"avoidance.method": "layered"}, "fly it with LayeredLaw"),
    ({"formation.tight_slots": "positions"}, "tight_slots"),
    ({"guidance.params": {"gain": 1.0}}, "takes no"),
])
def test_what_the_paper_law_does_not_wrap_is_refused_with_one_line(over, what):
    from assembly.mission import Mission, MissionOptions

    sc = load_scenario("paper", overrides={**LAW, **over})
    with pytest.raises(ScenarioError, match=what) as exc:
        Mission(sc, MissionOptions(fdm="analytic"))
    assert "\n" not in str(exc.value)


def test_the_paper_law_acts_on_the_reports_it_holds():
    """In ACCOMPANYING its speed follows the speeds it was told (V_ig2): a report 5 m/s faster
    changes its command."""
    env = AssemblyEnv("paper", fdm="analytic", duration_s=400.0)
    env.reset(seed=1)
    law = {a: PaperLaw(i, env.context.n, env.context, {}) for i, a in enumerate(env.possible_agents)}
    while env.agents and env.own_state("U1").phase < 3:  # into ACCOMPANYING: the speed consensus acts
        env.step({a: law[a].step(env.own_state(a).t_s, env.own_state(a), env.inbox(a)) for a in env.agents})
    own, inbox = env.own_state("U1"), env.inbox("U1")
    probe = PaperLaw(0, env.context.n, env.context, {})
    base = probe.step(own.t_s, own, inbox)
    states = inbox.states.copy()
    j = int(np.flatnonzero((inbox.weights > 0))[0])
    states[j, S.V] += 5.0  # aircraft j's reported speed, +5 m/s
    moved = PaperLaw(0, env.context.n, env.context, {}).step(own.t_s, own, inbox._replace(states=states))
    assert moved[0] != base[0]


@pytest.mark.slow
def test_the_paper_law_flies_the_built_in_mission_bit_for_bit_on_jsbsim():
    ref = run_mission("paper", fdm="jsbsim", duration_s=150.0)
    law = run_mission("paper", fdm="jsbsim", duration_s=150.0, overrides=LAW)
    _same(ref.trajectory, law.trajectory)
