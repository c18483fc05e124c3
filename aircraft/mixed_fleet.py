"""Fleets of mixed aircraft types, as a composite of one ordinary fleet per type.

A mixed fleet of N aircraft is split into groups, one per type: group k holds the sorted
aircraft indices ``idx_k`` and one ordinary object of that type (an
:class:`~aircraft.analytic_fdm.AnalyticFleet` or a :class:`~aircraft.jsbsim_fdm.JSBSimFleet`
built with ``aircraft=``, an :class:`~aircraft.inner_loop.InnerLoop` with the type's own
:class:`~aircraft.params.AircraftParams` and :class:`~aircraft.inner_loop.InnerLoopGains`, a
:class:`~aircraft.disturbance_kernel.DisturbanceInjector` with the type's own inertia).

* :class:`MixedFleet` implements :class:`aircraft.fdm.FleetFDM`, :class:`~aircraft.fdm.IntervalFDM`
  and :class:`~aircraft.fdm.LinearizableFDM` over its groups;
* :class:`MixedInnerLoop` and :class:`MixedInjector` have the interface of ``InnerLoop`` and
  ``DisturbanceInjector`` as the mission and the FDMs use them;
* :func:`make_flight` builds the three: with one type exactly the ordinary objects, with
  several the composites.

Every fleet array is (N, ...) in aircraft order, gathered from and scattered to the groups by
their index arrays (one numpy operation per group, never a loop over aircraft). The groups
share one clock: every call steps each group by the same number of FDM steps, and ``tick`` /
``time_s`` check that all groups agree. Each group runs its own backend code unchanged, so
an aircraft of a mixed fleet flies bit for bit as it would in a fleet of its own type with
the same rows (``tests/test_mixed_fleet.py``). See docs/aircraft.md, "Mixed fleets: the
composite".

Errors name the aircraft by its number in the whole fleet (1-based) and its type. After an
:class:`~aircraft.fdm.FDMError` (or any exception) inside a group the groups' clocks may differ:
the fleet then reports the failure's clock and must be :meth:`MixedFleet.reset` before it is
stepped again.
"""
from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from aircraft.fdm import FDMError, IntervalRecord, check_interval, make_fdm
from aircraft.state import N_CONTROL, N_STATE

__all__ = ["FleetGroup", "MixedFleet", "MixedInnerLoop", "MixedInjector", "make_flight",
           "available_types", "PER_AIRCRAFT_OPTIONS", "REFUSED_OPTIONS"]

# fdm_options that hold one entry per aircraft: split per group by make_flight
PER_AIRCRAFT_OPTIONS: tuple[str, ...] = ("native_turbulence",)
# fdm_options that fix one type for the whole fleet: refused for a mixed fleet (the types are
# make_flight's ``models``)
REFUSED_OPTIONS: tuple[str, ...] = ("aircraft", "params")

_AIRCRAFT_NUMBER = re.compile(r"\baircraft (\d+)\b")


class FleetGroup(NamedTuple):
    """One type's part of a mixed fleet.

    Attributes
    ----------
    name : str
        The type (the data file's name, lower case: ``"a4"``, ``"t38"``).
    idx : ndarray (n_k,) int
        Its aircraft, sorted 0-based indices into the fleet.
    member : object
        The type's own object for those n_k aircraft (a fleet FDM, an InnerLoop or a
        DisturbanceInjector).
    """

    name: str
    idx: np.ndarray
    member: object


def _groups(groups, what: str) -> tuple[tuple[FleetGroup, ...], int]:
    """Check ``groups`` ((name, idx, member) each) and return them as FleetGroups and N."""
    out = []
    for g in groups:
        name, idx, member = g
        idx = np.array(idx, dtype=np.intp).reshape(-1)
        idx.setflags(write=False)
        if idx.size == 0 or np.any(np.diff(idx) <= 0):
            raise ValueError(f"{what}: group {name!r} has indices {idx.tolist()}; expected a non-empty "
                             "sorted list of distinct aircraft indices")
        if getattr(member, "n", idx.size) != idx.size:
            raise ValueError(f"{what}: group {name!r} has {idx.size} aircraft but its "
                             f"{type(member).__name__} has n = {member.n}")
        out.append(FleetGroup(str(name), idx, member))
    if not out:
        raise ValueError(f"{what}: expected at least one group")
    every = np.sort(np.concatenate([g.idx for g in out]))
    n = int(every.size)
    if not np.array_equal(every, np.arange(n)):
        raise ValueError(f"{what}: the groups' indices {sorted(every.tolist())} are not 0..{n - 1}, "
                         "each once")
    return tuple(out), n


def _relabel(exc: BaseException, g: FleetGroup) -> BaseException:
    """Rename a group's 'aircraft j' (1-based within the group) as the fleet's number, in place."""
    msg = str(exc.args[0]) if exc.args else ""
    m = _AIRCRAFT_NUMBER.search(msg)
    if m is not None and 1 <= int(m.group(1)) <= g.idx.size:
        number = int(g.idx[int(m.group(1)) - 1]) + 1
        exc.args = (msg[:m.start()] + f"aircraft {number} ({g.name})" + msg[m.end():], *exc.args[1:])
    if isinstance(exc, FDMError) and isinstance(exc.aircraft, (int, np.integer)) \
            and 1 <= exc.aircraft <= g.idx.size:
        exc.aircraft = int(g.idx[exc.aircraft - 1]) + 1
    return exc


def _rows(a, n: int, cols: int, name: str, finite: bool = True) -> np.ndarray:
    """``a`` as an (n, cols) float array (a (cols,) row is broadcast), checked finite."""
    out = np.asarray(a, dtype=float)
    if out.shape == (cols,):
        out = np.broadcast_to(out, (n, cols))
    if out.shape != (n, cols):
        raise ValueError(f"{name} must have shape ({n}, {cols}), got {out.shape}")
    if finite and not np.isfinite(out).all():
        i, j = np.argwhere(~np.isfinite(out))[0]
        raise ValueError(f"{name}: aircraft {i + 1} column {j} is {out[i, j]!r}; expected a finite number")
    return out


def _vector(a, n: int, name: str) -> np.ndarray:
    """``a`` (a number or (n,)) as an (n,) float array, checked finite."""
    out = np.asarray(a, dtype=float)
    if out.ndim == 0 or out.shape == (1,):
        out = np.full(n, float(out.reshape(-1)[0]))
    if out.shape != (n,):
        raise ValueError(f"{name} must be a number or have shape ({n},), got {out.shape}")
    if not np.isfinite(out).all():
        i = int(np.argmax(~np.isfinite(out)))
        raise ValueError(f"{name}: aircraft {i + 1} has {out[i]!r}; expected a finite number")
    return out


class _Composite:
    """What the three composites share: the groups, N, gathering and scattering."""

    groups: tuple[FleetGroup, ...]
    n: int

    @property
    def types(self) -> tuple[str, ...]:
        """The type of each aircraft, (N,) names in aircraft order."""
        out = np.empty(self.n, dtype=object)
        for g in self.groups:
            out[g.idx] = g.name
        return tuple(out.tolist())

    @property
    def members(self) -> tuple:
        """The groups' own objects, in group order."""
        return tuple(g.member for g in self.groups)

    def _gather(self, read: Callable) -> np.ndarray:
        """(N, ...) array of ``read(member)`` (n_k, ...) of every group, in aircraft order."""
        first = None
        for g in self.groups:
            part = np.asarray(read(g.member))
            if first is None:
                first = np.empty((self.n, *part.shape[1:]), dtype=part.dtype)
            first[g.idx] = part
        return first

    def _same_groups(self, other, what: str) -> None:
        """Raise ValueError unless ``other`` is a composite over the same groups (names, indices)."""
        og = getattr(other, "groups", None)
        if (not isinstance(other, _Composite) or len(og) != len(self.groups)
                or any(a.name != b.name or not np.array_equal(a.idx, b.idx)
                       for a, b in zip(og, self.groups))):
            mine = [(g.name, g.idx.tolist()) for g in self.groups]
            raise ValueError(f"{what}: expected a mixed inner loop / injector over this fleet's groups "
                             f"{mine} (aircraft.mixed_fleet.make_flight builds the three); got "
                             f"{type(other).__name__}")


def _common(values, what: str):
    """The one value all groups share; ValueError if they differ."""
    values = list(values)
    if any(v != values[0] for v in values[1:]):
        raise ValueError(f"{what} differ between the groups: {values}; expected one value")
    return values[0]


class MixedFleet(_Composite):
    """N aircraft of several types on one clock: one ordinary fleet FDM per type.

    Implements :class:`aircraft.fdm.FleetFDM`, :class:`~aircraft.fdm.IntervalFDM` and
    :class:`~aircraft.fdm.LinearizableFDM`; shapes and units are theirs ((N, 12) states,
    (N, 4) controls, SI and radians), rows in aircraft order.

    Parameters
    ----------
    groups : sequence of (name, idx, fdm)
        Per type: its name, its sorted 0-based aircraft indices (n_k,) and its own fleet FDM
        for n_k aircraft. The indices of all groups are 0..N-1, each once; every fleet has the
        same ``dt_s`` and ``supports_kinematic_disturbance`` (one backend).
    """

    def __init__(self, groups: Sequence[tuple[str, Sequence[int], object]]):
        self.groups, self.n = _groups(groups, "MixedFleet")
        self.dt_s = float(_common((g.member.dt_s for g in self.groups), "MixedFleet dt_s"))
        self._kinematic = bool(_common((bool(getattr(g.member, "supports_kinematic_disturbance", False))
                                        for g in self.groups), "MixedFleet supports_kinematic_disturbance"))
        self._fail_tick: int | None = None  # the clock of a failure inside a group (until reset)
        ticks = [g.member.tick for g in self.groups]
        if len(set(ticks)) > 1:
            raise ValueError(f"MixedFleet: the groups' clocks differ (ticks {ticks}); expected fleets "
                             "on one clock (fresh or reset together)")

    @property
    def supports_kinematic_disturbance(self) -> bool:
        """True if every group's backend takes w1 in the Euler-angle rates (analytic).

        Setting it False sets it on every group (an analytic fleet then takes JSBSim's route,
        w1 as the equivalent body moment).
        """
        return self._kinematic

    @supports_kinematic_disturbance.setter
    def supports_kinematic_disturbance(self, value: bool) -> None:
        for g in self.groups:
            g.member.supports_kinematic_disturbance = bool(value)
        self._kinematic = bool(value)

    @property
    def method(self) -> str:
        """The groups' ``method`` (``"numba"`` or ``"numpy"``) if they share one, else ``"mixed"``."""
        methods = {getattr(g.member, "method", None) for g in self.groups}
        return methods.pop() if len(methods) == 1 else "mixed"

    # -- clock ---------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        """Integer number of FDM steps since the last reset, the same in every group.

        After a failure inside a group (until :meth:`reset`): the failing group's tick.
        """
        if self._fail_tick is not None:
            return self._fail_tick
        ticks = [g.member.tick for g in self.groups]
        t0 = ticks[0]
        for t in ticks:
            if t != t0:
                raise AssertionError(f"MixedFleet: the groups' clocks differ (ticks {ticks}); they must "
                                     "step in lockstep")
        return t0

    @property
    def time_s(self) -> float:
        """Simulation time ``tick * dt_s`` (s)."""
        return self.tick * self.dt_s

    # -- running the groups ----------------------------------------------------------------
    def _usable(self, what: str) -> None:
        if self._fail_tick is not None:
            raise FDMError(f"MixedFleet.{what} after a failure at t = {self.time_s:.3f} s; expected "
                           "reset() first", t_s=self.time_s)

    def _check_clock(self) -> int:
        """The shared tick (AssertionError if the groups' clocks differ)."""
        return self.tick

    def _each(self, call: Callable) -> list:
        """``call(k, group)`` for every group k; errors renamed to the fleet's aircraft numbers.

        Every group is run even after another's FDMError, so the error raised is the earliest
        (then the lowest aircraft number), as a single fleet stepping all aircraft together
        reports it; any other exception is raised at once. After an FDMError, or any
        exception that leaves the groups' clocks apart, the fleet keeps the failure's clock
        until :meth:`reset`.
        """
        out, failures = [], []
        try:
            for k, g in enumerate(self.groups):
                try:
                    out.append(call(k, g))
                except FDMError as exc:
                    failures.append((_relabel(exc, g), g.member.tick))
                    out.append(None)
                except (ValueError, NotImplementedError) as exc:
                    _relabel(exc, g)
                    raise
        except BaseException:
            ticks = [g.member.tick for g in self.groups]
            if len(set(ticks)) > 1:
                self._fail_tick = min(ticks)
            raise
        if failures:
            exc, tick = min(failures, key=lambda f: (np.inf if f[0].t_s is None else f[0].t_s,
                                                      f[0].aircraft or 0))
            self._fail_tick = tick
            raise exc
        return out

    # -- set-up ----------------------------------------------------------------------------
    def reset(self, V_mps, h_m, psi_rad, x_m, y_m, phi_rad=None) -> np.ndarray:
        """Trim every aircraft at its speed, altitude and bank (each group its own type's trim),
        place it, zero the clock.

        Parameters
        ----------
        V_mps, h_m, psi_rad, x_m, y_m : float or (N,) array
            Airspeed (m/s), altitude (m), heading (rad), position north and east (m).
        phi_rad : float or (N,) array, optional
            Bank (rad); nonzero: a steady coordinated turn.

        Returns
        -------
        (N, 4) array: the trim [throttle, elevator, aileron, rudder] (1, rad).

        Raises
        ------
        TrimError
            Naming the aircraft (its fleet number and type) and the condition; the lowest
            failing aircraft number when several fail.
        """
        n = self.n
        args = [_vector(v, n, name) for v, name in ((V_mps, "V_mps"), (h_m, "h_m"), (psi_rad, "psi_rad"),
                                                     (x_m, "x_m"), (y_m, "y_m"))]
        phi = None if phi_rad is None else _vector(phi_rad, n, "phi_rad")
        self._fail_tick = None
        parts = self._each(lambda k, g: g.member.reset(*(a[g.idx] for a in args),
                                                    None if phi is None else phi[g.idx]))
        U = np.empty((n, N_CONTROL))
        for g, part in zip(self.groups, parts):
            U[g.idx] = part
        self._check_clock()
        return U

    def set_wind(self, velocity_mps: np.ndarray, accel_mps2: np.ndarray, gust_rates_rps: np.ndarray,
                 mean_mps: np.ndarray | None = None) -> None:
        """Fly in wind until changed (:meth:`aircraft.fdm.FleetFDM.set_wind`), each group its rows.

        Parameters
        ----------
        velocity_mps, accel_mps2 : (N, 3) array
            Wind (north, east, up) m/s and its rate m/s².
        gust_rates_rps : (N, 3) array
            Rotational gusts [p_g, q_g, r_g] rad/s.
        mean_mps : (N, 3) array, optional
            The steady part of ``velocity_mps`` (m/s).
        """
        n = self.n
        W = _rows(velocity_mps, n, 3, "velocity_mps")
        A = _rows(accel_mps2, n, 3, "accel_mps2")
        R = _rows(gust_rates_rps, n, 3, "gust_rates_rps")
        M = None if mean_mps is None else _rows(mean_mps, n, 3, "mean_mps")
        self._each(lambda k, g: g.member.set_wind(W[g.idx], A[g.idx], R[g.idx],
                                                  None if M is None else M[g.idx]))

    def set_disturbance_moment(self, moment_nm: np.ndarray) -> None:
        """Apply the body-axis moment [L, M, N] (N, 3) N·m until changed.

        Parameters
        ----------
        moment_nm : (N, 3) array
        """
        M = _rows(moment_nm, self.n, 3, "moment_nm")
        self._each(lambda k, g: g.member.set_disturbance_moment(M[g.idx]))

    def set_kinematic_disturbance(self, w1_rps: np.ndarray) -> None:
        """Add w1 (N, 3) rad/s to the Euler-angle rates until changed (analytic groups only:
        JSBSim raises NotImplementedError, see ``supports_kinematic_disturbance``).

        Parameters
        ----------
        w1_rps : (N, 3) array
        """
        w = _rows(w1_rps, self.n, 3, "w1_rps")
        self._each(lambda k, g: g.member.set_kinematic_disturbance(w[g.idx]))

    # -- stepping ----------------------------------------------------------------------------
    def step(self, controls: np.ndarray, n_steps: int = 1) -> None:
        """Hold ``controls`` (N, 4) and advance every group ``n_steps`` FDM steps.

        Parameters
        ----------
        controls : (N, 4) array
            [throttle, elevator, aileron, rudder] (1, rad); checked finite before any group
            moves (a ValueError changes nothing).
        n_steps : int

        Raises
        ------
        FDMError
            A group's divergence, naming the aircraft (fleet number and type) and the time.
        """
        self._usable("step")
        U = _rows(controls, self.n, N_CONTROL, "controls")
        self._each(lambda k, g: g.member.step(U[g.idx], n_steps))

    def fly_interval(self, inner_loop, injector, cmd: np.ndarray, n_control: int,
                     fdm_per_control: int) -> IntervalRecord:
        """Fly ``n_control`` control steps of ``fdm_per_control`` FDM steps with ``cmd`` held
        (:meth:`aircraft.fdm.IntervalFDM.fly_interval`): each group's own ``fly_interval`` with
        its inner loop, its injector and its command rows.

        Parameters
        ----------
        inner_loop : MixedInnerLoop
            Over this fleet's groups (same names and indices), reset.
        injector : MixedInjector
            Over this fleet's groups.
        cmd : (N, 4) array
            [V_cmd m/s, phi_cmd, theta_cmd, psi_cmd rad].
        n_control, fdm_per_control : int >= 1

        Returns
        -------
        IntervalRecord
            The last control step's time (s), the true state (N, 12) at its start and the
            ESO's w1 estimate (N, 3) rad/s after it, merged over the groups.
        """
        self._same_groups(inner_loop, "MixedFleet.fly_interval inner_loop")
        self._same_groups(injector, "MixedFleet.fly_interval injector")
        n_control, fdm_per_control = check_interval(self, inner_loop, injector, n_control, fdm_per_control)
        self._usable("fly_interval")
        cmd = np.asarray(cmd, dtype=float)
        if cmd.shape != (self.n, 4):
            raise ValueError(f"fly_interval cmd must have shape ({self.n}, 4), got {cmd.shape}")
        loops, injectors = inner_loop.members, injector.members
        recs = self._each(lambda k, g: g.member.fly_interval(loops[k], injectors[k], cmd[g.idx], n_control,
                                                             fdm_per_control))
        t_s = recs[0].t_s
        if any(r.t_s != t_s for r in recs):
            raise AssertionError(f"MixedFleet.fly_interval: the groups' last control steps differ in time "
                                 f"({[r.t_s for r in recs]} s)")
        X = np.empty((self.n, N_STATE))
        w1 = np.empty((self.n, 3))
        for g, r in zip(self.groups, recs):
            X[g.idx] = r.X
            w1[g.idx] = r.w1_hat
        self._check_clock()
        return IntervalRecord(t_s, X, w1)

    # -- reads -----------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """Fleet state (N, 12), SI and radians (a fresh array)."""
        return self._gather(lambda m: m.state())

    def angular_accel_rps2(self) -> np.ndarray:
        """Body angular accelerations [p_dot, q_dot, r_dot] of the last step, (N, 3) rad/s²."""
        return self._gather(lambda m: m.angular_accel_rps2())

    def thrust_n(self) -> np.ndarray:
        """Engine thrust along body x, (N,) N."""
        return self._gather(lambda m: m.thrust_n())

    def surfaces_rad(self) -> np.ndarray:
        """Surface positions after the actuators [elevator, aileron, rudder], (N, 3) rad."""
        return self._gather(lambda m: m.surfaces_rad())

    def ground_velocity_mps(self) -> np.ndarray:
        """Velocity over the ground (N, 3) (north, east, up) m/s."""
        return self._gather(lambda m: m.ground_velocity_mps())

    def wind_mps(self) -> np.ndarray:
        """The wind (N, 3) (north, east, up) m/s at the current time, as each backend reports it."""
        return self._gather(lambda m: m.wind_mps())

    def derivative_at(self, X: np.ndarray, controls: np.ndarray, **options) -> np.ndarray:
        """State derivative (N, 12) of the disturbance-free airframes at ``X`` with ``controls``
        held (:meth:`aircraft.fdm.LinearizableFDM.derivative_at`), each group its own type's.

        Parameters
        ----------
        X : (N, 12) array
        controls : (N, 4) array
        **options
            Passed to every group's ``derivative_at`` (JSBSim: ``n_eval``).
        """
        Xa = _rows(X, self.n, N_STATE, "X")
        U = _rows(controls, self.n, N_CONTROL, "controls")
        parts = self._each(lambda k, g: g.member.derivative_at(Xa[g.idx], U[g.idx], **options))
        out = np.empty((self.n, N_STATE))
        for g, part in zip(self.groups, parts):
            out[g.idx] = part
        return out

    def locate(self, i: int) -> tuple[FleetGroup, int]:
        """The group of aircraft ``i`` (0-based) and its row in that group's fleet.

        Parameters
        ----------
        i : int
        """
        for g in self.groups:
            k = int(np.searchsorted(g.idx, i))
            if k < g.idx.size and g.idx[k] == i:
                return g, k
        raise IndexError(f"aircraft index {i!r} is not in 0..{self.n - 1}")

    def exec_instance(self, i: int):
        """The JSBSim FGFDMExec of aircraft ``i`` (0-based; JSBSim groups only).

        Parameters
        ----------
        i : int
        """
        g, k = self.locate(i)
        return g.member.exec_instance(k)


class MixedInnerLoop(_Composite):
    """The inner loop of a mixed fleet: one :class:`~aircraft.inner_loop.InnerLoop` per type,
    each with that type's nominal model and gains.

    Arrays in and out are (N, ...) in aircraft order, as ``InnerLoop``'s.

    Parameters
    ----------
    groups : sequence of (name, idx, InnerLoop)
        Per type: name, sorted 0-based aircraft indices, and its loop for those aircraft; every
        loop has the same ``dt_s``, ``use_eso`` and ``method``.
    """

    def __init__(self, groups: Sequence[tuple[str, Sequence[int], object]]):
        self.groups, self.n = _groups(groups, "MixedInnerLoop")
        self.dt_s = float(_common((g.member.dt_s for g in self.groups), "MixedInnerLoop dt_s"))
        self.use_eso = bool(_common((g.member.use_eso for g in self.groups), "MixedInnerLoop use_eso"))
        self.method = _common((g.member.method for g in self.groups), "MixedInnerLoop method")

    @property
    def params_by_type(self) -> dict:
        """{type: AircraftParams} of the nominal models the loops invert."""
        return {g.name: g.member.params for g in self.groups}

    @property
    def gains_by_type(self) -> dict:
        """{type: InnerLoopGains}."""
        return {g.name: g.member.gains for g in self.groups}

    @property
    def started(self) -> bool:
        """True once a step has run on every group's loop."""
        return all(g.member.started for g in self.groups)

    def mark_started(self) -> None:
        """Record on every group's loop that a step was run outside :meth:`update`."""
        for g in self.groups:
            g.member.mark_started()

    def reset(self, X_meas: np.ndarray, trim_controls: np.ndarray) -> None:
        """Initialise every group's loop at its rows (:meth:`aircraft.inner_loop.InnerLoop.reset`).

        Parameters
        ----------
        X_meas : (N, 12) array
            Measured (trimmed) state.
        trim_controls : (N, 4) array
            Trim [throttle, elevator, aileron, rudder].
        """
        X = _rows(X_meas, self.n, N_STATE, "MixedInnerLoop.reset X_meas", finite=False)
        U = _rows(trim_controls, self.n, N_CONTROL, "MixedInnerLoop.reset trim_controls", finite=False)
        for g in self.groups:
            try:
                g.member.reset(X[g.idx], U[g.idx])
            except ValueError as exc:
                _relabel(exc, g)
                raise

    def update(self, t_s: float, X_meas: np.ndarray, cmd: np.ndarray, check: bool = True,
               terms=None) -> np.ndarray:
        """One control step of every group's loop on its rows.

        Parameters
        ----------
        t_s : float
            Time (s).
        X_meas : (N, 12) array
            Measured state.
        cmd : (N, 4) array
            [V_cmd m/s, phi_cmd, theta_cmd, psi_cmd rad]; psi_cmd NaN = bank only.
        check : bool
            As :meth:`aircraft.inner_loop.InnerLoop.update` (shapes are checked here either way).
        terms : tuple, optional
            Precomputed (N, ...) model terms (:meth:`model_terms`), split per group.

        Returns
        -------
        (N, 4) array: [throttle, elevator, aileron, rudder] (1, rad).
        """
        X = np.asarray(X_meas, dtype=float)
        c = np.asarray(cmd, dtype=float)
        if X.shape != (self.n, N_STATE) or c.shape != (self.n, 4):
            raise ValueError(f"MixedInnerLoop.update X_meas {X.shape}, cmd {c.shape}; expected "
                             f"({self.n}, {N_STATE}) and ({self.n}, 4)")
        out = np.empty((self.n, N_CONTROL))
        for g in self.groups:
            part_terms = None if terms is None else tuple(np.asarray(a)[g.idx] for a in terms)
            try:
                out[g.idx] = g.member.update(t_s, X[g.idx], c[g.idx], check=check, terms=part_terms)
            except ValueError as exc:
                _relabel(exc, g)
                raise
        return out

    def model_terms(self, X: np.ndarray):
        """Nominal model terms of every group's type (:meth:`aircraft.inner_loop.InnerLoop.model_terms`).

        Parameters
        ----------
        X : (N, 12) array
            (Measured) fleet state.

        Returns
        -------
        f (N, 3) rad/s², G (N, 3, 3), D (N,) N, g_xa (N,) m/s², T_min (N,) N, T_max (N,) N.
        """
        Xa = _rows(X, self.n, N_STATE, "MixedInnerLoop.model_terms X", finite=False)
        parts = [g.member.model_terms(Xa[g.idx]) for g in self.groups]
        out = []
        for j in range(6):
            a = np.empty((self.n, *np.shape(parts[0][j])[1:]))
            for g, part in zip(self.groups, parts):
                a[g.idx] = part[j]
            out.append(a)
        return tuple(out)

    @property
    def throttle(self) -> np.ndarray:
        """Throttle sent on the last step, (N,) in [0, 1]."""
        return self._gather(lambda m: m.throttle)

    @property
    def w1_hat(self) -> np.ndarray:
        """ESO estimate of w1, (N, 3) rad/s."""
        return self._gather(lambda m: m.w1_hat)

    @property
    def w2_hat(self) -> np.ndarray:
        """ESO estimate of w2, (N, 3) rad/s²."""
        return self._gather(lambda m: m.w2_hat)

    @property
    def z1(self) -> np.ndarray:
        """ESO attitude estimate, (N, 3) rad."""
        return self._gather(lambda m: m.z1)

    @property
    def z2(self) -> np.ndarray:
        """ESO rate estimate, (N, 3) rad/s."""
        return self._gather(lambda m: m.z2)

    @property
    def chi_V(self) -> np.ndarray:
        """Compensating signal of the speed law, (N,) m/s."""
        return self._gather(lambda m: m.chi_V)

    @property
    def x1d(self) -> np.ndarray:
        """Filtered attitude reference, (N, 3) rad."""
        return self._gather(lambda m: m.x1d)

    @property
    def x2d(self) -> np.ndarray:
        """Virtual rate command, (N, 3) rad/s."""
        return self._gather(lambda m: m.x2d)

    @property
    def V_ref(self) -> np.ndarray:
        """Filtered speed reference, (N,) m/s."""
        return self._gather(lambda m: m.V_ref)

    @property
    def thrust_demand_n(self) -> np.ndarray:
        """Unconstrained and filtered thrust demand [F_T0, F_T], (N, 2) N."""
        return self._gather(lambda m: m.thrust_demand_n)

    @property
    def speed_disturbance_hat(self) -> np.ndarray:
        """Speed observer's estimate of the unmodelled V_dot, (N,) m/s²."""
        return self._gather(lambda m: m.speed_disturbance_hat)

    @property
    def surface_saturated(self) -> np.ndarray:
        """Travel limit active on the last command, (N, 3) bool."""
        return self._gather(lambda m: m.surface_saturated)

    @property
    def surface_rate_limited(self) -> np.ndarray:
        """Rate limit active on the last command, (N, 3) bool."""
        return self._gather(lambda m: m.surface_rate_limited)

    @property
    def saturation_flags(self) -> np.ndarray:
        """All limit flags of the last command, (N, N_FLAGS) bool."""
        return self._gather(lambda m: m.saturation_flags)

    @property
    def thrust_saturated(self) -> np.ndarray:
        """Thrust demand outside [T_min, T_max] on the last step, (N,) bool."""
        return self._gather(lambda m: m.thrust_saturated)


class MixedInjector(_Composite):
    """The Section-4 disturbance injection of a mixed fleet: one
    :class:`~aircraft.disturbance_kernel.DisturbanceInjector` per type, each with that type's
    inertia (the w1 equivalent moment), all with one disturbance configuration.

    Parameters
    ----------
    groups : sequence of (name, idx, DisturbanceInjector)
        Per type: name, sorted 0-based aircraft indices, its injector; every injector has the
        same injection vector (one ``DisturbanceConfig``) and ``method``.
    """

    def __init__(self, groups: Sequence[tuple[str, Sequence[int], object]]):
        self.groups, self.n = _groups(groups, "MixedInjector")
        self.method = _common((g.member.method for g in self.groups), "MixedInjector method")
        v0 = self.groups[0].member.vector
        if any(not np.array_equal(g.member.vector, v0) for g in self.groups[1:]):
            raise ValueError("MixedInjector: the groups' injection vectors differ; expected one "
                             "DisturbanceConfig for the whole fleet")

    @property
    def vector(self) -> np.ndarray:
        """The :data:`aircraft.disturbance.INJECTION` vector every group shares (read-only)."""
        return self.groups[0].member.vector

    @property
    def inertia_by_aircraft_kgm2(self) -> np.ndarray:
        """Each aircraft's inertia tensor of the equivalent moment, (N, 3, 3) kg m²."""
        return self._gather(lambda m: np.broadcast_to(m.inertia_kgm2, (m.n, 3, 3)))

    @property
    def moment_nm(self) -> np.ndarray:
        """The w1 equivalent body moment of the last :meth:`apply`, (N, 3) N·m (a fresh array)."""
        return self._gather(lambda m: m.moment_nm)

    def w1_rps(self, t_s: float) -> float:
        """The Section-4 w1 (rad/s, on each Euler-angle rate) at ``t_s``, the same for every type.

        Parameters
        ----------
        t_s : float
        """
        return self.groups[0].member.w1_rps(t_s)

    def apply(self, t_s: float, X: np.ndarray, check: bool = True) -> np.ndarray:
        """The measured state (N, 12) (a new array); every group's moment updated.

        Parameters
        ----------
        t_s : float
            Time (s).
        X : (N, 12) array
            True state.
        check : bool
            Check the state (each group checks its rows).
        """
        Xa = _rows(X, self.n, N_STATE, "MixedInjector.apply X", finite=False)
        out = np.empty((self.n, N_STATE))
        for g in self.groups:
            try:
                out[g.idx] = g.member.apply(t_s, Xa[g.idx], check=check)
            except ValueError as exc:
                _relabel(exc, g)
                raise
        return out


# ---------------------------------------------------------------------------- the factory
def available_types(kind: str) -> list[str]:
    """The type names a fleet on backend ``kind`` can hold (data-file names, lower case).

    Parameters
    ----------
    kind : {"analytic", "jsbsim"}
        The analytic backend flies every ``data/aircraft`` file; JSBSim the types that also have
        a JSBSim build (:data:`aircraft.jet_types.SUPPORTED_MODELS`).
    """
    from aircraft.params import available_aircraft

    names = available_aircraft()
    if kind == "jsbsim":
        from aircraft.jet_types import SUPPORTED_MODELS

        return [m.lower() for m in SUPPORTED_MODELS if m.lower() in names]
    if kind == "analytic":
        return names
    raise ValueError(f"unknown FDM backend {kind!r}; expected 'analytic' or 'jsbsim'")


def _split_option(name: str, value, idx: np.ndarray, n: int):
    """The part of per-aircraft fdm option ``name`` for the aircraft ``idx``."""
    if name == "native_turbulence" and value is not None:
        seeds = tuple(getattr(value, "seeds", ()))
        if len(seeds) != n:
            raise ValueError(f"native_turbulence has {len(seeds)} seeds; this fleet has {n} aircraft "
                             "(expected one seed per aircraft)")
        return dataclasses.replace(value, seeds=tuple(seeds[i] for i in idx))
    return value


def make_flight(kind: str, models: Sequence[str], dt_s: float, dt_control_s: float, *,
                gains_by_type: Mapping[str, object], use_eso: bool, disturbance, aero_scale,
                origin_rad: tuple[float, float] | None = None, method: str = "numba",
                fdm_factory: Callable | None = None, **fdm_options):
    """The FDM, the inner loop and the injector of a fleet of the types ``models``.

    One distinct type: exactly the objects of a homogeneous fleet, ``make_fdm(kind, N, dt_s,
    aero_scale=..., origin_rad=..., aircraft=type, method=..., **fdm_options)``,
    ``InnerLoop(N, load_aircraft(type), dt_control_s, gains=..., use_eso=..., method=...)`` and
    ``DisturbanceInjector(disturbance, params.inertia_kgm2, N, method=...)``. Several: a
    :class:`MixedFleet`, a :class:`MixedInnerLoop` and a :class:`MixedInjector` whose group k
    is the same three for the aircraft of the k-th type (in order of first appearance).

    Parameters
    ----------
    kind : {"analytic", "jsbsim"}
        The backend (one for the whole fleet).
    models : sequence of str, length N
        The type of each aircraft, a data-file name (``"a4"``, ``"t38"``, ``"f4n"``, ``"f80c"``;
        any case); on JSBSim it is flown as the model of that name (``"T38"``).
    dt_s : float
        FDM step (s).
    dt_control_s : float
        Inner-loop step (s), a whole number of FDM steps.
    gains_by_type : mapping of str to InnerLoopGains
        The gains of every type of ``models`` (keys in any case), e.g. from
        :func:`aircraft.gain_rule.gains_for`.
    use_eso : bool
        The ESO fed back (``InnerLoop(use_eso=)``).
    disturbance : DisturbanceConfig
        The Section-4 disturbances of every aircraft.
    aero_scale : float or dict
        C_act = k C_nom of every plant (one k, or a dict by axis).
    origin_rad : (lat0, lon0), optional
        The shared frame's geodetic origin (rad; JSBSim only).
    method : {"numba", "numpy"}
        Of every FDM, inner loop and injector.
    fdm_factory : callable, optional
        Builds each fleet FDM with :func:`aircraft.fdm.make_fdm`'s arguments (default
        ``make_fdm``; called once per type, ``n`` the type's number of aircraft).
    **fdm_options
        Further options of the backend. Per-aircraft ones (:data:`PER_AIRCRAFT_OPTIONS`:
        ``native_turbulence``, one seed per aircraft) are split per group; ``aircraft`` and
        ``params`` (:data:`REFUSED_OPTIONS`) are refused: the types are ``models``.

    Returns
    -------
    (fdm, inner_loop, injector)

    Raises
    ------
    ValueError
        No aircraft; a type unknown to the backend (the message names it and the available
        ones); a type without gains; a refused option.
    """
    from aircraft.disturbance_kernel import DisturbanceInjector
    from aircraft.inner_loop import InnerLoop
    from aircraft.params import load_aircraft

    if isinstance(models, str):
        raise ValueError(f"make_flight models = {models!r}; expected one type name per aircraft")
    names = [str(m).lower() for m in models]
    if not names:
        raise ValueError("make_flight models is empty; expected one type name per aircraft")
    available = available_types(kind)
    unknown = [m for m, low in zip(models, names) if low not in available]
    if unknown:
        raise ValueError(f"unknown aircraft type {unknown[0]!r} for the {kind} backend; "
                         f"available: {available}")
    gains = {str(k).lower(): v for k, v in gains_by_type.items()}
    types = list(dict.fromkeys(names))  # in order of first appearance
    missing = [t for t in types if t not in gains]
    if missing:
        raise ValueError(f"make_flight gains_by_type has no gains for {missing}; expected InnerLoopGains "
                         f"for every type of the fleet {types}")
    for key in REFUSED_OPTIONS:
        if key in fdm_options:
            raise ValueError(f"make_flight: fdm option {key!r} is refused; the aircraft types come from "
                             "models (one per aircraft)")
    factory = fdm_factory or make_fdm
    n = len(names)
    kind_names = np.array(names)
    built = []
    for t in types:
        idx = np.flatnonzero(kind_names == t) if len(types) > 1 else np.arange(n)
        options = {k: (_split_option(k, v, idx, n) if len(types) > 1 else v) for k, v in fdm_options.items()}
        params = load_aircraft(t)
        fdm = factory(kind, int(idx.size), dt_s, aero_scale=aero_scale, origin_rad=origin_rad, aircraft=t,
                      method=method, **options)
        inner = InnerLoop(int(idx.size), params, dt_control_s, gains=gains[t], use_eso=use_eso, method=method)
        injector = DisturbanceInjector(disturbance, params.inertia_kgm2, int(idx.size), method=method)
        built.append((t, idx, fdm, inner, injector))
    if len(built) == 1:
        _, _, fdm, inner, injector = built[0]
        return fdm, inner, injector
    return (MixedFleet([(t, idx, f) for t, idx, f, _, _ in built]),
            MixedInnerLoop([(t, idx, lp) for t, idx, _, lp, _ in built]),
            MixedInjector([(t, idx, inj) for t, idx, _, _, inj in built]))
