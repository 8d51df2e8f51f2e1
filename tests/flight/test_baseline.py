"""``motioncue fly --fast`` on the three shipped scenarios equals numbers recorded before the layout move.

tests/data/fly_fast_baseline.json was written from the flat-layout code (commit fd07fb5) with
``motioncue fly SCENARIO --fast`` (the paper's rig, today ``--platform paper``): the SHA-256 of each log.csv (every logged leg command,
reference, measured length and pose at 9 significant digits) and every summary.json value
except wall-clock timings and file paths. Any change of behaviour shows here; a deliberate
one re-records the file and says why in the commit.
"""

import hashlib
import json
from pathlib import Path

import pytest

from motioncue.cli import main

BASELINE = json.loads((Path(__file__).resolve().parents[1] / "data" / "fly_fast_baseline.json").read_text())
#: wall-clock timings and paths differ run to run; everything else is compared exactly
VOLATILE = {"wall_time_s", "realtime_factor", "stage_time_s", "scenario_script", "plots"}
#: summary keys added after the recording (issue 13), not in the baseline
ADDED = {"platform", "response_lag_s"}


@pytest.mark.parametrize("scenario", sorted(BASELINE))
def test_fly_fast_equals_the_recorded_baseline(tmp_path, scenario):
    with pytest.raises(SystemExit) as ex:
        main(["fly", scenario, "--fast", "--platform", "paper", "--out", str(tmp_path), "--no-plots"],
             standalone_mode=True)
    assert ex.value.code in (0, None)
    want = BASELINE[scenario]
    log = (tmp_path / "log.csv").read_bytes()
    summary = json.loads((tmp_path / "summary.json").read_text())
    # keys added since (issue 13: the profile's name, the response lag) are checked for presence only
    assert summary["platform"] == "paper"
    assert set(summary["response_lag_s"]) == {"x", "y", "z", "roll", "pitch", "yaw"}
    got = {k: v for k, v in summary.items() if k not in VOLATILE | ADDED}
    exp = {k: v for k, v in want["summary"].items() if k not in VOLATILE}
    # every recorded key must be unchanged; keys added since the recording (interrupted, notes, ...) are not
    # in it and are not compared
    diff = sorted(k for k in exp if got.get(k) != exp[k])
    assert not diff, f"summary keys that changed: {diff}"
    assert hashlib.sha256(log).hexdigest() == want["log_csv_sha256"], "log.csv differs from the recorded run"
