"""Read the analytic A4 model off the stock JSBSim A4 and write ``data/aircraft/a4.toml``.

Usage::

    python scripts/extract_a4_data.py [--out data/aircraft/a4.toml]

A thin wrapper of ``python -m aircraft.extract A4`` (:mod:`aircraft.extract`, which reads any
supported type; docs/aircraft.md). The A4's file keeps this script's name in its header.
"""
from __future__ import annotations

import sys

from aircraft.extract import main as extract_main


def main(argv: list[str] | None = None) -> int:
    """Extract the A4 (``--out`` as for :mod:`aircraft.extract`); returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    return extract_main(["A4", *args], prog="extract_a4_data")


if __name__ == "__main__":
    sys.exit(main())
