"""The mission in real air and over a real network (analytic backend, short runs).

Steady wind drifts the ground track by exactly the wind and the files report it; runs are
deterministic per seed with turbulence and with a lossy network; a perfect network given to
the general message path flies exactly the flight of the perfect short-cut; the network's
statistics and graph log are written and consistent.
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from aircraft.dynamics import body_to_ned
from assembly import comms as comms_mod
from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario

DURATION_S = 40.0


def fly(tmp_path, name, overrides, seed=1, duration=DURATION_S):
    sc = load_scenario("paper", overrides)
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=duration, seed=seed, plots=False))
    s = m.run(tmp_path / name)
    return m, s, pd.read_csv(tmp_path / name / "trajectory.csv")


def test_steady_wind_drifts_the_ground_track_and_is_reported(tmp_path):
    wind = [3.0, 10.0, 0.0]
    _, s, traj = fly(tmp_path, "wind", {"wind.steady_wind_mps": wind})
    assert s["wind"]["steady_wind_mps"] == wind
    np.testing.assert_allclose(traj[["wind_n", "wind_e", "wind_d"]].to_numpy(),
                               [[3.0, 10.0, 0.0]] * len(traj))
    # ground speed from the positions (finite differences over 1 s) against the column
    a = traj[traj.aircraft == 1].set_index("t")
    vx = np.gradient(a.x.to_numpy(), a.index.to_numpy())
    vy = np.gradient(a.y.to_numpy(), a.index.to_numpy())
    mid = slice(5, -5)
    np.testing.assert_allclose(np.hypot(vx, vy)[mid], a.ground_speed.to_numpy()[mid], rtol=2e-3)
    # the position rate is the air velocity (from V, alpha, beta and the attitude) plus the wind
    V, al, be = a.V.to_numpy(), a.alpha.to_numpy(), a.beta.to_numpy()
    body = V[:, None] * np.stack([np.cos(al) * np.cos(be), np.sin(be), np.sin(al) * np.cos(be)], axis=-1)
    air = np.einsum("nij,nj->ni", body_to_ned(a.phi.to_numpy(), a.theta.to_numpy(), a.psi.to_numpy()), body)
    np.testing.assert_allclose(vx[mid], air[mid, 0] + 3.0, atol=0.5)  # finite differences of 1 s in turns
    np.testing.assert_allclose(vy[mid], air[mid, 1] + 10.0, atol=0.5)


def test_still_air_reports_zero_wind_and_the_horizontal_airspeed(tmp_path):
    _, s, traj = fly(tmp_path, "calm", {})
    assert (traj[["wind_n", "wind_e", "wind_d"]].to_numpy() == 0.0).all()
    np.testing.assert_allclose(traj.ground_speed, traj.V * np.cos(traj.theta - traj.alpha), rtol=1e-9)


@pytest.mark.parametrize("overrides", [{"wind.severity": "moderate"},
                                       {"comms.loss_probability": 0.2, "comms.latency_s": 0.3}],
                         ids=["turbulence", "lossy-network"])
def test_runs_are_deterministic_per_seed_with_faults_on(tmp_path, overrides):
    for name in ("a", "b"):
        fly(tmp_path, name, overrides, seed=4)
    fly(tmp_path, "c", overrides, seed=5)
    for f in ("trajectory.csv", "topology.csv", "events.csv"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    assert ((tmp_path / "a" / "trajectory.csv").read_bytes()
            != (tmp_path / "c" / "trajectory.csv").read_bytes())


def test_a_perfect_network_through_the_message_path_flies_the_perfect_flight(tmp_path, monkeypatch):
    """The general message path with no loss or delay must give the same beliefs as the
    short-cut, so the same flight (to the last bit of the files)."""
    _, _, a = fly(tmp_path, "shortcut", {})
    monkeypatch.setattr(comms_mod.CommsParams, "is_perfect", property(lambda self: False))
    m, s, b = fly(tmp_path, "general", {})
    assert m.network is not None and s["network"]["lost"] == 0 and s["network"]["late"] == 0
    pd.testing.assert_frame_equal(a, b)


def test_a_lossy_delayed_network_is_accounted_for(tmp_path):
    m, s, traj = fly(tmp_path, "lossy", {"comms.loss_probability": 0.2, "comms.latency_s": 0.3})
    st = s["network"]
    assert st["sent"] == st["lost"] + st["delivered"] + st["late_out_of_order"] + st["in_flight"] + \
        st["dropped_receiver_gone"]
    n, steps = m.n, st["steps"]
    assert st["sent"] == n * (n - 1) * steps  # every directed link every guidance step
    p = st["lost_random"] / st["sent"]
    assert abs(p - 0.2) < 4 * np.sqrt(0.2 * 0.8 / st["sent"])  # binomial bound
    assert st["aoi_mean_s"] >= 0.3  # nothing is younger than the latency
    graph = pd.read_csv(tmp_path / "lossy" / "graph.csv")
    assert list(graph.columns) == ["t", "lambda2", "links"] and len(graph) == int(DURATION_S)
    assert graph.lambda2.iloc[0] == 0.0 and graph.links.iloc[0] == 0  # nothing heard before the latency
    assert (graph.lambda2.iloc[5:] > 0).all()  # the G1 ring is heard afterwards
    summary = json.loads((tmp_path / "lossy" / "summary.json").read_text())
    assert summary["network"]["lambda2_min"] == 0.0


def test_turbulence_is_sampled_at_every_control_step(tmp_path, monkeypatch):
    # the fused per-guidance-interval call of the analytic backend must not hold the wind over
    # the interval: the wind reaches the FDM at the control rate (40 Hz), not the guidance rate
    sc = load_scenario("paper", {"wind.severity": "moderate"})
    m = Mission(sc, MissionOptions(fdm="analytic", duration_s=2.0, seed=1, plots=False))
    calls = []
    real = m.fdm.set_wind
    monkeypatch.setattr(m.fdm, "set_wind", lambda *a, **k: (calls.append(m.fdm.time_s), real(*a, **k))[1])
    m.run(tmp_path / "turb")
    steps = round(2.0 * sc.rates.control_hz)
    assert len(calls) >= steps
    assert len(set(np.round(calls, 9))) >= steps  # a new wind at every control step's time
