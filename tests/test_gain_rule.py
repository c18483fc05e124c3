"""The per-type inner-loop gain rule (aircraft/gain_rule.py) and the inner-loop check's pass
criteria (aircraft/inner_loop_check.py; docs/model.md "Inner-loop gains per type").

* the rule on the A4 gives the paper gains (``InnerLoopGains()``) exactly, and unrounded within
  0.2 % of them;
* the rule's proportionality: the attitude gains scale with their mode frequency, the speed
  loop with the speed authority, as the module says;
* the check's criteria pass on the A4 with the rule's gains (analytic, a short sequence) and
  fail on a deliberately destabilised gain set, so the check can fail;
* the full 120 s check on the other types and on JSBSim is ``slow``.
"""
import dataclasses
import json
import math

import numpy as np
import pytest

from aircraft import gain_rule as gr
from aircraft import inner_loop_check as check
from aircraft.inner_loop import InnerLoopGains
from aircraft.params import available_aircraft, load_aircraft

# A short sequence (choice): a 60 deg bank reversal, a pitch step and a 10 m/s speed step, 30 s
# (SPEED_SETTLE_S = 15 s after the speed step at 12 s leaves a 3 s window).
SHORT_TIMELINE = (
    (0.0, 150.0, 0.0, 0.0, None),
    (1.0, 150.0, 30.0, 0.0, None),
    (6.0, 150.0, -30.0, 0.0, None),
    (11.0, 150.0, 0.0, 5.0, None),
    (15.0, 140.0, 0.0, 0.0, None),
)
SHORT_S = 33.0
DERIVED = ("K1", "K2", "k_V", "x2d_filter_tau_s", "thrust_filter_tau_s", "thrust_rate_n_per_s",
           "k_beta_per_s", "eso_bandwidth_scale",
           "speed_observer_omega_rps")


@pytest.fixture(scope="module")
def a4_inputs(a4):
    return gr.rule_inputs(a4)


def test_rule_on_the_a4_is_the_paper_gains_exactly(a4, a4_inputs):
    assert gr.trim_condition(a4) == gr.TrimCondition(gr.A4_TRIM_SPEEDS_MPS, gr.A4_TRIM_ALTITUDE_M)
    assert (a4_inputs.speed_mps, a4_inputs.altitude_m) == (150.0, 3000.0)
    assert gr.gains_from_inputs(a4_inputs) == InnerLoopGains()
    raw = gr.gains_from_inputs(a4_inputs, significant_digits=None)
    d = InnerLoopGains()
    for name in DERIVED:
        a, b = np.atleast_1d(getattr(raw, name)), np.atleast_1d(getattr(d, name))
        assert np.all(np.abs(a / b - 1.0) < 0.002), (name, a, b)  # docs: at most 0.2 %


def test_rule_keeps_what_it_does_not_derive(a4_inputs):
    base = InnerLoopGains(bank_limit_rad=0.7, eso_mu=(0.6, 0.6, 0.3, 0.3), speed_observer=False)
    g = gr.gains_from_inputs(a4_inputs, base=base)
    for f in dataclasses.fields(InnerLoopGains):
        if f.name not in DERIVED:
            assert getattr(g, f.name) == getattr(base, f.name), f.name


def test_attitude_gains_scale_with_their_mode_frequency(a4_inputs):
    raw = gr.gains_from_inputs(a4_inputs, significant_digits=None)
    doubled = dataclasses.replace(a4_inputs, short_period_wn_rps=2 * a4_inputs.short_period_wn_rps)
    fast = gr.gains_from_inputs(doubled, significant_digits=None)
    assert fast.K1[1] == pytest.approx(2 * raw.K1[1], rel=1e-12)
    assert fast.K2[1] == pytest.approx(2 * raw.K2[1], rel=1e-12)
    assert (fast.K1[0], fast.K1[2], fast.K2[0], fast.K2[2]) == (raw.K1[0], raw.K1[2], raw.K2[0], raw.K2[2])
    # the faster rate loop takes the x2d filter and the ESO with it; the reference model stays
    ratio = max(fast.K2[:2]) / max(raw.K2[:2])
    assert fast.x2d_filter_tau_s == pytest.approx(raw.x2d_filter_tau_s / ratio, rel=1e-12)
    assert fast.eso_bandwidth_scale == pytest.approx(raw.eso_bandwidth_scale * ratio, rel=1e-12)
    assert fast.k_V == raw.k_V
    assert fast.att_filter_omega_rps == raw.att_filter_omega_rps == InnerLoopGains().att_filter_omega_rps
    slow = gr.gains_from_inputs(dataclasses.replace(a4_inputs, roll_rps=0.5 * a4_inputs.roll_rps),
                                significant_digits=None)
    assert slow.K1[0] == pytest.approx(0.5 * raw.K1[0], rel=1e-12)
    assert slow.K2[0] == pytest.approx(0.5 * raw.K2[0], rel=1e-12)


def test_speed_loop_scales_with_the_weaker_thrust_authority(a4_inputs):
    raw = gr.gains_from_inputs(a4_inputs, significant_digits=None)
    assert raw.k_V == pytest.approx(a4_inputs.speed_authority_mps2 / gr.SPEED_ERROR_FOR_FULL_AUTHORITY_MPS)
    heavy = gr.gains_from_inputs(dataclasses.replace(a4_inputs, mass_kg=2 * a4_inputs.mass_kg),
                                 significant_digits=None)
    assert heavy.k_V == pytest.approx(0.5 * raw.k_V, rel=1e-12)
    assert heavy.V_filter_omega_rps == raw.V_filter_omega_rps  # the reference model stays
    assert heavy.speed_observer_omega_rps == pytest.approx(gr.SPEED_OBSERVER_PER_KV * heavy.k_V, rel=1e-12)
    assert heavy.K1 == raw.K1


def test_round_significant():
    assert gr.round_significant(1.4993, 2) == 1.5
    assert gr.round_significant(40074.9, 2) == 40000.0
    assert gr.round_significant(0.050074, 2) == 0.05
    assert gr.round_significant(0.0, 2) == 0.0
    assert gr.round_significant(1.23456, None) == 1.23456


def test_overdamped_short_period_uses_the_pole_product():
    from aircraft.linearize import mode_eigenvalues

    A = np.zeros((12, 12))
    lon = [0, 1, 4, 7]  # V, alpha, q, theta
    lat = [2, 3, 5, 6]  # beta, p, r, phi
    # longitudinal: real poles -4 and -1 (overdamped short period), phugoid -0.01 +- 0.1j
    A[np.ix_(lon, lon)] = np.diag([0, 0, -4.0, -1.0])
    A[np.ix_(lon[:2], lon[:2])] = [[-0.01, 0.1], [-0.1, -0.01]]
    A[np.ix_(lat, lat)] = np.diag([0, 0, -3.0, -0.01])
    A[np.ix_(lat[:2], lat[:2])] = [[-0.3, 2.0], [-2.0, -0.3]]
    eig_lon, _ = mode_eigenvalues(A)
    assert np.sum(np.abs(eig_lon.imag) > 1e-9) == 2
    w = gr.mode_frequencies(A)
    assert w["short_period"] == pytest.approx(2.0)  # sqrt(4 * 1)
    assert w["phugoid"] == pytest.approx(math.hypot(0.01, 0.1))
    assert w["roll"] == pytest.approx(3.0)
    assert w["dutch_roll"] == pytest.approx(math.hypot(0.3, 2.0))


def test_trim_condition_of_every_type():
    for name in available_aircraft():
        tc = gr.trim_condition(load_aircraft(name))
        assert tc.speeds_mps[0] < tc.middle_speed_mps < tc.speeds_mps[2] and tc.altitude_m > 0


def test_timeline_follows_the_trim_speed():
    assert check.timeline_for(150.0) == check.COMMAND_TIMELINE
    shifted = check.timeline_for(170.0)
    assert [r[1] for r in shifted] == [r[1] + 20.0 for r in check.COMMAND_TIMELINE]
    assert [r[2:] for r in shifted] == [r[2:] for r in check.COMMAND_TIMELINE]


@pytest.fixture(scope="module")
def short_runs(a4):
    rule = check.gains_of("rule", a4)
    # deliberately destabilised: the rate loop's gain far beyond what the 60 Hz step and the
    # 60 deg/s actuators can carry, and an attitude gain of the wrong sign's size
    bad = InnerLoopGains(K2=(60.0, 60.0, 30.0), K1=(12.0, 12.0, 8.0), x2d_filter_tau_s=0.005)
    # flies, but too soft to hold the attitude against the Section-4 disturbances
    soft = InnerLoopGains(K1=(0.1, 0.1, 0.1), K2=(0.5, 0.5, 0.5))
    return {key: check.run_inner_loop("analytic", SHORT_S, gains=g, timeline=SHORT_TIMELINE)
            for key, g in (("rule", rule), ("bad", bad), ("soft", soft))}


def test_check_passes_on_the_a4_with_the_rule_gains(short_runs):
    crit = check.evaluate(short_runs["rule"])
    assert all(c.passed for c in crit), check.format_criteria(crit)
    e = check.settled_errors(short_runs["rule"])
    assert e["heading_error_rad"] is None  # no heading command in this sequence
    assert math.isfinite(e["speed_error_mps"]) and math.isfinite(e["bank_error_rad"])


def test_check_fails_on_a_destabilised_gain_set(short_runs):
    crit = {c.name: c for c in check.evaluate(short_runs["bad"])}
    failed = [n for n, c in crit.items() if not c.passed]
    assert failed, check.format_criteria(crit.values())
    assert not crit["longest surface saturation"].passed
    soft = {c.name: c for c in check.evaluate(short_runs["soft"])}
    assert soft["finite states, no FDM failure"].passed
    assert not soft["bank error after settling"].passed, check.format_criteria(soft.values())


def test_cli_exit_status_follows_the_criteria(tmp_path, monkeypatch, capsys, short_runs):
    monkeypatch.setattr(check, "run_inner_loop", lambda *a, **k: short_runs["bad"])
    assert check.main(["--fdm", "analytic", "--gains", "rule", "--out", str(tmp_path / "bad")]) == 1
    out = capsys.readouterr().out
    assert "FAIL  longest surface saturation" in out and out.strip().endswith("FAIL")
    assert json.loads((tmp_path / "bad" / "summary.json").read_text())["passed"] is False


def test_cli_unknown_model_exit_2(tmp_path, capsys):
    assert check.main(["--model", "no_such_jet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no_such_jet" in err


@pytest.mark.slow
@pytest.mark.parametrize("fdm", ["analytic", "jsbsim"])
def test_full_check_on_the_a4_passes_with_either_gain_set(fdm, tmp_path):
    for g in check.GAIN_CHOICES:
        assert check.main(["--model", "a4", "--fdm", fdm, "--gains", g, "--out", str(tmp_path / g)]) == 0
