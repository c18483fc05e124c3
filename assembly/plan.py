"""``python -m assembly.plan``: assembly points, allocation and Dubins paths (Figure 4).

Example
-------
    python -m assembly.plan --scenario paper --out runs/plan

Writes into ``--out``, for both the paper's allocation and the optimal one (minimum total
Dubins length under the same no-crossing rule): ``plan_<method>.png`` (the picture),
``allocation_<method>.csv`` (one row per aircraft), ``paths_<method>.csv`` (the sampled
paths) and one ``plan.json`` with lengths, words, predicted arrival times at 150 m/s,
crossings, and where the fixed aircraft (2 and 3 in the paper) cross or come close.

Exit status 0 on success, 2 for a user's mistake (one line on stderr, no traceback).
"""
from __future__ import annotations

import argparse
import io
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np

from assembly.allocation import AllocationResult, PathTable, allocate
from assembly.dubins import closest_approach, path_crossings
from assembly.formation import assembly_points
from simbase.files import atomic_write_bytes
from simbase.units import RAD_TO_DEG

__all__ = ["ARRIVAL_SPEED_MPS", "CSV_STEP_M", "APPROACH_DT_S", "plan", "write_outputs", "main"]

ARRIVAL_SPEED_MPS = 150.0  # the Table 1 speed, for predicted arrival times
CSV_STEP_M = 100.0  # sampling of the path CSV
APPROACH_DT_S = 0.25  # time step of the closest-approach search


def plan(sc) -> dict:
    """Plan both allocations for a scenario; returns a JSON-ready dict plus the results.

    ``sc`` needs ``aircraft.position_m / yaw_rad``, ``formation.reference_point_m /
    loose_offsets_m / heading_rad``, ``allocation.fixed``, ``dubins.bank_limit_rad /
    max_climb_angle_rad`` (the :class:`assembly.scenario.Scenario` fields).
    """
    pos = np.asarray(sc.aircraft.position_m, dtype=float)
    yaw = np.asarray(sc.aircraft.yaw_rad, dtype=float)
    n = pos.shape[0]
    heading = float(sc.formation.heading_rad)
    pts = assembly_points(sc.formation.reference_point_m, sc.formation.loose_offsets_m, heading, n)
    radius = sc.planning_radii_m()
    climb = float(sc.dubins.max_climb_angle_rad)
    fixed = dict(sc.allocation.fixed)
    table = PathTable(pos, yaw, pts, heading, radius, climb, sc.allocation)
    results = {
        "paper": allocate(pos, yaw, pts, heading, radius, climb, sc.allocation.replace(method="paper"),
                          table=table),
        "optimal": allocate(pos, yaw, pts, heading, radius, climb, sc.allocation.replace(method="optimal"),
                            table=table),
    }
    doc = {
        "scenario": str(getattr(sc, "name", "")),
        "turn_radius_m": radius if not np.ndim(radius) else [float(r) for r in radius],
        "bank_limit_deg": float(sc.dubins.bank_limit_rad) * RAD_TO_DEG,
        "max_climb_angle_deg": climb * RAD_TO_DEG,
        "formation_heading_deg": heading * RAD_TO_DEG,
        "arrival_speed_mps": ARRIVAL_SPEED_MPS,
        "reference_point_m": [float(v) for v in sc.formation.reference_point_m],
        "assembly_points_m": pts.round(6).tolist(),
        "fixed": {str(a): int(k) for a, k in sorted(fixed.items())},
        "allocations": {name: _describe(res, fixed) for name, res in results.items()},
    }
    return {"doc": doc, "results": results, "points": pts, "positions": pos}


def _crossing_doc(i, j, c, res):
    return {"aircraft": [i + 1, j + 1], "x_m": round(c.x_m, 3), "y_m": round(c.y_m, 3),
            "s_m": [round(c.s_a_m, 3), round(c.s_b_m, 3)],
            "t_s_at_150": [round(c.s_a_m / ARRIVAL_SPEED_MPS, 3), round(c.s_b_m / ARRIVAL_SPEED_MPS, 3)]}


def _describe(res: AllocationResult, fixed: dict) -> dict:
    n = len(res.paths)
    aircraft = []
    for i, p in enumerate(res.paths):
        aircraft.append({"aircraft": i + 1, "point": int(res.assignment[i]) + 1, "word": p.word,
                         "length_m": round(p.length, 3), "arrival_s": round(p.length / ARRIVAL_SPEED_MPS, 3),
                         "segments_m": [round(v, 3) for v in p.segment_lengths_m], "loops": p.loops,
                         "fixed": (i + 1) in fixed})
    approaches = []
    for i, j in itertools.combinations(range(n), 2):
        a = closest_approach(res.paths[i], res.paths[j], ARRIVAL_SPEED_MPS, ARRIVAL_SPEED_MPS, APPROACH_DT_S)
        approaches.append({
            "aircraft": [i + 1, j + 1], "distance_m": round(a.distance_m, 3), "t_s": round(a.t_s, 3),
            "position_a_m": [round(v, 3) for v in a.position_a_m],
            "position_b_m": [round(v, 3) for v in a.position_b_m]})
    fixed_pairs = []
    fx = sorted(a - 1 for a in fixed)
    for i, j in itertools.combinations(fx, 2):
        cr = path_crossings(res.paths[i], res.paths[j])
        ap = next(a for a in approaches if a["aircraft"] == [i + 1, j + 1])
        fixed_pairs.append({"aircraft": [i + 1, j + 1], "paths_cross": bool(cr),
                            "crossings": [_crossing_doc(i, j, c, res) for c in cr], "closest_approach": ap})
    return {"method": res.method, "assignment": {str(a): k for a, k in res.as_dict().items()},
            "feasible": res.feasible, "total_length_m": round(float(res.lengths_m.sum()), 3),
            "max_arrival_s": round(float(res.lengths_m.max()) / ARRIVAL_SPEED_MPS, 3),
            "aircraft": aircraft, "changes": list(res.changes),
            "crossings_checked": [_crossing_doc(i, j, c, res) for i, j, c in res.conflicts],
            "crossings_exempt": [_crossing_doc(i, j, c, res) for i, j, c in res.exempt_crossings],
            "fixed_pairs": fixed_pairs, "closest_approaches_at_150": approaches}


# ------------------------------------------------------------------------------ output
def _allocation_csv(res: AllocationResult, pos, pts) -> str:
    lines = ["aircraft,point,word,length_m,arrival_s_at_150,"
             "start_x_m,start_y_m,start_h_m,point_x_m,point_y_m,point_h_m"]
    for i, p in enumerate(res.paths):
        k = int(res.assignment[i])
        lines.append(f"{i + 1},{k + 1},{p.word},{p.length:.3f},{p.length / ARRIVAL_SPEED_MPS:.3f},"
                     f"{pos[i, 0]:.3f},{pos[i, 1]:.3f},{pos[i, 2]:.3f},"
                     f"{pts[k, 0]:.3f},{pts[k, 1]:.3f},{pts[k, 2]:.3f}")
    return "\n".join(lines) + "\n"


def _paths_csv(res: AllocationResult) -> str:
    lines = ["aircraft,point,s_m,t_s_at_150,x_m,y_m,h_m,psi_deg"]
    for i, p in enumerate(res.paths):
        s = p.arc_lengths(CSV_STEP_M)
        pose, h = p.pose_at(s), p.altitude_at(s)
        k = int(res.assignment[i]) + 1
        lines.extend(
            f"{i + 1},{k},{s[m]:.3f},{s[m] / ARRIVAL_SPEED_MPS:.3f},{pose[m, 0]:.3f},{pose[m, 1]:.3f},"
            f"{h[m]:.3f},{pose[m, 2] * RAD_TO_DEG:.4f}" for m in range(s.size))
    return "\n".join(lines) + "\n"


def _figure_png(res: AllocationResult, pos, yaw, pts, title: str, fixed: dict) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 7), dpi=110)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, p in enumerate(res.paths):
        c = colours[i % len(colours)]
        xy = p.sample(CSV_STEP_M)
        # map view: east (y) to the right, north (x) up
        ax.plot(xy[:, 1], xy[:, 0], color=c, lw=1.6,
                label=f"U{i + 1} -> M{res.assignment[i] + 1}  {p.word} {p.length / 1000:.1f} km"
                      + (" (fixed)" if (i + 1) in fixed else ""))
        ax.annotate("", xy=(pos[i, 1] + 700 * math.sin(yaw[i]), pos[i, 0] + 700 * math.cos(yaw[i])),
                    xytext=(pos[i, 1], pos[i, 0]), arrowprops=dict(arrowstyle="->", color=c))
        ax.text(pos[i, 1], pos[i, 0] - 600, f"U{i + 1}", color=c, ha="center", va="top")
    ax.scatter(pts[:, 1], pts[:, 0], marker="^", color="k", zorder=3)
    for k in range(pts.shape[0]):
        ax.text(pts[k, 1] + 250, pts[k, 0], f"M{k + 1}", va="center")
    for group, mk in ((res.conflicts, "x"), (res.exempt_crossings, "o")):
        for _, _, c in group:
            ax.scatter([c.y_m], [c.x_m], marker=mk, s=60, facecolors="none" if mk == "o" else "r",
                       edgecolors="r", zorder=4)
    ax.set_xlabel("y east / m")
    ax.set_ylabel("x north / m")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_title(title + ("" if res.feasible else "  (crossing left)"))
    ax.legend(loc="lower left", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def write_outputs(planned: dict, out_dir: Path, sc) -> list[Path]:
    """Write the PNGs, CSVs and plan.json atomically into ``out_dir``; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pos, pts = planned["positions"], planned["points"]
    yaw = np.asarray(sc.aircraft.yaw_rad, dtype=float)
    written = []
    for name, res in planned["results"].items():
        for fname, data in ((f"allocation_{name}.csv", _allocation_csv(res, pos, pts).encode()),
                            (f"paths_{name}.csv", _paths_csv(res).encode()),
                            (f"plan_{name}.png", _figure_png(res, pos, yaw, pts, f"Allocation: {res.method}",
                                                             dict(sc.allocation.fixed)))):
            atomic_write_bytes(out_dir / fname, data)
            written.append(out_dir / fname)
    atomic_write_bytes(out_dir / "plan.json",
                       (json.dumps(planned["doc"], indent=2, sort_keys=True) + "\n").encode())
    written.append(out_dir / "plan.json")
    return written


def _summary(doc: dict) -> str:
    r = doc["turn_radius_m"]
    radius = f"{r:.0f} m" if not isinstance(r, list) else "[" + ", ".join(f"{x:.0f}" for x in r) + "] m"
    lines = [f"turn radius {radius}; points {doc['assembly_points_m']}"]
    for name, a in doc["allocations"].items():
        lines.append(
            f"{name}: {a['assignment']} feasible={a['feasible']} total {a['total_length_m'] / 1000:.1f} km, "
            f"last arrival {a['max_arrival_s']:.0f} s")
        for fp in a["fixed_pairs"]:
            ca = fp["closest_approach"]
            where = ("; ".join(f"cross at x={c['x_m']:.0f}, y={c['y_m']:.0f} m" for c in fp["crossings"])
                     or "no crossing")
            lines.append(f"  fixed {fp['aircraft']}: {where}; "
                         f"closest {ca['distance_m']:.0f} m at t={ca['t_s']:.0f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m assembly.plan", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="paper", help="scenario name in data/scenarios or a TOML path")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    args = parser.parse_args(argv)
    try:
        from assembly.scenario import load_scenario

        sc = load_scenario(args.scenario)
        planned = plan(sc)
        write_outputs(planned, args.out, sc)
    except (ValueError, OSError, ImportError) as exc:
        print(f"assembly.plan: error: {exc}", file=sys.stderr)
        return 2
    print(_summary(planned["doc"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
