"""Mixed fleets: the types beside the A4 (aircraft.extract, aircraft.jet_types, docs/aircraft.md).

Fast: the extraction refuses what it cannot represent (exit 2, one line); every shipped data
file loads with a sane ``[envelope]``; the analytic trim at each type's middle speed reproduces
its cross-validation CSV row; a JSBSim fleet of each type trims and holds level flight with all
engines on one throttle. Slow: the cross-validation of every new type, re-run.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aircraft import extract
from aircraft.jet_types import JET_TYPES, SUPPORTED_MODELS, jet_type
from aircraft.params import DATA_DIR, load_aircraft
from aircraft.state import S
from aircraft.trim import (
    TARGET_ALPHA_RAD,
    TARGET_ELEVATOR_RAD,
    TARGET_THROTTLE,
    TARGET_WN_REL,
    analyse,
    compare_backends,
)

NEW_TYPES = tuple(m for m in SUPPORTED_MODELS if m != "A4")
CSV_RTOL = 2e-5  # the CSV holds 6 significant digits (scripts/cross_validate.py CSV_FLOAT_FORMAT)


def _csv(model: str) -> pd.DataFrame:
    return pd.read_csv(DATA_DIR / f"cross_validation_{model.lower()}.csv")


@pytest.mark.parametrize("model, missing", [
    ("c172p", "no jet engine"),  # piston engine and propeller
    ("ah1s", "no jet engine"),  # rotorcraft: electric engines driving a rotor
    ("fokker100", "reverser-angle-rad"),  # drag read off the thrust reversers, outside the analytic form
    ("f22", "helper function aero_ref_pt_shift_x"),  # a helper that is not a far-field constant
    ("no_such_model", "no JSBSim model"),
])
def test_unsupported_model_exits_2_with_one_line(model, missing, capsys, tmp_path):
    out = tmp_path / "x.toml"
    assert extract.main([model, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and missing in err and model in err, err
    assert not out.exists()


def test_at_least_three_types_beside_the_a4():
    assert SUPPORTED_MODELS[0] == "A4" and len(NEW_TYPES) >= 3
    assert jet_type("t38") is JET_TYPES["T38"]
    with pytest.raises(ValueError, match="supported"):
        jet_type("c172p")


@pytest.mark.parametrize("model", NEW_TYPES)
def test_shipped_toml_loads_with_a_sane_envelope(model):
    jt = JET_TYPES[model]
    p = load_aircraft(jt.name)
    env, e = p.envelope, p.engine
    assert p.name == jt.name
    assert env.trim_speeds_mps == jt.trim_speeds_mps and env.trim_altitude_m == jt.trim_altitude_m
    lo, hi = env.speed_range_mps
    assert (lo, hi) == (e.speed_table_mps[0], e.speed_table_mps[-1]) and lo < env.trim_speeds_mps[0]
    assert hi > env.trim_speeds_mps[-1] and lo > 50.0 and hi < 340.0  # subsonic, above a jet's stall
    h_lo, h_hi = env.altitude_range_m
    assert h_lo < env.trim_altitude_m < h_hi
    assert (h_lo, h_hi) == (e.altitude_table_m[0], e.altitude_table_m[-1])
    assert p.limits == jt.limits
    assert 1000.0 < p.mass_kg < 400000.0 and p.span_m > 5.0  # a jet trainer .. a wide-body (MD11)
    head = (DATA_DIR / "aircraft" / f"{jt.name}.toml").read_text().splitlines()[:5]
    assert any("DRIVEN DIRECTLY" in line for line in head)  # the header says what is bypassed


def test_ground_effect_helpers_are_their_far_field_constants_at_altitude():
    """The 737's helpers (ground effect of h/b, speedbrake and spoiler factors) are constants of
    the clean configuration at altitude, in JSBSim as in :func:`aircraft.extract.far_field_helpers`."""
    import xml.etree.ElementTree as ET
    from pathlib import Path

    import jsbsim

    root_dir = jsbsim.get_default_root_dir()
    src = Path(root_dir) / "aircraft" / "737" / "737.xml"
    helpers = extract.far_field_helpers(ET.parse(src).getroot(), "737")
    assert set(helpers) == {"aero/function/kCDge", "aero/function/kCLge", "aero/function/kCLsb",
                            "aero/function/kCLsp"}
    assert all(c == 1.0 for _, c, _ in helpers.values())
    fdm = jsbsim.FGFDMExec(root_dir)
    fdm.set_debug_level(0)
    fdm.load_model("737")
    fdm["ic/h-sl-ft"] = 2000.0 / 0.3048  # the envelope floor of every type
    fdm["ic/vt-fps"] = 150.0 / 0.3048
    fdm.run_ic()
    for name, (prop, const, last) in helpers.items():
        assert fdm[name] == const, name
        if prop == extract.GROUND_EFFECT_PROPERTY:
            assert fdm[prop] > 10.0 * last  # far beyond the table's last breakpoint


def test_a4_data_has_no_envelope_table_and_keeps_its_derived_one():
    p = load_aircraft("a4")
    assert p.declared_envelope is None and p.aero.Cl_beta_alpha == 0.0
    assert p.envelope.speed_range_mps == (110.0, 190.0) and p.envelope.altitude_range_m == (2000.0, 4000.0)


@pytest.mark.parametrize("model", NEW_TYPES)
def test_analytic_middle_trim_reproduces_the_csv_row(model):
    """Would fail if the data file and the cross-validation disagreed (the trim depends on every
    longitudinal derivative, the CL/CD tables and the thrust map)."""
    jt = JET_TYPES[model]
    V = jt.trim_speeds_mps[1]
    df = _csv(model)
    for k in (1.0, 1.5):
        row = df[(df.scale == k) & (df.speed_mps == V)].iloc[0]
        (res,) = analyse("analytic", [V], jt.trim_altitude_m, k, aircraft=model)
        t = res["trim"]
        for q in ("alpha_rad", "elevator_rad", "throttle"):
            assert t[q] == pytest.approx(row[f"{q}_analytic"], rel=CSV_RTOL), (model, k, q)
        assert bool(row["pass"])
        # ... and the thrust map can carry the trim with a margin to full throttle.
        p = load_aircraft(jt.name)
        e = p.engine
        ih = int(np.argmin(np.abs(e.altitude_table_m - jt.trim_altitude_m)))
        iv = int(np.argmin(np.abs(e.speed_table_mps - V)))
        T = e.thrust_table_n[ih, iv]
        assert np.all(np.diff(T) > 0) and T[-1] > 1.1 * np.interp(t["throttle"], e.throttle_table, T)


@pytest.mark.parametrize("model", ("T38", "F4N"))
def test_jsbsim_fleet_trims_holds_and_drives_all_engines(model):
    from aircraft.jsbsim_fdm import JSBSimFleet

    jt = JET_TYPES[model]
    fleet = JSBSimFleet(2, aero_scale=1.5, aircraft=model.lower())
    assert fleet.aircraft == model
    U = fleet.reset(np.array(jt.trim_speeds_mps[:2]), jt.trim_altitude_m, 0.0, 0.0, [0.0, 2000.0])
    X0 = fleet.state()
    fleet.step(U, n_steps=240)  # 2 s
    X = fleet.state()
    assert np.all(np.abs(X[:, S.h] - X0[:, S.h]) < 0.5) and np.all(np.abs(X[:, S.V] - X0[:, S.V]) < 0.05)
    T_trim = fleet.thrust_n()
    U2 = U.copy()
    U2[:, 0] += 0.1
    fleet.step(U2, n_steps=240)
    f = fleet.exec_instance(0)
    t0, t1 = f["propulsion/engine[0]/thrust-lbs"], f["propulsion/engine[1]/thrust-lbs"]
    assert t0 == pytest.approx(t1, rel=1e-9)  # one throttle command drives both engines
    assert np.all(fleet.thrust_n() > T_trim)


@pytest.mark.parametrize("model", ("T38", "F80C", "F16"))  # the types with a product of inertia Ixz
def test_a_body_moment_accelerates_jsbsim_as_the_data_files_inertia_says(model):
    """JSBSim's angular acceleration from a pure rolling moment is J⁻¹ M with the data file's J,
    its product of inertia included, and the backend's own tensor is the same. Regression: JSBSim's
    ``inertia/ixz-slugs_ft2`` is the element J13 = -Ixz, not the product (JSBSim's FGMassBalance
    class), and both the extraction and the backend once negated it, so the T38's r_dot had the
    wrong sign."""
    from aircraft.jsbsim_fdm import JSBSimFleet

    jt = JET_TYPES[model]
    p = load_aircraft(jt.name)
    assert abs(p.Ixz_kgm2) > 1.0
    fleet = JSBSimFleet(2, aero_scale=1.0, aircraft=jt.name)
    U = fleet.reset(jt.trim_speeds_mps[1], jt.trim_altitude_m, 0.0, 0.0, [0.0, 300.0])
    np.testing.assert_allclose(fleet.inertia_kgm2()[1], p.inertia_kgm2, rtol=1e-5)
    dM = np.array([[0.0, 0.0, 0.0], [0.02 * p.Ixx_kgm2, 0.0, 0.0]])  # 0.02 rad/s² of roll
    fleet.set_disturbance_moment(dM)
    fleet.step(U)
    acc = fleet.angular_accel_rps2()
    want = np.linalg.solve(p.inertia_kgm2, dM[1])
    assert abs(want[2]) > 1e-4 * abs(want[0])  # the coupling is there to see
    np.testing.assert_allclose(acc[1] - acc[0], want, rtol=1e-5, atol=1e-9 * abs(want[0]))


def test_f16_copy_holds_its_leading_edge_flaps_and_flaperon_sum_at_zero():
    """The stock F16 schedules its leading-edge flaps on α (0.262 rad above α 5°); the copy holds
    them retracted, as the analytic twin assumes (``JetType.held_zero``), at any α."""
    import xml.etree.ElementTree as ET

    from aircraft.jsbsim_fdm import JSBSimFleet
    from aircraft.jsbsim_model import built_model

    held = JET_TYPES["F16"].held_zero
    assert set(held) == {"fcs/lef-pos-rad", "fcs/flaperon-mix-rad"}
    assert set(held) <= extract.HELD_ZERO_PROPERTIES
    root = ET.parse(built_model(None, "F16").aircraft_dir / "f16" / "f16.xml").getroot()
    fcs = root.find("flight_control")
    decl = {(el.text or "").strip(): el.get("value") for el in fcs.findall("property")}
    assert all(decl.get(p) == "0" for p in held)
    writers = [c.get("name") for ch in fcs.findall("channel") for c in ch
               if c.get("name") in held or {(o.text or "").strip() for o in c.findall("output")} & set(held)]
    assert writers == []
    fleet = JSBSimFleet(1, aero_scale=1.0, aircraft="f16")
    U = fleet.reset(150.0, 3000.0, 0.0, 0.0, 0.0)
    U[:, 1] -= 0.05  # nose up
    fleet.step(U, n_steps=120)
    f = fleet.exec_instance(0)
    assert f["aero/alpha-rad"] > np.radians(5.0)  # where the stock schedule would deploy them
    assert f["fcs/lef-pos-rad"] == 0.0 and f["fcs/flaperon-mix-rad"] == 0.0


def test_t38_copy_writes_normalised_surfaces_and_f4n_drops_its_fcs_systems():
    import xml.etree.ElementTree as ET

    from aircraft.jsbsim_model import built_model

    m = built_model(None, "T38")
    root = ET.parse(m.aircraft_dir / "T38" / "T38.xml").getroot()
    outs = {el.text for el in root.iter("output")}
    assert {"fcs/elevator-pos-norm", "fcs/left-aileron-pos-norm", "fcs/rudder-pos-norm"} <= outs
    assert "fcs/elevator-pos-rad" not in outs  # the stock T38 never wrote it (its CDde stays 0)
    m = built_model(None, "F4N")
    root = ET.parse(m.aircraft_dir / "F4N" / "F4N.xml").getroot()
    assert not {el.get("file") for el in root.findall("system")} & {"FCS-pitch", "FCS-roll", "FCS-yaw"}
    assert {ch.get("name") for ch in root.findall("flight_control/channel")} >= {"Pitch", "Roll", "Yaw"}


@pytest.mark.slow
@pytest.mark.parametrize("model", NEW_TYPES)
def test_cross_validation_of_each_new_type(model):
    """Re-run scripts/cross_validate.py's comparison: every target met, and the shipped CSV is current."""
    rows = compare_backends(aircraft=model)
    df = _csv(model)
    assert len(rows) == len(df)
    for r, (_, c) in zip(rows, df.iterrows()):
        cond = f"{model} k = {r['scale']}, V = {r['speed_mps']} m/s"
        assert abs(r["d_alpha_rad"]) <= TARGET_ALPHA_RAD, cond
        assert abs(r["d_elevator_rad"]) <= TARGET_ELEVATOR_RAD, cond
        assert abs(r["d_throttle"]) <= TARGET_THROTTLE, cond
        for m in ("short_period", "phugoid", "roll", "dutch_roll", "spiral"):
            assert r[f"{m}_wn_rel"] <= TARGET_WN_REL, (cond, m)
        assert r["pass"]
        for q in ("alpha_rad_jsbsim", "throttle_jsbsim", "alpha_rad_analytic"):
            assert r[q] == pytest.approx(c[q], rel=CSV_RTOL), (cond, q)
