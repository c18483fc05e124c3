"""Golden reference results: the paper mission on both backends against stored data.

``tests/reference/paper_<fdm>.csv`` holds every aircraft's state at 1 Hz (and the throttle);
``tests/reference/paper_<fdm>.json`` the summary figures docs/results.md reports. A change that
moves any signal by more than its tolerance below fails here: behaviour never changes
silently. A change may rewrite the references (``python -m pytest --update-reference``,
then commit the files) only when it changes what is simulated on purpose (a law, a default,
a model, a rate); the commit says so and the results of docs/results.md are re-measured with it.

Tolerances, per signal: chosen well above the differences between the numpy and numba
paths of the same model (< 0.1 m, < 1e-3 rad over 340 s, tests/test_guidance_equivalence.py)
and well below any change of behaviour worth noticing.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from simbase.angles import wrap_pi

REFERENCE_DIR = Path(__file__).resolve().parent / "reference"
SAMPLE_S = 1.0
SIGNALS = ("x", "y", "h", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "throttle")
TOLERANCE = {"x": 1.0, "y": 1.0, "h": 0.5, "V": 0.05, "alpha": 1e-3, "beta": 1e-3, "p": 5e-3, "q": 5e-3,
             "r": 5e-3, "phi": 1e-3, "theta": 1e-3, "psi": 1e-3, "throttle": 5e-3}  # m, m/s, rad, rad/s, 1
SUMMARY_TOLERANCE = {"min_separation_m": 1.0, "final_formation_rms_error_m": 0.02,
                     "final_speed_spread_mps": 0.02, "times_s": 0.15}  # times: about one guidance step


def sample(traj: pd.DataFrame) -> pd.DataFrame:
    """The trajectory at whole seconds, every aircraft, the reference's columns."""
    t = traj["t"].to_numpy()
    keep = np.isclose(t / SAMPLE_S, np.round(t / SAMPLE_S), atol=1e-6)
    return traj.loc[keep, ["t", "aircraft", *SIGNALS]].reset_index(drop=True)


def summary_figures(s: dict) -> dict:
    keys = ("status", "assignment", "arrival_times_s", "phase_start_s", "min_separation_m",
            "min_separation_pair", "final_formation_rms_error_m", "final_speed_spread_mps")
    return {k: s[k] for k in keys} | {
        "n_collisions": len(s["collisions"]),
        "pair_2_3_max_weight_above_0_5": s["pair_2_3"]["max_weight"] > 0.5}


@pytest.mark.parametrize("fixture", ["paper_run", "paper_run_jsbsim"])
def test_paper_mission_matches_the_golden_reference(fixture, request, update_reference):
    sc, mission, summary, out = request.getfixturevalue(fixture)
    fdm = mission.opt.fdm
    got = sample(pd.read_csv(out / "trajectory.csv"))
    figures = summary_figures(summary)
    csv_path, json_path = REFERENCE_DIR / f"paper_{fdm}.csv", REFERENCE_DIR / f"paper_{fdm}.json"
    if update_reference:
        REFERENCE_DIR.mkdir(exist_ok=True)
        got.to_csv(csv_path, index=False, float_format="%.9g")
        json_path.write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n")
        return
    assert csv_path.is_file(), f"{csv_path} is missing: run python -m pytest --update-reference once"
    ref = pd.read_csv(csv_path)
    want = json.loads(json_path.read_text())
    assert len(got) == len(ref) and (got["t"].to_numpy() == ref["t"].to_numpy()).all()
    assert (got["aircraft"].to_numpy() == ref["aircraft"].to_numpy()).all()
    for name in SIGNALS:
        d = got[name].to_numpy() - ref[name].to_numpy()
        if name == "psi":
            d = wrap_pi(d)
        worst = np.abs(d).max()
        assert worst <= TOLERANCE[name], (
            f"{fdm}: {name} differs by up to {worst:.3g} (tolerance {TOLERANCE[name]})")
    for key in ("status", "assignment", "min_separation_pair", "n_collisions",
                "pair_2_3_max_weight_above_0_5"):
        assert figures[key] == want[key], key
    for key in ("min_separation_m", "final_formation_rms_error_m", "final_speed_spread_mps"):
        assert abs(figures[key] - want[key]) <= SUMMARY_TOLERANCE[key], (key, figures[key], want[key])
    for group in ("arrival_times_s", "phase_start_s"):
        for k, v in want[group].items():
            assert abs(figures[group][k] - v) <= SUMMARY_TOLERANCE["times_s"], (
                group, k, figures[group][k], v)
