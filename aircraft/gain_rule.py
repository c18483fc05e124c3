"""A type's inner-loop gains from its own trim and linearisation (docs/model.md "Inner-loop gains per type").

The paper (Section 4) tunes its ESO-backstepping attitude loop and constrained speed loop for
one airframe; this project's :class:`~aircraft.inner_loop.InnerLoopGains` defaults are that
tuning on the A4 (docs/model.md §2-§4). A mixed fleet needs gains for any jet. The rule here
derives them from what the type's own nominal model (k = 1, the model the controller inverts)
says at its middle trim speed:

* **attitude (§3):** each axis's closed-loop gains are fixed fractions of that axis's open-loop
  mode frequency: pitch from the short period ωn, roll from the roll-subsidence pole |λ|,
  yaw (the sideslip/yaw-rate row) from the Dutch roll ωn:

      K1_θ = 0.503 ω_sp,   K2_θ = 2.01 ω_sp
      K1_φ = 0.536 ω_roll, K2_φ = 2.14 ω_roll
      K1_ψ = 0.307 ω_dr,   K2_ψ = 0.922 ω_dr,   k_β = 0.307 ω_dr

  and the loop's inner filters follow the loop they feed: the x2d dirty-derivative at
  τ = 0.3 / (the faster of K2_φ, K2_θ); the ESO (§2) with its linear-zone error bandwidth
  s √(η3 δ^(μ3−1)) at 0.937 × that K2 (the paper's η, μ and the project's δ are kept; only
  the bandwidth scale s moves);
* **speed (§4):** from the thrust-to-mass, not the phugoid: the speed loop is thrust-limited
  (the A4 saturates its thrust demand for 17 s of the check's speed steps, docs/results.md),
  and the phugoid ωn ≈ √2 g/V is nearly the same for every type at one speed. The speed
  authority a_V = min(T_max − T_trim, T_trim − T_idle)/m is the weaker of accelerating and
  decelerating at the trim (m/s²); k_V = a_V / 2.36 m/s (a 2.36 m/s speed error asks for all
  of it); the speed observer at 2 k_V; the thrust
  command filter's lag at 0.756 × the engine's spool lag and its rate limit at 1.18 /s × the
  thrust range (T_max − T_idle).

Every fraction is the A4's paper gain divided by the A4's nominal quantity (150 m/s, 3000 m,
k = 1: ω_sp 2.981, ω_roll 2.799, ω_dr 3.254 rad/s, a_V 1.179 m/s²) to three significant figures,
and every derived gain is rounded to :data:`GAIN_SIGNIFICANT_DIGITS` = 2 significant figures,
the precision a designer quotes a gain to (the modes themselves move by ±10 % across the
three trim speeds). With that rounding the rule gives the A4's defaults exactly:
``gains_for(load_aircraft("a4")) == InnerLoopGains()`` (tested), so the paper's method and
the default missions are unchanged. Without it (``significant_digits=None``) the A4 gains
differ from the defaults by at most 0.2 % (docs/model.md "Inner-loop gains per type").

Kept for every type (not airframe quantities): **the reference model**, i.e. the bank/pitch
command filter (2.5 rad/s) and the speed reference filter (0.4 rad/s), both ζ = 1: every type
of a mixed fleet answers the same guidance command with the same reference trajectory, and its
own feedback gains make it follow that reference (scaling the command filter with K1 made the
slow-rolling T38 and F80C miss the check's 3 s bank settling by 8°, docs/model.md); the
paper's ESO η and μ (Section 4), fal's δ, Table 2's K_ψφ, the bank limit and the speed
observer switch.

``python -m aircraft.gain_rule --model t38`` prints a type's rule inputs and gains.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass

import numpy as np

from aircraft.params import AIRCRAFT_DIR, AircraftParams

__all__ = [
    "RULE_AERO_SCALE", "GAIN_SIGNIFICANT_DIGITS", "A4_TRIM_SPEEDS_MPS", "A4_TRIM_ALTITUDE_M",
    "K1_PITCH_PER_SHORT_PERIOD", "K2_PITCH_PER_SHORT_PERIOD", "K1_ROLL_PER_ROLL_MODE",
    "K2_ROLL_PER_ROLL_MODE", "K1_YAW_PER_DUTCH_ROLL", "K2_YAW_PER_DUTCH_ROLL", "K_BETA_PER_DUTCH_ROLL",
    "X2D_TAU_TIMES_K2", "ESO_BANDWIDTH_PER_K2", "SPEED_ERROR_FOR_FULL_AUTHORITY_MPS",
 "SPEED_OBSERVER_PER_KV",
    "THRUST_FILTER_PER_SPOOL_TAU", "THRUST_RATE_PER_RANGE_PER_S",
    "TrimCondition", "RuleInputs", "trim_condition", "mode_frequencies", "rule_inputs",
    "eso_unit_bandwidth_rps", "round_significant", "gains_from_inputs", "gains_for", "main",
]

# The model the rule reads: the nominal aerodynamics (k = 1), the model the controller inverts
# (docs/model.md §1-§3); the plant's k = 1.5 is the mismatch the ESO must absorb, unknown to the design.
RULE_AERO_SCALE = 1.0
# Precision of a derived gain: two significant figures (see the module docstring).
GAIN_SIGNIFICANT_DIGITS = 2
# The A4's trim speeds and altitude (the paper's V_min, cruise, V_max of Section 4 at 3000 m):
# the fallback for the A4 while its data file has no [envelope] trim speeds.
A4_TRIM_SPEEDS_MPS = (130.0, 150.0, 170.0)
A4_TRIM_ALTITUDE_M = 3000.0

# Attitude (docs/model.md §3). Each fraction = A4 paper gain / A4 nominal mode at 150 m/s, 3000 m.
K1_PITCH_PER_SHORT_PERIOD = 0.503  # K1_theta / omega_sp = 1.5 / 2.981
K2_PITCH_PER_SHORT_PERIOD = 2.01  # K2_theta / omega_sp = 6 / 2.981
K1_ROLL_PER_ROLL_MODE = 0.536  # K1_phi / |lambda_roll| = 1.5 / 2.799
K2_ROLL_PER_ROLL_MODE = 2.14  # K2_phi / |lambda_roll| = 6 / 2.799
K1_YAW_PER_DUTCH_ROLL = 0.307  # K1_psi / omega_dr = 1 / 3.254
K2_YAW_PER_DUTCH_ROLL = 0.922  # K2_psi / omega_dr = 3 / 3.254
K_BETA_PER_DUTCH_ROLL = 0.307  # k_beta / omega_dr = 1 / 3.254 (the sideslip washout, as K1_psi)
X2D_TAU_TIMES_K2 = 0.3  # x2d filter tau * max(K2_phi, K2_theta) = 0.05 s * 6 /s
ESO_BANDWIDTH_PER_K2 = 0.937  # ESO linear-zone bandwidth / max(K2_phi, K2_theta) = 5.623 / 6 at s = 1

# Speed (docs/model.md §4).
# k_V = a_V / this: the speed error that asks the whole speed authority a_V = 1.179 m/s^2 (A4) / 0.5 /s
SPEED_ERROR_FOR_FULL_AUTHORITY_MPS = 2.36
SPEED_OBSERVER_PER_KV = 2.0  # speed observer omega / k_V = 1 / 0.5
THRUST_FILTER_PER_SPOOL_TAU = 0.756  # command filter lag / engine spool lag = 0.1 / 0.1323 s
THRUST_RATE_PER_RANGE_PER_S = 1.18  # thrust-rate limit / (T_max - T_idle) = 40 kN/s / 33.96 kN


@dataclass(frozen=True)
class TrimCondition:
    """A type's trim speeds (three, increasing, m/s) and their altitude (m)."""

    speeds_mps: tuple[float, float, float]
    altitude_m: float

    @property
    def middle_speed_mps(self) -> float:
        """The middle trim speed (m/s): where the rule and the check are evaluated."""
        return float(self.speeds_mps[1])


def _from_envelope_table(name: str):
    """``[envelope] trim_speeds_mps, trim_altitude_m`` of ``data/aircraft/<name>.toml``, or None."""
    path = AIRCRAFT_DIR / f"{name}.toml"
    try:
        with path.open("rb") as fh:
            env = tomllib.load(fh).get("envelope", {})
    except (OSError, tomllib.TOMLDecodeError):
        return None
    speeds, alt = env.get("trim_speeds_mps"), env.get("trim_altitude_m")
    if speeds is None or alt is None:
        return None
    return tuple(float(v) for v in speeds), float(alt)


def trim_condition(params: AircraftParams) -> TrimCondition:
    """The trim speeds and altitude of a type, from its data.

    Looked up, in order: the ``trim_speeds_mps`` / ``trim_altitude_m`` of ``params.envelope``;
    the ``[envelope]`` table of ``data/aircraft/<name>.toml`` (keys ``trim_speeds_mps``,
    ``trim_altitude_m``); the type's entry in :mod:`aircraft.jet_types` (where the extraction
    reads its data, docs/aircraft.md); for the A4, :data:`A4_TRIM_SPEEDS_MPS` at
    :data:`A4_TRIM_ALTITUDE_M` (the paper's 130/150/170 m/s at 3000 m, Section 4).

    Parameters
    ----------
    params : AircraftParams

    Raises
    ------
    ValueError
        No trim condition is known for the type, or it is not three increasing positive speeds
        at a positive altitude.
    """
    env = getattr(params, "envelope", None)
    found = None
    speeds, alt = getattr(env, "trim_speeds_mps", None), getattr(env, "trim_altitude_m", None)
    if speeds is not None and alt is not None:
        found = tuple(float(v) for v in speeds), float(alt)
    if found is None:
        found = _from_envelope_table(params.name)
    if found is None:
        try:
            from aircraft.jet_types import jet_type

            jt = jet_type(params.name)
            found = tuple(float(v) for v in jt.trim_speeds_mps), float(jt.trim_altitude_m)
        except (ImportError, ValueError):
            found = None
    if found is None and params.name.lower() == "a4":
        found = A4_TRIM_SPEEDS_MPS, A4_TRIM_ALTITUDE_M
    if found is None:
        raise ValueError(f"aircraft {params.name!r}: no trim speeds known; expected an [envelope] table "
                         "with trim_speeds_mps and trim_altitude_m in its data file")
    speeds, alt = found
    if (len(speeds) != 3 or not all(math.isfinite(v) and v > 0 for v in speeds)
            or not (speeds[0] < speeds[1] < speeds[2]) or not (math.isfinite(alt) and alt > 0)):
        raise ValueError(f"aircraft {params.name!r}: trim speeds {list(speeds)} at {alt!r} m; expected "
                         "three increasing speeds > 0 m/s at an altitude > 0 m")
    return TrimCondition(tuple(speeds), alt)


@dataclass(frozen=True)
class RuleInputs:
    """What the rule reads of a type (SI, radians), at one trim of its nominal model.

    Attributes
    ----------
    speed_mps, altitude_m : the trim
    short_period_wn_rps, roll_rps, dutch_roll_wn_rps, phugoid_wn_rps : the mode frequencies
        (short period ωn, roll subsidence |λ|, Dutch roll ωn, phugoid ωn) of
        :func:`aircraft.linearize.modes_of`
    mass_kg : mass
    thrust_min_n, thrust_max_n, thrust_trim_n : the engine map's thrust at throttle 0 and 1 at
        the trim speed and altitude, and the trim thrust
    spool_tau_s : the engine's spool lag
    """

    speed_mps: float
    altitude_m: float
    short_period_wn_rps: float
    roll_rps: float
    dutch_roll_wn_rps: float
    phugoid_wn_rps: float
    mass_kg: float
    thrust_min_n: float
    thrust_max_n: float
    thrust_trim_n: float
    spool_tau_s: float

    @property
    def speed_authority_mps2(self) -> float:
        """a_V = min(T_max − T_trim, T_trim − T_min) / m: the weaker of the acceleration and the
        deceleration the engine can give at the trim (m/s²)."""
        up, down = self.thrust_max_n - self.thrust_trim_n, self.thrust_trim_n - self.thrust_min_n
        return min(up, down) / self.mass_kg

    def to_json(self) -> dict:
        """The inputs as a plain dict of floats (with ``speed_authority_mps2``)."""
        out = {k: float(v) for k, v in self.__dict__.items()}
        out["speed_authority_mps2"] = self.speed_authority_mps2
        return out


def _pair_wn(a: complex, b: complex) -> float:
    """ωn = √(λa λb) of the second-order factor (s − λa)(s − λb) (a complex pair or two real poles)."""
    prod = a * b
    if prod.real <= 0.0:
        return float("nan")
    return float(math.sqrt(prod.real))


def mode_frequencies(A: np.ndarray) -> dict:
    """Natural frequencies (rad/s) of the short period, phugoid, roll and Dutch roll of one A (12, 12).

    The classical identification of :func:`aircraft.linearize.modes_of` where it holds. Where the
    short period is overdamped (two real poles, as the F4N's nominal model at its trims) the four
    longitudinal poles are split by magnitude instead: the faster two are the short period and
    ωn = √(λ1 λ2), the natural frequency of the second-order factor they form (likewise the
    slower two for the phugoid).

    Parameters
    ----------
    A : (12, 12) array, one aircraft's linearisation

    Raises
    ------
    aircraft.linearize.ModeIdentificationError
        The lateral poles are not one complex pair and two real poles, or a longitudinal factor
        has a pole in the right half-plane (no natural frequency).
    """
    from aircraft.linearize import ModeIdentificationError, identify_modes, mode_eigenvalues

    lon, lat = mode_eigenvalues(A)
    try:
        m = identify_modes(lon, lat)
        return {k: m[k].wn_rad_s for k in ("short_period", "phugoid", "roll", "dutch_roll")}
    except ModeIdentificationError:
        # the lateral pattern must hold (identify_modes on a classical longitudinal stand-in)
        stand_in = np.array([-1.0 + 1.0j, -1.0 - 1.0j, -0.01 + 0.1j, -0.01 - 0.1j])
        m = identify_modes(stand_in, lat)
    poles = sorted(np.asarray(lon, dtype=complex), key=abs)
    w_ph, w_sp = _pair_wn(poles[0], poles[1]), _pair_wn(poles[2], poles[3])
    if not (math.isfinite(w_ph) and math.isfinite(w_sp)):
        raise ModeIdentificationError(f"longitudinal eigenvalues {np.round(lon, 5).tolist()}: a pole pair "
                                      "without a natural frequency (a real pole in the right half-plane)")
    return {"short_period": w_sp, "phugoid": w_ph, "roll": m["roll"].wn_rad_s,
            "dutch_roll": m["dutch_roll"].wn_rad_s}


def rule_inputs(params: AircraftParams, speed_mps: float | None = None,
                altitude_m: float | None = None) -> RuleInputs:
    """Trim the type's nominal analytic model (k = :data:`RULE_AERO_SCALE`) and linearise it.

    Parameters
    ----------
    params : AircraftParams
    speed_mps, altitude_m : float, optional
        The trim; default the type's middle trim speed and altitude (:func:`trim_condition`).

    Raises
    ------
    aircraft.fdm.TrimError
        No trim at that condition.
    aircraft.linearize.ModeIdentificationError
        The modes do not have the classical pattern.
    """
    from aircraft.analytic_fdm import AnalyticFleet
    from aircraft.engine import thrust_limits_n
    from aircraft.linearize import jacobians
    from aircraft.state import S

    if speed_mps is None or altitude_m is None:
        tc = trim_condition(params)
        speed_mps = tc.middle_speed_mps if speed_mps is None else speed_mps
        altitude_m = tc.altitude_m if altitude_m is None else altitude_m
    fleet = AnalyticFleet(1, 1.0 / 120.0, aero_scale=RULE_AERO_SCALE, params=params)
    U0 = fleet.reset(np.array([float(speed_mps)]), np.array([float(altitude_m)]), np.zeros(1), np.zeros(1),
                     np.zeros(1))
    X0 = fleet.state()
    w = mode_frequencies(jacobians(fleet, X0, U0).A[0])
    tmin, tmax = thrust_limits_n(X0[:, S.V], X0[:, S.h], params)
    return RuleInputs(
        speed_mps=float(speed_mps), altitude_m=float(altitude_m),
        short_period_wn_rps=w["short_period"], roll_rps=w["roll"],
        dutch_roll_wn_rps=w["dutch_roll"], phugoid_wn_rps=w["phugoid"],
        mass_kg=float(params.mass_kg), thrust_min_n=float(tmin[0]), thrust_max_n=float(tmax[0]),
        thrust_trim_n=float(fleet.thrust_n()[0]), spool_tau_s=float(params.engine.spool_tau_s))


def eso_unit_bandwidth_rps(eta, mu, delta: float) -> float:
    """The ESO's linear-zone error bandwidth at bandwidth scale 1, √(η3 δ^(μ3−1)) (rad/s).

    The root magnitude of e'' + a e' + b e = 0 with b = η3 δ^(μ3−1) (docs/model.md §2); at the
    paper's η3 = 1, μ3 = 1/4 and δ = 0.01 it is 5.623 rad/s. The scale s multiplies it.

    Parameters
    ----------
    eta, mu : sequences of 4 floats, the ESO gains and fal exponents
    delta : float, fal's linear zone
    """
    return math.sqrt(float(eta[2]) * float(delta) ** (float(mu[2]) - 1.0))


def round_significant(x: float, digits: int | None) -> float:
    """``x`` rounded to ``digits`` significant figures (``None``: unchanged).

    Parameters
    ----------
    x : float
    digits : int or None
    """
    x = float(x)
    if digits is None or x == 0.0 or not math.isfinite(x):
        return x
    return round(x, int(digits) - 1 - math.floor(math.log10(abs(x))))


def gains_from_inputs(inputs: RuleInputs, significant_digits: int | None = GAIN_SIGNIFICANT_DIGITS,
                      base=None):
    """The rule (module docstring) applied to ``inputs``: an :class:`~aircraft.inner_loop.InnerLoopGains`.

    Parameters
    ----------
    inputs : RuleInputs
    significant_digits : int or None
        Each derived gain is rounded to this many significant figures; None: unrounded.
    base : InnerLoopGains, optional
        The gains the rule does not derive come from here (default ``InnerLoopGains()``).
    """
    from aircraft.inner_loop import InnerLoopGains

    base = InnerLoopGains() if base is None else base

    def r(v):
        return round_significant(v, significant_digits)

    w_sp, w_roll, w_dr = inputs.short_period_wn_rps, inputs.roll_rps, inputs.dutch_roll_wn_rps
    K1 = (K1_ROLL_PER_ROLL_MODE * w_roll, K1_PITCH_PER_SHORT_PERIOD * w_sp, K1_YAW_PER_DUTCH_ROLL * w_dr)
    K2 = (K2_ROLL_PER_ROLL_MODE * w_roll, K2_PITCH_PER_SHORT_PERIOD * w_sp, K2_YAW_PER_DUTCH_ROLL * w_dr)
    k2_fast = max(K2[0], K2[1])
    k_V = inputs.speed_authority_mps2 / SPEED_ERROR_FOR_FULL_AUTHORITY_MPS
    s = ESO_BANDWIDTH_PER_K2 * k2_fast / eso_unit_bandwidth_rps(base.eso_eta, base.eso_mu, base.eso_delta)
    return base.replace(
        K1=tuple(r(v) for v in K1), K2=tuple(r(v) for v in K2), k_V=r(k_V),
        x2d_filter_tau_s=r(X2D_TAU_TIMES_K2 / k2_fast),
        thrust_filter_tau_s=r(THRUST_FILTER_PER_SPOOL_TAU * inputs.spool_tau_s),
        thrust_rate_n_per_s=r(THRUST_RATE_PER_RANGE_PER_S * (inputs.thrust_max_n - inputs.thrust_min_n)),
        k_beta_per_s=r(K_BETA_PER_DUTCH_ROLL * w_dr),
        eso_bandwidth_scale=r(s),
        speed_observer_omega_rps=r(SPEED_OBSERVER_PER_KV * k_V),
    )


def gains_for(params: AircraftParams, speed_mps: float | None = None, altitude_m: float | None = None,
              significant_digits: int | None = GAIN_SIGNIFICANT_DIGITS, base=None):
    """The inner-loop gains of a type by the rule, at its middle trim speed (module docstring).

    ``gains_for(load_aircraft("a4")) == InnerLoopGains()``.

    Parameters
    ----------
    params : AircraftParams
    speed_mps, altitude_m : float, optional
        The trim the rule reads; default the type's middle trim speed and altitude.
    significant_digits : int or None
        Rounding of each derived gain (:data:`GAIN_SIGNIFICANT_DIGITS`); None: unrounded.
    base : InnerLoopGains, optional
        Source of the gains the rule does not derive.
    """
    return gains_from_inputs(rule_inputs(params, speed_mps, altitude_m), significant_digits, base)


def main(argv=None) -> int:
    """``python -m aircraft.gain_rule --model MODEL [--json]``: print the rule's inputs and gains.

    Parameters
    ----------
    argv : list of str, optional
    """
    import argparse
    import json
    import sys

    from aircraft.fdm import FDMError
    from aircraft.inner_loop import InnerLoopGains
    from aircraft.params import load_aircraft

    p = argparse.ArgumentParser(prog="python -m aircraft.gain_rule",
                                description="A type's inner-loop gains by the rule of docs/model.md.")
    p.add_argument("--model", default="a4", help="aircraft data file name (data/aircraft/<model>.toml)")
    p.add_argument("--json", action="store_true", help="print JSON only")
    a = p.parse_args(argv)
    try:
        params = load_aircraft(a.model)
        inputs = rule_inputs(params)
        gains = gains_from_inputs(inputs)
    except (ValueError, FDMError) as exc:
        sys.stderr.write(f"aircraft.gain_rule: error: {' '.join(str(exc).split())}\n")
        return 2
    default = InnerLoopGains()
    names = ("K1", "K2", "k_V", "x2d_filter_tau_s", "thrust_filter_tau_s", "thrust_rate_n_per_s",
             "k_beta_per_s", "eso_bandwidth_scale",
             "speed_observer_omega_rps")
    out = {"model": a.model, "inputs": inputs.to_json(),
           "gains": {n: getattr(gains, n) for n in names},
           "default_gains": {n: getattr(default, n) for n in names}}
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{a.model}: V = {inputs.speed_mps:g} m/s, h = {inputs.altitude_m:g} m, k = {RULE_AERO_SCALE:g}: "
          f"w_sp {inputs.short_period_wn_rps:.4f}, roll {inputs.roll_rps:.4f}, "
          f"w_dr {inputs.dutch_roll_wn_rps:.4f}, w_ph {inputs.phugoid_wn_rps:.5f} rad/s, "
          f"a_V {inputs.speed_authority_mps2:.3f} m/s^2")
    for n in names:
        print(f"  {n:<26}{str(out['gains'][n]):>24}   (default {out['default_gains'][n]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
