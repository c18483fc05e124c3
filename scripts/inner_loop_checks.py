"""Run the full inner-loop check of every type and record it in ``data/inner_loop_checks.json``.

Usage: ``python scripts/inner_loop_checks.py [--model M ...] [--fdm analytic|jsbsim ...]
[--gains rule|default ...] [--out PATH]``; ``--table`` prints the recorded results as the Markdown
table of docs/model.md §14.2 instead of running anything.

Every combination of type (default: every file of ``data/aircraft``), backend and gain set is
flown through :func:`aircraft.inner_loop_check.run_inner_loop` (120 s plus the type's speed
allowances) and judged by :func:`aircraft.inner_loop_check.evaluate`. Runs not asked for keep
their recorded entry; the file also records today's limits (:func:`aircraft.check_results.criteria_limits`),
and entries recorded against other limits are dropped. The scenario validation reads the file
(:mod:`aircraft.check_results`). Takes about 10 s per analytic and 60 s per JSBSim run on the
2-core machine; prints one line per run.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aircraft import inner_loop_check as check
from aircraft.check_results import BACKENDS, CHECK_RESULTS_FILE, GAIN_SETS, criteria_limits, data_sha256
from aircraft.params import available_aircraft, load_aircraft
from simbase.files import atomic_write_text


def _entry(model: str, backend: str, gains: str) -> dict:
    params = load_aircraft(model)
    rec = check.run_inner_loop(backend, gains=check.gains_of(gains, params), model=model)
    crit = check.evaluate(rec)
    return {"passed": all(c.passed for c in crit), "status": rec["status"], "data_sha256": data_sha256(model),
            "criteria": [c.to_json() for c in crit],
            "speed_allowances_s": [float(d) for d in rec["speed_allowances_s"]]}


_COLUMNS = ("bank error after settling", "pitch error after settling", "heading error after the turn",
            "speed error after settling", "longest surface saturation")


def table(results: dict) -> str:
    """The Markdown table of docs/model.md §14.2 from a results dict (✗ marks a value over its limit)."""
    from aircraft.gain_rule import trim_condition

    lines = ["| type | backend | gains | V trim (m/s) | speed allowances (s) | bank (°) | pitch (°) "
             "| heading (°) | speed (m/s) | saturation (s) | verdict |", "|---" * 11 + "|"]
    for backend in BACKENDS:
        for model, by_backend in results["types"].items():
            for gains in ("default", "rule"):
                e = by_backend.get(backend, {}).get(gains)
                if e is None:
                    continue
                crit = {c["name"]: c for c in e["criteria"]}
                cells = []
                for name in _COLUMNS:
                    c = crit.get(name)
                    cells.append("—" if c is None else f"{c['value']:.2f}" + ("" if c["passed"] else " ✗"))
                allow = "+".join(f"{d:.1f}" for d in e["speed_allowances_s"] if d > 0) or "0"
                V = trim_condition(load_aircraft(model)).middle_speed_mps
                name = "JSBSim" if backend == "jsbsim" else backend
                lines.append(f"| {model.upper()} | {name} | {gains} | {V:g} | {allow} | " + " | ".join(cells)
                             + f" | {'**PASS**' if e['passed'] else 'FAIL'} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Run the checks asked for and rewrite the results file; exit 0 (whatever the verdicts)."""
    p = argparse.ArgumentParser(prog="python scripts/inner_loop_checks.py",
                                description=__doc__.split("\n")[0])
    p.add_argument("--model", nargs="+", default=None, help="types (default: every data/aircraft file)")
    p.add_argument("--fdm", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    p.add_argument("--gains", nargs="+", choices=GAIN_SETS, default=list(GAIN_SETS))
    p.add_argument("--out", default=str(CHECK_RESULTS_FILE))
    p.add_argument("--table", action="store_true", help="print the recorded results as Markdown; run nothing")
    a = p.parse_args(argv)
    out = Path(a.out)
    if a.table:
        print(table(json.loads(out.read_text())))
        return 0
    limits = criteria_limits()
    old = json.loads(out.read_text()) if out.exists() else {}
    types = old.get("types", {}) if old.get("limits") == limits else {}
    for model in (a.model or available_aircraft()):
        for backend in a.fdm:
            for gains in a.gains:
                e = _entry(model.lower(), backend, gains)
                types.setdefault(model.lower(), {}).setdefault(backend, {})[gains] = e
                failed = [c["name"] for c in e["criteria"] if not c["passed"]]
                print(f"{model.lower():8s} {backend:8s} {gains:7s} {'PASS' if e['passed'] else 'FAIL'}"
                      + (f"  ({'; '.join(failed)})" if failed else ""), flush=True)
    doc = {"generated_by": "python scripts/inner_loop_checks.py", "limits": limits,
           "types": {m: {b: dict(sorted(g.items())) for b, g in sorted(v.items())}
                     for m, v in sorted(types.items())}}
    atomic_write_text(out, json.dumps(doc, indent=1, sort_keys=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
