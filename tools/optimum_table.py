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

TUNED = ("c172_takeoff", "c172_approach_touchdown", "b737_turn_turbulence", "b737_approach_stall_config")


def rows_of(path: str) -> dict:
    """{scenario: {washout: (mean nrmse, summed false-cue fraction)}} of a saved evaluation.json."""
    out: dict = {}
    for r in json.load(open(path))["results"]:
        fc = sum((c.get("false_cue_fraction") or 0.0) for c in r["channels"].values())
        out.setdefault(r["scenario"], {})[r["washout"]] = (r["mean_nrmse"], fc)
    return out


def table(rows: dict, tuned) -> list[str]:
    """The markdown lines (module docstring)."""
    lines = ["| scenario | tuned on | classical | mpc | optimal | gap closed by mpc | optimal <= min(classical, mpc) "
             "| false cues classical / mpc / optimal |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    gaps: dict = {True: [], False: []}
    for s, v in sorted(rows.items()):
        (k, fk), (m, fm), (o, fo) = v["classical"], v["mpc"], v["optimal"]
        g = (k - m) / (k - o) if k - o > 1e-3 else None
        if g is not None:
            gaps[s in tuned].append(g)
        lines.append(f"| {s} | {'yes' if s in tuned else ''} | {k:.3f} | {m:.3f} | {o:.3f} | "
                     f"{'-' if g is None else f'{100 * g:.0f}%'} | {'yes' if o <= min(m, k) else 'no'} | "
                     f"{fk:.2f} / {fm:.2f} / {fo:.2f} |")
    mean = {w: statistics.mean(v[w][0] for v in rows.values()) for w in ("classical", "mpc", "optimal")}
    lines.append(f"| mean of the {len(rows)} | | {mean['classical']:.3f} | {mean['mpc']:.3f} | {mean['optimal']:.3f} "
                 f"| | | |")
    for flag, what in ((True, "tuned on"), (False, "not tuned on")):
        if gaps[flag]:
            lines.append(f"\nGap closed by the MPC, flights {what}: mean {100 * statistics.mean(gaps[flag]):.0f} %, "
                         f"median {100 * statistics.median(gaps[flag]):.0f} % ({len(gaps[flag])} flights).")
    return lines


def render(evaluation, classical_from=None, tuned=TUNED) -> str:
    """The table of a saved run (module docstring), ending in a newline: what ``main`` prints and the
    sweep pages' generated blocks hold (tools/docs.py)."""
    rows = rows_of(evaluation)
    if classical_from:
        other = rows_of(classical_from)
        for s, v in rows.items():
            v["classical"] = other[s]["classical"]
    return "\n".join(table(rows, set(tuned))) + "\n"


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
