"""The inner loop on the analytic A4 (k = 1.5, all Section-4 disturbances): ESO estimate,
ESO-backstepping vs plain backstepping, limits, kernel vs numpy, bad input, CLI."""
import json

import numpy as np
import pytest

import aircraft.fdm as fdm_mod
from aircraft import inner_loop as il
from aircraft import inner_loop_check as check
from aircraft.disturbance import W1_AMPLITUDE_RPS
from aircraft.params import load_aircraft
from aircraft.state import S

SHORT_TIMELINE = (
    (0.0, 150.0, 0.0, 0.0, None),
    (2.0, 150.0, 30.0, 0.0, None),
    (8.0, 150.0, -30.0, 0.0, None),
    (13.0, 150.0, 0.0, 5.0, None),
    (17.0, 145.0, 0.0, 0.0, None),
)
SCALE = 3.0  # ESO bandwidth scale used for the estimate bound (the paper's 1 is too slow)


@pytest.fixture(scope="module")
def runs():
    g = il.InnerLoopGains(eso_bandwidth_scale=SCALE)
    return {eso: check.run_inner_loop("analytic", 22.0, use_eso=eso, gains=g, timeline=SHORT_TIMELINE)
            for eso in (True, False)}


def test_eso_estimate_follows_w1_after_transient(runs):
    rec = runs[True]
    assert rec["status"] == "ok"
    late = rec["t"] > 10.0
    err = rec["w1_hat"][late] - rec["w1_seen"][late]
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    # measured: 0.21-0.29 A per axis (A = 2 deg/s); w1_seen itself has RMS ~ A
    assert np.all(rms < 0.4 * W1_AMPLITUDE_RPS), rms / W1_AMPLITUDE_RPS
    sig = np.sqrt(np.mean(rec["w1_seen"][late] ** 2, axis=0))
    assert np.all(rms < 0.45 * sig)
    # the lumped w2 is followed too (measured RMS error 0.078/0.027/0.023 rad/s^2 for
    # signals of RMS 0.151/0.092/0.084)
    e2 = np.sqrt(np.mean((rec["w2_hat"][late] - rec["w2"][late]) ** 2, axis=0))
    s2 = np.sqrt(np.mean(rec["w2"][late] ** 2, axis=0))
    assert np.all(e2 < 0.7 * s2), (e2, s2)


def test_eso_backstepping_tracks_better_than_plain(runs):
    s_eso, s_plain = check.summarize(runs[True]), check.summarize(runs[False])
    a = s_eso["rms_tracking_error_vs_filtered_reference"]
    b = s_plain["rms_tracking_error_vs_filtered_reference"]
    # measured: phi 0.0128 vs 0.0169 rad, theta 0.0018 vs 0.0122 rad, V 0.12 vs 1.00 m/s
    assert a["phi_rad"] < 0.9 * b["phi_rad"]
    assert a["theta_rad"] < 0.5 * b["theta_rad"]
    assert a["V_mps"] < 0.5 * b["V_mps"]
    assert (s_eso["rms_tracking_error_vs_command"]["theta_rad"]
            < s_plain["rms_tracking_error_vs_command"]["theta_rad"])


def test_controls_within_limits(runs):
    lim = load_aircraft("a4").limits
    for rec in runs.values():
        u = rec["u"]
        assert np.all(u[:, 0] >= 0.0) and np.all(u[:, 0] <= 1.0)
        assert np.all(u[:, 1:] >= lim.lower_rad - 1e-12) and np.all(u[:, 1:] <= lim.upper_rad + 1e-12)
        du = np.abs(np.diff(u[:, 1:], axis=0))
        assert np.all(du <= lim.surface_rate_rps * rec["dt_control_s"] + 1e-12)


def _loop_pair(n=4, use_eso=True):
    params = load_aircraft("a4")
    g = il.InnerLoopGains(eso_bandwidth_scale=2.0)
    return [il.InnerLoop(n, params, 1 / 60, gains=g, use_eso=use_eso, method=m) for m in ("numba", "numpy")]


def _random_states(rng, n):
    X = np.zeros((n, 12))
    X[:, S.V] = rng.uniform(130, 170, n)
    X[:, S.alpha] = rng.uniform(0.01, 0.07, n)
    X[:, S.beta] = rng.normal(scale=0.01, size=n)
    X[:, S.p:S.r + 1] = rng.normal(scale=0.1, size=(n, 3))
    X[:, S.phi] = rng.uniform(-0.6, 0.6, n)
    X[:, S.theta] = rng.uniform(-0.1, 0.2, n)
    X[:, S.psi] = rng.uniform(-3, 3, n)
    X[:, S.h] = rng.uniform(2500, 3500, n)
    return X


@pytest.mark.parametrize("use_eso", [True, False])
def test_kernel_equals_numpy_reference(use_eso):
    rng = np.random.default_rng(42)
    n = 4
    a, b = _loop_pair(n, use_eso)
    X0 = _random_states(rng, n)
    trim = np.column_stack([np.full(n, 0.45), rng.normal(scale=0.02, size=(n, 3))])
    a.reset(X0, trim)
    b.reset(X0, trim)
    for k in range(25):
        X = X0 + rng.normal(scale=0.01, size=X0.shape) * (k + 1)
        cmd = np.column_stack([
            rng.uniform(120, 180, n), rng.uniform(-0.6, 0.6, n),
            rng.uniform(-0.1, 0.2, n), np.where(rng.random(n) < 0.5, np.nan, rng.uniform(-3, 3, n))])
        ua = a.update(k / 60, X, cmd)
        ub = b.update(k / 60, X, cmd)
        np.testing.assert_allclose(ua, ub, rtol=1e-12, atol=1e-13)
    for attr in ("w1_hat", "w2_hat", "chi_V", "x2d", "x1d", "V_ref", "thrust_demand_n",
                 "speed_disturbance_hat"):
        np.testing.assert_allclose(getattr(a, attr), getattr(b, attr), rtol=1e-12, atol=1e-12, err_msg=attr)
    np.testing.assert_array_equal(a.surface_rate_limited, b.surface_rate_limited)
    np.testing.assert_array_equal(a.thrust_saturated, b.thrust_saturated)
    assert a.surface_rate_limited.any() or a.thrust_saturated.any()  # the limiting paths were exercised


def test_bad_input_names_the_value():
    params = load_aircraft("a4")
    with pytest.raises(ValueError, match="dt_s"):
        il.InnerLoop(1, params, 0.0)
    with pytest.raises(ValueError, match="dt_s"):
        il.InnerLoop(1, params, -0.01)
    loop = il.InnerLoop(2, params, 1 / 60)
    X = _random_states(np.random.default_rng(0), 2)
    with pytest.raises(ValueError, match="before reset"):
        loop.update(0.0, X, np.tile([150, 0, 0, np.nan], (2, 1)))
    with pytest.raises(ValueError, match="trim_controls"):
        loop.reset(X, np.zeros((3, 4)))
    loop.reset(X, np.tile([0.45, 0, 0, 0], (2, 1)))
    cmd = np.tile([150.0, 0.0, 0.0, np.nan], (2, 1))
    bad = cmd.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="aircraft 2 has theta_cmd = nan"):
        loop.update(0.0, X, bad)
    with pytest.raises(ValueError, match=r"cmd has shape \(2, 3\)"):
        loop.update(0.0, X, cmd[:, :3])
    with pytest.raises(ValueError, match="X_meas has 1 aircraft"):
        loop.update(0.0, X[:1], cmd[:1])
    Xn = X.copy()
    Xn[0, S.q] = np.inf
    with pytest.raises(ValueError, match="aircraft 1 has q = inf"):
        loop.update(0.0, Xn, cmd)
    with pytest.raises(ValueError, match="K2"):
        il.InnerLoopGains(K2=(1.0, -1.0, 1.0))


@pytest.mark.parametrize("argv", [
    ["--fdm", "xplane", "--out", "OUT"],
    ["--out", "OUT", "--duration", "-5"],
    ["--out", "OUT", "--control-rate", "50"],
    ["--out", "OUT", "--eso-bandwidth-scale", "0"],
    ["--fdm", "analytic"],
])
def test_cli_bad_args_exit_2(argv, tmp_path, capsys):
    argv = [str(tmp_path / "o") if a == "OUT" else a for a in argv]
    with pytest.raises(SystemExit) as exc:
        rc = check.main(argv)
        raise SystemExit(rc)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "error" in err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_fdm_error_mid_run_keeps_record(tmp_path, monkeypatch):
    real = fdm_mod.make_fdm

    def failing(kind, n, dt_s, aero_scale=1.5, **kw):
        f = real(kind, n, dt_s, aero_scale, **kw)
        step = f.step

        def step_fail(controls, n_steps=1):
            if f.tick >= 60:
                raise fdm_mod.FDMError("injected failure", aircraft=1, t_s=f.time_s)
            step(controls, n_steps)
        f.step = step_fail
        return f

    monkeypatch.setattr(fdm_mod, "make_fdm", failing)
    rec = check.run_inner_loop("analytic", 5.0)
    summary = check.write_outputs(rec, tmp_path)
    assert summary["status"].startswith("FDMError") and "injected failure" in summary["status"]
    rows = (tmp_path / "inner_loop.csv").read_text().strip().splitlines()
    assert rows[0].split(",") == list(check.CSV_COLUMNS)
    assert len(rows) - 1 == 30  # 60 FDM ticks at 120 Hz = 30 control steps at 60 Hz
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == summary["status"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fig1_eso_observation_error.png", "fig2_disturbance_estimates.png",
        "inner_loop.csv", "summary.json"]


@pytest.mark.slow
def test_full_sequence_cli(tmp_path):
    for flag, d in (([], "eso"), (["--no-eso"], "plain")):
        assert check.main(["--fdm", "analytic", "--out", str(tmp_path / d), "--eso-bandwidth-scale", "3"]
                          + flag) == 0
    a = json.loads((tmp_path / "eso" / "summary.json").read_text())
    b = json.loads((tmp_path / "plain" / "summary.json").read_text())
    ra, rb = a["rms_tracking_error_vs_filtered_reference"], b["rms_tracking_error_vs_filtered_reference"]
    assert ra["phi_rad"] < rb["phi_rad"] and ra["theta_rad"] < rb["theta_rad"]
    assert a["limits"]["surfaces_within_limits"] and a["limits"]["throttle_within_limits"]
    assert a["max_abs_chi_V_mps"] > 0  # the speed steps saturate the thrust demand


@pytest.mark.parametrize("method", ["numba", "numpy"])
def test_update_with_precomputed_terms_is_the_fused_step(method):
    """update(terms=model_terms(X)) (control_law + throttle map) flies as update() (control_step)."""
    params = load_aircraft("a4")
    rng = np.random.default_rng(5)
    n = 3
    a, b = (il.InnerLoop(n, params, 1 / 40, method=method) for _ in range(2))
    X0 = _random_states(rng, n)
    trim = np.column_stack([np.full(n, 0.5), rng.normal(scale=0.02, size=(n, 3))])
    a.reset(X0, trim)
    b.reset(X0, trim)
    for k in range(10):
        X = X0 + rng.normal(scale=0.01, size=X0.shape)
        cmd = np.column_stack([np.full(n, 160.0), np.full(n, 0.2), np.zeros(n), np.full(n, np.nan)])
        ua = a.update(k / 40, X, cmd)
        ub = b.update(k / 40, X, cmd, terms=b.model_terms(X))
        np.testing.assert_allclose(ua, ub, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.w1_hat, b.w1_hat, rtol=1e-12, atol=1e-15)
