"""The cheap generated blocks of the docs: what each computes (tools/docs.py runs them).

Each function takes a :class:`Context` and returns one block's Markdown, the text between
``<!-- BEGIN generated:NAME -->`` and ``<!-- END generated:NAME -->`` of its doc; the registry
``tools/docs.py: BLOCKS`` says which doc and which name. ``tools/docs.py --write`` puts them in,
``--check`` (and ``tests/test_docs_generated.py``) fails when a doc differs from what the code computes.
Figures are printed to a few significant digits; residuals at rounding level are printed
as bounds (``< 1e-12 m``) so that the text does not depend on the machine's last bits.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from functools import cached_property
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from motioncue.control.controller import Design, design  # noqa: E402
from motioncue.stewart.geometry import Platform  # noqa: E402

D2R = math.pi / 180.0


def bound(x: float, floor: float = 1e-12, unit: str = "m") -> str:
    """A residual as a bound: ``< 1e-N unit`` (``< floor`` at rounding level), or 3 digits when large."""
    x = abs(float(x))
    if x < floor:
        return f"< {floor:.0e} {unit}".replace("e-0", "e-")
    if x >= 1e-3:
        return f"{x * 1e3:.3g} mm" if unit == "m" else f"{x:.3g} {unit}"
    n = math.floor(math.log10(x))
    return f"< 1e{n + 1} {unit}"


class Context:
    """The shipped rig and the computations the blocks share (each computed once)."""

    def __init__(self, d: Design | None = None, pl: Platform | None = None):
        self._given = (d, pl)

    @cached_property
    def _rig(self) -> tuple[Design, Platform]:
        d, pl = self._given
        if d is None or pl is None:      # loaded only when a block asks (a block of the schema needs no rig)
            from motioncue.rig import load_rig

            r = load_rig()
            d, pl = r.design, r.platform
        return d, pl

    @property
    def d(self) -> Design:
        """The shipped (paper) controller design."""
        return self._rig[0]

    @property
    def pl(self) -> Platform:
        """The shipped (paper) platform."""
        return self._rig[1]

    @cached_property
    def paper_runs(self) -> list[dict]:
        """The six runs of ``motioncue paper`` (each experiment in both modes), default configuration."""
        from motioncue.flight.paper import EXPERIMENTS, run_experiment

        return [run_experiment(e, m, self.d, self.pl) for e in EXPERIMENTS for m in ("paper", "saturated")]

    @cached_property
    def mismatch_runs(self) -> dict[str, list[dict]]:
        """The same six runs on each plant mismatch of issue 12 and on all three together."""
        from motioncue.control.plant import PlantError
        from motioncue.flight.paper import EXPERIMENTS, run_experiment

        cases = {"bias_v_leg1=0.5": PlantError(bias_v=(0.5, 0, 0, 0, 0, 0)), "b_scale=0.9": PlantError(b_scale=0.9),
                 "stiffness_scale=1.1": PlantError(stiffness_scale=1.1),
                 "all three": PlantError(0.9, 1.1, (0.5, 0, 0, 0, 0, 0))}
        return {k: [run_experiment(x, m, self.d, self.pl, plant_error=e) for x in EXPERIMENTS
                    for m in ("paper", "saturated")] for k, e in cases.items()}

    def hold_of_pose(self, pose_offset) -> float:
        """Static hold voltage (V) of a pose offset from neutral (m, rad)."""
        return float(self.pl.hold_voltages((self.pl.neutral_abs + np.asarray(pose_offset, float))[None])[0])


# ---------------------------------------------------------------- docs/paper.md
def paper_results(c: Context) -> str:
    """docs/paper.md: the results table of the six runs."""
    rows = ["| experiment | mode | start | final error vs IK | vs commanded target | settling (2 %) | peak voltage |"
            " governed |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in c.paper_runs:
        st = "-" if not math.isfinite(r["settling_time_s"]) else f"{r['settling_time_s']:.2f} s"
        gov = "-" if r["governed_fraction"] == 1.0 else f"{r['governed_fraction']:.1%} of the pose"
        rows.append(f"| {r['name']} | {r['mode']} | {r['start']} | {bound(r['max_abs_final_error_m'])} | "
                    f"{bound(r['max_abs_final_error_vs_commanded_m'])} | {st} | {r['peak_voltage_v']:.2f} V | {gov} |")
    return "\n".join(rows) + "\n"


def paper_exp3(c: Context) -> str:
    """docs/paper.md: why experiment 3 is governed (hold voltages, the geometry search)."""
    from motioncue.flight.paper import EXPERIMENTS

    e3 = EXPERIMENTS[2]
    off = np.asarray(e3.pose_abs) - c.pl.neutral_abs
    hold = c.hold_of_pose(off)
    yaw = c.hold_of_pose([0, 0, 0, 0, 0, 30 * D2R])
    r = next(x for x in c.paper_runs if x["name"] == e3.name and x["mode"] == "saturated")
    best = _best_geometry_hold(c)
    return (f"Experiment 3 cannot be done at ±{c.d.config.voltage_limit_v:g} V on this model: holding that pose "
            f"statically needs {hold:.1f} V (yaw 30 deg alone needs {yaw:.1f} V; `docs/model-units.md`). "
            f"Other geometries do not rescue it: over base and platform radii 0.2-0.5 m and joint-pair angles "
            f"5-25 deg (neutral at dz = 300 mm), the smallest static hold voltage of the pose is {best:.1f} V. "
            f"The saturated run therefore governs the target to the largest holdable fraction of the pose "
            f"({r['governed_fraction']:.1%}), converges there ({bound(r['max_abs_final_error_vs_commanded_m'])} "
            f"from the governed target) and never exceeds {r['peak_voltage_v']:.2f} V. The paper's own "
            f"simulation was linear and unsaturated, which is what the `paper` mode reproduces "
            f"({next(x for x in c.paper_runs if x['name'] == e3.name and x['mode'] == 'paper')['peak_voltage_v']:.1f} V "
            f"peak).\n")


def _best_geometry_hold(c: Context) -> float:
    from motioncue.flight.paper import EXPERIMENTS
    from motioncue.stewart.kinematics import Joints, joints

    G = c.pl.hold_gain
    pose = np.asarray(EXPERIMENTS[2].pose_abs)[None]
    neutral = np.array([[0.0, 0.0, 0.3, 0.0, 0.0, 0.0]])
    best = math.inf
    for rf in (0.2, 0.3, 0.4, 0.5):
        for rm in (0.2, 0.3, 0.4, 0.5):
            for lf in (5, 10, 15, 20, 25):
                for lm in (5, 10, 15, 20, 25):
                    J = Joints(*joints(rf, rm, lf * D2R, lm * D2R))
                    dL = J.lengths(pose)[0] - J.lengths(neutral)[0]
                    best = min(best, float(np.abs(G @ dL).max()))
    return best


def paper_mismatch(c: Context) -> str:
    """docs/paper.md: final errors on the mismatched plants, and what the former integral left."""
    from motioncue.control import analysis as an

    rows = ["| `--plant-error` | largest final error vs the commanded target (6 runs) | steady error with the "
            "integral on the estimate |", "| --- | --- | --- |"]
    L = an.observer_gain(c.d)
    cases = {"bias_v_leg1=0.5": (1.0, 1.0, [0.5, 0, 0, 0, 0, 0]), "b_scale=0.9": (0.9, 1.0, [0.0] * 6),
             "stiffness_scale=1.1": (1.0, 1.1, [0.0] * 6), "all three": (0.9, 1.1, [0.5, 0, 0, 0, 0, 0])}
    r = np.array([3e-3, -2e-3, 1e-3, 2e-3, -1e-3, 0.0])
    for k, runs in c.mismatch_runs.items():
        worst = max(x["max_abs_final_error_vs_commanded_m"] for x in runs)
        bs, ks, bias = cases[k]
        M, b = an.loop_map(c.d, L, *an.plant_matrices(c.d, bs, ks), r, np.array(bias), integral="estimate")
        old = float(np.abs(r - c.d.model.E @ an.steady_state(M, b)[:12]).max())
        rows.append(f"| `{k}` | {bound(worst)} | {old * 1e3:.3f} mm |")
    return ("\n".join(rows) + "\n\nThe last column is the former structure (integral on the Kalman estimate), "
            "from the steady state of the linear loop (`control.analysis`, integral=\"estimate\") at a target a "
            "few millimetres from neutral.\n")


# ---------------------------------------------------------------- docs/model-units.md
def model_b(c: Context) -> str:
    """docs/model-units.md: B's largest entry read in mm and in metres."""
    b = float(np.abs(c.d.model.B).max()) / c.d.model.length_scale_to_m    # file units (mm/s^2 per volt)
    v = c.d.config.voltage_limit_v
    return (f"- B's acceleration rows reach {b:.1f} length-units/s^2 per volt. In mm that is {b * 1e-3:.4f} m/s^2 "
            f"per volt (about {b * 1e-3 * v:.2f} m/s^2 at {v:g} V on one entry); in metres it would be "
            f"{b * v:.0f} m/s^2 at {v:g} V, absurd for a ball-screw actuator of a laboratory platform.\n")


def model_hold(c: Context) -> str:
    """docs/model-units.md: static hold voltages of single-axis offsets."""
    rows = ["| pose offset held | peak static voltage |", "| --- | --- |"]
    for name, off in (("heave 100 mm", [0, 0, 0.1, 0, 0, 0]), ("surge 10 mm", [0.01, 0, 0, 0, 0, 0]),
                      ("sway 10 mm", [0, 0.01, 0, 0, 0, 0]), ("roll 1 deg", [0, 0, 0, D2R, 0, 0]),
                      ("pitch 1 deg", [0, 0, 0, 0, D2R, 0]), ("yaw 1 deg", [0, 0, 0, 0, 0, D2R])):
        rows.append(f"| {name} | {c.hold_of_pose(off):.2f} V |")
    return "\n".join(rows) + "\n"


def model_accel(c: Context) -> str:
    """docs/model-units.md: the acceleration box of the voltage limit, experiment 3's hold voltage."""
    from motioncue.flight.paper import EXPERIMENTS

    v = c.d.config.voltage_limit_v
    a_box = v / float(np.abs(c.pl.accel_voltage_map).sum(axis=1).max())
    hold3 = c.hold_of_pose(np.asarray(EXPERIMENTS[2].pose_abs) - c.pl.neutral_abs)
    return (f"and any leg-acceleration vector with |a_i| <= {a_box * 1e3:.1f} mm/s^2 can be produced with ±{v:g} V "
            f"(`{v:g} / ||(P B6)^-1||_inf`). Heave is nearly free, horizontal translation and yaw are "
            f"expensive. This is why motioncue treats the static hold voltage as a workspace limit "
            f"(`hold_voltage` in the clamp) and why the third paper experiment cannot be held at ±{v:g} V "
            f"(it needs {hold3:.1f} V statically; `docs/paper.md`).\n")


# ---------------------------------------------------------------- docs/controller.md
def _peaks(d: Design) -> list[float]:
    return [float(np.abs(d.step_response(k, 1e-3, 4.0)[1]).max()) for k in range(d.q)]


def controller_design(c: Context) -> str:
    """docs/controller.md: the default design's figures (cond(V), coupling, V per mm, robustness)."""
    rep = c.d.report()
    p = rep["peak_voltage_per_mm_step_v"]
    rb = rep["robustness"]
    cp = "below 1e-9 of the step" if rep["leg_coupling"] < 1e-9 else f"{rep['leg_coupling']:.2g} of the step"
    return (f"Default design: cond(V) = {rep['cond_V']:.2g}, coupling {cp}, "
            f"{min(p):.2f}-{max(p):.2f} V per mm step; stable for B x [{rb['b_scale'][0]:.2f}, "
            f"{rb['b_scale'][1]:.2f}] and stiffness x [{rb['stiffness_scale'][0]:.2f}, "
            f"{rb['stiffness_scale'][1]:.2f}].\n")


POLE_FACTORS = (0.5, 0.75, 1.0, 1.5, 2.0)


def controller_poles(c: Context) -> str:
    """docs/controller.md: the pole-choice table (feedback voltage, headroom, noise, robustness)."""
    from motioncue.control import analysis as an
    from motioncue.control.loop import ControlLoop

    base = np.array(c.d.config.poles_per_output_rad_s)
    v = c.d.config.voltage_limit_v
    headroom = v * (1.0 - c.pl.cfg.hold_voltage_fraction - c.pl.cfg.accel_voltage_fraction)
    rows = [f"| poles per leg (rad/s) | feedback V per mm of error | error that uses the {headroom:.1f} V headroom | "
            "voltage noise (0.1 mm sensor noise, RMS) | stable B scaling | stable stiffness scaling |",
            "| --- | --- | --- | --- | --- | --- |"]
    for f in POLE_FACTORS:
        poles = [float(x) for x in base * f]
        d = design(c.d.model, c.d.config.model_copy(update={"poles_per_output_rad_s": poles}))
        pk = _peaks(d)
        rb = an.robustness(d)
        loop = ControlLoop(d, c.pl, sensor_noise_m=1e-4)
        loop.reset(c.pl.neutral_lengths_m)
        U = np.array([loop.step(c.pl.neutral_lengths_m).copy() for _ in range(4000)])
        noise = float(U[1000:].std(axis=0).max())
        top = f"{rb['stiffness_scale'][1]:.2f}" if rb["stiffness_scale"][1] < an.STIFFNESS_SCALE_SEARCH[1] else \
            f">= {an.STIFFNESS_SCALE_SEARCH[1]:g}"
        mark = " (default)" if f == 1.0 else ""
        rows.append(f"| {', '.join(f'{p:g}' for p in poles)}{mark} | {min(pk):.2f}-{max(pk):.2f} V | "
                    f"{headroom / max(pk):.2f} mm | {noise:.2f} V | [{rb['b_scale'][0]:.2f}, {rb['b_scale'][1]:.2f}] | "
                    f"[{rb['stiffness_scale'][0]:.2f}, {top}] |")
    unstable = float(np.max(np.linalg.eigvals(c.d.model.A).real))
    return "\n".join(rows) + f"\n\nThe plant's fastest unstable open-loop pole is +{unstable:.2f} rad/s.\n"


def controller_antiwindup(c: Context) -> str:
    """docs/controller.md: the anti-windup table (20 mm single-leg step, true state, no shaping)."""
    from motioncue.control.controller import TrackingController
    from motioncue.control.plant import SimulatedPlant

    rows = ["| anti_windup.method | result |", "| --- | --- |"]
    for method, label in (("none", "`none`"), ("clamp", "`clamp` (conditional integration)"),
                          ("backcalc", "`backcalc` (per-channel clip + back-calculation)"),
                          ("direction_backcalc", "`direction_backcalc` (default: `u * min(1, Vmax / max|u_i|)` + "
                                                 "back-calculation, `tracking_time_s` 0.05)")):
        d = design(c.d.model, c.d.config.model_copy(update={"anti_windup": c.d.config.anti_windup.model_copy(
            update={"method": method})}))
        plant = SimulatedPlant(d.Phi, d.Gam, d.model.H, d.model.E, np.zeros(6))
        ctrl = TrackingController(d)
        r = np.zeros(6)
        r[2] = 0.020
        peak, ok = -np.inf, True
        for _ in range(int(8.0 / d.T)):
            plant.step(ctrl.step(r, plant.x))
            peak = max(peak, float(plant.leg_lengths_m[2]))
            if not np.all(np.isfinite(plant.x)) or np.max(np.abs(plant.x)) > 1.0:
                ok = False
                break
        if ok and abs(plant.leg_lengths_m[2] - 0.020) < 1e-4:
            rows.append(f"| {label} | converges, {100 * (peak - 0.020) / 0.020:.1f} % overshoot |")
        else:
            rows.append(f"| {label} | diverges (the leg runs away) |")
    return "\n".join(rows) + "\n"


def controller_shaper(c: Context) -> str:
    """docs/controller.md: the shaper's figures (accelerations by direction, jerk bound, lag)."""
    from motioncue.control.loop import make_shaper

    sh = make_shaper(c.pl, c.d.T, c.pl.neutral_lengths_m, jerk_time_s=c.d.config.reference_shaping.jerk_time_s)
    N, B = sh.n_jerk, sh.vbudget
    heave = sh.accel_along(np.ones(6))
    leg = sh.accel_along(np.eye(6)[0])
    box = B / float(np.abs(c.pl.accel_voltage_map).sum(axis=1).max())
    return (f"With the defaults: acceleration budget {B:.1f} V; a heave move may accelerate at {heave:.3f} m/s^2, "
            f"leg 1 alone at {leg * 1e3:.1f} mm/s^2, and a per-leg box that fits the budget in every direction "
            f"(what a per-axis limit such as ruckig's would have to use) is {box * 1e3:.2f} mm/s^2, "
            f"{heave / box:.0f} times less than heave. Jerk filter {N} periods ({N * c.d.T * 1e3:.0f} ms): the "
            f"acceleration voltage changes by at most {2 * B / N:.3f} V per period, and 120 Hz is "
            f"{'an exact null' if abs(120.0 * N * c.d.T - round(120.0 * N * c.d.T)) < 1e-9 else 'not a null'} "
            f"of the window. The references lag 120 Hz targets by about "
            f"{(1 / 120.0 + 0.5 * N * c.d.T) * 1e3:.0f} ms (one sample interval of interpolation plus half the "
            f"window).\n")


def controller_safe_refs(c: Context) -> str:
    """docs/controller.md: shaped moves beyond the safe set, by direction."""
    from motioncue.control.loop import ControlLoop

    pl = c.pl
    G = pl.hold_gain
    pitch = pl.joints.lengths((pl.neutral_abs + np.array([0, 0, 0, 0, D2R, 0]))[None])[0] - pl.neutral_lengths_m
    rows = ["| direction | static hold | largest deviation in the safe set | shaped move to twice that, from neutral |",
            "| --- | --- | --- | --- |"]
    for name, e in (("one leg alone", np.eye(6)[0]), ("all legs (heave)", np.ones(6)),
                    ("pitch pattern", pitch / np.abs(pitch).max())):
        loop = ControlLoop(c.d, pl, sensor_noise_m=0.0)
        sh = loop.shaper
        lo, hi = sh.bounds
        v_per_m = float(np.abs(G @ e).max())
        lim = min(pl.hold_voltage_limit_v / v_per_m, hi / max(float(e.max()), 1e-300),
                  -lo / max(float(-e.min()), 1e-300))
        goal = sh.project(2 * lim * e, np.empty(6)).copy()      # where the shaper takes a target beyond it
        loop.reset(pl.neutral_lengths_m)
        peak = 0.0
        for _ in range(int(12.0 / c.d.T)):
            peak = max(peak, float(np.abs(loop.step(pl.neutral_lengths_m + 2 * lim * e)).max()))
        err = float(np.abs(loop.plant.leg_lengths_m - pl.neutral_lengths_m - goal).max())
        hold = float(np.abs(G @ goal).max())
        rows.append(f"| {name} | {v_per_m * 1e-3:.4f} V/mm | {lim * 1e3:.0f} mm | held at the safe set's edge "
                    f"(hold {hold:.2f} V, {bound(err)} from it), peak {peak:.1f} V |")
    return "\n".join(rows) + "\n"


#: the flights of the hold-guard table: the four shipped before the scenario library (issue 29). Each is
#: flown twice per check; all 23 shipped ones would make the docs check fly 46 flights (about 4 min here)
HOLD_GUARD_SCENARIOS = ("b737_approach_stall_config", "b737_turn_turbulence", "c172_approach_touchdown", "c172_takeoff")


def controller_hold_guard(c: Context) -> str:
    """docs/controller.md: what each ``hold_guard`` costs in flight (pitch cue, the references' hold voltage),
    on :data:`HOLD_GUARD_SCENARIOS` (each must still be shipped)."""
    from motioncue.cueing.fdm import list_scenarios
    from motioncue.cueing.perception import load_perception
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.inprocess import fly, summarize

    wcfg = load_washout_config(None)
    rows = ["| scenario | hold_guard | pitch-rate cue: RMS error (rad/s) | false-cue fraction | largest hold voltage of the "
            "references |", "| --- | --- | --- | --- | --- |"]
    shipped = {s.name for s in list_scenarios(include_jsbsim=False)}
    missing = sorted(set(HOLD_GUARD_SCENARIOS) - shipped)
    if missing:
        raise ValueError(f"docs/controller.md hold-guard table: scenario(s) {', '.join(missing)} no longer shipped "
                         "(tools/doc_blocks.py HOLD_GUARD_SCENARIOS)")
    for name in sorted(HOLD_GUARD_SCENARIOS):
        for mode in ("references", "targets"):
            cfg = c.d.config.model_copy(update={"reference_shaping": c.d.config.reference_shaping.model_copy(
                update={"hold_guard": mode})})
            d = dataclasses.replace(c.d, config=cfg)      # the same gains; only the shaper's guard differs
            res = fly(name, make_washout(wcfg, 1 / 120), d, c.pl)
            sm, _ = summarize(res, c.pl, d, load_perception(), wcfg.g_mps2)
            p = sm["perception"]["rate_pitch"]
            hold = float(np.abs((res.r_ctrl - c.pl.neutral_lengths_m) @ c.pl.hold_gain.T).max())
            rows.append(f"| {name} | {mode} | {p['rms_error']:.4f} | {p['false_cue_fraction']:.3f} | {hold:.2f} V |")
    return "\n".join(rows) + "\n"


def scenario_library(c: Context) -> str:
    """docs/scenarios.md: the shipped scenarios, one line each (name, aircraft, duration, description)."""
    from motioncue.cueing.fdm import list_scenarios

    rows = ["| scenario | aircraft | duration | what it flies |", "| --- | --- | --- | --- |"]
    for s in list_scenarios(include_jsbsim=False):
        rows.append(f"| `{s.name}` | {s.aircraft} | {s.duration_s:.0f} s | {s.description} |")
    return "\n".join(rows) + "\n"


#: the saved bench run docs/performance.md shows (``motioncue bench --runs 3 --json``)
BENCH_LAST = ROOT / "docs" / "figures" / "bench" / "last.json"


def bench_last(c: Context, path: Path | None = None) -> str:
    """docs/performance.md: issue 28's figures of the saved bench run, each against its target."""
    import json

    r = json.loads((path or BENCH_LAST).read_text())

    def get(key):
        v = r
        for part in key.split("."):
            if not isinstance(v, dict) or part not in v:
                return None
            v = v[part]
        return v

    def fmt(v, unit):
        if v is None:
            return "-"
        return {"x": f"{v:.2f}", "ms": f"{v / 1000:.2f} ms", "s": f"{v:.2f} s", "%": f"{100 * v:.0f} %",
                "n": f"{v:.0f}"}[unit]

    rows = [  # (figure, key(s), unit, target text, target test or None)
        ("`pipeline_vs_jsbsim`", ["pipeline_vs_jsbsim"], "x", ">= 0.5", lambda v: v[0] >= 0.5),
        ("`chain_latency_us` p50 / p99", ["chain_latency_us.p50", "chain_latency_us.p99"], "ms",
         "<= 2.0 / 4.0 ms", lambda v: v[0] <= 2000 and v[1] <= 4000),
        ("`pacing_delay_us` (the one deliberate delay, named)", ["pacing_delay_us"], "ms", "named", None),
        ("`chain_latency_less_pacing_us` p50 / p99", ["chain_latency_less_pacing_us.p50",
                                                       "chain_latency_less_pacing_us.p99"], "ms",
         "<= 2.0 / 4.0 ms", lambda v: v[0] <= 2000 and v[1] <= 4000),
        ("`zenoh_hop_latency_us` (1 kHz) p50 / p99", ["zenoh_hop_latency_us.p50", "zenoh_hop_latency_us.p99"],
         "ms", "-", None),
        ("`zenoh_hop_latency_120hz_us` p50 / p99", ["zenoh_hop_latency_120hz_us.p50",
                                                     "zenoh_hop_latency_120hz_us.p99"], "ms", "-", None),
        ("`washout_stage_added_us` p50 (its hop less a 120 Hz hop in and out)", ["washout_stage_added_us.p50"],
         "ms", "<= its step", None),
    ]
    for rig in ("paper", "full-size"):
        k = f"mpc_solve_by_rig_us.{rig}"
        period = get(f"{k}.period_us")
        rows.append((f"MPC ({rig}, time-bounded) solve p99, of the {fmt(period, 'ms')} period", [f"{k}.p99"], "ms",
                     "<= 25 % of it", (lambda v, period=period: v[0] <= 0.25 * period) if period else None))
        rows.append((f"MPC ({rig}) longest solve", [f"{k}.max"], "ms", "< one period",
                     (lambda v, period=period: v[0] < period) if period else None))
        rows.append((f"MPC ({rig}) solves / stopped at the budget / braked for", [f"{k}.solves", f"{k}.timeouts",
                                                                                 f"{k}.failures"], "n", "counted",
                     None))
        if get(f"{k}.forecast_us.p50") is not None:       # a look-ahead MPC (the full-size profile's)
            rows.append((f"MPC ({rig}) look-ahead forecast (the fdm stage, per solve) p50 / p99 / max",
                         [f"{k}.forecast_us.p50", f"{k}.forecast_us.p99", f"{k}.forecast_us.max"], "ms", "said", None))
    rows += [
        ("`startup_time_s`: `up` launch to ENGAGED (full-size, the raise included)", ["startup_time_s.to_engaged"],
         "s", "<= 4 s", lambda v: v[0] <= 4.0),
        ("... of which the physical raise", ["startup_time_s.raise"], "s", "said", None),
        ("... every process stopped after the park", ["startup_time_s.after_park"], "s", "<= 2 s",
         lambda v: v[0] <= 2.0),
    ]
    out = [f"Saved run: `{(path or BENCH_LAST).name}`, the median of {r.get('runs', 1)} run(s) of "
           f"`motioncue bench --runs {r.get('runs', 1)} --json` on {r.get('machine', {}).get('cpus', '?')} CPUs "
           f"(Python {r.get('machine', {}).get('python', '?')}), platform {r.get('platform')}.", "",
           "| figure | measured | target | met |", "| --- | --- | --- | --- |"]
    for name, keys, unit, target, ok in rows:
        vals = [get(k) for k in keys]
        shown = " / ".join(fmt(v, unit) for v in vals)
        met = "-" if ok is None or any(v is None for v in vals) else ("yes" if ok(vals) else "**no**")
        out.append(f"| {name} | {shown} | {target} | {met} |")
    return "\n".join(out) + "\n"




# ---------------------------------------------------------------- docs/washout.md
def washout_keys(c: Context) -> str:
    """docs/washout.md: every key of a classical washout file (unit, range, default, meaning), from the schema."""
    from motioncue.config import describe, markdown_table
    from motioncue.cueing.washout.classical import ClassicalConfig

    return ("Generated from the schema (`cueing/washout/classical.py`) by `tools/docs.py`; "
            "`motioncue config explain washout` prints the same. The defaults are those of "
            "`config/washout/classical.yaml`.\n\n" + markdown_table(describe(ClassicalConfig, ClassicalConfig())))


# ---------------------------------------------------------------- the cheap parts of the slow generators
def platforms_model(c: Context) -> str:
    """docs/platforms.md: the model section (data sheet, modes, the paper model) of tools/platforms_doc.py."""
    import platforms_doc

    reps = platforms_doc.model_reports()
    return "\n".join(platforms_doc.model_section(reps["full-size"], reps["paper"]))


def cueing_numbers(c: Context) -> str:
    """docs/figures/cueing_numbers.md: the tables of tools/cueing_figures.py, from the saved evaluation.json and
    omct.json files (what ``tools/cueing_figures.py --tables-only`` writes, without redrawing the figures)."""
    import cueing_figures

    return cueing_figures.numbers_body(*cueing_figures.load_saved())


def _optimum_table(evaluation: str, classical_from: str | None = None) -> str:
    import optimum_table

    return optimum_table.render(ROOT / evaluation, None if classical_from is None else ROOT / classical_from)


def paper_optimal_23(c: Context) -> str:
    """docs/figures/sweeps/paper_optimal_23.md: the paper rig's MPC and optimum on every shipped flight (issue 26)."""
    return _optimum_table("docs/figures/sweeps/paper_optimal_23/evaluation.json",
                          "docs/figures/evaluate/paper/evaluation.json")


def full_size_optimal_23(c: Context) -> str:
    """docs/figures/sweeps/full-size_optimal_23.md: the full-size washouts and optimum on every shipped flight."""
    return _optimum_table("docs/figures/sweeps/full-size_optimal_23/evaluation.json")


def full_size_lookahead(c: Context) -> str:
    """docs/figures/sweeps/full-size_lookahead.md: the MPC's look-ahead against its split predictor (issue 26)."""
    import lookahead_sweep

    return lookahead_sweep.table("full-size")


def paper_lookahead(c: Context) -> str:
    """docs/figures/sweeps/paper_lookahead.md: the paper rig's MPC look-ahead against its split predictor."""
    import lookahead_sweep

    return lookahead_sweep.table("paper")
