"""The inner loop on the JSBSim A4 (every aero coefficient x1.5, all Section-4 disturbances,
w1 injected as the equivalent body moment): tracking bounds, ESO vs plain backstepping,
ESO estimates, limits, and the full CLI run (slow).

All bounds were measured on this code (JSBSim 1.3.3) and carry a margin; runs are
deterministic, so the margins cover code changes, not noise.
"""
import json

import numpy as np
import pytest

from aircraft import inner_loop as il
from aircraft import inner_loop_check as check
from aircraft.params import load_aircraft
from aircraft.state import S

# A short sequence (choice): bank +30 deg and back, then a +5 deg pitch step and back.
SHORT_TIMELINE = (
    (0.0, 150.0, 0.0, 0.0, None),
    (1.0, 150.0, 30.0, 0.0, None),
    (7.0, 150.0, 0.0, 0.0, None),
    (9.0, 150.0, 0.0, 5.0, None),
    (13.0, 150.0, 0.0, 0.0, None),
)
SHORT_S = 16.0
SCALE = 3.0  # ESO bandwidth scale for the estimate and "ESO beats plain" claims (as on the analytic model)

# The columns the issue prescribes for inner_loop.csv, written out independently of the code.
ISSUE_COLUMNS = [
    "t", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "x", "y", "h",
    "V_cmd", "phi_cmd", "theta_cmd", "psi_cmd", "throttle", "elevator", "aileron", "rudder",
    "w1_phi", "w1_theta", "w1_psi", "w1_hat_phi", "w1_hat_theta", "w1_hat_psi",
    "w2_p", "w2_q", "w2_r", "w2_hat_p", "w2_hat_q", "w2_hat_r"]


@pytest.fixture(scope="module")
def runs():
    """Three 16 s JSBSim runs (~1.5 s in all): ESO x3 bandwidth, ESO paper gains, plain."""
    out = {}
    for key, eso, scale in (("eso", True, SCALE), ("eso_paper", True, 1.0), ("plain", False, SCALE)):
        g = il.InnerLoopGains(eso_bandwidth_scale=scale)
        out[key] = check.run_inner_loop("jsbsim", SHORT_S, use_eso=eso, gains=g, timeline=SHORT_TIMELINE)
    return out


def _ref_rms(rec):
    return check.summarize(rec)["rms_tracking_error_vs_filtered_reference"]


def test_runs_complete_on_jsbsim_with_the_moment_injection(runs):
    for rec in runs.values():
        assert rec["status"] == "ok"
        assert rec["t"].size == int(SHORT_S * 60)
        assert not rec["kinematic_w1"]  # JSBSim: w1 as the equivalent moment
        assert np.all(rec["w1"] == 0.0)  # logged as 0, its effect is in w2


def test_eso_backstepping_tracks_the_filtered_reference_within_bounds(runs):
    a = _ref_rms(runs["eso"])
    # measured: V 0.068 m/s, phi 0.0041 rad, theta 0.0012 rad
    assert a["V_mps"] < 0.12
    assert a["phi_rad"] < 0.0055
    assert a["theta_rad"] < 0.0020
    # and the filtered reference really was flown: 30 deg bank reached, pitch step followed
    X, t = runs["eso"]["X"], runs["eso"]["t"]
    assert np.max(X[:, S.phi]) > np.radians(28.0)
    th0 = X[0, S.theta]
    assert np.max(X[(t > 9) & (t < 13), S.theta]) - th0 > np.radians(4.5)


def test_eso_beats_plain_backstepping_on_every_channel(runs):
    a, b = _ref_rms(runs["eso"]), _ref_rms(runs["plain"])
    # measured: V 0.068 vs 1.00 m/s, phi 0.0041 vs 0.0071 rad, theta 0.0012 vs 0.0060 rad
    assert a["V_mps"] < 0.2 * b["V_mps"]
    assert a["phi_rad"] < 0.75 * b["phi_rad"]
    assert a["theta_rad"] < 0.4 * b["theta_rad"]


def test_paper_eso_gains_help_speed_and_pitch_but_not_roll_on_jsbsim(runs):
    """With the paper's eta = 1 the ESO is slow: V and theta still improve, roll does not
    (measured phi 0.0085 vs 0.0071 rad); bounded so a regression in either direction shows."""
    a, b = _ref_rms(runs["eso_paper"]), _ref_rms(runs["plain"])
    assert a["V_mps"] < 0.2 * b["V_mps"]
    assert a["theta_rad"] < 0.9 * b["theta_rad"]
    assert a["phi_rad"] < 1.4 * b["phi_rad"]


def test_eso_estimates_follow_the_lumped_disturbances(runs):
    rec = runs["eso"]
    late = rec["t"] > SHORT_S / 2
    e2 = np.sqrt(np.mean((rec["w2_hat"][late] - rec["w2"][late]) ** 2, axis=0))
    s2 = np.sqrt(np.mean(rec["w2"][late] ** 2, axis=0))
    e1 = np.sqrt(np.mean((rec["w1_hat"][late] - rec["w1_seen"][late]) ** 2, axis=0))
    s1 = np.sqrt(np.mean(rec["w1_seen"][late] ** 2, axis=0))
    # measured: w2 error / signal 0.28, 0.35, 0.28; w1 (as seen) 0.31-0.32
    assert np.all(e2 < 0.5 * s2), e2 / s2
    assert np.all(e1 < 0.5 * s1), e1 / s1
    # the paper gains estimate far worse (measured 0.78-0.85 and 1.05-1.07): the scale matters
    p = runs["eso_paper"]
    e2p = np.sqrt(np.mean((p["w2_hat"][late] - p["w2"][late]) ** 2, axis=0))
    assert np.all(e2p > 1.5 * e2)


def test_surfaces_and_throttle_within_limits(runs):
    lim = load_aircraft("a4").limits
    for rec in runs.values():
        u = rec["u"]
        assert np.all((u[:, 0] >= 0.0) & (u[:, 0] <= 1.0))
        assert np.all(u[:, 1:] >= lim.lower_rad - 1e-12) and np.all(u[:, 1:] <= lim.upper_rad + 1e-12)
        du = np.abs(np.diff(u[:, 1:], axis=0))
        assert np.all(du <= lim.surface_rate_rps * rec["dt_control_s"] + 1e-12)


@pytest.mark.slow
def test_full_cli_run_on_jsbsim(tmp_path):
    dirs = {"eso": [], "plain": ["--no-eso"], "eso_x3": ["--eso-bandwidth-scale", "3"]}
    for d, extra in dirs.items():
        assert check.main(["--fdm", "jsbsim", "--out", str(tmp_path / d)] + extra) == 0
    out = tmp_path / "eso"
    assert sorted(p.name for p in out.iterdir()) == [
        "fig1_eso_observation_error.png", "fig2_disturbance_estimates.png", "inner_loop.csv", "summary.json"]
    for name in ("fig1_eso_observation_error.png", "fig2_disturbance_estimates.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    lines = (out / "inner_loop.csv").read_text().splitlines()
    assert lines[0].split(",") == ISSUE_COLUMNS
    table = np.loadtxt(out / "inner_loop.csv", delimiter=",", skiprows=1)
    assert table.shape == (120 * 60, len(ISSUE_COLUMNS))
    col = {n: table[:, i] for i, n in enumerate(ISSUE_COLUMNS)}
    np.testing.assert_allclose(col["t"], np.arange(120 * 60) / 60.0, atol=1e-9)
    assert np.all((col["throttle"] >= 0) & (col["throttle"] <= 1))
    s = {d: json.loads((tmp_path / d / "summary.json").read_text()) for d in dirs}
    assert all(v["status"] == "ok" and v["fdm"] == "jsbsim" for v in s.values())
    # Second implementation of one summary number, from the CSV.
    rms_v = np.sqrt(np.mean((col["V"] - col["V_cmd"]) ** 2))
    assert rms_v == pytest.approx(s["eso"]["rms_tracking_error_vs_command"]["V_mps"], rel=1e-6)
    a, b, c = (s[d]["rms_tracking_error_vs_filtered_reference"] for d in ("eso", "plain", "eso_x3"))
    # measured (paper ESO gains): V 1.80 m/s, phi 0.0088 rad, theta 0.0047 rad
    assert a["V_mps"] < 2.0 and a["phi_rad"] < 0.011 and a["theta_rad"] < 0.0058
    # measured plain: V 2.11, phi 0.0078, theta 0.0064 -> worse on V and theta
    assert b["V_mps"] > 1.1 * a["V_mps"] and b["theta_rad"] > 1.25 * a["theta_rad"]
    # measured x3 ESO: V 1.83, phi 0.0057, theta 0.0013 -> better than plain on every channel
    assert c["phi_rad"] < 0.85 * b["phi_rad"] and c["theta_rad"] < 0.3 * b["theta_rad"]
    assert c["V_mps"] < b["V_mps"]
    for v in s.values():
        assert v["limits"]["surfaces_within_limits"] and v["limits"]["throttle_within_limits"]
