"""The environment's default reward, from the mission's own measures (docs/laws.md §8).

Per agent and per step (one guidance step, 0.1 s at the default rates), from its ``info``
(:class:`assembly.env.AssemblyEnv`):

    r = - slot_per_km * slot_error_m / 1000           (its tight-slot error, if in the formation)
        - separation_per_pair * loss_of_separation    (others inside the [safety] box this step)
        - collision * collision                       (it collided this step: the episode ends)
        + completion * completed                      (the formation completed this step: it ends)

``slot_error_m`` is |e_i| of :func:`assembly.consensus.formation_error`: the aircraft's
position error against its allocated tight offset, in the track frame about the formation
centre (the completion test's measure, docs/model.md §9.4), from the true states. A
``reward_fn(env, agent, obs, info) -> float`` given to the environment replaces this function.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RewardWeights", "default_reward"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of :func:`default_reward` (module docstring).

    Attributes
    ----------
    slot_per_km : float, 1 / km per step, on the tight-slot error
    separation_per_pair : float, per step and per other aircraft inside the loss-of-separation box
    collision : float, once, to each aircraft of a colliding pair
    completion : float, once, to every agent when the formation completes
    """

    slot_per_km: float = 1.0
    separation_per_pair: float = 1.0
    collision: float = 100.0
    completion: float = 100.0


def default_reward(env, agent: str, obs, info: dict) -> float:
    """The default reward of ``agent`` for the step just taken (module docstring).

    Parameters
    ----------
    env : assembly.env.AssemblyEnv, for its ``reward_weights``
    agent : str, "U1" .. "UN"
    obs : (size,) its observation after the step (not read)
    info : dict, its info after the step (``slot_error_m``, ``loss_of_separation``,
        ``collision``, ``completed``)

    Returns
    -------
    float
    """
    w = env.reward_weights
    r = 0.0
    if info["slot_error_m"] is not None:
        r -= w.slot_per_km * info["slot_error_m"] / 1000.0
    r -= w.separation_per_pair * info["loss_of_separation"]
    if info["collision"]:
        r -= w.collision
    if info["completed"]:
        r += w.completion
    return float(r)
