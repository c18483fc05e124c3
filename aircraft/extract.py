"""Read the analytic model's data off a JSBSim jet and write ``data/aircraft/<model>.toml``.

Usage::

    python -m aircraft.extract MODEL [--out PATH]

``MODEL`` is one of :data:`aircraft.jet_types.SUPPORTED_MODELS` (A4, T38, F4N, F80C, MD11, T37, F16;
case does not matter). What it does, in JSBSim (docs/aircraft.md "Extraction"):

1. trims the type (FGTrim FULL, gear up) at its three trim speeds and altitude
   (:class:`aircraft.jet_types.JetType`; the A4: 130, 150 and 170 m/s at 3000 m);
2. at each trim, freezes the state (``run_ic`` with integration suspended) and perturbs
   α, β, p, q, r, δe, δa, δr one at a time (central differences; the denominators are
   the values JSBSim actually reports after the perturbation, e.g. the surface position
   after the FCS); the coefficients are the sums of the ``aero/coefficient/*`` functions
   of each ``<axis>`` divided by q̄S (forces) or q̄Sb / q̄Sc̄ (moments about the aero
   reference point);
3. the control derivatives Clδa and Cmδe (Mach-tabled in the A4 and F4N) are fitted as
   a + b·M over the three trims, the others averaged (the spread is printed);
4. samples CL(α) and CD0(α) = CD − k CL² at α breakpoints (δe = 0, β = 0, no rates);
   k, the |β| and |δe| drag terms and Cmα̇ are read as the value of their coefficient
   function divided by its (non-zero) input, because |·| terms have no central difference;
5. measures the steady thrust of all engines over throttle × speed × altitude (spool
   settled, then ``run_ic`` at each flight condition, which keeps N2), and the spool time
   constant (t63 of thrust for small throttle steps).

The A4 is read off the stock model through its own FCS (norm stick perturbations), exactly
as the original ``scripts/extract_a4_data.py`` did, so ``a4.toml`` is unchanged byte for byte.
Every other type is read off the project's perturbed copy at k = 1
(:mod:`aircraft.jsbsim_model`), whose direct channels drive the surfaces in radians
(``fcs/<surface>-cmd-rad``): whatever the stock FCS does between stick and surfaces
(stick feel, yaw dampers) is bypassed on both backends, and the toml header says so.

A model the pipeline cannot represent (no turbine engine with a direct thruster, a
rotorcraft, aerodynamics that read properties outside the analytic form, no JetType entry)
is refused with exit status 2 and one line naming what is missing. The output is
deterministic for a given jsbsim version.
"""
from __future__ import annotations

import argparse
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from aircraft.jet_types import JET_TYPES, SUPPORTED_MODELS, JetType
from simbase.files import atomic_write_text
from simbase.units import DEG_TO_RAD, FT2_TO_M2, FT_TO_M, LBF_TO_N, M_TO_FT, SLUG_TO_KG, SLUGFT2_TO_KGM2

__all__ = [
    "IN_TO_M", "A4_TRIM_SPEEDS_MPS", "A4_TRIM_ALT_M", "ALPHA_BREAKPOINTS_RAD", "ALPHA_MAX_RAD",
    "THROTTLE_GRID", "D_ANGLE", "D_RATE", "D_NORM", "D_SURFACE_RAD", "AXES", "REPRESENTABLE_PROPERTIES",
    "HELD_ZERO_PROPERTIES", "UnsupportedModel", "check_supported", "axis_functions", "Extractor", "build",
    "main",
]

IN_TO_M = FT_TO_M / 12.0
A4_TRIM_SPEEDS_MPS = (130.0, 150.0, 170.0)
A4_TRIM_ALT_M = 3000.0
ALPHA_BREAKPOINTS_RAD = (-0.20, -0.10, 0.0, 0.05, 0.10, 0.15, 0.20, 0.26, 0.35, 0.45)
ALPHA_MAX_RAD = 0.349  # choice: 20 deg validity limit (the A4 CL table peaks at 0.26 rad; FDMError beyond)
THROTTLE_GRID = tuple(np.round(np.linspace(0.0, 1.0, 21), 3))
A4_ENGINE_SPEEDS_MPS = (110.0, 130.0, 150.0, 170.0, 190.0)
A4_ENGINE_ALTS_M = (2000.0, 2500.0, 3000.0, 3500.0, 4000.0)
D_ANGLE = 0.25 * DEG_TO_RAD  # perturbation of α, β
D_RATE = 0.02  # rad/s, perturbation of p, q, r
D_NORM = 0.05  # A4: normalised stick perturbation of each surface command
D_SURFACE_RAD = 0.02  # other types: perturbation of each direct surface command (rad)
AXES = ("DRAG", "SIDE", "LIFT", "ROLL", "PITCH", "YAW")
SPOOL_STEPS = (0.05, -0.05, 0.1, -0.1, 0.2, -0.2)  # throttle steps of the spool t63
SETTLE_STEPS = 480  # 4 s at 120 Hz: N2 ramps at most 40 % at 22.5 %/s
SPOOL_RECORD_STEPS = 600  # 5 s of thrust after a throttle step
CL_BETA_ALPHA_MIN_SPREAD = 1e-6  # Clβ spread over the trims above which its α slope is kept
MAX_SETTLE_CALLS = 400  # run_ic calls for the actuators to reach a command (> full travel / step)

# Properties the analytic form of aircraft.params.AeroDerivatives represents: the state,
# the rates, the surfaces, Mach (CD0 tables flat below the drag rise, Clδa, Cmδe lines).
REPRESENTABLE_PROPERTIES = frozenset({
    "aero/alpha-rad", "aero/beta-rad", "aero/bi2vel", "aero/ci2vel", "aero/cl-squared",
    "aero/alphadot-rad_sec", "velocities/mach", "velocities/p-aero-rad_sec",
    "velocities/q-aero-rad_sec", "velocities/r-aero-rad_sec", "aero/qbar-psf", "metrics/Sw-sqft",
    "metrics/bw-ft", "metrics/cbarw-ft", "fcs/elevator-pos-rad", "fcs/left-aileron-pos-rad",
    "fcs/right-aileron-pos-rad", "fcs/rudder-pos-rad", "fcs/elevator-pos-norm",
    "fcs/left-aileron-pos-norm", "fcs/right-aileron-pos-norm", "fcs/rudder-pos-norm",
    "fcs/mag-elevator-pos-rad", "fcs/aileron-pos-rad",
})
# |β| (JSBSim's aero/mag-beta-rad): represented in the DRAG axis only, as the |β| drag term
# CD_beta_abs; elsewhere only in a term that also reads a held-zero property (it vanishes).
MAG_BETA_PROPERTY = "aero/mag-beta-rad"
# Ground effect: helper functions of h/b (JSBSim's aero/h_b-mac-ft, height above ground over the
# span). Far from the ground the table's last value holds; at the envelope's floor (>= 2000 m)
# h/b is hundreds, far beyond any table's last breakpoint (about 1.2), so the helper is that
# constant and the aerodynamic terms it multiplies are read with it (docs/aircraft.md).
GROUND_EFFECT_PROPERTY = "aero/h_b-mac-ft"
# Properties that are zero in clean cruise (flaps, speedbrake and gear retracted; the F4N's
# boundary-layer control acts only with flaps): their terms vanish in the model's envelope.
# The F16's leading-edge flaps (fcs/lef-pos-rad, scheduled on alpha by its stock FCS) and its
# flaperon sum (fcs/flaperon-mix-rad) are not zero in the stock model's cruise: the project's copy
# holds them at 0 (JetType.held_zero, aircraft/jsbsim_model.py), and the extraction checks that.
HELD_ZERO_PROPERTIES = frozenset({
    "fcs/flap-pos-deg", "fcs/flap-pos-norm", "fcs/speedbrake-pos-norm", "gear/gear-pos-norm",
    "systems/BLC/active", "fcs/spoiler-pos-norm", "fcs/speedbrake-pos-rad", "fcs/lef-pos-rad",
    "fcs/flaperon-mix-rad",
})


def far_field_helpers(root: ET.Element, model: str = "") -> dict[str, tuple[str, float, float]]:
    """The helper functions under ``<aerodynamics>`` that are constant in the model's envelope.

    Each must be one table of one independent variable: the ground-effect height ratio
    :data:`GROUND_EFFECT_PROPERTY` (constant = the table's last value, its far-field value,
    valid above the last breakpoint) or a :data:`HELD_ZERO_PROPERTIES` property (constant = the
    table's value at 0, the clean configuration). Returns ``name -> (input, constant, last
    breakpoint)``.

    Raises
    ------
    UnsupportedModel
        A helper of any other form (e.g. the f22's ``aero_ref_pt_shift_x``).
    """
    out = {}
    for fn in root.findall("aerodynamics/function"):
        name = fn.get("name")
        body = [c for c in fn if c.tag != "description"]
        tab = body[0] if len(body) == 1 and body[0].tag == "table" else None
        ivs = [(iv.text or "").strip() for iv in tab.findall("independentVar")] if tab is not None else []
        data = tab.find("tableData") if tab is not None else None
        if len(ivs) != 1 or data is None or ivs[0] not in {GROUND_EFFECT_PROPERTY} | HELD_ZERO_PROPERTIES:
            raise UnsupportedModel(f"{model}: helper function {name} under <aerodynamics> is not a table "
                                   f"of {GROUND_EFFECT_PROPERTY} or of a clean-configuration property; "
                                   "not supported")
        rows = np.array([float(v) for v in data.text.split()]).reshape(-1, 2)
        if ivs[0] == GROUND_EFFECT_PROPERTY:
            out[name] = (ivs[0], float(rows[-1, 1]), float(rows[-1, 0]))
        else:
            out[name] = (ivs[0], float(np.interp(0.0, rows[:, 0], rows[:, 1])), 0.0)
    return out


class UnsupportedModel(ValueError):
    """The model cannot be represented by the analytic pipeline (exit status 2)."""


def _jsbsim():
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    return jsbsim


def _engine_root(engine_file: str, aircraft_dir: Path, root: Path) -> ET.Element | None:
    for folder in (aircraft_dir / "Engines", aircraft_dir / "engine", root / "engine"):
        p = folder / f"{engine_file}.xml"
        if p.is_file():
            return ET.parse(p).getroot()
    return None


def check_supported(model: str) -> Path:
    """Return the stock XML of ``model`` if the pipeline can handle it.

    Raises
    ------
    UnsupportedModel
        One line naming what is missing: the model folder, a turbine engine with a direct
        thruster, fixed-wing aerodynamics (six axes), a property the analytic form cannot
        represent, or a :class:`~aircraft.jet_types.JetType` entry (trim speeds, limits).
    """
    jsbsim = _jsbsim()
    root_dir = Path(jsbsim.get_default_root_dir())
    folder = JET_TYPES[model].model if model in JET_TYPES else model  # the F16 is aircraft/f16
    aircraft_dir = root_dir / "aircraft" / folder
    xml_path = aircraft_dir / f"{folder}.xml"
    if not xml_path.is_file():
        raise UnsupportedModel(f"{model}: no JSBSim model {xml_path}")
    root = ET.parse(xml_path).getroot()
    engines = root.findall("propulsion/engine")
    if not engines:
        raise UnsupportedModel(f"{model}: no engine; the pipeline needs jet (turbine) engines")
    for e in engines:
        er = _engine_root(e.get("file", ""), aircraft_dir, root_dir)
        kind = er.tag if er is not None else "missing file"
        thruster = e.find("thruster")
        th = thruster.get("file") if thruster is not None else None
        if kind != "turbine_engine" or th != "direct":
            raise UnsupportedModel(
                f"{model}: no jet engine: engine {e.get('file')!r} is of type {kind} with thruster {th!r}; "
                "the pipeline needs turbine_engine with a direct thruster")
    axes = {a.get("name", "").upper() for a in root.findall("aerodynamics/axis")}
    if axes != set(AXES):
        raise UnsupportedModel(f"{model}: aerodynamic axes {sorted(axes)}; the pipeline needs the "
                               f"fixed-wing axes {list(AXES)}")
    helpers = far_field_helpers(root, model)
    for axis in root.findall("aerodynamics/axis"):
        ax = axis.get("name", "").upper()
        for fn in axis.findall("function"):
            reads = {(el.text or "").strip().lstrip("-") for el in fn.iter()
                     if el.tag in ("property", "independentVar")}
            gated = bool(reads & HELD_ZERO_PROPERTIES)  # the term vanishes in clean cruise
            for prop in sorted(reads):
                if prop == MAG_BETA_PROPERTY and (ax == "DRAG" or gated):
                    continue
                if prop not in REPRESENTABLE_PROPERTIES | HELD_ZERO_PROPERTIES | set(helpers):
                    raise UnsupportedModel(
                        f"{model}: aerodynamic function {fn.get('name')} reads {prop!r}, which the "
                        "analytic form (aircraft.params.AeroDerivatives) does not represent")
                if prop == "aero/alphadot-rad_sec" and ax not in ("PITCH", "LIFT") and not gated:
                    raise UnsupportedModel(f"{model}: {fn.get('name')} reads alpha-dot outside the "
                                           "pitch and lift axes; the analytic form has only Cm_adot")
    if model not in JET_TYPES:
        raise UnsupportedModel(f"{model}: no trim speeds, altitude and surface limits (no JetType in "
                               f"aircraft/jet_types.py; supported: {list(SUPPORTED_MODELS)})")
    return xml_path


def axis_functions(xml_path: Path) -> dict[str, list[str]]:
    """Coefficient-function property names of each aerodynamic axis of a JSBSim file."""
    root = ET.parse(xml_path).getroot()
    out = {}
    for axis in root.find("aerodynamics").findall("axis"):
        out[axis.get("name").upper()] = [f.get("name") for f in axis.findall("function")]
    return out


def _functions_reading(xml_path: Path, axis: str, prop: str) -> list[str]:
    root = ET.parse(xml_path).getroot()
    out = []
    for ax in root.findall("aerodynamics/axis"):
        if ax.get("name", "").upper() != axis:
            continue
        for fn in ax.findall("function"):
            reads = {(el.text or "").strip() for el in fn.iter() if el.tag in ("property", "independentVar")}
            if prop in reads:
                out.append(fn.get("name"))
    return out


def _beta_table_functions(xml_path: Path) -> list[str]:
    """DRAG functions whose table runs over β (the |β| drag terms)."""
    root = ET.parse(xml_path).getroot()
    out = []
    for ax in root.findall("aerodynamics/axis"):
        if ax.get("name", "").upper() == "DRAG":
            for fn in ax.findall("function"):
                if (any((iv.text or "").strip() == "aero/beta-rad" for iv in fn.iter("independentVar"))
                        or any((el.text or "").strip() == MAG_BETA_PROPERTY for el in fn.iter("property"))):
                    out.append(fn.get("name"))
    return out


def set_state(fdm, V_mps, h_m, alpha, beta, p, q, r, theta):
    """Write a level-wings state into ``ic/*`` and ``run_ic`` (ft and rad at the boundary)."""
    fdm["ic/vt-fps"] = V_mps * M_TO_FT
    fdm["ic/h-sl-ft"] = h_m * M_TO_FT
    fdm["ic/alpha-rad"] = alpha
    fdm["ic/beta-rad"] = beta
    fdm["ic/theta-rad"] = theta
    fdm["ic/phi-rad"] = 0.0
    fdm["ic/psi-true-rad"] = 0.0
    fdm["ic/p-rad_sec"] = p
    fdm["ic/q-rad_sec"] = q
    fdm["ic/r-rad_sec"] = r
    fdm.run_ic()


class Extractor:
    """Reads one type's data off JSBSim (the A4 off its stock model, the others off the
    direct-channel copy at k = 1)."""

    def __init__(self, jt: JetType, xml_path: Path):
        self.jt = jt
        self.xml_path = xml_path
        self.stock = jt.model == "A4"
        self.funcs = axis_functions(xml_path)
        if self.stock:
            self.model = None
            self.pos = ("fcs/elevator-pos-rad", "fcs/left-aileron-pos-rad", "fcs/rudder-pos-rad")
        else:
            from aircraft.jsbsim_model import CMD_PROPERTY, built_model, pos_properties

            self.model = built_model(None, jt.model)
            p = pos_properties(jt.model)
            self.pos = (p["elevator"], p["aileron"], p["rudder"])
            self.cmd = (CMD_PROPERTY["elevator"], CMD_PROPERTY["aileron"], CMD_PROPERTY["rudder"])
        root = ET.parse(xml_path).getroot()
        self.n_engines = len(root.findall("propulsion/engine"))
        self.thrust_props = (("propulsion/engine/thrust-lbs",) if self.n_engines == 1 else
                             tuple(f"propulsion/engine[{i}]/thrust-lbs" for i in range(self.n_engines)))
        self.n2_props = (("propulsion/engine/n2",) if self.n_engines == 1 else
                         tuple(f"propulsion/engine[{i}]/n2" for i in range(self.n_engines)))
        self.alpha_dot_fns = set(_functions_reading(xml_path, "PITCH", "aero/alphadot-rad_sec"))
        # CLα̇ (lift from α̇, the f15's): the analytic form has none; left out of every read (run_ic
        # reports an α̇ from the accelerations), so CLα and the trims are read without it.
        self.lift_alpha_dot_fns = set(_functions_reading(xml_path, "LIFT", "aero/alphadot-rad_sec"))
        self.helpers = far_field_helpers(root, jt.model)

    # -- JSBSim instances ---------------------------------------------------------------
    def new_trimmed(self, V_mps: float, h_m: float):
        """A fresh instance, air-started, engines running, gear up, FGTrim FULL."""
        jsbsim = _jsbsim()
        fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
        fdm.set_debug_level(0)
        if self.stock:
            fdm.load_model(self.jt.model)
        else:
            m = self.model
            paths = (str(m.aircraft_dir), str(m.engine_dir), str(m.systems_dir))
            if not fdm.load_model_with_paths(m.name, *paths):
                raise ValueError(f"JSBSim could not load {m.aircraft_dir / m.name}")
        fdm["ic/h-sl-ft"] = h_m * M_TO_FT
        fdm["ic/vt-fps"] = V_mps * M_TO_FT
        fdm["ic/psi-true-deg"] = 0.0
        fdm.run_ic()
        fdm.get_propulsion().init_running(-1)
        fdm["gear/gear-cmd-norm"] = 0.0
        fdm["gear/gear-pos-norm"] = 0.0
        fdm.run()
        fdm.do_trim(1)  # FULL
        return fdm

    def check_helpers(self, fdm) -> None:
        """Every far-field helper (:func:`far_field_helpers`) has its constant value in JSBSim, and
        every property the copy holds at 0 (``JetType.held_zero``) is 0."""
        for name, (prop, const, _) in self.helpers.items():
            if abs(fdm[name] - const) > 1e-9:
                raise UnsupportedModel(f"{self.jt.model}: helper {name} = {fdm[name]!r} at {prop} = "
                                       f"{fdm[prop]!r}; expected its far-field value {const!r}")
        for prop in self.jt.held_zero:
            if fdm[prop] != 0.0:
                raise UnsupportedModel(f"{self.jt.model}: {prop} = {fdm[prop]!r}; the copy should hold "
                                       "it at 0")

    def place(self, fdm, *args, **kwargs) -> None:
        """:func:`set_state`; on the direct-channel copy repeated until the surfaces settle (each
        ``run_ic`` moves the rate-limited actuators by one step, at most 60 deg/s x dt)."""
        set_state(fdm, *args, **kwargs)
        if self.stock:
            return
        for _ in range(MAX_SETTLE_CALLS):
            before = [fdm[p] for p in self.pos]
            set_state(fdm, *args, **kwargs)
            if [fdm[p] for p in self.pos] == before:
                return
        raise ValueError(f"{self.jt.model}: surfaces did not settle in {MAX_SETTLE_CALLS} run_ic calls")

    def thrust_lbs(self, fdm) -> float:
        """Thrust of all engines (lbf)."""
        if len(self.thrust_props) == 1:
            return fdm[self.thrust_props[0]]
        return float(sum(fdm[p] for p in self.thrust_props))

    def read(self, fdm) -> dict:
        """Non-dimensional axis coefficients (pitch without Cmα̇) and the independent variables."""
        funcs = self.funcs
        qS = fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"]
        b, c = fdm["metrics/bw-ft"], fdm["metrics/cbarw-ft"]
        norm = {"DRAG": qS, "SIDE": qS, "LIFT": qS, "ROLL": qS * b, "PITCH": qS * c, "YAW": qS * b}
        if self.stock:
            C = np.array([sum(fdm[f] for f in funcs[a] if not f.endswith("Cmadot")) / norm[a] for a in AXES])
        else:
            skip = self.alpha_dot_fns | self.lift_alpha_dot_fns
            C = np.array([sum(fdm[f] for f in funcs[a] if f not in skip) / norm[a] for a in AXES])
        x = np.array([
            fdm["aero/alpha-rad"], fdm["aero/beta-rad"],
            fdm["velocities/p-aero-rad_sec"] * fdm["aero/bi2vel"],
            fdm["velocities/q-aero-rad_sec"] * fdm["aero/ci2vel"],
            fdm["velocities/r-aero-rad_sec"] * fdm["aero/bi2vel"],
            fdm[self.pos[0]], fdm[self.pos[1]], fdm[self.pos[2]],
        ])
        return {"C": C, "x": x, "qS": qS, "mach": fdm["velocities/mach"]}

    def _fn(self, fdm, name: str | None) -> float:
        return fdm[name] if name else 0.0

    def derivatives_at_trim(self, V_mps: float, h_m: float) -> dict:
        """Central-difference derivative matrix dC/dx (6 x 8) at one trim, plus trim data."""
        fdm = self.new_trimmed(V_mps, h_m)
        trim = {
            "alpha": fdm["aero/alpha-rad"], "theta": fdm["attitude/theta-rad"],
            "elevator": fdm[self.pos[0]], "throttle": fdm["fcs/throttle-cmd-norm[0]"],
            "thrust_n": self.thrust_lbs(fdm) * LBF_TO_N,
        }
        self.check_helpers(fdm)
        fdm.suspend_integration()
        base_state = dict(V_mps=V_mps, h_m=h_m, alpha=trim["alpha"], beta=0.0, p=0.0, q=0.0, r=0.0,
                          theta=trim["theta"])
        self.place(fdm, **base_state)
        base = self.read(fdm)
        dC = np.zeros((6, 8))
        dX = np.zeros((8, 8))
        state_keys = ("alpha", "beta", "p", "q", "r")
        deltas = (D_ANGLE, D_ANGLE, D_RATE, D_RATE, D_RATE)
        for j, (k, d) in enumerate(zip(state_keys, deltas)):
            rs = []
            for sgn in (1.0, -1.0):
                st = dict(base_state)
                st[k] = st[k] + sgn * d
                if k == "alpha":
                    st["theta"] = st["theta"] + sgn * d  # keep the flight path level
                self.place(fdm, **st)
                rs.append(self.read(fdm))
            dC[:, j] = rs[0]["C"] - rs[1]["C"]
            dX[:, j] = rs[0]["x"] - rs[1]["x"]
        self.place(fdm, **base_state)
        if self.stock:
            norms = ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")
            for j, prop in zip((5, 6, 7), norms):
                rs = []
                for sgn in (1.0, -1.0):
                    fdm[prop] = sgn * D_NORM
                    fdm.run()
                    rs.append(self.read(fdm))
                fdm[prop] = 0.0
                fdm.run()
                dC[:, j] = rs[0]["C"] - rs[1]["C"]
                dX[:, j] = rs[0]["x"] - rs[1]["x"]
        else:
            # Direct channels: the command in radians; run_ic moves the actuators at once.
            for j, prop in zip((5, 6, 7), self.cmd):
                rs = []
                for sgn in (1.0, -1.0):
                    fdm[prop] = sgn * D_SURFACE_RAD
                    self.place(fdm, **base_state)
                    rs.append(self.read(fdm))
                fdm[prop] = 0.0
                self.place(fdm, **base_state)
                dC[:, j] = rs[0]["C"] - rs[1]["C"]
                dX[:, j] = rs[0]["x"] - rs[1]["x"]
        # Each perturbation may move other inputs too (the yaw damper moves the rudder with r):
        # solve dC = D dX for all columns at once instead of dividing column by column.
        D = np.linalg.solve(dX.T, dC.T).T

        # |β| and |δe| drag terms and induced drag: value of the coefficient function / its input.
        if self.stock:
            cd_beta, cd_de, cd_i, cm_adot_fn = ("aero/coefficient/CDbeta", "aero/coefficient/CDde",
                                                "aero/coefficient/CDi", "aero/coefficient/Cmadot")
            cd_beta_fns, cd_de_fns, cd_i_fns = [cd_beta], [cd_de], [cd_i]
        else:
            cd_beta_fns = _beta_table_functions(self.xml_path)
            cd_de_fns = _functions_reading(self.xml_path, "DRAG", "fcs/mag-elevator-pos-rad")
            cd_i_fns = _functions_reading(self.xml_path, "DRAG", "aero/cl-squared")
            cm_adot_fns = sorted(self.alpha_dot_fns)
            if len(cm_adot_fns) > 1:
                raise UnsupportedModel(f"{self.jt.model}: several alpha-dot pitch terms {cm_adot_fns}")
            cm_adot_fn = cm_adot_fns[0] if cm_adot_fns else None
        self.place(fdm, **dict(base_state, beta=2.0 * DEG_TO_RAD))
        r = self.read(fdm)
        cd_beta_abs = sum(fdm[f] for f in cd_beta_fns) / r["qS"] / abs(r["x"][1])
        self.place(fdm, **base_state)
        if self.stock:
            cd_de_abs = fdm[cd_de] / base["qS"] / abs(base["x"][5])
            k_ind = fdm[cd_i] / base["qS"] / fdm["aero/cl-squared"]
        else:
            # mag-elevator-pos-rad: |δe| where the stock FCS wrote elevator-pos-rad (0 for the T38,
            # whose FCS never did, and neither does the copy: its CDde stays 0 on both backends).
            mag = fdm["fcs/mag-elevator-pos-rad"]
            cd_de_abs = (sum(fdm[f] for f in cd_de_fns) / base["qS"] / mag) if (cd_de_fns and mag) else 0.0
            k_ind = sum(fdm[f] for f in cd_i_fns) / base["qS"] / fdm["aero/cl-squared"] if cd_i_fns else 0.0
        # Cmα̇: needs a non-zero α̇, which JSBSim computes from the accelerations: let it fly a
        # few steps after a pitch-rate kick and divide the function value by its inputs.
        fdm.resume_integration()
        self.place(fdm, **dict(base_state, q=0.1))
        for _ in range(6):
            fdm.run()
        adot = fdm["aero/alphadot-rad_sec"]
        cm_adot = self._fn(fdm, cm_adot_fn) / (
            fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"] * fdm["metrics/cbarw-ft"]
            * fdm["aero/ci2vel"] * adot)
        return {"D": D, "base": base, "trim": trim, "cd_beta_abs": cd_beta_abs,
                "cd_de_abs": cd_de_abs, "k_ind": k_ind, "cm_adot": cm_adot}

    def alpha_tables(self, k_ind: float) -> tuple[list[float], list[float]]:
        """CL(α) and CD0(α) at δe = 0, β = 0, zero rates (middle trim speed and altitude)."""
        V, h = self.jt.trim_speeds_mps[1], self.jt.trim_altitude_m
        fdm = self.new_trimmed(V, h)
        fdm.suspend_integration()
        fdm["fcs/pitch-trim-cmd-norm"] = 0.0
        fdm["fcs/elevator-cmd-norm"] = 0.0
        cl, cd0 = [], []
        for a in ALPHA_BREAKPOINTS_RAD:
            self.place(fdm, V, h, a, 0.0, 0.0, 0.0, 0.0, a)
            r = self.read(fdm)
            assert abs(r["x"][5]) < 1e-12 and abs(r["x"][0] - a) < 1e-9, r["x"]
            CD, CL = r["C"][0], r["C"][2]
            cl.append(CL)
            cd0.append(CD - k_ind * CL**2)
        return cl, cd0

    def engine_speeds_alts(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The thrust map's speed and altitude breakpoints (the data's envelope)."""
        if self.stock:
            return A4_ENGINE_SPEEDS_MPS, A4_ENGINE_ALTS_M
        return self.jt.engine_speeds_mps, self.jt.engine_altitudes_m

    def engine_map(self) -> np.ndarray:
        """Steady thrust (N), shape (n_alt, n_speed, n_throttle)."""
        V0, h0 = self.jt.trim_speeds_mps[1], self.jt.trim_altitude_m
        speeds, alts = self.engine_speeds_alts()
        fdm = self.new_trimmed(V0, h0)
        fdm.run()
        T = np.zeros((len(alts), len(speeds), len(THROTTLE_GRID)))
        for k, thr in enumerate(THROTTLE_GRID):
            self.place(fdm, V0, h0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.05)
            fdm["fcs/throttle-cmd-norm[0]"] = thr
            for _ in range(SETTLE_STEPS):
                fdm.run()
            n2 = [fdm[p] for p in self.n2_props]
            for i, h in enumerate(alts):
                for j, V in enumerate(speeds):
                    self.place(fdm, V, h, 0.05, 0.0, 0.0, 0.0, 0.0, 0.05)  # run_ic keeps N2
                    assert all(abs(fdm[p] - v) < 1e-9 for p, v in zip(self.n2_props, n2))
                    T[i, j, k] = self.thrust_lbs(fdm) * LBF_TO_N
        return T

    def spool_t63(self, steps=SPOOL_STEPS) -> list[float]:
        """t63 (s) of thrust after throttle steps relative to the middle trim's throttle."""
        out = []
        for d in steps:
            fdm = self.new_trimmed(self.jt.trim_speeds_mps[1], self.jt.trim_altitude_m)
            fdm.run()
            thr0 = fdm["fcs/throttle-cmd-norm[0]"]
            T0 = self.thrust_lbs(fdm)
            fdm["fcs/throttle-cmd-norm[0]"] = thr0 + d
            dt = fdm.get_delta_t()
            Ts = []
            for _ in range(SPOOL_RECORD_STEPS):
                fdm.run()
                Ts.append(self.thrust_lbs(fdm))
            Ts = np.array(Ts)
            frac = (Ts - T0) / (Ts[-1] - T0)
            i = int(np.argmax(frac >= 0.632))
            # linear interpolation between samples i-1 and i (sample i is at (i+1) dt)
            f0 = frac[i - 1] if i > 0 else 0.0
            t = dt * (i + (0.632 - f0) / (frac[i] - f0))
            out.append(float(t))
        return out


def _adot_coefficient(ex: Extractor, fdm, name: str, V_mps: float, h_m: float) -> float:
    """An α̇ term's coefficient (per unit α̇ c̄/2V): its value after a pitch-rate kick over its inputs."""
    trim = {"alpha": fdm["aero/alpha-rad"], "theta": fdm["attitude/theta-rad"]}
    fdm.resume_integration()
    ex.place(fdm, V_mps, h_m, trim["alpha"], 0.0, 0.0, 0.1, 0.0, trim["theta"])
    for _ in range(6):
        fdm.run()
    return fdm[name] / (fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"] * fdm["aero/ci2vel"]
                        * fdm["aero/alphadot-rad_sec"])


def _fmt(v) -> str:
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(round(float(v), 10) + 0.0)  # + 0.0 turns -0.0 into 0.0


def _engine_names(xml_path: Path) -> str:
    names = [e.get("file") for e in ET.parse(xml_path).getroot().findall("propulsion/engine")]
    return names[0] if len(names) == 1 else f"{len(names)} x {names[0]}"


def build(xml_path: Path, jt: JetType | None = None) -> tuple[str, dict]:
    """The toml text of one type and a report (trims, spreads, spool); default type: the A4."""
    jsbsim = _jsbsim()
    jt = JET_TYPES["A4"] if jt is None else jt
    ex = Extractor(jt, xml_path)
    speeds = A4_TRIM_SPEEDS_MPS if ex.stock else jt.trim_speeds_mps
    alt = A4_TRIM_ALT_M if ex.stock else jt.trim_altitude_m
    per_trim = [ex.derivatives_at_trim(V, alt) for V in speeds]
    Ds = np.array([t["D"] for t in per_trim])
    mach = np.array([t["base"]["mach"] for t in per_trim])
    Dm = Ds.mean(axis=0)
    spread = Ds.max(axis=0) - Ds.min(axis=0)
    names_x = ("alpha", "beta", "p", "q", "r", "de", "da", "dr")
    names_c = ("CD", "CY", "CL", "Cl", "Cm", "Cn")
    # Mach-scheduled control derivatives: least-squares line over the three trims.
    cl_da_m, cl_da_0 = np.polyfit(mach, Ds[:, 3, 6], 1)
    cm_de_m, cm_de_0 = np.polyfit(mach, Ds[:, 4, 5], 1)
    # Clβ that changes with α (the T38's table): the line Clβ = a + b α over the trims, kept as
    # the optional Cl_beta_alpha = b when Clβ varies by more than CL_BETA_ALPHA_MIN_SPREAD.
    alphas = np.array([t["trim"]["alpha"] for t in per_trim])
    cl_beta = Dm[3, 1]
    cl_beta_alpha = None
    if not ex.stock and spread[3, 1] > CL_BETA_ALPHA_MIN_SPREAD:
        cl_beta_alpha, cl_beta = np.polyfit(alphas, Ds[:, 3, 1], 1)
    k_ind = float(np.mean([t["k_ind"] for t in per_trim]))
    cl_tab, cd0_tab = ex.alpha_tables(k_ind)
    # Cm0 from the trims: residual of the linear pitch model at the base state.
    cm0 = np.mean([t["base"]["C"][4] - Dm[4, 0] * t["base"]["x"][0]
                   - (cm_de_0 + cm_de_m * t["base"]["mach"]) * t["base"]["x"][5] for t in per_trim])

    fdm = ex.new_trimmed(speeds[1], alt)
    ex.check_helpers(fdm)
    span_ft = fdm["metrics/bw-ft"]
    for name, (prop, _const, last) in ex.helpers.items():
        if prop == GROUND_EFFECT_PROPERTY:
            # h/b at the envelope floor, less 10 m (33 ft) for the height of the reference point
            floor = (min(ex.engine_speeds_alts()[1]) * M_TO_FT - 33.0) / span_ft
            if floor <= last:
                raise UnsupportedModel(f"{jt.model}: {name} is not at its far-field value at the envelope "
                                       f"floor (h/b = {floor:.2f} <= {last:g})")
    lift_adot = {}
    for name in sorted(ex.lift_alpha_dot_fns):
        fdm_n = ex.new_trimmed(speeds[1], alt)
        fdm_n.suspend_integration()
        lift_adot[name] = _adot_coefficient(ex, fdm_n, name, speeds[1], alt)
    cg = np.array([fdm["inertia/cg-x-in"], fdm["inertia/cg-y-in"], fdm["inertia/cg-z-in"]])
    rp = np.array([fdm["metrics/aero-rp-x-in"], fdm["metrics/aero-rp-y-in"], fdm["metrics/aero-rp-z-in"]])
    root = ET.parse(xml_path).getroot()
    if ex.stock:
        loc = root.find("propulsion/engine/thruster/location")
        thr_loc = np.array([float(loc.find(a).text) for a in ("x", "y", "z")])
        assert loc.get("unit") == "IN"
    else:  # the mean thrust point of all engines (thrust along body x)
        locs = []
        for loc in root.findall("propulsion/engine/thruster/location"):
            if loc.get("unit", "IN") != "IN":
                raise UnsupportedModel(f"{jt.model}: thruster location in {loc.get('unit')}; expected IN")
            locs.append([float(loc.find(a).text) for a in ("x", "y", "z")])
        thr_loc = np.mean(np.array(locs), axis=0)
    # Structural frame (x aft, y right, z up, inches) -> body axes (x fwd, y right, z down, m).
    to_body = np.array([-1.0, 1.0, -1.0]) * IN_TO_M
    aero_off = (rp - cg) * to_body
    thr_off = (thr_loc - cg) * to_body

    T = ex.engine_map()
    t63 = ex.spool_t63()
    eng_speeds, eng_alts = ex.engine_speeds_alts()

    aero = {
        "alpha_table_rad": list(ALPHA_BREAKPOINTS_RAD),
        "CL_alpha_table": cl_tab, "CD0_alpha_table": cd0_tab,
        "CL_q": Dm[2, 3], "CL_de": Dm[2, 5],
        "CD_induced_k": k_ind,
        "CD_beta_abs": np.mean([t["cd_beta_abs"] for t in per_trim]),
        "CD_de_abs": np.mean([t["cd_de_abs"] for t in per_trim]),
        "CY_beta": Dm[1, 1], "CY_p": Dm[1, 2], "CY_r": Dm[1, 4], "CY_da": Dm[1, 6], "CY_dr": Dm[1, 7],
        "Cl_beta": cl_beta, "Cl_p": Dm[3, 2], "Cl_r": Dm[3, 4], "Cl_da": cl_da_0,
        "Cl_da_mach": cl_da_m, "Cl_dr": Dm[3, 7],
        "Cm0": cm0, "Cm_alpha": Dm[4, 0], "Cm_q": Dm[4, 3],
        "Cm_adot": np.mean([t["cm_adot"] for t in per_trim]),
        "Cm_de": cm_de_0, "Cm_de_mach": cm_de_m,
        "Cn_beta": Dm[5, 1], "Cn_p": Dm[5, 2], "Cn_r": Dm[5, 4], "Cn_da": Dm[5, 6], "Cn_dr": Dm[5, 7],
        "aero_ref_offset_m": aero_off,
        "alpha_max_rad": ALPHA_MAX_RAD,
    }
    if cl_beta_alpha is not None:
        aero["Cl_beta_alpha"] = cl_beta_alpha
    mass = {
        "mass_kg": fdm["inertia/mass-slugs"] * SLUG_TO_KG,
        "Ixx_kgm2": fdm["inertia/ixx-slugs_ft2"] * SLUGFT2_TO_KGM2,
        "Iyy_kgm2": fdm["inertia/iyy-slugs_ft2"] * SLUGFT2_TO_KGM2,
        "Izz_kgm2": fdm["inertia/izz-slugs_ft2"] * SLUGFT2_TO_KGM2,
        # JSBSim's inertia/ixz-slugs_ft2 is the matrix element J13 = -Ixz (JSBSim's FGMassBalance class:
        # GetIxz() returns mJ(1,3), while GetIxy() and GetIyz() return -mJ(1,2) and -mJ(2,3)); the
        # data file holds the product of inertia Ixz = integral of x z dm, so the element negated.
        "Ixz_kgm2": -fdm["inertia/ixz-slugs_ft2"] * SLUGFT2_TO_KGM2,
    }
    geometry = {
        "wing_area_m2": fdm["metrics/Sw-sqft"] * FT2_TO_M2,
        "span_m": fdm["metrics/bw-ft"] * FT_TO_M,
        "chord_m": fdm["metrics/cbarw-ft"] * FT_TO_M,
    }
    engine = {
        "throttle_table": list(THROTTLE_GRID),
        "speed_table_mps": list(eng_speeds),
        "altitude_table_m": list(eng_alts),
        "thrust_table_n": T,
        # choice: first-order lag = mean t63 of (±0.05, ±0.1, ±0.2) throttle steps at the middle trim
        "spool_tau_s": float(np.mean(t63)),
        "thrust_offset_m": thr_off,
        "throttle_min": 0.0, "throttle_max": 1.0,
    }
    if ex.helpers:
        helper_note = ", ".join(f"{n.rsplit('/', 1)[-1]} = {c:g}" for n, (_, c, _) in ex.helpers.items())
    if ex.stock:
        header = [
            "# GENERATED by scripts/extract_a4_data.py -- do not edit by hand.",
            f"# Source: stock JSBSim A4 (aircraft/A4/A4.xml, engine J52) from jsbsim {jsbsim.__version__}.",
        ]
    else:
        header = [
            f"# GENERATED by python -m aircraft.extract {jt.model} -- do not edit by hand.",
            f"# Source: JSBSim {jt.model} (aircraft/{jt.model}/{jt.model}.xml, "
            f"engines {_engine_names(xml_path)}) "
            f"from jsbsim {jsbsim.__version__},",
            "# read off the project's copy (aircraft/jsbsim_model.py) at aero scale 1, "
            "surfaces DRIVEN DIRECTLY:",
            f"# {jt.note}.",
        ]
        if ex.helpers:
            header.append(f"# Helper functions at their far-field / clean values (checked at every trim): "
                          f"{helper_note}.")
        for name, v in lift_adot.items():
            header.append(f"# NOT REPRESENTED: {name} (lift from alpha-dot, CL_adot = {v:.4g} /rad), "
                          "which the analytic form has no term for.")
    lines = [
        *header,
        f"# Derivatives: central differences at FGTrim FULL trims, {alt:.0f} m, "
        f"{', '.join(f'{v:.0f}' for v in speeds)} m/s (Mach {', '.join(f'{m:.3f}' for m in mach)}).",
        "# SI units and radians; body axes x fwd, y right, z down; offsets from the CG.",
        f"# Spool t63 of throttle steps +-0.05, +-0.1, +-0.2 (s): {', '.join(f'{t:.3f}' for t in t63)}.",
        "# Force coefficients in wind axes, moment coefficients about the aero reference point.",
        "",
        f'name = "{jt.name}"',
        "",
        "[mass]",
        *(f"{k} = {_fmt(v)}" for k, v in mass.items()),
        "",
        "[geometry]",
        *(f"{k} = {_fmt(v)}" for k, v in geometry.items()),
        "",
        "[aero]",
        *(f"{k} = {_fmt(v)}" for k, v in aero.items()),
        "",
        "[engine]",
        *(f"{k} = {_fmt(v)}" for k, v in engine.items() if k != "thrust_table_n"),
        "# thrust_table_n[altitude][speed][throttle], newtons",
        "thrust_table_n = [\n" + ",\n".join(
            "  [\n" + ",\n".join("    " + _fmt(row) for row in plane) + "\n  ]" for plane in T) + "\n]",
        "",
    ]
    if ex.stock:
        lines += [
            "[limits]",
            "elevator_min_rad = -0.35  # A4 FCS aerosurface_scale range",
            "elevator_max_rad = 0.30",
            "aileron_max_rad = 0.35",
            "rudder_max_rad = 0.35",
            "surface_rate_rps = 1.0472  # project choice: 60 deg/s on all surfaces",
            "",
        ]
    else:
        lim = jt.limits
        lines += [
            "[limits]",
            f"elevator_min_rad = {_fmt(lim.elevator_min_rad)}  # aircraft/jet_types.py: the stock FCS travel",
            f"elevator_max_rad = {_fmt(lim.elevator_max_rad)}",
            f"aileron_max_rad = {_fmt(lim.aileron_max_rad)}",
            f"rudder_max_rad = {_fmt(lim.rudder_max_rad)}",
            f"surface_rate_rps = {_fmt(lim.surface_rate_rps)}  # project choice: 60 deg/s on all surfaces",
            "",
            "[envelope]",
            "# Where the data hold: the thrust map's speeds and altitudes; the trims the derivatives",
            "# were read at (aircraft/jet_types.py, docs/aircraft.md).",
            f"speed_range_mps = {_fmt([eng_speeds[0], eng_speeds[-1]])}",
            f"altitude_range_m = {_fmt([eng_alts[0], eng_alts[-1]])}",
            f"trim_speeds_mps = {_fmt(list(speeds))}",
            f"trim_altitude_m = {_fmt(alt)}",
            "",
        ]
    report = {"mach": mach, "spread": spread, "names_x": names_x, "names_c": names_c, "Ds": Ds,
              "trims": [t["trim"] for t in per_trim], "t63": t63, "speeds": speeds}
    return "\n".join(lines), report


def _resolve(model: str) -> str:
    for m in SUPPORTED_MODELS:
        if m.lower() == model.lower():
            return m
    return model


def main(argv: list[str] | None = None, prog: str = "python -m aircraft.extract") -> int:
    """CLI entry point: returns the exit status (0; 2 for an unsupported model or a bad path)."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("model", help=f"JSBSim model name, one of {list(SUPPORTED_MODELS)}")
    ap.add_argument("--out", type=Path, default=None,
                    help="output toml (default data/aircraft/<model lower case>.toml)")
    args = ap.parse_args(argv)
    model = _resolve(args.model)
    out = args.out if args.out is not None else (
        Path(__file__).resolve().parents[1] / "data" / "aircraft" / f"{model.lower()}.toml")
    try:
        xml_path = check_supported(model)
        text, rep = build(xml_path, JET_TYPES[model])
    except (ValueError, OSError) as exc:
        msg = " ".join(str(exc).split())
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return 2
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, text)
    print(f"wrote {out}")
    print("Mach at trims:", np.round(rep["mach"], 4), " spool t63 (s):", np.round(rep["t63"], 3))
    for t, V in zip(rep["trims"], rep["speeds"]):
        print(f"JSBSim trim {V:.0f} m/s: alpha {np.degrees(t['alpha']):.3f} deg, elevator "
              f"{t['elevator']:.4f} rad, throttle {t['throttle']:.4f}, thrust {t['thrust_n']:.0f} N")
    big = np.argwhere(rep["spread"] > 1e-6)
    for i, j in big:
        print(f"d{rep['names_c'][i]}/d{rep['names_x'][j]} varies over the trims:",
              np.round(rep["Ds"][:, i, j], 5))
    return 0


if __name__ == "__main__":
    sys.exit(main())
