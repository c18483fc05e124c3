"""Build the perturbed copy of a JSBSim jet (the A4 Skyhawk, or another type of
:mod:`aircraft.jet_types`) into a cache folder.

The copy differs from the stock ``aircraft/<model>/<model>.xml`` of the jsbsim wheel in five
ways (measured facts in docs/jsbsim.md §2-3; the other types in docs/aircraft.md):

(a) every ``<function>`` directly under ``<aerodynamics><axis>`` is multiplied by a runtime
    property ``aero/scale/<axis>`` (default 1), so C_act = k · C_nom holds per axis; the
    induced-drag term, which reads ``aero/cl-squared`` computed from the already scaled
    lift, is divided by ``(aero/scale/lift)²`` so it too is exactly k_drag × nominal (a
    ``CDi`` that does not read ``aero/cl-squared``, the f15's table in α, is scaled as any other);
(b) the stock Pitch, Roll and Yaw channels are replaced by direct channels: the surface
    angle is ``fcs/<surface>-cmd-rad`` plus the (kept, so that FGTrim works) scaled norm
    path, clipped to the travel limits, through a rate-limited ``<actuator>``;
(c) an ``<external_reactions>`` block with one body-frame ``<moment>`` per axis, so a
    disturbance moment can be applied (``external_reactions/<name>/magnitude-lbsft``);
(d) any ``<output>`` element is removed, so nothing is written into the working directory;
(e) every aerodynamic function's body rate ``velocities/[pqr]-aero-rad_sec`` is replaced by
    that rate minus a property ``aero/gust/[pqr]-rad_sec`` (default 0), so the project's
    rotational gusts enter the A4's own damping terms exactly as JSBSim's own turbulence
    rotation does (FGAuxiliary forms the aerodynamic rates as vPQR − TurbPQR, but TurbPQR is
    only written by JSBSim's turbulence model and cannot be set). With the properties at 0
    the model is the stock one to the last bit (x − 0 = x).

For a type other than the A4 (:func:`transform_xml`), (b) also removes the stock FCS
systems that hold the channels (F4N), writes each surface to the properties the stock
aerodynamics read with the type's factor (the T38 reads normalised positions), holds the
type's ``JetType.held_zero`` properties at 0 (the F16's scheduled leading-edge flaps: the stock
components writing them removed, the properties declared at 0), and links every engine's
throttle position to ``fcs/throttle-cmd-norm`` (engine 0), so one throttle command drives all
engines as FGTrim's does.

The folder is keyed by a hash of the source XML, the jsbsim version, this builder's version
and the surface limits (and, for the other types, their :class:`~aircraft.jet_types.JetType`),
and is reused while they are unchanged.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from aircraft.jet_types import JetType, jet_type
from aircraft.params import SurfaceLimits, available_aircraft, load_aircraft

__all__ = [
    "BUILDER_VERSION", "MODEL_NAME", "AERO_AXES", "SCALE_PROPERTY", "INDUCED_DRAG_FUNCTION", "CMD_PROPERTY",
    "POS_PROPERTY", "RIGHT_AILERON_POS_PROPERTY", "DISTURBANCE_MOMENTS", "AERO_RATE_PROPERTY",
    "GUST_RATE_PROPERTY", "disturbance_property", "BuiltModel", "default_cache_dir", "surface_limits",
    "transform_a4_xml", "build_perturbed_a4", "aero_function_axes", "built_model", "transform_xml",
    "build_perturbed", "pos_properties", "thrust_properties", "ACTUATOR_PROPERTY",
]

# Bump whenever the transformation below changes: it invalidates every cached copy.
BUILDER_VERSION = "4"
MODEL_NAME = "A4"

# Aerodynamic axes of the A4 and the property that scales each (lower-case axis name).
AERO_AXES: tuple[str, ...] = ("DRAG", "SIDE", "LIFT", "ROLL", "PITCH", "YAW")
SCALE_PROPERTY = {axis.lower(): f"aero/scale/{axis.lower()}" for axis in AERO_AXES}
INDUCED_DRAG_FUNCTION = "aero/coefficient/CDi"  # reads aero/cl-squared (scaled lift)

# Direct-channel command properties (radians) and the surface positions they drive.
CMD_PROPERTY = {
    "elevator": "fcs/elevator-cmd-rad",
    "aileron": "fcs/aileron-cmd-rad",
    "rudder": "fcs/rudder-cmd-rad",
}
POS_PROPERTY = {
    "elevator": "fcs/elevator-pos-rad",
    "aileron": "fcs/left-aileron-pos-rad",  # the A4's aero reads the left aileron
    "rudder": "fcs/rudder-pos-rad",
}
RIGHT_AILERON_POS_PROPERTY = "fcs/right-aileron-pos-rad"
# The other types: the direct channel's actuator output (radians), whatever the stock
# aerodynamics read (JSBSim names a component's property fcs/<lower-case name, '-' for ' '>).
ACTUATOR_PROPERTY = {"elevator": "fcs/pitch-actuator", "aileron": "fcs/roll-actuator",
                     "rudder": "fcs/yaw-actuator"}

# One external body-frame moment per axis: name -> unit direction (roll L, pitch M, yaw N).
DISTURBANCE_MOMENTS: dict[str, tuple[float, float, float]] = {
    "disturbance-roll": (1.0, 0.0, 0.0),
    "disturbance-pitch": (0.0, 1.0, 0.0),
    "disturbance-yaw": (0.0, 0.0, 1.0),
}


# (e): the body rates the aerodynamics read, and the gust rate subtracted from each.
AERO_RATE_PROPERTY = {"p": "velocities/p-aero-rad_sec", "q": "velocities/q-aero-rad_sec",
                      "r": "velocities/r-aero-rad_sec"}
GUST_RATE_PROPERTY = {axis: f"aero/gust/{axis}-rad_sec" for axis in "pqr"}


def disturbance_property(name: str) -> str:
    """Property holding the magnitude (lbf·ft) of the external moment ``name``."""
    return f"external_reactions/{name}/magnitude-lbsft"


@dataclass(frozen=True)
class BuiltModel:
    """Where a built copy lives: pass these to ``FGFDMExec.load_model_with_paths``."""

    aircraft_dir: Path  # folder holding ``A4/A4.xml``
    engine_dir: Path
    systems_dir: Path
    name: str = MODEL_NAME


def default_cache_dir() -> Path:
    """``$ASSEMBLY_CACHE_DIR/jsbsim`` if set, else ``~/.cache/assembly-sim/jsbsim``."""
    env = os.environ.get("ASSEMBLY_CACHE_DIR")
    if env:
        return Path(env) / "jsbsim"
    return Path.home() / ".cache" / "assembly-sim" / "jsbsim"


def surface_limits(model: str = MODEL_NAME) -> SurfaceLimits:
    """A type's surface travel and rate limits (the direct channels clip to them).

    The A4's come from ``data/aircraft/a4.toml`` if present, else the
    :class:`aircraft.params.SurfaceLimits` defaults (elevator −0.35…+0.30 rad, aileron and
    rudder ±0.35 rad, 1.0472 rad/s), the same numbers the analytic model uses. Another
    type's are its :class:`~aircraft.jet_types.JetType` ``limits`` (which the extraction
    writes into its toml).
    """
    jt = jet_type(model)
    if jt.model != MODEL_NAME:
        return jt.limits
    if "a4" in available_aircraft():
        return load_aircraft("a4").limits
    return SurfaceLimits()


def pos_properties(model: str = MODEL_NAME) -> dict[str, str]:
    """The property holding each surface's angle in radians (what the backend reads):
    :data:`POS_PROPERTY` for the A4, the direct channels' :data:`ACTUATOR_PROPERTY` else."""
    return dict(POS_PROPERTY) if jet_type(model).model == MODEL_NAME else dict(ACTUATOR_PROPERTY)


def thrust_properties(xml_path: Path | str) -> tuple[str, ...]:
    """``propulsion/engine[i]/thrust-lbs`` of every engine of an aircraft file (the A4's one
    engine: ``propulsion/engine/thrust-lbs``)."""
    n = len(ET.parse(xml_path).getroot().findall("propulsion/engine"))
    if n <= 1:
        return ("propulsion/engine/thrust-lbs",)
    return tuple(f"propulsion/engine[{i}]/thrust-lbs" for i in range(n))


def _jsbsim_root() -> Path:
    import jsbsim  # local import: only this module and jsbsim_fdm touch jsbsim

    return Path(jsbsim.get_default_root_dir())


def _jsbsim_version() -> str:
    import jsbsim

    return str(jsbsim.__version__)


def _fmt(x: float) -> str:
    return repr(float(x))


# ---------------------------------------------------------------------------------------
# XML transformation
# ---------------------------------------------------------------------------------------

def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    el = ET.SubElement(parent, tag, attrib)
    if text is not None:
        el.text = text
    return el


def _scale_aerodynamics(root: ET.Element, src: Path) -> None:
    """(a): wrap each axis function's body in ``<product>`` with ``aero/scale/<axis>``."""
    aero = root.find("aerodynamics")
    if aero is None:
        raise ValueError(f"{src}: no <aerodynamics> element; cannot build the scaled copy")
    # Declare the scale properties first so every function can read them (default 1).
    for i, axis in enumerate(AERO_AXES):
        decl = ET.Element("property", {"value": "1"})
        decl.text = SCALE_PROPERTY[axis.lower()]
        aero.insert(i, decl)
    seen = set()
    for axis_el in aero.findall("axis"):
        axis = axis_el.get("name", "").upper()
        if axis not in AERO_AXES:
            raise ValueError(f"{src}: aerodynamic axis {axis!r}; expected one of {AERO_AXES}")
        seen.add(axis)
        for fn in axis_el.findall("function"):
            body = [c for c in fn if c.tag != "description"]
            if len(body) != 1:
                raise ValueError(f"{src}: function {fn.get('name')!r} has {len(body)} operation "
                                 "elements; expected exactly one")
            (op,) = body
            fn.remove(op)
            wrap = _sub(fn, "product")
            _sub(wrap, "property", SCALE_PROPERTY[axis.lower()])
            reads_cl2 = any((el.text or "").strip() == "aero/cl-squared" for el in op.iter("property"))
            if fn.get("name") == INDUCED_DRAG_FUNCTION and reads_cl2:
                # cl-squared is built from the scaled lift (k_lift² × nominal): divide it out
                # so the induced drag is exactly k_drag × its nominal value (docs/jsbsim.md §3).
                q = _sub(wrap, "quotient")
                q.append(op)
                den = _sub(q, "product")
                _sub(den, "property", SCALE_PROPERTY["lift"])
                _sub(den, "property", SCALE_PROPERTY["lift"])
            else:
                wrap.append(op)
    if seen != set(AERO_AXES):
        raise ValueError(f"{src}: aerodynamic axes {sorted(seen)}; expected {sorted(AERO_AXES)}")


def _gust_relative_rates(root: ET.Element) -> None:
    """(e): in every aerodynamic function, [pqr]-aero → ([pqr]-aero − aero/gust/[pqr])."""
    aero = root.find("aerodynamics")
    for i, axis in enumerate("pqr"):
        decl = ET.Element("property", {"value": "0"})
        decl.text = GUST_RATE_PROPERTY[axis]
        aero.insert(i, decl)
    by_name = {v: k for k, v in AERO_RATE_PROPERTY.items()}
    found = [(parent, j, child) for parent in aero.iter() for j, child in enumerate(parent)
             if child.tag == "property" and (child.text or "").strip() in by_name]
    for parent, j, child in found:  # collected first: the replacements hold the same names
        axis = by_name[child.text.strip()]
        diff = ET.Element("difference")
        _sub(diff, "property", AERO_RATE_PROPERTY[axis])
        _sub(diff, "property", GUST_RATE_PROPERTY[axis])
        diff.tail = child.tail
        parent[j] = diff


def _direct_channel(fcs: ET.Element, name: str, norm_inputs: tuple[str, ...], cmd: str,
                    lo: float, hi: float, rate_rps: float, outputs: tuple[str, ...]) -> ET.Element:
    """Norm path (kept for FGTrim) + radian command, clipped, rate-limited actuator."""
    key = name.lower()
    ch = _sub(fcs, "channel", name=name)
    s = _sub(ch, "summer", name=f"{name} Norm Sum")
    for inp in norm_inputs:
        _sub(s, "input", inp)
    clip = _sub(s, "clipto")
    _sub(clip, "min", "-1")
    _sub(clip, "max", "1")
    sc = _sub(ch, "aerosurface_scale", name=f"{name} Norm To Rad")
    _sub(sc, "input", f"fcs/{key}-norm-sum")
    rng = _sub(sc, "range")
    _sub(rng, "min", _fmt(lo))
    _sub(rng, "max", _fmt(hi))
    tot = _sub(ch, "summer", name=f"{name} Rad Sum")
    _sub(tot, "input", f"fcs/{key}-norm-to-rad")
    _sub(tot, "input", cmd)
    clip = _sub(tot, "clipto")
    _sub(clip, "min", _fmt(lo))
    _sub(clip, "max", _fmt(hi))
    act = _sub(ch, "actuator", name=f"{name} Actuator")
    _sub(act, "input", f"fcs/{key}-rad-sum")
    _sub(act, "rate_limit", _fmt(rate_rps))
    for out in outputs:
        _sub(act, "output", out)
    return ch


def _replace_stock_channels(fcs: ET.Element, src: Path, model: str) -> None:
    """Remove the stock Pitch/Roll/Yaw channels (all three must be there)."""
    names = {ch.get("name") for ch in fcs.findall("channel")}
    missing = sorted({"Pitch", "Roll", "Yaw"} - names)
    if missing:
        raise ValueError(f"{src}: FCS channels {missing} not found; expected the stock {model} FCS")
    for ch in list(fcs.findall("channel")):
        if ch.get("name") in ("Pitch", "Roll", "Yaw"):
            fcs.remove(ch)


def _declare_commands(fcs: ET.Element) -> None:
    """Declare the radian command properties at the top of the FCS."""
    for i, cmd in enumerate(CMD_PROPERTY.values()):
        decl = ET.Element("property", {"value": "0"})
        decl.text = cmd
        fcs.insert(i, decl)


def _direct_fcs(root: ET.Element, src: Path, limits: SurfaceLimits) -> None:
    """(b): replace the Pitch/Roll/Yaw channels by direct radian channels."""
    fcs = root.find("flight_control")
    if fcs is None:
        raise ValueError(f"{src}: no <flight_control> element")
    _replace_stock_channels(fcs, src, "A4")
    _declare_commands(fcs)
    rate = limits.surface_rate_rps
    _direct_channel(fcs, "Pitch", ("fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm"),
                    CMD_PROPERTY["elevator"], limits.elevator_min_rad, limits.elevator_max_rad,
                    rate, (POS_PROPERTY["elevator"],))
    _direct_channel(fcs, "Roll", ("fcs/aileron-cmd-norm", "fcs/roll-trim-cmd-norm"),
                    CMD_PROPERTY["aileron"], -limits.aileron_max_rad, limits.aileron_max_rad,
                    rate, (POS_PROPERTY["aileron"], RIGHT_AILERON_POS_PROPERTY))
    # The stock yaw damper is dropped: the inner loop commands the rudder directly.
    _direct_channel(fcs, "Yaw", ("fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm"),
                    CMD_PROPERTY["rudder"], -limits.rudder_max_rad, limits.rudder_max_rad,
                    rate, (POS_PROPERTY["rudder"],))


def _external_moments(root: ET.Element) -> None:
    """(c): one body-frame moment per axis, magnitude set at run time (lbf·ft)."""
    ext = root.find("external_reactions")
    if ext is None:
        ext = _sub(root, "external_reactions")
    for name, (x, y, z) in DISTURBANCE_MOMENTS.items():
        m = _sub(ext, "moment", name=name, frame="BODY")
        d = _sub(m, "direction")
        _sub(d, "x", _fmt(x))
        _sub(d, "y", _fmt(y))
        _sub(d, "z", _fmt(z))


def _remove_outputs(root: ET.Element) -> None:
    """(d): drop the top-level ``<output>`` directives (some aircraft write CSV files into
    the working directory); component ``<output>`` tags inside the FCS are untouched."""
    for out in list(root.findall("output")):
        root.remove(out)


def _transform(xml_text: str, src: Path, direct_fcs) -> str:
    """The five changes to a stock model's XML, with ``direct_fcs(root)`` replacing its FCS."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise ValueError(f"{src}: not valid XML ({exc})") from exc
    _scale_aerodynamics(root, src)
    _gust_relative_rates(root)
    direct_fcs(root)
    _external_moments(root)
    _remove_outputs(root)
    ET.indent(root, space=" ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def transform_a4_xml(xml_text: str, src: Path, limits: SurfaceLimits) -> str:
    """Return the perturbed A4 XML for the stock ``xml_text`` (read from ``src``)."""
    return _transform(xml_text, src, lambda root: _direct_fcs(root, src, limits))


_CHANNELS = (("Pitch", "elevator", ("fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm")),
             ("Roll", "aileron", ("fcs/aileron-cmd-norm", "fcs/roll-trim-cmd-norm")),
             ("Yaw", "rudder", ("fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm")))
_THROTTLE_CMD = "fcs/throttle-cmd-norm"


def _direct_fcs_general(root: ET.Element, src: Path, jt: JetType, limits: SurfaceLimits) -> None:
    """(b) for any type: drop the stock Pitch/Roll/Yaw channels (or the systems holding them),
    add direct channels writing the type's surface properties (``JetType.surface_outputs``)."""
    if jt.fcs_systems:
        systems = {el.get("file"): el for el in root.findall("system")}
        missing = sorted(set(jt.fcs_systems) - set(systems))
        if missing:
            raise ValueError(f"{src}: FCS systems {missing} not found; expected the stock {jt.model}")
        for name in jt.fcs_systems:
            root.remove(systems[name])
    fcs = root.find("flight_control")
    if fcs is None:
        fcs = ET.Element("flight_control", {"name": f"FCS: {jt.model} direct channels"})
        root.insert(list(root).index(root.find("aerodynamics")), fcs)
    if not jt.fcs_systems:
        _replace_stock_channels(fcs, src, jt.model)
    _hold_zero(fcs, jt.held_zero)
    _declare_commands(fcs)
    bounds = {"elevator": (limits.elevator_min_rad, limits.elevator_max_rad),
              "aileron": (-limits.aileron_max_rad, limits.aileron_max_rad),
              "rudder": (-limits.rudder_max_rad, limits.rudder_max_rad)}
    for name, surface, norm_inputs in _CHANNELS:
        outs = jt.surface_outputs[surface]
        direct = tuple(prop for prop, factor in outs if factor == 1.0)
        ch = _direct_channel(fcs, name, norm_inputs, CMD_PROPERTY[surface], *bounds[surface],
                             limits.surface_rate_rps, direct)
        for k, (prop, factor) in enumerate((o for o in outs if o[1] != 1.0)):
            g = _sub(ch, "pure_gain", name=f"{name} Output {k}")
            _sub(g, "input", ACTUATOR_PROPERTY[surface])
            _sub(g, "gain", _fmt(factor))
            _sub(g, "output", prop)
    _link_throttles(root, fcs)


def _hold_zero(fcs: ET.Element, props: tuple[str, ...]) -> None:
    """Hold ``props`` at 0 (``JetType.held_zero``, the F16's leading-edge flaps): remove every
    stock component that writes one (named after it or with it as ``<output>``) and declare each
    at 0, so components reading it (and the aerodynamics) see the clean configuration."""
    held = set(props)
    for ch in fcs.findall("channel"):
        for comp in list(ch):
            outs = {(el.text or "").strip() for el in comp.findall("output")}
            if comp.get("name") in held or outs & held:
                ch.remove(comp)
    for i, prop in enumerate(props):
        decl = ET.Element("property", {"value": "0"})
        decl.text = prop
        fcs.insert(i, decl)


def _link_throttles(root: ET.Element, fcs: ET.Element) -> None:
    """Every engine's throttle follows ``fcs/throttle-cmd-norm`` (engine 0): stock FCS inputs
    ``fcs/throttle-cmd-norm[i]`` read engine 0's command, and an engine whose position no
    component writes gets it from a unit gain (FGFCS copies command to position first)."""
    n = len(root.findall("propulsion/engine"))
    written = set()
    for el in fcs.iter():
        if el.tag == "input" and (el.text or "").strip().startswith(_THROTTLE_CMD + "["):
            el.text = _THROTTLE_CMD
        if el.tag == "output":
            written.add((el.text or "").strip())
    positions = (f"fcs/throttle-pos-norm[{i}]" for i in range(1, n))
    todo = [p for p in positions if p not in written]
    if todo:
        ch = _sub(fcs, "channel", name="Throttle Link")
        g = _sub(ch, "pure_gain", name="Throttle Link Gain")
        _sub(g, "input", _THROTTLE_CMD)
        _sub(g, "gain", "1")
        for out in todo:
            _sub(g, "output", out)


def transform_xml(xml_text: str, src: Path, limits: SurfaceLimits, model: str = MODEL_NAME) -> str:
    """The perturbed copy of any supported type: :func:`transform_a4_xml` for the A4 (unchanged,
    bit for bit), else the same five changes with the type's FCS (:func:`_direct_fcs_general`)."""
    jt = jet_type(model)
    if jt.model == MODEL_NAME:
        return transform_a4_xml(xml_text, src, limits)
    return _transform(xml_text, src, lambda root: _direct_fcs_general(root, src, jt, limits))


# ---------------------------------------------------------------------------------------
# Cache
# ---------------------------------------------------------------------------------------

def _cache_key(xml_bytes: bytes, limits: SurfaceLimits) -> str:
    h = hashlib.sha256()
    for part in (xml_bytes, _jsbsim_version().encode(), BUILDER_VERSION.encode(),
                 repr(limits).encode()):
        h.update(part)
        h.update(b"\0")
    return h.hexdigest()[:16]


def build_perturbed_a4(cache_dir: Path | str | None = None) -> Path:
    """Build (once) the perturbed A4 and return the aircraft folder that holds ``A4/A4.xml``
    (:func:`build_perturbed` for the A4)."""
    return build_perturbed(MODEL_NAME, cache_dir)


def build_perturbed(model: str = MODEL_NAME, cache_dir: Path | str | None = None) -> Path:
    """Build (once) the perturbed copy of ``model`` and return the aircraft folder holding
    ``<model>/<model>.xml``.

    Parameters
    ----------
    model : str
        A type of :data:`aircraft.jet_types.SUPPORTED_MODELS` (case-insensitive).
    cache_dir : Path, optional
        Cache root; default :func:`default_cache_dir`. The copy goes to
        ``cache_dir/<model>-<hash>/aircraft/<model>/``, built in a temporary folder and renamed
        into place, so a half-built copy is never used.

    Returns
    -------
    Path
        The ``aircraft`` folder to pass to ``load_model_with_paths``.

    Raises
    ------
    ValueError
        Unknown model, or the cache folder cannot be created, read or written (the message
        names the path).
    """
    jt = jet_type(model)
    name = jt.model
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    src = _jsbsim_root() / "aircraft" / name / f"{name}.xml"
    xml_bytes = src.read_bytes()
    limits = surface_limits(name)
    # The A4's key is unchanged; another type's also holds its JetType.
    key = _cache_key(xml_bytes if name == MODEL_NAME else xml_bytes + repr(jt).encode(), limits)
    final = cache / f"{name}-{key}"
    target_xml = final / "aircraft" / name / f"{name}.xml"
    try:
        if target_xml.is_file():
            with target_xml.open("rb") as fh:  # prove it is readable now, not at load time
                fh.read(1)
            return final / "aircraft"
        cache.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=cache))
    except OSError as exc:
        raise ValueError(f"JSBSim model cache folder {str(cache)!r} is not usable "
                         f"({exc.strerror or exc}); expected a readable, writable directory "
                         "(set ASSEMBLY_CACHE_DIR or pass cache_dir)") from exc
    try:
        text = transform_xml(xml_bytes.decode("utf-8"), src, limits, name)
        # Copy the whole stock folder (other files it may reference), then overwrite the XML.
        shutil.copytree(src.parent, tmp / "aircraft" / name)
        (tmp / "aircraft" / name / f"{name}.xml").write_text(text, encoding="utf-8")
        try:
            os.rename(tmp, final)
        except OSError:
            if not target_xml.is_file():  # not a concurrent build that won the race
                raise
    except OSError as exc:
        raise ValueError(f"JSBSim model cache folder {str(cache)!r} is not writable "
                         f"({exc.strerror or exc})") from exc
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final / "aircraft"


def aero_function_axes(xml_path: Path | str) -> dict[str, str]:
    """Map each aerodynamic function name of an aircraft file to its axis (lower case)."""
    root = ET.parse(xml_path).getroot()
    return {fn.get("name"): axis.get("name", "").lower()
            for axis in root.iterfind("aerodynamics/axis") for fn in axis.findall("function")}


def built_model(cache_dir: Path | str | None = None, model: str = MODEL_NAME) -> BuiltModel:
    """Build (or reuse) the perturbed copy of ``model`` (default the A4) and return the three
    load paths."""
    name = jet_type(model).model
    aircraft_dir = build_perturbed(name, cache_dir)
    root = _jsbsim_root()
    return BuiltModel(aircraft_dir=aircraft_dir, engine_dir=root / "engine",
                      systems_dir=root / "systems", name=name)
