"""The fleet's message layer: loss, delay, outages and time-outs on every directed link.

Every guidance step (period ``dt_s``) each aircraft j sends its state, the (12,) row of the
fleet array (:class:`aircraft.state.S` columns), to every other aircraft i as a message
timestamped with the send time. The directed link j -> i (the convention of
:mod:`assembly.topology`: row i receives from column j) then

1. drops it if j is silent (a scheduled outage of the sender: nothing is sent) or gone;
2. loses it if the link is down (a scheduled outage of one directed link), by the random
   loss model (Bernoulli, or a Gilbert-Elliott two-state chain per link), or by range;
3. otherwise delays it by ``latency_s + jitter_s * u``, u ~ U[0, 1) (the jitter is a
   non-negative extra queueing delay, so the delay is never below ``latency_s`` and never
   negative); the receiver reads its inbox at its guidance steps, so a message is used at
   the first step at or after its arrival, ``ceil(delay / dt_s)`` steps after it was sent;
4. delivers it, unless a newer message of the same link was delivered before or in the same
   step (an older message never overwrites a newer one: it is counted "late, out of order").

:meth:`Network.exchange` returns what each receiver knows (:class:`NetworkView`): the beliefs
``X_hat[i, j]`` (the newest delivered message of j, dead-reckoned to the present or held as
received, :attr:`CommsParams.stale_policy`; ``X_hat[i, i]`` is i's own true state), the age of
information ``age_s[i, j]`` (present time minus the send time of that message, Kaul, Yates &
Gruteser, "Real-time status: how often should one update?", INFOCOM 2012) and ``heard[i, j]``,
true while that age is at most ``timeout_s``; a link whose age exceeds it drops out of i's view
until a fresh message arrives, and the transitions are reported as events.

Randomness: link j -> i has its own stream, Philox4x64-10 keyed by
``SeedSequence(seed, spawn_key=(i, j))`` (:mod:`assembly.philox`, numpy's ``Philox`` bit for
bit); step k uses block k of the stream, four uniforms ``u[0..3]`` for the random loss, the
Gilbert-Elliott transition, the range loss and the jitter. A link's draws depend only on the
seed, its two aircraft numbers and the step: adding a link or an aircraft never changes
another link's draws, and the same seed gives bit-identical results.

The default :class:`CommsParams` is a perfect network (no loss, no delay, no outage): beliefs
are exactly the true states, and :meth:`Network.exchange` short-circuits to a copy of X.

The consensus terms on beliefs (:func:`laplacian_apply_beliefs` and friends) reduce to
:func:`assembly.consensus.laplacian_apply` when every belief is the true state.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from aircraft import N_STATE, S, check_dt, check_fleet_state
from assembly.consensus import wrap_pi
from assembly.onboard.navigation import velocity, velocity_kernel
from assembly.philox import philox_uniforms, philox_uniforms_kernel, stream_keys
from simbase.schema import FieldError, Section, param

__all__ = [
    "LOSS_MODELS", "STALE_POLICIES", "CommsParams", "range_loss_probability", "velocity", "velocity_kernel",
    "dead_reckon",
    "LinkEvent", "NetworkView", "NetworkStats", "Network", "STATION_NODE", "StationLinks", "step_numpy",
    "step_kernel",
    "effective_adjacency", "belief_differences", "belief_distances", "belief_weighted_sum",
    "laplacian_apply_beliefs",
]

LOSS_MODELS = ("bernoulli", "gilbert_elliott")
STALE_POLICIES = ("extrapolate", "hold")

# Float tolerance when comparing times (outage bounds, time-out ages, delays in steps), so
# that 10 steps of 0.1 s count as 1.0 s.
_TIME_EPS_S = 1e-9
# Tolerance, in steps, when a delay is rounded up to whole guidance steps (0.3 s / 0.1 s = 3 steps).
_STEP_EPS = 1e-9
# exchange() must be called every dt_s: the clock may differ from t_prev + dt_s by this much.
_CLOCK_TOL_S = 1e-6
# uniform draws per link and step (one Philox block): random loss, GE transition, range, jitter
_U_LOSS, _U_GE, _U_RANGE, _U_JITTER = 0, 1, 2, 3
# state columns as plain ints (numba compile-time constants)
_IX, _IY, _IH, _NS = int(S.x), int(S.y), int(S.h), N_STATE
_IV, _IALPHA, _ITHETA, _IPSI = int(S.V), int(S.alpha), int(S.theta), int(S.psi)


# ---------------------------------------------------------------------------- parameters
def _is_real(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float, np.integer, np.floating))


def _check_real(name: str, v, ok, expected: str, allow_inf: bool = False) -> None:
    if not _is_real(v) or math.isnan(v) or (math.isinf(v) and not allow_inf) or not ok(float(v)):
        raise ValueError(f"CommsParams.{name} = {v!r}; expected {expected}")


def _check_aircraft(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"CommsParams.{name}: aircraft {v!r}; expected an aircraft number >= 1")
    return int(v)


def _check_interval(name: str, t0, t1) -> tuple[float, float]:
    if not _is_real(t0) or not math.isfinite(t0):
        raise ValueError(f"CommsParams.{name}: start {t0!r}; expected a finite time in s")
    if not _is_real(t1) or math.isnan(t1) or not float(t1) > float(t0):
        raise ValueError(f"CommsParams.{name}: end {t1!r}; expected a time in s after the start {t0!r} "
                         f"(inf: never ends)")
    return float(t0), float(t1)


def _parse_silent(value):
    return _parse_outages(value, 3)


def _parse_links(value):
    return _parse_outages(value, 4)


def _parse_outages(items, width: int) -> tuple:
    if not isinstance(items, (tuple, list)):
        first = "aircraft" if width == 3 else "from, to"
        raise ValueError(f"a list of [{first}, t_start_s, t_end_s] entries")
    out = []
    for k, e in enumerate(items):
        if not isinstance(e, (tuple, list)) or len(e) != width:
            raise FieldError(f"[{k}]", e, "[aircraft, t_start_s, t_end_s]" if width == 3
                             else "[from, to, t_start_s, t_end_s]")
        try:
            ids = tuple(_check_aircraft("aircraft", v) for v in e[:width - 2])
            if width == 4 and ids[0] == ids[1]:
                raise ValueError("two different aircraft")
            out.append(ids + _check_interval("interval", e[-2], e[-1]))
        except ValueError as exc:
            raise FieldError(f"[{k}]", e, str(exc).split("; expected ")[-1]) from None
    return tuple(out)


@dataclass(frozen=True)
class CommsParams(Section):
    """``[comms]``: the message layer; the defaults are a perfect network.

    Aircraft are numbered 1..N in the outage lists (as in the scenario's G1 edges).

    Gilbert-Elliott (Gilbert, Bell Syst. Tech. J. 39, 1960; Elliott, ibid. 42, 1963): each
    link is a two-state Markov chain, advanced once per guidance step (one message slot):
    good -> bad with probability ``ge_p_good_to_bad``, bad -> good with ``ge_p_bad_to_good``;
    a message is lost with ``ge_loss_good`` in the good state, ``ge_loss_bad`` in the bad
    one. The chain starts in its stationary distribution, pi_bad = p_gb / (p_gb + p_bg), so
    the mean loss is ``pi_good loss_good + pi_bad loss_bad`` at every step. Give either the
    two transition probabilities, or only the mean loss (``loss_probability``, m) and the
    mean burst length (``burst_length_mean``, B, in messages); the latter is Gilbert's
    model (loss_good = 0, loss_bad = 1), where a burst of losses is a sojourn in the bad
    state, geometric with mean 1 / p_bg, so::

        p_bg = 1 / B,    p_gb = p_bg m / (1 - m)     (requires m <= B / (1 + B)).

    Range loss: with the 3-D distance d between the two aircraft at the send time and
    u = (d - range_loss_start_m) / (range_loss_full_m - range_loss_start_m), a message is lost
    by range with probability 0 for u <= 0, 1 for u >= 1 and the smoothstep 3 u^2 - 2 u^3 in
    between (continuous with zero slope at both ends), independently of the random loss.
    """

    loss_model: str = param("bernoulli", "independent losses (bernoulli) or bursts (gilbert_elliott)",
                            choices=LOSS_MODELS)
    loss_probability: float = param(0.0, "per-message loss (Bernoulli); Gilbert-Elliott: the mean loss m",
                                    unit="1", lo=0.0, hi=1.0)
    burst_length_mean: float | None = param(None, "Gilbert-Elliott mean loss-burst length B (with "
                                            "loss_probability)", unit="messages", lo=1.0, optional=True,
                                            default_text="unset")
    ge_p_good_to_bad: float | None = param(None, "Gilbert-Elliott good -> bad transition probability per "
                                           "message", unit="1", lo=0.0, hi=1.0, optional=True,
                                           default_text="unset")
    ge_p_bad_to_good: float | None = param(None, "Gilbert-Elliott bad -> good transition probability per "
                                           "message", unit="1", lo=0.0, hi=1.0, lo_open=True, optional=True,
                                           default_text="unset")
    ge_loss_good: float = param(0.0, "loss probability in the good state", unit="1", lo=0.0, hi=1.0)
    ge_loss_bad: float = param(1.0, "loss probability in the bad state", unit="1", lo=0.0, hi=1.0)
    latency_s: float = param(0.0, "the minimum transmission delay", unit="s", lo=0.0, hi=60.0)
    jitter_s: float = param(0.0, "extra delay, uniform on [0, jitter_s) per message", unit="s", lo=0.0,
                            hi=60.0)
    range_loss_start_m: float = param(math.inf, "no range loss up to this distance (inf: no range loss)",
                                      unit="m", lo=0.0, allow_inf=True)
    range_loss_full_m: float = param(math.inf, "every message lost from this distance on", unit="m", lo=0.0,
                                     allow_inf=True)
    silent_intervals: tuple = param(
        (), "[aircraft, t_start_s, t_end_s] entries: it sends nothing for "
        "t_start <= t < t_end (inf: for ever)", kind="custom", parse=_parse_silent,
        type_text="list of [a, t0, t1]", default_text="none")
    link_outages: tuple = param((), "[from, to, t_start_s, t_end_s] entries: that link loses every message "
                                "in the interval", kind="custom", parse=_parse_links,
                                type_text="list of [a, b, t0, t1]", default_text="none")
    timeout_s: float = param(1.0, "a link is not heard while its newest message is older (inf: never)",
                             unit="s", lo=0.0, lo_open=True, allow_inf=True)
    stale_policy: str = param("extrapolate", "what a receiver uses of an old message: dead reckoning by its "
                              "age (extrapolate) or the message as received (hold)", choices=STALE_POLICIES)
    field_information: str = param(
        "communicated", "what the potential field uses: the positions received "
        "(communicated, as in the paper) or the aircraft's own sensing of every "
        "aircraft within sensing_range_m (sensed)", choices=("communicated", "sensed"))
    sensing_range_m: float = param(
        1800.0, "range of the own sensing (field_information = \"sensed\")", unit="m",
        lo=0.0, lo_open=True)

    def check(self):
        if not self.timeout_s > self.latency_s:
            raise FieldError("timeout_s", self.timeout_s, f"a time-out > latency_s = {self.latency_s:g} s")
        try:
            self._check_gilbert_elliott()
            self._check_range()
        except ValueError as exc:
            msg = str(exc)
            m = re.match(r"CommsParams[.:] ?([a-z_]+)?", msg)
            key = m.group(1) if m and m.group(1) else "loss_model"
            expected = (msg.split("expected ", 1)[1] if "expected " in msg
                        else re.sub(r"^CommsParams[.:]\s*([a-z_]+ = \S+ )?", "", msg))
            raise FieldError(key, getattr(self, key, None), expected) from None

    def _check_gilbert_elliott(self) -> None:
        ge_fields = {"burst_length_mean": self.burst_length_mean, "ge_p_good_to_bad": self.ge_p_good_to_bad,
                     "ge_p_bad_to_good": self.ge_p_bad_to_good}
        if self.loss_model == "bernoulli":
            given = [k for k, v in ge_fields.items() if v is not None]
            if self.ge_loss_good != 0.0 or self.ge_loss_bad != 1.0:
                given += ["ge_loss_good/ge_loss_bad"]
            if given:
                raise ValueError(f"CommsParams.{given[0]} is set with loss_model = 'bernoulli'; "
                                 "expected loss_model = 'gilbert_elliott' for the Gilbert-Elliott parameters")
            return
        chain = self.ge_p_good_to_bad is not None or self.ge_p_bad_to_good is not None
        if chain:
            if self.ge_p_good_to_bad is None or self.ge_p_bad_to_good is None:
                raise ValueError("CommsParams: give both ge_p_good_to_bad and ge_p_bad_to_good "
                                 f"(got {self.ge_p_good_to_bad!r} and {self.ge_p_bad_to_good!r})")
            if self.burst_length_mean is not None or self.loss_probability != 0.0:
                raise ValueError("CommsParams: with the transition probabilities given, leave "
                                 f"loss_probability (= {self.loss_probability!r}) at 0 and burst_length_mean "
                                 f"(= {self.burst_length_mean!r}) unset: the chain gives the mean loss")
            _check_real("ge_p_good_to_bad", self.ge_p_good_to_bad, lambda v: 0.0 <= v <= 1.0,
                        "a probability in [0, 1]")
            _check_real("ge_p_bad_to_good", self.ge_p_bad_to_good, lambda v: 0.0 < v <= 1.0,
                        "a probability in (0, 1] (0 would make the bad state absorbing)")
            return
        if self.burst_length_mean is None:
            raise ValueError("CommsParams: loss_model = 'gilbert_elliott' needs either ge_p_good_to_bad and "
                             "ge_p_bad_to_good, or loss_probability with burst_length_mean")
        _check_real("burst_length_mean", self.burst_length_mean, lambda v: v >= 1.0,
                    "a mean burst length >= 1 message")
        if self.ge_loss_good != 0.0 or self.ge_loss_bad != 1.0:
            raise ValueError("CommsParams: the chain is derived from loss_probability and burst_length_mean "
                             f"for Gilbert's model only (ge_loss_good = 0, ge_loss_bad = 1), got "
                             f"{self.ge_loss_good!r} and {self.ge_loss_bad!r}")
        m, B = float(self.loss_probability), float(self.burst_length_mean)
        if m > B / (1.0 + B):
            raise ValueError(f"CommsParams.loss_probability = {m!r}; expected at most B / (1 + B) = "
                             f"{B / (1.0 + B):.6g} for burst_length_mean B = {B!r} (else p_good_to_bad > 1)")

    def _check_range(self) -> None:
        a, b = self.range_loss_start_m, self.range_loss_full_m
        _check_real("range_loss_start_m", a, lambda v: v >= 0.0, "a distance >= 0 m (inf: no range loss)",
                    allow_inf=True)
        _check_real("range_loss_full_m", b, lambda v: v >= 0.0, "a distance >= 0 m (inf: no range loss)",
                    allow_inf=True)
        if math.isinf(a) != math.isinf(b) or (math.isfinite(a) and not b > a):
            raise ValueError(f"CommsParams.range_loss_full_m = {b!r}; expected a distance > "
                             f"range_loss_start_m = {a!r} m (both inf: no range loss)")

    # -------------------------------------------------------------- derived values
    def gilbert_elliott_chain(self) -> tuple[float, float, float, float]:
        """``(p_good_to_bad, p_bad_to_good, loss_good, loss_bad)``, derived if not given (class docstring)."""
        if self.loss_model != "gilbert_elliott":
            raise ValueError(f"CommsParams.gilbert_elliott_chain: loss_model = {self.loss_model!r}")
        if self.ge_p_good_to_bad is not None:
            return (float(self.ge_p_good_to_bad), float(self.ge_p_bad_to_good),
                    float(self.ge_loss_good), float(self.ge_loss_bad))
        m, B = float(self.loss_probability), float(self.burst_length_mean)
        p_bg = 1.0 / B
        return p_bg * m / (1.0 - m), p_bg, 0.0, 1.0

    @property
    def mean_loss_probability(self) -> float:
        """The stationary per-message random loss (range and outages aside)."""
        if self.loss_model == "bernoulli":
            return float(self.loss_probability)
        p_gb, p_bg, lg, lb = self.gilbert_elliott_chain()
        pi_bad = p_gb / (p_gb + p_bg)
        return (1.0 - pi_bad) * lg + pi_bad * lb

    @property
    def max_delay_s(self) -> float:
        """The largest message delay, latency_s + jitter_s (s)."""
        return float(self.latency_s) + float(self.jitter_s)

    @property
    def is_perfect(self) -> bool:
        """True for a network without loss, delay or outage (beliefs = true states)."""
        return (self.loss_model == "bernoulli" and self.loss_probability == 0.0 and self.latency_s == 0.0
                and self.jitter_s == 0.0 and math.isinf(self.range_loss_start_m)
                and not self.silent_intervals and not self.link_outages
                and self.field_information == "communicated")


def range_loss_probability(distance_m, params: CommsParams) -> np.ndarray:
    """Probability that a message is lost by range at distance ``distance_m`` (any shape, m).

    0 up to ``range_loss_start_m``, 1 from ``range_loss_full_m`` on, the smoothstep
    3 u^2 - 2 u^3 of u = (d - start) / (full - start) in between.
    """
    d = np.asarray(distance_m, dtype=float)
    a, b = float(params.range_loss_start_m), float(params.range_loss_full_m)
    if math.isinf(a):
        return np.zeros_like(d)
    u = np.clip((d - a) / (b - a), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def dead_reckon(X_msg: np.ndarray, age_s: np.ndarray) -> np.ndarray:
    """Extrapolate received states by their age along their velocity vector (dead reckoning).

    Positions advance by ``age * velocity(X_msg)`` (:func:`velocity`); every other field is
    held. Exact for a constant-velocity aircraft in straight flight with beta = 0 (level or
    at a constant climb angle). The network applies the same arithmetic.

    Parameters
    ----------
    X_msg : (..., 12) received states
    age_s : (...) ages (s); NaN entries of X_msg stay NaN

    Returns
    -------
    (..., 12) new array
    """
    out = np.array(X_msg, dtype=float)
    a = np.asarray(age_s, dtype=float)
    out[..., S.x:S.h + 1] = out[..., S.x:S.h + 1] + a[..., None] * velocity(out)
    return out


# ---------------------------------------------------------------------------- results
class LinkEvent(NamedTuple):
    """A change of a link's state, for the mission's event log."""

    t: float  # s
    receiver: int  # aircraft number 1..N (i of the link j -> i)
    sender: int  # aircraft number 1..N (j)
    event: str  # "link_timeout" or "link_restored"
    detail: str  # information age, time-out, how long the link was down


class NetworkView(NamedTuple):
    """What the receivers know after one :meth:`Network.exchange`.

    ``X_hat`` (N, N, 12): row i is what aircraft i believes of every j (the newest
    delivered message of j, extrapolated or held, :attr:`CommsParams.stale_policy`); the
    diagonal is each aircraft's own true state; a link never heard holds NaN, a timed-out
    link its last (extrapolated) message. ``age_s`` (N, N): information age (s) of that
    belief, inf if never heard, 0 on the diagonal. ``heard`` (N, N) bool: the belief is at
    most ``timeout_s`` old (diagonal True; False in the rows of gone aircraft).
    ``events``: tuple of :class:`LinkEvent`, empty unless a link timed out or was restored.

    The perfect network returns read-only arrays (X_hat a broadcast of a copy of X); do not
    write into a view.
    """

    X_hat: np.ndarray
    age_s: np.ndarray
    heard: np.ndarray
    events: tuple


@dataclass(frozen=True)
class NetworkStats:
    """Counters since the start (messages are counted per directed link and step).

    Conservation: ``sent = lost + delivered + late_out_of_order + in_flight + dropped_receiver_gone``.
    """

    steps: int  # exchange() calls
    sent: int  # messages sent (live, not silent sender to live receiver)
    lost: int  # lost_outage + lost_random + lost_range
    lost_outage: int  # lost on a link that was down (link_outages)
    lost_random: int  # lost by the Bernoulli / Gilbert-Elliott model
    lost_range: int  # lost by range (counted only if not lost by the above)
    delivered: int  # messages that arrived and became the receiver's belief (late_stale included)
    late_out_of_order: int  # arrived after (or in the same step as) a newer message of the link: discarded
    late_stale: int  # delivered already older than timeout_s (the link stays timed out)
    in_flight: int  # sent, not lost, not yet arrived
    dropped_receiver_gone: int  # arrived at an aircraft marked gone
    link_timeouts: int  # heard -> not heard transitions
    link_restorations: int  # not heard -> heard again after a time-out
    aoi_mean_s: float  # mean information age over live links with a belief and steps (NaN if none)
    aoi_max_s: float  # largest such age (NaN if none)
    late: int = field(init=False)  # late_out_of_order + late_stale

    def __post_init__(self):
        object.__setattr__(self, "late", self.late_out_of_order + self.late_stale)


# ---------------------------------------------------------------------------- the network
class Network:
    """The message layer of an N-aircraft fleet (module docstring).

    Parameters
    ----------
    params : CommsParams
    n : int >= 2, the number of aircraft
    seed : int >= 0 or numpy.random.SeedSequence, the root of the per-link streams
    dt_s : float > 0, the guidance step: :meth:`exchange` is called every dt_s
    method : ``"numba"`` (default) or ``"numpy"``: the step kernel and Philox implementation
        (the numpy functions are the readable reference; the results are identical, the
        dead-reckoned positions to rounding: libm's cos/sin against numpy's)
    short_circuit : bool, use the perfect network's shortcut when it applies (False: always
        the general path, which gives the same result; for tests)
    """

    def __init__(self, params: CommsParams, n: int, seed, dt_s: float, method: str = "numba",
                 short_circuit: bool = True):
        if not isinstance(params, CommsParams):
            raise ValueError(f"Network params = {params!r}; expected a CommsParams")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f"Network n = {n!r}; expected an integer number of aircraft >= 2")
        if method not in ("numba", "numpy"):
            raise ValueError(f"Network method = {method!r}; expected 'numba' or 'numpy'")
        if isinstance(seed, np.random.SeedSequence):
            seed_seq = seed
        elif not isinstance(seed, bool) and isinstance(seed, (int, np.integer)) and seed >= 0:
            seed_seq = np.random.SeedSequence(int(seed))
        else:
            raise ValueError(f"Network seed = {seed!r}; expected an integer >= 0 or a numpy SeedSequence")
        self.params = params
        self.n = n = int(n)
        self.dt_s = check_dt(dt_s, "Network dt_s")
        for e in params.silent_intervals + params.link_outages:
            if max(e[:-2]) > n:
                raise ValueError(f"CommsParams outage {e!r}: aircraft number above n = {n}")
        self._numba = method == "numba"
        self._uniforms = philox_uniforms_kernel if self._numba else philox_uniforms
        si, lo = params.silent_intervals, params.link_outages
        self._silent_ids = np.array([e[0] - 1 for e in si], dtype=np.int64)
        self._silent_t0 = np.array([e[1] for e in si], dtype=float)
        self._silent_t1 = np.array([e[2] for e in si], dtype=float)
        self._down_send = np.array([e[0] - 1 for e in lo], dtype=np.int64)  # "from" sends
        self._down_recv = np.array([e[1] - 1 for e in lo], dtype=np.int64)  # "to" receives
        self._down_t0 = np.array([e[2] for e in lo], dtype=float)
        self._down_t1 = np.array([e[3] for e in lo], dtype=float)
        self._perfect = bool(short_circuit and params.is_perfect)

        # constants of the step (flags and floats for the kernels)
        max_steps = int(math.ceil(params.max_delay_s / self.dt_s - _STEP_EPS))
        self._H = H = max_steps + 1  # ring length: sends of the last H steps can still be in flight
        ge_on = params.loss_model == "gilbert_elliott"
        ge = params.gilbert_elliott_chain() if ge_on else (0.0, 1.0, 0.0, 0.0)
        range_on = math.isfinite(params.range_loss_start_m)
        self._fp = np.array([*ge, ge[0] / (ge[0] + ge[1]), params.loss_probability,
                             params.range_loss_start_m if range_on else 0.0,
                             params.range_loss_full_m if range_on else 1.0,
                             params.latency_s, params.jitter_s, self.dt_s, params.timeout_s + _TIME_EPS_S])
        self._ip = np.array([ge_on, not ge_on and params.loss_probability > 0.0, range_on,
                             params.jitter_s > 0.0, len(lo) > 0, params.stale_policy == "extrapolate",
                             max_steps, H], dtype=np.int64)
        self._random = bool(self._ip[:4].any())
        self._keys = (stream_keys(seed_seq, [(i, j) for i in range(n) for j in range(n)])
                      if self._random else None)
        self._no_U = np.zeros((n * n, 4))
        self._no_down = np.zeros((n, n), dtype=bool)

        # state
        self._k = 0  # steps done
        self._t_prev: float | None = None
        self._gone = np.zeros(n, dtype=bool)
        self._diag = np.arange(n)
        self._n_links = n * (n - 1)
        self._ge_bad = np.zeros((n, n), dtype=bool)
        self._hist_X = np.zeros((H, n, N_STATE))  # what each aircraft sent at the last H steps
        self._hist_vel = np.zeros((H, n, 3))  # its velocity(), for dead reckoning
        self._hist_t = np.full(H, -np.inf)
        self._due_step = np.full((H, n, n), -1, dtype=np.int64)  # inbox per arrival step: newest send step
        self._due_count = np.zeros((H, n, n), dtype=np.int64)  # and number of messages
        self._held_step = np.full((n, n), -1, dtype=np.int64)  # send step of the belief (-1: none)
        self._held_t = np.full((n, n), -np.inf)  # its send time
        self._recv_X = np.full((n, n, N_STATE), np.nan)
        self._recv_vel = np.full((n, n, 3), np.nan)
        self._heard_prev = np.eye(n, dtype=bool)
        self._ever_heard = np.eye(n, dtype=bool)
        self._down_since = np.full((n, n), np.nan)
        self._counts = np.zeros(len(_COUNTERS), dtype=np.int64)
        self._n_timeouts = 0
        self._n_restored = 0
        self._aoi_sum = 0.0
        self._aoi_count = 0
        self._aoi_max = -np.inf
        # the perfect network's constant outputs
        self._zero_age = np.zeros((n, n))
        self._zero_age.setflags(write=False)
        self._all_heard = np.ones((n, n), dtype=bool)
        self._all_heard.setflags(write=False)
        self._last_X: np.ndarray | None = None
        self._shape = (n, N_STATE)
        self._belief_shape = (n, n, N_STATE)

    # ------------------------------------------------------------------ public
    @property
    def gone(self) -> np.ndarray:
        """(N,) bool, aircraft marked gone (copy)."""
        return self._gone.copy()

    @property
    def steps(self) -> int:
        """Number of :meth:`exchange` calls so far."""
        return self._k

    @property
    def history_steps(self) -> int:
        """H: the sends of the last H steps can still be in flight (1 + the largest delay in steps)."""
        return self._H

    def delivered_send_steps(self) -> np.ndarray | None:
        """(N, N) int64, read-only: the send step of the newest message of link j -> i that receiver i
        holds (``[i, j]``; -1: none yet; steps count from 0 at the first :meth:`exchange`), as of
        the last exchange. None while the perfect network's shortcut is on: then every message of
        a step is delivered in that step."""
        if self._perfect:
            return None
        v = self._held_step.view()
        v.flags.writeable = False
        return v

    def mark_gone(self, i: int) -> None:
        """Aircraft with array index ``i`` (0-based) stops sending and receiving from now on.

        Messages it sent before still arrive; its neighbours see its information age grow
        and time it out after ``timeout_s`` (a ``link_timeout`` event per neighbour). Its own
        row of :class:`NetworkView` is no longer updated (heard False, no events).
        """
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.n:
            raise ValueError(f"Network.mark_gone i = {i!r}; expected an aircraft index in 0..{self.n - 1}")
        if self._perfect:
            self._leave_short_circuit()
        self._gone[int(i)] = True

    def exchange(self, t_s: float, X: np.ndarray) -> NetworkView:
        """Send every aircraft's state, deliver what has arrived, return the receivers' view.

        Parameters
        ----------
        t_s : float, s, the present time; ``t_prev + dt_s`` after the first call
        X : (N, 12) fleet state (:class:`aircraft.state.S` columns), the true states

        Returns
        -------
        NetworkView
        """
        t = self._tick(t_s)
        if self._perfect:
            # beliefs are X itself: a NaN passes as it would without a network, so only the shape is checked
            Xc = np.array(X, dtype=float)
            if Xc.shape != self._shape:
                raise ValueError(f"Network.exchange X has shape {Xc.shape}; expected {self._shape}")
            self._last_X = Xc
            self._k += 1
            self._counts[_C_SENT] += self._n_links
            self._counts[_C_DELIVERED] += self._n_links
            self._aoi_count += self._n_links
            self._aoi_max = 0.0
            X_hat = np.ndarray(self._belief_shape, dtype=float, buffer=Xc, strides=(0,) + Xc.strides)
            X_hat.flags.writeable = False
            return NetworkView(X_hat, self._zero_age, self._all_heard, ())
        X = check_fleet_state(X, "Network.exchange X")
        if X.shape != self._shape:
            raise ValueError(f"Network.exchange X has shape {X.shape}; expected {self._shape}")
        view = self._general_step(t, np.ascontiguousarray(X))
        self._k += 1
        return view

    def stats(self) -> NetworkStats:
        """The counters so far (:class:`NetworkStats`)."""
        c = {name: int(v) for name, v in zip(_COUNTERS, self._counts)}
        has_aoi = self._aoi_count > 0
        return NetworkStats(
            steps=self._k, lost=c["lost_outage"] + c["lost_random"] + c["lost_range"], **c,
            in_flight=int(self._due_count.sum()), link_timeouts=self._n_timeouts,
            link_restorations=self._n_restored,
            aoi_mean_s=float(self._aoi_sum / self._aoi_count) if has_aoi else math.nan,
            aoi_max_s=float(self._aoi_max) if has_aoi else math.nan)

    # ------------------------------------------------------------------ internals
    def _tick(self, t_s) -> float:
        if not _is_real(t_s) or not math.isfinite(t_s):
            raise ValueError(f"Network.exchange t_s = {t_s!r}; expected a finite time in s")
        t = float(t_s)
        if self._t_prev is not None and abs(t - (self._t_prev + self.dt_s)) > _CLOCK_TOL_S:
            raise ValueError(f"Network.exchange t_s = {t!r}; expected the previous time + dt_s = "
                             f"{self._t_prev + self.dt_s!r} s (call it once per guidance step)")
        self._t_prev = t
        return t

    def _leave_short_circuit(self) -> None:
        """Switch to the general path, in the state the perfect network implies after its last step."""
        self._perfect = False
        if self._last_X is None:
            return
        k, d = self._k - 1, self._diag
        vel = velocity(self._last_X)
        self._hist_X[k % self._H] = self._last_X
        self._hist_vel[k % self._H] = vel
        self._hist_t[k % self._H] = self._t_prev
        self._recv_X[:] = self._last_X[None, :, :]
        self._recv_vel[:] = vel[None, :, :]
        self._held_step[:] = k
        self._held_t[:] = self._t_prev
        self._recv_X[d, d] = np.nan
        self._recv_vel[d, d] = np.nan
        self._held_step[d, d] = -1
        self._held_t[d, d] = -np.inf
        self._heard_prev[:] = True
        self._ever_heard[:] = True

    @staticmethod
    def _active(t: float, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        return (t0 <= t + _TIME_EPS_S) & (t + _TIME_EPS_S < t1)

    def _general_step(self, t: float, X: np.ndarray) -> NetworkView:
        k, H = self._k, self._H
        live = ~self._gone
        sending = live
        if self._silent_ids.size:
            sending = live.copy()
            sending[self._silent_ids[self._active(t, self._silent_t0, self._silent_t1)]] = False
        down = self._no_down
        if self._down_recv.size:
            act = self._active(t, self._down_t0, self._down_t1)
            down = np.zeros((self.n, self.n), dtype=bool)
            down[self._down_recv[act], self._down_send[act]] = True
        U = self._uniforms(self._keys, k) if self._random else self._no_U
        slot = k % H
        self._hist_X[slot] = X
        if self._ip[5]:
            self._hist_vel[slot] = velocity_kernel(X) if self._numba else velocity(X)
        self._hist_t[slot] = t
        step = step_kernel if self._numba else step_numpy
        X_hat, age, heard, counts, aoi, changed = step(
            k, t, X, U, live, sending, down, self._fp, self._ip, self._ge_bad, self._hist_X, self._hist_vel,
            self._hist_t, self._due_step, self._due_count, self._held_step, self._held_t, self._recv_X,
            self._recv_vel, self._heard_prev, self._ever_heard)
        self._counts += counts
        if aoi[1] > 0:
            self._aoi_sum += aoi[0]
            self._aoi_count += int(aoi[1])
            self._aoi_max = max(self._aoi_max, aoi[2])
        events = self._events(t, changed, heard, age) if changed.shape[0] else ()
        return NetworkView(X_hat, age, heard, events)

    def _events(self, t: float, changed: np.ndarray, heard: np.ndarray, age: np.ndarray) -> tuple:
        """LinkEvents of the links whose heard state changed: rows (i, j, was heard before)."""
        out = []
        to = self.params.timeout_s
        for i, j, was in changed:
            if heard[i, j]:
                if was:
                    self._n_restored += 1
                    down_s = t - self._down_since[i, j]
                    out.append(LinkEvent(t, int(i) + 1, int(j) + 1, "link_restored",
                                         f"age {age[i, j]:.3f} s, not heard for {down_s:.3f} s"))
            else:
                self._n_timeouts += 1
                self._down_since[i, j] = t
                out.append(LinkEvent(t, int(i) + 1, int(j) + 1, "link_timeout",
                                     f"age {age[i, j]:.3f} s > timeout {to:g} s"))
        return tuple(out)


# ---------------------------------------------------------------------------- the step
# Counters a step returns, in this order (NetworkStats fields).
_COUNTERS = ("sent", "lost_outage", "lost_random", "lost_range", "delivered", "late_out_of_order",
             "late_stale", "dropped_receiver_gone")
_C_SENT, _C_DELIVERED = 0, 4
# float parameters fp: p_gb, p_bg, loss_good, loss_bad, pi_bad, loss_p, r_start, r_full, latency,
#   jitter, dt, timeout + eps; int flags ip: ge_on, bernoulli_on, range_on, jitter_on, has_down,
#   extrapolate, const_steps, H.


def step_numpy(k, t, X, U, live, sending, down, fp, ip, ge_bad, hist_X, hist_vel, hist_t, due_step, due_count,
               held_step, held_t, recv_X, recv_vel, heard_prev, ever_heard):
    """One step of the general network after this step's sends are in the history (numpy reference).

    Decides each message's fate (outage, random loss, range loss, delay), queues it, delivers
    the inbox slot of step k (newest message wins), and builds the view. State arrays are
    updated in place.

    Parameters
    ----------
    k : int, step
    t : float, s
    X : (N, 12) the states sent
    U : (N N, 4) this step's uniforms per link (row i N + j for j -> i)
    live, sending : (N,) bool
    down : (N, N) bool, link j -> i down
    fp, ip : the float and int parameters (see ``_COUNTERS``' comment)
    ge_bad : (N, N) bool, the Gilbert-Elliott state of each link (bad)
    hist_X, hist_vel, hist_t : (H, N, 12), (H, N, 3), (H,)
        What each aircraft sent at the last H steps, its velocity (dead reckoning), the times.
    due_step, due_count : (H, N, N) int64
        Inbox per arrival step: the newest send step and the number of messages.
    held_step, held_t : (N, N)
        Send step (-1: none) and send time of each belief.
    recv_X, recv_vel : (N, N, 12), (N, N, 3), the beliefs' states and velocities
    heard_prev, ever_heard : (N, N) bool, links heard at the last step and ever

    Returns
    -------
    X_hat (N, N, 12), age (N, N), heard (N, N), counts (8,) int64 (``_COUNTERS``), aoi (3,)
    [sum of ages, number, max], changed (M, 3) int64: links (i, j) whose heard state changed and
    whether they had been heard before
    """
    p_gb, p_bg, loss_good, loss_bad, pi_bad, loss_p, r0, r1, latency, jitter, dt, timeout = fp
    ge_on, bern_on, range_on, jitter_on, has_down, extrapolate, const_steps, H = ip
    n = X.shape[0]
    U = U.reshape(n, n, 4)
    d = np.arange(n)
    counts = np.zeros(len(_COUNTERS), dtype=np.int64)
    ok = ~np.eye(n, dtype=bool) & live[:, None] & sending[None, :]
    counts[0] = np.count_nonzero(ok)
    if has_down:
        lost = ok & down
        counts[1] = np.count_nonzero(lost)
        ok = ok & ~lost
    lost = None
    if ge_on:
        u = U[..., _U_GE]
        bad = (u < pi_bad) if k == 0 else np.where(ge_bad, u >= p_bg, u < p_gb)
        ge_bad[...] = bad
        lost = ok & (U[..., _U_LOSS] < np.where(bad, loss_bad, loss_good))
    elif bern_on:
        lost = ok & (U[..., _U_LOSS] < loss_p)
    if lost is not None:
        counts[2] = np.count_nonzero(lost)
        ok = ok & ~lost
    if range_on:
        P = X[:, S.x:S.h + 1]
        D = P[:, None, :] - P[None, :, :]
        dist = np.sqrt(D[..., 0] * D[..., 0] + D[..., 1] * D[..., 1] + D[..., 2] * D[..., 2])
        u = np.clip((dist - r0) / (r1 - r0), 0.0, 1.0)
        lost = ok & (U[..., _U_RANGE] < u * u * (3.0 - 2.0 * u))
        counts[3] = np.count_nonzero(lost)
        ok = ok & ~lost

    # queue: message k of link (i, j) arrives at step k + steps
    ii, jj = np.nonzero(ok)
    if jitter_on:
        steps = np.ceil((latency + jitter * U[ii, jj, _U_JITTER]) / dt - _STEP_EPS).astype(np.int64)
    else:
        steps = np.full(ii.size, const_steps, dtype=np.int64)
    s = (k + steps) % H
    due_step[s, ii, jj] = k  # k is the newest send step there can be
    due_count[s, ii, jj] += 1

    # deliver the inbox of step k
    slot = k % H
    due, count = due_step[slot], due_count[slot]
    counts[7] = count[~live].sum()
    count[~live] = 0
    accept = (due > held_step) & live[:, None]
    ii, jj = np.nonzero(accept)
    src = due[ii, jj] % H
    recv_X[ii, jj] = hist_X[src, jj]
    recv_vel[ii, jj] = hist_vel[src, jj]
    held_step[ii, jj] = due[ii, jj]
    held_t[ii, jj] = hist_t[src]
    counts[4] = ii.size
    counts[5] = count.sum() - ii.size
    counts[6] = np.count_nonzero(t - hist_t[src] > timeout)
    due.fill(-1)
    count.fill(0)

    # the view
    age = t - held_t
    age[d, d] = 0.0
    has = held_step >= 0
    heard = has & (age <= timeout) & live[:, None]
    heard[d, d] = True
    X_hat = recv_X.copy()
    if extrapolate:
        X_hat[..., S.x:S.h + 1] = recv_X[..., S.x:S.h + 1] + np.where(has, age, 0.0)[..., None] * recv_vel
    X_hat[d, d] = X

    # heard changes (gone receivers keep their last state and log nothing), information age
    changed = (heard != heard_prev) & live[:, None]
    ci, cj = np.nonzero(changed)
    out = np.stack([ci, cj, ever_heard[ci, cj]], axis=1).astype(np.int64)
    heard_prev[live] = heard[live]
    ever_heard |= heard_prev
    mask = has & live[:, None] & live[None, :]
    vals = age[mask]
    aoi = np.array([vals.sum(), vals.size, vals.max() if vals.size else -np.inf])
    return X_hat, age, heard, counts, aoi, out


@numba.njit(cache=True)
def step_kernel(k, t, X, U, live, sending, down, fp, ip, ge_bad, hist_X, hist_vel, hist_t, due_step,
                due_count, held_step, held_t, recv_X, recv_vel, heard_prev, ever_heard):
    """numba fast path of :func:`step_numpy`: the same results bit for bit from the same inputs."""
    p_gb, p_bg, loss_good, loss_bad, pi_bad, loss_p = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    r0, r1, latency, jitter, dt, timeout = fp[6], fp[7], fp[8], fp[9], fp[10], fp[11]
    ge_on, bern_on, range_on, jitter_on = ip[0] != 0, ip[1] != 0, ip[2] != 0, ip[3] != 0
    has_down, extrapolate, const_steps, H = ip[4] != 0, ip[5] != 0, ip[6], ip[7]
    n = X.shape[0]
    counts = np.zeros(8, dtype=np.int64)
    slot = k % H
    # send
    for i in range(n):
        for j in range(n):
            m = i * n + j
            bad = False
            if ge_on:
                u = U[m, _U_GE]
                if k == 0:
                    bad = u < pi_bad
                elif ge_bad[i, j]:
                    bad = u >= p_bg
                else:
                    bad = u < p_gb
                ge_bad[i, j] = bad
            if i == j or not live[i] or not sending[j]:
                continue
            counts[0] += 1
            if has_down and down[i, j]:
                counts[1] += 1
                continue
            if ge_on:
                if U[m, _U_LOSS] < (loss_bad if bad else loss_good):
                    counts[2] += 1
                    continue
            elif bern_on and U[m, _U_LOSS] < loss_p:
                counts[2] += 1
                continue
            if range_on:
                dx = X[i, _IX] - X[j, _IX]
                dy = X[i, _IY] - X[j, _IY]
                dh = X[i, _IH] - X[j, _IH]
                u = (np.sqrt(dx * dx + dy * dy + dh * dh) - r0) / (r1 - r0)
                u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
                if U[m, _U_RANGE] < u * u * (3.0 - 2.0 * u):
                    counts[3] += 1
                    continue
            steps = const_steps
            if jitter_on:
                steps = np.int64(np.ceil((latency + jitter * U[m, _U_JITTER]) / dt - _STEP_EPS))
            s = (k + steps) % H
            due_step[s, i, j] = k
            due_count[s, i, j] += 1
    # deliver, view
    X_hat = np.empty((n, n, _NS))
    age = np.empty((n, n))
    heard = np.empty((n, n), dtype=np.bool_)
    changed = np.empty((n * n, 3), dtype=np.int64)
    n_changed = 0
    aoi_sum, aoi_n, aoi_max = 0.0, 0, -np.inf
    for i in range(n):
        for j in range(n):
            c = due_count[slot, i, j]
            if not live[i]:
                counts[7] += c
            elif c > 0:
                src = due_step[slot, i, j]
                if src > held_step[i, j]:
                    r = src % H
                    for q in range(_NS):
                        recv_X[i, j, q] = hist_X[r, j, q]
                    for q in range(3):
                        recv_vel[i, j, q] = hist_vel[r, j, q]
                    held_step[i, j] = src
                    held_t[i, j] = hist_t[r]
                    counts[4] += 1
                    counts[5] += c - 1
                    if t - hist_t[r] > timeout:
                        counts[6] += 1
                else:
                    counts[5] += c
            due_step[slot, i, j] = -1
            due_count[slot, i, j] = 0
            if i == j:
                age[i, j] = 0.0
                heard[i, j] = True
                for q in range(_NS):
                    X_hat[i, j, q] = X[i, q]
                continue
            has = held_step[i, j] >= 0
            a = t - held_t[i, j]
            age[i, j] = a
            h = has and a <= timeout and live[i]
            heard[i, j] = h
            for q in range(_NS):
                X_hat[i, j, q] = recv_X[i, j, q]
            if extrapolate:
                ea = a if has else 0.0
                for q in range(3):
                    X_hat[i, j, _IX + q] = recv_X[i, j, _IX + q] + ea * recv_vel[i, j, q]
            if live[i]:
                if h != heard_prev[i, j]:
                    changed[n_changed, 0] = i
                    changed[n_changed, 1] = j
                    changed[n_changed, 2] = 1 if ever_heard[i, j] else 0
                    n_changed += 1
                heard_prev[i, j] = h
                if h:
                    ever_heard[i, j] = True
                if has and live[j]:
                    aoi_sum += a
                    aoi_n += 1
                    if a > aoi_max:
                        aoi_max = a
    aoi = np.array([aoi_sum, float(aoi_n), aoi_max])
    return X_hat, age, heard, counts, aoi, changed[:n_changed].copy()


# ---------------------------------------------------------------------------- consensus on beliefs
STATION_NODE = 2 ** 31 - 1  # the ground station's node number in the stream keys


class StationLinks:
    """The ground station's links on the message layer (``[ground_station] link = "comms"``).

    The station is node :data:`STATION_NODE` (no aircraft has that number). Link
    ``("down", i)`` carries its commands to aircraft i, link ``("up", i)`` aircraft i's
    acknowledgements. Each has its own stream, Philox4x64-10 keyed by
    ``SeedSequence(seed, spawn_key=(STATION_NODE, i))`` (down) or ``(i, STATION_NODE)`` (up),
    disjoint from the aircraft links' keys and independent of the fleet size; message
    m of a link uses block m. A message is lost by the [comms] loss model (Bernoulli, or the
    link's own Gilbert-Elliott chain: its first state drawn from the stationary law, then one
    transition per message, ``u[1]``; the loss ``u[0]``), independently by the station's
    own ``extra_loss_probability`` (``u[2]``), and an acknowledgement is not sent while its
    aircraft is silent (``silent_intervals``); otherwise it arrives ``latency_s + jitter_s
    u[3]`` after it was sent. Range loss and link outages (between aircraft) do not apply.

    Parameters
    ----------
    params : CommsParams
    n : int, number of aircraft
    seed : int >= 0 or numpy.random.SeedSequence (the mission's message-layer seed)
    extra_loss_probability : float in [0, 1), the station's own loss (the paper's Section 2.1)
    """

    def __init__(self, params: CommsParams, n: int, seed, extra_loss_probability: float = 0.0):
        if not isinstance(params, CommsParams):
            raise ValueError(f"StationLinks params = {params!r}; expected a CommsParams")
        seed_seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
        self.params = params
        self.n = n = int(n)
        self.extra_loss_probability = float(extra_loss_probability)
        g = STATION_NODE
        self._keys = stream_keys(seed_seq, [(g, i) for i in range(n)] + [(i, g) for i in range(n)])
        self._count = np.zeros(2 * n, dtype=np.int64)
        self._bad = np.zeros(2 * n, dtype=bool)
        self._ge = params.gilbert_elliott_chain() if params.loss_model == "gilbert_elliott" else None
        self._silent = [(e[0] - 1, float(e[1]), float(e[2])) for e in params.silent_intervals]

    def send(self, direction: str, i: int, t_s: float) -> float | None:
        """One message on link ``(direction, i)`` sent at ``t_s``: its arrival time (s), or None if lost."""
        if direction not in ("down", "up"):
            raise ValueError(f"StationLinks.send direction = {direction!r}; expected 'down' or 'up'")
        i = int(i)
        if direction == "up" and any(a == i and t0 <= t_s < t1 for a, t0, t1 in self._silent):
            return None
        m = i if direction == "down" else self.n + i
        k = int(self._count[m])
        u = philox_uniforms(self._keys[m:m + 1], k)[0]
        self._count[m] += 1
        p = self.params
        if self._ge is None:
            lost = u[0] < p.loss_probability
        else:  # as the aircraft links: the first state from the stationary law, then a transition per message
            p_gb, p_bg, lg, lb = self._ge
            if k == 0:
                self._bad[m] = u[1] < p_gb / (p_gb + p_bg)
            else:
                self._bad[m] = (u[1] >= p_bg) if self._bad[m] else (u[1] < p_gb)
            lost = u[0] < (lb if self._bad[m] else lg)
        if lost or u[2] < self.extra_loss_probability:
            return None
        return float(t_s) + p.latency_s + p.jitter_s * float(u[3])


def effective_adjacency(A: np.ndarray, heard: np.ndarray) -> np.ndarray:
    """``A`` with the links i does not hear removed: ``where(heard, A, 0)``, zero diagonal (N, N)."""
    Ae = np.where(np.asarray(heard, dtype=bool), np.asarray(A, dtype=float), 0.0)
    np.fill_diagonal(Ae, 0.0)
    return Ae


def belief_differences(X_hat: np.ndarray, column: int, angle: bool = False) -> np.ndarray:
    """``D[i, j] = z_i - zhat_ij`` (N, N) for one state column: own true value minus belief of j.

    ``sum_j A[i, j] D[i, j]`` is the i-th consensus term on beliefs. ``angle=True`` wraps the
    difference to [-pi, pi) (:func:`assembly.consensus.wrap_pi`), for psi and phi.
    """
    Z = np.asarray(X_hat)[:, :, int(column)]
    d = np.diagonal(Z)[:, None] - Z
    return wrap_pi(d) if angle else d


def belief_distances(X_hat: np.ndarray) -> np.ndarray:
    """``z[i, j] = |p_i - phat_ij|`` (N, N), m: the 3-D distance from i to where i believes j is.

    The arithmetic of :func:`assembly.topology.pairwise_distances`, so for the perfect
    network's view it returns exactly ``pairwise_distances(X[:, x:h + 1])``; pass it as the
    ``distances_m`` of :func:`assembly.topology.adjacency` or the potential field. NaN where
    i never heard j.
    """
    P = np.asarray(X_hat, dtype=float)[:, :, S.x:S.h + 1]
    own = np.diagonal(P).T  # (N, 3): each aircraft's own true position
    d = own[:, None, :] - P
    return np.sqrt(np.einsum("ijk,ijk->ij", d, d))


def _is_row_broadcast(z_hat: np.ndarray) -> bool:
    """True when every row of z_hat is the same memory (the perfect network's broadcast view)."""
    return z_hat.ndim >= 2 and z_hat.strides[0] == 0


def belief_weighted_sum(A: np.ndarray, z_hat: np.ndarray, heard: np.ndarray | None = None) -> np.ndarray:
    """``sum_j A[i, j] zhat_ij``, the beliefs' version of ``A @ z`` (N,) or (N, k).

    Parameters
    ----------
    A : (N, N) adjacency, ``A[i, j]`` the weight with which i uses j
    z_hat : (N, N) or (N, N, k), ``z_hat[i, j]`` i's belief of j's value
    heard : (N, N) bool, optional: links not heard count with weight 0 (their NaN too)

    Notes
    -----
    When ``z_hat`` is a row broadcast (``z_hat[i, j] = z[j]`` as the same memory, what the
    perfect network returns) and every link is heard, this is ``A @ z`` itself, the
    arithmetic of :func:`assembly.consensus.laplacian_apply`.
    """
    A = np.asarray(A, dtype=float)
    z_hat = np.asarray(z_hat, dtype=float)
    if _is_row_broadcast(z_hat) and (heard is None or np.all(heard)):
        return A @ z_hat[0]
    if heard is not None:
        A = np.where(heard, A, 0.0)
        mask = np.asarray(heard, dtype=bool)
        z_hat = np.where(mask if z_hat.ndim == 2 else mask[:, :, None], z_hat, 0.0)
    if z_hat.ndim == 2:
        return np.einsum("ij,ij->i", A, z_hat)
    return np.einsum("ij,ijk->ik", A, z_hat)


def laplacian_apply_beliefs(A: np.ndarray, z_own: np.ndarray, z_hat: np.ndarray,
                            heard: np.ndarray | None = None) -> np.ndarray:
    """``sum_j A[i, j] (z_i - zhat_ij)`` for every i: the consensus term on beliefs.

    Parameters
    ----------
    A : (N, N) adjacency (a diagonal term cancels when ``z_hat[i, i] = z_own[i]``, as in a
        :class:`NetworkView`)
    z_own : (N,) or (N, k), each aircraft's own value z_i
    z_hat : (N, N) or (N, N, k), ``z_hat[i, j]`` i's belief of z_j
    heard : (N, N) bool, optional: links not heard are dropped (weight 0)

    Returns
    -------
    Same shape as ``z_own``. With ``z_hat[i, j] = z[j]`` it equals
    :func:`assembly.consensus.laplacian_apply` ``(A, z)``: bit for bit for a row broadcast
    (the perfect network's view), to rounding otherwise (same terms, numpy's summation
    order of a row instead of the BLAS product's).
    """
    A = np.asarray(A, dtype=float)
    z_own = np.asarray(z_own, dtype=float)
    z_hat = np.asarray(z_hat, dtype=float)
    if _is_row_broadcast(z_hat) and (heard is None or np.all(heard)):
        return _deg(A, z_own) - A @ z_hat[0]  # laplacian_apply's arithmetic when z_own = z_hat[0]
    Ae = A if heard is None else np.where(heard, A, 0.0)
    return _deg(Ae, z_own) - belief_weighted_sum(Ae, z_hat, heard)


def _deg(A: np.ndarray, z: np.ndarray) -> np.ndarray:
    deg = A.sum(axis=1)
    return deg * z if z.ndim == 1 else deg[:, None] * z
