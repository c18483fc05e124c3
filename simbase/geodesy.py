"""A shared local north-east-up frame about one geodetic origin (WGS84).

Every JSBSim instance integrates on its own ellipsoid position; the fleet is compared in
one local frame (docs/jsbsim.md §6):

    x_N = (lat − lat0) (R_M + h0)
    y_E = (lon − lon0) (R_N + h0) cos lat0
    h   = geodetic altitude (m above the ellipsoid / sea level), unchanged

with the WGS84 meridian and normal radii R_M, R_N evaluated once at the origin. The map is
linear, so the round trip is exact to rounding. It departs from the exact tangent plane by
about d²/(2R) (≈ 1 m at 4.5 km, 21 m at 20 km), the same for every aircraft, so relative
geometry at formation scale is unaffected.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["WGS84_A_M", "WGS84_F", "WGS84_E2", "meridian_radius_m", "normal_radius_m", "LocalFrame"]

WGS84_A_M = 6378137.0  # semi-major axis
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared


def meridian_radius_m(lat_rad: float | np.ndarray) -> float | np.ndarray:
    """WGS84 meridian radius of curvature R_M(lat) = a(1 − e²)/(1 − e² sin²lat)^1.5, m."""
    s2 = np.sin(lat_rad) ** 2
    return WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5


def normal_radius_m(lat_rad: float | np.ndarray) -> float | np.ndarray:
    """WGS84 prime-vertical (normal) radius of curvature R_N(lat) = a/√(1 − e² sin²lat), m."""
    s2 = np.sin(lat_rad) ** 2
    return WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s2)


@dataclass(frozen=True)
class LocalFrame:
    """Local x-north / y-east / h-up frame about ``(lat0_rad, lon0_rad)``.

    Parameters
    ----------
    lat0_rad, lon0_rad : float
        Geodetic latitude and longitude of the origin (rad); |lat0| < 89° so that the
        east scale ``cos lat0`` stays well conditioned.
    h0_m : float
        Altitude at which the radii are taken (m); default sea level.
    """

    lat0_rad: float
    lon0_rad: float
    h0_m: float = 0.0
    _north_m_per_rad: float = field(init=False, repr=False)
    _east_m_per_rad: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("lat0_rad", "lon0_rad", "h0_m"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise ValueError(f"LocalFrame {name} = {v!r}; expected a finite number")
        if abs(self.lat0_rad) >= math.radians(89.0):
            raise ValueError(f"LocalFrame lat0_rad = {self.lat0_rad!r}; expected |lat0| < 89° "
                             "(in radians): the east scale cos(lat0) vanishes at the poles")
        if abs(self.lon0_rad) > math.pi:
            raise ValueError(f"LocalFrame lon0_rad = {self.lon0_rad!r}; expected a value in [-pi, pi]")
        north = float(meridian_radius_m(self.lat0_rad)) + float(self.h0_m)
        east = (float(normal_radius_m(self.lat0_rad)) + float(self.h0_m)) * math.cos(self.lat0_rad)
        object.__setattr__(self, "_north_m_per_rad", north)
        object.__setattr__(self, "_east_m_per_rad", east)

    @property
    def north_m_per_rad(self) -> float:
        """Metres north per radian of latitude, R_M(lat0) + h0."""
        return self._north_m_per_rad

    @property
    def east_m_per_rad(self) -> float:
        """Metres east per radian of longitude, (R_N(lat0) + h0) cos lat0."""
        return self._east_m_per_rad

    def to_geodetic(self, x_m, y_m, h_m):
        """Local (x north, y east, h up) → (lat rad, lon rad, h m); arrays broadcast."""
        x, y, h = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x_m, y_m, h_m)))
        lat = self.lat0_rad + x / self._north_m_per_rad
        lon = self.lon0_rad + y / self._east_m_per_rad
        return lat, lon, h.copy()

    def from_geodetic(self, lat_rad, lon_rad, h_m):
        """(lat rad, lon rad, h m) → local (x north, y east, h up) m; arrays broadcast.

        Longitude differences are wrapped to (−π, π] so the frame works across ±180°.
        """
        lat, lon, h = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                            for v in (lat_rad, lon_rad, h_m)))
        dlon = lon - self.lon0_rad
        dlon = dlon - 2.0 * np.pi * np.round(dlon / (2.0 * np.pi))
        x = (lat - self.lat0_rad) * self._north_m_per_rad
        y = dlon * self._east_m_per_rad
        return x, y, h.copy()
