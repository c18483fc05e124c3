"""aircraft.wind_kernel against the numpy reference of aircraft.wind (rtol 1e-12): whole
WindField series, method="numba" against method="numpy", in both correlation modes and at
low altitude (height-dependent scales), with gusts and a log-profile wind."""
from __future__ import annotations

import numpy as np
import pytest

from aircraft.wind import DiscreteGust, WindField, WindParams


@pytest.mark.parametrize("corr", ["independent", "frozen"])
@pytest.mark.parametrize("h0", [3000.0, 150.0], ids=["high", "low"])
def test_numba_turbulence_equals_numpy(corr, h0):
    p = WindParams(severity="severe", correlation=corr, profile="log", steady_wind_mps=(4.0, -3.0, 0.5),
                   gusts=(DiscreteGust(0.5, (1.0, 2.0, -3.0), length_m=200.0),), frozen_triads=32)
    n, dt = 4, 1.0 / 40.0
    fields = [WindField(p, n, 21, dt, method=m) for m in ("numba", "numpy")]
    rng = np.random.default_rng(2)
    P = np.column_stack([rng.uniform(-1e3, 1e3, (n, 2)), h0 + rng.uniform(-50, 50, n)])
    V = rng.uniform(130, 170, n)
    psi = rng.uniform(-np.pi, np.pi, n)
    for _ in range(300):
        a, b = (f.step(P, V, psi, vertical_speed_mps=np.full(n, 2.0)) for f in fields)
        for x, y in zip(a, b):
            # the rate is a difference over dt: its rounding is that of the wind over dt
            scale = 1.0 if x is not a.accel_mps2 else np.abs(a.velocity_mps).max() / dt
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * scale)
        P[:, 0] += V * np.cos(psi) * dt
        P[:, 1] += V * np.sin(psi) * dt
        P[:, 2] += 2.0 * dt
        psi += 0.01
