"""Stability of the tight-formation heading consensus gain K_psi (Section 3.5, Table 2).

Flies the paper's five aircraft in the tight formation on the kinematic fleet
(assembly.kinematic_fleet) at the guidance rate with the Section 3.5 laws, starting from
the tight slots with heading/position perturbations, for several K_psi, and prints the
heading spread, bank-limit saturation and formation error after the transient.

    python -m scripts.kpsi_study [--fdm kinematic|analytic] [--T 300] [--K 150 10 1]
"""
from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from aircraft.state import S
from assembly import consensus as cs
from assembly import kinematic_fleet as kf
from assembly import topology
from assembly.scenario import load_scenario


def adjacency(sc, P):
    """A = A1 + A2 of Section 3.1 (assembly.topology)."""
    return topology.adjacency(P, sc.g1_matrix(), sc.topology, variable=True).A


def fly(sc, K_psi, T=300.0, seed=0, guidance_hz=10.0, params=None):
    params = kf.KinematicParams() if params is None else params
    gains = dataclasses.replace(sc.gains, K_psi=K_psi)
    fr = cs.track_frame(sc.formation.track_point_a_m, sc.formation.track_point_b_m)
    off = sc.formation.tight_offsets_m
    rng = np.random.default_rng(seed)
    Q = off - off.mean(axis=0) + rng.normal(0, 30.0, off.shape) * [1, 1, 0.3]
    P = cs.from_track(Q, fr)
    V_h = 0.5 * (sc.speeds.V_min_mps + sc.speeds.V_max_mps)
    X = kf.initial_state(P, fr.psi_l_rad + rng.normal(0, math.radians(3.0), len(P)),
                         V_h + rng.normal(0, 2.0, len(P)))
    dt = 1.0 / guidance_hz
    steps = int(T / dt)
    spread, sat, rms, bankmax = [], [], [], []
    for k in range(steps):
        A = adjacency(sc, X[:, S.x:S.h + 1])
        cmd = cs.tight_commands(X, A, off, sc.formation.track_point_a_m, sc.formation.track_point_b_m,
                                np.zeros(len(P)), V_h, gains)
        X = kf.step(X, cmd, dt, params)
        if k * dt >= T - 100.0:  # last 100 s
            spread.append(np.ptp(np.unwrap(X[:, S.psi])))
            sat.append(np.mean(np.abs(X[:, S.phi]) > params.bank_limit_rad - 1e-3))
            bankmax.append(np.max(np.abs(X[:, S.phi])))
            rms.append(cs.formation_error(X, off, sc.formation.track_point_a_m,
                                          sc.formation.track_point_b_m)[0])
    return dict(K_psi=K_psi, psi_spread_deg=math.degrees(np.max(spread)), bank_sat_frac=float(np.mean(sat)),
                max_bank_deg=math.degrees(np.max(bankmax)), rms_m=float(np.mean(rms[-50:])))


def fly_analytic(sc, K_psi, T=120.0, seed=0):
    """Same experiment on the analytic 6-DoF A4 with the ESO-backstepping inner loop."""
    from aircraft.analytic_fdm import AnalyticFleet
    from aircraft.inner_loop import InnerLoop

    gains = dataclasses.replace(sc.gains, K_psi=K_psi)
    A_pt, B_pt = sc.formation.track_point_a_m, sc.formation.track_point_b_m
    fr = cs.track_frame(A_pt, B_pt)
    off = sc.formation.tight_offsets_m
    rng = np.random.default_rng(seed)
    Q = off - off.mean(axis=0) + rng.normal(0, 30.0, off.shape) * [1, 1, 0.3]
    P = cs.from_track(Q, fr)
    V_h = 0.5 * (sc.speeds.V_min_mps + sc.speeds.V_max_mps)
    n = len(P)
    fleet = AnalyticFleet(n, 1.0 / 120.0, aero_scale=1.5)
    psi0 = fr.psi_l_rad + rng.normal(0, math.radians(3.0), n)
    U = fleet.reset(np.full(n, V_h), P[:, 2], psi0, P[:, 0], P[:, 1])
    theta_trim = fleet.state()[:, S.theta].copy()
    loop = InnerLoop(n, fleet.params, 1.0 / 40.0)
    loop.reset(fleet.state(), U)
    spread, bank, rms, sat = [], [], [], []
    for k in range(int(T * 10)):
        X = fleet.state()
        A = adjacency(sc, X[:, S.x:S.h + 1])
        cmd = cs.tight_commands(X, A, off, A_pt, B_pt, theta_trim, V_h, gains)
        cmd[:, 0] = np.clip(cmd[:, 0], sc.speeds.V_min_mps, sc.speeds.V_max_mps)
        for _ in range(4):
            U = loop.update(fleet.time_s, fleet.state(), cmd)
            fleet.step(U, 3)
        if k / 10.0 >= T - 60.0:
            X = fleet.state()
            spread.append(np.ptp(np.unwrap(X[:, S.psi])))
            bank.append(np.max(np.abs(X[:, S.phi])))
            sat.append(np.mean(np.abs(X[:, S.phi]) > loop.gains.bank_limit_rad - math.radians(1.0)))
            rms.append(cs.formation_error(X, off, A_pt, B_pt)[0])
    return dict(K_psi=K_psi, psi_spread_deg=math.degrees(np.max(spread)), bank_sat_frac=float(np.mean(sat)),
                max_bank_deg=math.degrees(np.max(bank)), rms_m=float(np.mean(rms[-50:])))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--T", type=float, default=300.0)
    ap.add_argument("--fdm", choices=("kinematic", "analytic"), default="kinematic")
    ap.add_argument("--K", type=float, nargs="*",
                    default=[150.0, 50.0, 20.0, 10.0, 5.0, 3.0, 2.0, 1.0, 0.5, 0.0])
    args = ap.parse_args()
    sc = load_scenario("paper")
    run = fly if args.fdm == "kinematic" else fly_analytic
    print(f"{'K_psi':>8} {'psi spread deg':>15} {'bank sat frac':>14} {'max |phi| deg':>14} {'rms m':>8}")
    for K in args.K:
        r = run(sc, K, T=args.T)
        print(f"{r['K_psi']:8.1f} {r['psi_spread_deg']:15.3f} {r['bank_sat_frac']:14.3f} "
              f"{r['max_bank_deg']:14.2f} {r['rms_m']:8.2f}")


if __name__ == "__main__":
    main()
