"""The assembly mission as a multi-agent reinforcement-learning environment (docs/laws.md §8).

:class:`AssemblyEnv` is a PettingZoo ``ParallelEnv`` with one agent per aircraft ("U1" ..
"UN"), on either FDM backend; each agent observes what its onboard law would be handed (its own
state and its inbox, docs/laws.md §2.2-2.3) and acts with the inner loop's four commands
(docs/laws.md §2.5), flown by the ESO-backstepping inner loop for one guidance step.

Modules
-------
parallel
    :class:`AssemblyEnv`: the mission stepped one guidance step per ``step``.
spaces
    The observation layout (:class:`Own`, :class:`Other`, :class:`ObservationLayout`) and the
    action box, with their units; the encoding of an own state and inbox.
rewards
    The default reward from the mission's measures (:func:`default_reward`, :class:`RewardWeights`).
proximity
    The step's closest approaches, collisions and losses of separation.
render
    The plan view of ``render()``.
"""
try:
    from assembly.env.parallel import AssemblyEnv
except ModuleNotFoundError as exc:  # the rl extra is not installed: say how to install it
    if exc.name not in ("pettingzoo", "gymnasium"):
        raise
    raise ModuleNotFoundError(f"assembly.env needs {exc.name}: pip install -e \".[rl]\" (pyproject.toml)",
                              name=exc.name) from exc
from assembly.env.rewards import RewardWeights, default_reward
from assembly.env.spaces import ACTION_NAMES, OTHER_SIZE, OWN_SIZE, ObservationLayout, Other, Own

__all__ = ["AssemblyEnv", "RewardWeights", "default_reward", "ObservationLayout", "Own", "Other",
           "OWN_SIZE", "OTHER_SIZE", "ACTION_NAMES"]
