"""Cross-validation of the analytic A4 against the JSBSim A4 (docs/results.md "Cross-validation"), live.

Targets (not loosened): α within 0.3°, elevator within 0.005 rad, throttle within 0.03,
every mode's ωn within 15 %, at 130/150/170 m/s, 3000 m, aero scale 1.0 and 1.5.
"""
import numpy as np
import pytest

from aircraft.linearize import MODE_NAMES
from aircraft.trim import (
    CROSS_VALIDATION_SCALES,
    CROSS_VALIDATION_SPEEDS_MPS,
    TARGET_ALPHA_RAD,
    TARGET_ELEVATOR_RAD,
    TARGET_THROTTLE,
    TARGET_WN_REL,
    compare_backends,
)


@pytest.fixture(scope="module")
def rows():
    return compare_backends()


def test_all_conditions_compared(rows):
    got = [(r["scale"], r["speed_mps"]) for r in rows]
    assert got == [(k, v) for k in CROSS_VALIDATION_SCALES for v in CROSS_VALIDATION_SPEEDS_MPS]


def test_trim_targets(rows):
    for r in rows:
        cond = f"k = {r['scale']}, V = {r['speed_mps']} m/s"
        assert abs(r["d_alpha_rad"]) <= TARGET_ALPHA_RAD, (
            f"alpha off by {np.degrees(r['d_alpha_rad']):.3f} deg at {cond}")
        assert abs(r["d_elevator_rad"]) <= TARGET_ELEVATOR_RAD, (
            f"elevator off by {r['d_elevator_rad']:.5f} rad at {cond}")
        assert abs(r["d_throttle"]) <= TARGET_THROTTLE, f"throttle off by {r['d_throttle']:.4f} at {cond}"


@pytest.mark.parametrize("mode", MODE_NAMES)
def test_mode_frequency_targets(rows, mode):
    for r in rows:
        assert r[f"{mode}_wn_rel"] <= TARGET_WN_REL, (
            f"{mode} wn analytic {r[f'{mode}_wn_analytic']:.4g} vs JSBSim {r[f'{mode}_wn_jsbsim']:.4g} "
            f"rad/s at k = {r['scale']}, V = {r['speed_mps']} m/s")


def test_differences_are_real_comparisons(rows):
    """The rows hold two independent models: the JSBSim side is not a copy of the analytic one."""
    for r in rows:
        assert r["alpha_rad_analytic"] != r["alpha_rad_jsbsim"]
        assert r["d_alpha_rad"] == pytest.approx(r["alpha_rad_analytic"] - r["alpha_rad_jsbsim"])
    # the scaled aircraft trims at lower alpha (more lift per alpha) on both backends
    by = {(r["scale"], r["speed_mps"]): r for r in rows}
    for v in CROSS_VALIDATION_SPEEDS_MPS:
        for side in ("analytic", "jsbsim"):
            assert by[(1.5, v)][f"alpha_rad_{side}"] < by[(1.0, v)][f"alpha_rad_{side}"]
