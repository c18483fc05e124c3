"""Shared local frame ↔ geodetic (simbase.geodesy)."""
import math

import numpy as np
import pytest

from simbase.geodesy import WGS84_A_M, WGS84_E2, LocalFrame, meridian_radius_m, normal_radius_m


def _ecef(lat, lon, h):
    """Exact WGS84 geodetic → ECEF (second implementation for the checks)."""
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    return np.stack([(n + h) * np.cos(lat) * np.cos(lon),
                     (n + h) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - WGS84_E2) + h) * np.sin(lat)], axis=-1)


def _enu_north_east(frame, lat, lon, h):
    """Exact tangent-plane (north, east) of a point about the frame origin at h0."""
    lat0, lon0 = frame.lat0_rad, frame.lon0_rad
    d = _ecef(lat, lon, h) - _ecef(np.float64(lat0), np.float64(lon0), np.float64(frame.h0_m))
    e_hat = np.array([-math.sin(lon0), math.cos(lon0), 0.0])
    n_hat = np.array([-math.sin(lat0) * math.cos(lon0), -math.sin(lat0) * math.sin(lon0),
                      math.cos(lat0)])
    return d @ n_hat, d @ e_hat


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (math.radians(40), 0.0, 3000.0),
                                    (math.radians(-33), math.radians(151), 0.0),
                                    (math.radians(60), math.radians(179.9), 500.0)])
def test_round_trip_below_1mm_at_20km(origin):
    rng = np.random.default_rng(1)
    frame = LocalFrame(*origin)
    x = rng.uniform(-20e3, 20e3, 500)
    y = rng.uniform(-20e3, 20e3, 500)
    h = rng.uniform(100.0, 6000.0, 500)
    lat, lon, h2 = frame.to_geodetic(x, y, h)
    xb, yb, hb = frame.from_geodetic(lat, lon, h2)
    assert np.max(np.abs(xb - x)) < 1e-3
    assert np.max(np.abs(yb - y)) < 1e-3
    assert np.array_equal(hb, h)
    # 20 km really moved the point: the test is not round-tripping zeros.
    assert np.ptp(lat) > 1e-3 and np.ptp(lon) > 1e-3


def test_radii_closed_form_values():
    assert normal_radius_m(0.0) == pytest.approx(WGS84_A_M, abs=1e-6)
    assert meridian_radius_m(0.0) == pytest.approx(WGS84_A_M * (1 - WGS84_E2), abs=1e-6)
    polar = WGS84_A_M / math.sqrt(1 - WGS84_E2)  # both radii equal c = a²/b at the pole
    assert normal_radius_m(math.pi / 2) == pytest.approx(polar, abs=1e-6)
    assert meridian_radius_m(math.pi / 2) == pytest.approx(polar, abs=1e-6)
    assert polar == pytest.approx(6399593.6258, abs=1e-3)


def test_local_frame_matches_exact_tangent_plane_near_origin():
    frame = LocalFrame(math.radians(40.0), math.radians(10.0), 3000.0)
    rng = np.random.default_rng(2)
    # Near the origin (1 m) the linear map is the tangent plane to ~1e-6 relative.
    x = rng.uniform(-1, 1, 50)
    y = rng.uniform(-1, 1, 50)
    lat, lon, h = frame.to_geodetic(x, y, 3000.0)
    n, e = _enu_north_east(frame, lat, lon, h)
    np.testing.assert_allclose(n, x, atol=2e-6)
    np.testing.assert_allclose(e, y, atol=2e-6)
    # At 1 km the departure is of order d²/R (≈ 0.1 m), as docs/jsbsim.md records (1 m at 4.5 km).
    x = rng.uniform(-1000, 1000, 50)
    y = rng.uniform(-1000, 1000, 50)
    lat, lon, h = frame.to_geodetic(x, y, 3000.0)
    n, e = _enu_north_east(frame, lat, lon, h)
    err = np.hypot(n - x, e - y)
    assert err.max() < 0.2


def test_broadcasting_shapes():
    frame = LocalFrame(0.7, 0.1)
    lat, lon, h = frame.to_geodetic(np.zeros(5), 0.0, 1000.0)
    assert lat.shape == lon.shape == h.shape == (5,)
    assert np.all(lat == 0.7) and np.all(lon == 0.1)


@pytest.mark.parametrize("args", [(math.pi / 2, 0.0), (float("nan"), 0.0), (0.1, 4.0),
                                  (0.1, 0.0, float("inf"))])
def test_bad_origin_is_a_clear_error(args):
    with pytest.raises(ValueError, match="LocalFrame"):
        LocalFrame(*args)
