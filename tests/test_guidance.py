"""Fleet guidance (assembly.guidance).

The potential-field blend, the rule of the air, and the whole mission flown kinematically.
"""
import dataclasses
import math

import numpy as np
import pytest

from aircraft.state import S
from assembly import allocation, apf, dubins, formation, topology
from assembly import consensus as cs
from assembly import kinematic_fleet as kf
from assembly.apf import ApfParams
from assembly.guidance import FleetGuidance, right_of_way_force
from assembly.guidance import blend_field as apply_potential_field
from assembly.phases import Phase
from assembly.scenario import AvoidanceParams, load_scenario

from conftest import fleet_at

# A longer-range field than the scenario's (z_max = R_c): a bank-limited aircraft at 150 m/s
# cannot get out of a head-on encounter that starts at 800 m (see the report).
LONG_RANGE_APF = ApfParams(b=4.0e5, c_m=500.0, z_min_m=150.0, z_max_m=1800.0)


AV = AvoidanceParams()  # the documented defaults: starboard gain 2, cap 0.9 V
GAIN, CAP = AV.starboard_turn_gain, AV.cap_fraction


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


def test_blend_unchanged_without_force():
    rng = np.random.default_rng(0)
    V, psi, gam = rng.uniform(130, 170, 7), rng.uniform(-3, 3, 7), rng.uniform(-0.1, 0.1, 7)
    V2, psi2, gam2 = apply_potential_field(V, psi, gam, np.zeros((7, 3)), GAIN, CAP)
    assert np.array_equal(V2, V) and np.array_equal(gam2, gam) and np.array_equal(psi2, cs.wrap_pi(psi))


def test_blend_is_the_vector_sum():
    F = np.array([[0.0, 30.0, 0.0]])
    V, psi, gam = apply_potential_field(np.array([150.0]), np.array([0.0]), np.array([0.0]), F, 0.0, CAP)
    assert V[0] == pytest.approx(math.hypot(150.0, 30.0)) and psi[0] == pytest.approx(math.atan2(30.0, 150.0))


def test_right_of_way_head_on_both_to_starboard_and_no_net_push():
    P = np.array([[0.0, 0.0, 3000.0], [600.0, 0.0, 3000.0]])  # 1 flies north, 2 south, head on
    F = apf.repulsive_force(fleet_at(P), np.ones((2, 2)), ApfParams())
    Ft = right_of_way_force(F, GAIN)
    assert Ft[0, 1] > 0 and Ft[1, 1] < 0  # 1 pushed east (its right), 2 pushed west (its right)
    assert np.allclose(Ft.sum(axis=0), 0.0)
    assert np.allclose(np.sum(Ft * F, axis=1), 0.0)  # tangential


def _fly_pair(P0, psi0, goals, apf_params, gain, T, V=150.0):
    X = kf.initial_state(np.array(P0, float), np.array(psi0, float), np.full(2, V))
    p = kf.KinematicParams(bank_limit_rad=math.radians(35.0))
    dmin, goals = np.inf, np.asarray(goals, float)
    for _ in range(int(T / 0.1)):
        P = X[:, S.x:S.h + 1]
        F = apf.repulsive_force(X, np.ones((2, 2)), apf_params)
        psi_dir = np.arctan2(goals[:, 1] - P[:, 1], goals[:, 0] - P[:, 0])
        Vc, psi_c, gam = apply_potential_field(np.full(2, V), psi_dir, np.zeros(2), F, gain, CAP)
        X = kf.step(X, np.column_stack([np.clip(Vc, 130, 170), np.zeros(2), gam, psi_c]), 0.1, p)
        dmin = min(dmin, float(np.linalg.norm(X[0, S.x:S.h + 1] - X[1, S.x:S.h + 1])))
    return dmin, X


def test_head_on_pair_separates_to_starboard():
    args = ([[0, 0, 3000], [8000, 0, 3000]], [0.0, math.pi], [[20000, 0], [-12000, 0]], LONG_RANGE_APF)
    dmin, X = _fly_pair(*args, GAIN, T=80.0)
    assert dmin > LONG_RANGE_APF.z_min_m  # measured 169 m
    assert X[0, S.y] > 0 > X[1, S.y]  # each passed on its own right: a lateral separation
    dmin0, _ = _fly_pair(*args, 0.0, T=80.0)
    assert dmin0 < LONG_RANGE_APF.z_min_m  # the repulsion alone gives no lateral deflection


def test_mirror_symmetric_crossing_pair_passes():
    """Aircraft 2 and 3 of Table 1: mirror images about y = 0 heading for each other's side."""
    args = ([[0, 1000, 3000], [0, -1000, 3000]], [-math.pi / 4, math.pi / 4], [[12000, -1500], [12000, 1500]],
            LONG_RANGE_APF)
    dmin, X = _fly_pair(*args, GAIN, T=100.0)
    assert dmin > LONG_RANGE_APF.z_min_m  # measured 186 m
    assert X[0, S.y] < 0 < X[1, S.y]  # they did swap sides
    assert _fly_pair(*args, 0.0, T=100.0)[0] < LONG_RANGE_APF.z_min_m


def test_standby_flies_initial_speed_and_heading_and_ignores_F(sc):
    g = FleetGuidance(sc)
    X = kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps)
    out = g.step(0.0, X, sc.g1_matrix(), np.full((sc.n, 3), 50.0))
    assert np.allclose(out.cmd[:, 0], sc.aircraft.speed_mps)
    assert np.allclose(out.cmd[:, 1], 0.0) and np.allclose(out.cmd[:, 2], 0.0)
    assert np.allclose(cs.wrap_pi(out.cmd[:, 3] - sc.aircraft.yaw_rad), 0.0)
    assert out.events == [] and np.all(g.phase == Phase.STANDBY)


def run_mission(sc, variable=True, T=600.0):
    f = sc.formation
    pts = formation.assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad)
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    al = allocation.allocate_paper(sc.aircraft.position_m, sc.aircraft.yaw_rad, pts, f.heading_rad, R,
                                   sc.dubins.max_climb_angle_rad, fixed=sc.allocation.fixed)
    g = FleetGuidance(sc)
    X = kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps)
    p = kf.KinematicParams(bank_limit_rad=math.radians(35.0))
    G1, events, rec = sc.g1_matrix(), [], dict(dmin=np.inf, w23=0.0, d23=np.inf)
    for k in range(int(T / 0.1)):
        t = 0.1 * k
        if k == 10:
            events += g.start_assembly(t, al.paths, al.assignment)
        topo = topology.adjacency(X, G1, sc.topology, variable=variable)
        out = g.step(t, X, topo.A, apf.repulsive_force(X, topo.A, sc.apf))
        events += out.events
        assert np.all(np.isfinite(out.cmd[:, :3]))
        d = topo.distances_m + np.eye(sc.n) * 1e12
        rec["dmin"] = min(rec["dmin"], d.min())
        rec["w23"] = max(rec["w23"], topo.A[1, 2], topo.A[2, 1])
        rec["d23"] = min(rec["d23"], d[1, 2])
        X = kf.step(X, out.cmd, 0.1, p)
        if g.machine.fleet_phase == Phase.COMPLETE:
            break
    return g, X, events, rec


def test_paper_mission_on_kinematic_fleet(sc):
    sc = sc.replace(gains=dataclasses.replace(sc.gains, K_psi=1.0, K_x=0.05))  # the report's stable values
    g, X, events, rec = run_mission(sc)
    m = g.machine
    assert m.fleet_phase == Phase.COMPLETE  # measured at t = 344 s
    fleet = [e[3] for e in events if e[2] == "fleet_phase"]
    assert fleet == ["POINT_ASSEMBLY", "ACCOMPANYING", "TIGHT", "COMPLETE"]
    assert sum(e[2] == "arrived" for e in events) == sc.n and np.isfinite(m.arrival_time_s).all()
    assert rec["dmin"] > sc.apf.z_min_m  # measured 195 m (aircraft 2 and 3)
    assert rec["d23"] < sc.topology.comm_radius_m and rec["w23"] > 0.5  # the G2 link of the encounter
    rms, _ = cs.formation_error(X, g.tight_offsets_m, sc.formation.track_point_a_m,
                                sc.formation.track_point_b_m)
    assert rms < sc.phases.complete_position_error_m
    assert np.ptp(X[:, S.V]) < sc.phases.complete_speed_spread_mps


def test_avoidance_velocity_is_capped_and_always_turns_right():
    """Regression: a repulsion much larger than V (near z_min) used to command a near-reversal
    whose turn direction flipped with round-off; the cap keeps a forward component."""
    rng = np.random.default_rng(3)
    n = 200
    psi = rng.uniform(-math.pi, math.pi, n)
    mag = rng.uniform(1.0, 1.0e4, n)  # up to ~70 V
    # repulsion exactly against the motion, from an aircraft dead ahead
    F = -mag[:, None] * np.column_stack([np.cos(psi), np.sin(psi), np.zeros(n)])
    V, psi2, gam = apply_potential_field(np.full(n, 150.0), psi, np.zeros(n), F, GAIN, CAP)
    dpsi = cs.wrap_pi(psi2 - psi)
    assert np.all(dpsi > 0.0)  # to starboard (psi grows clockwise seen from above)
    assert np.all(dpsi < math.pi / 2 + 0.5)
    assert np.all(V >= 150.0 * (1 - CAP) - 1e-9)


def test_speed_command_slews_at_the_stated_rate(sc):
    rate = sc.guidance.speed_command_rate_mps2
    g = FleetGuidance(sc)
    X = kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps)
    g.step(0.0, X, sc.g1_matrix(), None)
    g.standby_speed_mps[:] = 130.0  # a 20 m/s step of the phase law
    V = [g.step(0.1 * k, X, sc.g1_matrix(), None).cmd[0, 0] for k in range(1, 260)]
    steps = np.diff([150.0] + V)
    n_ramp = int(round(20.0 / (rate * 0.1)))
    assert np.allclose(steps[:n_ramp], -rate * 0.1)
    assert np.allclose(V[n_ramp:], 130.0)


def test_path_following_aircraft_flies_the_blended_heading_while_avoiding(sc):
    """Regression: the heading deflection used to be added to the follower's bank, so an aircraft
    already banked in a turn could be sent the wrong way round (seen: aircraft 3 at t = 109 s)."""
    f = sc.formation
    pts = formation.assembly_points(f.reference_point_m, f.loose_offsets_m, f.heading_rad)
    R = dubins.planning_radius_m(sc.dubins.bank_limit_rad, sc.dubins.planning_speed_mps)
    al = allocation.allocate_paper(sc.aircraft.position_m, sc.aircraft.yaw_rad, pts, f.heading_rad, R,
                                   sc.dubins.max_climb_angle_rad, fixed=sc.allocation.fixed)
    g = FleetGuidance(sc)
    X = kf.initial_state(sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps)
    g.start_assembly(0.0, al.paths, al.assignment)
    F = np.zeros((sc.n, 3))
    F[0] = [0.0, 400.0, 0.0]  # aircraft 1 pushed east
    out = g.step(0.1, X, sc.g1_matrix(), F)
    assert np.isnan(out.cmd[1:, 3]).all()  # the others keep following their paths (bank only)
    assert np.isfinite(out.cmd[0, 3]) and out.cmd[0, 1] == 0.0
    assert abs(cs.wrap_pi(out.cmd[0, 3] - math.atan2(1, 1))) < math.pi / 2  # deflected towards east
