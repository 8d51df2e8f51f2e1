#!/usr/bin/env python3
"""Regenerate the figures and numbers of docs/effects.md (docs/effects_figures.md, docs/figures/effects_*.png).

    PYTHONPATH=src python3 tools/effects_docs.py [--platform SPEC ...] [--skip-response]

1. One touchdown (c172_approach_touchdown with config/effects.yaml, in-process): the effects'
   offsets around the touchdown with each gear's weight on wheels, and what reaches the pilot
   (the touchdown bump alone against the flight without effects).
2. Per effect, axis and frequency (band centre and edges), the acceleration commanded at
   intensity 1 and what arrives at the pilot through the whole chain, per platform
   (flight.effect_response: sinusoidal offsets through clamp, shaper, controller, plant).
3. Per shipped scenario: summary.json's ``effects`` and the perceived cues' mean nrmse with
   and without the effects.

Platforms: ``--platform`` as ``motioncue evaluate`` takes it (flight.selection.select_platform: a
name such as ``paper``, or a platform geometry YAML); the response table is made for each,
the rest on ``paper``. Default: ``paper``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from motioncue.cueing.effects import EFFECT_NAMES, EffectsGenerator, load_effects_config  # noqa: E402
from motioncue.cueing.fdm import FlightDynamics, list_scenarios  # noqa: E402
from motioncue.cueing.perception import load_perception, simulator_motion  # noqa: E402
from motioncue.cueing.washout import load_washout_config, make_washout  # noqa: E402
from motioncue.flight.effect_response import effects_response  # noqa: E402
from motioncue.flight.effect_summary import (add_effects_summary, counterfactual_flights,  # noqa: E402
                                             simulator_df, single_effect_configs)
from motioncue.flight.inprocess import fly, summarize  # noqa: E402
from motioncue.flight.selection import select_platform  # noqa: E402

G = 9.80665
DT = 1 / 120


def touchdown_figures(rig, cfg, out: Path) -> dict:
    import matplotlib.pyplot as plt

    d, pl = rig.design, rig.platform
    sc = "c172_approach_touchdown"
    wo = lambda: make_washout(load_washout_config(), DT)  # noqa: E731
    res = fly(sc, wo(), d, pl, effects=EffectsGenerator(cfg, DT), max_duration_s=24.0)
    ref = fly(sc, wo(), d, pl, max_duration_s=24.0)
    bump = fly(sc, wo(), d, pl, effects=EffectsGenerator(single_effect_configs(cfg, ["touchdown_bump"])["touchdown_bump"],
                                                         DT), max_duration_s=24.0)
    fdm = FlightDynamics(sc, effect_inputs=True)
    fdm.reset()
    wow = []
    while (s := fdm.step()) is not None and s.t_s <= 24.0 + 1e-9:
        wow.append(s.effects.gear_wow.copy())
    fdm.close()
    wow = np.array(wow)[:len(res.t)]
    t = res.t
    win = (t >= 17.5) & (t <= 21.0)
    pc = load_perception()
    head = np.asarray(pc.head_position_m)
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, (lab, sc_) in enumerate((("gear_wow nose", 0), ("left main", 1), ("right main", 2))):
        ax[0].step(t[win], wow[win, sc_] * (1 - 0.1 * i), where="post", label=lab)
    for j, (k, e, det, inten) in enumerate(x for x in res.effects.events if x[1] == "touchdown_bump"):
        ax[0].annotate(f"{det} {inten:.3f}", (t[k], 1.0), xytext=(t[k] + 0.05, 1.06 + 0.09 * (j % 3)), fontsize=7,
                       arrowprops={"arrowstyle": "-", "lw": 0.5})
    ax[0].set_ylim(-0.1, 1.4)
    ax[0].set_ylabel("weight on wheels")
    ax[0].legend(loc="lower right", fontsize=8)
    names = {"touchdown_bump": "touchdown bump", "runway_rumble": "runway rumble", "flap_buffet": "flap buffet"}
    for n, lab in names.items():
        e = EFFECT_NAMES.index(n)
        ax[1].plot(t[win], 1e3 * res.effects.parts[win, e, 2], label=f"{lab} z")
    ax[1].plot(t[win], 1e3 * res.effects.offset[win, 4] * head[2], "k:", label="all, pitch x 0.8 m")
    ax[1].set_ylabel("effect offset (mm)")
    ax[1].legend(fontsize=8)
    cmd, _ = simulator_motion(pl.neutral_abs + bump.effects.offset, DT, head, G)
    ach = simulator_df(bump, pl, pc, G) - simulator_df(ref, pl, pc, G)
    ax[2].plot(t[win], cmd[win, 2], label="commanded (bump alone), z at the head")
    ax[2].plot(t[win], ach[win, 2], label="achieved at the pilot (bump-only flight - no-effect flight)")
    ax[2].set_ylabel("specific force z (m/s^2)")
    ax[2].set_xlabel("t (s)")
    ax[2].legend(fontsize=8)
    fig.suptitle("c172_approach_touchdown with config/effects.yaml: one touchdown (paper platform)")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    f1 = out / "effects_touchdown.png"
    fig.savefig(f1, dpi=90)
    plt.close(fig)
    # clamp activity around the touchdown
    lim = [x for x, w in zip(res.clamp_limits, win) if w and x]
    ach_peak = float(np.max(np.abs(ach[win, 2])))
    cmd_peak = float(np.max(np.abs(cmd[win, 2])))
    return {"figure": f1, "events": [(float(t[k]), e, det, inten) for k, e, det, inten in res.effects.events],
            "cmd_peak": cmd_peak, "ach_peak": ach_peak, "clamp_limits": sorted(set(lim)),
            "clamp_events": len(lim)}


def scenario_table(rig, cfg) -> list[dict]:
    rows = []
    for sc in list_scenarios(include_jsbsim=False):
        wo = lambda: make_washout(load_washout_config(), DT)  # noqa: E731
        res = fly(sc, wo(), rig.design, rig.platform, effects=EffectsGenerator(cfg, DT))
        ref, singles = counterfactual_flights(sc, wo, rig.design, rig.platform, cfg, res)
        s, _ = summarize(res, rig.platform, rig.design, load_perception(), G)
        add_effects_summary(s, res, ref, singles, rig.platform, rig.design, load_perception(), G)
        rows.append({"scenario": sc.name, "effects": s["effects"], "perception": s["effects_perception"],
                     "violations": s["limit_violations"]})
    return rows


def stall_facts(rig, cfg) -> dict:
    """The 737 stall scenario: airspeed at the start, deceleration to the stall, and a roll buffet's effect."""
    from motioncue.flight.effect_summary import mean_nrmse

    sc = "b737_approach_stall_config"
    fdm = FlightDynamics(sc, effect_inputs=True)
    fdm.reset()
    t, vc, alpha = [], [], []
    while (s := fdm.step()) is not None:
        t.append(s.t_s)
        vc.append(s.effects.vc_mps)
        alpha.append(s.effects.alpha_rad)
    fdm.close()
    t, vc, alpha = np.array(t), np.array(vc) / 0.514444, np.degrees(alpha)
    k14 = int(np.searchsorted(t, 14.0))
    ks = int(np.argmax(alpha >= 15.0))
    wo = lambda: make_washout(load_washout_config(), DT)  # noqa: E731
    data = cfg.model_dump()
    data["stall_buffet"]["amplitude"]["roll"] = 1.0
    rolled = load_effects_config(data={k: v for k, v in data.items() if v is not None})
    ref = fly(sc, wo(), rig.design, rig.platform)
    out = {"kcas0": float(vc[0]), "t_stall": float(t[ks]), "decel_kt_s": float((vc[k14] - vc[ks]) / (t[ks] - t[k14])),
           "alpha_max": float(alpha.max())}
    pc = load_perception()
    s_ref, _ = summarize(ref, rig.platform, rig.design, pc, G)
    for name, c in (("shipped", cfg), ("roll 1.0 rad/s^2", rolled)):
        r = fly(sc, wo(), rig.design, rig.platform, effects=EffectsGenerator(c, DT))
        s_r, _ = summarize(r, rig.platform, rig.design, pc, G)
        out[name] = {ch: m["rms_error"] / m["aircraft_rms"] for ch, m in s_r["perception"].items()}
        out[name]["mean"] = mean_nrmse(s_r["perception"])
    out["without"] = {ch: m["rms_error"] / m["aircraft_rms"] for ch, m in s_ref["perception"].items()}
    out["without"]["mean"] = mean_nrmse(s_ref["perception"])
    return out


def fmt(x, f=".3f"):
    return "-" if x is None else format(x, f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", action="append", default=[], help="platform name or geometry YAML (default: paper)")
    ap.add_argument("--skip-response", action="store_true", help="skip the (slow) response table")
    a = ap.parse_args()
    t0 = time.perf_counter()
    rigs = {"paper": select_platform("paper")}
    for spec in a.platform:
        r = select_platform(spec)
        rigs[r.choice.name] = r
    cfg = load_effects_config()
    lines = ["# Motion effects: generated figures", "",
             "Generated by `tools/effects_docs.py` from `config/effects.yaml`; do not edit by hand.", ""]
    td = touchdown_figures(rigs["paper"], cfg, ROOT / "docs" / "figures")
    lines += ["## One touchdown (c172_approach_touchdown, paper platform)", "",
              f"![touchdown](figures/{td['figure'].name})", "",
              "| t (s) | effect | detail | intensity |", "| --- | --- | --- | --- |"]
    lines += [f"| {t:.3f} | {e} | {d} | {i:.4f} |" for t, e, d, i in td["events"]]
    lines += ["", f"Peak vertical specific force at the head 17.5-21 s: commanded by the bump {td['cmd_peak']:.3f} m/s^2, "
              f"achieved {td['ach_peak']:.3f} m/s^2; the clamp acted in {td['clamp_events']} FDM periods of that "
              f"window ({', '.join(td['clamp_limits']) or 'none'}).", ""]
    lines += ["## Shipped scenarios (fly's default washout, paper platform)", "",
              "summary.json `effects` (active effects) and the mean nrmse of the six perceived channels.", "",
              "| scenario | effect | active (s) | rms at the pilot (m/s^2) | peak (Hz) |", "| --- | --- | --- | --- | --- |"]
    table = scenario_table(rigs["paper"], cfg)
    for r in table:
        for n, e in r["effects"].items():
            if e["active_s"] > 0:
                lines.append(f"| {r['scenario']} | {n} | {e['active_s']:.2f} | {e['rms_accel_mps2']:.4f} | "
                             f"{fmt(e['peak_frequency_hz'], '.1f')} |")
    lines += ["", "| scenario | mean nrmse without effects | with | change | limit violations |",
              "| --- | --- | --- | --- | --- |"]
    for r in table:
        p = r["perception"]
        lines.append(f"| {r['scenario']} | {fmt(p['mean_nrmse_without_effects'], '.4f')} | {fmt(p['mean_nrmse'], '.4f')} | "
                     f"{100 * p['change_fraction']:+.2f} % | {r['violations']} |")
    sf = stall_facts(rigs["paper"], cfg)
    lines += ["", "## b737_approach_stall_config", "",
              f"{sf['kcas0']:.0f} KCAS at the start; from 14 s to alpha 15 deg (at {sf['t_stall']:.1f} s) the airspeed "
              f"falls {sf['decel_kt_s']:.2f} kt/s; largest alpha {sf['alpha_max']:.1f} deg.", "",
              "Perceived-channel nrmse without effects, with the shipped effects, and with 1 rad/s^2 of roll added to "
              "the stall buffet (why the shipped buffets have no roll):", "",
              "| channel | without | shipped | roll 1.0 rad/s^2 |", "| --- | --- | --- | --- |"]
    for ch in sf["without"]:
        lines.append(f"| {ch} | {sf['without'][ch]:.3f} | {sf['shipped'][ch]:.3f} | {sf['roll 1.0 rad/s^2'][ch]:.3f} |")
    if not a.skip_response:
        from motioncue.flight.effect_response import chain_response

        for name, rig in rigs.items():
            tau = rig.design.config.reference_shaping.jerk_time_s
            lines += ["", f"## A small heave sine through the chain: platform `{name}`", "",
                      "0.5 m/s^2 amplitude added to the target at rest; the reference shaper's jerk filter is a "
                      f"moving average over jerk_time_s = {tau} s, whose gain is |sinc(f tau)|.", "",
                      "| f (Hz) | gain | phase (deg) | abs(sinc(f tau)) |", "| --- | --- | --- | --- |"]
            for f in (2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0):
                w = 2 * np.pi * f
                r = chain_response(rig.design, rig.platform, 2, f, 0.5 / w ** 2)
                lines.append(f"| {f:.0f} | {r['gain']:.3f} | {r['phase_deg']:.1f} | {abs(np.sinc(f * tau)):.3f} |")
        for name, rig in rigs.items():
            lines += ["", f"## What arrives at the pilot: platform `{name}`", "",
                      "A sine at the effect's full-intensity amplitude (noise effects: sqrt(2) x RMS; events: the "
                      "peak) added to the target with the aircraft at rest, through clamp, shaper, controller and "
                      "plant; the fundamental of the achieved pose axis (forward kinematics) over the commanded one.", "",
                      "| effect | axis | f (Hz) | commanded | arriving | unit | gain | phase (deg) | clamp events |",
                      "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
            for r in effects_response(cfg, rig.design, rig.platform):
                lines.append(f"| {r['effect']}{'' if r['enabled'] else ' (off)'} | {r['axis']} | {r['frequency_hz']:.1f} | "
                             f"{r['commanded_accel']:.3f} | {r['arriving_accel']:.3f} | {r['unit']} | {r['gain']:.3f} | "
                             f"{r['phase_deg']:.1f} | {r['clamp_events']} |")
    lines.append("")
    (ROOT / "docs" / "effects_figures.md").write_text("\n".join(lines))
    print(f"wrote docs/effects_figures.md and {td['figure']}")


if __name__ == "__main__":
    main()
