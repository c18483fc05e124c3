"""What a scenario switches on beyond still air, a perfect network and surviving aircraft.

``python -m assembly.scenario check`` lists these lines under "valid", so a user sees what a file
(or an override) turned on before running it; the run's summary screen reports what they did.
"""
from __future__ import annotations

import math

__all__ = ["conditions", "wind_parts"]


def wind_parts(steady_mps, severity: str, n_gusts: int, source: str,
               correlation: str | None = None) -> list[str]:
    """The wind's parts as text: the steady wind, the turbulence, the gusts (empty: still air)."""
    parts = []
    if any(steady_mps):
        parts.append("steady " + ", ".join(f"{v:g}" for v in steady_mps) + " m/s (north, east, up)")
    if severity != "none":
        parts.append(f"{severity} turbulence ({source}" + (f", {correlation})" if correlation else ")"))
    if n_gusts:
        parts.append(f"{n_gusts} gust(s)")
    return parts


def conditions(sc) -> list[str]:
    """One line per condition a scenario switches on (empty for still air, a perfect network, perfect
    navigation, no faults and a fleet of A4s), in the order aircraft, wind, network, navigation, faults,
    other choices."""
    out = []
    ac = sc.aircraft
    if ac.types != ("a4",):  # another type, or a mixed fleet (docs/aircraft.md)
        count = {m: ac.models.count(m) for m in ac.types}
        out.append("aircraft: " + ", ".join(f"{k} {m}" for m, k in count.items()) + " ("
                   + " ".join(ac.models) + f"); inner-loop gains of the other types: {ac.other_type_gains}")
    w = sc.wind
    parts = wind_parts(w.steady_wind_mps, w.severity, len(w.gusts), w.source, w.correlation)
    if parts:
        out.append("wind: " + "; ".join(parts))
    c = sc.comms
    if not c.is_perfect:
        parts = []
        if c.mean_loss_probability > 0.0:
            parts.append(f"{c.loss_model} loss {c.mean_loss_probability:g}")
        if c.latency_s or c.jitter_s:
            parts.append(f"latency {c.latency_s:g} s + jitter {c.jitter_s:g} s")
        if math.isfinite(c.range_loss_start_m):
            parts.append(f"range loss {c.range_loss_start_m:g}-{c.range_loss_full_m:g} m")
        if c.silent_intervals:
            parts.append(f"{len(c.silent_intervals)} silent interval(s)")
        if c.link_outages:
            parts.append(f"{len(c.link_outages)} link outage(s)")
        if c.field_information != "communicated":
            parts.append(f"field on {c.field_information} positions")
        out.append("network: " + ", ".join(parts) + f"; time-out {c.timeout_s:g} s, {c.stale_policy}")
    if not sc.navigation.is_perfect:
        nv = sc.navigation
        out.append(f"navigation noise: position {nv.position_noise_m:g} m, speed {nv.speed_noise_mps:g} m/s, "
                   f"heading {math.degrees(nv.heading_noise_rad):g} deg")
    for f in sc.faults:
        out.append(f"fault: U{f.aircraft} {f.kind} at {f.t_s:g} s")
    if sc.ground_station.link != "own":
        out.append(f"ground station: its messages over the message layer (link = {sc.ground_station.link!r})")
    if sc.avoidance.method != "paper":
        out.append(f"avoidance: {sc.avoidance.method}")
    return out
