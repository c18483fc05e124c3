"""The aircraft data packed for the numba kernels: one flat float64 vector, a declared layout.

Every kernel of the analytic model (:mod:`aircraft.aero_kernel`, :mod:`aircraft.engine_kernel`,
:mod:`aircraft.dynamics_kernel`, :mod:`aircraft.analytic_fdm_kernel`) and the controller's
model-term kernels take the parameters of :class:`aircraft.params.AircraftParams` and the
aerodynamic scale k as ONE array ``pk`` (:func:`pack_params`): one array argument keeps
the numba dispatch cheap and every kernel has one compiled signature.

``pk`` holds the scalar block declared by :data:`PACKED` (one ``(name, size)`` list; the
``I_*`` constants below are its offsets, bound at import so numba freezes them), then the
CL(α) / CD0(α) tables and the engine's 3-D thrust map, whose offsets and sizes are stored
in the scalar block (``I_OFF_*``, ``I_N_*``).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from aircraft.aero import aero_scale_vector
from aircraft.params import AircraftParams
from simbase.layout import Layout

# Scalar aerodynamic derivatives, named as the fields of AircraftParams.aero.
AERO_SCALARS: tuple[str, ...] = (
    "CL_q", "CL_de", "CD_induced_k", "CD_beta_abs", "CD_de_abs", "CY_beta", "CY_p", "CY_r", "CY_da",
    "CY_dr", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cl_da_mach", "Cl_dr", "Cm0", "Cm_alpha", "Cm_q",
    "Cm_adot", "Cm_de", "Cm_de_mach", "Cn_beta", "Cn_p", "Cn_r", "Cn_da", "Cn_dr", "alpha_max_rad")

# Optional scalar derivatives (default 0: the kernels skip the term), see AeroDerivatives.
AERO_OPTIONAL_SCALARS: tuple[str, ...] = ("Cl_beta_alpha",)

PACKED = Layout("packed aircraft parameters", [
    ("mass_kg", 1),
    ("c", 9),  # Stevens & Lewis c1..c9, AircraftParams.c order
    ("wing_area_m2", 1), ("span_m", 1), ("chord_m", 1),
    *((name, 1) for name in AERO_SCALARS),
    ("aero_ref_offset_m", 3),  # CG -> aerodynamic reference point, body axes
    ("thrust_offset_m", 3),  # CG -> thrust point, body axes
    ("throttle_min", 1), ("throttle_max", 1),
    ("surface_lower_rad", 3), ("surface_upper_rad", 3),  # [δe, δa, δr]
    ("aero_k", 6),  # aero scale k per AERO_AXES [drag, side, lift, roll, pitch, yaw]
    ("n_alpha", 1), ("off_alpha", 1), ("off_CL", 1), ("off_CD0", 1),
    ("n_throttle", 1), ("off_throttle", 1), ("n_speed", 1), ("off_speed", 1),
    ("n_altitude", 1), ("off_altitude", 1),
    ("off_thrust", 1),  # thrust_table_n[ih, iv, it] at off_thrust + (ih * n_speed + iv) * n_throttle + it
    # Optional aerodynamic terms (AeroDerivatives defaults 0), appended last so that every offset
    # above is unchanged.
    *((name, 1) for name in AERO_OPTIONAL_SCALARS),
])
N_SCALARS = PACKED.size

I_MASS = PACKED.mass_kg
I_C = PACKED.c
I_AREA = PACKED.wing_area_m2
I_SPAN = PACKED.span_m
I_CHORD = PACKED.chord_m
I_CL_Q = PACKED.CL_q
I_CL_DE = PACKED.CL_de
I_CD_K = PACKED.CD_induced_k
I_CD_BETA = PACKED.CD_beta_abs
I_CD_DE = PACKED.CD_de_abs
I_CY_BETA = PACKED.CY_beta
I_CY_P = PACKED.CY_p
I_CY_R = PACKED.CY_r
I_CY_DA = PACKED.CY_da
I_CY_DR = PACKED.CY_dr
I_CLL_BETA = PACKED.Cl_beta
I_CLL_P = PACKED.Cl_p
I_CLL_R = PACKED.Cl_r
I_CLL_DA = PACKED.Cl_da
I_CLL_DA_MACH = PACKED.Cl_da_mach
I_CLL_DR = PACKED.Cl_dr
I_CLL_BETA_ALPHA = PACKED.Cl_beta_alpha
I_CM0 = PACKED.Cm0
I_CM_ALPHA = PACKED.Cm_alpha
I_CM_Q = PACKED.Cm_q
I_CM_ADOT = PACKED.Cm_adot
I_CM_DE = PACKED.Cm_de
I_CM_DE_MACH = PACKED.Cm_de_mach
I_CN_BETA = PACKED.Cn_beta
I_CN_P = PACKED.Cn_p
I_CN_R = PACKED.Cn_r
I_CN_DA = PACKED.Cn_da
I_CN_DR = PACKED.Cn_dr
I_ALPHA_MAX = PACKED.alpha_max_rad
I_RA = PACKED.aero_ref_offset_m
I_RT = PACKED.thrust_offset_m
I_THR_MIN = PACKED.throttle_min
I_THR_MAX = PACKED.throttle_max
I_LO = PACKED.surface_lower_rad
I_HI = PACKED.surface_upper_rad
I_K = PACKED.aero_k
I_K_DRAG, I_K_SIDE, I_K_LIFT, I_K_ROLL, I_K_PITCH, I_K_YAW = (I_K + j for j in range(6))
I_N_ALPHA = PACKED.n_alpha
I_OFF_ALPHA = PACKED.off_alpha
I_OFF_CL = PACKED.off_CL
I_OFF_CD0 = PACKED.off_CD0
I_N_THR = PACKED.n_throttle
I_OFF_THR = PACKED.off_throttle
I_N_SPD = PACKED.n_speed
I_OFF_SPD = PACKED.off_speed
I_N_ALT = PACKED.n_altitude
I_OFF_ALT = PACKED.off_altitude
I_OFF_THRUST = PACKED.off_thrust


def pack_params(params: AircraftParams, scale: float | Mapping[str, float] = 1.0) -> np.ndarray:
    """Pack ``params`` and the aerodynamic scale k into one flat float64 array.

    Parameters
    ----------
    params : AircraftParams
    scale : k (C_act = k C_nom), one value or a dict by ``aero.AERO_AXES`` name

    Returns
    -------
    pk : (N_SCALARS + tables,) float64, C-contiguous, writable (one numba type only).
    """
    ad, e, lim = params.aero, params.engine, params.limits
    k = aero_scale_vector(scale)
    tabs = [ad.alpha_table_rad, ad.CL_alpha_table, ad.CD0_alpha_table, e.throttle_table,
            e.speed_table_mps, e.altitude_table_m, e.thrust_table_n]
    pk = np.zeros(N_SCALARS + sum(int(np.size(t)) for t in tabs))
    L = PACKED
    pk[L.mass_kg] = params.mass_kg
    pk[L.slice("c")] = params.c
    pk[L.wing_area_m2], pk[L.span_m], pk[L.chord_m] = params.wing_area_m2, params.span_m, params.chord_m
    for name in AERO_SCALARS + AERO_OPTIONAL_SCALARS:
        pk[getattr(L, name)] = getattr(ad, name)
    pk[L.slice("aero_ref_offset_m")] = ad.aero_ref_offset_m
    pk[L.slice("thrust_offset_m")] = e.thrust_offset_m
    pk[L.throttle_min], pk[L.throttle_max] = e.throttle_min, e.throttle_max
    pk[L.slice("surface_lower_rad")] = lim.lower_rad
    pk[L.slice("surface_upper_rad")] = lim.upper_rad
    pk[L.slice("aero_k")] = k
    off = N_SCALARS
    offsets = []
    for t in tabs:
        flat = np.ascontiguousarray(t, dtype=float).ravel()
        pk[off:off + flat.size] = flat
        offsets.append(off)
        off += flat.size
    pk[L.n_alpha] = ad.alpha_table_rad.size
    pk[L.off_alpha], pk[L.off_CL], pk[L.off_CD0] = offsets[0], offsets[1], offsets[2]
    pk[L.n_throttle], pk[L.off_throttle] = e.throttle_table.size, offsets[3]
    pk[L.n_speed], pk[L.off_speed] = e.speed_table_mps.size, offsets[4]
    pk[L.n_altitude], pk[L.off_altitude] = e.altitude_table_m.size, offsets[5]
    pk[L.off_thrust] = offsets[6]
    pk.setflags(write=False)  # constant; and every kernel then sees one array type (one compilation)
    return pk


__all__ = (["PACKED", "AERO_SCALARS", "AERO_OPTIONAL_SCALARS", "N_SCALARS", "pack_params"]
           + [n for n in dir() if n.startswith("I_")])
