"""The fixed-wing jets of the jsbsim wheel the project flies, and what it needs to know of each.

One :class:`JetType` per JSBSim model (``jsbsim.get_default_root_dir()/aircraft/<model>``):
the three trim speeds and the altitude the analytic data are read at
(:mod:`aircraft.extract`), the speed and altitude grid of the thrust map (the type's
``[envelope]``), the surface travel the direct channels of :mod:`aircraft.jsbsim_model`
clip to, and how the stock model's aerodynamics read the surfaces. docs/aircraft.md
explains every value; nothing here imports jsbsim.

Choices, per type (docs/aircraft.md "Per-type envelope"):

- the trim speeds are three speeds 20 m/s apart in the middle of the type's subsonic
  cruise, chosen so that the stock model trims at each with the throttle between idle and
  military power (no afterburner) and α below 10°; the A4 keeps the paper's 130/150/170 m/s;
- every type is read at 3000 m (the paper's altitude), so a mixed fleet shares one altitude;
- the thrust map spans the trim speeds ± 40 m/s and 3000 ± 1000 m (the A4's spans ± 40 m/s
  and ± 1000 m too): the ``[envelope]`` of the data; a type whose lowest trim minus 40 m/s would
  be below its stall starts at ``envelope_floor_mps`` instead (the T37: 60 m/s).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from aircraft.params import SurfaceLimits

__all__ = ["JetType", "JET_TYPES", "SUPPORTED_MODELS", "jet_type", "ENVELOPE_SPEED_MARGIN_MPS",
           "ENVELOPE_ALT_MARGIN_M", "T38_RAD_PER_NORM", "SURFACE_RATE_RPS"]

SURFACE_RATE_RPS = 1.0472  # project choice: 60 deg/s on all surfaces, every type (as the A4)
ENVELOPE_SPEED_MARGIN_MPS = 40.0  # thrust map: trim speeds +- 40 m/s (the A4's 110..190 m/s)
ENVELOPE_ALT_MARGIN_M = 1000.0  # thrust map: trim altitude +- 1000 m (the A4's 2000..4000 m)
ENGINE_SPEED_STEP_MPS = 20.0  # thrust-map speed spacing (the A4's)
ENGINE_ALT_STEP_M = 500.0  # thrust-map altitude spacing (the A4's)
# The T38 file's aerodynamics read the surfaces only as normalised positions (-1..1, no
# radian scale anywhere in the file). Choice: one norm unit = 20 deg = 0.349 rad on every
# surface, so the direct channels take radians like every other type; the stock ranges in
# norm (elevator -1..+0.583, aileron -1..+0.65 on the smaller side, rudder +-1) become the
# radian limits below.
T38_RAD_PER_NORM = 0.349


def _grid(lo: float, hi: float, step: float) -> tuple[float, ...]:
    n = int(round((hi - lo) / step))
    return tuple(float(lo + k * step) for k in range(n + 1))


@dataclass(frozen=True)
class JetType:
    """What the extraction and the JSBSim backend need to know about one JSBSim jet.

    Attributes
    ----------
    model : JSBSim model name (folder and file name in the wheel's ``aircraft`` folder)
    trim_speeds_mps : the three trim speeds of the extraction and the cross-validation
    trim_altitude_m : their altitude
    limits : surface travel (rad) and the actuator rate (rad/s) of the direct channels
    surface_outputs : per surface (``elevator``, ``aileron``, ``rudder``), the properties the
        stock FCS wrote and the aerodynamics read, each with the factor from the surface angle
        in radians (1 for a ``*-pos-rad`` property, 1 / rad-per-norm for a ``*-pos-norm`` one,
        negative for the right aileron where the stock file mirrors it)
    fcs_systems : stock ``<system file=...>`` entries that hold the Pitch/Roll/Yaw channels
        (removed from the copy); empty when they are ``<flight_control>`` channels
    note : one line for the toml header and the docs about what stands between stick and
        surfaces in the stock model
    envelope_floor_mps : the thrust map's lowest speed where the trims' ± margin would reach
        below the speeds the type flies at (None: the lowest trim speed − the margin)
    held_zero : properties the stock FCS schedules and the aerodynamics read that the copy holds
        at 0, the clean configuration the analytic form assumes (their stock components are
        removed and the properties declared at 0; the extraction checks them at every trim);
        each must be one of :data:`aircraft.extract.HELD_ZERO_PROPERTIES`
    """

    model: str
    trim_speeds_mps: tuple[float, float, float]
    trim_altitude_m: float
    limits: SurfaceLimits
    surface_outputs: dict[str, tuple[tuple[str, float], ...]] = field(default_factory=dict)
    fcs_systems: tuple[str, ...] = ()
    note: str = ""
    envelope_floor_mps: float | None = None
    held_zero: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The data file's name (``data/aircraft/<name>.toml``): the model in lower case."""
        return self.model.lower()

    @property
    def engine_speeds_mps(self) -> tuple[float, ...]:
        """Speed breakpoints of the thrust map (the envelope's speed range)."""
        lo = self.trim_speeds_mps[0] - ENVELOPE_SPEED_MARGIN_MPS
        if self.envelope_floor_mps is not None:
            lo = max(lo, self.envelope_floor_mps)
        return _grid(lo, self.trim_speeds_mps[-1] + ENVELOPE_SPEED_MARGIN_MPS, ENGINE_SPEED_STEP_MPS)

    @property
    def engine_altitudes_m(self) -> tuple[float, ...]:
        """Altitude breakpoints of the thrust map (the envelope's altitude range)."""
        return _grid(self.trim_altitude_m - ENVELOPE_ALT_MARGIN_M,
                     self.trim_altitude_m + ENVELOPE_ALT_MARGIN_M, ENGINE_ALT_STEP_M)


_RAD_OUTPUTS = {
    "elevator": (("fcs/elevator-pos-rad", 1.0),),
    "aileron": (("fcs/left-aileron-pos-rad", 1.0), ("fcs/right-aileron-pos-rad", 1.0)),
    "rudder": (("fcs/rudder-pos-rad", 1.0),),
}
_K = 1.0 / T38_RAD_PER_NORM

JET_TYPES: dict[str, JetType] = {
    "A4": JetType(
        model="A4", trim_speeds_mps=(130.0, 150.0, 170.0), trim_altitude_m=3000.0,
        limits=SurfaceLimits(),  # A4 FCS aerosurface_scale ranges (aircraft.params defaults)
        surface_outputs=_RAD_OUTPUTS,
        note="stock FCS: mechanical channels and a small yaw damper, replaced by direct surface channels"),
    "T38": JetType(
        model="T38", trim_speeds_mps=(150.0, 170.0, 190.0), trim_altitude_m=3000.0,
        # rounded to 1e-6 rad, as the data file writes them (both backends clip alike)
        limits=SurfaceLimits(elevator_min_rad=round(-1.0 * T38_RAD_PER_NORM, 6),
                             elevator_max_rad=round(0.583 * T38_RAD_PER_NORM, 6),
                             aileron_max_rad=round(0.65 * T38_RAD_PER_NORM, 6),
                             rudder_max_rad=round(1.0 * T38_RAD_PER_NORM, 6),
                             surface_rate_rps=SURFACE_RATE_RPS),
        surface_outputs={
            "elevator": (("fcs/elevator-pos-norm", _K),),
            "aileron": (("fcs/left-aileron-pos-norm", _K), ("fcs/right-aileron-pos-norm", -_K)),
            "rudder": (("fcs/rudder-pos-norm", _K),),
        },
        note="stock FCS: Mach-scheduled stick feel and a yaw-rate damper on normalised surfaces, "
             "replaced by direct surface channels in radians (1 norm = 0.349 rad)"),
    "F4N": JetType(
        model="F4N", trim_speeds_mps=(150.0, 170.0, 190.0), trim_altitude_m=3000.0,
        limits=SurfaceLimits(elevator_min_rad=-0.35, elevator_max_rad=0.30, aileron_max_rad=0.35,
                             rudder_max_rad=0.25, surface_rate_rps=SURFACE_RATE_RPS),
        surface_outputs=_RAD_OUTPUTS,
        fcs_systems=("FCS-pitch", "FCS-roll", "FCS-yaw"),
        note="stock FCS: the wheel's FCS-pitch/roll/yaw systems (yaw damper), replaced by direct "
             "surface channels"),
    "F80C": JetType(
        model="F80C", trim_speeds_mps=(120.0, 140.0, 160.0), trim_altitude_m=3000.0,
        limits=SurfaceLimits(elevator_min_rad=-0.35, elevator_max_rad=0.35, aileron_max_rad=0.35,
                             rudder_max_rad=0.35, surface_rate_rps=SURFACE_RATE_RPS),
        surface_outputs=_RAD_OUTPUTS,
        note="stock FCS: Mach-scheduled stick feel and a yaw-rate damper, replaced by direct "
             "surface channels"),
    "MD11": JetType(
        model="MD11", trim_speeds_mps=(120.0, 140.0, 160.0), trim_altitude_m=3000.0,
        limits=SurfaceLimits(elevator_min_rad=-0.35, elevator_max_rad=0.30, aileron_max_rad=0.35,
                             rudder_max_rad=0.35, surface_rate_rps=SURFACE_RATE_RPS),
        surface_outputs=_RAD_OUTPUTS,
        note="stock FCS: mechanical channels and a yaw damper, replaced by direct surface channels"),
    # The T37 is slow and short of thrust: at 3000 m it trims with alpha below 10 deg from 56 m/s
    # (k = 1), but at k = 1.5 only up to about 148 m/s (JSBSim: udot not trimmable at 150), so
    # 110/130/150 and 120/140/160 are out. 80/100/120 m/s is the middle of that band; throttle
    # 0.67/0.71/0.78 at k = 1 and 0.70/0.78/0.87 at k = 1.5 (thrust goes as throttle squared:
    # full throttle leaves 0.71 m/s^2 at 120 m/s, k = 1.5). 90/110/130 would need 0.92 there.
    "T37": JetType(
        model="T37", trim_speeds_mps=(80.0, 100.0, 120.0), trim_altitude_m=3000.0,
        # T37 FCS aerosurface_scale ranges (as the A4's)
        limits=SurfaceLimits(elevator_min_rad=-0.35, elevator_max_rad=0.30, aileron_max_rad=0.35,
                             rudder_max_rad=0.35, surface_rate_rps=SURFACE_RATE_RPS),
        surface_outputs=_RAD_OUTPUTS,
        note="stock FCS: mechanical channels (no damper), replaced by direct surface channels",
        # 80 - 40 m/s would be below its stall (alpha 10 deg at k = 1 near 56 m/s): the map starts
        # at the first 20 m/s step above it
        envelope_floor_mps=60.0),
    # The F16's fly-by-wire (g/pitch-rate, roll-rate and yaw-rate/load loops) sits in its
    # Pitch/Roll/Yaw channels and is bypassed like every other FCS. Its leading-edge flaps are
    # scheduled on alpha (0.262 rad above alpha 5 deg) and its flaperon sum (fcs/flaperon-mix-rad,
    # computed in the removed Roll channel) feeds a lift and a drag term: the copy holds both
    # retracted (0), as the analytic twin assumes. Its roll surface property is
    # fcs/aileron-pos-rad. The stock FCS doubles the throttle (command 0.5 is military power,
    # above it afterburner, as the T38's).
    "F16": JetType(
        model="f16", trim_speeds_mps=(150.0, 170.0, 190.0), trim_altitude_m=3000.0,
        # stock FCS aerosurface_scale ranges: elevator +-0.436, aileron +-0.375, rudder +-0.524
        limits=SurfaceLimits(elevator_min_rad=-0.436, elevator_max_rad=0.436, aileron_max_rad=0.375,
                             rudder_max_rad=0.524, surface_rate_rps=SURFACE_RATE_RPS),
        surface_outputs={
            "elevator": (("fcs/elevator-pos-rad", 1.0),),
            "aileron": (("fcs/aileron-pos-rad", 1.0),),
            "rudder": (("fcs/rudder-pos-rad", 1.0),),
        },
        note="stock FCS: fly-by-wire pitch (g and pitch rate), roll-rate and yaw-rate/load loops, "
             "replaced by direct surface channels; leading-edge flaps and flaperon sum held at 0",
        held_zero=("fcs/lef-pos-rad", "fcs/flaperon-mix-rad")),
}
SUPPORTED_MODELS: tuple[str, ...] = tuple(JET_TYPES)


def jet_type(model: str) -> JetType:
    """The :class:`JetType` of ``model`` (case-insensitive: ``"t38"`` is ``"T38"``).

    Raises
    ------
    ValueError
        The model is not one of :data:`SUPPORTED_MODELS`.
    """
    for key, jt in JET_TYPES.items():
        if key.lower() == str(model).lower():
            return jt
    raise ValueError(f"unknown aircraft type {model!r}; supported: {list(SUPPORTED_MODELS)}")
