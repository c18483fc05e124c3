"""The PettingZoo environment (``assembly.env.AssemblyEnv``, docs/laws.md §8).

* the spaces: the observation's layout and units, built from the same OwnState and Inbox the
  law interface hands a law; the action box is the law interface's bounds;
* an action is a user law's command: a rollout of the example leader-follower law through the
  environment flies the same trajectory, bit for bit, as ``run_mission`` with that law;
* out-of-box actions are clipped or refused; a random policy runs to truncation on both backends;
* rewards (default and a user's), terminations (collision, loss of an aircraft, completion) and
  truncation (the duration, ``max_cycles``); a lost aircraft leaves ``agents`` and the survivors
  fly the actions after the fault;
* ``reset(seed=...)`` is reproducible bit for bit; PettingZoo's own API and seed tests pass
  (analytic here, JSBSim in the slow suite).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from aircraft import S
from assembly import run_mission
from assembly.env import OTHER_SIZE, OWN_SIZE, AssemblyEnv, ObservationLayout, Other, Own
from assembly.env.spaces import encode
from assembly.law_loader import load_law_class
from assembly.loss import PHASE_NAMES
from assembly.onboard.external_law import ExternalLaw
from assembly.onboard.law import PITCH_LIMIT_RAD

EXAMPLE = "examples.leader_follower:LeaderFollower"
LeaderFollower = load_law_class(EXAMPLE)
CMD = ["V_cmd", "phi_cmd", "theta_cmd", "psi_cmd"]


def _hold(env, agent):
    """Straight and level: the present speed and heading, the trimmed pitch."""
    own = env.own_state(agent)
    return [min(max(own.V_mps, 130.0), 170.0), 0.0, own.theta_trim_rad, own.psi_rad]


def _law_rollout(env, laws):
    """Fly ``laws`` (one per agent) as the policy: each step it is handed the env's own state and inbox."""
    while env.agents:
        acts, pays = {}, {}
        for a in env.agents:
            own, inbox = env.own_state(a), env.inbox(a)
            acts[a] = laws[a].step(own.t_s, own, inbox)
            pays[a] = laws[a].payload()
        out = env.step(acts, payloads=pays)
    return out


def _recorded_cmd(env, t, aircraft):
    tr = env.mission.recorder.trajectory_frame(PHASE_NAMES)
    return tr[np.isclose(tr.t, t) & (tr.aircraft == aircraft)][CMD].to_numpy()[0]


# ---------------------------------------------------------------------------- spaces
def test_the_observation_layout_names_every_value_with_its_unit():
    lay = ObservationLayout(5)
    assert lay.size == OWN_SIZE + 4 * OTHER_SIZE == 45
    assert lay.others(2) == (0, 1, 3, 4)
    names = lay.names(2)
    assert len(names) == lay.size and names[Own.PSI] == "own.PSI [rad]"
    assert names[lay.index(Other.AGE, 2)] == "U4.AGE [s]"
    with pytest.raises(IndexError):
        lay.index(Other.AGE, 4)


def test_the_spaces_are_the_law_interfaces_bounds_and_observations_lie_in_them():
    env = AssemblyEnv("paper", duration_s=5.0)
    obs, infos = env.reset()
    a = env.action_space("U2")
    assert a is env.action_space("U2") and a is not env.action_space("U3")
    assert np.array_equal(a.low, [130.0, -math.radians(40.0), -PITCH_LIMIT_RAD, -math.pi])
    assert np.array_equal(a.high, [170.0, math.radians(40.0), PITCH_LIMIT_RAD, math.pi])
    assert set(obs) == set(infos) == set(env.possible_agents) == {"U1", "U2", "U3", "U4", "U5"}
    for _ in range(30):  # past the allocation (2.6 s): the coordination entries arrive
        obs, *_ = env.step({x: _hold(env, x) for x in env.agents})
    for agent, o in obs.items():
        assert o.dtype == np.float64 and env.observation_space(agent).contains(o)


def test_the_observation_is_what_the_law_interface_hands_the_aircraft():
    env = AssemblyEnv("paper", duration_s=5.0)
    obs, _ = env.reset()
    own, inbox = env.own_state("U3"), env.inbox("U3")
    o = obs["U3"]
    assert np.array_equal(o[Own.NORTH:Own.UP + 1], own.position_m) and o[Own.V] == own.V_mps
    assert o[Own.PHASE] == 0 and o[Own.ASSIGNED] == 0.0
    assert not o[OWN_SIZE:].any()  # nothing heard at t = 0: the other blocks are 0, "heard" too
    for _ in range(30):
        obs, *_ = env.step({x: _hold(env, x) for x in env.agents})
    own, inbox = env.own_state("U3"), env.inbox("U3")
    o = obs["U3"]
    assert np.array_equal(o, encode(own, inbox, env.layout))
    assert o[Own.PSI] == pytest.approx(math.remainder(own.psi_rad, 2 * math.pi), abs=1e-12)
    assert o[Own.ASSIGNED] == 1.0 and o[Own.PHASE] == own.phase == 1
    assert np.array_equal(o[Own.POINT_NORTH:Own.POINT_UP + 1], own.assembly_point_m - own.position_m)
    for block, k in enumerate(env.layout.others(2)):
        r = inbox.reports[k]
        b = OWN_SIZE + block * OTHER_SIZE
        assert o[b + Other.HEARD] == 1.0 and o[b + Other.AGE] == r.age_s
        assert np.array_equal(o[b:b + 3], r.position_m - own.position_m)
        assert np.array_equal(o[b + Other.V_NORTH:b + Other.V_UP + 1], r.velocity_mps)


# ---------------------------------------------------------------------------- equivalence
def test_the_example_law_flies_the_same_trajectory_through_the_env_bit_for_bit():
    ref = run_mission("paper", fdm="analytic", duration_s=60.0, overrides={"guidance.law": EXAMPLE})
    env = AssemblyEnv("paper", duration_s=60.0)
    env.reset()
    laws = {a: LeaderFollower(i, env.context.n, env.context, {}) for i, a in enumerate(env.possible_agents)}
    _, _, term, trunc, infos = _law_rollout(env, laws)
    assert all(trunc.values()) and not any(term.values()) and infos["U1"]["end"] == "duration"
    got = env.mission.recorder.trajectory_frame(PHASE_NAMES)
    pd.testing.assert_frame_equal(got, ref.trajectory, check_exact=True)
    # the payloads went through as well: U2 reads U1's slot (the example sends its slot)
    assert env.inbox("U2").reports[0].payload[0] == env.own_state("U1").slot


# ---------------------------------------------------------------------------- actions
def test_out_of_box_actions_are_clipped_or_refused():
    env = AssemblyEnv("paper", duration_s=5.0)
    env.reset()
    acts = {a: _hold(env, a) for a in env.agents}
    acts["U2"] = [200.0, 1.0, -1.0, math.nan]  # too fast, too much bank, too much pitch; bank only
    env.step(acts)
    assert np.allclose(_recorded_cmd(env, 0.0, 2), [170.0, math.radians(40.0), -PITCH_LIMIT_RAD, np.nan],
                       rtol=1e-12, atol=0.0, equal_nan=True)
    strict = AssemblyEnv("paper", duration_s=5.0, action_mode="reject")
    strict.reset()
    acts = {a: _hold(strict, a) for a in strict.agents}
    acts["U4"] = [120.0, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"U4: V_cmd_mps = 120: expected a value in \[130, 170\]"):
        strict.step(acts)
    assert strict.mission.fdm.time_s == 0.0  # nothing flew
    for bad, what in (([math.nan, 0.0, 0.0, 0.0], "finite"), ([150.0, 0.0, 0.0], "4"),
                      ([150.0, 0.0, 0.0, math.inf], "finite")):
        acts["U4"] = bad
        with pytest.raises(ValueError, match=what):
            strict.step(acts)
    del acts["U4"]
    with pytest.raises(KeyError, match="U4"):
        strict.step(acts)


def test_the_actions_reach_the_inner_loop_and_the_record_as_given():
    env = AssemblyEnv("paper", duration_s=5.0)
    env.reset()
    for _ in range(20):
        acts = {a: env.action_space(a).sample() for a in env.agents}
        t = env.mission.fdm.time_s
        env.step(acts)
    for a, act in acts.items():
        assert np.allclose(_recorded_cmd(env, t, int(a[1:])), act, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("fdm", ["analytic", "jsbsim"])
def test_a_random_policy_runs_to_truncation(fdm):
    env = AssemblyEnv("paper", fdm=fdm, duration_s=20.0)
    env.reset(seed=5)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(i)
    steps = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        assert all(math.isfinite(r) for r in rew.values())
    assert steps == 200 and all(trunc.values()) and infos["U1"]["t_s"] == pytest.approx(20.0)
    assert all(np.isfinite(o).all() for o in obs.values())


def test_the_external_law_flies_what_it_was_given_once():
    law = ExternalLaw(0, 5, None, {})
    law.set([150.0, 0.0, 0.05, math.nan], payload=[1.0])
    assert np.array_equal(law.step(0.0, None, None), [150.0, 0.0, 0.05, math.nan], equal_nan=True)
    assert law.payload() == [1.0]
    with pytest.raises(RuntimeError, match="no commands were set for U1"):
        law.step(0.1, None, None)
    with pytest.raises(ValueError, match="no parameters"):
        ExternalLaw(0, 5, None, {"k": 1})


def test_the_env_is_the_law_of_its_scenario():
    with pytest.raises(ValueError, match="guidance.law"):
        AssemblyEnv("paper", overrides={"guidance.law": EXAMPLE})
    with pytest.raises(ValueError, match="action_mode"):
        AssemblyEnv("paper", action_mode="wrap")


# ---------------------------------------------------------------------------- rewards, ends
def test_the_default_reward_is_the_slot_error_separation_and_events_and_a_reward_fn_replaces_it():
    env = AssemblyEnv("paper", duration_s=1.0)
    env.reset()
    _, rew, _, _, infos = env.step({a: _hold(env, a) for a in env.agents})
    for a, info in infos.items():
        assert info["slot_error_m"] > 0.0 and info["loss_of_separation"] == 0
        assert rew[a] == pytest.approx(-info["slot_error_m"] / 1000.0, rel=1e-12)
    X = env.mission.fdm.state()
    f = env.mission.sc.formation
    from assembly.consensus import formation_error

    _, e = formation_error(X, env.mission.guidance.tight_offsets_m, f.track_point_a_m, f.track_point_b_m)
    assert infos["U4"]["slot_error_m"] == pytest.approx(np.linalg.norm(e[3]), rel=1e-12)
    seen = []

    def mine(env_, agent, obs, info):
        seen.append((env_, agent, obs.shape, info["t_s"]))
        return 1.0 if agent == "U1" else 0.0

    env = AssemblyEnv("paper", duration_s=1.0, reward_fn=mine)
    env.reset()
    _, rew, *_ = env.step({a: _hold(env, a) for a in env.agents})
    assert rew == {"U1": 1.0, "U2": 0.0, "U3": 0.0, "U4": 0.0, "U5": 0.0}
    assert seen[0][0] is env and {s[1] for s in seen} == set(env.possible_agents)
    assert seen[0][2] == (45,) and seen[0][3] == pytest.approx(0.1)


def test_a_collision_ends_the_episode_with_its_penalty():
    # U2 and U3 head-on, 2000 m apart: closer than z_min = 150 m after about 6 s
    env = AssemblyEnv("paper", duration_s=30.0, overrides={
        "aircraft.start_conflict_horizon_s": 0.0, "aircraft.yaw_deg": [100.0, -90.0, 90.0, 150.0, -150.0]})
    env.reset()
    while env.agents:
        live = list(env.agents)
        _, rew, term, trunc, infos = env.step({a: _hold(env, a) for a in live})
    assert all(term.values()) and not any(trunc.values())
    assert infos["U2"]["collision"] and infos["U3"]["collision"] and not infos["U1"]["collision"]
    assert infos["U1"]["end"] == "collision U2-U3"
    assert infos["U2"]["min_separation_m"] < 150.0 and infos["U2"]["episode_min_separation_m"] < 150.0
    assert rew["U2"] < -100.0 < rew["U1"]
    assert 5.0 < infos["U1"]["t_s"] < 8.0


def test_a_lost_aircraft_leaves_the_agents_and_the_survivors_fly_the_actions():
    env = AssemblyEnv("paper", duration_s=16.0, overrides={"faults[0].aircraft": 4, "faults[0].t_s": 10.0})
    env.reset()
    ended = {}
    while env.agents:
        live = list(env.agents)
        acts = {a: env.action_space(a).sample() for a in live}
        t = env.mission.fdm.time_s
        _, _, term, trunc, infos = env.step(acts)
        assert set(term) == set(live)
        ended.update({a: (round(infos[a]["t_s"], 6), infos[a]["end"]) for a in live if term[a] or trunc[a]})
    assert ended["U4"] == (10.0, "lost") and ended["U1"] == (16.0, "duration")
    assert env.possible_agents == ["U1", "U2", "U3", "U4", "U5"]
    assert env.mission.loss.started and not env.mission.loss.present[3]
    for a, act in acts.items():  # after the fault (and the re-allocation) the survivors fly the actions
        assert np.allclose(_recorded_cmd(env, t, int(a[1:])), act, rtol=1e-12, atol=0.0)
    assert np.isnan(_recorded_cmd(env, t, 4)).all()  # removed: NaN in the record


def test_a_radio_failure_holds_the_last_action_flown():
    env = AssemblyEnv("paper", duration_s=11.0, overrides={
        "faults[0].aircraft": 2, "faults[0].t_s": 10.0, "faults[0].kind": "radio"})
    env.reset()
    last = None
    while env.agents:
        acts = {a: env.action_space(a).sample() for a in env.agents}
        if "U2" in acts:
            last = acts["U2"]
        env.step(acts)
    assert np.allclose(_recorded_cmd(env, 10.5, 2), last, rtol=1e-12, atol=0.0)


@pytest.mark.slow
def test_the_formation_completes_under_the_example_law_with_the_bonus():
    env = AssemblyEnv("paper", duration_s=450.0)
    env.reset()
    laws = {a: LeaderFollower(i, env.context.n, env.context, {}) for i, a in enumerate(env.possible_agents)}
    _, rew, term, trunc, infos = _law_rollout(env, laws)
    assert all(term.values()) and not any(trunc.values())
    assert infos["U1"]["end"] == "formation completed" and infos["U1"]["completed"]
    assert all(r > 90.0 for r in rew.values())  # the bonus, less a small slot error
    assert infos["U1"]["t_s"] == pytest.approx(377.1, abs=0.2)  # docs/laws.md §4


def test_max_cycles_truncates_first():
    env = AssemblyEnv("paper", duration_s=20.0, max_cycles=7)
    env.reset()
    k = 0
    while env.agents:
        *_, trunc, _ = env.step({a: _hold(env, a) for a in env.agents})
        k += 1
    assert k == 7 and all(trunc.values())


# ---------------------------------------------------------------------------- seeding, API
def _random_episode(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    out = [np.stack([obs[a] for a in env.possible_agents])]
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(100 + i)
    for _ in range(steps):
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        out.append(np.stack([obs[a] for a in env.possible_agents]))
    return np.stack(out)


def test_reset_with_a_seed_is_reproducible_bit_for_bit():
    noisy = {"comms.loss_probability": 0.3, "comms.latency_s": 0.2, "navigation.position_noise_m": 5.0}
    env = AssemblyEnv("paper", duration_s=10.0, overrides=noisy)
    a = _random_episode(env, 7, 40)
    b = _random_episode(AssemblyEnv("paper", duration_s=10.0, overrides=noisy), 7, 40)
    c = _random_episode(env, 8, 40)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    obs, _ = env.reset()  # no seed: the last one given
    assert env.seed_used == 8 and np.array_equal(np.stack([obs[x] for x in env.possible_agents]), c[0])


def test_render_draws_the_plan_view():
    env = AssemblyEnv("paper", duration_s=2.0, render_mode="rgb_array")
    env.reset()
    env.step({a: _hold(env, a) for a in env.agents})
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (480, 480, 3) and img.std() > 0
    assert AssemblyEnv("paper", duration_s=2.0).render() is None


def test_pettingzoo_api_and_seed_tests_pass_analytic():
    parallel_api_test(AssemblyEnv("paper", duration_s=3.0), num_cycles=40)
    parallel_seed_test(lambda: AssemblyEnv("paper", duration_s=3.0), num_cycles=10)


@pytest.mark.slow
def test_pettingzoo_api_and_seed_tests_pass_jsbsim():
    # parallel_api_test resets three times and steps at most num_cycles per episode (it sets
    # max_cycles); parallel_seed_test resets each of its two envs twice and steps to the end
    parallel_api_test(AssemblyEnv("paper", fdm="jsbsim", duration_s=2.0), num_cycles=20)
    parallel_seed_test(lambda: AssemblyEnv("paper", fdm="jsbsim", duration_s=2.0), num_cycles=5)


def test_the_observation_after_a_step_is_the_state_one_guidance_step_later():
    """In still air and without navigation noise the own position observed is the FDM's at t + dt."""
    env = AssemblyEnv("paper", duration_s=2.0)
    env.reset()
    obs, *_ = env.step({a: _hold(env, a) for a in env.agents})
    X = env.mission.fdm.state()
    assert np.array_equal(obs["U5"][Own.NORTH:Own.UP + 1], X[4, S.x:S.h + 1])
    assert env.mission.fdm.time_s == pytest.approx(0.1)
