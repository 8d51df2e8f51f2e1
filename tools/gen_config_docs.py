#!/usr/bin/env python3
"""Regenerate the key tables of the docs from the config schemas (units, ranges, defaults, descriptions).

    python3 tools/gen_config_docs.py           # rewrite the generated blocks in docs/
    python3 tools/gen_config_docs.py --check   # exit 1 (and name the file) if a doc differs

Each block sits between ``<!-- BEGIN generated: NAME -->`` and ``<!-- END generated: NAME -->``;
``tests/test_config.py`` fails when a doc differs from what this script writes.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def blocks() -> dict[str, tuple[Path, str]]:
    """NAME -> (doc file, generated Markdown)."""
    from motioncue.config import describe, markdown_table
    from motioncue.cueing.washout.classical import ClassicalConfig

    washout = ("Generated from the schema (`cueing/washout/classical.py`) by `tools/gen_config_docs.py`; "
               "`motioncue config explain washout` prints the same. The defaults are those of "
               "`config/washout/classical.yaml`.\n\n" + markdown_table(describe(ClassicalConfig, ClassicalConfig())))
    return {"washout keys": (ROOT / "docs" / "washout.md", washout)}


def render(text: str, name: str, body: str) -> str:
    """``text`` with the block ``name`` replaced by ``body``; raises if the markers are missing."""
    begin, end = f"<!-- BEGIN generated: {name} -->", f"<!-- END generated: {name} -->"
    pat = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if not pat.search(text):
        raise SystemExit(f"markers for {name!r} not found ({begin} ... {end})")
    return pat.sub(lambda _: f"{begin}\n{body}{end}", text, count=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 if a doc differs")
    a = ap.parse_args(argv)
    bad = 0
    for name, (path, body) in blocks().items():
        old = path.read_text()
        new = render(old, name, body)
        if new != old:
            if a.check:
                print(f"{path.relative_to(ROOT)}: the block {name!r} differs from the schema; "
                      f"run python3 tools/gen_config_docs.py", file=sys.stderr)
                bad = 1
            else:
                path.write_text(new)
                print(f"rewrote {name!r} in {path.relative_to(ROOT)}")
    return bad


if __name__ == "__main__":
    sys.exit(main())
