"""Read the analytic A4 model off the stock JSBSim A4 and write ``data/aircraft/a4.toml``.

Usage::

    python scripts/extract_a4_data.py [--out data/aircraft/a4.toml]

What it does (all in JSBSim, stock ``A4`` from the jsbsim wheel):

1. trims the A4 (FGTrim FULL, gear up) at 130, 150 and 170 m/s, 3000 m;
2. at each trim, freezes the state (``run_ic`` with integration suspended) and perturbs
   α, β, p, q, r, δe, δa, δr one at a time (central differences; the denominators are
   the values JSBSim actually reports after the perturbation, e.g. the surface position
   after the FCS); the coefficients are the sums of the ``aero/coefficient/*`` functions
   of each ``<axis>`` divided by q̄S (forces) or q̄Sb / q̄Sc̄ (moments about the aero
   reference point);
3. derivatives that JSBSim tables in Mach (Clδa, Cmδe) are fitted as a + b·M over the three
   trims, the others averaged (the spread is printed);
4. samples CL(α) and CD0(α) = CD − k CL² at a few α breakpoints (δe = 0, β = 0, no rates);
   k, the |β| and |δe| drag terms and Cmα̇ are read as the value of their coefficient
   function divided by its (non-zero) input, because |·| terms have no central difference;
5. measures the J52 steady thrust over throttle × speed × altitude (spool settled, then
   ``run_ic`` at each flight condition, which keeps N2), and the spool time constant
   (t63 of thrust for small throttle steps).

The output is deterministic for a given jsbsim version.
"""
from __future__ import annotations

import argparse
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from simbase.files import atomic_write_text
from simbase.units import DEG_TO_RAD, FT2_TO_M2, FT_TO_M, LBF_TO_N, M_TO_FT, SLUG_TO_KG, SLUGFT2_TO_KGM2

IN_TO_M = FT_TO_M / 12.0
TRIM_SPEEDS_MPS = (130.0, 150.0, 170.0)
TRIM_ALT_M = 3000.0
ALPHA_BREAKPOINTS_RAD = (-0.20, -0.10, 0.0, 0.05, 0.10, 0.15, 0.20, 0.26, 0.35, 0.45)
ALPHA_MAX_RAD = 0.349  # choice: 20 deg validity limit (CL table peaks at 0.26 rad; FDMError beyond)
THROTTLE_GRID = tuple(np.round(np.linspace(0.0, 1.0, 21), 3))
ENGINE_SPEEDS_MPS = (110.0, 130.0, 150.0, 170.0, 190.0)
ENGINE_ALTS_M = (2000.0, 2500.0, 3000.0, 3500.0, 4000.0)
D_ANGLE = 0.25 * DEG_TO_RAD  # perturbation of α, β
D_RATE = 0.02  # rad/s, perturbation of p, q, r
D_NORM = 0.05  # normalised stick perturbation of each surface command
AXES = ("DRAG", "SIDE", "LIFT", "ROLL", "PITCH", "YAW")


def _jsbsim():
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    import jsbsim

    return jsbsim


def axis_functions(xml_path: Path) -> dict[str, list[str]]:
    """Coefficient-function property names of each aerodynamic axis of a JSBSim file."""
    root = ET.parse(xml_path).getroot()
    out = {}
    for axis in root.find("aerodynamics").findall("axis"):
        out[axis.get("name").upper()] = [f.get("name") for f in axis.findall("function")]
    return out


def new_trimmed(V_mps: float, h_m: float):
    jsbsim = _jsbsim()
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    fdm.load_model("A4")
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


def set_state(fdm, V_mps, h_m, alpha, beta, p, q, r, theta):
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


def read(fdm, funcs) -> dict:
    """Non-dimensional axis coefficients (pitch without Cmα̇) and the independent variables."""
    qS = fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"]
    b, c = fdm["metrics/bw-ft"], fdm["metrics/cbarw-ft"]
    norm = {"DRAG": qS, "SIDE": qS, "LIFT": qS, "ROLL": qS * b, "PITCH": qS * c, "YAW": qS * b}
    C = np.array([sum(fdm[f] for f in funcs[a] if not f.endswith("Cmadot")) / norm[a] for a in AXES])
    x = np.array([
        fdm["aero/alpha-rad"], fdm["aero/beta-rad"],
        fdm["velocities/p-aero-rad_sec"] * fdm["aero/bi2vel"],
        fdm["velocities/q-aero-rad_sec"] * fdm["aero/ci2vel"],
        fdm["velocities/r-aero-rad_sec"] * fdm["aero/bi2vel"],
        fdm["fcs/elevator-pos-rad"], fdm["fcs/left-aileron-pos-rad"], fdm["fcs/rudder-pos-rad"],
    ])
    return {"C": C, "x": x, "qS": qS, "mach": fdm["velocities/mach"]}


def derivatives_at_trim(V_mps: float, h_m: float, funcs) -> dict:
    """Central-difference derivative matrix dC/dx (6 x 8) at one trim, plus trim data."""
    fdm = new_trimmed(V_mps, h_m)
    trim = {
        "alpha": fdm["aero/alpha-rad"], "theta": fdm["attitude/theta-rad"],
        "elevator": fdm["fcs/elevator-pos-rad"], "throttle": fdm["fcs/throttle-cmd-norm[0]"],
        "thrust_n": fdm["propulsion/engine/thrust-lbs"] * LBF_TO_N,
    }
    fdm.suspend_integration()
    base_state = dict(V_mps=V_mps, h_m=h_m, alpha=trim["alpha"], beta=0.0, p=0.0, q=0.0, r=0.0,
                      theta=trim["theta"])
    set_state(fdm, **base_state)
    base = read(fdm, funcs)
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
            set_state(fdm, **st)
            rs.append(read(fdm, funcs))
        dC[:, j] = rs[0]["C"] - rs[1]["C"]
        dX[:, j] = rs[0]["x"] - rs[1]["x"]
    set_state(fdm, **base_state)
    for j, prop in zip((5, 6, 7), ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")):
        rs = []
        for sgn in (1.0, -1.0):
            fdm[prop] = sgn * D_NORM
            fdm.run()
            rs.append(read(fdm, funcs))
        fdm[prop] = 0.0
        fdm.run()
        dC[:, j] = rs[0]["C"] - rs[1]["C"]
        dX[:, j] = rs[0]["x"] - rs[1]["x"]
    # Each perturbation may move other inputs too (the yaw damper moves the rudder with r):
    # solve dC = D dX for all columns at once instead of dividing column by column.
    D = np.linalg.solve(dX.T, dC.T).T

    # |β| and |δe| drag terms and induced drag: value of the coefficient function / its input.
    set_state(fdm, **dict(base_state, beta=2.0 * DEG_TO_RAD))
    r = read(fdm, funcs)
    cd_beta_abs = fdm["aero/coefficient/CDbeta"] / r["qS"] / abs(r["x"][1])
    set_state(fdm, **base_state)
    cd_de_abs = fdm["aero/coefficient/CDde"] / base["qS"] / abs(base["x"][5])
    k_ind = fdm["aero/coefficient/CDi"] / base["qS"] / fdm["aero/cl-squared"]
    # Cmα̇: needs a non-zero α̇, which JSBSim computes from the accelerations: let it fly a
    # few steps after a pitch-rate kick and divide the function value by its inputs.
    fdm.resume_integration()
    set_state(fdm, **dict(base_state, q=0.1))
    for _ in range(6):
        fdm.run()
    adot = fdm["aero/alphadot-rad_sec"]
    cm_adot = fdm["aero/coefficient/Cmadot"] / (
        fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"] * fdm["metrics/cbarw-ft"] * fdm["aero/ci2vel"] * adot)
    return {"D": D, "base": base, "trim": trim, "cd_beta_abs": cd_beta_abs,
            "cd_de_abs": cd_de_abs, "k_ind": k_ind, "cm_adot": cm_adot}


def alpha_tables(funcs, k_ind: float) -> tuple[list[float], list[float]]:
    """CL(α) and CD0(α) at δe = 0, β = 0, zero rates (150 m/s, 3000 m)."""
    fdm = new_trimmed(150.0, TRIM_ALT_M)
    fdm.suspend_integration()
    fdm["fcs/pitch-trim-cmd-norm"] = 0.0
    fdm["fcs/elevator-cmd-norm"] = 0.0
    cl, cd0 = [], []
    for a in ALPHA_BREAKPOINTS_RAD:
        set_state(fdm, 150.0, TRIM_ALT_M, a, 0.0, 0.0, 0.0, 0.0, a)
        r = read(fdm, funcs)
        assert abs(r["x"][5]) < 1e-12 and abs(r["x"][0] - a) < 1e-9, r["x"]
        CD, CL = r["C"][0], r["C"][2]
        cl.append(CL)
        cd0.append(CD - k_ind * CL**2)
    return cl, cd0


def engine_map() -> np.ndarray:
    """Steady thrust (N), shape (n_alt, n_speed, n_throttle)."""
    fdm = new_trimmed(150.0, TRIM_ALT_M)
    fdm.run()
    T = np.zeros((len(ENGINE_ALTS_M), len(ENGINE_SPEEDS_MPS), len(THROTTLE_GRID)))
    for k, thr in enumerate(THROTTLE_GRID):
        set_state(fdm, 150.0, TRIM_ALT_M, 0.05, 0.0, 0.0, 0.0, 0.0, 0.05)
        fdm["fcs/throttle-cmd-norm[0]"] = thr
        for _ in range(480):  # 4 s: N2 ramps at most 40 % at 22.5 %/s
            fdm.run()
        n2 = fdm["propulsion/engine/n2"]
        for i, h in enumerate(ENGINE_ALTS_M):
            for j, V in enumerate(ENGINE_SPEEDS_MPS):
                set_state(fdm, V, h, 0.05, 0.0, 0.0, 0.0, 0.0, 0.05)  # run_ic keeps N2
                assert abs(fdm["propulsion/engine/n2"] - n2) < 1e-9
                T[i, j, k] = fdm["propulsion/engine/thrust-lbs"] * LBF_TO_N
    return T


def spool_t63(steps=(0.05, -0.05, 0.1, -0.1, 0.2, -0.2)) -> list[float]:
    """t63 (s) of thrust after throttle steps relative to the 150 m/s trim throttle."""
    out = []
    for d in steps:
        fdm = new_trimmed(150.0, TRIM_ALT_M)
        fdm.run()
        thr0 = fdm["fcs/throttle-cmd-norm[0]"]
        T0 = fdm["propulsion/engine/thrust-lbs"]
        fdm["fcs/throttle-cmd-norm[0]"] = thr0 + d
        dt = fdm.get_delta_t()
        Ts = []
        for _ in range(600):
            fdm.run()
            Ts.append(fdm["propulsion/engine/thrust-lbs"])
        Ts = np.array(Ts)
        frac = (Ts - T0) / (Ts[-1] - T0)
        i = int(np.argmax(frac >= 0.632))
        # linear interpolation between samples i-1 and i (sample i is at (i+1) dt)
        f0 = frac[i - 1] if i > 0 else 0.0
        t = dt * (i + (0.632 - f0) / (frac[i] - f0))
        out.append(float(t))
    return out


def _fmt(v) -> str:
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(round(float(v), 10) + 0.0)  # + 0.0 turns -0.0 into 0.0


def build(xml_path: Path) -> tuple[str, dict]:
    jsbsim = _jsbsim()
    funcs = axis_functions(xml_path)
    per_trim = [derivatives_at_trim(V, TRIM_ALT_M, funcs) for V in TRIM_SPEEDS_MPS]
    Ds = np.array([t["D"] for t in per_trim])
    mach = np.array([t["base"]["mach"] for t in per_trim])
    Dm = Ds.mean(axis=0)
    spread = Ds.max(axis=0) - Ds.min(axis=0)
    names_x = ("alpha", "beta", "p", "q", "r", "de", "da", "dr")
    names_c = ("CD", "CY", "CL", "Cl", "Cm", "Cn")
    # Mach-scheduled control derivatives: least-squares line over the three trims.
    cl_da_m, cl_da_0 = np.polyfit(mach, Ds[:, 3, 6], 1)
    cm_de_m, cm_de_0 = np.polyfit(mach, Ds[:, 4, 5], 1)
    k_ind = float(np.mean([t["k_ind"] for t in per_trim]))
    cl_tab, cd0_tab = alpha_tables(funcs, k_ind)
    # Cm0 from the trims: residual of the linear pitch model at the base state.
    cm0 = np.mean([t["base"]["C"][4] - Dm[4, 0] * t["base"]["x"][0]
                   - (cm_de_0 + cm_de_m * t["base"]["mach"]) * t["base"]["x"][5] for t in per_trim])

    fdm = new_trimmed(150.0, TRIM_ALT_M)
    cg = np.array([fdm["inertia/cg-x-in"], fdm["inertia/cg-y-in"], fdm["inertia/cg-z-in"]])
    rp = np.array([fdm["metrics/aero-rp-x-in"], fdm["metrics/aero-rp-y-in"], fdm["metrics/aero-rp-z-in"]])
    root = ET.parse(xml_path).getroot()
    loc = root.find("propulsion/engine/thruster/location")
    thr_loc = np.array([float(loc.find(a).text) for a in ("x", "y", "z")])
    assert loc.get("unit") == "IN"
    # Structural frame (x aft, y right, z up, inches) -> body axes (x fwd, y right, z down, m).
    to_body = np.array([-1.0, 1.0, -1.0]) * IN_TO_M
    aero_off = (rp - cg) * to_body
    thr_off = (thr_loc - cg) * to_body

    T = engine_map()
    t63 = spool_t63()

    aero = {
        "alpha_table_rad": list(ALPHA_BREAKPOINTS_RAD),
        "CL_alpha_table": cl_tab, "CD0_alpha_table": cd0_tab,
        "CL_q": Dm[2, 3], "CL_de": Dm[2, 5],
        "CD_induced_k": k_ind,
        "CD_beta_abs": np.mean([t["cd_beta_abs"] for t in per_trim]),
        "CD_de_abs": np.mean([t["cd_de_abs"] for t in per_trim]),
        "CY_beta": Dm[1, 1], "CY_p": Dm[1, 2], "CY_r": Dm[1, 4], "CY_da": Dm[1, 6], "CY_dr": Dm[1, 7],
        "Cl_beta": Dm[3, 1], "Cl_p": Dm[3, 2], "Cl_r": Dm[3, 4], "Cl_da": cl_da_0,
        "Cl_da_mach": cl_da_m, "Cl_dr": Dm[3, 7],
        "Cm0": cm0, "Cm_alpha": Dm[4, 0], "Cm_q": Dm[4, 3],
        "Cm_adot": np.mean([t["cm_adot"] for t in per_trim]),
        "Cm_de": cm_de_0, "Cm_de_mach": cm_de_m,
        "Cn_beta": Dm[5, 1], "Cn_p": Dm[5, 2], "Cn_r": Dm[5, 4], "Cn_da": Dm[5, 6], "Cn_dr": Dm[5, 7],
        "aero_ref_offset_m": aero_off,
        "alpha_max_rad": ALPHA_MAX_RAD,
    }
    mass = {
        "mass_kg": fdm["inertia/mass-slugs"] * SLUG_TO_KG,
        "Ixx_kgm2": fdm["inertia/ixx-slugs_ft2"] * SLUGFT2_TO_KGM2,
        "Iyy_kgm2": fdm["inertia/iyy-slugs_ft2"] * SLUGFT2_TO_KGM2,
        "Izz_kgm2": fdm["inertia/izz-slugs_ft2"] * SLUGFT2_TO_KGM2,
        # JSBSim's ixz property follows its own sign convention; the A4 file has 0.
        "Ixz_kgm2": fdm["inertia/ixz-slugs_ft2"] * SLUGFT2_TO_KGM2,
    }
    geometry = {
        "wing_area_m2": fdm["metrics/Sw-sqft"] * FT2_TO_M2,
        "span_m": fdm["metrics/bw-ft"] * FT_TO_M,
        "chord_m": fdm["metrics/cbarw-ft"] * FT_TO_M,
    }
    engine = {
        "throttle_table": list(THROTTLE_GRID),
        "speed_table_mps": list(ENGINE_SPEEDS_MPS),
        "altitude_table_m": list(ENGINE_ALTS_M),
        "thrust_table_n": T,
        # choice: first-order lag = mean t63 of (±0.05, ±0.1, ±0.2) throttle steps at 150 m/s
        "spool_tau_s": float(np.mean(t63)),
        "thrust_offset_m": thr_off,
        "throttle_min": 0.0, "throttle_max": 1.0,
    }
    lines = [
        "# GENERATED by scripts/extract_a4_data.py -- do not edit by hand.",
        f"# Source: stock JSBSim A4 (aircraft/A4/A4.xml, engine J52) from jsbsim {jsbsim.__version__}.",
        f"# Derivatives: central differences at FGTrim FULL trims, {TRIM_ALT_M:.0f} m, "
        f"{', '.join(f'{v:.0f}' for v in TRIM_SPEEDS_MPS)} m/s (Mach {', '.join(f'{m:.3f}' for m in mach)}).",
        "# SI units and radians; body axes x fwd, y right, z down; offsets from the CG.",
        f"# Spool t63 of throttle steps +-0.05, +-0.1, +-0.2 (s): {', '.join(f'{t:.3f}' for t in t63)}.",
        "# Force coefficients in wind axes, moment coefficients about the aero reference point.",
        "",
        'name = "a4"',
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
        "[limits]",
        "elevator_min_rad = -0.35  # A4 FCS aerosurface_scale range",
        "elevator_max_rad = 0.30",
        "aileron_max_rad = 0.35",
        "rudder_max_rad = 0.35",
        "surface_rate_rps = 1.0472  # project choice: 60 deg/s on all surfaces",
        "",
    ]
    report = {"mach": mach, "spread": spread, "names_x": names_x, "names_c": names_c, "Ds": Ds,
              "trims": [t["trim"] for t in per_trim], "t63": t63}
    return "\n".join(lines), report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "data" / "aircraft" / "a4.toml")
    args = ap.parse_args(argv)
    try:
        jsbsim = _jsbsim()
        xml_path = Path(jsbsim.get_default_root_dir()) / "aircraft" / "A4" / "A4.xml"
        if not xml_path.is_file():
            raise ValueError(f"stock A4 not found at {xml_path}")
        text, rep = build(xml_path)
    except (ValueError, OSError) as exc:
        print(f"extract_a4_data: error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, text)
    print(f"wrote {args.out}")
    print("Mach at trims:", np.round(rep["mach"], 4), " spool t63 (s):", np.round(rep["t63"], 3))
    for t, V in zip(rep["trims"], TRIM_SPEEDS_MPS):
        print(f"JSBSim trim {V:.0f} m/s: alpha {np.degrees(t['alpha']):.3f} deg, elevator "
              f"{t['elevator']:.4f} rad, throttle {t['throttle']:.4f}, thrust {t['thrust_n']:.0f} N")
    big = np.argwhere(rep["spread"] > 1e-6)
    for i, j in big:
        print(f"d{rep['names_c'][i]}/d{rep['names_x'][j]} varies over the trims:",
              np.round(rep["Ds"][:, i, j], 5))
    return 0


if __name__ == "__main__":
    sys.exit(main())
