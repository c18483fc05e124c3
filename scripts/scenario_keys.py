"""Regenerate the table of scenario keys in docs/scenario_keys.md from the declared sections.

    python scripts/scenario_keys.py          # rewrite the table in docs/scenario_keys.md
    python scripts/scenario_keys.py --check  # exit 1 if docs/scenario_keys.md is out of date

The table lives between the markers ``<!-- scenario-keys:start -->`` and
``<!-- scenario-keys:end -->`` of ``docs/scenario_keys.md``; everything in it comes from
:func:`assembly.scenario.scenario_key_table`, so it cannot drift from the code. The text
around the markers is written by hand.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from assembly.scenario import scenario_key_table

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "scenario_keys.md"
START, END = "<!-- scenario-keys:start -->", "<!-- scenario-keys:end -->"


def with_table(text: str) -> str:
    """``text`` with the block between the markers replaced by the generated table."""
    a, b = text.index(START) + len(START), text.index(END)
    return text[:a] + "\n" + scenario_key_table() + text[b:]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true", help="only check that docs/scenario_keys.md is up to date")
    args = p.parse_args(argv)
    text = PAGE.read_text(encoding="utf-8")
    new = with_table(text)
    if args.check:
        if new != text:
            print("docs/scenario_keys.md: the scenario key table is out of date; "
                  "run python scripts/scenario_keys.py", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
