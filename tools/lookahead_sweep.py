#!/usr/bin/env python3
"""The MPC's look-ahead predictor against its split one on every shipped flight (issue 26).

    PYTHONPATH=src python3 tools/lookahead_sweep.py --platform full-size [--trust 0.5 --trust 1.0 ...]
    PYTHONPATH=src python3 tools/lookahead_sweep.py --platform full-size --table    # the table only
    PYTHONPATH=src python3 tools/lookahead_sweep.py --fidelity    # the forecasts against the flights

Flies ``motioncue evaluate --platform P --washout mpc --no-plots`` on every shipped scenario once with
``predictor.kind=split`` and once per trust time with ``predictor.kind=lookahead`` and
``predictor.lookahead_trust_s`` (``none``: the forecast over the whole horizon), each saved as
docs/figures/sweeps/<P>_lookahead/<label>/evaluation.json; the classical and optimal rows come from
docs/figures/sweeps/<P>_optimal_23/evaluation.json (the same flights; the paper's classical rows from
docs/figures/evaluate/paper/evaluation.json, as tools/optimum_table.py takes them). ``--table`` prints the table of
the saved runs: per flight the mean nrmse of each, and per variant the mean over the 23 and over the four
the files were chosen on, the gap closed on those four, the flights worse than the classical and those
whose false cues exceed the classical's + 0.05. docs/figures/sweeps/<P>_lookahead.md holds it as a
generated block (tools/docs.py checks it).

``--fidelity`` flies the four flights with a 2 s look-ahead every 0.5 s and prints, per flight and
channel, the RMS over the horizon of the forecast's error against what the flight then did, next to
that of holding the present sample (what ``predictor.kind: hold`` assumes): the forecasts themselves,
before any washout.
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

from cueing_figures import OPTIMAL_SCENARIOS, false_cues  # noqa: E402

SWEEPS = ROOT / "docs" / "figures" / "sweeps"
DEFAULT_TRUST = ("0.5", "1.0", "2.0", "none")


def _label(trust: str) -> str:
    return "split" if trust == "split" else f"lookahead_{trust}"


def _sets(trust: str) -> list[str]:
    if trust == "split":
        return ["predictor.kind=split"]
    return ["predictor.kind=lookahead", f"predictor.lookahead_trust_s={'null' if trust == 'none' else trust}"]


def run(platform: str, trusts, workers: int | None) -> None:
    """Fly and save every variant (module docstring)."""
    from motioncue.flight.evaluate import run_evaluation

    for trust in ("split", *trusts):
        out = SWEEPS / f"{platform}_lookahead" / _label(trust)
        run_evaluation([platform], ["mpc"], None, out, workers=workers, plots=False, washout_set=_sets(trust))
        print(f"{_label(trust)}: {out}", file=sys.stderr)


def _rows(path: Path, washout: str) -> dict:
    return {r["scenario"]: r for r in json.load(open(path))["results"] if r["washout"] == washout}


def table(platform: str) -> str:
    """The markdown table of the saved runs (module docstring), ending in a newline."""
    base = SWEEPS / f"{platform}_optimal_23" / "evaluation.json"
    cl, opt = _rows(base, "classical"), _rows(base, "optimal")
    if not cl:              # the paper sweep keeps its classical rows in the profile's own evaluate run
        cl = _rows(ROOT / "docs" / "figures" / "evaluate" / platform / "evaluation.json", "classical")
    runs = sorted((SWEEPS / f"{platform}_lookahead").glob("*/evaluation.json"),
                  key=lambda p: (p.parent.name != "split", p.parent.name))
    variants = {p.parent.name: _rows(p, "mpc") for p in runs}
    names = list(variants)
    scen = sorted(cl)
    lines = ["| scenario | classical | " + " | ".join(names) + " | optimal |",
             "| --- | --- | " + " | ".join("---" for _ in names) + " | --- |"]
    for s in scen:
        lines.append(f"| {s} | {cl[s]['mean_nrmse']:.3f} | "
                     + " | ".join(f"{variants[n][s]['mean_nrmse']:.3f}" for n in names) + f" | {opt[s]['mean_nrmse']:.3f} |")

    def mean(rows, among):
        return statistics.mean(rows[s]["mean_nrmse"] for s in among)

    tuned = [s for s in OPTIMAL_SCENARIOS if s in cl]
    lines.append(f"| mean of the {len(scen)} | {mean(cl, scen):.3f} | "
                 + " | ".join(f"{mean(variants[n], scen):.3f}" for n in names) + f" | {mean(opt, scen):.3f} |")
    lines.append(f"| mean of the {len(tuned)} tuned on | {mean(cl, tuned):.3f} | "
                 + " | ".join(f"{mean(variants[n], tuned):.3f}" for n in names) + f" | {mean(opt, tuned):.3f} |")

    def gap(n, s):
        c, o = cl[s]["mean_nrmse"], opt[s]["mean_nrmse"]
        return (c - variants[n][s]["mean_nrmse"]) / (c - o)

    lines.append("| gap closed on the tuned (each; mean) | | " + " | ".join(
        " / ".join(f"{100 * gap(n, s):.0f}" for s in tuned) + f"; {100 * statistics.mean(gap(n, s) for s in tuned):.0f} %"
        for n in names) + " | |")
    lines.append(f"| flights worse than the classical | | " + " | ".join(
        str(sum(variants[n][s]["mean_nrmse"] > cl[s]["mean_nrmse"] for s in scen)) for n in names) + " | |")
    lines.append(f"| flights with false cues > classical + 0.05 | | " + " | ".join(
        str(sum(false_cues(variants[n][s]) > false_cues(cl[s]) + 0.05 for s in scen)) for n in names) + " | |")
    lines.append(f"| limit violations | {sum(cl[s]['limit_violations'] for s in scen)} | " + " | ".join(
        str(sum(variants[n][s]["limit_violations"] for s in scen)) for n in names) + " | |")
    return "\n".join(lines) + "\n"


def fidelity(scenarios=OPTIMAL_SCENARIOS, horizon_s: float = 2.0, every: int = 60) -> str:
    """The forecasts against the flights (module docstring): a markdown table ending in a newline."""
    import numpy as np

    from motioncue.cueing.fdm import FlightDynamics
    from motioncue.cueing.lookahead import Lookahead

    chans = ("f_x", "f_y", "f_z", "roll", "pitch", "yaw")
    lines = ["| scenario | forecasts | " + " | ".join(f"{c} look-ahead / hold" for c in chans) + " |",
             "| --- | --- | " + " | ".join("---" for _ in chans) + " |"]
    for sc in scenarios:
        la = Lookahead(horizon_s, every)
        fdm = FlightDynamics(sc, lookahead=la)
        fdm.reset()
        xs, fcs = [], []
        while (s := fdm.step()) is not None:
            xs.append(np.r_[s.f_pilot_body_mps2, s.omega_body_rad_s])
            fcs.append(s.forecast)
        fdm.close()
        x = np.array(xs)
        e_la, e_hold = [], []
        for i, fc in enumerate(fcs):
            if fc is None or i + 1 + len(fc) > len(x):
                continue
            truth = x[i + 1:i + 1 + len(fc)]
            e_la.append(((fc - truth) ** 2).mean(axis=0))
            e_hold.append(((truth - x[i]) ** 2).mean(axis=0))
        a, b = np.sqrt(np.mean(e_la, axis=0)), np.sqrt(np.mean(e_hold, axis=0))
        lines.append(f"| {sc} | {len(e_la)} ({la.failures} failed) | "
                     + " | ".join(f"{u:.3f} / {v:.3f}" for u, v in zip(a, b)) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", default="full-size")
    ap.add_argument("--trust", action="append", help="a trust time in s, or none (repeat; default 0.5 1.0 2.0 none)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--table", action="store_true", help="print the table of the saved runs only")
    ap.add_argument("--fidelity", action="store_true", help="print the forecasts against the flights only")
    a = ap.parse_args(argv)
    if a.fidelity:
        print(fidelity(), end="")
        return 0
    if not a.table:
        run(a.platform, a.trust or DEFAULT_TRUST, a.workers)
    print(table(a.platform), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
