"""The aircraft's own navigation sensors: the true state, with an optional noise model.

Each aircraft navigates on its own sensors (docs/model.md, "Onboard autonomy"). By default
they are perfect: the navigation state is the true one (the FDM's; in wind the speed over
the ground and the course, :meth:`assembly.mission.Mission._navigation_state`). With
``[navigation]`` noise, every guidance step adds independent zero-mean Gaussian errors to the
position, the speed and the heading that the aircraft's guidance reads and reports in its
messages (white noise, one draw per aircraft, axis and step, from its own seeded stream).
The inner loop keeps its own measurements (the Section-4 rate-sensor disturbance).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aircraft import S
from simbase.schema import Section, param

__all__ = ["NAVIGATION_STREAM", "NavigationParams", "NavigationSensors"]

NAVIGATION_STREAM = 5  # spawn-key word of the navigation sensors' stream under the run's seed


@dataclass(frozen=True)
class NavigationParams(Section):
    """``[navigation]``: the noise of each aircraft's navigation sensors (the defaults: none)."""

    position_noise_m: float = param(0.0, "standard deviation of each position axis (x, y, h), per guidance "
                                    "step", unit="m", lo=0.0, hi=1000.0)
    speed_noise_mps: float = param(0.0, "standard deviation of the speed, per guidance step", unit="m/s",
                                   lo=0.0, hi=20.0)
    heading_noise_rad: float = param(0.0, "standard deviation of the heading, per guidance step", unit="rad",
                                     file_unit="deg", lo=0.0, hi=0.5)

    @property
    def is_perfect(self) -> bool:
        """No noise: the navigation state is the true state."""
        return self.position_noise_m == 0.0 and self.speed_noise_mps == 0.0 and self.heading_noise_rad == 0.0


class NavigationSensors:
    """The noisy navigation state of a fleet (module docstring).

    Parameters
    ----------
    params : NavigationParams
    n : int, number of aircraft
    seed : numpy.random.SeedSequence, the sensors' stream
    """

    _COLUMNS = (int(S.x), int(S.y), int(S.h), int(S.V), int(S.psi))

    def __init__(self, params: NavigationParams, n: int, seed: np.random.SeedSequence):
        self.params = params
        self.n = int(n)
        self._rng = np.random.default_rng(seed)
        p = params
        self._sigma = np.array([p.position_noise_m] * 3 + [p.speed_noise_mps, p.heading_noise_rad])

    def measure(self, X: np.ndarray) -> np.ndarray:
        """(N, 12): ``X`` with this step's errors on x, y, h, V and psi (a new array)."""
        out = np.array(X, dtype=float)
        out[:, self._COLUMNS] += self._rng.standard_normal((self.n, 5)) * self._sigma
        return out
