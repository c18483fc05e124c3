"""aircraft.wind: MIL-F-8785C scales and spectra, the generator's σ and Welch PSD against the
Dryden formulas, the exact 1-cosine gust, the log profile, seeds, frozen-field correlation."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from aircraft.wind import (
    KT_TO_MPS,
    DiscreteGust,
    WindField,
    WindParams,
    dryden_psd,
    gust_profile,
    sigma_p,
    turbulence_scales,
)
from simbase.units import FT_TO_M

DT = 1.0 / 40.0
V = 150.0
H = 3000.0
FS = 1.0 / DT
# Bands (Hz): the low-frequency plateau below the spectral corner V / (2 pi L) = 0.045 Hz and
# the bend (0.015-0.08), then octaves to 10.24 Hz (half the Nyquist frequency).
BANDS = [(0.015, 0.08)] + [(0.08 * 2 ** k, 0.08 * 2 ** (k + 1)) for k in range(7)]


def fly(params, n, seed, steps, headings=None, spacing_m=5e4, h=H):
    """Straight level tracks at V: returns velocity (T, N, 3), accel (T, N, 3), rates (T, N, 3)."""
    wf = WindField(params, n, seed, DT)
    psi = np.zeros(n) if headings is None else np.asarray(headings, float)
    P = np.zeros((n, 3))
    P[:, 1] = np.arange(n) * spacing_m
    P[:, 2] = h
    d = np.column_stack([np.cos(psi), np.sin(psi), np.zeros(n)])
    out = [np.empty((steps, n, 3)) for _ in range(3)]
    for k in range(steps):
        s = wf.step(P, np.full(n, V), psi)
        out[0][k], out[1][k], out[2][k] = s.velocity_mps, s.accel_mps2, s.gust_rates_rps
        P += V * DT * d
    return out


def sampled_dryden(comp, f, sigma, L, b):
    """Dryden PSD (per Hz) of the process sampled at FS: the continuous spectrum folded about
    the sampling frequency, sum over k of S(|f + k FS|) (what exact samples have)."""
    k = np.arange(-200, 201)[:, None]
    fk = np.abs(f[None, :] + k * FS)
    return (2 * np.pi * dryden_psd(comp, 2 * np.pi * fk, V, sigma, L, b)).sum(axis=0)


def band_ratios(x, comp, sigma, L, b=27.5 * FT_TO_M):
    """Welch PSD (averaged over the columns of x (T, K)) / sampled Dryden PSD, band by band."""
    f, S = welch(x, fs=FS, nperseg=4096, axis=0)
    S = S.mean(axis=1)
    phi = sampled_dryden(comp, f, sigma, L, b)
    out = []
    for lo, hi in BANDS:
        m = (f >= lo) & (f < hi)
        out.append(np.trapezoid(S[m], f[m]) / np.trapezoid(phi[m], f[m]))
    return np.array(out)


def test_params_are_validated_naming_the_field():
    with pytest.raises(ValueError, match="severity"):
        WindParams(severity="strong")
    with pytest.raises(ValueError, match="wingspan_m"):
        WindParams(wingspan_m=True)
    with pytest.raises(ValueError, match="steady_wind_mps"):
        WindParams(steady_wind_mps=(1.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="frozen"):
        WindParams(source="jsbsim", correlation="frozen")
    with pytest.raises(ValueError, match="exactly one"):
        DiscreteGust(1.0, (0, 0, 5), length_m=100.0, duration_s=1.0)


def test_scales_are_the_specification_values():
    h_ft = H / FT_TO_M
    sc = turbulence_scales(H, "moderate")  # Figure 7, 10^-3, between 7500 and 15000 ft
    s_ft = 10.1 + (8.0 - 10.1) * (h_ft - 7500.0) / 7500.0
    assert sc.sigma_u == pytest.approx(s_ft * FT_TO_M, rel=1e-12)
    assert sc.sigma_w == sc.sigma_v == sc.sigma_u
    assert sc.L_u == sc.L_w == pytest.approx(1750.0 * FT_TO_M, rel=1e-12)
    lo = turbulence_scales(100 * FT_TO_M, "severe")  # low altitude, W20 = 45 kt
    d = 0.177 + 0.000823 * 100.0
    assert lo.sigma_w == pytest.approx(0.1 * 45 * KT_TO_MPS, rel=1e-12)
    assert lo.sigma_u == pytest.approx(0.1 * 45 * KT_TO_MPS / d ** 0.4, rel=1e-12)
    assert lo.L_w == pytest.approx(100 * FT_TO_M, rel=1e-12)
    assert lo.L_u == pytest.approx(100 / d ** 1.2 * FT_TO_M, rel=1e-12)
    # 1000-2000 ft: linear between the low model at 1000 ft and the high model at 2000 ft.
    a, m, b = (turbulence_scales(x * FT_TO_M, "light") for x in (1000.0, 1500.0, 2000.0))
    for k in range(6):
        assert m[k] == pytest.approx(0.5 * (a[k] + b[k]), rel=1e-12)
    assert a.sigma_u == pytest.approx(0.1 * 15 * KT_TO_MPS, rel=1e-12)  # continuous at 1000 ft
    assert b.L_u == pytest.approx(1750.0 * FT_TO_M, rel=1e-12)
    assert turbulence_scales(H, "none").sigma_u == 0.0


@pytest.mark.parametrize("comp", ["u", "v", "w", "p"])
def test_dryden_spectra_integrate_to_sigma_squared(comp):
    s, L, b = 2.0, 533.4, 8.38
    val, _ = quad(lambda w: dryden_psd(comp, w, V, s, L, b), 0, np.inf, limit=400)
    expect = sigma_p(s, L, b) ** 2 if comp == "p" else s * s
    assert val == pytest.approx(float(expect), rel=1e-6)


def test_independent_turbulence_has_the_specified_sigma_and_spectrum():
    """64 independent tracks x 600 s at 3000 m, moderate: σ of each axis within 10 % and the
    Welch PSD within 10 % of the (sampled) Dryden PSD in every band 0.015-10 Hz, for u, v, w
    and the rotational p_g, q_g, r_g (Welch's own scatter in the lowest band: about 2 %)."""
    W, _, R = fly(WindParams(severity="moderate"), 64, 3, 24000)
    sc = turbulence_scales(H, "moderate")
    s, L = float(sc.sigma_u), float(sc.L_u)
    np.testing.assert_allclose(W.reshape(-1, 3).std(axis=0), s, rtol=0.10)
    np.testing.assert_allclose(band_ratios(W[:, :, 0], "u", s, L), 1.0, atol=0.10)  # heading north: u
    np.testing.assert_allclose(band_ratios(W[:, :, 1], "v", s, L), 1.0, atol=0.10)
    np.testing.assert_allclose(band_ratios(W[:, :, 2], "w", s, L), 1.0, atol=0.10)
    np.testing.assert_allclose(band_ratios(R[:, :, 0], "p", s, L), 1.0, atol=0.10)
    np.testing.assert_allclose(band_ratios(R[:, :, 1], "q", s, L), 1.0, atol=0.10)
    np.testing.assert_allclose(band_ratios(R[:, :, 2], "r", s, L), 1.0, atol=0.10)
    assert R[:, :, 0].std() == pytest.approx(float(sigma_p(s, L, 27.5 * FT_TO_M)), rel=0.05)


def test_frozen_field_has_the_specified_sigma():
    """One frozen field crossed by 6 aircraft in 6 directions (200 s each): σ of every
    axis within 10 % of the specification."""
    psi = np.arange(6) * (2 * np.pi / 6)
    W, _, _ = fly(WindParams(severity="moderate", correlation="frozen"), 6, 4, 8000, headings=psi,
                  spacing_m=2e4)
    s = float(turbulence_scales(H, "moderate").sigma_u)
    np.testing.assert_allclose(W.reshape(-1, 3).std(axis=0), s, rtol=0.10)


@pytest.mark.slow
def test_frozen_field_spectrum_is_dryden_in_the_mean():
    """Eight frozen fields, each crossed in 12 directions (300 s): the mean Welch PSD of the
    along-track and vertical components is within 10 % of the sampled Dryden PSD in every
    octave band up to 2.56 Hz (one field alone scatters by up to ±25 % in a band: it is a
    finite sum of modes; its truncation at frozen_max_wavenumber_rpm removes energy above)."""
    psi = np.arange(12) * (2 * np.pi / 12)
    sc = turbulence_scales(H, "moderate")
    s, L = float(sc.sigma_u), float(sc.L_u)
    ra, rw = [], []
    for seed in range(8):
        W, _, _ = fly(WindParams(severity="moderate", correlation="frozen"), 12, seed, 12000, headings=psi,
                      spacing_m=2e4)
        ra.append(band_ratios(W[:, :, 0] * np.cos(psi) + W[:, :, 1] * np.sin(psi), "u", s, L)[:6])
        rw.append(band_ratios(W[:, :, 2], "w", s, L)[:6])
    np.testing.assert_allclose(np.mean(ra, axis=0), 1.0, atol=0.10)
    np.testing.assert_allclose(np.mean(rw, axis=0), 1.0, atol=0.10)


def test_frozen_correlation_near_strong_far_weak_trail_delayed():
    """Two aircraft 10 m abreast feel almost the same gusts (transverse correlation
    (1 - r/2L) e^{-r/L} = 0.97); 5 L abreast they are uncorrelated; an aircraft 600 m in
    trail meets its leader's gusts 600 / V s later (Taylor's hypothesis)."""
    p = WindParams(severity="moderate", correlation="frozen")
    wf = WindField(p, 4, 5, DT)
    L = float(turbulence_scales(H, "moderate").L_u)
    P = np.array([[0.0, 0.0, H], [0.0, 10.0, H], [0.0, 5 * L, H], [-600.0, 0.0, H]])
    steps = 12000
    W = np.empty((steps, 4, 3))
    for k in range(steps):
        W[k] = wf.step(P, np.full(4, V), np.zeros(4)).velocity_mps
        P[:, 0] += V * DT
    near = [np.corrcoef(W[:, 0, j], W[:, 1, j])[0, 1] for j in range(3)]
    far = [np.corrcoef(W[:, 0, j], W[:, 2, j])[0, 1] for j in range(3)]
    assert min(near) > 0.95
    assert max(np.abs(far)) < 0.3 and abs(np.mean(far)) < 0.15  # theory: |g(5L)|, f(5L) < 0.01
    lag = int(round(600.0 / (V * DT)))  # 160 steps
    trail = [np.corrcoef(W[:-lag, 0, j], W[lag:, 3, j])[0, 1] for j in range(3)]
    assert min(trail) > 0.999
    # Independent fields: no correlation between aircraft 10 m apart.
    Wi, _, _ = fly(WindParams(severity="moderate"), 2, 5, 6000, spacing_m=10.0)
    assert max(abs(np.corrcoef(Wi[:, 0, j], Wi[:, 1, j])[0, 1]) for j in range(3)) < 0.15


@pytest.mark.parametrize("corr", ["independent", "frozen"])
def test_seeds_reproduce_bit_for_bit_and_differ(corr):
    p = WindParams(severity="light", correlation=corr, steady_wind_mps=(3.0, -2.0, 0.0),
                   gusts=(DiscreteGust(1.0, (0.0, 0.0, 4.0), length_m=300.0),))
    a, b, c = (fly(p, 3, s, 400) for s in (7, 7, 8))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])
    if corr == "independent":  # aircraft i's stream does not depend on the fleet size
        one = fly(p, 1, 7, 400)
        np.testing.assert_array_equal(one[0][:, 0], a[0][:, 0])


@pytest.mark.parametrize("corr", ["independent", "frozen"])
def test_rate_is_the_forward_difference_of_the_series(corr):
    """W_k + Ẇ_k dt = W_{k+1}: the wind the FDM ramps over an interval is the next sample."""
    p = WindParams(severity="severe", correlation=corr, steady_wind_mps=(5.0, 0.0, 0.0),
                   gusts=(DiscreteGust(2.0, (0.0, 3.0, -2.0), duration_s=1.5),))
    W, A, _ = fly(p, 2, 9, 600)
    np.testing.assert_allclose(W[:-1] + A[:-1] * DT, W[1:], rtol=0, atol=1e-9)


@pytest.mark.parametrize("shape", ["full", "ramp"])
def test_one_minus_cosine_gust_is_exact(shape):
    """v = v_m/2 (1 - cos(pi x / d_m)) with x = V (t - t0): by length at constant airspeed,
    and by duration with x = t - t0; zero before the start, back to zero (full) or held."""
    amp = np.array([2.0, -1.0, 6.0])
    t0, d = 1.0, 120.0
    for gust, prog in ((DiscreteGust(t0, tuple(amp), length_m=d, shape=shape), lambda t: V * (t - t0)),
                       (DiscreteGust(t0, tuple(amp), duration_s=d / V, shape=shape), lambda t: (t - t0) * V)):
        W, _, _ = fly(WindParams(gusts=(gust,)), 1, 0, 200)
        t = np.arange(200) * DT
        x = prog(t)
        f = 0.5 * (1 - np.cos(np.pi * x / d))
        if shape == "full":
            f = np.where((x < 0) | (x >= 2 * d), 0.0, f)
        else:
            f = np.where(x < 0, 0.0, np.where(x >= d, 1.0, f))
        np.testing.assert_allclose(W[:, 0, :], f[:, None] * amp, rtol=0, atol=1e-12)
    assert gust_profile(0.5 * d, d, shape) == pytest.approx(0.5)


def test_log_profile_and_onset():
    z0, href = 2.0 * FT_TO_M, 20.0 * FT_TO_M
    p = WindParams(steady_wind_mps=(8.0, 6.0, 1.0), profile="log")
    wf = WindField(p, 3, 0, DT)
    h = np.array([href, 100.0, 3000.0])
    s = wf.step(np.column_stack([np.zeros(3), np.zeros(3), h]), np.full(3, V), np.zeros(3),
                vertical_speed_mps=np.array([0.0, 10.0, 0.0]))
    f = np.log(h / z0) / np.log(href / z0)
    np.testing.assert_allclose(s.velocity_mps[:, 0], 8.0 * f, rtol=1e-12)
    np.testing.assert_allclose(s.velocity_mps[:, 1], 6.0 * f, rtol=1e-12)
    np.testing.assert_allclose(s.velocity_mps[:, 2], 1.0, rtol=1e-12)  # vertical: uniform
    # climbing at 10 m/s through the shear: Ẇ = W_ref f'(h) ḣ (forward difference, 1e-4)
    dh = 10.0 * DT  # the forward difference over the step, ≈ W_ref f'(h) ḣ = 0.347 m/s²
    expect = 8.0 * (np.log((100.0 + dh) / z0) - np.log(100.0 / z0)) / np.log(href / z0) / DT
    np.testing.assert_allclose(s.accel_mps2[1, 0], expect, rtol=1e-9)
    assert expect == pytest.approx(8.0 / (100.0 * np.log(href / z0)) * 10.0, rel=2e-3)
    q = WindField(WindParams(steady_wind_mps=(10.0, 0.0, 0.0), onset_s=4.0), 1, 0, DT)
    w = [q.step(np.array([[0.0, 0.0, H]]), np.array([V]), np.zeros(1)).velocity_mps[0, 0] for _ in range(200)]
    assert w[0] == 0.0 and w[80] == pytest.approx(5.0) and w[-1] == 10.0


def test_jsbsim_native_settings_and_seeds():
    p = WindParams(severity="moderate", source="jsbsim")
    t = p.jsbsim_turbulence(3, 11)
    props = t.properties()
    assert props["atmosphere/turb-type"] == 3.0
    assert props["atmosphere/turbulence/milspec/severity"] == 4.0
    assert props["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] == pytest.approx(50.63, abs=0.01)
    assert len(set(t.seeds)) == 3 and t == p.jsbsim_turbulence(3, 11)
    assert WindParams(severity="moderate").jsbsim_turbulence(3, 11) is None
    # source = "jsbsim": the project generates no continuous turbulence
    W, _, R = fly(p, 2, 1, 50)
    assert np.all(W == 0.0) and np.all(R == 0.0)
