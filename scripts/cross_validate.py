"""Cross-validation of the analytic A4 against the JSBSim A4 (docs/results.md "Cross-validation").

Trims and linearises both backends at 130, 150, 170 m/s, 3000 m, aero scale 1.0 and 1.5
(:func:`aircraft.trim.compare_backends`), writes ``data/cross_validation.csv`` (atomically)
and prints a Markdown table for docs/results.md. Targets: α within 0.3°, elevator within
0.005 rad, throttle within 0.03, every mode's ωn within 15 %.

Usage: ``python scripts/cross_validate.py [--csv PATH]``; exit status 1 if a target is missed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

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

DEFAULT_CSV = Path(__file__).resolve().parents[1] / "data" / "cross_validation.csv"
CSV_FLOAT_FORMAT = "%.6g"  # fixed format: identical inputs give a byte-identical CSV


def write_csv(df: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: df.to_csv(tmp, index=False, float_format=CSV_FLOAT_FORMAT,
                                             lineterminator="\n"))


def markdown(df: pd.DataFrame) -> str:
    """Two Markdown tables: trim (analytic / JSBSim / difference) and modes (ωn, ζ)."""
    lines = [f"Trim, analytic vs JSBSim A4 at {df['altitude_m'].iloc[0]:g} m "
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
    ap.add_argument("--csv", type=Path, default=DEFAULT_CSV, help="output CSV path")
    args = ap.parse_args(argv)
    df = pd.DataFrame(compare_backends())
    write_csv(df, args.csv)
    print(markdown(df))
    print(f"\nwrote {args.csv}")
    return 0 if bool(df["pass"].all()) else 1


if __name__ == "__main__":
    sys.exit(main())
