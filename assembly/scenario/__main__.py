"""``python -m assembly.scenario``: generate a scenario for any fleet size, or check a file.

Examples
--------
    python -m assembly.scenario generate --n 20 --layout ring --formation v --seed 3 --out ring20.toml
    python -m assembly.scenario check ring20.toml

Exit status: 0 when the file is valid (``check``) or written (``generate``); 2 for a bad file or
argument, with one line on stderr naming the file, the key and the value.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    from assembly.scenario.generate import LARGE_FLEET_G1, LAYOUTS, PAPER_G1_MAX_N
    from assembly.shapes import SHAPES

    p = argparse.ArgumentParser(prog="python -m assembly.scenario", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="write a commented, valid scenario for N aircraft")
    g.add_argument("--n", type=int, required=True, help="number of aircraft (2..200)")
    g.add_argument("--layout", choices=LAYOUTS, default="paper_like",
                   help="start layout (default paper_like)")
    g.add_argument("--formation", choices=SHAPES, default="v", help="formation shape (default v)")
    g.add_argument("--seed", type=int, default=0, help="seed of the layout's draws (default 0)")
    g.add_argument("--g1", default=None,
                   help=f"G1 generator (default: paper up to {PAPER_G1_MAX_N} aircraft, else "
                        f"{LARGE_FLEET_G1})")
    g.add_argument("--out", type=Path, required=True, help="the TOML file to write")
    c = sub.add_parser("check", help="validate a scenario file without running it")
    c.add_argument("file", type=Path)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from assembly.scenario import ScenarioError, load_scenario, scenario_from_document
    from assembly.scenario.generate import generate

    try:
        if args.command == "check":
            from assembly.scenario.conditions import conditions

            sc = load_scenario(args.file)
            print(f"{args.file}: valid: {sc.n} aircraft, {sc.duration_s:g} s, G1 {len(sc.g1_edges)} edges")
            for line in conditions(sc):
                print(f"  {line}")
            return 0
        if args.out.exists() and args.out.is_dir():
            print(f"error: --out {args.out}: is a folder; expected a file name", file=sys.stderr)
            return 2
        text = generate(args.n, args.layout, args.formation, args.seed, args.g1)
        import tomllib

        scenario_from_document(tomllib.loads(text), args.out)  # what is written must load
        from simbase.files import atomic_write_text

        atomic_write_text(args.out, text)
        print(f"wrote {args.out}")
        return 0
    except (ScenarioError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
