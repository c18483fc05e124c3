"""Crafted encounters: scenarios whose planned paths meet in space and time (docs/results.md "Safe
assembly").

Each encounter is built backwards from its assembly points so that the planned Dubins paths
are known in closed form, and the aircraft reach the conflict point at the same time:

* ``crossing`` at an angle theta (``head-on`` is theta = 180 deg): two aircraft mirrored about
  the formation's axis (north). Aircraft 1 starts west of the axis on heading +theta/2 and is
  given the east point, aircraft 2 the mirror image. Each planned path is a straight line
  through the crossing point C on the axis, then a turn of theta/2 at the planning radius
  R = V^2 / (g tan(bank_limit)) onto the formation heading, ending at its point. The mirror
  makes both path lengths equal, so the time-coordinated speeds are equal and both aircraft
  are at C at the same moment.
* ``overtaking``: two aircraft in trail on the axis at the same altitude; the one behind is
  given the front point and flies faster under the time-coordinated arrival law, so it
  overtakes the other on the same line.
* ``convergence3``: the crossing pair at theta plus a third aircraft flying straight up the
  axis through C, its point placed so that its path is as long as the pair's: all three are at
  C at the same moment.
* ``turning``: a crossing during a turn. Aircraft 1 flies straight on heading -theta, then a
  starboard turn of theta at the planning radius onto the formation heading, ending at its point;
  C is the middle of the turn, where it heads -theta/2. Aircraft 2 flies straight up the axis
  through C to a point as far beyond C as aircraft 1's (R theta / 2): both paths are as long, so
  both are at C at the same moment, aircraft 1 banked and crossing at theta/2.

Every aircraft starts ``approach_m`` before the conflict point, at the same altitude and
speed, with the ground station's link lossless (so that every aircraft starts its path at the
same step). The run ends ``after_s`` after the nominal conflict time: these scenarios test the
encounter, not the tight formation. :func:`encounter` returns a scenario file's text.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simbase.schema import Section, param

__all__ = ["KINDS", "EncounterParams", "encounter", "encounter_geometry"]

KINDS = ("crossing", "head_on", "overtaking", "convergence3", "turning")
G0 = 9.80665


@dataclass(frozen=True)
class EncounterParams(Section):
    """The geometry of a crafted encounter (every value a choice of the test, documented here)."""

    speed_mps: float = param(150.0, "start and planning speed of every aircraft", unit="m/s", lo=130.0,
                             hi=170.0)
    altitude_m: float = param(3000.0, "the common altitude", unit="m", lo=2000.0, hi=4000.0)
    bank_limit_rad: float = param(math.radians(30.0), "the Dubins planning bank limit (the paper scenario's)",
                                  unit="rad", file_unit="deg", lo=0.0, hi=math.radians(60.0), lo_open=True)
    approach_m: float = param(8000.0, "path length from the start to the conflict point", unit="m", lo=1000.0)
    margin_m: float = param(1500.0, "crossing: lateral distance of the final turn's start beyond the axis",
                            unit="m", lo=0.0)
    trail_path_m: float = param(
        12000.0, "overtaking: the leader's path length (the overtaker's is longer by "
        "the head start and the spacing, within the speed envelope's ratio)", unit="m",
        lo=1000.0)
    trail_gap_m: float = param(1500.0, "overtaking: the leader's head start", unit="m", lo=0.0)
    trail_spacing_m: float = param(1500.0, "overtaking: spacing of the front and rear points", unit="m",
                                   lo=0.0)
    V_min_mps: float = param(130.0, "the speed envelope (the paper's Table 2)", unit="m/s", lo=0.0)
    V_max_mps: float = param(170.0, "the speed envelope (the paper's Table 2)", unit="m/s", lo=0.0)
    after_s: float = param(60.0, "the run continues this long after the nominal conflict time", unit="s",
                           lo=0.0)


def _turn_radius(p: EncounterParams) -> float:
    return p.speed_mps ** 2 / (G0 * math.tan(p.bank_limit_rad))


def _mirror_pair(theta_rad: float, p: EncounterParams):
    """Start, heading and point of the west aircraft of a mirrored crossing; C at the origin."""
    psi = 0.5 * theta_rad
    R = _turn_radius(p)
    s = R * (1.0 - math.cos(psi)) + p.margin_m  # the point's distance from the axis
    point = np.array([0.0, s])
    arc_start = np.array([-R * math.sin(psi), s - R * (1.0 - math.cos(psi))])
    u = np.array([math.cos(psi), math.sin(psi)])
    straight_after = arc_start[1] / math.sin(psi)
    crossing = arc_start - straight_after * u
    point, arc_start = point - crossing, arc_start - crossing  # put C at the origin
    start = -p.approach_m * u
    after = straight_after + R * psi  # path length from C to the point
    return start, psi, point, after


def encounter_geometry(kind: str, angle_rad: float | None = None, p: EncounterParams = EncounterParams()):
    """Starts, headings and assigned points of an encounter, with its conflict point at the origin.

    Returns
    -------
    starts (N, 2) m, headings (N,) rad, points (N, 2) m (row i: aircraft i's point),
    t_conflict_s (the nominal time at the conflict point at the planning speed)
    """
    if kind == "head_on":
        kind, angle_rad = "crossing", math.pi
    if kind in ("crossing", "convergence3"):
        if angle_rad is None or not 0.0 < angle_rad <= math.pi:
            raise ValueError(f"encounter {kind}: angle = {angle_rad!r}; expected 0 < angle <= 180 deg")
        start, psi, point, after = _mirror_pair(angle_rad, p)
        mirror = np.array([1.0, -1.0])
        starts = [start, start * mirror]
        headings = [psi, -psi]
        points = [point, point * mirror]
        if kind == "convergence3":
            starts.insert(1, np.array([-p.approach_m, 0.0]))
            headings.insert(1, 0.0)
            points.insert(1, np.array([after, 0.0]))
        return np.array(starts), np.array(headings), np.array(points), p.approach_m / p.speed_mps
    if kind == "turning":
        if angle_rad is None or not 0.0 < angle_rad <= math.pi:
            raise ValueError(f"encounter turning: angle = {angle_rad!r}; expected 0 < angle <= 180 deg")
        R = _turn_radius(p)
        half = 0.5 * angle_rad * R  # the arc from C to the turn's end
        straight = p.approach_m - half
        if straight <= 0.0:
            raise ValueError(f"encounter turning: approach_m = {p.approach_m:g} m; expected more than half "
                             f"the turn, {half:.0f} m")
        # a starboard turn's centre is R to the right of the heading; C (heading -angle/2) at the origin
        centre = R * np.array([math.sin(0.5 * angle_rad), math.cos(0.5 * angle_rad)])
        arc_start = centre + R * np.array([-math.sin(angle_rad), -math.cos(angle_rad)])
        arc_end = centre + np.array([0.0, -R])
        u = np.array([math.cos(angle_rad), -math.sin(angle_rad)])
        starts = np.array([arc_start - straight * u, [-p.approach_m, 0.0]])
        points = np.array([arc_end, [half, 0.0]])
        return starts, np.array([-angle_rad, 0.0]), points, p.approach_m / p.speed_mps
    if kind == "overtaking":
        L2 = p.trail_path_m
        L1 = L2 + p.trail_gap_m + p.trail_spacing_m
        if L1 / L2 >= p.V_max_mps / p.V_min_mps:
            raise ValueError(f"encounter overtaking: path lengths {L1:.0f} and {L2:.0f} m; expected a ratio "
                             f"below V_max / V_min = {p.V_max_mps / p.V_min_mps:.3f} (a longer trail_path_m)")
        starts = np.array([[-L2 - p.trail_gap_m, 0.0], [-L2, 0.0]])
        points = np.array([[p.trail_spacing_m, 0.0], [0.0, 0.0]])  # the one behind gets the front point
        # the time-coordinated arrival (assembly.consensus.coordinated_arrival_speed) at V_plan
        T = max(L1 / p.V_max_mps, min(L1 / p.speed_mps, L2 / p.V_min_mps))
        return starts, np.zeros(2), points, p.trail_gap_m / (L1 / T - L2 / T)
    raise ValueError(f"encounter kind = {kind!r}; expected one of {', '.join(KINDS)}")


def _fmt(v) -> str:
    return "[" + ", ".join(f"{float(x):.3f}" for x in v) + "]"


def encounter(kind: str, angle_deg: float | None = None, method: str = "layered",
              p: EncounterParams = EncounterParams()) -> str:
    """A scenario file (TOML text) for a crafted encounter under ``[avoidance] method``.

    Parameters
    ----------
    kind : one of :data:`KINDS`
    angle_deg : crossing angle theta, deg (``crossing`` and ``convergence3``; ``turning``: the turn)
    method : "paper" or "layered"
    p : EncounterParams
    """
    angle = None if angle_deg is None else math.radians(float(angle_deg))
    starts, headings, points, t_c = encounter_geometry(kind, angle, p)
    n = len(starts)
    # the points, west to east then back to front, and who gets which
    order = np.lexsort((points[:, 0], points[:, 1]))
    slot_of = np.empty(n, dtype=int)
    slot_of[order] = np.arange(n)
    centre = points.mean(axis=0)
    loose = [[points[k, 0] - centre[0], points[k, 1] - centre[1], 0.0] for k in order]
    tight = [[-300.0 * abs(k - (n - 1) / 2.0), 1000.0 * (k - (n - 1) / 2.0), 0.0] for k in range(n)]
    if kind == "overtaking":
        tight = [[1000.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        tight = [tight[k] for k in order]
    h = p.altitude_m
    label = kind if angle_deg is None else f"{kind} {float(angle_deg):g} deg"
    duration = math.ceil(t_c + p.after_s)
    lines = [
        "# A crafted encounter (python -m assembly.scenario encounter; assembly.scenario.encounters)",
        "[scenario]",
        f'name = "encounter_{kind}{"" if angle_deg is None else f"_{float(angle_deg):g}"}_{method}"',
        f'description = "{label}: planned paths meet in space and time; avoidance {method}"',
        f"duration_s = {duration:.1f}",
        "seed = 1",
        "",
        "[aircraft]",
        "position_m = [" + ", ".join(_fmt([s[0], s[1], h]) for s in starts) + "]",
        "yaw_deg = " + _fmt([math.degrees(a) for a in headings]),
        "speed_mps = " + _fmt([p.speed_mps] * n),
        "",
        "[speeds]",
        f"V_min_mps = {p.V_min_mps:.3f}",
        f"V_max_mps = {p.V_max_mps:.3f}",
        "",
        "[ground_station]",
        "loss_probability = 0.0",
        "",
        "[formation]",
        f"reference_point_m = {_fmt([centre[0], centre[1], h])}",
        "heading_deg = 0.0",
        "loose_offsets_m = [" + ", ".join(_fmt(o) for o in loose) + "]",
        "tight_offsets_m = [" + ", ".join(_fmt(o) for o in tight) + "]",
        f"track_point_a_m = {_fmt([centre[0], centre[1], h])}",
        f"track_point_b_m = {_fmt([centre[0] + 90000.0, centre[1], h])}",
        "",
        "[allocation]",
        "fixed = { " + ", ".join(f"{i + 1} = {int(slot_of[i]) + 1}" for i in range(n)) + " }",
        "",
        "[dubins]",
        f"bank_limit_deg = {math.degrees(p.bank_limit_rad):.3f}",
        f"planning_speed_mps = {p.speed_mps:.3f}",
        "",
        "[topology]",
        'g1_edges = "ring"',
        "",
        "[avoidance]",
        f'method = "{method}"',
        "",
    ]
    return "\n".join(lines)
