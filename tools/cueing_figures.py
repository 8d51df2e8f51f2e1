#!/usr/bin/env python3
"""Regenerate the cue-quality figures and numbers of docs/cueing.md and docs/omct.md.

    PYTHONPATH=src python3 tools/cueing_figures.py [--quick] [--platform P ...]
        [--evaluate-only | --omct-only | --tables-only] [--omct-washout LABEL ...]

Writes, per platform profile (``paper``, ``full-size``), docs/figures/evaluate/<platform>/
(``motioncue evaluate --platform <platform>`` on every shipped scenario with the washouts of
:data:`WASHOUTS`) and docs/figures/omct/<platform>_<washout>/ (``motioncue omct``), the
OMCT comparison figures docs/figures/omct/compare_<platform>.png (MPC against the classical
washout), then docs/figures/cueing_numbers.md: every table the two documents quote, with the
issue-15 targets computed from evaluation.json. ``--quick`` crops the flights to 10 s and runs
the OMCT at four frequencies (a smoke test of the script, not figures to commit).

``--optimal`` (issue 26) runs only ``motioncue evaluate --platform <platform> --washout classical
--washout mpc --washout optimal`` on :data:`OPTIMAL_SCENARIOS` into
docs/figures/evaluate/<platform>_optimal/ and rewrites cueing_numbers.md; every mode adds the
tables of those files (the optimum and the gap closed) when they are there.

The tables of cueing_numbers.md are the block ``cueing-numbers``: ``tools/docs.py --check`` (and
tests/test_docs_generated.py) recomputes them from the saved JSON files (:func:`load_saved`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from motioncue.config import config_dir  # noqa: E402
from motioncue.flight.evaluate import CHANNELS, gap_table, run_evaluation  # noqa: E402
from motioncue.flight.omct import run_omct  # noqa: E402
from motioncue.flight.selection import PLATFORM_NAMES  # noqa: E402

import docs  # noqa: E402  (tools/docs.py: the marker of the block)

#: where the figures, the saved runs and cueing_numbers.md are
HERE = ROOT / "docs" / "figures"
CFG = config_dir()
FULL = CFG / "platforms" / "full-size"
#: per platform: (label, washout YAML or None = the profile's own washout, labelled ``classical``)
WASHOUTS = {
    "paper": [("classical", CFG / "washout" / "classical.yaml"), ("transport", CFG / "washout" / "transport.yaml"),
              ("mpc", CFG / "washout" / "mpc.yaml")],
    "full-size": [("classical", None), ("washout_tuned", FULL / "washout_tuned.yaml"), ("mpc", FULL / "mpc.yaml")],
}
#: the washouts whose OMCT is run per platform
OMCT_WASHOUTS = {"paper": ["classical", "transport", "mpc"], "full-size": ["classical", "mpc"]}
#: the MPC's OMCT: the six direct tests at four of the twelve frequencies (its QP at 40 Hz made the
#: whole grid too slow for this round's shared machine)
_DIRECT = ["pitch", "roll", "yaw", "surge", "sway", "heave"]
MPC_OMCT = {p: {"tests": _DIRECT, "frequencies": [0.251, 1.0, 3.981, 15.85]} for p in ("full-size", "paper")}
#: issue 26: the offline optimum against the causal washouts, on the four original scenarios
OPTIMAL_WASHOUTS = ["classical", "mpc", "optimal"]
OPTIMAL_SCENARIOS = ["c172_takeoff", "c172_approach_touchdown", "b737_turn_turbulence", "b737_approach_stall_config"]
#: a channel score listed one by one in the library table (issue 29)
BIG_NRMSE = 1.5
#: the held-out scenario of the full-size tuning (config/platforms/full-size/washout_tuned.yaml)
TUNE_HOLDOUT = "c172_takeoff"


def _rel(p) -> str:
    """A config path as the project names it: relative to this checkout, or (a report written in
    another checkout of the project) from its last ``config`` folder on."""
    path = Path(p)
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        parts = path.parts
        if "config" in parts:
            i = len(parts) - 1 - parts[::-1].index("config")
            return str(Path(*parts[i:]))
        return str(p)


def _f(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _omct_table(rep: dict) -> list[str]:
    w = rep["tests"][0]["frequencies_rad_s"]
    lines = [f"### OMCT, {rep['platform']} with {rep['washout']} (input {rep['amplitude_rule']})", "",
             ("Gain (phase, deg) of the achieved motion; `*` a limit acted (see omct.json `limits`); `?` the fit's "
              "estimated uncertainty (omct.json `uncertainty`) exceeds 5 %."), "",
             "| test | unit | " + " | ".join(f"{x:.3g}" for x in w) + " rad/s |",
             "|" + " --- |" * (len(w) + 2)]
    for t in rep["tests"]:
        cells = [f"{_f(g, '.3g')} ({_f(p, '.0f')}){'*' if h else ''}{'?' if u is not None and u > 0.05 else ''}"
                 for g, p, h, u in zip(t["gain"], t["phase_deg"], t["limits_hit"], t["uncertainty"])]
        lines.append(f"| {t['name']} | {t['gain_unit']} | " + " | ".join(cells) + " |")
    lines += ["", ("Extra phase lag of IK + shaper + controller + plant (deg; achieved against commanded) and "
                   "achieved / commanded gain:"), "",
              "| test | " + " | ".join(f"{x:.3g}" for x in w) + " rad/s |", "|" + " --- |" * (len(w) + 1)]
    for t in rep["tests"]:
        cells = [f"{_f(lag, '.1f')} / {_f(g, '.2f')}{'*' if h else ''}{'?' if u is not None and u > 0.05 else ''}"
                 for lag, g, h, u in zip(t["extra_phase_lag_deg"], t["platform_gain"], t["limits_hit"], t["uncertainty"])]
        lines.append(f"| {t['name']} | " + " | ".join(cells) + " |")
    return lines + [""]


def false_cues(r: dict) -> float:
    """A result row's false cues: the sum over the six channels of the false-cue fraction."""
    return sum(r["channels"][c]["false_cue_fraction"] for c in CHANNELS)


def targets_table(evs: dict) -> list[str]:
    """The issue-15 targets, computed from the evaluation.json of each platform."""
    out = ["## Issue 15 targets, from evaluation.json", ""]
    if "full-size" in evs:
        rows = evs["full-size"]["results"]
        by = {(r["scenario"], r["washout"]): r for r in rows}
        scs = evs["full-size"]["scenarios"]
        out += ["### Full-size: MPC against the shipped classical and the tuned classical", "",
                ("Reduction = 1 - MPC / classical (target >= 25 %); false cues: sum over the six channels of the "
                 "false-cue fraction (target: MPC no more than classical); violations (target 0)."), "",
                "| scenario | classical | tuned classical | MPC | MPC vs classical | MPC < tuned | false cues classical"
                " / tuned / MPC | violations classical / tuned / MPC |",
                "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for s in scs:
            c, t, m = by.get((s, "classical")), by.get((s, "washout_tuned")), by.get((s, "mpc"))
            if c is None or m is None:
                continue
            red = 1.0 - m["mean_nrmse"] / c["mean_nrmse"]
            tv = "-" if t is None else f"{t['mean_nrmse']:.3f}"
            below = "-" if t is None else ("yes" if m["mean_nrmse"] < t["mean_nrmse"] else "no")
            tf = "-" if t is None else f"{false_cues(t):.3f}"
            tl = "-" if t is None else str(t["limit_violations"])
            out.append(f"| {s} | {c['mean_nrmse']:.3f} | {tv} | {m['mean_nrmse']:.3f} | {red:.1%} | {below} | "
                       f"{false_cues(c):.3f} / {tf} / {false_cues(m):.3f} | {c['limit_violations']} / {tl} / "
                       f"{m['limit_violations']} |")
        means = {}
        for w in ("classical", "washout_tuned", "mpc"):
            v = [by[(s, w)]["mean_nrmse"] for s in scs if (s, w) in by]
            if len(v) == len(scs):
                means[w] = sum(v) / len(v)
        if "classical" in means and "mpc" in means:
            out.append(f"| mean of the scenarios | {means['classical']:.3f} | "
                       f"{means.get('washout_tuned', float('nan')):.3f} | {means['mpc']:.3f} | "
                       f"{1 - means['mpc'] / means['classical']:.1%} | | | |")
        t0, t1 = by.get((TUNE_HOLDOUT, "classical")), by.get((TUNE_HOLDOUT, "washout_tuned"))
        if t0 is not None and t1 is not None:
            out += ["", (f"Tuned classical on the held-out scenario {TUNE_HOLDOUT}: {t0['mean_nrmse']:.3f} -> "
                         f"{t1['mean_nrmse']:.3f} ({1 - t1['mean_nrmse'] / t0['mean_nrmse']:.1%} lower, negative: higher; target "
                         ">= 10 %).")]
        out.append("")
    if "paper" in evs:
        rows = [r for r in evs["paper"]["results"] if r["platform"] != "none"]
        out += ["### Paper: the largest channel nrmse of each shipped washout (target <= 1.0) and the means", "",
                "| washout | largest channel nrmse (scenario, channel) | channels above 1.0 | of them above 1.005 "
                "(shown above 1.00) | mean over scenarios |",
                "| --- | --- | --- | --- | --- |"]
        for w in [x["name"] for x in evs["paper"]["washouts"]]:
            rs = [r for r in rows if r["washout"] == w]
            worst = max(((r["channels"][c]["nrmse"], r["scenario"], c) for r in rs for c in CHANNELS
                         if r["channels"][c]["nrmse"] is not None), default=None)
            above = sum(1 for r in rs for c in CHANNELS if (r["channels"][c]["nrmse"] or 0) > 1.0)
            shown = sum(1 for r in rs for c in CHANNELS if (r["channels"][c]["nrmse"] or 0) > 1.005)
            mean = sum(r["mean_nrmse"] for r in rs) / len(rs)
            out.append(f"| {w} | {worst[0]:.4f} ({worst[1]}, {worst[2]}) | {above} | {shown} | {mean:.4f} |")
        out.append("")
    return out


def library_table(evs: dict) -> list[str]:
    """Every shipped scenario at once (issue 29): per platform and washout the mean nrmse over the
    scenarios, the flights worse than no motion (mean nrmse > 1), and one row per scenario."""
    cols = [(p, w["name"]) for p, ev in evs.items() for w in ev["washouts"]]
    by = {(r["platform"], r["washout"], r["scenario"]): r for ev in evs.values() for r in ev["results"]}
    scs = list(dict.fromkeys(s for ev in evs.values() for s in ev["scenarios"]))
    out = ["## Every shipped scenario: mean nrmse per platform and washout", "",
           ("Mean over the scenarios of each flight's mean nrmse (six channels, `null` ones left out); "
            "worse than no motion: a flight's mean nrmse above 1; channels above 1: of all the flights' "
            "channels with a cue (above 1.05 in brackets)."), "",
           "| platform | washout | scenarios | mean nrmse | best (scenario) | worst (scenario) | flights worse than no "
           "motion | channels above 1 | limit violations |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p, w in cols:
        rs = [by[(p, w, s)] for s in scs if (p, w, s) in by]
        if not rs:
            continue
        mean = sum(r["mean_nrmse"] for r in rs) / len(rs)
        lo, hi = min(rs, key=lambda r: r["mean_nrmse"]), max(rs, key=lambda r: r["mean_nrmse"])
        worse = sorted((r for r in rs if r["mean_nrmse"] > 1.0), key=lambda r: -r["mean_nrmse"])
        wl = ", ".join(f"{r['scenario']} {r['mean_nrmse']:.3f}" for r in worse) or "none"
        ch = [r["channels"][c]["nrmse"] for r in rs for c in CHANNELS if r["channels"][c]["nrmse"] is not None]
        out.append(f"| {p} | {w} | {len(rs)} | {mean:.3f} | {lo['mean_nrmse']:.3f} ({lo['scenario']}) | "
                   f"{hi['mean_nrmse']:.3f} ({hi['scenario']}) | {len(worse)}: {wl} | "
                   f"{sum(v > 1.0 for v in ch)} ({sum(v > 1.05 for v in ch)}) of {len(ch)} | "
                   f"{sum(r['limit_violations'] for r in rs)} |")
    out += ["", "Mean nrmse per scenario (bold: above 1, worse than no motion):", "",
            "| scenario | " + " | ".join(f"{p} {w}" for p, w in cols) + " |", "|" + " --- |" * (len(cols) + 1)]
    for s in scs:
        cells = []
        for p, w in cols:
            r = by.get((p, w, s))
            v = None if r is None else r["mean_nrmse"]
            cells.append("-" if v is None else (f"**{v:.3f}**" if v > 1.0 else f"{v:.3f}"))
        out.append(f"| {s} | " + " | ".join(cells) + " |")
    base = {(ev_p, r["scenario"]): r for ev_p, ev in evs.items() for r in ev["results"] if r["platform"] == "none"}
    big = sorted(((r["channels"][c]["nrmse"], p, w, s, c) for p, w in cols for s in scs if (p, w, s) in by
                  for r in [by[(p, w, s)]] for c in CHANNELS
                  if r["channels"][c]["nrmse"] is not None and r["channels"][c]["nrmse"] > BIG_NRMSE), reverse=True)
    quiet = sum(1 for _, p, _, s, c in big if base[(p, s)]["channels"][c]["missed_cue_fraction"] == 0.0)
    out += ["", (f"Channels scoring above {BIG_NRMSE}: {len(big)}, of them {quiet} where the aircraft's own cue never "
                 "reaches the perception threshold (no motion misses none of it: its missed-cue fraction is 0), so the "
                 "score is the platform's motion against an imperceptible aircraft cue; false cues: where the "
                 "platform's motion on that channel is perceived, the aircraft's not."), "",
            "| scenario | platform | washout | channel | nrmse (correlation) | false cues | aircraft perceivable "
            "(no motion's missed cues) |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for v, p, w, s, c in big:
        ch = by[(p, w, s)]["channels"][c]
        out.append(f"| {s} | {p} | {w} | {c} | {v:.2f} ({_f(ch['correlation'], '.2f')}) | "
                   f"{ch['false_cue_fraction']:.3f} | {base[(p, s)]['channels'][c]['missed_cue_fraction']:.3f} |")
    return out + [""]


def optimal_table(platform: str, ev: dict) -> list[str]:
    """Issue 26: classical, MPC and the offline optimum per scenario, and the gap each closes."""
    rows = [r for r in ev["results"] if r["platform"] != "none"]
    by = {(r["scenario"], r["washout"]): r for r in rows}
    g = ev.get("gap_closed", {}).get(platform)
    wl = ", ".join(f"`{w['name']}` ({_rel(w.get('per_platform', {}).get(platform, w['path']))})" for w in ev["washouts"])
    crop = "" if ev.get("max_duration_s") is None else f", cropped to {ev['max_duration_s']:g} s"
    out = [f"## The offline optimum on {platform} (issue 26)", "",
           (f"`motioncue evaluate --platform {platform} " + " ".join(f"--washout {w['name']}" for w in ev["washouts"])
            + " " + " ".join(f"--scenario {s}" for s in ev["scenarios"]) + f"`{crop}: {wl}. "
            f"{len(ev['results'])} rows in {ev['wall_time_s']:.1f} s on {ev['workers']} worker(s). Mean nrmse "
            "(limit violations); gap closed = (classical - washout) / (classical - optimal); false cues: sum over "
            "the six channels of the false-cue fraction."), "",
           "| scenario | classical | mpc | optimal | gap closed by mpc | optimal <= min(classical, mpc) "
           "| false cues classical / mpc / optimal |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in ev["scenarios"]:
        c, m, o = (by.get((s, w)) for w in OPTIMAL_WASHOUTS)
        if c is None or m is None or o is None:
            continue
        gap = None if g is None else g["washouts"]["mpc"]["scenarios"].get(s)
        ok = "yes" if o["mean_nrmse"] <= min(c["mean_nrmse"], m["mean_nrmse"]) else "no"
        out.append(f"| {s} | {c['mean_nrmse']:.3f} ({c['limit_violations']}) | {m['mean_nrmse']:.3f} "
                   f"({m['limit_violations']}) | {o['mean_nrmse']:.3f} ({o['limit_violations']}) | "
                   f"{_f(gap, '.0%')} | {ok} | {false_cues(c):.2f} / {false_cues(m):.2f} / {false_cues(o):.2f} |")
    means = {w: [by[(s, w)]["mean_nrmse"] for s in ev["scenarios"] if (s, w) in by] for w in OPTIMAL_WASHOUTS}
    if all(len(v) == len(ev["scenarios"]) for v in means.values()):
        gm = None if g is None else g["washouts"]["mpc"]["mean"]
        out.append(f"| mean of the scenarios | {sum(means['classical']) / len(means['classical']):.3f} | "
                   f"{sum(means['mpc']) / len(means['mpc']):.3f} | {sum(means['optimal']) / len(means['optimal']):.3f}"
                   f" | {_f(gm, '.0%')} (mean of the scenarios' gaps) | | |")
    out.append("")
    if g is not None:
        out += ["Gap closed per washout (evaluation.md of that run):", ""]
        out += [ln for ln in gap_table({platform: g}) if ln and not ln.startswith("## ")] + [""]
    return out


def compare_figure(platform: str, reps: list[dict], out: Path) -> str:
    """Gain and phase of every OMCT test, one curve per washout (MPC against classical)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = [t["name"] for t in reps[0]["tests"] if all(any(x["name"] == t["name"] for x in r["tests"]) for r in reps)]
    fig, axs = plt.subplots(4, 5, figsize=(17, 10), constrained_layout=True)
    for k in range(len(names), 10):
        axs[2 * (k // 5), k % 5].set_visible(False)
        axs[2 * (k // 5) + 1, k % 5].set_visible(False)
    for k, nm in enumerate(names):
        ag, ap = axs[2 * (k // 5), k % 5], axs[2 * (k // 5) + 1, k % 5]
        for rep in reps:
            t = next(x for x in rep["tests"] if x["name"] == nm)
            w = np.array(t["frequencies_rad_s"])
            g = np.array(t["gain"])
            (ln,) = ag.loglog(w, np.maximum(g, 1e-4), "o-", ms=3, label=rep["washout"])
            hit = np.array(t["limits_hit"], bool)
            if hit.any():
                ag.loglog(w[hit], np.maximum(g[hit], 1e-4), "x", color=ln.get_color(), ms=7)
            ap.semilogx(w, t["phase_deg"], "o-", ms=3, color=ln.get_color())
        ag.set_title(f"{nm} ({t['gain_unit']})", fontsize=9)
        ag.grid(alpha=0.3, which="both")
        ap.grid(alpha=0.3, which="both")
        ap.set_xlabel("rad/s", fontsize=8)
        if k % 5 == 0:
            ag.set_ylabel("gain")
            ap.set_ylabel("phase (deg)")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(f"OMCT on {platform}: " + " vs ".join(r["washout"] for r in reps)
                 + " (x: a limit acted at that frequency)")
    p = out / f"compare_{platform}.png"
    fig.savefig(p, dpi=85)
    plt.close(fig)
    return str(p)


def timing() -> None:
    import os
    import resource
    import tempfile

    platforms = list(PLATFORM_NAMES)[:2]
    washouts = [str(CFG / "washout" / "classical.yaml"), str(CFG / "washout" / "transport.yaml")]

    def cpu_s() -> float:
        return sum(getattr(resource.getrusage(who), k) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
                   for k in ("ru_utime", "ru_stime"))

    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        t0, c0 = time.perf_counter(), cpu_s()
        rep = run_evaluation(platforms, washouts, ["c172_takeoff", "c172_approach_touchdown", "b737_turn_turbulence"],
                             Path(d) / "out")
        wall, cpu = time.perf_counter() - t0, cpu_s() - c0
    n = len(rep["platforms"]) * len(rep["washouts"]) * len(rep["scenarios"])
    (HERE / "evaluate_timing.md").write_text(
        "Generated by `tools/cueing_figures.py --timing`; do not edit.\n\n"
        f"`motioncue evaluate` of {len(rep['scenarios'])} scenarios x {len(rep['platforms'])} platforms "
        f"({', '.join(p['name'] for p in rep['platforms'])}) x {len(rep['washouts'])} washouts = {n} flights "
        f"of {sum(r['duration_s'] for r in rep['results'] if r['platform'] != 'none'):.0f} simulated s: "
        f"{wall:.1f} s wall time on {rep['workers']} workers ({os.cpu_count()} CPUs; load average "
        f"{load0:.1f} when it started, {os.getloadavg()[0]:.1f} when it ended: other jobs shared the CPUs), "
        f"{cpu:.1f} CPU seconds in all (this process and its workers): {cpu / 2:.1f} s on two free cores if "
        "the work divided evenly.\n")
    print((HERE / "evaluate_timing.md").read_text())


def load_saved() -> tuple[dict, dict, dict]:
    """The saved runs cueing_numbers.md is made of, as :func:`main` reads those it does not run:
    (evaluations by platform, OMCT reports by (platform, washout label), the issue-26 evaluations by platform)."""
    evs, omcts, opts = {}, {}, {}
    for p in WASHOUTS:
        for runs, f in ((opts, HERE / "evaluate" / f"{p}_optimal" / "evaluation.json"),
                        (evs, HERE / "evaluate" / p / "evaluation.json")):
            if f.is_file():
                runs[p] = json.loads(f.read_text())
        for label in OMCT_WASHOUTS[p]:
            f = HERE / "omct" / f"{p}_{label}" / "omct.json"
            if f.is_file():
                omcts[(p, label)] = json.loads(f.read_text())
    return evs, omcts, opts


def numbers_body(evs: dict, omcts: dict, opts: dict) -> str:
    """The tables of cueing_numbers.md (the block ``cueing-numbers``), from the runs of :func:`load_saved`'s shape."""
    lines = []
    for p, ev in evs.items():
        wl = ", ".join(f"`{w['name']}` ({_rel(w.get('per_platform', {}).get(p, w['path']))})" for w in ev["washouts"])
        lines += [f"## `motioncue evaluate --platform {p}`", "",
                  (f"Washouts: {wl}. {len(ev['results'])} rows in {ev['wall_time_s']:.1f} s on "
                   f"{ev['workers']} worker(s)."), ""]
        lines += [("#" + ln if ln.startswith("## ") else ln)
                  for ln in (HERE / "evaluate" / p / "evaluation.md").read_text().splitlines()[2:]] + [""]
    lines += library_table(evs)
    lines += targets_table(evs)
    for p, ev in opts.items():
        lines += optimal_table(p, ev)
    for p in WASHOUTS:
        for rep in (omcts[(p, lab)] for lab in OMCT_WASHOUTS[p] if (p, lab) in omcts):
            lines += [(f"`motioncue omct --platform {p} --washout {_rel(rep['washout_config'])}`: "
                       f"{rep['wall_time_s']:.1f} s"), ""] + _omct_table(rep)
    return "\n".join(lines).rstrip("\n") + "\n"


def numbers_doc(evs: dict, omcts: dict, opts: dict) -> str:
    """The whole of cueing_numbers.md: its title, its generator, the block ``cueing-numbers``."""
    return ("# Numbers quoted by docs/cueing.md and docs/omct.md\n\n"
            "Generated by `tools/cueing_figures.py` (the tables: `tools/docs.py --write cueing-numbers`, from the "
            "saved JSON files); do not edit.\n\n" + docs.block("cueing-numbers", numbers_body(evs, omcts, opts)) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--platform", action="append", choices=list(WASHOUTS), help="only this platform (repeat)")
    ap.add_argument("--omct-washout", action="append", help="only the OMCT of these washout labels (repeat)")
    ap.add_argument("--workers", type=int, default=None)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--evaluate-only", action="store_true", help="keep docs/figures/omct/ as it is")
    g.add_argument("--omct-only", action="store_true", help="keep docs/figures/evaluate/ as it is")
    g.add_argument("--tables-only", action="store_true",
                   help="rewrite cueing_numbers.md and the comparison figures from the JSON files already there")
    g.add_argument("--optimal", action="store_true",
                   help="only the issue-26 evaluations (classical, mpc, optimal on the four original scenarios)")
    g.add_argument("--timing", action="store_true",
                   help="only time 3 scenarios x 2 platforms x 2 washouts into evaluate_timing.md")
    a = ap.parse_args()
    if a.timing:
        timing()
        return
    t0 = time.perf_counter()
    run_platforms = a.platform or list(WASHOUTS)
    freqs = [0.251, 1.0, 3.981, 15.85] if a.quick else None
    saved_evs, saved_omcts, saved_opts = load_saved()       # what this run does not redo
    evs, omcts, opts = {}, {}, {}
    for p in WASHOUTS:
        od = HERE / "evaluate" / f"{p}_optimal"
        if a.optimal and p in run_platforms:
            opts[p] = run_evaluation([p], OPTIMAL_WASHOUTS, OPTIMAL_SCENARIOS, od, workers=a.workers, plots=False,
                                     max_duration_s=10.0 if a.quick else None)
        elif p in saved_opts:
            opts[p] = saved_opts[p]
    for p in WASHOUTS:
        out = HERE / "evaluate" / p
        if p in run_platforms and not (a.omct_only or a.tables_only or a.optimal):
            evs[p] = run_evaluation([p], [None if w is None else str(w) for _, w in WASHOUTS[p]], None, out,
                                    max_duration_s=10.0 if a.quick else None, workers=a.workers)
        elif p in saved_evs:
            evs[p] = saved_evs[p]
        for label in OMCT_WASHOUTS[p]:
            w = dict(WASHOUTS[p])[label]
            od = HERE / "omct" / f"{p}_{label}"
            if (p in run_platforms and not (a.evaluate_only or a.tables_only or a.optimal)
                    and (a.omct_washout is None or label in a.omct_washout)):
                kw = dict(MPC_OMCT[p]) if label == "mpc" and not a.quick else {"frequencies": freqs}
                omcts[(p, label)] = run_omct(p, w, od, workers=a.workers, **kw)
            elif (p, label) in saved_omcts:
                omcts[(p, label)] = saved_omcts[(p, label)]
        have = [r for r in (omcts[(p, lab)] for lab in OMCT_WASHOUTS[p] if (p, lab) in omcts)
                if r["washout"] in ("classical", "mpc")]
        if len(have) == 2 and not (a.quick or a.optimal):
            compare_figure(p, have, HERE / "omct")
    (HERE / "cueing_numbers.md").write_text(numbers_doc(evs, omcts, opts))
    print(f"done in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
