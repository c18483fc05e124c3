"""Faults of a scenario (``[[faults]]``) and the fleet's response to them (``[loss]``).

A scenario may list faults, one table per aircraft, in the array of tables ``[[faults]]``::

    [[faults]]
    aircraft = 4        # 1..N
    t_s = 150.0         # inside the run, 0 < t_s < duration_s
    kind = "lost"       # "lost" (default), "radio" or "engine"

* ``"lost"``: the aircraft stops transmitting and leaves the simulation at ``t_s`` (it is no
  longer recorded, sensed, weighted or flown by the guidance; the replay marks it destroyed).
* ``"radio"``: its radio fails: it sends and receives nothing and keeps flying its last
  commands (the inner loop holds them); it stays in the simulation, an obstacle the others
  can only avoid by their own sensing (``[comms] field_information = "sensed"``).
* ``"engine"``: throttle 0 from ``t_s``; its autopilot glides it wings level on its heading,
  pitching for ``glide_speed_mps``; it reports the failure in its heartbeats, leaves the
  formation and leaves the simulation below ``exit_altitude_m``.

The checks (:func:`parse_faults`, one line naming the file, ``[[faults]][k] key``, the value
and what was expected): each entry is a table of the declared keys, the aircraft is in 1..N,
the time inside the run, at most one fault per aircraft, and at least two aircraft survive
(a formation needs two).

``[loss]`` (:class:`LossParams`) holds every choice of the response: the heartbeats and their
time-out (detection, :mod:`assembly.heartbeat`), the slot rule and the hysteresis of the
re-allocation (:mod:`assembly.reallocation`), the re-forming time, and the glide of an
aircraft whose engine failed (docs/interpretation.md, "Losing an aircraft").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from simbase.schema import ConfigError, FieldError, Section, format_value, param
from simbase.units import DEG_TO_RAD

__all__ = [
    "FAULT_KINDS",
    "SLOT_RULES",
    "FaultEntry",
    "LossParams",
    "parse_faults",
    "check_faults_in_run",
    "check_loss_params",
]

FAULT_KINDS = ("lost", "radio", "engine")
SLOT_RULES = ("remove",)
MIN_SURVIVORS = 2  # a formation needs two aircraft


@dataclass(frozen=True)
class FaultEntry(Section):
    """One ``[[faults]]`` table: which aircraft fails, when and how."""

    aircraft: int = param(doc="the aircraft that fails (1..N)", unit="1", kind="int", lo=1, required=True)
    t_s: float = param(
        doc="time of the fault, inside the run (0 < t_s < duration_s)",
        unit="s",
        kind="float",
        lo=0.0,
        lo_open=True,
        required=True,
    )
    kind: str = param(
        "lost",
        "lost (leaves the simulation), radio (silent, flies its last commands) or engine "
        "(throttle 0, glides away)",
        choices=FAULT_KINDS,
    )


@dataclass(frozen=True)
class LossParams(Section):
    """``[loss]``: how the fleet detects a lost aircraft and forms up without it (choices).

    Detection: every aircraft sends a heartbeat to the ground station every
    ``heartbeat_period_s`` (a whole number of guidance steps), over a link with the
    ``[comms]`` latency and jitter and its own loss probability; the station declares an
    aircraft lost when its newest heartbeat is older than ``heartbeat_timeout_s``, or at the
    first heartbeat reporting an engine failure, and broadcasts the loss by the Section 2.1
    protocol (``[ground_station]``: retransmitted until every survivor has acknowledged).
    Then the survivors re-form (:mod:`assembly.reallocation`).
    """

    heartbeat_period_s: float = param(
        0.5,
        "each aircraft sends a heartbeat to the ground station this often (a whole number of guidance steps)",
        unit="s",
        lo=0.0,
        hi=60.0,
        lo_open=True,
    )
    heartbeat_timeout_s: float = param(
        2.0,
        "the station declares an aircraft lost when its newest heartbeat "
        "is older than this (above heartbeat_period_s + the [comms] largest "
        "delay + one guidance step)",
        unit="s",
        lo=0.0,
        hi=600.0,
        lo_open=True,
    )
    heartbeat_loss_probability: float = param(
        0.0,
        "each heartbeat is lost with this probability (a live "
        "aircraft can then be declared lost: it leaves the formation)",
        unit="1",
        lo=0.0,
        hi=0.99,
    )
    slot_rule: str = param(
        "remove",
        "survivors' slots: remove (each survivor keeps its slot, the lost slots "
        "are removed and the offsets re-centred on the survivors)",
        choices=SLOT_RULES,
    )
    reassign_en_route: bool = param(
        True,
        "re-run the allocation (the [allocation] method, fixed points "
        "honoured) for the survivors still flying to their points",
    )
    reassign_min_gain_m: float = param(
        500.0,
        "hysteresis: the new allocation is taken only if it shortens the "
        "remaining paths (sum, or largest for objective = max) by more than "
        "this ...",
        unit="m",
        lo=0.0,
    )
    reassign_min_gain_fraction: float = param(
        0.05, "... and by more than this fraction of their present length", unit="1", lo=0.0, hi=1.0
    )
    reform_time_s: float = param(
        60.0,
        "in the tight phase the survivors' desired offsets are blended from "
        "the old to the new ones by smoothstep over this time; completion waits "
        "for it",
        unit="s",
        lo=0.0,
        lo_open=True,
    )
    silent_avoidance_s: float = param(
        0.0,
        "with [comms] field_information = communicated: an aircraft declared "
        "lost by heartbeat time-out still repels the others at its dead-reckoned "
        "last position for this long (the station cannot tell a destroyed aircraft "
        "from a silent one; 0: not at all, inf: for ever)",
        unit="s",
        lo=0.0,
        allow_inf=True,
    )
    glide_speed_mps: float | None = param(
        None,
        "engine failure: the speed the glide pitches for",
        unit="m/s",
        kind="float",
        lo=0.0,
        lo_open=True,
        optional=True,
        default_text="[speeds] V_min_mps",
    )
    glide_flight_path_rad: float = param(
        -5.0 * DEG_TO_RAD,
        "engine failure: flight-path angle of the glide at the glide speed (feed-forward)",
        unit="rad",
        file_unit="deg",
        lo=-30.0 * DEG_TO_RAD,
        hi=0.0,
    )
    glide_speed_gain_rad_per_mps: float = param(
        0.01,
        "engine failure: flight-path angle per m/s of speed above the glide speed (pitch for speed)",
        unit="rad/(m/s)",
        lo=0.0,
        hi=1.0,
    )
    glide_flight_path_limit_rad: float = param(
        12.0 * DEG_TO_RAD,
        "engine failure: bound on the glide's commanded flight-path angle",
        unit="rad",
        file_unit="deg",
        lo=0.0,
        hi=30.0 * DEG_TO_RAD,
        lo_open=True,
    )
    exit_altitude_m: float | None = param(
        None,
        "engine failure: the gliding aircraft leaves the simulation below this altitude",
        unit="m",
        kind="float",
        lo=0.0,
        optional=True,
        default_text="the aircraft data's lowest altitude",
    )


def parse_faults(value, n: int, duration_s: float, path: Path | str) -> tuple[FaultEntry, ...]:
    """The ``[[faults]]`` array of a scenario document, checked (module docstring).

    Parameters
    ----------
    value : the parsed TOML value of ``faults`` (a list of tables)
    n : int, number of aircraft
    duration_s : float, the run's simulated time, s
    path : the scenario file (messages)

    Returns
    -------
    tuple of FaultEntry, in file order

    Raises
    ------
    ConfigError
        One line: ``FILE: [[faults]][k] key = value: expected ...``.
    """
    where = f"{path}: [[faults]]"
    if not isinstance(value, list):
        raise ConfigError(
            f"{where} = {format_value(value)}: expected an array of tables [[faults]], each with "
            f"aircraft, t_s and kind"
        )
    keys = ("aircraft", "t_s", "kind")
    out: list[FaultEntry] = []
    for k, table in enumerate(value):
        at = f"{where}[{k}]"
        if not isinstance(table, dict):
            raise ConfigError(f"{at} = {format_value(table)}: expected a table with aircraft, t_s and kind")
        for key in table:
            if key not in keys:
                raise ConfigError(f"{at} {key}: unknown key (expected one of: {', '.join(sorted(keys))})")
        for key in ("aircraft", "t_s"):
            if key not in table:
                raise ConfigError(f"{at} {key}: missing (required)")
        try:
            f = FaultEntry(**table)
        except FieldError as exc:
            raise ConfigError(f"{at} {exc}") from None
        if f.aircraft > n:
            raise ConfigError(f"{at} aircraft = {f.aircraft}: expected an aircraft number in 1..{n}")
        if not f.t_s < duration_s:
            raise ConfigError(
                f"{at} t_s = {format_value(f.t_s)}: expected a time inside the run, in (0, {duration_s:g}) s"
            )
        for j, g in enumerate(out):
            if g.aircraft == f.aircraft:
                raise ConfigError(
                    f"{at} aircraft = {f.aircraft}: expected one fault per aircraft "
                    f"([[faults]][{j}] is aircraft {g.aircraft} too)"
                )
        if n - (len(out) + 1) < MIN_SURVIVORS:
            raise ConfigError(
                f"{at} aircraft = {f.aircraft}: expected at most {n - MIN_SURVIVORS} faults in a "
                f"fleet of {n} (at least {MIN_SURVIVORS} aircraft must survive)"
            )
        out.append(f)
    return tuple(out)


def check_faults_in_run(faults, duration_s: float, path: Path | str) -> None:
    """Every fault inside a run of ``duration_s`` (a command-line duration may be shorter than
    the scenario's); raises ConfigError naming the fault."""
    for k, f in enumerate(faults):
        if not f.t_s < duration_s:
            raise ConfigError(
                f"{path}: [[faults]][{k}] t_s = {format_value(f.t_s)}: expected a time inside the "
                f"run, in (0, {duration_s:g}) s (the run's duration)"
            )


def check_loss_params(loss: LossParams, guidance_dt_s: float, max_delay_s: float, path: Path | str) -> None:
    """``[loss]`` against the rates and the message layer: the heartbeat period a whole number of
    guidance steps, the time-out long enough that a live aircraft on a lossless link is never
    declared lost (above period + largest delay + one guidance step)."""
    k = loss.heartbeat_period_s / guidance_dt_s
    if abs(k - round(k)) > 1e-9 or round(k) < 1:
        raise ConfigError(
            f"{path}: [loss] heartbeat_period_s = {format_value(loss.heartbeat_period_s)}: expected "
            f"a whole number of guidance steps of {guidance_dt_s:g} s"
        )
    need = loss.heartbeat_period_s + max_delay_s + guidance_dt_s
    if not loss.heartbeat_timeout_s > need + 1e-9:
        raise ConfigError(
            f"{path}: [loss] heartbeat_timeout_s = {format_value(loss.heartbeat_timeout_s)}: expected "
            f"a time-out above heartbeat_period_s + [comms] latency_s + jitter_s + one guidance "
            f"step = {need:g} s"
        )
