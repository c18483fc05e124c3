"""A guidance law whose commands come from outside: the environment's actions (docs/laws.md §8).

``[guidance] law = "assembly.onboard.external_law:ExternalLaw"`` makes every aircraft fly the
commands handed to its :class:`ExternalLaw` instance before each guidance step, so that an
outside driver (a reinforcement-learning policy through :class:`assembly.env.AssemblyEnv`)
takes exactly the path a user law's commands take (:mod:`assembly.onboard.law_fleet`: the
checks of :func:`assembly.onboard.law.command_problem`, the payloads, the record). The driver
reads what the law is handed (``OwnState``, ``Inbox``) from
:meth:`assembly.onboard.law_fleet.LawFleet.observe`, decides, calls :meth:`ExternalLaw.set`
on every aircraft, then lets the mission finish the step.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["EXTERNAL_LAW", "ExternalLaw"]

EXTERNAL_LAW = "assembly.onboard.external_law:ExternalLaw"  # its [guidance] law string


class ExternalLaw:
    """One aircraft's law that flies the commands it was last given (module docstring).

    Parameters
    ----------
    index : int, the aircraft's 0-based index
    n : int, the fleet size
    context : assembly.onboard.law.LawContext
    params : dict, unused (must be empty)
    """

    def __init__(self, index: int, n: int, context, params: dict):
        if params:
            raise ValueError(f"ExternalLaw takes no parameters (got {sorted(params)})")
        self.index, self.n, self.context = int(index), int(n), context
        self._commands: np.ndarray | None = None
        self._payload: list | None = None

    def set(self, commands: Sequence[float], payload: Sequence[float] | None = None) -> None:
        """The commands to fly at the next guidance step, and the payload to send after it.

        Parameters
        ----------
        commands : 4 floats [V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd rad (NaN: bank only)]
        payload : at most ``PAYLOAD_SIZE`` floats, optional (None: no payload)
        """
        self._commands = np.array(commands, dtype=float)
        self._payload = None if payload is None else [float(x) for x in payload]

    def step(self, t_s: float, own, inbox) -> np.ndarray:
        """The commands given by :meth:`set` (each given once: a step without one raises).

        Parameters
        ----------
        t_s : float, s
        own : assembly.onboard.law.OwnState (not read)
        inbox : assembly.onboard.law.Inbox (not read)

        Returns
        -------
        (4,) [V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd rad]
        """
        c, self._commands = self._commands, None
        if c is None:
            raise RuntimeError(f"no commands were set for U{self.index + 1} at t = {t_s:.2f} s")
        return c

    def payload(self) -> list | None:
        """The payload given with the last commands (None: none)."""
        return self._payload
