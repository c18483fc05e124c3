"""Recorder and output files: exact column contract, round trip through pandas, identical
bytes for identical input, atomic writes, separation metrics against brute force."""
from __future__ import annotations

import enum
import itertools
import json
import math
import os

import numpy as np
import pandas as pd
import pytest

import assembly.recorder as recorder_mod
from aircraft.state import S
from assembly.recorder import (
    EVENT_COLUMNS,
    TOPOLOGY_COLUMNS,
    TRAJECTORY_COLUMNS,
    Recorder,
    collisions,
    min_separation,
    pair_min_separation,
    summary_text,
)
from assembly.separation import SafetyParams
from simbase.files import atomic_write_text

PHASES = ["assembly", "holding", "accompanying", "tight", "complete"]
EXPECTED_TRAJECTORY = ("t, aircraft, phase, x, y, h, V, alpha, beta, p, q, r, phi, theta, psi, "
                       "throttle, elevator, aileron, rudder, V_cmd, phi_cmd, theta_cmd, psi_cmd, "
                       "wind_n, wind_e, wind_d, ground_speed").split(", ")
REL = 1e-9  # FLOAT_FORMAT keeps 10 significant digits


def fake_run(n=4, T=37, seed=0, capacity=5, z_min_m=3000.0, comm_radius_m=math.inf, topology_log="all",
             method="numba"):
    """A recorder filled with seeded random steps (capacity small to force growth)."""
    rng = np.random.default_rng(seed)
    rec = Recorder(n, safety=SafetyParams(collision_radius_m=z_min_m), comm_radius_m=comm_radius_m,
                   topology_log=topology_log,
                   capacity_steps=capacity, method=method)
    X = rng.normal(size=(T, n, 12)) * np.r_[[150, .1, .1, 1, 1, 1, 1, 1, 3, 5000, 5000, 3000]]
    P = X[:, :, S.x:S.h + 1]
    data = dict(
        t=np.arange(T) * 0.1,
        phase=rng.integers(0, len(PHASES), size=(T, n)),
        X=X,
        u=rng.normal(size=(T, n, 4)) * 0.1,
        cmd=rng.normal(size=(T, n, 4)),
        d=np.linalg.norm(P[:, :, None] - P[:, None], axis=-1),  # the distances of the recorded positions
        w=rng.random((T, n, n)),
        g=rng.random((T, n, n)) < 0.4,
    )
    for k in range(T):
        rec.record_step(data["t"][k], data["phase"][k], data["X"][k], data["u"][k], data["cmd"][k],
                        data["w"][k], data["g"][k])
    rec.event(0.0, 0, "command_sent", "to all, with a comma")
    rec.event(1.5, 3, "arrived", 'point "M3"')
    return rec, data


def test_arrays_grow_by_doubling_and_keep_every_step():
    rec, data = fake_run(T=37, capacity=5)
    assert rec.n_steps == 37
    assert rec._X.capacity == 40  # 5 -> 10 -> 20 -> 40: memory follows the steps recorded
    np.testing.assert_array_equal(rec.X, data["X"])
    np.testing.assert_array_equal(rec.t_s, data["t"])
    np.testing.assert_array_equal(rec.max_weight, data["w"].max(axis=0))


def test_column_names_are_exactly_the_contract(tmp_path):
    rec, _ = fake_run()
    rec.write(tmp_path, {"status": "completed"}, PHASES)
    assert list(TRAJECTORY_COLUMNS) == EXPECTED_TRAJECTORY
    assert (tmp_path / "trajectory.csv").read_text().splitlines()[0] == ",".join(EXPECTED_TRAJECTORY)
    assert (tmp_path / "topology.csv").read_text().splitlines()[0] == "t,i,j,distance,weight,in_g1"
    assert (tmp_path / "events.csv").read_text().splitlines()[0] == "t,aircraft,event,detail"
    assert tuple(TOPOLOGY_COLUMNS) == ("t", "i", "j", "distance", "weight", "in_g1")
    assert tuple(EVENT_COLUMNS) == ("t", "aircraft", "event", "detail")


def test_trajectory_round_trip(tmp_path):
    n, T = 4, 37
    rec, data = fake_run(n, T)
    rec.write(tmp_path, {}, PHASES)
    df = pd.read_csv(tmp_path / "trajectory.csv")
    assert len(df) == n * T
    # row order: step-major, aircraft 1..N within a step
    np.testing.assert_array_equal(df["aircraft"], np.tile(np.arange(1, n + 1), T))
    np.testing.assert_allclose(df["t"], np.repeat(data["t"], n), rtol=REL, atol=1e-12)
    assert list(df["phase"]) == [PHASES[k] for k in data["phase"].reshape(-1)]
    for name in ("x", "y", "h", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi"):
        np.testing.assert_allclose(df[name], data["X"][:, :, S[name]].reshape(-1), rtol=REL, atol=1e-12)
    for c, name in enumerate(("throttle", "elevator", "aileron", "rudder")):
        np.testing.assert_allclose(df[name], data["u"][:, :, c].reshape(-1), rtol=REL, atol=1e-12)
    for c, name in enumerate(("V_cmd", "phi_cmd", "theta_cmd", "psi_cmd")):
        np.testing.assert_allclose(df[name], data["cmd"][:, :, c].reshape(-1), rtol=REL, atol=1e-12)


def test_topology_round_trip_every_ordered_pair(tmp_path):
    n, T = 4, 37
    rec, data = fake_run(n, T)
    rec.write(tmp_path, {}, PHASES)
    df = pd.read_csv(tmp_path / "topology.csv")
    assert len(df) == T * n * (n - 1)
    # brute-force second implementation of the expected rows
    exp = [(data["t"][k], i + 1, j + 1, data["d"][k, i, j], data["w"][k, i, j], int(data["g"][k, i, j]))
           for k in range(T) for i in range(n) for j in range(n) if i != j]
    exp = np.array(exp)
    np.testing.assert_allclose(df[["t", "distance", "weight"]].to_numpy(), exp[:, [0, 3, 4]], rtol=REL,
                               atol=1e-12)
    np.testing.assert_array_equal(df[["i", "j", "in_g1"]].to_numpy(), exp[:, [1, 2, 5]].astype(int))
    assert df["in_g1"].isin([0, 1]).all()


@pytest.mark.parametrize("method", ["numpy", "numba"])
def test_sparse_topology_log_holds_exactly_the_g1_edges_and_the_pairs_within_rc(tmp_path, method):
    n, T, rc = 6, 40, 6000.0
    rec, data = fake_run(n, T, comm_radius_m=rc, topology_log="sparse", method=method)
    rec.write(tmp_path, {}, PHASES)
    df = pd.read_csv(tmp_path / "topology.csv")
    exp = {(round(data["t"][k], 6), i + 1, j + 1) for k in range(T) for i in range(n) for j in range(n)
           if i != j and (data["g"][k, i, j] or data["d"][k, i, j] <= rc)}
    got = {(round(t, 6), i, j) for t, i, j in zip(df.t, df.i, df.j)}
    assert got == exp and len(df) == len(exp)
    assert 0 < len(exp) < T * n * (n - 1)  # the check is not vacuous: some pairs are left out
    # the pair series reads the same weights back (0 where a pair was not logged)
    d, w = rec.pair_series([(0, 1), (2, 5)])
    np.testing.assert_allclose(d[:, 0], data["d"][:, 0, 1], rtol=1e-12)
    logged = data["g"][:, 2, 5] | data["g"][:, 5, 2] | (data["d"][:, 2, 5] <= rc)
    exp_w = np.where(logged, np.maximum(np.where(data["g"][:, 2, 5] | (data["d"][:, 2, 5] <= rc),
                                                 data["w"][:, 2, 5], 0.0),
                                        np.where(data["g"][:, 5, 2] | (data["d"][:, 5, 2] <= rc),
                                                 data["w"][:, 5, 2], 0.0)), 0.0)
    np.testing.assert_allclose(w[:, 1], exp_w, rtol=1e-12)


def test_events_round_trip_with_commas_and_quotes(tmp_path):
    rec, _ = fake_run()
    rec.write(tmp_path, {}, PHASES)
    df = pd.read_csv(tmp_path / "events.csv", keep_default_na=False)
    assert list(df["event"]) == ["command_sent", "arrived"]
    assert list(df["detail"]) == ["to all, with a comma", 'point "M3"']
    assert list(df["aircraft"]) == [0, 3]
    np.testing.assert_allclose(df["t"], [0.0, 1.5])


def test_same_input_gives_identical_bytes(tmp_path):
    summary = {"status": "completed", "seed": 1, "min_separation_m": 123.456789012345,
               "assignment": {1: 4, 2: 2}, "arr": np.array([1.0, np.nan]), "x": np.float64(0.1)}
    for sub in ("a", "b"):
        rec, _ = fake_run(seed=3)
        rec.write(tmp_path / sub, summary, PHASES)
    for name in ("trajectory.csv", "topology.csv", "events.csv", "summary.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    # different data -> different bytes (the check above is not vacuous)
    rec, _ = fake_run(seed=4)
    rec.write(tmp_path / "c", summary, PHASES)
    assert ((tmp_path / "a" / "trajectory.csv").read_bytes()
            != (tmp_path / "c" / "trajectory.csv").read_bytes())


def test_summary_json_sorted_strict_and_typed(tmp_path):
    rec, _ = fake_run()
    summary = {"b": np.int64(3), "a": {2: 1.0, 1: np.float32(0.5)}, "nan": float("nan"),
               "arr": np.arange(3), "t": (1, 2), "ok": np.bool_(True)}
    rec.write(tmp_path, summary, PHASES)
    text = (tmp_path / "summary.json").read_text()
    assert text == summary_text(summary)
    back = json.loads(text)  # strict JSON: NaN was written as null
    assert back == {"a": {"1": 0.5, "2": 1.0}, "arr": [0, 1, 2], "b": 3, "nan": None, "ok": True, "t": [1, 2]}
    assert list(back) == sorted(back)
    with pytest.raises(ValueError, match="cannot be written as JSON"):
        summary_text({"bad": object()})


def test_atomic_write_leaves_no_partial_file_on_an_exception(tmp_path):
    target = tmp_path / "trajectory.csv"

    def chunks():
        yield "header\n"
        yield "row 1\n"
        raise RuntimeError("simulated failure mid-write")

    with pytest.raises(RuntimeError):
        atomic_write_text(target, chunks())
    assert not target.exists()
    assert os.listdir(tmp_path) == []  # the temporary file was removed too
    # an existing file is left untouched
    target.write_text("previous complete file\n")
    with pytest.raises(RuntimeError):
        atomic_write_text(target, chunks())
    assert target.read_text() == "previous complete file\n"
    assert os.listdir(tmp_path) == ["trajectory.csv"]


def test_recorder_write_is_atomic_when_formatting_fails_mid_file(tmp_path, monkeypatch):
    rec, _ = fake_run(T=37)
    rec.write(tmp_path, {"status": "first"}, PHASES)
    before = (tmp_path / "topology.csv").read_bytes()
    rec.record_step(99.0, np.zeros(4, int), np.ones((4, 12)), np.zeros((4, 4)), np.zeros((4, 4)),
                    np.zeros((4, 4)), np.zeros((4, 4), bool))
    monkeypatch.setattr(recorder_mod, "_ROWS_PER_CHUNK", 50)  # several chunks per file
    original = Recorder._topology_chunks

    def failing(self):
        for k, chunk in enumerate(original(self)):
            if k == 2:
                raise KeyboardInterrupt  # e.g. Ctrl-C while the file is half written
            yield chunk

    monkeypatch.setattr(Recorder, "_topology_chunks", failing)
    with pytest.raises(KeyboardInterrupt):
        rec.write(tmp_path, {"status": "second"}, PHASES)
    assert (tmp_path / "topology.csv").read_bytes() == before
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    # trajectory.csv (written before the failure) is complete: header + every row
    df = pd.read_csv(tmp_path / "trajectory.csv")
    assert len(df) == 4 * 38 and df["t"].iloc[-1] == 99.0


def test_partial_record_writes_valid_files(tmp_path):
    rec = Recorder(3, capacity_steps=8)
    rec.write(tmp_path / "empty", {"status": "failed"}, PHASES)
    df = pd.read_csv(tmp_path / "empty" / "trajectory.csv")
    assert list(df.columns) == EXPECTED_TRAJECTORY and len(df) == 0
    assert len(pd.read_csv(tmp_path / "empty" / "topology.csv")) == 0


def test_record_step_checks_shapes_and_write_checks_phase_names(tmp_path):
    rec = Recorder(3, capacity_steps=4)
    good = [0.0, np.zeros(3, int), np.zeros((3, 12)), np.zeros((3, 4)), np.zeros((3, 4)),
            np.zeros((3, 3)), np.zeros((3, 3), bool)]
    bad = list(good)
    bad[5] = np.zeros(3)  # weight (N,) instead of (N, N): would broadcast silently
    with pytest.raises(ValueError, match="weight"):
        rec.record_step(*bad)
    rec.record_step(*good)
    good[1] = np.array([0, 7, 1])
    rec.record_step(*good)
    with pytest.raises(ValueError, match="phase index 7"):
        rec.write(tmp_path, {}, PHASES)
    rec.write(tmp_path, {}, {0: "a", 1: "b", 7: "seven"})  # a mapping works
    assert list(pd.read_csv(tmp_path / "trajectory.csv")["phase"]) == ["a"] * 3 + ["a", "seven", "b"]

    class Phase(enum.IntEnum):  # and an IntEnum class (str() of a member would be its number)
        assembly = 0
        holding = 1
        tight = 7

    rec.write(tmp_path, {}, Phase)
    assert list(pd.read_csv(tmp_path / "trajectory.csv")["phase"]) == ["assembly"] * 4 + ["tight", "holding"]


# ---------------------------------------------------------------------------- metrics
def brute_distances(X):
    T, n, _ = X.shape
    d = np.zeros((T, n, n))
    for k, i, j in itertools.product(range(T), range(n), range(n)):
        d[k, i, j] = math.dist(X[k, i, S.x: S.h + 1], X[k, j, S.x: S.h + 1])
    return d


def test_separation_helpers_match_brute_force():
    rng = np.random.default_rng(5)
    T, n = 50, 5
    X = np.zeros((T, n, 12))
    X[:, :, S.x: S.h + 1] = rng.normal(size=(T, n, 3)) * 500
    t = np.arange(T) * 0.1
    d = brute_distances(X)
    best = (math.inf, None, None)
    pairs = {}
    for k in range(T):
        for i in range(n):
            for j in range(i + 1, n):
                if d[k, i, j] < best[0]:
                    best = (d[k, i, j], f"{i + 1}-{j + 1}", t[k])
                key = f"{i + 1}-{j + 1}"
                pairs[key] = min(pairs.get(key, math.inf), d[k, i, j])
    m, pair, tm = min_separation(t, X)
    assert m == pytest.approx(best[0], rel=1e-12) and pair == best[1] and tm == best[2]
    got = pair_min_separation(X)
    assert list(got) == list(pairs)  # every pair i < j, in order
    for key in pairs:
        assert got[key] == pytest.approx(pairs[key], rel=1e-12)

    z_min = 300.0
    col = collisions(t, X, z_min)
    exp_pairs = [k for k, v in pairs.items() if v < z_min]
    assert [c["pair"] for c in col] == exp_pairs
    for c in col:
        i, j = (int(s) - 1 for s in c["pair"].split("-"))
        close = np.flatnonzero(d[:, i, j] < z_min)
        assert c["first_t_s"] == t[close[0]]
        assert c["min_distance_m"] == pytest.approx(d[:, i, j].min(), rel=1e-12)
        assert c["duration_s"] == pytest.approx(close.size * 0.1)
    assert collisions(t, X, 0.0) == []


def test_the_two_pair_bookkeeping_paths_record_the_same(tmp_path):
    (a, _), (b, _) = (fake_run(n=7, T=50, comm_radius_m=5000.0, topology_log="sparse", method=m)
                      for m in ("numpy", "numba"))
    for name in ("_log_k", "_log_ij", "_log_g1"):
        np.testing.assert_array_equal(getattr(a, name).view(), getattr(b, name).view())
    np.testing.assert_allclose(a._log_dw.view(), b._log_dw.view(), rtol=1e-12)
    for name in ("inside", "events"):
        np.testing.assert_array_equal(getattr(a.separation, name), getattr(b.separation, name))
    for name in ("pair_min", "pair_min_t", "time_in", "first_t"):
        np.testing.assert_allclose(getattr(a.separation, name), getattr(b.separation, name), rtol=1e-12)
    np.testing.assert_allclose(a._w_max, b._w_max, rtol=1e-12)
    assert [c["pair"] for c in a.collisions()] == [c["pair"] for c in b.collisions()]
    assert a.min_separation()[1:] == b.min_separation()[1:]


@pytest.mark.parametrize("method", ["numpy", "numba"])
def test_recorder_online_metrics_are_the_continuous_minima_between_the_recorded_steps(method):
    """The recorder's separation is the minimum over the straight segments between its steps:
    never above the sampled minimum (the batch helpers), and equal to a dense brute-force
    sampling of the segments."""
    rec, data = fake_run(n=5, T=60, z_min_m=3000.0, method=method)
    P = data["X"][:, :, S.x:S.h + 1]
    s = np.linspace(0.0, 1.0, 4001)
    seg = P[:-1, None] + s[None, :, None, None] * (P[1:] - P[:-1])[:, None]  # (T-1, 4001, N, 3)
    dense = np.linalg.norm(seg[:, :, :, None] - seg[:, :, None, :], axis=-1).reshape(-1, 5, 5)
    online, sampled = rec.pair_min_separation(), pair_min_separation(data["X"])
    assert list(online) == list(sampled)
    for key, v in online.items():
        i, j = (int(x) - 1 for x in key.split("-"))
        assert v <= sampled[key] + 1e-9
        assert v == pytest.approx(dense[:, i, j].min(), abs=0.5)  # the dense grid's spacing bounds the gap
        assert v <= dense[:, i, j].min() + 1e-9
    m, pair, _ = rec.min_separation()
    assert m == min(online.values()) and online[pair] == m
    col = rec.collisions()
    below = {k for k, v in online.items() if v < 3000.0}
    assert {c["pair"] for c in col} == below and below >= {c["pair"] for c in collisions(data["t"], data["X"],
                                                                                          3000.0)}


def test_a_step_interrupted_between_its_appends_leaves_the_committed_record():
    """Regression: a Ctrl-C landing between the appends of one step left the record's columns
    with different lengths, and writing the interrupted run's files failed ("cannot reshape").
    The record is what the last whole step committed, and recording goes on consistently."""
    rec, data = fake_run(T=6)
    n = rec.n
    frame_before = rec.trajectory_frame(PHASES)
    with pytest.raises(ValueError):  # X of the wrong shape: t and phase are appended, X is not
        rec.record_step(0.6, data["phase"][0], np.zeros((n + 1, 12)), data["u"][0], data["cmd"][0],
                        data["w"][0], data["g"][0], check=False)
    assert rec.n_steps == 6 and rec.t_s.shape == (6,) and rec.X.shape == (6, n, 12)
    pd.testing.assert_frame_equal(rec.trajectory_frame(PHASES), frame_before)
    rows = rec.topology_rows
    rec.record_step(0.6, data["phase"][1], data["X"][1], data["u"][1], data["cmd"][1], data["w"][1],
                    data["g"][1])
    assert rec.n_steps == 7 and rec.phase.shape == (7, n) and rec.air.shape == (7, n, 4)
    assert np.array_equal(rec.t_s, np.r_[data["t"][:6], 0.6])
    assert np.array_equal(rec.X[6], data["X"][1]) and rec.topology_rows == rows + n * (n - 1)
    assert len(rec.trajectory_frame(PHASES)) == 7 * n


def test_a_ctrl_c_in_the_separation_update_leaves_a_whole_record(tmp_path, monkeypatch):
    """Regression: a Ctrl-C landing in the separation update, after the step's topology rows were
    committed but before the step was, left rows pointing at a step that did not exist, and
    writing the interrupted run's files failed (IndexError). The step is committed first."""
    rec, data = fake_run(T=6, topology_log="all")

    def interrupted(t_s, X):
        raise KeyboardInterrupt

    monkeypatch.setattr(rec.separation, "add", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rec.record_step(0.6, data["phase"][0], data["X"][0], data["u"][0], data["cmd"][0], data["w"][0],
                        data["g"][0])
    assert rec.n_steps == 7 and rec.separation.samples == 6
    rec.write(tmp_path, None, PHASES)
    topo = pd.read_csv(tmp_path / "topology.csv")
    assert topo.t.max() == pytest.approx(0.6) and len(topo) == 7 * rec.n * (rec.n - 1)
