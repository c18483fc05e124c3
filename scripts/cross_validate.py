"""Cross-validation of the analytic model against the JSBSim model of a type (docs/results.md
"Cross-validation", docs/aircraft.md).

Trims and linearises both backends at the type's three trim speeds and altitude (the A4: 130,
150, 170 m/s, 3000 m), aero scale 1.0 and 1.5 (:func:`aircraft.trim.compare_backends`), writes
the CSV (atomically; the A4's ``data/cross_validation.csv``, another type's
``data/cross_validation_<model lower case>.csv``) and prints a Markdown table for the docs.
Targets: α within 0.3°, elevator within 0.005 rad, throttle within 0.03, every mode's ωn
within 15 %.

Usage: ``python scripts/cross_validate.py [--model A4|T38|F4N|F80C|MD11|T37|F16] [--csv PATH]``; exit status
1 if a target is missed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from aircraft.jet_types import SUPPORTED_MODELS, jet_type
from aircraft.linearize import MODE_NAMES
from aircraft.trim import (
    TARGET_ALPHA_RAD,
    TARGET_ELEVATOR_RAD,
    TARGET_THROTTLE,
    TARGET_WN_REL,
    compare_backends,
)
from simbase.files import atomic_write
from simbase.units import RAD_TO_DEG

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
DEFAULT_CSV = DATA_DIR / "cross_validation.csv"  # the A4's (the paper's aircraft)


def default_csv(model: str) -> Path:
    """The CSV of a type: :data:`DEFAULT_CSV` for the A4, ``cross_validation_<model>.csv`` else."""
    name = jet_type(model).model
    return DEFAULT_CSV if name == "A4" else DATA_DIR / f"cross_validation_{name.lower()}.csv"
CSV_FLOAT_FORMAT = "%.6g"  # fixed format: identical inputs give a byte-identical CSV


def write_csv(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: df.to_csv(tmp, index=False, float_format=CSV_FLOAT_FORMAT,
                                             lineterminator="\n"))


def markdown(df: pd.DataFrame, model: str = "A4") -> str:
    """Two Markdown tables: trim (analytic / JSBSim / difference) and modes (ωn, ζ)."""
    lines = [f"Trim, analytic vs JSBSim {model} at {df['altitude_m'].iloc[0]:g} m "
             f"(targets: |Δα| ≤ {TARGET_ALPHA_RAD * RAD_TO_DEG:.1f}°, |Δδe| ≤ {TARGET_ELEVATOR_RAD} rad, "
             f"|Δthrottle| ≤ {TARGET_THROTTLE}, |Δωn|/ωn ≤ {TARGET_WN_REL:.0%})", "",
             "| k | V (m/s) | α ana / JSB (deg) | Δα (deg) | δe ana / JSB (rad) | Δδe (rad) "
             "| throttle ana / JSB | Δthr | max |Δωn|/ωn | pass |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        wn_max = max(r[f"{m}_wn_rel"] for m in MODE_NAMES)
        lines.append(
            f"| {r['scale']:g} | {r['speed_mps']:g} | {r['alpha_rad_analytic'] * RAD_TO_DEG:.3f} / "
            f"{r['alpha_rad_jsbsim'] * RAD_TO_DEG:.3f} | {r['d_alpha_rad'] * RAD_TO_DEG:+.3f} | "
            f"{r['elevator_rad_analytic']:.5f} / {r['elevator_rad_jsbsim']:.5f} | "
            f"{r['d_elevator_rad']:+.5f} | {r['throttle_analytic']:.4f} / {r['throttle_jsbsim']:.4f} | "
            f"{r['d_throttle']:+.4f} | {wn_max:.2%} | {'yes' if r['pass'] else 'NO'} |")
    lines += ["", "Modes, ωn (rad/s) and ζ, analytic / JSBSim", "",
              "| k | V (m/s) | " + " | ".join(MODE_NAMES) + " |",
              "|---|---|" + "---|" * len(MODE_NAMES)]
    for _, r in df.iterrows():
        cells = [f"ωn {r[f'{m}_wn_analytic']:.4g} / {r[f'{m}_wn_jsbsim']:.4g}, "
                 f"ζ {r[f'{m}_zeta_analytic']:.3f} / {r[f'{m}_zeta_jsbsim']:.3f}" for m in MODE_NAMES]
        lines.append(f"| {r['scale']:g} | {r['speed_mps']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="A4", help=f"aircraft type, one of {list(SUPPORTED_MODELS)}")
    ap.add_argument("--csv", type=Path, default=None,
                    help="output CSV path (default data/cross_validation[_<model>].csv)")
    args = ap.parse_args(argv)
    try:
        model = jet_type(args.model).model
    except ValueError as exc:
        print(f"cross_validate: error: {exc}", file=sys.stderr)
        return 2
    csv = args.csv if args.csv is not None else default_csv(model)
    df = pd.DataFrame(compare_backends(aircraft=model))
    write_csv(df, csv)
    print(markdown(df, model))
    print(f"\nwrote {csv}")
    return 0 if bool(df["pass"].all()) else 1


if __name__ == "__main__":
    sys.exit(main())
