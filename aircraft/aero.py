"""Aerodynamic coefficients, forces and moments of the analytic model (vectorised over N).

The model is the JSBSim type's (the A4's by default), read off it by ``python -m aircraft.extract`` (see
:class:`aircraft.params.AeroDerivatives` for the formulas). The paper's aerodynamic
mismatch C_act = k · C_nom (Section 4, k = 1.5) is applied per axis to EVERY term of the
axis, the CL-dependent induced drag included, so the total CD is exactly k × nominal.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from aircraft.atmosphere import isa
from aircraft.params import AircraftParams
from aircraft.state import S

__all__ = [
    "AERO_AXES", "aero_scale_vector", "wind_axes_in_body", "flight_condition", "alpha_tables", "coefficients",
    "transfer_drag_coefficient", "forces_moments",
]

AERO_AXES: tuple[str, ...] = ("drag", "side", "lift", "roll", "pitch", "yaw")


def aero_scale_vector(scale: float | Mapping[str, float]) -> np.ndarray:
    """Per-axis scale factors k (6,) in ``AERO_AXES`` order from one k or a dict by axis.

    Axes missing from a dict keep k = 1. Raises ValueError for k <= 0, non-finite k or
    an unknown axis name.
    """
    if isinstance(scale, Mapping):
        unknown = sorted(set(scale) - set(AERO_AXES))
        if unknown:
            raise ValueError(f"aero scale: unknown axis {unknown}; expected some of {AERO_AXES}")
        k = np.array([float(scale.get(a, 1.0)) for a in AERO_AXES])
    else:
        try:
            k = np.full(6, float(scale))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"aero scale = {scale!r}; expected a number or a dict by axis") from exc
    bad = ~np.isfinite(k) | (k <= 0.0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"aero scale for axis {AERO_AXES[i]!r} = {k[i]!r}; expected a finite k > 0")
    return k


def wind_axes_in_body(alpha, beta):
    """Unit vectors of the wind axes expressed in body axes, each (N, 3): x_w, y_w, z_w."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    z = np.zeros_like(ca)
    xw = np.stack([ca * cb, sb, sa * cb], axis=-1)
    yw = np.stack([-ca * sb, cb, -sa * sb], axis=-1)
    zw = np.stack([-sa, z, ca], axis=-1)
    return xw, yw, zw


def flight_condition(X: np.ndarray, params: AircraftParams):
    """Dynamic pressure (Pa), Mach number and density (kg/m³), each (N,)."""
    rho, a, _, _ = isa(X[:, S.h])
    V = X[:, S.V]
    return 0.5 * rho * V * V, V / a, rho


def alpha_tables(alpha_rad, params: AircraftParams) -> tuple[np.ndarray, np.ndarray]:
    """CL(α) and CD0(α), each shaped like ``alpha_rad``: the piecewise-linear tables on
    ``alpha_table_rad``, clamped at their edges (``np.interp``)."""
    ad = params.aero
    return (np.interp(alpha_rad, ad.alpha_table_rad, ad.CL_alpha_table),
            np.interp(alpha_rad, ad.alpha_table_rad, ad.CD0_alpha_table))


def coefficients(X: np.ndarray, surfaces_rad: np.ndarray, params: AircraftParams,
                 scale: float | Mapping[str, float] = 1.0,
                 alpha_dot: np.ndarray | None = None) -> np.ndarray:
    """Aerodynamic coefficients [CD, CY, CL, Cl, Cm, Cn] (N, 6), scaled per axis.

    Force coefficients are wind-axis, moment coefficients body-axis about the aero
    reference point.

    Parameters
    ----------
    X : (N, 12) fleet state (SI, rad)
    surfaces_rad : (N, 3) [elevator, aileron, rudder], rad
    params : AircraftParams, the aircraft's data
    scale : k (one for all axes or a dict by ``AERO_AXES`` name)
    alpha_dot : (N,) rad/s for the Cmα̇ term, or None for α̇ = 0
    """
    ad = params.aero
    k = aero_scale_vector(scale)
    V, alpha, beta = X[:, S.V], X[:, S.alpha], X[:, S.beta]
    p, q, r = X[:, S.p], X[:, S.q], X[:, S.r]
    de, da, dr = surfaces_rad[:, 0], surfaces_rad[:, 1], surfaces_rad[:, 2]
    _, mach, _ = flight_condition(X, params)
    hb = params.span_m / (2.0 * V)
    hc = params.chord_m / (2.0 * V)
    ph, qh, rh = p * hb, q * hc, r * hb
    adh = 0.0 if alpha_dot is None else alpha_dot * hc
    CLa, CD0 = alpha_tables(alpha, params)
    CL = CLa + ad.CL_q * qh + ad.CL_de * de
    CD = (CD0 + ad.CD_induced_k * CL * CL
          + ad.CD_beta_abs * np.abs(beta) + ad.CD_de_abs * np.abs(de))
    CY = ad.CY_beta * beta + ad.CY_p * ph + ad.CY_r * rh + ad.CY_da * da + ad.CY_dr * dr
    Cl = (ad.Cl_beta * beta + ad.Cl_p * ph + ad.Cl_r * rh + (ad.Cl_da + ad.Cl_da_mach * mach) * da
          + ad.Cl_dr * dr)
    if ad.Cl_beta_alpha != 0.0:  # optional term: absent (0), the A4's numbers are unchanged bit for bit
        Cl = Cl + ad.Cl_beta_alpha * alpha * beta
    Cm = (ad.Cm0 + ad.Cm_alpha * alpha + ad.Cm_q * qh + ad.Cm_adot * adh
          + (ad.Cm_de + ad.Cm_de_mach * mach) * de)
    Cn = ad.Cn_beta * beta + ad.Cn_p * ph + ad.Cn_r * rh + ad.Cn_da * da + ad.Cn_dr * dr
    return np.stack([CD, CY, CL, Cl, Cm, Cn], axis=-1) * k


def transfer_drag_coefficient(X: np.ndarray, params: AircraftParams) -> np.ndarray:
    """Nominal CD at zero surface deflection (N,), used only to move the aerodynamic force
    to the CG.

    Choice: the drag's small surface-dependent part (|δe| term, δe part of the induced
    drag) is left out of the reference-point moment transfer so that the moments stay
    affine in the surfaces and :func:`aircraft.dynamics.rate_model` is exact. Effect on
    the A4: |ΔCm| < 5e-4 (the arm is 0.32 m against c̄ = 2.88 m).
    """
    ad = params.aero
    alpha, beta = X[:, S.alpha], X[:, S.beta]
    qh = X[:, S.q] * params.chord_m / (2.0 * X[:, S.V])
    CLa, CD0 = alpha_tables(alpha, params)
    CL0 = CLa + ad.CL_q * qh
    return (CD0 + ad.CD_induced_k * CL0 * CL0
            + ad.CD_beta_abs * np.abs(beta))


def forces_moments(X: np.ndarray, surfaces_rad: np.ndarray, params: AircraftParams,
                   scale: float | Mapping[str, float] = 1.0,
                   alpha_dot: np.ndarray | None = None) -> np.ndarray:
    """Aerodynamic [D, Y, L, L̄, M, N] (N, 6): drag, side, lift (N, wind axes; D along −x_w,
    Y along +y_w, L along −z_w) and rolling, pitching, yawing moment about the CG (N·m,
    body axes), the force moved from the aero reference point to the CG.
    """
    C = coefficients(X, surfaces_rad, params, scale, alpha_dot)
    k = aero_scale_vector(scale)
    qbar, _, _ = flight_condition(X, params)
    qS = qbar * params.wing_area_m2
    D, Y, L = qS * C[:, 0], qS * C[:, 1], qS * C[:, 2]
    Mrp = qS[:, None] * C[:, 3:] * np.array([params.span_m, params.chord_m, params.span_m])
    Dt = qS * k[0] * transfer_drag_coefficient(X, params)
    xw, yw, zw = wind_axes_in_body(X[:, S.alpha], X[:, S.beta])
    Fb = -Dt[:, None] * xw + Y[:, None] * yw - L[:, None] * zw
    Mcg = Mrp + np.cross(params.aero.aero_ref_offset_m, Fb)
    return np.column_stack([D, Y, L, Mcg])
