"""How far could the MPC washout get if it knew the aircraft's future?  A non-causal bound.

The shipped MPC (cueing/washout/mpc/) is causal: over its horizon it predicts the aircraft
from the past only (``predictor``). This tool replaces that prediction by the scenario's true
future (the recorded JSBSim flight, averaged over each horizon step exactly as the plan's
zero-order hold sees it) and flies the same chain (clamp, 1 kHz controller, plant) and the same
scoring as ``motioncue evaluate``. Everything else (cost, weights, constraints, solver) stays
as configured. It is an analysis, never a washout: a live simulator does not know the future.

What it bounds: what better prediction alone can buy with these costs and constraints. If even
the oracle misses a target on a scenario, no causal predictor with them reaches it there.

    PYTHONPATH=src python3 tools/mpc_bound.py [--platform full-size] [--workers 2]

writes docs/figures/mpc_bound.md (docs/cueing.md quotes it).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

#: weight and limit variants flown with the oracle besides the shipped file (KEY=VALUE as ``--set``)
VARIANTS = (
    (),
    ("weights.perceived.rate_pitch=10",),
    ("weights.perceived.rate_pitch=100",),
    ("weights.perceived.rate_pitch=15", "limits.tilt_rate_deg_s=1.0"),
    ("weights.perceived.rate_pitch=15", "limits.tilt_rate_deg_s=1.0", "weights.perceived.specific_force_x=3"),
    ("weights.perceived.rate_pitch=50", "weights.position.x=20", "weights.position.pitch=2"),
    ("limits.tilt_rate_deg_s=4",),
    ("horizon_s=4.0", "step_s=0.2"),
    ("weights.perceived.specific_force_z=10",),
    ("weights.adaptive.enabled=true", "weights.adaptive.floor=0.5", "weights.adaptive.exponent=1.0"),
)


def _oracle(w, motion) -> None:
    """Replace ``w``'s causal prediction by the recorded future (per horizon step: the mean input; the
    MPC's own known-future predictor, which the offline optimum uses too)."""
    w.reset()
    U = np.array([w._inputs(s.f_pilot_body_mps2, s.omega_body_rad_s).copy() for s in motion.states])
    w.reset()
    w._predict_aircraft = lambda u_ac: w._known_ahead(U, 0)     # an instance attribute: survives fly()'s reset()


def _fly(job):
    platform, washout, overrides, scenario, motion, oracle = job
    from motioncue.cueing.perception import load_perception
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.evaluate import channel_metrics, mean_nrmse
    from motioncue.flight.inprocess import fly, summarize
    from motioncue.flight.selection import select_platform

    rig = select_platform(platform)
    cfg = load_washout_config(washout, overrides=tuple(overrides))
    w = make_washout(cfg, motion.dt_s, rig.platform)
    if oracle:
        _oracle(w, motion)
    res = fly(motion, w, rig.design, rig.platform, **rig.fly_kwargs())
    summary, _ = summarize(res, rig.platform, rig.design, load_perception(rig.perception_path), cfg.g_mps2)
    ch = channel_metrics(summary["perception"])
    return {"scenario": scenario, "mean": mean_nrmse(ch), "violations": int(summary["limit_violations"]),
            "false": sum(c["false_cue_fraction"] for c in ch.values()),
            "channels": {k: c["nrmse"] for k, c in ch.items()}}


def _record(job):
    """A scenario's flight, with the look-ahead forecasts the MPC file asks for (its causal column)."""
    from motioncue.cueing.fdm import RecordedFlight, resolve_scenario
    from motioncue.cueing.lookahead import Lookahead
    from motioncue.cueing.washout import load_washout_config

    name, mpc, dt_s = job
    spec = load_washout_config(mpc).lookahead_spec(dt_s)
    return RecordedFlight.record(resolve_scenario(name), lookahead=None if spec is None else Lookahead(*spec))


def _fmt(x):
    return "-" if x is None else f"{x:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--platform", default="full-size")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "mpc_bound.md"))
    a = ap.parse_args(argv)
    from motioncue.cueing.fdm import list_scenarios
    from motioncue.flight.selection import profile_washout_path, select_platform

    prof = ROOT / "config" / "platforms" / a.platform
    mpc = prof / "mpc.yaml" if (prof / "mpc.yaml").exists() else ROOT / "config" / "washout" / "mpc.yaml"
    classical = profile_washout_path(a.platform)
    select_platform(a.platform)
    names = [s.name for s in list_scenarios(include_jsbsim=False)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as pool:
        from motioncue.cueing import FDM_DT_S

        motions = dict(zip(names, pool.map(_record, [(n, str(mpc), FDM_DT_S) for n in names])))
        jobs = [(a.platform, str(classical), (), n, motions[n], False) for n in names]
        jobs += [(a.platform, str(mpc), (), n, motions[n], False) for n in names]
        jobs += [(a.platform, str(mpc), v, n, motions[n], True) for v in VARIANTS for n in names]
        out = list(pool.map(_fly, jobs))
    wall = time.perf_counter() - t0
    k = len(names)
    cls, causal, orc = out[:k], out[k:2 * k], out[2 * k:]
    rel = lambda p: str(Path(p).resolve().relative_to(ROOT))        # noqa: E731
    lines = ["# A non-causal bound on the MPC washout (issue 15)", "",
             "Generated by `PYTHONPATH=src python3 tools/mpc_bound.py"
             f"{'' if a.platform == 'full-size' else ' --platform ' + a.platform}`; do not edit.", "",
             f"Platform `{a.platform}`; classical: `{rel(classical)}`; MPC: `{rel(mpc)}`. The oracle rows fly the "
             "same MPC with its prediction replaced by the scenario's true future (tools/mpc_bound.py), "
             "with the shipped weights and with the variants listed; mean NRMSE as `motioncue evaluate` "
             f"scores it. {len(out)} flights in {wall:.0f} s on {a.workers} worker(s).", "",
             "| scenario | classical | target (0.75 x classical) | MPC (causal, shipped) | oracle, shipped weights "
             "| best oracle (variant) | target reached by the best oracle |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for i, n in enumerate(names):
        runs = [orc[j * k + i] for j in range(len(VARIANTS))]
        best = min(range(len(runs)), key=lambda j: runs[j]["mean"] if runs[j]["violations"] == 0 else 9.0)
        tgt = 0.75 * cls[i]["mean"]
        lines.append(f"| {n} | {cls[i]['mean']:.3f} | {tgt:.3f} | {causal[i]['mean']:.3f} | {runs[0]['mean']:.3f} "
                     f"| {runs[best]['mean']:.3f} ({best}) | {'yes' if runs[best]['mean'] <= tgt else 'no'} |")
    lines += ["", "Oracle variants (KEY=VALUE over the MPC file) and their mean NRMSE, false cues (sum over channels), "
              "violations, per scenario:", "",
              "| # | variant | " + " | ".join(names) + " |", "| --- | --- | " + " | ".join("---" for _ in names) + " |"]
    for j, v in enumerate(VARIANTS):
        cells = [f"{orc[j * k + i]['mean']:.3f} / {orc[j * k + i]['false']:.2f} / {orc[j * k + i]['violations']}"
                 for i in range(k)]
        lines.append(f"| {j} | {' '.join(v) or 'shipped'} | " + " | ".join(cells) + " |")
    lines += ["", "Oracle per channel (nrmse f_x, f_y, f_z, roll, pitch, yaw) per variant:", "",
              "| # | " + " | ".join(names) + " |", "| --- | " + " | ".join("---" for _ in names) + " |"]
    for j in range(len(VARIANTS)):
        lines.append(f"| {j} | " + " | ".join(" ".join(_fmt(x) for x in orc[j * k + i]["channels"].values())
                                              for i in range(k)) + " |")
    fp = [(orc[j * k]["channels"]["specific_force_x"], orc[j * k]["channels"]["rate_pitch"]) for j in range(len(VARIANTS))]
    if all(a is not None and b is not None for a, b in fp):
        lines += ["", f"{names[0]}, oracle: surge {min(a for a, _ in fp):.2f} to {max(a for a, _ in fp):.2f}, "
                  f"pitch {min(b for _, b in fp):.2f} to {max(b for _, b in fp):.2f}; their sum at least "
                  f"{min(a + b for a, b in fp):.2f} over the variants."]
    lines += ["", "Per channel (nrmse), shipped weights: classical / MPC causal / MPC oracle:", "",
              "| scenario | f_x | f_y | f_z | roll | pitch | yaw |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for i, n in enumerate(names):
        chs = cls[i]["channels"].keys()
        lines.append(f"| {n} | " + " | ".join(
            f"{_fmt(cls[i]['channels'][c])} / {_fmt(causal[i]['channels'][c])} / {_fmt(orc[i]['channels'][c])}"
            for c in chs) + " |")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
