"""ISA (1976 standard atmosphere) troposphere, as JSBSim's FGStandardAtmosphere computes it."""
from __future__ import annotations

import numpy as np

__all__ = [
    "R_AIR_JKGK", "GAMMA_AIR", "T0_K", "P0_PA", "LAPSE_KPM", "G0_MPS2", "EARTH_RADIUS_M", "TROPOPAUSE_M",
    "isa",
]

R_AIR_JKGK = 287.05287  # specific gas constant of dry air, J/(kg K)
GAMMA_AIR = 1.4
T0_K = 288.15
P0_PA = 101325.0
LAPSE_KPM = -0.0065  # troposphere lapse rate, K/m
G0_MPS2 = 9.80665
EARTH_RADIUS_M = 6356766.0  # radius used by the 1976 standard for geopotential altitude
TROPOPAUSE_M = 11000.0  # geopotential


def isa(h_m):
    """Density, speed of sound, temperature and pressure at geometric altitude ``h_m``.

    Parameters
    ----------
    h_m : float or array (N,)
        Geometric altitude above sea level, m; valid from -500 m to 11 km (above the
        tropopause the isothermal layer is used up to 20 km).

    Returns
    -------
    rho_kgm3, a_mps, T_K, p_Pa : arrays shaped like ``h_m``
    """
    h = np.asarray(h_m, dtype=float)
    hg = h * EARTH_RADIUS_M / (EARTH_RADIUS_M + h)  # geopotential altitude (JSBSim uses it)
    ht = np.minimum(hg, TROPOPAUSE_M)
    T = T0_K + LAPSE_KPM * ht
    p = P0_PA * (T / T0_K) ** (-G0_MPS2 / (LAPSE_KPM * R_AIR_JKGK))
    above = hg - ht  # > 0 only in the isothermal stratosphere
    p = p * np.exp(-G0_MPS2 * above / (R_AIR_JKGK * T))
    rho = p / (R_AIR_JKGK * T)
    a = np.sqrt(GAMMA_AIR * R_AIR_JKGK * T)
    return rho, a, T, p
