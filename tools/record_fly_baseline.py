#!/usr/bin/env python3
"""Re-record tests/data/fly_fast_baseline.json (tests/flight/test_baseline.py) deliberately.

    PYTHONPATH=src python3 tools/record_fly_baseline.py [--new]

Flies every golden flight (tests/_support/fingerprint.py GOLDEN: ``motioncue fly ... --fast``,
from the repository root, as the test runs; ``--new``: only those not in the file yet) and
stores per-column statistics of each log.csv and every summary.json value except the volatile ones and the keys the test checks for presence only
(tests/_support/fingerprint.py). Before writing it prints what changed against the file as it
was (keys and columns beyond the tests' tolerances): nothing, when only the format or the
machine changed. Run it only when a change of a golden flight is intended (or of the file's
format), and say why in the commit message.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

from _support.fingerprint import GOLDEN, fly_fingerprint, log_differences, summary_differences  # noqa: E402
from motioncue.cli import main as cli  # noqa: E402

FILE = ROOT / "tests" / "data" / "fly_fast_baseline.json"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--new", action="store_true", help="record only the golden flights the file lacks")
    args = ap.parse_args(argv)
    os.chdir(ROOT)
    old = json.loads(FILE.read_text())
    new = {k: v for k, v in old.items() if k in GOLDEN}
    for key in sorted(GOLDEN):
        if args.new and key in old:
            continue
        with tempfile.TemporaryDirectory() as d:
            new[key], _ = fly_fingerprint(cli, key, d)
        was = old.get(key)
        if was is None:
            print(key, "recorded (new)")
            continue
        scale = GOLDEN[key][1]
        print(key, "summary keys changed:", summary_differences(new[key]["summary"], was["summary"], scale),
              "log.csv columns changed:", log_differences(new[key]["log_csv"], was["log_csv"], scale))
    FILE.write_text(json.dumps(new, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
