"""The assembly mission as a PettingZoo ``ParallelEnv``: one agent per aircraft (docs/laws.md §8).

:class:`AssemblyEnv` drives the real :class:`assembly.mission.Mission`, one guidance step per
:meth:`AssemblyEnv.step`, on the code path of ``python -m assembly.run``: the scenario's
``[guidance] law`` is :class:`assembly.onboard.external_law.ExternalLaw` on every aircraft, so
the agents' actions are a user law's commands (docs/laws.md §2.5): the same checks, payloads,
record and inner loop. One cycle:

1. :meth:`Mission.begin_step` at t: faults, ground station, beliefs, topology, field, the
   built-in guidance step (phase machine, coordination tables, path follower) and what each
   aircraft's law is handed (``OwnState``, ``Inbox``): the observations
   (:func:`assembly.env.spaces.encode`) and :meth:`AssemblyEnv.own_state` /
   :meth:`AssemblyEnv.inbox`;
2. ``step(actions)``: each action, clipped or refused (``action_mode``), is its aircraft's
   command; :meth:`Mission.finish_step` records the step and flies it through the
   ESO-backstepping inner loop at the control rate for one guidance interval (0.1 s by
   default, 4 inner-loop and 12 FDM steps); then step 1 at t + dt gives the next observations.

Agents are ``"U1" .. "UN"``. An agent terminates when its aircraft stops flying the agents'
commands (a ``[[faults]]`` loss, radio or engine failure, or a heartbeat time-out that takes a
live aircraft out of the formation: :attr:`assembly.loss.LossResponse.guided`; its commands are
the loss response's from then on); every agent terminates on a collision (a pair closer than
``[safety] collision_radius_m`` during the step, :mod:`assembly.env.proximity`), on the
formation's completion (the phase machine's COMPLETE, docs/model.md §9), on the mission
stopping (the ground station giving up) or on an FDM divergence. Every agent left is
truncated after ``duration_s`` of simulated time (the scenario's duration by default), or after
``max_cycles`` steps if that is set.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np
from pettingzoo import ParallelEnv

from aircraft import FDMError, S
from assembly import consensus
from assembly.env.proximity import step_separation
from assembly.env.rewards import RewardWeights, default_reward
from assembly.env.spaces import (
    ACTION_MODES,
    ObservationLayout,
    action_space,
    checked_action,
    encode,
    observation_space,
)
from assembly.onboard.external_law import EXTERNAL_LAW
from assembly.onboard.law import PAPER_LAW
from assembly.onboard.law_fleet import law_context
from assembly.phases import Phase

__all__ = ["AssemblyEnv"]

_LAW_KEYS = ("guidance.law", "guidance.params")


class AssemblyEnv(ParallelEnv):
    """A PettingZoo parallel environment of the assembly mission (module docstring).

    Parameters
    ----------
    scenario : str, Path or assembly.scenario.Scenario, default "paper"
        A scenario name in ``data/scenarios``, a TOML path, or a loaded scenario; its
        ``[guidance] law`` must be "paper" (the environment's agents are the law).
    fdm : {"analytic", "jsbsim"}
    duration_s : float, optional, s, the episode's simulated time (default: the scenario's)
    seed : int, optional, the mission's seed when :meth:`reset` is given none (default: the
        scenario's ``[scenario] seed``)
    overrides : {dotted key: value}, optional, scenario values to change (as ``run_mission``)
    reward_fn : callable ``(env, agent, obs, info) -> float``, optional, replaces
        :func:`assembly.env.rewards.default_reward`
    reward_weights : RewardWeights, optional, the default reward's weights (default: RewardWeights())
    action_mode : {"clip", "reject"}, out-of-box actions clipped or refused (ValueError)
    max_cycles : int, optional, truncate after this many steps (before ``duration_s``)
    render_mode : {None, "rgb_array"}
    **options
        Other :class:`assembly.mission.MissionOptions` fields (``topology``, ``disturbance``,
        ``eso``, ``method``).

    Attributes
    ----------
    possible_agents, agents : list of str, "U1" .. "UN"; the agents still flying
    mission : assembly.mission.Mission or None, the mission of the episode (after :meth:`reset`)
    context : assembly.onboard.law.LawContext, what a law knows before the flight
    layout : assembly.env.spaces.ObservationLayout
    """

    metadata = {"name": "assembly_v0", "render_modes": ["rgb_array"], "render_fps": 10,
                "is_parallelizable": True}

    def __init__(self, scenario="paper", fdm: str = "analytic", *, duration_s: float | None = None,
                 seed: int | None = None, overrides: Mapping[str, Any] | None = None,
                 reward_fn: Callable | None = None, reward_weights: RewardWeights | None = None,
                 action_mode: str = "clip", max_cycles: int | None = None, render_mode: str | None = None,
                 **options):
        from assembly.mission import MissionOptions
        from assembly.scenario import Scenario, apply_overrides, load_scenario, scenario_from_document

        if overrides and any(k == p or k.startswith(p + ".") for k in overrides for p in _LAW_KEYS):
            raise ValueError("AssemblyEnv overrides: no guidance.law or guidance.params (the agents are "
                             "the law)")
        if isinstance(scenario, Scenario):
            sc = scenario if not overrides else scenario_from_document(
                apply_overrides(scenario.document, overrides), scenario.path)
        else:
            sc = load_scenario(scenario, overrides)
        if sc.guidance.law != PAPER_LAW:
            raise ValueError(f"AssemblyEnv: {sc.path}: [guidance] law = {sc.guidance.law!r}: expected "
                             f"\"paper\" (the agents are the law)")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"AssemblyEnv action_mode = {action_mode!r}; expected one of {ACTION_MODES}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"AssemblyEnv render_mode = {render_mode!r}; expected None or 'rgb_array'")
        # the agents' commands take a user law's path: ExternalLaw on every aircraft. Set on the
        # loaded scenario (not as an override) so that it also combines with [[faults]].
        self.scenario = sc.replace(guidance=sc.guidance.replace(law=EXTERNAL_LAW, params={}))
        self.fdm_kind = fdm
        self.duration_s = sc.duration_s if duration_s is None else float(duration_s)
        self._mission_options = dict(fdm=fdm, duration_s=self.duration_s, plots=False,
                                     topology=options.pop("topology", sc.topology_mode), **options)
        MissionOptions(seed=0, **self._mission_options)  # checked now
        self.default_seed = sc.seed if seed is None else int(seed)
        self.reward_fn = default_reward if reward_fn is None else reward_fn
        self.reward_weights = RewardWeights() if reward_weights is None else reward_weights
        self.action_mode = action_mode
        self.max_cycles = max_cycles
        self.render_mode = render_mode
        n = sc.n
        self.context = law_context(self.scenario)
        self.layout = ObservationLayout(n)
        self.possible_agents = [f"U{i + 1}" for i in range(n)]
        self.agents = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._observation_spaces = {a: observation_space(self.layout) for a in self.possible_agents}
        self._action_spaces = {a: action_space(self.context) for a in self.possible_agents}
        self.mission = None
        self.seed_used: int | None = None
        self._step = None  # the Mission's GuidanceStep under way (its views: the observations)
        self._views = None
        self._obs: dict = {}

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str):
        """The agent's observation Box (the same object every call; :mod:`assembly.env.spaces`).

        Parameters
        ----------
        agent : str
        """
        return self._observation_spaces[agent]

    def action_space(self, agent: str):
        """The agent's action Box (the same object every call; :mod:`assembly.env.spaces`).

        Parameters
        ----------
        agent : str
        """
        return self._action_spaces[agent]

    # ------------------------------------------------------------------ the episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        """A new episode: a new mission, started, and its first observations (t = 0).

        Parameters
        ----------
        seed : int, optional, the mission's seed (``MissionOptions.seed``: every random stream
            of the run); None: the last one given, else ``default_seed``. The same seed gives
            the same episode bit for bit.
        options : dict, optional, not used

        Returns
        -------
        (observations, infos): {agent: (size,) float64}, {agent: dict}
        """
        from assembly.mission import Mission, MissionOptions

        if seed is not None:
            self.seed_used = int(seed)
        elif self.seed_used is None:
            self.seed_used = self.default_seed
        self.close()
        opt = MissionOptions(seed=self.seed_used, **self._mission_options)
        self.mission = m = Mission(self.scenario, opt)
        m.start()
        steps = int(round(self.duration_s * self.scenario.rates.guidance_hz))
        self._limit = steps if self.max_cycles is None else min(steps, int(self.max_cycles))
        self._steps = 0
        self._min_separation = math.inf
        self._stop = ""
        self.agents = list(self.possible_agents)
        X = m.fdm.state()
        self._P = X[:, S.x:S.h + 1].copy()
        self._begin()
        obs, infos, _, _ = self._outcome(self.agents, diverged="")
        return obs, infos

    def step(self, actions: Mapping[str, Any], payloads: Mapping[str, Any] | None = None):
        """Fly one guidance step with every live agent's action.

        Parameters
        ----------
        actions : {agent: 4 numbers [V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd rad]}, one
            per agent in :attr:`agents` (others are ignored)
        payloads : {agent: at most PAYLOAD_SIZE floats}, optional, the laws' payloads
            (docs/laws.md §2.4): sent in the next step's packets, read by the others in
            ``Report.payload``

        Returns
        -------
        (observations, rewards, terminations, truncations, infos), dicts over the agents live
        before the step

        Raises
        ------
        KeyError
            An action is missing for a live agent.
        ValueError
            An action is not 4 numbers, not finite, or (``action_mode = "reject"``) outside the box.
        """
        live = list(self.agents)
        if not live:
            return {}, {}, {}, {}, {}
        missing = [a for a in live if a not in actions]
        if missing:
            raise KeyError(f"AssemblyEnv.step: no action for {', '.join(missing)}")
        cmds = {a: checked_action(actions[a], self._action_spaces[a], self.action_mode, a) for a in live}
        payloads = payloads or {}
        m = self.mission
        for i, law in enumerate(m.laws.laws):
            a = self.possible_agents[i]
            if a in cmds:
                law.set(cmds[a], payloads.get(a))
            else:  # not an agent any more: the loss response flies it (this command is not used)
                law.set(self._idle(i))
        self._P = self._step.X_true[:, S.x:S.h + 1].copy()
        diverged = ""
        try:
            m.finish_step(self._step)
            self._steps += 1
            self._begin()
        except FDMError as exc:
            diverged = f"the FDM diverged: {exc}"
        obs, infos, term, trunc = self._outcome(live, diverged)
        rewards = {a: float(self.reward_fn(self, a, obs[a], infos[a])) for a in live}
        self.agents = [a for a in live if not (term[a] or trunc[a])]
        return obs, rewards, term, trunc, infos

    def own_state(self, agent: str):
        """What the agent's law is handed now: its :class:`assembly.onboard.law.OwnState`.

        Parameters
        ----------
        agent : str
        """
        return self._views[self._index[agent]][0]

    def inbox(self, agent: str):
        """What the agent's law is handed now: its :class:`assembly.onboard.law.Inbox`.

        Parameters
        ----------
        agent : str
        """
        return self._views[self._index[agent]][1]

    def render(self):
        """None, or with ``render_mode = "rgb_array"`` the plan view (H, W, 3) uint8
        (:func:`assembly.env.render.plan_view_rgb`)."""
        if self.render_mode != "rgb_array" or self.mission is None:
            return None
        from assembly.env.render import plan_view_rgb

        return plan_view_rgb(self.mission)

    def close(self):
        """Let the episode's mission go (its FDM instances with it)."""
        self.mission = None
        self._step = None

    # ------------------------------------------------------------------ internals
    def _begin(self) -> None:
        """The first part of the next guidance step: its views (unless the mission stopped)."""
        m = self.mission
        self._step = m.begin_step(m.fdm.time_s)
        if self._step.stop:
            self._stop = (m.loss.failure if m.loss is not None and m.loss.failure else m.ground.detail) or \
                "the mission stopped"
        else:
            self._views = self._step.views

    def _idle(self, i: int) -> np.ndarray:
        """A valid command for an aircraft no agent flies (straight and level at its speed)."""
        own = self._views[i][0]
        c = self.context
        return np.array([min(max(own.V_mps, c.V_min_mps), c.V_max_mps), 0.0,
                         min(max(own.theta_trim_rad, -c.pitch_limit_rad), c.pitch_limit_rad), math.nan])

    def _outcome(self, live: list, diverged: str):
        """Observations, infos, terminations and truncations of ``live`` after a step (or reset)."""
        m = self.mission
        stopped = diverged or self._stop
        X = m.fdm.state() if diverged or self._step.stop else self._step.X_true
        n = m.n
        present = np.ones(n, bool) if m.loss is None else m.loss.present
        guided = np.ones(n, bool) if m.loss is None else m.loss.guided
        P = X[:, S.x:S.h + 1]
        sep = step_separation(self._P, P, present, m.sc.safety)
        nearest = sep.nearest_m()
        if present.sum() > 1:
            self._min_separation = min(self._min_separation, float(nearest[present].min()))
        g = m.guidance
        members = g.members & guided
        slot_err = np.full(n, np.nan)
        if members.sum() > 1:
            f = m.sc.formation
            _, e = consensus.formation_error(X[members], g.tight_offsets_m[members], f.track_point_a_m,
                                             f.track_point_b_m)
            slot_err[members] = np.linalg.norm(e, axis=1)
        completed = g.machine.fleet_phase >= Phase.COMPLETE
        collided = sep.collision.any(axis=1)
        end_all = bool(stopped) or completed or bool(collided.any())
        truncate = self._steps >= self._limit
        if collided.any():
            pairs = np.argwhere(np.triu(sep.collision))
            why_all = "collision " + ", ".join(f"U{p + 1}-U{q + 1}" for p, q in pairs)
        else:
            why_all = "formation completed" if completed else stopped
        phase = g.machine.phase
        fresh = not diverged and not self._step.stop
        obs, infos, term, trunc = {}, {}, {}, {}
        for a in live:
            i = self._index[a]
            if fresh:
                self._obs[a] = encode(*self._views[i], self.layout)
            obs[a] = self._obs[a].copy()
            lost = not bool(guided[i])
            term[a] = lost or end_all
            trunc[a] = truncate and not term[a]
            why = why_all or ("lost" if lost else "duration" if trunc[a] else "")
            infos[a] = {
                "t_s": float(m.fdm.time_s), "phase": int(phase[i]), "phase_name": Phase(int(phase[i])).name,
                "fleet_phase": int(g.machine.fleet_phase), "slot": int(self._views[i][0].slot),
                "slot_error_m": None if math.isnan(slot_err[i]) else float(slot_err[i]),
                "min_separation_m": float(nearest[i]), "episode_min_separation_m": self._min_separation,
                "loss_of_separation": int(sep.loss_of_separation[i].sum()), "collision": bool(collided[i]),
                "completed": bool(completed), "lost": lost, "end": why if (term[a] or trunc[a]) else ""}
        return obs, infos, term, trunc
