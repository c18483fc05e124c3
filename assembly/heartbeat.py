"""Heartbeats to the ground station and the detection of a lost aircraft.

Every aircraft whose radio works sends a heartbeat every ``heartbeat_period_s`` (at the
guidance steps k with k mod m = 0, m = period / guidance step): a message carrying its state
(the (12,) row of :class:`aircraft.state.S`), the send time and a health flag (set from the
moment its engine failed). Each heartbeat is lost with ``heartbeat_loss_probability`` and
otherwise arrives ``latency_s + jitter_s u`` later (u ~ U[0, 1), the ``[comms]`` link model),
at the first guidance step at or after its arrival. Each aircraft's draws come from its own
stream, ``SeedSequence(seed, spawn_key=(3, i))`` (two uniforms per heartbeat: loss, jitter),
so the same seed gives the same heartbeats.

The station keeps, per aircraft, the newest heartbeat delivered (by send time; an older one
arriving later is discarded). It declares aircraft i lost (:meth:`HeartbeatMonitor.update`)

* when the age of that heartbeat, t - t_send, exceeds ``heartbeat_timeout_s`` (the aircraft
  fell silent: "lost" or "radio"), or
* at the first delivered heartbeat that reports an engine failure.

Detection latency (from the fault at t_f to the declaration), with no heartbeat lost and
guidance step dt: the fault takes effect at the first guidance step t_k >= t_f, so a silent
aircraft's last heartbeat was sent in [t_k - period, t_f), and the declaration, at the first
step where its age exceeds the time-out, comes ``timeout - period < latency <= timeout + dt``
after the fault (the time-out exceeds period + the largest delay, so the last heartbeat has
arrived by then). An engine failure is reported by the next heartbeat:
``latency <= period + latency_s + jitter_s + 2 dt``. Lost heartbeats only make a silent
aircraft look silent earlier (a smaller latency, or a false declaration of a live aircraft when
``timeout / period`` consecutive heartbeats are lost). :func:`detection_latency_bound` returns
the upper bounds, which the tests check.

What the station knows of an aircraft (:meth:`HeartbeatMonitor.belief`) is its newest
heartbeat dead-reckoned by its age (:func:`assembly.comms.dead_reckon`).
"""

from __future__ import annotations

import numpy as np

from aircraft import N_STATE
from assembly.comms import dead_reckon

__all__ = ["HEARTBEAT_STREAM", "HeartbeatMonitor", "detection_latency_bound"]

HEARTBEAT_STREAM = 3  # spawn-key word of the heartbeat streams under the run's seed
_TIME_EPS_S = 1e-9  # clock comparisons: 20 steps of 0.1 s count as 2.0 s


def detection_latency_bound(
    kind: str, period_s: float, timeout_s: float, dt_s: float, max_delay_s: float
) -> float:
    """Largest fault-to-declaration time without heartbeat losses (module docstring), s.

    Parameters
    ----------
    kind : "lost", "radio" (silent) or "engine" (reported)
    period_s, timeout_s : the heartbeat period and time-out, s
    dt_s : the guidance step, s
    max_delay_s : the link's largest delay, latency_s + jitter_s, s
    """
    if kind == "engine":
        return period_s + max_delay_s + 2.0 * dt_s
    if kind in ("lost", "radio"):
        return timeout_s + dt_s
    raise ValueError(f"detection_latency_bound kind = {kind!r}; expected 'lost', 'radio' or 'engine'")


class HeartbeatMonitor:
    """The ground station's view of every aircraft's heartbeats (module docstring).

    Parameters
    ----------
    n : int, number of aircraft
    period_s, timeout_s : heartbeat period and time-out, s (period a whole number of guidance steps)
    loss_probability : each heartbeat is lost with this probability
    latency_s, jitter_s : the link's delay latency_s + jitter_s u, s
    dt_s : the guidance step, s
    seed : int, the run's seed (the streams are ``SeedSequence(seed, spawn_key=(3, i))``)
    """

    def __init__(
        self,
        n: int,
        period_s: float,
        timeout_s: float,
        loss_probability: float,
        latency_s: float,
        jitter_s: float,
        dt_s: float,
        seed: int,
    ):
        self.n = int(n)
        self.period_s, self.timeout_s = float(period_s), float(timeout_s)
        self.loss_probability = float(loss_probability)
        self.latency_s, self.jitter_s = float(latency_s), float(jitter_s)
        self.dt_s = float(dt_s)
        every = self.period_s / self.dt_s
        self.every_steps = int(round(every))
        if self.every_steps < 1 or abs(every - self.every_steps) > 1e-9:
            raise ValueError(
                f"HeartbeatMonitor period_s = {period_s!r}; expected a whole number of guidance "
                f"steps of {dt_s!r} s"
            )
        self._rng = [
            np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(HEARTBEAT_STREAM, i)))
            for i in range(self.n)
        ]
        self.sending = np.ones(self.n, dtype=bool)  # the radio works
        self.engine_out = np.zeros(self.n, dtype=bool)  # the heartbeats report an engine failure
        self.declared = np.zeros(self.n, dtype=bool)
        self.declared_t_s = np.full(self.n, np.nan)
        self.last_send_t_s = np.full(self.n, -np.inf)  # newest heartbeat delivered: its send time
        self._last_X = np.full((self.n, N_STATE), np.nan)
        self._last_engine = np.zeros(self.n, dtype=bool)
        self._in_flight: list[
            tuple[float, int, float, np.ndarray, bool]
        ] = []  # (arrival, i, t_send, X, engine)
        self._k = 0
        self.sent = np.zeros(self.n, dtype=np.int64)
        self.lost = np.zeros(self.n, dtype=np.int64)

    def update(self, t_s: float, X: np.ndarray) -> list[tuple[int, str]]:
        """One guidance step: send the due heartbeats, deliver what has arrived, declare.

        Parameters
        ----------
        t_s : float, s, the present time (called every guidance step)
        X : (N, 12) the true states (only the rows of sending aircraft are read)

        Returns
        -------
        list of (aircraft index 0-based, reason) declared lost at this step; reason is
        "silent" (time-out) or "engine" (reported).
        """
        t = float(t_s)
        if self._k % self.every_steps == 0:
            for i in np.flatnonzero(self.sending):
                u_loss, u_jit = self._rng[i].random(2)
                self.sent[i] += 1
                if u_loss < self.loss_probability:
                    self.lost[i] += 1
                    continue
                arrive = t + self.latency_s + self.jitter_s * u_jit
                self._in_flight.append(
                    (arrive, int(i), t, np.array(X[i], dtype=float), bool(self.engine_out[i]))
                )
        self._k += 1
        due = [m for m in self._in_flight if m[0] <= t + _TIME_EPS_S]
        if due:
            self._in_flight = [m for m in self._in_flight if m[0] > t + _TIME_EPS_S]
            for _, i, ts, Xi, eng in due:
                if ts > self.last_send_t_s[i]:
                    self.last_send_t_s[i] = ts
                    self._last_X[i] = Xi
                    self._last_engine[i] = eng
        engine = self._last_engine & ~self.declared
        silent = (
            ~self.declared
            & ~engine
            & np.isfinite(self.last_send_t_s)
            & (t - self.last_send_t_s > self.timeout_s + _TIME_EPS_S)
        )
        out = [(int(i), "engine" if engine[i] else "silent") for i in np.flatnonzero(engine | silent)]
        for i, _ in out:
            self.declared[i] = True
            self.declared_t_s[i] = t
        return out

    def age_s(self, t_s: float) -> np.ndarray:
        """(N,) age of each aircraft's newest delivered heartbeat, s (inf before the first)."""
        return float(t_s) - self.last_send_t_s

    def belief(self, t_s: float, i: int) -> np.ndarray:
        """(12,) what the station knows of aircraft i: its newest heartbeat dead-reckoned by its age
        (NaN before the first heartbeat)."""
        return dead_reckon(self._last_X[i], np.asarray(self.age_s(t_s)[i]))
