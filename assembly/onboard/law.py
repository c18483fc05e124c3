"""Bring your own guidance: the interface of one aircraft's guidance law (docs/laws.md).

``[guidance] law = "package.module:Class"`` (or ``"path/to/file.py:Class"``) replaces the
project's phase laws (docs/model.md §9) by a law of the user's. Every aircraft gets its own
instance, which decides on its own navigation state and what it has received, never on the
fleet's true state (the onboard boundary, docs/model.md §13):

``Class(index, n, context, params)``
    ``index`` the aircraft's 0-based index (U1 is 0), ``n`` the fleet size, ``context`` the
    :class:`LawContext` (formation, speed bounds, rates, limits), ``params`` a copy of the
    ``[guidance.params]`` table (a dict of TOML values).
``law.step(t_s, own, inbox) -> commands``
    called once per guidance step (10 Hz by default) with the shared clock ``t_s`` (s), the
    :class:`OwnState` and the :class:`Inbox`; returns the four inner-loop commands
    ``[V_cmd m/s, phi_cmd rad, theta_cmd rad, psi_cmd rad]`` (any sequence of 4 numbers, e.g.
    :class:`Commands`). The instance may keep state between steps.
``law.payload() -> sequence of at most PAYLOAD_SIZE floats`` (optional)
    called after each ``step``: a small message of the law's own, sent in the aircraft's next
    state packet and read by the others in ``Report.payload``.
``Class.project_avoidance = True`` (optional class attribute, default False)
    the scenario's ``[avoidance]`` layers stay in the run (the ground station's strategic plan,
    whose transit layers reach the law in ``OwnState.path_flight_path_rad``); by default a user
    law flies without them (``assembly.onboard.paper_law.LayeredLaw`` sets it).

The commands, as the inner loop takes them (``aircraft.inner_loop``, docs/model.md §3, §4):

* ``V_cmd`` (m/s): the speed, filtered by a 2nd-order reference filter; must lie in
  ``[V_min, V_max]`` of ``[speeds]`` (:attr:`LawContext.V_min_mps`, ``V_max_mps``);
* ``phi_cmd`` (rad): a bank command; must lie within ``[inner_loop] bank_limit``
  (:attr:`LawContext.bank_limit_rad`). The inner loop banks ``phi_ref = clip(phi_cmd +
  K_psi_phi wrap(psi_cmd - psi), +-bank_limit)``;
* ``theta_cmd`` (rad): the pitch reference (level flight: about the trim pitch
  :attr:`OwnState.theta_trim_rad`; the flight-path angle is ``theta - alpha``); must lie
  within ``+-PITCH_LIMIT_RAD``;
* ``psi_cmd`` (rad): the heading to hold by banking, any finite angle (wrapped), or NaN for
  no heading hold (bank command only).

Any other NaN, an infinity, the wrong number of values, a value outside these bounds, or an
exception raised by the law ends the run with status "failed" and a one-line reason naming
the aircraft, the time and what was wrong (:class:`LawError`); every output is still written.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, Sequence, runtime_checkable

import numpy as np

__all__ = ["Law", "LawContext", "OwnState", "Report", "Inbox", "Commands", "LawError", "PAPER_LAW",
           "PITCH_LIMIT_RAD", "PAYLOAD_SIZE", "command_problem"]

PAPER_LAW = "paper"  # [guidance] law: the project's built-in laws (docs/model.md §9)
PITCH_LIMIT_RAD = math.radians(20.0)  # |theta_cmd| bound of a user law: trim pitch + a 10 deg flight path
PAYLOAD_SIZE = 4  # floats of a law's own message (Report.payload)


@dataclass(frozen=True)
class LawContext:
    """What every aircraft's law knows before the flight (a subset of the scenario, SI units).

    Attributes
    ----------
    n : int, the fleet size
    guidance_dt_s, control_dt_s, fdm_dt_s : float, s, the periods of the guidance step (the
        law's), the inner loop and the FDM (``[rates]``: 10, 40 and 120 Hz by default)
    V_min_mps, V_max_mps : float, m/s, the bounds of ``V_cmd`` (``[speeds]``)
    bank_limit_rad : float, rad, the bound of ``|phi_cmd|`` (``[inner_loop] bank_limit``)
    pitch_limit_rad : float, rad, the bound of ``|theta_cmd|`` (:data:`PITCH_LIMIT_RAD`)
    formation_heading_rad : float, rad, from north towards east (``[formation] heading``)
    reference_point_m : (3,) m, M0 [north, east, up]
    track_point_a_m, track_point_b_m : (3,) m, the track A -> B of the tight phase
    loose_offsets_m, tight_offsets_m : (N, 3) m, per POINT (slot): (forward, right, up) in the
        formation frame (docs/model.md §9.3)
    assembly_points_m : (N, 3) m, per point: M_k [north, east, up] (Section 3.3)
    compression_time_s : float, s, the loose -> tight compression time (docs/model.md §9.4)
    collision_radius_m : float, m, ``[safety] collision_radius_m``
    comm_radius_m : float, m, R_c of ``[topology]``
    payload_size : int, :data:`PAYLOAD_SIZE`
    scenario : assembly.scenario.Scenario, the whole scenario (read-only), for anything else
    """

    n: int
    guidance_dt_s: float
    control_dt_s: float
    fdm_dt_s: float
    V_min_mps: float
    V_max_mps: float
    bank_limit_rad: float
    pitch_limit_rad: float
    formation_heading_rad: float
    reference_point_m: np.ndarray
    track_point_a_m: np.ndarray
    track_point_b_m: np.ndarray
    loose_offsets_m: np.ndarray
    tight_offsets_m: np.ndarray
    assembly_points_m: np.ndarray
    compression_time_s: float
    collision_radius_m: float
    comm_radius_m: float
    payload_size: int
    scenario: Any


class OwnState(NamedTuple):
    """One aircraft's own navigation state at a guidance step (its sensors; SI, radians).

    In wind ``V_mps`` is the speed over the ground and ``psi_rad`` the course (docs/model.md
    §13: the laws guide over the ground; the commands are turned back into airspeed and
    heading before the inner loop).

    Attributes
    ----------
    index : int, 0-based aircraft index (U1 is 0)
    t_s : float, s, the shared clock
    position_m : (3,) m, [north, east, up]
    velocity_mps : (3,) m/s, [north, east, up]: V cos(gamma) along psi, V sin(gamma) up
    V_mps : float, m/s, speed
    psi_rad : float, rad, heading from north towards east (not wrapped)
    gamma_rad : float, rad, flight-path angle theta - alpha
    phi_rad, theta_rad : float, rad, bank and pitch
    alpha_rad, beta_rad : float, rad, angle of attack and sideslip
    rates_rps : (3,) rad/s, body rates [p, q, r]
    state : (12,) the whole navigation state in ``aircraft.S`` order
    phase : int, its phase (``assembly.phases.Phase``: 0 STANDBY, 1 POINT_ASSEMBLY, 2 HOLDING,
        3 ACCOMPANYING, 4 TIGHT, 5 COMPLETE), from the project's phase machine (docs/model.md §9)
    slot : int, the 0-based point the ground station allocated it (-1 before the assignment
        reached it); its offsets are ``context.loose_offsets_m[slot]``, ``tight_offsets_m[slot]``
    assembly_point_m : (3,) m, its allocated point (NaN before the assignment)
    remaining_m : float, m, the remaining length of its allocated Dubins path (NaN before)
    path_bank_rad, path_heading_rad, path_flight_path_rad : float, rad, the path follower's
        commands for that path and its straight continuation along the formation heading
        (docs/model.md §8.5; NaN before the assignment)
    arrival_s : float, s, when it arrived at its point (NaN: not yet)
    tight_start_s : float, s, its compression start (NaN before TIGHT)
    theta_trim_rad : float, rad, its trimmed pitch at the start (the built-in laws' theta_i0)
    field_mps : (3,) m/s, the potential field's repulsion on it [north, east, up] (Section 3.2),
        formed onboard from the positions it was told by the aircraft it weighs
        (:attr:`Inbox.weights`), as the built-in laws add it (docs/model.md §9); NaN after a
        fault (the loss response's own field is not handed over)
    """

    index: int
    t_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    V_mps: float
    psi_rad: float
    gamma_rad: float
    phi_rad: float
    theta_rad: float
    alpha_rad: float
    beta_rad: float
    rates_rps: np.ndarray
    state: np.ndarray
    phase: int
    slot: int
    assembly_point_m: np.ndarray
    remaining_m: float
    path_bank_rad: float
    path_heading_rad: float
    path_flight_path_rad: float
    arrival_s: float
    tight_start_s: float
    theta_trim_rad: float
    field_mps: np.ndarray


class Report(NamedTuple):
    """The newest entry of another aircraft in the coordination table this one holds.

    Written by that aircraft (its own state and phase, ``assembly.onboard.coordination``)
    and received directly or relayed; NaN fields where nothing was heard.

    Attributes
    ----------
    aircraft : int, 0-based index of the aircraft reported on
    stamp_s : float, s, when it wrote the entry (-inf: no entry yet)
    age_s : float, s, ``t_s - stamp_s`` (inf: no entry yet); at least the link's latency
    position_m : (3,) m, its position [north, east, up] at ``stamp_s``
    velocity_mps : (3,) m/s, its velocity then (for dead reckoning: ``position_m + age_s
        velocity_mps``, :meth:`dead_reckoned_m`)
    speed_mps : float, m/s
    phase : int, its phase (-1: no entry yet)
    arrival_s : float, s, when it arrived at its point (NaN: not yet, or not known)
    remaining_m : float, m, its remaining Dubins path length
    tight_start_s : float, s, its compression start (NaN: not yet)
    payload : (PAYLOAD_SIZE,) its law's last payload (NaN: none)
    payload_age_s : float, s, the payload's age (inf: none; at least one guidance step)
    """

    aircraft: int
    stamp_s: float
    age_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    speed_mps: float
    phase: int
    arrival_s: float
    remaining_m: float
    tight_start_s: float
    payload: np.ndarray
    payload_age_s: float

    def dead_reckoned_m(self) -> np.ndarray:
        """(3,) m: the reported position carried forward along the reported velocity by its age."""
        if not self.age_s > 0.0 or not math.isfinite(self.age_s):
            return self.position_m.copy()
        return self.position_m + self.age_s * self.velocity_mps


class Inbox(NamedTuple):
    """What one aircraft has received, at a guidance step.

    Attributes
    ----------
    t_s : float, s, the shared clock
    reports : dict {aircraft index: Report}, every other aircraft it has heard of (an entry
        or a payload); empty before the first messages (the coordination table is sent once
        the paths are allocated, about 2.6 s into the paper scenario; the payloads from the
        first step)
    entries : (N, COORD.size) its whole coordination table (``assembly.onboard.coordination``,
        row k: what it knows of aircraft k, its own row included), a copy
    ages_s : (N,) s, the age of every entry (``coordination.entry_ages``)
    states : (N, 12) the newest state packet it holds of every aircraft in ``aircraft.S`` order
        (its own row: its own state; over a perfect network every row is the sender's state
        now; before the first packet of a link, its own state)
    heard : (N,) bool, the links that carry information (True for itself; all True over a
        perfect network)
    weights : (N,) the weights a_ij of the variable topology it formed from what it was told
        (Section 3.1, docs/model.md §6: 0 for the aircraft it does not use)
    assignment : (N,) int, the ground station's assignment as it received it: the 0-based point
        of every aircraft (all -1 before the message reached it)
    """

    t_s: float
    reports: dict
    entries: np.ndarray
    ages_s: np.ndarray
    states: np.ndarray
    heard: np.ndarray
    weights: np.ndarray
    assignment: np.ndarray


class Commands(NamedTuple):
    """The four inner-loop commands a law returns (a plain sequence of 4 numbers does as well)."""

    V_cmd_mps: float
    phi_cmd_rad: float
    theta_cmd_rad: float
    psi_cmd_rad: float


@runtime_checkable
class Law(Protocol):
    """One aircraft's guidance law (module docstring; docs/laws.md).

    Constructed as ``Class(index, n, context, params)``; ``step`` is called once per guidance
    step; ``payload`` is optional.
    """

    def step(self, t_s: float, own: OwnState, inbox: Inbox) -> Sequence[float]:
        """The inner-loop commands of this guidance step.

        Parameters
        ----------
        t_s : float, s, the shared clock
        own : OwnState, the aircraft's own navigation state
        inbox : Inbox, what it has received

        Returns
        -------
        [V_cmd (m/s), phi_cmd (rad), theta_cmd (rad), psi_cmd (rad, NaN: bank only)]
        """
        ...  # pragma: no cover


class LawError(RuntimeError):
    """A user law failed at a guidance step: it raised, or returned unusable commands.

    Parameters
    ----------
    law : str, the ``[guidance] law`` string
    aircraft : int, 1-based aircraft number
    t_s : float, s
    what : str, one line: what was wrong
    """

    def __init__(self, law: str, aircraft: int, t_s: float, what: str):
        self.law, self.aircraft, self.t_s, self.what = law, int(aircraft), float(t_s), what
        super().__init__(f"guidance law {law}: U{self.aircraft} at t = {self.t_s:.2f} s: {what}")


def _num(x: float) -> str:
    return f"{x:.6g}"


def command_problem(cmd, V_min: float, V_max: float, bank_limit: float,
                    pitch_limit: float = PITCH_LIMIT_RAD) -> tuple[np.ndarray | None, str]:
    """Check one law's commands against the inner loop's contract (module docstring).

    Parameters
    ----------
    cmd : object, what ``step`` returned
    V_min, V_max : float, m/s, the speed bounds
    bank_limit : float, rad, the bound of ``|phi_cmd|``
    pitch_limit : float, rad, the bound of ``|theta_cmd|``

    Returns
    -------
    (commands (4,) float or None, "" or one line saying what is wrong)
    """
    want = "expected 4 numbers [V_cmd, phi_cmd, theta_cmd, psi_cmd]"
    try:
        c = np.array(cmd, dtype=float)
    except (TypeError, ValueError):
        return None, f"returned {repr(cmd)[:60]}: {want}"
    if c.shape != (4,):
        return None, f"returned {c.size} values (shape {c.shape}): {want}"
    V, phi, theta, psi = c.tolist()
    if not math.isfinite(V) or not V_min <= V <= V_max:
        return None, f"V_cmd = {_num(V)} m/s: expected a speed in [V_min, V_max] = [{V_min:g}, {V_max:g}] m/s"
    if not math.isfinite(phi) or abs(phi) > bank_limit:
        return None, (f"phi_cmd = {_num(phi)} rad ({_num(math.degrees(phi))} deg): expected a bank within "
                      f"+-{math.degrees(bank_limit):g} deg ([inner_loop] bank_limit)")
    if not math.isfinite(theta) or abs(theta) > pitch_limit:
        return None, (f"theta_cmd = {_num(theta)} rad ({_num(math.degrees(theta))} deg): expected a pitch "
                      f"within +-{math.degrees(pitch_limit):g} deg")
    if math.isinf(psi):
        return None, f"psi_cmd = {_num(psi)}: expected a finite heading (rad) or NaN (bank only)"
    return c, ""

