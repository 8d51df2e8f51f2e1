#!/usr/bin/env python3
"""Print the per-flight table of a saved evaluate run with an MPC and an optimal washout (issue 26).

    python3 tools/optimum_table.py EVALUATION.json [--classical-from OTHER.json] [--tuned S ...]

Per scenario: the classical, MPC and optimal mean nrmse, the gap the MPC closes ((classical - mpc) /
(classical - optimal)), whether the optimum is below both causal washouts, and the summed false-cue
fractions; then the means, over the flights tuned on (``--tuned``, default: the four of
tools/cueing_figures.py) and the others. ``--classical-from``: the classical rows of another saved
run (the same code and files), when EVALUATION.json has none. The sweep pages
docs/figures/sweeps/*_optimal_23.md hold it as generated blocks (tools/docs.py checks them).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT / "src", ROOT / "tools"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from cueing_figures import OPTIMAL_SCENARIOS, OPTIMAL_WASHOUTS, false_cues  # noqa: E402

from motioncue.flight.evaluate import gap_closed  # noqa: E402

#: the flights the shipped washouts were chosen on
TUNED = tuple(OPTIMAL_SCENARIOS)


def rows_of(evaluation, classical_from=None) -> list[dict]:
    """The result rows of a saved evaluation.json, the classical ones from ``classical_from`` when given."""
    rows = [r for r in json.load(open(evaluation))["results"] if r["washout"] != "none"]
    if classical_from:
        rows = [r for r in rows if r["washout"] != "classical"]
        rows += [r for r in json.load(open(classical_from))["results"] if r["washout"] == "classical"]
    return rows


def table(rows: list[dict], tuned) -> list[str]:
    """The markdown lines (module docstring); the gap is evaluate's own (:func:`gap_closed`)."""
    gaps = gap_closed(rows, OPTIMAL_WASHOUTS)
    (platform, g), = gaps.items()
    mpc_gap = g["washouts"]["mpc"]["scenarios"]
    by = {(r["scenario"], r["washout"]): r for r in rows}
    lines = ["| scenario | tuned on | classical | mpc | optimal | gap closed by mpc | optimal <= min(classical, mpc) "
             "| false cues classical / mpc / optimal |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    split: dict = {True: [], False: []}
    for s in sorted(mpc_gap):
        c, m, o = (by[(s, w)] for w in OPTIMAL_WASHOUTS)
        k, mm, oo = c["mean_nrmse"], m["mean_nrmse"], o["mean_nrmse"]
        gap = mpc_gap[s]
        if gap is not None:
            split[s in tuned].append(gap)
        lines.append(f"| {s} | {'yes' if s in tuned else ''} | {k:.3f} | {mm:.3f} | {oo:.3f} | "
                     f"{'-' if gap is None else f'{100 * gap:.0f}%'} | {'yes' if oo <= min(mm, k) else 'no'} | "
                     f"{false_cues(c):.2f} / {false_cues(m):.2f} / {false_cues(o):.2f} |")
    mean = {w: statistics.mean(by[(s, w)]["mean_nrmse"] for s in mpc_gap) for w in OPTIMAL_WASHOUTS}
    lines.append(f"| mean of the {len(mpc_gap)} | | {mean['classical']:.3f} | {mean['mpc']:.3f} "
                 f"| {mean['optimal']:.3f} | | | |")
    for flag, what in ((True, "tuned on"), (False, "not tuned on")):
        if split[flag]:
            lines.append(f"\nGap closed by the MPC, flights {what}: mean {100 * statistics.mean(split[flag]):.0f} %, "
                         f"median {100 * statistics.median(split[flag]):.0f} % ({len(split[flag])} flights).")
    return lines


def render(evaluation, classical_from=None, tuned=TUNED) -> str:
    """The table of a saved run (module docstring), ending in a newline: what ``main`` prints and the
    sweep pages' generated blocks hold (tools/docs.py)."""
    return "\n".join(table(rows_of(evaluation, classical_from), set(tuned))) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("evaluation")
    ap.add_argument("--classical-from")
    ap.add_argument("--tuned", action="append")
    a = ap.parse_args(argv)
    print(render(a.evaluation, a.classical_from, a.tuned or TUNED), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
