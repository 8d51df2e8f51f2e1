#!/usr/bin/env python3
"""Regenerate docs/platforms.md: every number in it comes from here (the code, the profiles' files).

    PYTHONPATH=src python3 tools/platforms_doc.py [--zenoh] [--out docs/platforms.md]

Loads both shipped profiles, builds the full-size model from its physical description, reports
what each model can do (control/authority.py), compares the full-size figures with the data
sheet (shared/reference/platforms.md), studies the full-size pole choice, flies every shipped
scenario on both profiles in-process (each with its profile's washout and perception), and with
``--zenoh`` flies them on full-size in lockstep over zenoh too (loopback, a free port). Takes a
few minutes (about ten with --zenoh on two cores).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from motioncue.control.authority import AXES, model_report  # noqa: E402
from motioncue.control.controller import design  # noqa: E402
from motioncue.cueing.fdm import list_scenarios  # noqa: E402
from motioncue.cueing.perception import load_perception  # noqa: E402
from motioncue.cueing.washout import load_washout_config, make_washout  # noqa: E402
from motioncue.flight.evaluate import channel_metrics, mean_nrmse  # noqa: E402
from motioncue.flight.inprocess import fly, summarize  # noqa: E402
from motioncue.rig import load_rig  # noqa: E402

import docs  # noqa: E402  (tools/docs.py: the marker of the cheap block)

G = 9.80665
D2R = math.pi / 180
#: the data sheet of shared/reference/platforms.md (MB-E-6DOF/12/1000, via simph-dev/MOCU)
SHEET = {
    "surge": {"excursion": (-0.241, 0.259), "velocity": 0.5, "accel": 0.6 * G},
    "sway": {"excursion": (-0.259, 0.259), "velocity": 0.5, "accel": 0.6 * G},
    "heave": {"excursion": (-0.178, 0.178), "velocity": 0.3, "accel": 0.5 * G, "accel_down": 0.7 * G},
    "roll": {"excursion": (-21 * D2R, 21 * D2R), "velocity": 30 * D2R, "accel": 500 * D2R},
    "pitch": {"excursion": (-22 * D2R, 22 * D2R), "velocity": 30 * D2R, "accel": 500 * D2R},
    "yaw": {"excursion": (-22 * D2R, 22 * D2R), "velocity": 40 * D2R, "accel": 400 * D2R},
}
PROFILES = ("paper", "full-size")
CHANNELS = ("specific_force_x", "specific_force_y", "specific_force_z", "rate_roll", "rate_pitch", "rate_yaw")
LAG_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")


def rot(ax: str) -> bool:
    return ax in ("roll", "pitch", "yaw")


def fmt_axis(ax: str, v, unit_lin="m", unit_rot="deg", digits=3) -> str:
    if v is None:
        return "-"
    return f"{v / D2R:.{max(digits - 2, 1)}f} {unit_rot}" if rot(ax) else f"{v:.{digits}f} {unit_lin}"


def pct(x: float) -> str:
    return f"{x:+.0%}"


def flight(rig, scenario: str) -> dict:
    wcfg = load_washout_config(rig.profile.washout_path)
    res = fly(scenario, make_washout(wcfg, 1 / 120), rig.design, rig.platform, physical=rig.plant_physics)
    s, _ = summarize(res, rig.platform, rig.design, load_perception(rig.profile.perception_path), wcfg.g_mps2)
    s["_res"] = res
    return s


def perception_ratio(s: dict) -> float | None:
    """The flight's mean nrmse by evaluate's rule (``flight.evaluate.mean_nrmse``: channels without a cue left out)."""
    return mean_nrmse(channel_metrics(s["perception"]))


def _channel_cell(m: dict) -> str:
    """A channel's nrmse (correlation) as evaluate reports it: '-' for the nrmse of a channel without a cue."""
    nr = m["nrmse"]
    corr = "-" if m["correlation"] is None else f"{m['correlation']:+.2f}"
    return f"{'-' if nr is None else format(nr, '.2f')} ({corr})"


#: the plant's payload in the robustness column of the pole study (the design keeps the nominal model)
PERTURBED = {"mass_kg": 1200.0, "cg_m": [0.0, 0.0, 0.5]}


def perturbed_physics(rig):
    from motioncue.stewart import physics as ph

    pp = rig.physical
    cfg = pp.cfg.model_copy(update={"payload": pp.cfg.payload.model_copy(update=PERTURBED)})
    return ph.describe(cfg, pp.base_joints_m, pp.platform_joints_m, pp.neutral_abs, *pp.stroke_m)


def pole_study(rig, scenario: str) -> list[dict]:
    """Per-leg pole triples around the chosen one: step voltage, rise time, one flight each on the nominal
    plant and one on a plant whose payload differs from the design model's (PERTURBED)."""
    out = []
    d0 = rig.design
    heavy = perturbed_physics(rig)
    for poles in ([-10.0, -15.0, -20.0], list(d0.config.poles_per_output_rad_s), [-40.0, -60.0, -80.0]):
        cfg = d0.config.model_copy(update={"poles_per_output_rad_s": poles})
        d = design(d0.model, cfg)
        W, U = d.step_response(0, 1e-3, 1.0)
        w = W[:, 0] / 1e-3
        t10 = np.argmax(w >= 0.1) * d.T
        t90 = np.argmax(w >= 0.9) * d.T
        r = type(rig)(design=d, platform=rig.platform, profile=rig.profile, physical=rig.physical)
        s = flight(r, scenario)
        h = flight(type(rig)(design=d, platform=rig.platform, profile=rig.profile, physical=heavy), scenario)
        out.append({"poles": poles, "peak_v_per_mm": float(np.max(np.abs(U))), "rise_s": float(t90 - t10),
                    "tracking_rms_m": s["tracking_rms_m"], "max_abs_voltage_v": s["max_abs_voltage_v"],
                    "max_lag_s": max(abs(v) for v in s["response_lag_s"].values() if v is not None),
                    "violations": s["limit_violations"] + h["limit_violations"],
                    "heavy_reference_rms_m": h["reference_tracking_rms_m"],
                    "reference_rms_m": s["reference_tracking_rms_m"],
                    "heavy_max_lag_s": max(abs(v) for v in h["response_lag_s"].values() if v is not None)})
    return out


def envelope_joint_angle_deg(pl) -> float:
    """Largest joint-cone angle (base or platform, deg) the data sheet's single-axis extremes need."""
    from motioncue.stewart.kinematics import R_platform2base

    worst = 0.0
    for k, ax in enumerate(AXES):
        for x in SHEET[ax]["excursion"]:
            pose = pl.neutral_abs.copy()
            pose[k] += x
            V = pl.joints.leg_vectors(pose[None])[0]
            n = V / np.linalg.norm(V, axis=1)[:, None]
            cb = np.sum(n * pl.base_axes, axis=1)
            cp = np.sum(n * (pl.platform_axes @ R_platform2base(*pose[3:]).T), axis=1)
            worst = max(worst, float(np.degrees(np.arccos(np.clip(min(cb.min(), cp.min()), -1, 1)))))
    return worst


def light_rotor_ratio(rig) -> tuple[float, float]:
    """(heave / surge acceleration authority) with the chosen rotor and with one a tenth as heavy."""
    from dataclasses import replace

    from motioncue.control.authority import authority
    from motioncue.rig import physics_model
    from motioncue.stewart import physics as ph

    pp = rig.physical
    out = []
    for scale in (1.0, 0.1):
        cfg = pp.cfg.model_copy(update={"actuator": pp.cfg.actuator.model_copy(
            update={"rotor_inertia_kg_m2": pp.cfg.actuator.rotor_inertia_kg_m2 * scale})})
        q = ph.describe(cfg, pp.base_joints_m, pp.platform_joints_m, pp.neutral_abs, *pp.stroke_m)
        a = authority(physics_model(replace(q)), rig.platform, rig.design.config.voltage_limit_v)["accel_authority"]
        out.append(a["heave"] / a["surge"])
    return out[0], out[1]


def zenoh_flights(rig, scenarios, inproc: dict) -> dict:
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.flight.zenoh_runner import fly_zenoh
    from motioncue.service.transport import free_port

    out = {}
    for sc in scenarios:
        for attempt in range(3):          # a loaded machine can keep the stages from starting within 60 s
            try:
                res = fly_zenoh(resolve_scenario(sc), str(rig.profile.washout_path), rig.design, rig.platform,
                                lockstep=True, endpoint=f"tcp/127.0.0.1:{free_port()}", platform="full-size")
                break
            except RuntimeError as exc:
                print(f"zenoh flight of {sc}: {exc}; retrying", file=sys.stderr)
        else:
            raise RuntimeError(f"the zenoh flight of {sc} never started")
        s, _ = summarize(res, rig.platform, rig.design, load_perception(rig.profile.perception_path), G)
        a = inproc[sc]["_res"]
        out[sc] = {"violations": s["limit_violations"], "max_du_v": float(np.max(np.abs(a.u_ctrl - res.u_ctrl))),
                   "max_dr_m": float(np.max(np.abs(a.r_ctrl - res.r_ctrl))), "lag": s["response_lag_s"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "platforms.md"))
    ap.add_argument("--zenoh", action="store_true", help="also fly full-size over zenoh (lockstep)")
    args = ap.parse_args()

    rigs = {p: load_rig(platform=p) for p in PROFILES}
    fs = rigs["full-size"]
    reps = model_reports(rigs)
    scen = [s.name for s in list_scenarios(include_jsbsim=False)]
    flights = {p: {sc: flight(rigs[p], sc) for sc in scen} for p in PROFILES}
    poles = pole_study(fs, "c172_approach_touchdown")
    zen = zenoh_flights(fs, scen, flights["full-size"]) if args.zenoh else None
    text = render(rigs, reps, scen, flights, poles, zen)
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")


def model_reports(rigs: dict | None = None) -> dict[str, dict]:
    """Profile -> what its linear model can do (``control.authority.model_report``), for :data:`PROFILES`."""
    rigs = rigs or {p: load_rig(platform=p) for p in PROFILES}
    return {p: model_report(r.design.model, r.platform, r.design.config.voltage_limit_v, r.physical)
            for p, r in rigs.items()}


def model_section(rep: dict, paper_rep: dict) -> list[str]:
    """The data-sheet comparison, modes and the paper model's figures: the block ``platforms-model``, cheap
    enough for ``tools/docs.py --check`` (tests/test_docs_generated.py)."""
    L = []
    w = L.append
    reps = {"paper": paper_rep}
    w("## What the model buys at the voltage limit, against the data sheet\n")
    w("Each figure along one axis alone, the others at neutral, from rest (`control/authority.py`; "
      "acceleration: the smaller of the two directions, heave's positive-down -0.5 g / +0.7 g being up / down; "
      "velocity: the steady speed at which back-EMF takes the voltage; reach: stroke, joint and clearance "
      "limits with the clamp's margins).\n")
    w("| axis | acceleration | data sheet | | velocity | data sheet | | reach | data sheet | |\n"
      "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for ax in AXES:
        acc = rep["accel_authority"][ax]
        vel = rep["velocity_authority"][ax]
        lo, hi = rep["reach"][ax]
        sh = SHEET[ax]
        sc, un = (1 / D2R, "deg") if rot(ax) else (1.0, "m")
        acc_s = f"{acc / G:.3f} g" if not rot(ax) else f"{acc / D2R:.0f} deg/s^2"
        ds_acc = f"{sh['accel'] / G:.1f} g" if not rot(ax) else f"{sh['accel'] / D2R:.0f} deg/s^2"
        racc = acc / sh["accel"] - 1
        rvel = vel / sh["velocity"] - 1
        rr = max(abs(lo / sh["excursion"][0] - 1), abs(hi / sh["excursion"][1] - 1))
        w(f"| {ax} | {acc_s} | {ds_acc} | {pct(racc)} | {vel * sc:.3f} {un}/s | {sh['velocity'] * sc:.3g} {un}/s | "
          f"{pct(rvel)} | [{lo * sc:+.3f}, {hi * sc:+.3f}] {un} | +-{sh['excursion'][1] * sc:.3g} {un} | "
          f"{rr:.0%} |")
    lo, hi = rep["accel_authority_range"]["heave"]
    e_tr = max(abs(rep["accel_authority"][ax] / SHEET[ax]["accel"] - 1) for ax in ("surge", "sway", "heave"))
    e_all = max(abs(rep["accel_authority"][ax] / SHEET[ax]["accel"] - 1) for ax in AXES)
    e_v = max(abs(rep["velocity_authority"][ax] / SHEET[ax]["velocity"] - 1) for ax in AXES)
    e_r = max(max(abs(rep["reach"][ax][0] / SHEET[ax]["excursion"][0] - 1),
                  abs(rep["reach"][ax][1] / SHEET[ax]["excursion"][1] - 1)) for ax in AXES)
    short = [ax for ax in AXES if rep["reach"][ax][0] > SHEET[ax]["excursion"][0] + 1e-9
             or rep["reach"][ax][1] < SHEET[ax]["excursion"][1] - 1e-9]
    w(f"\nHeave down buys {-lo / G:.2f} g (data sheet {SHEET['heave']['accel_down'] / G:.1f} g): the weight "
      f"helps. The translational accelerations are within {e_tr:.0%} of the data sheet (tests/test_profiles.py "
      f"requires 30 %), all six within {e_all:.0%}, the velocities within {e_v:.0%}, the reach within "
      f"{e_r:.0%} ({', '.join(short)} short of the sheet where the stroke binds first: 0.259 m of sway at "
      "neutral asks more stroke than there is).\n")
    w("Modes of the linear model at neutral (Hz / damping ratio): "
      + ", ".join(f"{m['frequency_hz']:.3g} / {m['damping_ratio']:+.2f}" for m in rep["modes"])
      + f". {sum(m['damping_ratio'] >= 1.0 - 1e-9 for m in rep['modes'])} of the "
      f"{len(rep['modes'])} are real and stable (back-EMF overdamps the legs), "
      f"{sum(m['damping_ratio'] <= -1.0 + 1e-9 for m in rep['modes'])} real and slowly unstable: the weight's "
      "geometric stiffness tips the platform over, as on the paper's model.\n")
    w("For comparison, the paper's model (`motioncue model --platform paper`): acceleration authority "
      + ", ".join(f"{ax} {fmt_axis(ax, reps['paper']['accel_authority'][ax], 'm/s^2', 'deg/s^2', 3)}" for ax in AXES)
      + "; hold voltages "
      + ", ".join(f"{ax} {reps['paper']['hold_voltage_v'][ax]:.2f} V" for ax in AXES)
      + " (10 mm, 100 mm of heave, 1 deg), as measured independently in shared/reference/platforms.md.\n")
    return L


def render(rigs, reps, scen, flights, poles, zen) -> str:
    fs = rigs["full-size"]
    env_angle = envelope_joint_angle_deg(fs.platform)
    ratio, ratio_light = light_rotor_ratio(fs)
    fsf = flights["full-size"]
    clear_events = sum(s["clamp_events_by_limit"]["leg_clearance"] for s in fsf.values())
    L_all = np.vstack([s["_res"].leg_true_ctrl for s in fsf.values()])
    stops = fs.physical.stroke_m
    stop_gap = min(float(L_all.min() - stops[0]), float(stops[1] - L_all.max()))
    v_legs = max(float(np.max(np.abs(np.diff(s["_res"].r_ctrl, axis=0)))) / s["_res"].T_ctrl for s in fsf.values())
    prof = fs.profile
    phys = yaml.safe_load(prof.physics_path.read_text())
    geo = yaml.safe_load(prof.platform_path.read_text())
    ctl = yaml.safe_load(prof.controller_path.read_text())
    pp = fs.physical
    pl = fs.platform
    rep = reps["full-size"]
    a = phys["actuator"]
    L = []
    w = L.append
    w("# Platform profiles: the paper's rig and a full-size motion base\n")
    w("<!-- Generated by tools/platforms_doc.py from the code and config/platforms/; do not edit by hand. -->\n")
    w("A profile (`config/platforms/NAME/profile.yaml`) names a platform's geometry and limits, its linear "
      "model or the physical description the model is built from, its controller settings, default washout "
      "and perception, and the simulated plant (`plant: linear | nonlinear`). `--platform NAME|PATH` selects "
      "one on every command that builds the chain (a profile name, folder or `profile.yaml`; a bare geometry "
      "YAML is the paper's profile with that geometry, as `--platform FILE` was). `motioncue fly` and "
      "`motioncue up` fly `full-size` by default; `motioncue paper`, `design`, `ik`, `fk`, `washout`, "
      "`stage` and `bench` keep `paper`. `summary.json` and the JSON reports name the profile (`platform`).\n")
    w("| profile | plant | model | voltage limit | moving mass |\n| --- | --- | --- | --- | --- |")
    for p, r in rigs.items():
        src = r.profile.physics_path.name + " (built)" if r.physical is not None else r.profile.model_path.name
        mass = f"{r.physical.mass_kg:.0f} kg" if r.physical is not None else "not stated (ADAMS model)"
        w(f"| `{p}` | {r.plant_kind} | {src} | {r.design.config.voltage_limit_v:g} V | {mass} |")
    w("")
    # ------------------------------------------------------------------ sources
    w("## The full-size profile: where every number comes from\n")
    w("Geometry, stroke and envelope are those of a Moog MB-E-6DOF/12/1000 class electric motion base as "
      "the open repository simph-dev/MOCU quotes its controller's geometry.xml / motionbase.xml and data "
      "sheet (`shared/reference/platforms.md`). The payload and actuator parameters are not published: they "
      "are chosen so that the model built from them reproduces the data sheet's accelerations and "
      "velocities at the voltage limit (next section).\n")
    w("| key (file) | value | source |\n| --- | --- | --- |")
    rows = [
        ("base_pair_radius_m, base_joint_half_spacing_m (platform.yaml)",
         f"{geo['base_pair_radius_m']}, {geo['base_joint_half_spacing_m']}", "geometry.xml: base joints"),
        ("platform_pair_radius_m, platform_joint_half_spacing_m", f"{geo['platform_pair_radius_m']}, "
         f"{geo['platform_joint_half_spacing_m']}", "geometry.xml: platform joints, pairs turned 60 deg"),
        ("neutral_pose z", f"{geo['neutral_pose'][2]} m", "joint planes 0.47752 m apart settled + 0.22 m to mid-stroke"),
        ("neutral leg length (derived)", f"{pl.neutral_lengths_m[0]:.4f} m",
         "the MBC configures 0.881 m; this geometry gives "
         f"{(pl.neutral_lengths_m[0] - 0.881) * 1e3:+.1f} mm"),
        ("leg_min_length_m, leg_max_length_m", f"{geo['leg_min_length_m']}, {geo['leg_max_length_m']} m",
         "retracted 0.7186 m; full stroke 0.34036 m (the end stops of the nonlinear plant)"),
        ("stroke_margin_m, park_margin_m", f"{geo['stroke_margin_m']} m", "commands limited to 0.020-0.320 m of the stroke"),
        ("joint cones", f"{geo['base_joint_max_angle_deg']} / {geo['platform_joint_max_angle_deg']} deg",
         f"chosen: not in the data sheet; the data sheet's single-axis extremes need at most {env_angle:.1f} deg"),
        ("leg_diameter_m", f"{geo['leg_diameter_m']} m",
         f"chosen: an actuator body; the clearance limit acted {clear_events} times in the flights below"),
        ("leg_max_speed_mps", f"{geo['leg_max_speed_mps']} m/s",
         f"chosen: its back-EMF ({pl.speed_voltage_v:.0f} V) leaves {pl.accel_voltage_v - pl.speed_voltage_v:.0f} V "
         f"of the acceleration budget for braking"),
        ("leg_max_accel_mps2", f"null -> {pl.leg_max_accel_mps2:.2f} m/s^2", "derived: the budget in the cheapest direction (heave)"),
        ("hold_voltage_fraction", f"{geo['hold_voltage_fraction']} ({geo['hold_voltage_fraction'] * 320:.0f} V)",
         f"chosen: the weight takes {rep['hold_voltage_v']['neutral']:.1f} V, poses off neutral "
         f"{pl.hold_voltage_limit_v:.1f} V more"),
        ("accel_voltage_fraction", f"{geo['accel_voltage_fraction']} ({pl.accel_voltage_v:.0f} V)",
         "chosen: acceleration and back-EMF together (the shaper bounds each leg's M_acc r'' + S r'); "
         f"the remaining {320 * (1 - geo['hold_voltage_fraction'] - geo['accel_voltage_fraction']):.0f} V are feedback headroom"),
        ("payload.mass_kg (physics.yaml)", f"{phys['payload']['mass_kg']} kg", "the data sheet's payload class (\"/1000\")"),
        ("payload.cg_m", f"{phys['payload']['cg_m']} m", "chosen: a cockpit's CG above the platform joint plane"),
        ("payload.inertia_kg_m2", f"{phys['payload']['inertia_kg_m2']} kg m^2",
         "chosen: a 1000 kg cabin about 2.4 x 2.4 x 1.2 m; sets the rotational authority"),
        ("legs.moving_mass_kg", f"{phys['legs']['moving_mass_kg']} kg", "chosen: rod, nut, half a joint"),
        ("actuator.screw_lead_m, gear_ratio", f"{a['screw_lead_m']} m, {a['gear_ratio']}",
         "manufacturer's table: a 16x10 mm screw gives 500 mm/s at 3000 rpm"),
        ("actuator.efficiency", f"{a['efficiency']}", "chosen: a ball screw's forward efficiency"),
        ("actuator.torque_constant_nm_per_a = back_emf_v_s_per_rad", f"{a['torque_constant_nm_per_a']}",
         "chosen (not found): the data sheet's velocities at the voltage limit"),
        ("actuator.winding_resistance_ohm", f"{a['winding_resistance_ohm']} ohm",
         "chosen: the data sheet's accelerations at the voltage limit; it stands in for the drive's current limit"),
        ("actuator.rotor_inertia_kg_m2", f"{a['rotor_inertia_kg_m2']}",
         f"chosen: reflected {pp.reflected_mass_kg:.0f} kg per leg; it sets heave against surge authority: "
         f"heave/surge {ratio:.2f} (data sheet {SHEET['heave']['accel'] / SHEET['surge']['accel']:.2f}), "
         f"{ratio_light:.2f} with a rotor a tenth as heavy"),
        ("actuator.viscous_friction_nm_s_per_rad", f"{a['viscous_friction_nm_s_per_rad']}", "chosen: small"),
        ("actuator.voltage_limit_v", f"{a['voltage_limit_v']} V", "the DC bus of a 230 V AC servo drive"),
        ("end_stops", f"{float(phys['end_stops']['stiffness_n_per_m']):.0e} N/m, {float(phys['end_stops']['damping_n_s_per_m']):.0e} N s/m",
         f"chosen: stiff rubber stops; the flights below stay {stop_gap * 1e3:.1f} mm or more away from them"),
        ("controller poles (controller.yaml)", f"{ctl['poles_per_output_rad_s']} rad/s", "the pole study below"),
        ("reference_shaping.jerk_time_s", f"{ctl['reference_shaping']['jerk_time_s']} s",
         f"chosen: the shaper's jerk filter (docs/controller.md) over {ctl['reference_shaping']['jerk_time_s'] * 1e3:.0f} ms "
         f"instead of the default 50 ms: {ctl['reference_shaping']['jerk_time_s'] * 1e3 / 2:.1f} ms of delay, nulls at "
         f"multiples of {1 / ctl['reference_shaping']['jerk_time_s']:.0f} Hz (the FDM's 120 Hz among them)"),
    ]
    for k, v, s in rows:
        w(f"| `{k}` | {v} | {s} |")
    w("")
    w("Derived drive constants (`motioncue model --platform full-size --json`, `physics`): force per volt "
      f"{pp.ku_n_per_v:.2f} N/V, back-EMF and friction damping {pp.damping_n_s_per_m:.0f} N s/m per leg, "
      f"reflected rotor inertia {pp.reflected_mass_kg:.0f} kg per leg, composite moving mass {pp.mass_kg:.0f} kg "
      f"(CG {pp.cg_M_m[2]:.3f} m above the platform joints). At rest at neutral each leg pushes "
      f"{rep['physics']['neutral_leg_force_n'][0]:.0f} N: {rep['hold_voltage_v']['neutral']:.1f} V of "
      f"{rep['voltage_limit_v']:g} V.\n")
    # ------------------------------------------------------------------ data sheet
    w(docs.block("platforms-model", "\n".join(model_section(rep, reps["paper"]))) + "\n")
    # ------------------------------------------------------------------ poles
    w("## The full-size controller: poles, shaping, voltage budget\n")
    w("The paper's controller unchanged: entire eigenstructure assignment with integral action, the same "
      "three poles on every leg (decoupled; unique gain), designed on the ZOH-discretised linear model at "
      "1 kHz, a model-inverse feedforward of the shaped reference, a Kalman observer on the leg lengths. "
      "The feedforward does the tracking; the poles set how fast the feedback removes what the linear model "
      "does not predict (the nonlinear plant, the observer's estimate, disturbances). A motion base's "
      "position loop runs at a few hertz; each leg's error dynamics here are three real poles. Faster poles "
      "cost voltage per millimetre of error, which must fit the feedback headroom next to the weight, "
      "holding, accelerating and back-EMF. The study (one flight: c172_approach_touchdown):\n")
    w(f"Columns: the voltage a 1 mm reference step on one leg asks (feedback alone), its 10-90 % rise, then the "
      f"flight: legs against their targets (`tracking_rms_m`, which includes the shaper's interpolation and jerk-filter delay), legs against "
      f"the shaped reference (`reference_tracking_rms_m`: what the feedback leaves), peak voltage, the largest "
      f"response lag; and the same flight on a plant whose payload is {PERTURBED['mass_kg']:.0f} kg with its CG "
      f"at {PERTURBED['cg_m'][2]} m (the design keeps the nominal model). Violations: both flights.\n")
    w("| poles (rad/s) | V per 1 mm step | rise | tracking rms | vs reference | max abs voltage | max lag | "
      "heavier payload: vs reference | max lag | violations |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in poles:
        w(f"| {r['poles']} | {r['peak_v_per_mm']:.1f} V | {r['rise_s'] * 1e3:.0f} ms | {r['tracking_rms_m'] * 1e3:.3f} mm | "
          f"{r['reference_rms_m'] * 1e3:.4f} mm | {r['max_abs_voltage_v']:.0f} V | {r['max_lag_s'] * 1e3:.1f} ms | "
          f"{r['heavy_reference_rms_m'] * 1e3:.4f} mm | {r['heavy_max_lag_s'] * 1e3:.1f} ms | {r['violations']} |")
    slow, mid, fast = poles
    w(f"\nThe chosen triple: {mid['rise_s'] * 1e3:.0f} ms rise, {mid['peak_v_per_mm']:.0f} V per millimetre of "
      f"error, so the {320 * (1 - geo['hold_voltage_fraction'] - geo['accel_voltage_fraction']):.0f} V of feedback "
      f"headroom cover {320 * (1 - geo['hold_voltage_fraction'] - geo['accel_voltage_fraction']) / mid['peak_v_per_mm']:.1f} mm "
      f"of sudden error before the voltage saturates. With the nominal plant the feedforward does nearly all "
      f"the work and the poles hardly matter; with the heavier payload the feedback earns its keep: the slower "
      f"triple leaves {slow['heavy_reference_rms_m'] / mid['heavy_reference_rms_m']:.2f} times the chosen one's "
      f"error to the reference, the faster one {fast['heavy_reference_rms_m'] / mid['heavy_reference_rms_m']:.2f} "
      f"times, for {fast['peak_v_per_mm'] / mid['peak_v_per_mm']:.1f} times the voltage per millimetre (which on "
      "hardware multiplies sensor noise alike). The shaper joins the 120 Hz leg targets by ramps "
      "and averages its reference over `jerk_time_s` (docs/controller.md): without that the held targets make "
      "the reference brake and accelerate every frame, which this platform, unlike the paper's, follows; its "
      "back-EMF shares the acceleration budget (each leg's M_acc r'' + S r' stays within it).\n")
    # ------------------------------------------------------------------ flights
    w("## Flights: both profiles, every shipped scenario (in-process, `motioncue fly --fast`)\n")
    w("Each profile with its own washout (`paper`: config/washout/classical.yaml; `full-size`: its washout.yaml, "
      "opened up for the larger workspace) and its perception settings (head above the platform frame). "
      "Perception: RMS of the perceived error over RMS of the perceived aircraft motion per channel (1.0: a "
      "platform that never moves), and the correlation; '-' for a channel whose aircraft cue stays below 1 % "
      "of its perception threshold, and `mean` over the others (`motioncue evaluate`'s `mean_nrmse`). Lag: the "
      "cross-correlation peak (Pearson, each lag over its own overlap) of the achieved pose (forward kinematics of the plant's legs) against the "
      "commanded, clamped pose (`response_lag_s`; '-' where the command spans less than 2 mm or 0.1 deg).\n")
    w("| scenario | profile | violations | clamp events | max stroke use | tracking rms | max abs voltage | "
      "lag x, y, z, roll, pitch, yaw (ms) |\n| --- | --- | --- | --- | --- | --- | --- | --- |")
    for sc in scen:
        for p in PROFILES:
            s = flights[p][sc]
            lag = ", ".join("-" if s["response_lag_s"][k] is None else f"{s['response_lag_s'][k] * 1e3:.0f}"
                            for k in LAG_KEYS)
            w(f"| {sc} | {p} | {s['limit_violations']} | {s['clamp_events']} | {s['max_stroke_usage']:.0%} | "
              f"{s['tracking_rms_m'] * 1e3:.3f} mm | {s['max_abs_voltage_v']:.1f} V | {lag} |")
    w("")
    w("| scenario | profile | mean | " + " | ".join(c.replace("specific_force_", "f_").replace("rate_", "w_")
                                                  for c in CHANNELS) + " |\n| --- | --- | --- |"
      + " --- |" * len(CHANNELS))
    for sc in scen:
        for p in PROFILES:
            ch = channel_metrics(flights[p][sc]["perception"])
            cells = " | ".join(_channel_cell(ch[c]) for c in CHANNELS)
            mean = perception_ratio(flights[p][sc])
            w(f"| {sc} | {p} | {'-' if mean is None else format(mean, '.3f')} | {cells} |")
    w("")
    if zen is not None:
        w("Over zenoh (`motioncue fly --fast --transport zenoh --platform full-size`, lockstep, every stage its "
          "own process, the plant stage running the nonlinear plant):\n")
        w("| scenario | violations | max abs voltage difference to in-process | max reference difference |\n"
          "| --- | --- | --- | --- |")
        for sc, z in zen.items():
            w(f"| {sc} | {z['violations']} | {z['max_du_v']:.2g} V | {z['max_dr_m']:.2g} m |")
        w("")
    w("In real time (`motioncue fly SCENARIO`, the default: every stage its own process on the wall clock): "
      "violations, faults, response lag, voltages and missed deadlines of every shipped scenario in "
      "[figures/realtime_full-size.md](figures/realtime_full-size.md), written by `tools/realtime_doc.py` "
      "(a separate script: real time depends on the machine and its load, which it records).\n")
    # ------------------------------------------------------------------ caveats
    w("## What to keep in mind\n")
    w("- The input is a motor voltage into a resistive winding (electrical time constant neglected). Real "
      "servo drives close a current loop and are current-limited; here the winding resistance stands in for "
      "that limit, so that the data sheet's accelerations are what the voltage limit buys, and holding the "
      f"weight costs {rep['hold_voltage_v']['neutral']:.0f} V continuously (the drive's heat would be that "
      "of its current limit's share, not modelled).\n"
      "- The data sheet's velocities are reached only at the full voltage; the shaper keeps the legs below "
      f"{geo['leg_max_speed_mps']} m/s so that braking always fits the budget; the flights below reach "
      f"{v_legs:.3f} m/s.\n"
      "- Each leg's moving mass is a point at its platform joint (its rotation about the base joint is not "
      "modelled); the rotor inertia is referred through the ideal screw ratio, the efficiency acts on the "
      "motor's torque only.\n"
      "- The nonlinear plant integrates RK4 with the voltage held over each 1 ms period "
      f"({pp.substeps} steps); the tests compare it with the linear model (small amplitudes, 1 %), with a "
      "numpy reference and check energy conservation (tests/stewart/test_physics.py).\n")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    main()
