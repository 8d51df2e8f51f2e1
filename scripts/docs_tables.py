#!/usr/bin/env python3
"""Regenerate the numbers in the docs from the code, or check that they still hold.

    python3 scripts/docs_tables.py --write    # rewrite the generated blocks of docs/*.md
    python3 scripts/docs_tables.py --check    # exit 1 and name every block that differs
    python3 scripts/docs_tables.py --show     # print the blocks

The blocks and what they compute: motioncue.flight.docs (BLOCKS). The test
tests/flight/test_docs_tables.py runs the check.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from motioncue.flight import docs  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true", help="rewrite the generated blocks in place")
    g.add_argument("--check", action="store_true", help="exit 1 when a block differs from the code")
    g.add_argument("--show", action="store_true", help="print every block")
    a = ap.parse_args(argv)
    ctx = docs.Context()
    if a.check:
        bad = docs.differences(ROOT, ctx)
        for b in bad:
            print(f"differs from the code: {b}", file=sys.stderr)
        return 1 if bad else 0
    for doc in docs.BLOCKS:
        blocks = docs.render(doc, ctx)
        if a.show:
            for name, body in blocks.items():
                print(f"--- {doc}:{name}\n{body}")
        else:
            p = ROOT / doc
            p.write_text(docs.apply(p.read_text(), blocks))
            print(f"wrote {doc} ({', '.join(blocks)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
