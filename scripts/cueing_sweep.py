#!/usr/bin/env python3
"""Sweep washout overrides on one platform: mean nrmse per scenario (issue 15, docs/figures/sweeps/).

    PYTHONPATH=src python3 scripts/cueing_sweep.py PLATFORM WASHOUT.yaml [KEY=VALUE ...]

SCEN=a,b limits the scenarios, DUR=S crops them.
"""
import sys, json, tempfile
from motioncue.flight.evaluate import run_evaluation, CHANNELS
plat, wo = sys.argv[1], sys.argv[2]
sets = tuple(sys.argv[3:])
scen = None
import os
if os.environ.get("SCEN"): scen = os.environ["SCEN"].split(",")
dur = float(os.environ["DUR"]) if os.environ.get("DUR") else None
with tempfile.TemporaryDirectory() as d:
    rep = run_evaluation([plat], [wo], scen, d, workers=1, plots=False, washout_set=sets, max_duration_s=dur)
rows = [r for r in rep["results"] if r["platform"] != "none"]
base = {r["scenario"]: r for r in rep["results"] if r["platform"] == "none"}
ms = []
print("SETS", " ".join(sets))
for r in rows:
    ch = r["channels"]
    fc = sum(ch[c]["false_cue_fraction"] for c in CHANNELS)
    ms.append(r["mean_nrmse"])
    print(f"{r['scenario'][:14]:14s} {r['mean_nrmse']:.3f} viol {r['limit_violations']} fc {fc:.3f} | " +
          " ".join(f"{(ch[c]['nrmse'] or 0):.2f}" + (f"({ch[c]['correlation']:+.1f})" if (ch[c]['nrmse'] or 0) > 1 and ch[c]['correlation'] is not None else "") for c in CHANNELS) + f" | stroke {r['max_stroke_usage']:.2f}")
print(f"MEAN {sum(ms)/len(ms):.4f}")
