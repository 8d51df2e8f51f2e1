#!/usr/bin/env python3
"""Re-record tests/data/fly_fast_baseline.json (tests/flight/test_baseline.py) deliberately.

    PYTHONPATH=src python3 tools/record_fly_baseline.py

Flies ``motioncue fly SCENARIO --fast --platform paper`` for every scenario already in the file
(from the repository root, as the test runs) and stores per-column statistics of each log.csv and every
summary.json value except the volatile ones and the keys the test checks for presence only
(tests/_support/fingerprint.py). Before writing it prints what changed against the file as it
was (keys and columns beyond the tests' tolerances): nothing, when only the format or the
machine changed. Run it only when a change of the paper rig's default flight is intended (or
of the file's format), and say why in the commit message.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

sys.path.insert(0, str(ROOT / "tests"))

from _support.fingerprint import log_differences, log_fingerprint, summary_differences  # noqa: E402
from motioncue.cli import main as cli  # noqa: E402

FILE = ROOT / "tests" / "data" / "fly_fast_baseline.json"
VOLATILE = {"wall_time_s", "realtime_factor", "stage_time_s", "scenario_script", "plots"}
ADDED = {"platform", "response_lag_s"}


def main() -> None:
    os.chdir(ROOT)
    old = json.loads(FILE.read_text())
    new = {}
    for sc in sorted(old):
        with tempfile.TemporaryDirectory() as d:
            try:
                cli(["fly", sc, "--fast", "--platform", "paper", "--out", d, "--no-plots"], standalone_mode=True)
            except SystemExit as ex:
                if ex.code not in (0, None):
                    raise
            log = (Path(d) / "log.csv").read_bytes()
            summary = json.loads((Path(d) / "summary.json").read_text())
        new[sc] = {"log_csv": log_fingerprint(log),
                   "summary": {k: v for k, v in summary.items() if k not in VOLATILE | ADDED}}
        was = old[sc]
        print(sc, "summary keys changed:", summary_differences(new[sc]["summary"], was["summary"]),
              "log.csv columns changed:", log_differences(new[sc]["log_csv"], was["log_csv"]) if "log_csv" in was
              else "(no column statistics recorded before)")
    FILE.write_text(json.dumps(new, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
