"""Speed of the whole paper mission on both backends, and where its time goes.

Run from the repository root (on a quiet machine: the load average is printed with the
figures)::

    python -m scripts.bench_mission [--repeat 3] [--duration S] [--no-jsbsim] [--no-profile] [--no-law]
        [--no-layered]

In one process:

1. the analytic paper mission: ``realtime_factor`` of ``summary.json`` for the first run
   (numba loads or compiles its kernels) and the best and median of ``--repeat`` runs after it;
2. the JSBSim paper mission's wall time (best of ``--repeat``) and the bare stepping of the
   same perturbed 5-aircraft JSBSim fleet (trimmed at the scenario's start, then only
   ``FGFDMExec.run()`` on each instance in lockstep) over the same simulated time, and
   their ratio;
3. a cProfile breakdown of one more run of each by layer (FDM, inner loop, guidance,
   recording, the rest of the loop): the cumulative time of each layer's entry points
   (:data:`LAYERS`). On the analytic backend the FDM and the inner loop are one compiled
   call per guidance step (``AnalyticFleet.fly_interval``): that call is its own row. On
   JSBSim a guidance interval is ``JSBSimFleet.fly_interval``: JSBSim's ``run()`` with the
   batched reads and writes (``_advance``) and one inner-loop call per control step
   (``measured_control_step``) are rows; the interval's own Python falls in the rest.
   The profiler's own overhead inflates the Python-heavy layers;
4. a plain-Python user law (``[guidance] law``, docs/laws.md: :data:`LAW`, the example
   leader-follower law) on the analytic paper mission: the wall time of ``LawFleet.observe`` + ``decide`` (the
   own states and inboxes built, the law called, its commands checked) and of the law's own
   ``step`` calls, per guidance step per aircraft, and the mission's real-time factor beside
   the built-in laws'; then the same for the paper's method written as a law (:data:`PAPER_LAW`);
5. the layered method (``[avoidance] method = "layered"``: the strategic and tactical layers)
   against the paper's on the analytic paper mission: the best wall and CPU time of ``--repeat``
   runs of each in this process, and the wall time ``summary.json`` reports for ``--repeat``
   fresh ``python -m assembly.run --no-plots`` processes of each (what a user sees; the
   processes alternate, so a change of the machine's load falls on both), and their ratios.

The missions write no files (``Mission.run(None)``); their wall time is the summary's
(from start-up to the end of the loop), as in ``python -m assembly.run --no-plots``. The
process's CPU time is printed too: on a machine shared with other work it varies less
than the wall time.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from assembly.mission import Mission, MissionOptions
from assembly.scenario import load_scenario

# Layers of the mission loop, by their entry points (module file, function): the profile's
# cumulative time of each entry point (everything it calls) is summed per layer.
LAYERS: dict[str, tuple[tuple[str, str], ...]] = {
    "FDM + inner loop, one call (fly_interval)": (("analytic_fdm.py", "fly_interval"),),
    "FDM (JSBSim run(), batched reads and writes; step, state)": tuple(
        ("jsbsim_fdm.py", fn) for fn in ("_advance", "state", "set_disturbance_moment", "surfaces_rad")
    ) + tuple(
        ("analytic_fdm.py", fn)
        for fn in ("step", "state", "set_disturbance_moment", "set_kinematic_disturbance", "surfaces_rad")),
    "inner loop (injection, ESO + laws)": (("measured_control.py", "measured_control_step"),
                                           ("disturbance_kernel.py", "apply"), ("inner_loop.py", "update"),
                                           ("inner_loop.py", "throttle")),
    "guidance (ground station, topology, field, laws, events)": (
        ("guidance.py", "step"), ("topology_field.py", "topology_and_field"), ("topology.py", "adjacency"),
        ("topology.py", "perfect_beliefs"), ("apf.py", "repulsive_force"), ("mission.py", "_topology_events"),
        ("ground_station.py", "update"), ("mission.py", "_allocate")),
    "recording": (("recorder.py", "record_step"), ("recorder.py", "events_from"),
                  ("mission.py", "_accumulate_eso_error")),
}
TOTAL = ("mission.py", "run")
LAW = "examples.leader_follower:LeaderFollower"  # a plain-Python law (docs/laws.md)
PAPER_LAW = "assembly.onboard.paper_law:PaperLaw"  # the paper's method as a law (docs/laws.md §9)


def _mission(sc, fdm: str, duration_s: float) -> Mission:
    return Mission(sc, MissionOptions(fdm=fdm, duration_s=duration_s, seed=sc.seed, plots=False))


def _run(sc, fdm: str, duration_s: float) -> dict:
    """One mission; its summary, with ``cpu_time_s`` (this process's CPU time over the run)."""
    cpu0 = time.process_time()
    s = _mission(sc, fdm, duration_s).run(None)
    s["cpu_time_s"] = time.process_time() - cpu0
    if s["status"] != "completed" and duration_s >= sc.duration_s:
        raise SystemExit(f"{fdm} mission ended {s['status']}: {s['reason']}")
    return s


def bare_jsbsim_s(sc, duration_s: float) -> tuple[float, float]:
    """(wall, CPU) time of only ``run()`` on the mission's own JSBSim fleet over ``duration_s``."""
    m = _mission(sc, "jsbsim", duration_s)
    pos, yaw, V = sc.aircraft.position_m, sc.aircraft.yaw_rad, sc.aircraft.speed_mps
    m.fdm.reset(V, pos[:, 2], yaw, pos[:, 0], pos[:, 1])
    runs = [m.fdm.exec_instance(i).run for i in range(m.fdm.n)]
    n_steps = int(round(duration_s / m.fdm.dt_s))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        for run in runs:
            run()
    return time.perf_counter() - t0, time.process_time() - c0


def profile(sc, fdm: str, duration_s: float) -> tuple[dict, float]:
    """One profiled run: {layer: cumulative s} (the rest of ``Mission.run`` as its own row)."""
    pr = cProfile.Profile()
    pr.enable()
    s = _run(sc, fdm, duration_s)
    pr.disable()
    cum: dict[tuple[str, str], float] = {}
    for (filename, _line, func), (_cc, _nc, _tt, ct, _callers) in pstats.Stats(pr).stats.items():
        key = (os.path.basename(filename), func)
        cum[key] = cum.get(key, 0.0) + ct
    total = {name: sum(cum.get(k, 0.0) for k in keys) for name, keys in LAYERS.items()}
    total["mission loop and the rest (start-up, trim, glue)"] = cum.get(TOTAL, 0.0) - sum(total.values())
    return total, s["wall_time_s"]


def law_cost(sc, duration_s: float, law: str = LAW) -> dict:
    """One analytic mission under a user law, timed: the CPU time (this thread's) per guidance step
    per aircraft in ``LawFleet.observe`` + ``decide`` (``fleet_us``) and in the laws' own ``step``
    (``law_us``), us, and the summary. CPU time, not wall time: on a shared machine it varies less."""
    from assembly.scenario import apply_overrides, scenario_from_document

    sc = scenario_from_document(apply_overrides(sc.document, {"guidance.law": law}), sc.path)
    m = _mission(sc, "analytic", duration_s)
    spent = {"fleet": 0.0, "law": 0.0, "calls": 0}

    def timed_fleet(part, count):  # the mission calls LawFleet.observe, then LawFleet.decide
        def call(*args, **kwargs):
            t0 = time.thread_time()
            try:
                return part(*args, **kwargs)
            finally:
                spent["fleet"] += time.thread_time() - t0
                spent["calls"] += count
        return call

    def timed(step):
        def call(*args):
            t0 = time.thread_time()
            try:
                return step(*args)
            finally:
                spent["law"] += time.thread_time() - t0
        return call

    m.laws.observe = timed_fleet(m.laws.observe, 1)
    m.laws.decide = timed_fleet(m.laws.decide, 0)
    for one in m.laws.laws:
        one.step = timed(one.step)
    s = m.run(None)
    per = 1e6 / max(spent["calls"] * m.n, 1)
    return {"fleet_us": spent["fleet"] * per, "law_us": spent["law"] * per, "summary": s}


def layered_cost(sc, duration_s: float, repeat: int) -> dict:
    """The layered method against the paper's on the analytic mission: {method: (best in-process wall s,
    best in-process CPU s, median fresh-process wall s from summary.json)}."""
    from assembly.scenario import apply_overrides, scenario_from_document

    out = {}
    scs = {m: scenario_from_document(apply_overrides(sc.document, {"avoidance.method": m}), sc.path)
           for m in ("paper", "layered")}
    for s in scs.values():
        _run(s, "analytic", min(duration_s, 10.0))  # warm-up: the layer's kernels
    runs: dict[str, list] = {m: [] for m in scs}
    for _ in range(repeat):
        for m, s in scs.items():
            runs[m].append(_run(s, "analytic", duration_s))
    fresh: dict[str, list] = {m: [] for m in scs}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeat):
            for m in scs:
                out_dir = Path(tmp) / f"{m}{k}"
                cmd = [sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--no-plots", "--quiet",
                       "--set", f'avoidance.method="{m}"', "--duration", f"{duration_s:g}",
                       "--out", str(out_dir)]
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
                fresh[m].append(json.loads((out_dir / "summary.json").read_text())["wall_time_s"])
    for m in scs:
        out[m] = (min(s["wall_time_s"] for s in runs[m]), min(s["cpu_time_s"] for s in runs[m]),
                  statistics.median(fresh[m]))
    return out


def print_profile(title: str, total: dict, wall: float) -> None:
    spent = sum(total.values())
    print(f"\n{title}: cProfile (cumulative time of each layer's entry points), {spent:.2f} s in "
          f"Mission.run ({wall:.2f} s wall under the profiler)")
    for name, v in sorted(total.items(), key=lambda kv: -kv[1]):
        print(f"  {name:45s} {v:7.3f} s  {100 * v / spent:5.1f} %")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None, help="simulated s (default: the scenario's)")
    ap.add_argument("--no-jsbsim", action="store_true")
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--no-law", action="store_true", help="skip the user-law measurement")
    ap.add_argument("--no-layered", action="store_true", help="skip the layered method's cost")
    args = ap.parse_args(argv)
    sc = load_scenario("paper")
    dur = sc.duration_s if args.duration is None else args.duration
    print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"({os.cpu_count()} cores); paper mission, {dur:g} s simulated, 5 aircraft")

    first = _run(sc, "analytic", dur)
    runs = [_run(sc, "analytic", dur) for _ in range(args.repeat)]
    rtf = [s["realtime_factor"] for s in runs]
    cpu = min(s["cpu_time_s"] for s in runs)
    print(f"analytic: first run {first['realtime_factor']:.0f}x real time ({first['wall_time_s']:.2f} s); "
          f"then best {max(rtf):.0f}x, median {statistics.median(rtf):.0f}x of {args.repeat} runs "
          f"(target >= 1000x); CPU time {cpu:.2f} s ({dur / cpu:.0f}x)")

    if not args.no_jsbsim:
        _run(sc, "jsbsim", min(dur, 10.0))  # warm-up: model build, kernels
        runs = [_run(sc, "jsbsim", dur) for _ in range(args.repeat)]
        walls = [s["wall_time_s"] for s in runs]
        cpu = min(s["cpu_time_s"] for s in runs)
        bare = [bare_jsbsim_s(sc, dur) for _ in range(args.repeat)]
        w, b_wall = min(walls), min(t for t, _ in bare)
        b_cpu = min(c for _, c in bare)
        print(f"jsbsim: mission best {w:.2f} s ({dur / w:.0f}x real time, target >= 180x), median "
              f"{statistics.median(walls):.2f} s; bare run() {b_wall:.2f} s ({dur / b_wall:.0f}x); "
              f"mission / bare = {w / b_wall:.2f} (target <= 1.5); CPU time: mission {cpu:.2f} s, "
              f"bare {b_cpu:.2f} s, ratio {cpu / b_cpu:.2f}")

    if not args.no_law:
        for law in (LAW, PAPER_LAW):
            law_cost(sc, min(dur, 10.0), law)  # warm-up: the law's module, the kernels
            c = law_cost(sc, dur, law)
            print(f"user law {law}: {c['fleet_us']:.0f} us of CPU per guidance step per aircraft in "
                  f"LawFleet.observe + decide, of which {c['law_us']:.0f} us in the law's own step; the "
                  f"analytic mission {c['summary']['realtime_factor']:.0f}x real time (built-in laws: "
                  f"{max(rtf):.0f}x)")

    if not args.no_layered:
        c = layered_cost(sc, dur, args.repeat)
        (pw, pc, pf), (lw, lc, lf) = c["paper"], c["layered"]
        print(f"layered method against the paper's (analytic): in process best {lw:.2f} s against {pw:.2f} s "
              f"wall ({lw / pw:.2f}x), CPU {lc:.2f} s against {pc:.2f} s ({lc / pc:.2f}x); fresh processes "
              f"(summary.json, median of {args.repeat}) {lf:.2f} s against {pf:.2f} s ({lf / pf:.2f}x); "
              f"target <= 1.2x")

    if not args.no_profile:
        print_profile("analytic mission", *profile(sc, "analytic", dur))
        if not args.no_jsbsim:
            print_profile("jsbsim mission", *profile(sc, "jsbsim", dur))
    print(f"\nload average after: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
