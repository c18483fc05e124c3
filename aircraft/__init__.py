"""One vehicle: state, models, observer, inner-loop control, trim.

Everything inside is SI and radians; x north, y east, h up (the paper's frame).
Feet, pounds and degrees appear only at the JSBSim boundary (``aircraft.jsbsim_fdm``)
and in human-facing output, through :mod:`simbase.units`.

The names below are the package's public interface: the fleet layer (``assembly``) imports
only these. They are imported on first use, so ``import aircraft`` is cheap.

* backends: :func:`make_fdm`, :class:`FleetFDM`, :class:`IntervalFDM` (the optional one-call
  guidance interval, ``fly_interval``), :class:`FDMError`, :class:`TrimError`;
* fleets of several types: :func:`make_flight` (the FDM, inner loop and injector of any mix
  of types; one type: the ordinary objects), :class:`MixedFleet`, :class:`MixedInnerLoop`,
  :class:`MixedInjector`;
* the state layout: :class:`S`, :class:`C`, ``STATE_NAMES``, ``CONTROL_NAMES``,
  ``N_STATE``, ``N_CONTROL``, ``ATTITUDE``, ``RATES``, ``POSITION``, :func:`check_fleet_state`;
* data: :func:`load_aircraft`, :func:`available_aircraft`, :class:`AircraftParams`;
* control: :class:`InnerLoop`, :class:`InnerLoopGains`, :func:`gains_for` (a type's gains by
  the per-type rule, docs/model.md §14), :func:`euler_rate_matrix`, :func:`bank_reference`;
* the recorded inner-loop checks: :func:`cleared_types`, :func:`failed_criteria` (which types a
  fleet may fly, docs/aircraft.md);
* disturbances: ``AERO_AXES`` (the axes of C_act = k C_nom), :class:`DisturbanceConfig`,
  :class:`DisturbanceInjector`;
* linear analysis: :func:`linear_models`, :class:`LinearModels`;
* the air: :class:`WindParams`, :class:`WindField`, :class:`WindSample`.
"""
from __future__ import annotations

from simbase.kernel_cache import refresh_once as _refresh_kernel_cache

_refresh_kernel_cache()  # numba's cache in step with the sources, before any kernel loads

_WHERE = {
    "make_fdm": "aircraft.fdm", "FleetFDM": "aircraft.fdm", "FDMError": "aircraft.fdm",
    "TrimError": "aircraft.fdm", "IntervalFDM": "aircraft.fdm",
    "make_flight": "aircraft.mixed_fleet", "MixedFleet": "aircraft.mixed_fleet",
    "MixedInnerLoop": "aircraft.mixed_fleet", "MixedInjector": "aircraft.mixed_fleet",
    "S": "aircraft.state", "C": "aircraft.state", "STATE_NAMES": "aircraft.state",
    "CONTROL_NAMES": "aircraft.state",
    "N_STATE": "aircraft.state", "N_CONTROL": "aircraft.state", "ATTITUDE": "aircraft.state",
    "RATES": "aircraft.state", "POSITION": "aircraft.state", "check_fleet_state": "aircraft.state",
    "check_dt": "aircraft.state",
    "load_aircraft": "aircraft.params", "available_aircraft": "aircraft.params",
    "common_envelope": "aircraft.params",
    "AircraftParams": "aircraft.params",
    "InnerLoop": "aircraft.inner_loop", "InnerLoopGains": "aircraft.inner_loop",
    "gains_for": "aircraft.gain_rule",
    "cleared_types": "aircraft.check_results", "failed_criteria": "aircraft.check_results",
    "euler_rate_matrix": "aircraft.dynamics", "bank_reference": "aircraft.attitude",
    "AERO_AXES": "aircraft.aero", "DisturbanceConfig": "aircraft.disturbance",
    "DisturbanceInjector": "aircraft.disturbance_kernel",
    "linear_models": "aircraft.linear_models", "LinearModels": "aircraft.linear_models",
    "WindParams": "aircraft.wind", "WindField": "aircraft.wind", "WindSample": "aircraft.wind",
}
__all__ = list(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'aircraft' has no attribute {name!r}")
