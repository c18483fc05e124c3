"""Unit conversions: the one place where feet, pounds, slugs and degrees are known.

Multiply a value in the unit on the left of a name to get the unit on the right,
e.g. ``h_m = h_ft * FT_TO_M``.
"""
from __future__ import annotations

import math

__all__ = [
    "FT_TO_M", "M_TO_FT", "LBF_TO_N", "N_TO_LBF", "LB_TO_KG", "SLUG_TO_KG", "SLUGFT2_TO_KGM2", "FT2_TO_M2",
    "LBFFT_TO_NM", "PSF_TO_PA", "SLUGFT3_TO_KGM3", "DEG_TO_RAD", "RAD_TO_DEG", "G0_MPS2",
]

FT_TO_M = 0.3048
M_TO_FT = 1.0 / FT_TO_M
LBF_TO_N = 4.4482216152605
N_TO_LBF = 1.0 / LBF_TO_N
LB_TO_KG = 0.45359237
SLUG_TO_KG = LBF_TO_N / FT_TO_M  # 14.5939...
SLUGFT2_TO_KGM2 = SLUG_TO_KG * FT_TO_M**2
FT2_TO_M2 = FT_TO_M**2
LBFFT_TO_NM = LBF_TO_N * FT_TO_M
PSF_TO_PA = LBF_TO_N / FT_TO_M**2
SLUGFT3_TO_KGM3 = SLUG_TO_KG / FT_TO_M**3
DEG_TO_RAD = math.pi / 180.0
RAD_TO_DEG = 180.0 / math.pi
G0_MPS2 = 9.80665  # standard gravity
