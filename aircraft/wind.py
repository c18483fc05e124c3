"""Wind field generation: steady wind with shear, discrete 1-cosine gusts, Dryden turbulence.

Everything the air does to the fleet, as one seeded, vectorised generator
(:class:`WindField`) driven by a frozen parameter set (:class:`WindParams`). The FDM
backends take its output through ``FleetFDM.set_wind`` (:mod:`aircraft.fdm`).

Frames and units: SI; wind vectors are (north, east, up) in the shared local frame (x north,
y east, h up), heights are above ground (the frame's ground is h = 0). Rotational gust rates
are body rates [p_g, q_g, r_g] in the aircraft's heading-aligned level axes (x forward along
the heading, y right, z down), which are the body axes of a level, wings-level aircraft at
small α; the model uses them as the air's rotation, i.e. the aerodynamic rates are
p - p_g, q - q_g, r - r_g.

Components
----------
**Steady wind** ``steady_wind_mps`` at ``reference_height_m``. With ``profile = "log"`` the
horizontal part follows MIL-F-8785C's low-altitude mean-wind profile
u(h) = u_ref ln(h / z0) / ln(h_ref / z0), z0 = 0.15 ft for Category C (terminal) flight
phases and 2.0 ft for all others (the default); the vertical part is uniform.

**Discrete gusts** (:class:`DiscreteGust`): the "1-cosine" shape of MIL-F-8785C (the
discrete gust model of §3.7; MIL-HDBK-1797 keeps it)::

    v(x) = v_m / 2 (1 - cos(pi x / d_m)),   0 <= x <= d_m

with d_m the gust length (the distance over which it builds up) and x the distance flown
through the air since the gust started (``length_m``), or the time since it started with
a build-up time (``duration_s``). ``shape = "ramp"`` then holds v_m (the specification's
form); ``shape = "full"`` returns to zero over the next d_m, the full 1-cosine gust of
wavelength 2 d_m.

**Continuous turbulence**, the Dryden form of MIL-F-8785C §3.7 as given in MIL-HDBK-1797
(one-sided spatial spectra, Ω in rad/m, ∫0^∞ Φ dΩ = σ²)::

    Φ_u(Ω) = σ_u² 2 L_u / π            / (1 + (L_u Ω)²)
    Φ_v(Ω) = σ_v²   L_v / π (1 + 3 (L_v Ω)²) / (1 + (L_v Ω)²)²        (Φ_w alike, L_w)
    Φ_p(Ω) = σ_w² / L_w · 0.8 (π L_w / (4 b))^(1/3) / (1 + (4 b Ω / π)²)
    Φ_q(Ω) = Ω² / (1 + (4 b Ω / π)²) Φ_w(Ω),   Φ_r(Ω) = Ω² / (1 + (3 b Ω / π)²) Φ_v(Ω)

(b the wing span; a temporal spectrum is Φ(ω) = Φ(Ω = ω / V) / V at airspeed V.) The
intensities and scale lengths (:func:`turbulence_scales`), with h in feet:

* low altitude, h <= 1000 ft (MIL-F-8785C §3.7.3, its Figures 10 and 11): L_w = h,
  L_u = L_v = h / (0.177 + 0.000823 h)^1.2, σ_w = 0.1 W20,
  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4, with W20, the wind speed at 20 ft, of
  15 / 30 / 45 kt for light / moderate / severe turbulence;
* medium/high altitude, h >= 2000 ft (§3.7.2): L_u = L_v = L_w = 1750 ft and
  σ_u = σ_v = σ_w from the probability-of-exceedance curves of Figure 7 (10^-2 light,
  10^-3 moderate, 10^-5 severe; :data:`POE_SIGMA_FTPS`, the values every common
  implementation digitises, e.g. JSBSim's FGWinds and the MathWorks Aerospace Blockset);
* in between, each σ and L is interpolated linearly in h between its low-altitude value at
  1000 ft and its high-altitude value at 2000 ft (MIL-HDBK-1797).

Rotational gusts follow Etkin's definitions of the air's equivalent rotation
(Etkin, *Dynamics of Atmospheric Flight*, ch. 13): p_g = ∂w_g/∂y, q_g = -∂w_g/∂x,
r_g = ∂v_g/∂x with w_g positive down. Along the flight path ∂/∂x = (1/V) d/dt, so
q_g = -(1/V) ẇ_g and r_g = (1/V) v̇_g, each through the specification's span filter
1 / (1 + (4b / πV) s) and 1 / (1 + (3b / πV) s); p_g is a first-order process with the
spectrum Φ_p (its correlation length 4b/π).

Generation (``correlation``):

* ``"independent"``: every aircraft flies its own Dryden process, u along its heading, v to
  its right, w vertical. The forming filters are written in the distance flown through the
  air, ξ (Δξ = V Δt per step), as unit-variance linear processes discretised exactly for
  any Δξ: u is Ornstein-Uhlenbeck, u' = a u + sqrt(1 - a²) n with a = exp(-Δξ / L); v and w
  are the 2-state filter (1 + √3 L s) / (1 + L s)² whose transition is
  exp(-δ) [[1 + δ, δ], [-δ, 1 - δ]] (δ = Δξ / L) and whose noise covariance is the exact
  integral ∫0^δ e^{As} B Bᵀ e^{Aᵀ s} ds. The samples are those of the continuous process.
  q_g, r_g are the span filters driven by the exact increment of w_g, v_g over the step
  (the exact response to their piecewise-linear interpolation).
* ``"frozen"``: ONE field frozen in the air mass (Taylor's hypothesis: it is carried by the
  steady wind at the reference height), sampled at every aircraft's position, so aircraft
  much closer than the scale length feel correlated gusts and an aircraft in trail meets
  its leader's gusts d / V later. The field is a sum of random Fourier modes
  (Kraichnan, Phys. Fluids 13, 1970) with the isotropic three-dimensional energy spectrum
  whose one-dimensional cuts are exactly Dryden's (longitudinal correlation e^{-r/L}):
  E(κ) = 8 σ² L / π (κ L)⁴ / (1 + (κ L)²)³. Wavenumber magnitudes are log-stratified over
  [``frozen_min_wavenumber_rpm``, ``frozen_max_wavenumber_rpm``]; modes come in orthogonal
  triads (κ̂, ζ̂) = (e1, e2), (e2, e3), (e3, e1) of a random rotation, so the field is
  divergence-free and every component gets exactly a third of each triad's energy. The
  horizontal components are weighted with the local L_u, σ_u and the vertical with L_w,
  σ_w (one isotropic field at medium/high altitude). p_g is drawn per aircraft (its
  correlation length, 4b/π ≈ 11 m, is far below any formation spacing).

Time derivative: the returned acceleration Ẇ is the rate of change of the wind the aircraft
meets over the next control interval, so that the wind over [t_k, t_k+1] is
W_k + Ẇ_k (t - t_k): the exact forward difference of the generated series (steady wind,
gusts, independent turbulence; vertical speed from the argument or from the position
history), and for the frozen field the analytic gradient along the aircraft's air-relative
path (V along the heading, the vertical speed).

``onset_s`` fades the whole wind in as (1 − cos)/2: both FDM backends keep the ground velocity
through a sudden change of wind (JSBSim's state is inertial, and the analytic backend does
the same), so a wind present at t = 0 meets an aircraft trimmed in still air as a step gust.

Cost (N = 5, 2-core machine): ~60 µs a step with independent turbulence, ~230 µs with the
frozen field (its 768 modes), with the numba kernels of :mod:`aircraft.wind_kernel`.

``source = "jsbsim"``: the project generates no continuous turbulence; the JSBSim backend
runs its native MIL-F-8785C turbulence instead (:meth:`WindParams.jsbsim_turbulence`).

Randomness: ``np.random.SeedSequence(seed).spawn(n + 1)``: child 0 draws the frozen field,
child 1 + i is aircraft i's stream (the same whatever the fleet size). Draws are made in
blocks, so the series depends only on the seed and the number of steps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from simbase.schema import FieldError, Section, param
from simbase.units import FT_TO_M, M_TO_FT

__all__ = ["WindParams", "DiscreteGust", "WindField", "WindSample", "TurbulenceScales",
           "JSBSimTurbulence", "turbulence_scales", "dryden_psd", "gust_profile", "sigma_p",
           "independent_turbulence", "gust_rates", "frozen_field",
           "SEVERITIES", "W20_KT", "POE_ALTITUDE_FT", "POE_SIGMA_FTPS", "JSBSIM_SEVERITY_INDEX"]

SEVERITIES: tuple[str, ...] = ("none", "light", "moderate", "severe")
CORRELATIONS: tuple[str, ...] = ("independent", "frozen")
SOURCES: tuple[str, ...] = ("project", "jsbsim")
PROFILES: tuple[str, ...] = ("uniform", "log")
GUST_SHAPES: tuple[str, ...] = ("full", "ramp")

KT_TO_MPS = 1852.0 / 3600.0
# MIL-F-8785C low-altitude model: wind speed at 20 ft for each severity (kt).
W20_KT: dict[str, float] = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}
# MIL-F-8785C Figure 7 (medium/high altitude): RMS intensity (ft/s) against altitude (ft) for
# the probabilities of exceedance 10^-2 (light), 10^-3 (moderate), 10^-5 (severe).
POE_ALTITUDE_FT = np.array([500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0,
                            55000.0, 65000.0, 75000.0, 80000.0])
POE_SIGMA_FTPS: dict[str, np.ndarray] = {
    "none": np.zeros(12),
    "light": np.array([6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0]),
    "moderate": np.array([8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0]),
    "severe": np.array([15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1]),
}
LOW_ALTITUDE_TOP_FT = 1000.0  # MIL-F-8785C: low-altitude model below 1000 ft
HIGH_ALTITUDE_BOTTOM_FT = 2000.0  # medium/high-altitude model above 2000 ft
HIGH_ALTITUDE_SCALE_FT = 1750.0  # Dryden scale length above 2000 ft (§3.7.2)
# JSBSim's milspec "severity" is the row of Figure 7: 3 = 10^-2, 4 = 10^-3, 6 = 10^-5.
JSBSIM_SEVERITY_INDEX: dict[str, int] = {"none": 0, "light": 3, "moderate": 4, "severe": 6}
_JSBSIM_MILSPEC_TURB_TYPE = 3  # atmosphere/turb-type: 0 none, 1 standard, 2 Culp, 3 milspec, 4 Tustin
_SQRT3 = math.sqrt(3.0)
_NOISE_BLOCK = 2048  # normals drawn per aircraft stream per refill (does not change the series)
_N_NOISE = 6  # per aircraft and step: u, v (2 states), w (2 states), p


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _check_number(owner: str, name: str, v, lo: float | None = None, hi: float | None = None,
                  lo_open: bool = False, hi_open: bool = False) -> float:
    if not _is_number(v) or not math.isfinite(float(v)):
        raise ValueError(f"{owner}.{name} = {v!r}; expected a finite number")
    x = float(v)
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise ValueError(f"{owner}.{name} = {v!r}; expected a value {'>' if lo_open else '>='} {lo}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise ValueError(f"{owner}.{name} = {v!r}; expected a value {'<' if hi_open else '<='} {hi}")
    return x


def _check_vector(owner: str, name: str, v, bound: float) -> tuple[float, float, float]:
    try:
        items = tuple(v)
    except TypeError:
        raise ValueError(f"{owner}.{name} = {v!r}; expected (north, east, up) in m/s") from None
    if len(items) != 3 or not all(_is_number(c) and math.isfinite(float(c)) for c in items):
        raise ValueError(f"{owner}.{name} = {v!r}; expected three finite numbers (north, east, up) m/s")
    if max(abs(float(c)) for c in items) > bound:
        raise ValueError(f"{owner}.{name} = {v!r}; expected components within ±{bound} m/s")
    return tuple(float(c) for c in items)


def _check_choice(owner: str, name: str, v, choices: tuple[str, ...]) -> None:
    if not isinstance(v, str) or v not in choices:
        raise ValueError(f"{owner}.{name} = {v!r}; expected one of {choices}")


@dataclass(frozen=True)
class DiscreteGust:
    """One MIL-F-8785C "1-cosine" discrete gust (see the module docstring).

    Exactly one of ``length_m`` and ``duration_s`` is given.
    """

    start_s: float  # time the gust begins (s), >= 0
    amplitude_mps: tuple[float, float, float]  # v_m, (north, east, up) m/s, each within ±100
    length_m: float | None = None  # d_m, build-up distance through the air (m), (0, 1e5]
    duration_s: float | None = None  # or: build-up time (s), (0, 1e4]
    shape: str = "full"  # "full": up over d_m and back over d_m; "ramp": up, then held

    def __post_init__(self):
        o = "DiscreteGust"
        _check_number(o, "start_s", self.start_s, 0.0)
        amp = _check_vector(o, "amplitude_mps", self.amplitude_mps, 100.0)
        object.__setattr__(self, "amplitude_mps", amp)
        if (self.length_m is None) == (self.duration_s is None):
            raise ValueError(f"{o}: length_m = {self.length_m!r}, duration_s = {self.duration_s!r}; "
                             "expected exactly one of them")
        if self.length_m is not None:
            _check_number(o, "length_m", self.length_m, 0.0, 1e5, lo_open=True)
        else:
            _check_number(o, "duration_s", self.duration_s, 0.0, 1e4, lo_open=True)
        _check_choice(o, "shape", self.shape, GUST_SHAPES)

    @property
    def by_distance(self) -> bool:
        """True when the gust is defined by its length (penetration at airspeed)."""
        return self.length_m is not None

    @property
    def build_up(self) -> float:
        """d_m in the gust's progress unit: metres (by length) or seconds (by duration)."""
        return float(self.length_m if self.by_distance else self.duration_s)


def _parse_gusts(value):
    """``[[wind.gusts]]`` tables (or DiscreteGust objects) -> a tuple of DiscreteGust."""
    if isinstance(value, (list, tuple)):
        out = []
        for k, g in enumerate(value):
            if isinstance(g, DiscreteGust):
                out.append(g)
                continue
            if not isinstance(g, dict):
                raise FieldError(f"[{k}]", g,
                                 "a table with start_s, amplitude_mps and length_m or duration_s")
            unknown = sorted(set(g) - {"start_s", "amplitude_mps", "length_m", "duration_s", "shape"})
            if unknown:
                raise FieldError(
                    f"[{k}].{unknown[0]}", g[unknown[0]], "one of start_s, amplitude_mps, length_m, "
                    "duration_s, shape")
            try:
                out.append(DiscreteGust(**g))
            except (TypeError, ValueError) as exc:
                raise FieldError(f"[{k}]", g, str(exc)) from None
        return tuple(out)
    raise ValueError("a list of gust tables ([[wind.gusts]])")


def gust_profile(x, build_up: float, shape: str) -> np.ndarray:
    """The 1-cosine factor v / v_m (same shape as ``x``) at progress ``x`` >= 0 (m or s).

    ``x < 0`` (not started) gives 0.
    """
    x = np.asarray(x, dtype=float)
    f = 0.5 * (1.0 - np.cos(np.pi * np.clip(x, 0.0, None) / build_up))
    if shape == "ramp":
        return np.where(x < 0.0, 0.0, np.where(x >= build_up, 1.0, f))
    return np.where((x < 0.0) | (x >= 2.0 * build_up), 0.0, f)


@dataclass(frozen=True)
class WindParams(Section):
    """``[wind]``: everything that sets the air the fleet flies in (see the module docstring)."""

    steady_wind_mps: tuple = param((0.0, 0.0, 0.0), "steady wind (north, east, up) at reference_height_m",
                                   unit="m/s", lo=-100.0, hi=100.0, length=3)
    reference_height_m: float = param(
        20.0 * FT_TO_M, "height of steady_wind_mps above ground (MIL-F-8785C "
        "quotes its mean wind at 20 ft)", unit="m", lo=0.0, hi=3e4, lo_open=True,
        source="standard")
    profile: str = param("uniform", "steady wind with height: uniform, or log (MIL-F-8785C's low-altitude "
                         "mean-wind profile)", choices=PROFILES)
    roughness_length_m: float = param(2.0 * FT_TO_M, "z0 of the log profile (MIL-F-8785C: 0.15 ft for "
                                      "Category C flight phases, 2.0 ft for all others)", unit="m", lo=0.0,
                                      hi=10.0, lo_open=True, source="standard")
    gusts: tuple = param((), "discrete 1-cosine gusts, [[wind.gusts]] tables with start_s, amplitude_mps "
                         "(north, east, up), length_m or duration_s, shape (full | ramp)", kind="custom",
                         parse=_parse_gusts, type_text="array of tables", default_text="none")
    severity: str = param("none", "continuous Dryden turbulence of MIL-F-8785C", choices=SEVERITIES,
                          source="standard")
    correlation: str = param(
        "independent", "independent per-aircraft turbulence, or one frozen field sampled "
        "at each aircraft's position", choices=CORRELATIONS)
    source: str = param("project", "the project's turbulence, or JSBSim's native milspec turbulence (JSBSim "
                        "backend only)", choices=SOURCES)
    wingspan_m: float = param(27.5 * FT_TO_M, "b of the rotational-gust spectra (the A4: 27.5 ft)", unit="m",
                              lo=0.0, hi=100.0, lo_open=True, source="data")
    min_height_m: float = param(10.0 * FT_TO_M, "heights are clipped to at least this (the low-altitude "
                                "formulas degenerate at the ground; JSBSim uses 10 ft)", unit="m", lo=0.0,
                                hi=100.0, lo_open=True)
    frozen_triads: int = param(256, "frozen field: number of orthogonal mode triads (3 modes each)", unit="1",
                               lo=4, hi=4096)
    frozen_min_wavenumber_rpm: float = param(3.0e-5, "frozen field: smallest |kappa| (kappa L = 0.016 at "
                                             "L = 1750 ft: below it < 1e-7 of the energy)", unit="rad/m",
                                             lo=0.0, lo_open=True)
    onset_s: float = param(
        0.0, "the whole wind fades in as (1 - cos)/2 over this time (0: present from "
        "t = 0, met as a step gust by FDMs trimmed in still air)", unit="s", lo=0.0, hi=1e4)
    frozen_max_wavenumber_rpm: float = param(2.0, "frozen field: largest |kappa| (above the 0.84 rad/m "
                                             "Nyquist wavenumber of 150 m/s sampled at 40 Hz)", unit="rad/m",
                                             lo=0.0, hi=100.0, lo_open=True)

    def check(self):
        if self.reference_height_m <= self.roughness_length_m:
            raise FieldError("reference_height_m", self.reference_height_m,
                             f"a height above roughness_length_m = {self.roughness_length_m:g} m")
        if self.source == "jsbsim" and self.correlation == "frozen":
            raise FieldError(
                "correlation", self.correlation, "independent with source = \"jsbsim\" (JSBSim's "
                "native turbulence is one independent generator per instance)")
        if self.frozen_min_wavenumber_rpm >= self.frozen_max_wavenumber_rpm:
            raise FieldError("frozen_min_wavenumber_rpm", self.frozen_min_wavenumber_rpm,
                             f"a value below frozen_max_wavenumber_rpm = {self.frozen_max_wavenumber_rpm:g}")

    @property
    def project_turbulence(self) -> bool:
        """True when :class:`WindField` generates continuous turbulence itself."""
        return self.source == "project" and self.severity != "none"

    def jsbsim_turbulence(self, n: int, seed: int) -> "JSBSimTurbulence | None":
        """JSBSim's native milspec settings and one seed per instance, or None when the
        project generates the turbulence (``source = "project"``) or there is none.

        The seeds come from the same ``SeedSequence(seed).spawn(n + 1)`` children as the
        aircraft streams of :class:`WindField` (child 1 + i for aircraft i).
        """
        if self.source != "jsbsim" or self.severity == "none":
            return None
        children = np.random.SeedSequence(seed).spawn(int(n) + 1)
        seeds = tuple(int(c.generate_state(1, np.uint32)[0] & 0x7FFFFFFF) for c in children[1:])
        return JSBSimTurbulence(self.severity, seeds)


@dataclass(frozen=True)
class JSBSimTurbulence:
    """JSBSim's native MIL-F-8785C turbulence for a fleet: one severity, one seed per instance.

    ``properties()`` are written to every instance; ``seeds[i]`` goes to instance i's
    ``simulation/randomseed`` and ``atmosphere/randomseed`` (every FGFDMExec otherwise starts
    with seed 0, and all instances would feel the same gusts).
    """

    severity: str  # "light", "moderate" or "severe"
    seeds: tuple[int, ...]  # one per instance, each in [0, 2^31)

    def __post_init__(self):
        _check_choice("JSBSimTurbulence", "severity", self.severity, SEVERITIES[1:])
        if not self.seeds or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**31
                                     for s in self.seeds):
            raise ValueError(f"JSBSimTurbulence.seeds = {self.seeds!r}; expected a non-empty tuple of "
                             "integers in [0, 2^31)")

    def properties(self) -> dict[str, float]:
        """{JSBSim property: value}: milspec type, W20 (ft/s) and the Figure-7 row."""
        return {"atmosphere/turb-type": float(_JSBSIM_MILSPEC_TURB_TYPE),
                "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps":
                    W20_KT[self.severity] * KT_TO_MPS * M_TO_FT,
                "atmosphere/turbulence/milspec/severity": float(JSBSIM_SEVERITY_INDEX[self.severity])}


class TurbulenceScales(NamedTuple):
    """Dryden intensities (m/s) and scale lengths (m), each shaped like the height."""

    sigma_u: np.ndarray
    sigma_v: np.ndarray
    sigma_w: np.ndarray
    L_u: np.ndarray
    L_v: np.ndarray
    L_w: np.ndarray


def turbulence_scales(height_m, severity: str, min_height_m: float = 10.0 * FT_TO_M) -> TurbulenceScales:
    """MIL-F-8785C σ and L at ``height_m`` above ground (see the module docstring).

    Parameters
    ----------
    height_m : float or (N,) array, m (clipped below at ``min_height_m``)
    severity : "none" | "light" | "moderate" | "severe"
    min_height_m : float, m, the lowest height the scales are taken at
    """
    _check_choice("turbulence_scales", "severity", severity, SEVERITIES)
    h = np.maximum(np.asarray(height_m, dtype=float), min_height_m) * M_TO_FT
    if h.min() >= HIGH_ALTITUDE_BOTTOM_FT:  # all at medium/high altitude: the same numbers, faster
        s = np.interp(h, POE_ALTITUDE_FT, POE_SIGMA_FTPS[severity]) * FT_TO_M
        L = np.full_like(h, HIGH_ALTITUDE_SCALE_FT * FT_TO_M)
        return TurbulenceScales(s, s, s, L, L, L)
    w20 = W20_KT[severity] * KT_TO_MPS * M_TO_FT  # ft/s

    def low(hf):
        d = 0.177 + 0.000823 * hf
        sw = 0.1 * w20 * np.ones_like(hf)
        su = sw / d ** 0.4
        Lu = hf / d ** 1.2
        return su, su, sw, Lu, Lu, hf

    def high(hf):
        s = np.interp(hf, POE_ALTITUDE_FT, POE_SIGMA_FTPS[severity])
        L = np.full_like(hf, HIGH_ALTITUDE_SCALE_FT)
        return s, s, s, L, L, L

    hl = np.minimum(h, LOW_ALTITUDE_TOP_FT)
    hh = np.maximum(h, HIGH_ALTITUDE_BOTTOM_FT)
    lo, hi = low(hl), high(hh)
    lo_top = low(np.full_like(h, LOW_ALTITUDE_TOP_FT))
    hi_bot = high(np.full_like(h, HIGH_ALTITUDE_BOTTOM_FT))
    f = (h - LOW_ALTITUDE_TOP_FT) / (HIGH_ALTITUDE_BOTTOM_FT - LOW_ALTITUDE_TOP_FT)
    out = []
    for k in range(6):
        mid = lo_top[k] + f * (hi_bot[k] - lo_top[k])
        v = np.where(h <= LOW_ALTITUDE_TOP_FT, lo[k], np.where(h >= HIGH_ALTITUDE_BOTTOM_FT, hi[k], mid))
        out.append(v * FT_TO_M)
    return TurbulenceScales(*out)


def sigma_p(sigma_w, L_w, wingspan_m):
    """RMS p_g (rad/s) of the spectrum Φ_p (module docstring): its integral over Ω."""
    sigma_w, L_w = np.asarray(sigma_w, float), np.asarray(L_w, float)
    b = float(wingspan_m)
    return sigma_w * np.sqrt(0.8 * (np.pi * L_w / (4.0 * b)) ** (1.0 / 3.0) * np.pi ** 2 / (8.0 * b * L_w))


def dryden_psd(component: str, omega_rps, airspeed_mps: float, sigma_mps: float, L_m: float,
               wingspan_m: float = 27.5 * FT_TO_M, sigma_w_mps: float | None = None,
               L_w_m: float | None = None) -> np.ndarray:
    """One-sided temporal Dryden PSD Φ(ω) (unit²/(rad/s); ∫0^∞ Φ dω = σ²) of MIL-F-8785C.

    Parameters
    ----------
    component : "u", "v", "w" (velocities; σ, L of that component), "p" (σ, L are σ_w, L_w),
        "q" (σ, L are σ_w, L_w), "r" (σ, L are σ_v, L_v)
    omega_rps : (K,) circular frequencies, rad/s
    airspeed_mps : V
    sigma_mps, L_m : σ (m/s) and L (m) of the component (see ``component``)
    wingspan_m : b (m), for the rotational components
    sigma_w_mps, L_w_m : not used (σ_w, L_w are passed as ``sigma_mps``, ``L_m`` for p and q)
    """
    w = np.asarray(omega_rps, dtype=float)
    V, s, L, b = float(airspeed_mps), float(sigma_mps), float(L_m), float(wingspan_m)
    Om = w / V
    if component == "u":
        phi = s * s * 2.0 * L / np.pi / (1.0 + (L * Om) ** 2)
    elif component in ("v", "w"):
        x2 = (L * Om) ** 2
        phi = s * s * L / np.pi * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    elif component == "p":
        phi = s * s / L * 0.8 * (np.pi * L / (4.0 * b)) ** (1.0 / 3.0) / (1.0 + (4.0 * b * Om / np.pi) ** 2)
    elif component in ("q", "r"):
        c = 4.0 if component == "q" else 3.0
        x2 = (L * Om) ** 2
        phi_vw = s * s * L / np.pi * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
        phi = Om ** 2 / (1.0 + (c * b * Om / np.pi) ** 2) * phi_vw
    else:
        raise ValueError(f"component = {component!r}; expected one of u, v, w, p, q, r")
    return phi / V


class WindSample(NamedTuple):
    """One step of :class:`WindField` for the fleet."""

    velocity_mps: np.ndarray  # (N, 3) total wind (north, east, up), m/s
    accel_mps2: np.ndarray  # (N, 3) its rate over the next interval, m/s²
    gust_rates_rps: np.ndarray  # (N, 3) rotational gusts [p_g, q_g, r_g], rad/s
    mean_mps: np.ndarray  # (N, 3) the steady (mean) part of velocity_mps, m/s


def _random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3, 3) rotation matrices uniform on SO(3) (unit quaternions, Shoemake 1992)."""
    u1, u2, u3 = rng.random((3, n))
    q = np.stack([np.sqrt(1 - u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1) * np.cos(2 * np.pi * u2),
                  np.sqrt(u1) * np.sin(2 * np.pi * u3), np.sqrt(u1) * np.cos(2 * np.pi * u3)], axis=-1)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], axis=1)


def _dryden_energy(kappa, L):
    """Dryden 3-D energy spectrum for σ = 1 m/s, (m/s)² per rad/m:
    E(κ) = 8 L / π (κL)⁴ / (1 + (κL)²)³."""
    x2 = (kappa * L) ** 2
    return 8.0 * L / np.pi * x2 * x2 / (1.0 + x2) ** 3


class WindField:
    """The wind of a fleet of ``n`` aircraft, stepped every ``dt_s`` (module docstring).

    Parameters
    ----------
    params : WindParams
    n : int, number of aircraft (>= 1)
    seed : int, the seed of every random stream (>= 0)
    dt_s : float, the step (s) of :meth:`step`, e.g. 1/40 (the control rate)
    method : "numba" (default) or "numpy": the turbulence step's kernel or its numpy reference
        (:mod:`aircraft.wind_kernel`; equal to 1e-12, tests/test_wind_kernel.py)
    """

    def __init__(self, params: WindParams, n: int, seed: int, dt_s: float, method: str = "numba"):
        if not isinstance(params, WindParams):
            raise ValueError(f"params = {params!r}; expected a WindParams")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n = {n!r}; expected an integer number of aircraft >= 1")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed = {seed!r}; expected an integer >= 0")
        _check_number("WindField", "dt_s", dt_s, 0.0, 10.0, lo_open=True)
        self.params = params
        self.n = int(n)
        self.dt_s = float(dt_s)
        self.seed = int(seed)
        children = np.random.SeedSequence(self.seed).spawn(self.n + 1)
        self._rngs = [np.random.Generator(np.random.PCG64(c)) for c in children[1:]]
        self._noise = np.empty((_NOISE_BLOCK, self.n, _N_NOISE))
        self._noise_k = _NOISE_BLOCK  # next row to use; refill when at the end
        self._tick = 0
        self._h_prev: np.ndarray | None = None
        self._f_next: np.ndarray | None = None  # frozen: unit field at the predicted next point
        p = params
        self._steady = np.array(p.steady_wind_mps)
        self._steady_rows = np.tile(self._steady, (self.n, 1))
        self._turb = p.project_turbulence
        if method not in ("numba", "numpy"):
            raise ValueError(f"method = {method!r}; expected 'numba' or 'numpy'")
        self.method = method
        # Turbulence state per aircraft, _TS columns: unit-variance u, v (2 states), w (2
        # states), p (drawn from their stationary distributions), span-filter states q, r.
        self._ts = np.zeros((self.n, 8))
        if self._turb:
            z = self._draw()
            self._ts[:, 0] = z[:, 0]
            self._ts[:, 1:5] = 0.5 * z[:, 1:5]  # stationary covariance I/4
            self._ts[:, 5] = z[:, 5]
        self._scales = np.empty((self.n, 6))  # [σ_u, σ_v, σ_w, L_u, L_v, L_w] of this step
        self._now = np.empty((self.n, 3))
        self._nxt = np.empty((self.n, 3))
        self._rates = np.empty((self.n, 3))
        # Gust progress (m or s since start), one row per gust.
        self._gust_x = np.zeros((len(p.gusts), self.n))
        self._gust_amp = np.array([g.amplitude_mps for g in p.gusts]).reshape(-1, 3)
        if self._turb and p.correlation == "frozen":
            self._build_frozen(np.random.Generator(np.random.PCG64(children[0])))

    # -- set-up -----------------------------------------------------------------------
    def _build_frozen(self, rng: np.random.Generator) -> None:
        p = self.params
        G = int(p.frozen_triads)
        edges = np.exp(np.linspace(math.log(p.frozen_min_wavenumber_rpm),
                                   math.log(p.frozen_max_wavenumber_rpm), G + 1))
        jitter = rng.random(G)
        kmag = edges[:-1] * (edges[1:] / edges[:-1]) ** jitter  # log-uniform within each bin
        R = _random_rotations(rng, G)  # columns e1, e2, e3
        e1, e2, e3 = R[:, :, 0], R[:, :, 1], R[:, :, 2]
        khat = np.concatenate([e1, e2, e3])  # (3G, 3)
        zeta = np.concatenate([e2, e3, e1])
        self._fk = np.repeat(kmag[None, :], 3, axis=0).ravel()[:, None] * khat  # (M, 3) rad/m
        self._fkmag = np.tile(kmag, 3)
        self._fdk = np.tile(np.diff(edges), 3)
        self._fzeta = zeta  # (M, 3) unit amplitude directions (north, east, up)
        self._fphase = rng.random(3 * G) * 2.0 * np.pi
        L_high = HIGH_ALTITUDE_SCALE_FT * FT_TO_M
        self._famp_high = np.ascontiguousarray(
            np.repeat(self._mode_amplitudes(np.array([L_high])), self.n, axis=0))  # (N, M)

    def _mode_amplitudes(self, L_m: np.ndarray) -> np.ndarray:
        """(N, M) amplitudes 2 sqrt(E(κ) Δκ / 3) of the unit-σ field with scale L (N,)."""
        return 2.0 * np.sqrt(_dryden_energy(self._fkmag[None, :], L_m[:, None]) * self._fdk[None, :] / 3.0)

    def _draw(self) -> np.ndarray:
        """The next (N, 6) standard normals, one row per aircraft stream."""
        if self._noise_k == _NOISE_BLOCK:
            for i, g in enumerate(self._rngs):  # once every _NOISE_BLOCK steps
                self._noise[:, i, :] = g.standard_normal((_NOISE_BLOCK, _N_NOISE))
            self._noise_k = 0
        z = self._noise[self._noise_k]
        self._noise_k += 1
        return z

    # -- clock ------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        """Number of :meth:`step` calls so far."""
        return self._tick

    @property
    def time_s(self) -> float:
        """Time of the next step, ``tick * dt_s`` (s)."""
        return self._tick * self.dt_s

    # -- pieces -------------------------------------------------------------------------
    def _steady_at(self, h: np.ndarray) -> np.ndarray:
        """Steady wind (N, 3) at heights h (N,) above ground."""
        p = self.params
        W = np.broadcast_to(self._steady, (h.size, 3)).copy()
        if p.profile == "log":
            z0 = p.roughness_length_m
            f = np.where(h > z0, np.log(np.maximum(h, z0) / z0) / math.log(p.reference_height_m / z0), 0.0)
            W[:, :2] *= f[:, None]
        return W

    def _gust_progress(self, V: np.ndarray, t: float):
        """Progress (G, N) of every gust at t and at t + dt (negative: not started).

        By length: the distance flown through the air since the start (V dt per step, the
        part of the step after the start for the step in which it begins); by duration: the
        time since the start.
        """
        dt = self.dt_s
        now = np.empty((len(self.params.gusts), self.n))
        nxt = np.empty_like(now)
        for g, gust in enumerate(self.params.gusts):  # per gust, vectorised over the fleet
            t0 = gust.start_s
            if not gust.by_distance:
                now[g], nxt[g] = t - t0, t + dt - t0
            elif t >= t0:
                now[g], nxt[g] = self._gust_x[g], self._gust_x[g] + V * dt
            else:
                now[g] = -1.0
                nxt[g] = V * (t + dt - t0) if t + dt > t0 else -1.0
        return now, nxt

    def _gust_sum(self, x: np.ndarray) -> np.ndarray:
        """Sum of the discrete gusts (N, 3) at progress x (G, N)."""
        out = np.zeros((self.n, 3))
        for g, gust in enumerate(self.params.gusts):
            out += gust_profile(x[g], gust.build_up, gust.shape)[:, None] * self._gust_amp[g]
        return out

    def _frozen(self, xi: np.ndarray, L_h: np.ndarray, L_v: np.ndarray) -> np.ndarray:
        """Unit-σ frozen field (N, 3) (north, east, up) at air-mass positions xi (N, 3), with
        horizontal scale L_h (N,) and vertical scale L_v (N,)."""
        L_high = HIGH_ALTITUDE_SCALE_FT * FT_TO_M
        a_h = self._famp_high if np.all(L_h == L_high) else self._mode_amplitudes(L_h)
        a_v = a_h if np.array_equal(L_v, L_h) else self._mode_amplitudes(L_v)
        if self.method == "numba":
            from aircraft.wind_kernel import frozen_field_kernel

            out = np.empty((self.n, 3))
            frozen_field_kernel(np.ascontiguousarray(xi), self._fk, self._fphase, self._fzeta, a_h, a_v, out)
            return out
        return frozen_field(xi, self._fk, self._fphase, self._fzeta, a_h, a_v)

    # -- the step -------------------------------------------------------------------------
    def step(self, positions_m: np.ndarray, airspeed_mps: np.ndarray, heading_rad: np.ndarray,
             vertical_speed_mps: np.ndarray | None = None) -> WindSample:
        """Advance one step of ``dt_s`` and return the wind at every aircraft.

        Parameters
        ----------
        positions_m : (N, 3) [x north, y east, h up], m
        airspeed_mps : (N,) true airspeed V > 0, m/s
        heading_rad : (N,) heading ψ, rad (from north towards east)
        vertical_speed_mps : (N,) ḣ, m/s, optional: by default estimated from the previous
            step's heights (0 on the first step)

        Returns
        -------
        WindSample
            velocity_mps (N, 3), accel_mps2 (N, 3), gust_rates_rps (N, 3), mean_mps (N, 3).
        """
        n, dt, p = self.n, self.dt_s, self.params
        P = np.asarray(positions_m, dtype=float)
        V = np.asarray(airspeed_mps, dtype=float).reshape(-1)
        psi = np.asarray(heading_rad, dtype=float).reshape(-1)
        if P.shape != (n, 3) or V.shape != (n,) or psi.shape != (n,):
            raise ValueError(f"positions_m, airspeed_mps, heading_rad must have shapes ({n}, 3), ({n},), "
                             f"({n},); got {P.shape}, {V.shape}, {psi.shape}")
        if not (math.isfinite(P.sum() + psi.sum() + V.sum()) and V.min() > 0.0):
            raise ValueError("positions_m and heading_rad must be finite and airspeed_mps finite and > 0")
        h = P[:, 2]
        if vertical_speed_mps is not None:
            hdot = np.asarray(vertical_speed_mps, dtype=float).reshape(-1)
            if hdot.shape != (n,) or not np.all(np.isfinite(hdot)):
                raise ValueError(f"vertical_speed_mps must be a finite ({n},) array, got {hdot!r}")
        elif self._h_prev is None:
            hdot = np.zeros(n)
        else:
            hdot = (h - self._h_prev) / dt
        self._h_prev = h.copy()
        t = self.time_s
        hz = np.maximum(h, p.min_height_m)
        # Steady wind and discrete gusts: value now, forward difference over the interval.
        if p.profile == "uniform":
            mean = self._steady_rows.copy()
            Wn = self._steady_rows.copy()
        else:
            mean = self._steady_at(hz)
            Wn = self._steady_at(np.maximum(h + hdot * dt, p.min_height_m))
        W = mean.copy()
        if p.gusts:
            x_now, x_next = self._gust_progress(V, t)
            W += self._gust_sum(x_now)
            Wn += self._gust_sum(x_next)
            self._gust_x = np.maximum(x_next, 0.0)
        rates = np.zeros((n, 3))
        if self._turb:
            scales = self._scales
            if hz.min() >= HIGH_ALTITUDE_BOTTOM_FT * FT_TO_M:  # turbulence_scales' high-altitude branch
                scales[:, :3] = (np.interp(hz * M_TO_FT, POE_ALTITUDE_FT, POE_SIGMA_FTPS[p.severity])
                                 * FT_TO_M)[:, None]
                scales[:, 3:] = HIGH_ALTITUDE_SCALE_FT * FT_TO_M
            else:
                for j, col in enumerate(turbulence_scales(hz, p.severity, p.min_height_m)):
                    scales[:, j] = col
            sc = TurbulenceScales(*scales.T)
            z = self._draw()
            now, nxt, rates = self._now, self._nxt, self._rates
            kern = self.method == "numba"
            if kern:
                from aircraft import wind_kernel as wk
            if p.correlation == "independent":
                if kern:
                    wk.independent_turbulence_kernel(self._ts, z, scales, V, psi, dt, p.wingspan_m,
                                                     now, nxt, rates)
                else:
                    independent_turbulence(self._ts, z, scales, V, psi, dt, p.wingspan_m, now, nxt, rates)
            else:
                # The field at the point predicted at the previous step (the first step: at
                # the aircraft) and at this step's predicted next point, air-mass coordinates.
                xi = P - self._steady * t
                if self._f_next is None:
                    self._f_next = self._frozen(xi, sc.L_u, sc.L_w)
                f_now = self._f_next
                xi_next = xi + np.column_stack([V * np.cos(psi), V * np.sin(psi), hdot]) * dt
                self._f_next = self._frozen(xi_next, sc.L_u, sc.L_w)
                sig = np.column_stack([sc.sigma_u, sc.sigma_u, sc.sigma_w])
                now[:], nxt[:] = f_now * sig, self._f_next * sig
                if kern:
                    wk.gust_rates_kernel(self._ts, z, scales, V, psi, dt, p.wingspan_m, now, nxt, rates)
                else:
                    gust_rates(self._ts, z, scales, V, psi, dt, p.wingspan_m, now, nxt, rates)
            W += now
            Wn += nxt
            rates = rates.copy()
        if p.onset_s > 0.0:
            f_now = float(gust_profile(t, p.onset_s, "ramp"))
            f_next = float(gust_profile(t + dt, p.onset_s, "ramp"))
            W, Wn, rates, mean = W * f_now, Wn * f_next, rates * f_now, mean * f_now
        self._tick += 1
        return WindSample(W, (Wn - W) / dt, rates, mean)



# --------------------------------------------------------------------------------------
# The turbulence step (numpy reference; the numba twins are in aircraft.wind_kernel)
# --------------------------------------------------------------------------------------
def _ou(x, delta, n):
    """Exact unit-variance Ornstein-Uhlenbeck step over δ = Δξ / L (arrays)."""
    a = np.exp(-delta)
    return a * x + np.sqrt(-np.expm1(-2.0 * delta)) * n


def independent_turbulence(ts, z, scales, V, psi, dt, b, now, nxt, rates) -> None:
    """One step of the independent Dryden turbulence of N aircraft (module docstring).

    Parameters
    ----------
    ts : (N, 8) state [u, v1, v2, w1, w2, p, q_f, r_f] (unit-variance filters, span filters),
        advanced in place by Δξ = V dt
    z : (N, 6) standard normals
    scales : (N, 6) [σ_u, σ_v, σ_w, L_u, L_v, L_w] (m/s, m)
    V : (N,) airspeed m/s
    psi : (N,) heading rad
    dt : float, s
    b : float, wing span m
    now, nxt : (N, 3) out, the turbulence (north, east, up) at this step and the next
    rates : (N, 3) out, [p_g, q_g, r_g] rad/s at this step
    """
    su, sv, sw, Lu, Lv, Lw = scales.T
    dxi = V * dt
    c, s = np.cos(psi), np.sin(psi)
    f0, r0, u0 = su * ts[:, 0], sv * _dryden2_out(ts[:, 1:3]), sw * _dryden2_out(ts[:, 3:5])
    ts[:, 0] = _ou(ts[:, 0], dxi / Lu, z[:, 0])
    ts[:, 1:3] = _dryden2_step(ts[:, 1:3], dxi / Lv, z[:, 1:3])
    ts[:, 3:5] = _dryden2_step(ts[:, 3:5], dxi / Lw, z[:, 3:5])
    f1, r1, u1 = su * ts[:, 0], sv * _dryden2_out(ts[:, 1:3]), sw * _dryden2_out(ts[:, 3:5])
    now[:, 0], now[:, 1], now[:, 2] = c * f0 - s * r0, s * f0 + c * r0, u0
    nxt[:, 0], nxt[:, 1], nxt[:, 2] = c * f1 - s * r1, s * f1 + c * r1, u1
    gust_rates(ts, z, scales, V, psi, dt, b, now, nxt, rates)


def gust_rates(ts, z, scales, V, psi, dt, b, now, nxt, rates) -> None:
    """Rotational gusts [p_g, q_g, r_g] (N, 3) at this step into ``rates``, and the p and
    span-filter states of ``ts`` advanced: q_g, r_g filter (1/V) d(w_up)/dt and
    (1/V) d(v_right)/dt, the exact increments from ``now`` to ``nxt`` (north, east, up)
    over Δξ = V dt (heading-level body axes, w_g positive down)."""
    sw, Lw = scales[:, 2], scales[:, 5]
    dxi = V * dt
    c, s = np.cos(psi), np.sin(psi)
    rates[:, 0] = sigma_p(sw, Lw, b) * ts[:, 5]
    rates[:, 1] = ts[:, 6]
    rates[:, 2] = ts[:, 7]
    lq, lr = 4.0 * b / np.pi, 3.0 * b / np.pi
    ts[:, 5] = _ou(ts[:, 5], dxi / lq, z[:, 5])
    aq, ar = np.exp(-dxi / lq), np.exp(-dxi / lr)
    d_up = nxt[:, 2] - now[:, 2]
    d_right = -s * (nxt[:, 0] - now[:, 0]) + c * (nxt[:, 1] - now[:, 1])
    ts[:, 6] = aq * ts[:, 6] + (1.0 - aq) * (d_up / dxi)  # q_g = -(1/V) d(w_down)/dt
    ts[:, 7] = ar * ts[:, 7] + (1.0 - ar) * (d_right / dxi)  # r_g = (1/V) d(v_right)/dt


def frozen_field(xi, k, phase, zeta, amp_h, amp_v) -> np.ndarray:
    """The unit-σ frozen field (N, 3) (north, east, up) at air-mass points xi (N, 3):
    Σ_j a_j ζ_j cos(κ_j · ξ + φ_j), horizontal components with amp_h (N, M), vertical
    with amp_v (N, M); k (M, 3) rad/m, phase (M,), zeta (M, 3) unit vectors."""
    c = np.cos(xi @ k.T + phase)
    hc = amp_h * c
    return np.column_stack([hc @ zeta[:, 0], hc @ zeta[:, 1], (amp_v * c) @ zeta[:, 2]])


def _dryden2_out(x: np.ndarray) -> np.ndarray:
    """Output (N,) of the unit 2-state Dryden filter (1 + √3 s) / (1 + s)²: x0 + √3 x1."""
    return x[:, 0] + _SQRT3 * x[:, 1]


def _dryden2_step(x: np.ndarray, delta: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Exact step of the unit 2-state Dryden filter x' = A x + B ν (A = [[0, 1], [-1, -2]],
    B = [0, 1]ᵀ, unit white noise ν in distance/L) over δ (N,), for x (N, 2), noise n (N, 2).

    Transition e^{Aδ} = e^{-δ} [[1 + δ, δ], [-δ, 1 - δ]]; noise covariance
    Q = ∫0^δ e^{-2s} [s, 1 - s]ᵀ [s, 1 - s] ds, applied through its Cholesky factor.
    """
    e = np.exp(-delta)
    x0, x1 = x[:, 0], x[:, 1]
    y0 = e * ((1.0 + delta) * x0 + delta * x1)
    y1 = e * (-delta * x0 + (1.0 - delta) * x1)
    e2 = e * e
    one_m = -np.expm1(-2.0 * delta)  # 1 - e^{-2δ}
    i0 = 0.5 * one_m
    i1 = 0.25 * (one_m - 2.0 * delta * e2)
    i2 = 0.25 * (one_m - e2 * (2.0 * delta + 2.0 * delta * delta))
    q11 = np.maximum(i2, 0.0)
    q12 = i1 - i2
    q22 = np.maximum(i0 - 2.0 * i1 + i2, 0.0)
    l11 = np.sqrt(q11)
    l21 = np.where(l11 > 0.0, q12 / np.where(l11 > 0.0, l11, 1.0), 0.0)
    l22 = np.sqrt(np.maximum(q22 - l21 * l21, 0.0))
    out = np.empty_like(x)
    out[:, 0] = y0 + l11 * n[:, 0]
    out[:, 1] = y1 + l21 * n[:, 0] + l22 * n[:, 1]
    return out
