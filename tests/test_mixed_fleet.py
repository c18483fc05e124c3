"""Fleets of mixed types as a composite of per-type fleets (aircraft.mixed_fleet, docs/aircraft.md).

The reference is a second implementation: each type's own ordinary fleet, inner loop and
injector, flown alone with that type's rows; the composite must equal it bit for bit per
aircraft, through ``fly_interval`` and through the control-step loop.
"""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from aircraft.analytic_fdm import AnalyticFleet
from aircraft.disturbance import DisturbanceConfig
from aircraft.disturbance_kernel import DisturbanceInjector
from aircraft.fdm import FDMError, IntervalFDM, LinearizableFDM, make_fdm
from aircraft.inner_loop import InnerLoop, InnerLoopGains
from aircraft.mixed_fleet import MixedFleet, MixedInjector, MixedInnerLoop, available_types, make_flight
from aircraft.packed_params import pack_params
from aircraft.params import available_aircraft, load_aircraft
from aircraft.state import S
from aircraft.wind import JSBSimTurbulence

DT, DT_CONTROL = 1.0 / 120.0, 1.0 / 40.0
FDM_PER_CONTROL, CONTROL_PER_GUIDANCE = 3, 4
MODELS = ("a4", "t38", "a4", "f4n")
SPEED = {"a4": 150.0, "t38": 170.0, "f4n": 170.0, "f80c": 140.0}
# per-type gains (the T38's differ, so a mix-up of the groups' loops would show)
GAINS = {"a4": InnerLoopGains(), "t38": dataclasses.replace(InnerLoopGains(), K1=(1.2, 1.2, 0.8)),
         "f4n": InnerLoopGains(), "f80c": InnerLoopGains()}
DIST = DisturbanceConfig()


def _is(params, name) -> bool:
    """``params`` are the data of type ``name`` (every packed number equal)."""
    return np.array_equal(pack_params(params, 1.0), pack_params(load_aircraft(name), 1.0))


def _flight(models, kind="analytic", **kw):
    return make_flight(kind, list(models), DT, DT_CONTROL, gains_by_type=GAINS, use_eso=True,
                       disturbance=DIST, aero_scale=1.5, **kw)


def _start(fdm, inner, models, rows=None):
    """Trim at each type's speed, 3000 m, 500 m apart; the fixed commands (N, 4): +5 m/s, a
    0.1 rad bank on odd rows (bank only), heading hold 0 on even rows; a steady crosswind of
    2 m/s per row index, rising 0.2 m/s² per row, with rotational gusts. ``rows``: the aircraft's
    rows in the mixed fleet (default 0..N-1)."""
    V = np.array([SPEED[m] for m in models])
    k = np.arange(len(models)) if rows is None else np.asarray(rows)
    U = fdm.reset(V, 3000.0, 0.0, k * 500.0, 0.0)
    W = np.column_stack([np.zeros(k.size), 2.0 * k, np.zeros(k.size)])  # a crosswind, per row
    fdm.set_wind(W, 0.1 * W, 1e-3 * W, W)
    X = fdm.state()
    inner.reset(X, U)
    return np.column_stack([V + 5.0, np.where(k % 2 == 1, 0.1, 0.0), X[:, S.theta],
                            np.where(k % 2 == 1, np.nan, 0.0)])


def _fly(fdm, inner, injector, cmd, seconds, stepwise):
    """``seconds`` of flight with ``cmd`` held: guidance intervals through ``fly_interval``, or
    the mission's control-step loop (its _control_step on the analytic backend)."""
    n_guidance = int(round(seconds / (CONTROL_PER_GUIDANCE * DT_CONTROL)))
    recs = []
    for _ in range(n_guidance):
        if not stepwise:
            rec = fdm.fly_interval(inner, injector, cmd, CONTROL_PER_GUIDANCE, FDM_PER_CONTROL)
            recs.append((rec.t_s, rec.X, rec.w1_hat))
            continue
        for _ in range(CONTROL_PER_GUIDANCE):
            t = fdm.time_s
            X = fdm.state()
            Xm = injector.apply(t, X, check=False)
            fdm.set_kinematic_disturbance(np.repeat(DIST.w1_rps(t)[None, :], fdm.n, axis=0))
            U = inner.update(t, Xm, cmd, check=False)
            fdm.step(U, FDM_PER_CONTROL)
        recs.append((t, X, inner.w1_hat))
    return recs


def _outputs(fdm, inner, injector):
    return {"state": fdm.state(), "thrust": fdm.thrust_n(), "surfaces": fdm.surfaces_rad(),
            "pqr_dot": fdm.angular_accel_rps2(), "ground_velocity": fdm.ground_velocity_mps(),
            "wind": fdm.wind_mps(),
            "throttle": inner.throttle, "w1_hat": inner.w1_hat, "chi_V": inner.chi_V, "V_ref": inner.V_ref,
            "flags": inner.saturation_flags, "moment": injector.moment_nm, "tick": fdm.tick}


@pytest.mark.parametrize("stepwise", (False, True), ids=("fly_interval", "control_steps"))
def test_the_composite_flies_each_aircraft_as_its_own_types_fleet_bit_for_bit(stepwise):
    fdm, inner, injector = _flight(MODELS)
    assert (type(fdm), type(inner), type(injector)) == (MixedFleet, MixedInnerLoop, MixedInjector)
    assert fdm.types == MODELS and [g.name for g in fdm.groups] == ["a4", "t38", "f4n"]
    cmd = _start(fdm, inner, MODELS)
    recs = _fly(fdm, inner, injector, cmd, 3.0, stepwise)
    got = _outputs(fdm, inner, injector)
    assert fdm.time_s == pytest.approx(3.0) and np.all(np.isfinite(got["state"]))
    assert np.ptp(got["state"][:, S.V]) > 1.0  # the types fly differently
    models = np.array(MODELS)
    for name in ("a4", "t38", "f4n"):
        idx = np.flatnonzero(models == name)
        ref = _flight([name] * idx.size)
        assert type(ref[0]) is AnalyticFleet
        ref_cmd = _start(ref[0], ref[1], [name] * idx.size, idx)
        assert np.array_equal(ref_cmd, cmd[idx], equal_nan=True)
        ref_recs = _fly(*ref, ref_cmd, 3.0, stepwise)
        want = _outputs(*ref)
        for key, value in want.items():
            mine = got[key] if key == "tick" else got[key][idx]
            assert np.array_equal(mine, value), f"{name} {key}"
        for (t, X, w), (t_ref, X_ref, w_ref) in zip(recs, ref_recs):
            assert t == t_ref and np.array_equal(X[idx], X_ref) and np.array_equal(w[idx], w_ref)


def test_fly_interval_leaves_the_composite_as_the_control_step_loop_does():
    runs = []
    for stepwise in (False, True):
        fdm, inner, injector = _flight(MODELS)
        _fly(fdm, inner, injector, _start(fdm, inner, MODELS), 1.0, stepwise)
        runs.append(_outputs(fdm, inner, injector))
    for key in runs[0]:
        assert np.array_equal(runs[0][key], runs[1][key]), key


def test_w1_as_each_types_own_moment_equals_each_types_fleet():
    """JSBSim's route on the analytic backend (supports_kinematic_disturbance False): w1 as the
    equivalent moment of each type's own inertia."""
    fdm, inner, injector = _flight(MODELS)
    fdm.supports_kinematic_disturbance = False
    assert not any(g.member.supports_kinematic_disturbance for g in fdm.groups)
    _fly(fdm, inner, injector, _start(fdm, inner, MODELS), 0.5, False)
    got = _outputs(fdm, inner, injector)
    J = injector.inertia_by_aircraft_kgm2
    assert np.array_equal(J[1], load_aircraft("t38").inertia_kgm2) and not np.array_equal(J[0], J[1])
    names = np.array(MODELS)
    for name in ("a4", "t38", "f4n"):
        idx = np.flatnonzero(names == name)
        ref = _flight([name] * idx.size)
        ref[0].supports_kinematic_disturbance = False
        _fly(*ref, _start(ref[0], ref[1], [name] * idx.size, idx), 0.5, False)
        for key, value in _outputs(*ref).items():
            assert np.array_equal(got[key] if key == "tick" else got[key][idx], value), f"{name} {key}"


def test_one_type_is_the_ordinary_objects_the_mission_builds():
    fdm, inner, injector = _flight(["a4"] * 3)
    assert type(fdm) is AnalyticFleet and type(inner) is InnerLoop and type(injector) is DisturbanceInjector
    assert _is(fdm.params, "a4") and _is(inner.params, "a4") and inner.gains == GAINS["a4"]
    # as assembly/mission.py builds them today, and flown alike: the same numbers
    params = load_aircraft("a4")
    mission = (make_fdm("analytic", 3, DT, aero_scale=1.5),
               InnerLoop(3, params, DT_CONTROL, gains=GAINS["a4"]),
               DisturbanceInjector(DIST, params.inertia_kgm2, 3))
    outs = []
    for objs in ((fdm, inner, injector), mission):
        _fly(*objs, _start(objs[0], objs[1], ["a4"] * 3), 0.5, False)
        outs.append(_outputs(*objs))
    for key in outs[0]:
        assert np.array_equal(outs[0][key], outs[1][key]), key
    # any case, and make_fdm's aircraft= on its own
    fdm, _, _ = make_flight("analytic", ["T38", "t38"], DT, DT_CONTROL, gains_by_type={"T38": GAINS["t38"]},
                            use_eso=True, disturbance=DIST, aero_scale=1.5)
    assert _is(fdm.params, "t38")
    assert _is(make_fdm("analytic", 1, DT, aircraft="F4N").params, "f4n")


def test_the_composite_is_an_interval_fdm_on_one_shared_clock():
    fdm, inner, injector = _flight(MODELS)
    assert isinstance(fdm, IntervalFDM) and isinstance(fdm, LinearizableFDM)
    cmd = _start(fdm, inner, MODELS)
    assert fdm.tick == 0 and all(g.member.tick == 0 for g in fdm.groups)
    _fly(fdm, inner, injector, cmd, 0.2, False)
    fdm.step(np.column_stack([inner.throttle, fdm.surfaces_rad()]), 2)
    assert fdm.tick == 2 * FDM_PER_CONTROL * CONTROL_PER_GUIDANCE + 2
    assert [g.member.tick for g in fdm.groups] == [fdm.tick] * 3 and fdm.time_s == fdm.tick * DT
    fdm.groups[1].member.step(np.zeros((1, 4)) + [0.4, 0.0, 0.0, 0.0])  # behind the composite's back
    with pytest.raises(AssertionError, match="clocks differ"):
        fdm.tick  # noqa: B018
    with pytest.raises(ValueError, match="clocks differ"):
        MixedFleet([(g.name, g.idx, g.member) for g in fdm.groups])


def test_a_divergence_names_the_aircraft_in_the_fleet_and_keeps_the_failure_clock():
    fdm, inner, _ = _flight(MODELS)
    U = fdm.reset([SPEED[m] for m in MODELS], 3000.0, 0.0, np.arange(4) * 500.0, 0.0)
    M = np.zeros((4, 3))
    M[3, 1] = 2.0e6  # aircraft 4, the F4N (row 0 of its group)
    fdm.set_disturbance_moment(M)
    with pytest.raises(FDMError, match=r"aircraft 4 \(f4n\)") as err:
        for _ in range(2400):
            fdm.step(U, 1)
    assert err.value.aircraft == 4
    t = fdm.time_s
    assert t == err.value.t_s and fdm.tick == fdm.groups[2].member.tick
    with pytest.raises(FDMError, match="reset"):
        fdm.step(U)
    fdm.reset([SPEED[m] for m in MODELS], 3000.0, 0.0, np.arange(4) * 500.0, 0.0)
    with pytest.raises(ValueError, match=r"controls: aircraft 2 column 1"):
        fdm.step(np.where(np.arange(16).reshape(4, 4) == 5, np.nan, U))
    assert fdm.tick == 0  # a bad control changes nothing


def test_per_aircraft_options_are_split_per_type():
    got = []

    def spy(kind, n, dt_s, aero_scale, origin_rad=None, native_turbulence=None, **options):
        got.append((options["aircraft"], n, native_turbulence))
        return make_fdm("analytic", n, dt_s, aero_scale=aero_scale, **options)

    turbulence = JSBSimTurbulence("moderate", (11, 12, 13, 14))
    fdm, _, _ = _flight(MODELS, kind="jsbsim", fdm_factory=spy, native_turbulence=turbulence)
    assert got == [("a4", 2, JSBSimTurbulence("moderate", (11, 13))),
                   ("t38", 1, JSBSimTurbulence("moderate", (12,))),
                   ("f4n", 1, JSBSimTurbulence("moderate", (14,)))]
    with pytest.raises(ValueError, match="3 seeds; this fleet has 4"):
        _flight(MODELS, kind="jsbsim", fdm_factory=spy,
                native_turbulence=JSBSimTurbulence("light", (1, 2, 3)))


def test_bad_input_is_refused_with_what_is_available():
    available = available_types("analytic")
    assert available == available_aircraft() and {"a4", "t38", "f4n", "f80c"} <= set(available)
    assert {"a4", "t38", "f4n", "f80c"} <= set(available_types("jsbsim")) <= set(available)
    with pytest.raises(ValueError, match=re.escape(f"unknown aircraft type 'b52' for the analytic backend; "
                                                   f"available: {available}")):
        _flight(["a4", "b52"])
    with pytest.raises(ValueError, match=r"no gains for \['t38'\]"):
        make_flight("analytic", ["a4", "t38"], DT, DT_CONTROL, gains_by_type={"a4": GAINS["a4"]},
                    use_eso=True, disturbance=DIST, aero_scale=1.5)
    with pytest.raises(ValueError, match="'aircraft' is refused"):
        _flight(MODELS, aircraft="a4")
    with pytest.raises(ValueError, match="one type name per aircraft"):
        make_flight("analytic", "a4", DT, DT_CONTROL, gains_by_type=GAINS, use_eso=True, disturbance=DIST,
                    aero_scale=1.5)
    with pytest.raises(ValueError, match="unknown FDM backend"):
        _flight(MODELS, kind="xplane")
    fdm, inner, injector = _flight(MODELS)
    cmd = _start(fdm, inner, MODELS)
    ordinary = InnerLoop(4, load_aircraft("a4"), DT_CONTROL)
    with pytest.raises(ValueError, match="over this fleet's groups"):
        fdm.fly_interval(ordinary, injector, cmd, 1, FDM_PER_CONTROL)
    other, _, _ = _flight(["t38", "a4", "a4", "f4n"])
    with pytest.raises(ValueError, match="over this fleet's groups"):
        other.fly_interval(inner, injector, cmd, 1, FDM_PER_CONTROL)
    with pytest.raises(ValueError, match=r"aircraft 3 \(a4\) has phi_cmd"):  # row 2 of the A4 group
        inner.update(0.0, fdm.state(), np.where(np.arange(16).reshape(4, 4) == 9, np.nan, cmd))


@pytest.mark.slow
def test_a_jsbsim_mixed_fleet_trims_and_flies_two_seconds(jsbsim_cache):
    models = ("a4", "t38", "a4", "f4n")
    fdm, inner, injector = _flight(models, kind="jsbsim", cache_dir=jsbsim_cache)
    assert [g.member.aircraft for g in fdm.groups] == ["A4", "T38", "F4N"]
    assert not fdm.supports_kinematic_disturbance
    cmd = _start(fdm, inner, models)
    X0 = fdm.state()
    for _ in range(int(round(2.0 / (CONTROL_PER_GUIDANCE * DT_CONTROL)))):
        rec = fdm.fly_interval(inner, injector, cmd, CONTROL_PER_GUIDANCE, FDM_PER_CONTROL)
    X = fdm.state()
    assert fdm.time_s == pytest.approx(2.0) and rec.t_s == pytest.approx(2.0 - DT_CONTROL)
    assert np.all(np.isfinite(X)) and np.all(np.abs(X[:, S.h] - X0[:, S.h]) < 30.0)
    assert np.all(np.abs(X[:, S.V] - X0[:, S.V]) < 5.0)
    assert np.all(np.abs(injector.moment_nm) > 0.0)  # w1 as each type's own equivalent moment
    # each type's own JSBSim fleet with the same rows: the same numbers
    got = _outputs(fdm, inner, injector)
    names = np.array(models)
    for name in ("a4", "t38", "f4n"):
        idx = np.flatnonzero(names == name)
        ref = _flight([name] * idx.size, kind="jsbsim", cache_dir=jsbsim_cache)
        ref_cmd = _start(ref[0], ref[1], [name] * idx.size, idx)
        for _ in range(int(round(2.0 / (CONTROL_PER_GUIDANCE * DT_CONTROL)))):
            ref[0].fly_interval(ref[1], ref[2], ref_cmd, CONTROL_PER_GUIDANCE, FDM_PER_CONTROL)
        for key, value in _outputs(*ref).items():
            assert np.array_equal(got[key] if key == "tick" else got[key][idx], value), f"{name} {key}"
