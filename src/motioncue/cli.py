"""The ``motioncue`` command line. Every subcommand has ``--help``."""

from __future__ import annotations

import json
import math
import sys
from functools import partial
from pathlib import Path

import click

from motioncue.errors import MotioncueError
from motioncue.io import json_clean, read_csv_columns
from motioncue.service import config_kinds
from motioncue.service.cmdline import EXIT_NO_ACK, EXIT_REGRESSED, PLATFORM_HELP, ReportErrors
from motioncue.service.cmdline import fail as _fail
from motioncue.service.cmdline import login_options as _login_options
from motioncue.service.cmdline import set_option as _set_option
from motioncue.service.security import session_auth as _login
from motioncue.service.stages.command import stage_cmd

# numpy, pydantic and JSBSim are imported by the commands that use them: `motioncue router`
# (started first by every rig) and `--help` need none of them


#: bench --compare flags a figure more than this many per cent worse (motioncue.bench.REGRESSION_TOLERANCE)
REGRESSION_TOLERANCE_PCT = 20
#: the console's default address (motioncue.service.console.run.DEFAULT_LISTEN)
CONSOLE_LISTEN = "127.0.0.1:8080"


class _Group(ReportErrors, click.Group):
    pass


#: what the commands print as JSON: strict (non-finite numbers null), without a result's private ``_`` keys
_json_safe = partial(json_clean, drop_private=True)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="motioncue")
def main() -> None:
    """motioncue: flight-simulator motion cueing for a 6-6 Stewart platform.

    JSBSim -> washout -> inverse kinematics + workspace clamp -> eigenstructure
    tracking controller -> platform (simulated, or hardware over zenoh).
    """


# ---------------------------------------------------------------- design
def _rig(config: str | None, platform: str | None, default: str = "paper"):
    """The rig of a profile (``--platform NAME|PATH``, default ``default``), validated before anything runs."""
    from motioncue.rig import load_rig
    from motioncue.service.rt import realtime_config

    r = load_rig(config, platform, default_profile=default)
    realtime_config(r.design)
    return r


@main.command("design")
@click.option("--config", "config", type=click.Path(dir_okay=False), default=None,
              help="controller YAML (default: config/controller.yaml)")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
def design_cmd(config, platform, as_json):
    """Design the eigenstructure tracking controller and print its report."""
    r = _rig(config, platform)
    d = r.design
    rep = d.report()
    rep["platform"] = r.name
    if as_json:
        click.echo(json.dumps(rep))
        return
    click.echo(f"model            {rep['model']} (lengths in {rep['model_length_unit']})")
    click.echo(f"rank of eq. (17) {rep['rank_eq17']} (needs {rep['n_augmented']})")
    click.echo(f"strategy         {rep['eigenvector_strategy']}, {rep['design']} design at {rep['sample_rate_hz']:g} Hz")
    click.echo(f"cond(V)          {rep['cond_V']:.4g}")
    click.echo(f"||K||_2          {rep['K_norm']:.4g} (V per mm)")
    click.echo(f"leg coupling     {rep['leg_coupling']:.3g} (other legs' peak / step)")
    click.echo("peak |u| per 1 mm reference step (V): " + ", ".join(f"{v:.3f}" for v in rep["peak_voltage_per_mm_step_v"]))
    click.echo("eigenvalue          requested                achieved            kappa")
    for rq, ac, kp in zip(rep["eigenvalues_requested"], rep["eigenvalues_achieved"], rep["eigenvalue_condition_numbers"]):
        click.echo(f"  {rq[0]:+10.4f}{rq[1]:+9.4f}j   {ac[0]:+14.10f}{ac[1]:+9.2e}j   {kp:9.3g}")
    rb = rep["robustness"]
    click.echo(f"stable for B x [{rb['b_scale'][0]:.3f}, {rb['b_scale'][1]:.3f}], stiffness x "
               f"[{rb['stiffness_scale'][0]:.3f}, {rb['stiffness_scale'][1]:.3f}] (uniform scalings, discrete loop)")


@main.command("model")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False), default=None,
              help="write the linear model here (the format of config/platform_model.yaml, lengths in m)")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
def model_cmd(platform, output, as_json):
    """The platform's linear model at neutral: build it from the physical description (or load the
    profile's model file), then report its modes, hold voltages, acceleration authority and reach."""
    import numpy as np
    import yaml

    from motioncue.control.authority import model_report
    from motioncue.io import atomic_write_text

    rg = _rig(None, platform)
    d, pl = rg.design, rg.platform
    m = d.model
    rep = {"platform": rg.name, "plant": rg.plant_kind,
           "source": str(rg.profile.physics_path or rg.profile.model_path),
           "built_from_physics": rg.physical is not None}
    rep.update(model_report(m, pl, d.config.voltage_limit_v, rg.physical))
    if output:
        data = {"units": {"length": "m", "input": "V", "time": "s"}, "state_order": list(m.state_order),
                "A": m.A.tolist(), "B": m.B.tolist(), "C": m.C.tolist(), "D": m.D.tolist(),
                "tracked_outputs": list(m.tracked), "measured_outputs": list(m.measured)}
        if m.u0_v is not None:
            data["operating_point_voltage_v"] = m.u0_v.tolist()
        head = (f"# Linear model of platform profile {rg.name!r} at its neutral pose, written by motioncue model\n"
                f"# ({'built from ' + str(rg.profile.physics_path) if rg.physical is not None else 'from ' + str(rg.profile.model_path)}).\n"
                "# x' = A x + B (u - u0), y = C x; states [v1, q1, ..., v6, q6] (q: leg-length coordinate, m;\n"
                "# v: its rate, m/s); outputs 1-6 leg lengths, 7-12 leg rates; input motor voltages (V).\n")
        atomic_write_text(output, head + yaml.safe_dump(data, sort_keys=False, width=200))
        rep["written"] = str(output)
    if as_json:
        click.echo(json.dumps(_json_safe(rep)))
        return
    click.echo(f"platform {rg.name} ({rg.plant_kind} plant), model {rep['source']}")
    click.echo("modes (Hz, damping ratio): " + ", ".join(f"{x['frequency_hz']:.3g}/{x['damping_ratio']:+.2f}"
                                                         for x in rep["modes"]))
    click.echo(f"hold at neutral {rep['hold_voltage_v']['neutral']:.2f} V of {rep['voltage_limit_v']:g} V")
    click.echo("axis    accel authority          velocity authority   reach                hold")
    for ax in ("surge", "sway", "heave", "roll", "pitch", "yaw"):
        rot = ax in ("roll", "pitch", "yaw")
        sc, un = (np.rad2deg(1.0), "deg") if rot else (1.0, "m")
        a = rep["accel_authority"][ax] * sc
        v = rep["velocity_authority"][ax]
        lo, hi = (x * sc for x in rep["reach"][ax])
        vs = f"{v * sc:8.3f} {un}/s" if v is not None else "   (none)   "
        click.echo(f"{ax:6s} {a:10.3f} {un}/s^2   {vs:>18s}   [{lo:+.3f}, {hi:+.3f}] {un}   "
                   f"{rep['hold_voltage_v'][ax]:.2f} V")
    if output:
        click.echo(f"model written to {output}")


# ---------------------------------------------------------------- kinematics
@main.command("ik")
@click.option("--pose", nargs=6, type=float, default=None, metavar="X Y Z ROLL PITCH YAW",
              help="pose offset from neutral (m, rad); with --absolute, pose of frame M in frame F")
@click.option("--poses", "poses_file", type=click.Path(dir_okay=False), default=None,
              help="CSV with columns x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad")
@click.option("--absolute", is_flag=True, help="poses are absolute (M in F), not offsets from neutral")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def ik_cmd(pose, poses_file, absolute, platform, as_json):
    """Inverse kinematics (eqs. 1-6): pose -> six leg lengths, with limit checks."""
    import numpy as np

    from motioncue.stewart.reports import POSE_COLUMNS, ik_results

    if (pose is None) == (poses_file is None):
        _fail("give exactly one of --pose X Y Z ROLL PITCH YAW or --poses FILE.csv")
    rg = _rig(None, platform)
    P = np.array([pose], float) if pose is not None else read_csv_columns(poses_file, POSE_COLUMNS, "poses")
    results = ik_results(rg.platform, P, absolute)
    out = {"platform": rg.name, "geometry": rg.platform.geometry_json(), "absolute": bool(absolute),
           "results": results}
    if as_json:
        click.echo(json.dumps(_json_safe(out)))
        return
    for row in results:
        v = row["hold_voltage_v"]
        click.echo("pose " + " ".join(f"{x:+.4f}" for x in row["pose"]) + " -> lengths (m) "
                   + " ".join("nan" if x is None else f"{x:.6f}" for x in row["lengths_m"])
                   + ("" if row["reachable"] else "  UNREACHABLE: " + ", ".join(row["violations"]))
                   + ("" if row["holdable"] else "  (not a pose: a value is not finite)" if v is None
                      else f"  (holding it needs {v:.1f} V)"))


@main.command("fk")
@click.argument("lengths", nargs=6, type=float)
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def fk_cmd(lengths, platform, as_json):
    """Forward kinematics: six leg lengths (m) -> pose offset from neutral (Newton-Raphson)."""
    from motioncue.stewart.reports import fk_report

    rg = _rig(None, platform)
    out = {"platform": rg.name, **fk_report(rg.platform, lengths)}
    if as_json:
        click.echo(json.dumps(out))
    else:
        click.echo("pose offset (m, rad) " + " ".join(f"{x:+.6f}" for x in out["pose"]))
        click.echo(f"residual {out['residual_m']:.3g} m after {out['iterations']} iterations; "
                   f"cond(J) {out['jacobian_cond']:.3g}")


# ---------------------------------------------------------------- paper
@main.command("paper")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out/paper", show_default=True)
@click.option("--config", type=click.Path(dir_okay=False), default=None, help="controller YAML")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("--json", "as_json", is_flag=True, help="print JSON")
@click.option("--plant-error", "plant_error", multiple=True, metavar="KEY=VALUE",
              help="run on a plant that differs from the design model (repeatable): b_scale, stiffness_scale "
                   "(factors on B and on A's acceleration rows), bias_v (V added to every motor), bias_v_leg1..6")
@click.option("--start-parked", is_flag=True,
              help="start experiments 2 and 3 parked too (default: at neutral, dz = 300 mm, as the paper)")
def paper_cmd(out_dir, config, platform, as_json, plant_error, start_parked):
    """Reproduce the seed paper's three experiments (Figs. 4-9) in 'paper' and 'saturated' modes."""
    from motioncue.control.plant import PlantError
    from motioncue.io import atomic_write_json, staged_dir
    from motioncue.flight.paper import EXPERIMENTS, plot_experiment, run_experiment

    err = PlantError.parse(plant_error)
    rg = _rig(config, platform)
    d, pl = rg.design, rg.platform
    final = Path(out_dir)
    exps = []
    with staged_dir(final) as stage:
        for exp in EXPERIMENTS:
            for mode in ("paper", "saturated"):
                r = run_experiment(exp, mode, d, pl, plant_error=err, start_parked=start_parked,
                                   physical=rg.plant_physics)
                figs = plot_experiment(r, stage, d.config.voltage_limit_v)
                r["figures"] = [str(final / Path(f).name) for f in figs]
                exps.append(_json_safe(r))
        atomic_write_json(stage / "paper.json", {"platform": rg.name, "experiments": exps})
    out = {"platform": rg.name, "experiments": exps}
    if as_json:
        click.echo(json.dumps(out))
    else:
        for r in exps:
            click.echo(f"{r['name']:14s} {r['mode']:9s} final error {r['max_abs_final_error_m'] * 1e3:8.4f} mm  "
                       f"settling {r['settling_time_s']} s  peak {r['peak_voltage_v']:7.2f} V  "
                       f"governed {r['governed_fraction']:.3f}")
        click.echo(f"figures in {final}")


# ---------------------------------------------------------------- flight
@main.command("sources")
@click.option("--json", "as_json", is_flag=True, help="as JSON")
def sources_cmd(as_json):
    """List the kinds of motion source (--source SPEC on fly, up, stage fdm; docs/sources.md)."""
    from motioncue.cueing.sources import KINDS

    if as_json:
        click.echo(json.dumps([{"kind": k, "spec": v[0], "description": v[1],
                                "default": None if v[2] is None else f"{v[2][0]}:{v[2][1]}"} for k, v in KINDS.items()]))
        return
    for k, (form, what, default) in KINDS.items():
        click.echo(f"{form:28s} {what}" + (f" [default udp {default[0]}:{default[1]}]" if default else ""))


@main.group("source", cls=_Group)
def source_grp() -> None:
    """Inspect a motion source before flying it."""


@source_grp.command("probe")
@click.argument("spec")
@click.option("--duration", type=float, default=5.0, show_default=True,
              help="listen this long (s; jsbsim:/replay: simulated seconds read)")
@click.option("--json", "as_json", is_flag=True, help="print the report as JSON")
@click.option("--connect", "endpoint", default="tcp/127.0.0.1:7447", show_default=True,
              help="zenoh router (for the zenoh source)")
@click.option("--rig", default="sim", show_default=True, help="rig name in the zenoh keys")
@_login_options
def source_probe_cmd(spec, duration, as_json, endpoint, rig, user, password_file):
    """Show what a source delivers: packets, rate, jitter, age, refusals by reason, the last state in SI.

    Exit code 0 when valid samples arrived, 1 when none did, 2 on a bad spec.
    """
    from motioncue.cueing.sources import parse_source
    from motioncue.service.probe import probe

    sp = parse_source(spec)
    if not duration > 0:
        _fail(f"--duration {duration}: must be > 0")
    st = probe(sp, duration, warn=lambda m: click.echo(f"motioncue: warning: {m}", err=True), endpoint=endpoint,
               rig=rig, user=user, password_file=password_file)
    if as_json:
        click.echo(json.dumps(_json_safe(st)))
    else:
        _print_probe(st)
    if not st["accepted"]:
        sys.exit(1)


def _print_probe(st: dict) -> None:
    where = st.get("listening", st["spec"])
    click.echo(f"{st['spec']} ({where}), {st['duration_s']:g} s: {st['packets']} packets, {st['accepted']} valid, "
               f"{st['rate_hz']:.1f} Hz" + (f", jitter {st['jitter_ms']:.2f} ms" if st.get("jitter_ms") else "")
               + (f", newest {st['age_ms']:.0f} ms old" if st.get("age_ms") is not None else ""))
    for reason, n in sorted(st["refused"].items()):
        click.echo(f"  refused {n} ({reason})")
    for line in st.get("events", []):
        click.echo(f"  {line}")
    last = st.get("last")
    if last:
        click.echo("  last: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                          for k, v in last.items()))
    if not st["accepted"]:
        click.echo(f"  nothing valid arrived: is the simulator sending to {where}? (docs/sources.md)")


@main.command("scenarios")
@click.option("--all", "show_all", is_flag=True, help="also list JSBSim's shipped scripts that can fly")
@click.option("--json", "as_json", is_flag=True, help="print JSON")
def scenarios_cmd(show_all, as_json):
    """List flight scenarios: name, aircraft, duration (s) and a one-line description each.

    Only scripts that can fly are listed; with --all, stderr names JSBSim's scripts that are left
    out (not flight scripts, or using what this JSBSim lacks; 'motioncue fly NAME' says why).
    """
    from motioncue.cueing.fdm import DEFAULT_SCENARIO, list_scenarios, refused_scenarios

    sc = list_scenarios(include_jsbsim=show_all)
    if as_json:
        click.echo(json.dumps([{"name": s.name, "description": s.description, "source": s.source,
                                "script": str(s.script), "aircraft": s.aircraft,
                                "duration_s": None if math.isnan(s.duration_s) else s.duration_s,
                                "default": s.name == DEFAULT_SCENARIO} for s in sc]))
        return
    w = max(len(s.name) for s in sc)
    wa = max(len(s.aircraft) for s in sc)
    for s in sc:
        mark = " (default)" if s.name == DEFAULT_SCENARIO else ""
        click.echo(f"{s.name:<{w}}  {s.aircraft:<{wa}}  {s.duration_s:6.0f} s  {s.description}{mark}")
    refused = refused_scenarios(include_jsbsim=show_all)
    if refused:
        click.echo(f"left out {len(refused)} script(s) that cannot fly: {', '.join(s.name for s, _ in refused)} "
                   "('motioncue fly NAME' says why)", err=True)


def _washout_cfg(path, sets=()):
    from motioncue.cueing.washout import load_washout_config

    return load_washout_config(path, overrides=sets)


# ---------------------------------------------------------------- config
@main.group("config", cls=_Group)
def config_grp() -> None:
    """Explain and check configuration files (every key's unit, range, default and meaning)."""


@config_grp.command("explain")
@click.argument("target")
@click.option("--kind", type=click.Choice(config_kinds.CONFIG_KINDS), default=None,
              help="the kind of FILE (guessed from its keys otherwise)")
@_set_option()
@click.option("--json", "as_json", is_flag=True, help="print a JSON list, one object per key")
@click.option("--markdown", is_flag=True, help="print a Markdown table")
def config_explain_cmd(target, kind, sets, as_json, markdown):
    """Every key of a config KIND (washout, mpc, controller, platform, perception, platform_model) or FILE.

    For each key: its unit, admissible range, default and what it does; for a FILE also the
    value in use (a washout file holds only the keys it changes: the rest are defaults).
    """
    from motioncue.config import markdown_table

    kind, docs, value = config_kinds.explain(target, kind, sets)
    if as_json:
        click.echo(json.dumps([_json_safe(d.as_dict()) for d in docs], default=str))
        return
    if markdown:
        click.echo(markdown_table(docs, with_value=value is not None), nl=False)
        return
    from motioncue.config import fmt_value

    rows = []
    for d in docs:
        if value is None:
            shown = fmt_value(d.default)
        else:
            shown = fmt_value(d.value) + ("" if d.value == d.default else f" (default {fmt_value(d.default)})")
        rows.append((d.key, shown, d.unit, d.range, d.description))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    click.echo(f"# {kind}" + (f": {target} (values in use)" if value is not None else " (schema defaults)"))
    click.echo(f"{'key':<{w[0]}}  {'value' if value is not None else 'default':<{w[1]}}  {'unit':<{w[2]}}  "
               f"{'range':<{w[3]}}  description")
    for r in rows:
        click.echo(f"{r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}")


@config_grp.command("check")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--kind", type=click.Choice(config_kinds.CONFIG_KINDS), default=None,
              help="the kind of FILE (guessed from its keys otherwise)")
@_set_option()
def config_check_cmd(file, kind, sets):
    """Validate FILE as the commands would load it; exit 0 and say so, or exit 2 naming key, value and file."""
    p = Path(file)
    kind, n = config_kinds.check(p, kind, sets)
    extra = "; the keys it leaves out take their defaults" if kind in ("washout", "mpc") else ""
    click.echo(f"{p}: ok ({kind}, {n} top-level key{'s' if n != 1 else ''}{extra})")


WASHOUT_IN = ("t_s", "f_x_mps2", "f_y_mps2", "f_z_mps2", "p_rad_s", "q_rad_s", "r_rad_s")
WASHOUT_OUT = ("t_s", "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad")


@main.command("washout")
@click.argument("input_csv", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "output_csv", type=click.Path(dir_okay=False), required=True, help="output CSV")
@click.option("--washout", "washout_yaml", type=click.Path(dir_okay=False), default=None,
              help="washout YAML, only the keys it changes (default: the platform profile's)")
@_set_option()
@click.option("--platform", default=None, help=PLATFORM_HELP + " (its default washout) [default: paper]")
def washout_cmd(input_csv, output_csv, washout_yaml, sets, platform):
    """Run only the washout on recorded aircraft motion (body axes x fwd, y right, z down).

    Input columns t_s,f_x_mps2,f_y_mps2,f_z_mps2,p_rad_s,q_rad_s,r_rad_s (specific force: at
    rest f_z = -9.81); output t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad (platform frame,
    offset from neutral, before clamping). Samples must be evenly spaced.
    """
    import numpy as np
    from motioncue.io import atomic_write_text
    from motioncue.cueing.washout import make_washout
    from motioncue.rig import resolve_profile

    if washout_yaml is None and platform is not None:
        washout_yaml = str(resolve_profile(platform)[0].washout_path)
    cfg = _washout_cfg(washout_yaml, sets)
    p = Path(input_csv)
    data = read_csv_columns(input_csv, WASHOUT_IN, "input")
    if not np.all(np.isfinite(data)):
        i, j = np.argwhere(~np.isfinite(data))[0]
        raise MotioncueError(f"{p}: row {i + 2}, column {WASHOUT_IN[j]}: non-finite value")
    t = data[:, 0]
    if len(t) < 2:
        raise MotioncueError(f"{p}: need at least two samples")
    dts = np.diff(t)
    dt = float(np.median(dts))
    if dt <= 0 or np.max(np.abs(dts - dt)) > 1e-6 * max(1.0, dt) + 1e-9:
        raise MotioncueError(f"{p}: t_s must increase in even steps (median step {dt:g} s, worst deviation {np.max(np.abs(dts - dt)):g} s)")
    from motioncue.cueing.washout import NEEDS_PLATFORM

    # the MPC's constraints are the named profile's rig (its design supplies the leg capability)
    pl = _rig(None, platform).platform if cfg.algorithm in NEEDS_PLATFORM else None
    wo = make_washout(cfg, dt, pl)
    out = io_lines = [",".join(WASHOUT_OUT)]
    for row in data:
        pose = wo.step(row[1:4], row[4:7])
        io_lines.append(",".join([f"{row[0]:.9g}"] + [f"{x:.9g}" for x in pose]))
    atomic_write_text(output_csv, "\n".join(out) + "\n")
    click.echo(f"wrote {len(data)} poses to {output_csv}", err=True)
    if getattr(wo, "lookahead_spec", lambda: None)() is not None:
        click.echo(f"note: the MPC's predictor looks ahead, and recorded motion has no flight model to fly ahead: "
                   f"its {wo.forecast_misses} solves predicted as split does (its fallback)", err=True)


@main.command("fly")
@click.argument("scenario", required=False)
@click.option("--washout", "washout_yaml", type=click.Path(dir_okay=False), default=None,
              help="washout YAML, only the keys it changes, or classical / mpc / optimal: the platform's own; "
                   "optimal solves the known flight ahead (cached) and replays it (default: the platform profile's)")
@_set_option()
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="output folder (default: out/SCENARIO)")
@click.option("--fast", is_flag=True, help="as fast as possible: every stage in this process (or lockstep over zenoh)")
@click.option("--transport", type=click.Choice(["inprocess", "zenoh"]), default=None,
              help="with --fast: inprocess (default) or zenoh (lockstep, same leg commands)")
@click.option("--json", "as_json", is_flag=True, help="print summary.json to stdout")
@click.option("--no-plots", is_flag=True, help="skip the PNG plots")
@click.option("--config", type=click.Path(dir_okay=False), default=None, help="controller YAML (default: the profile's)")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: full-size]")
@click.option("--duration", type=float, default=None, help="stop after this many simulated seconds")
@click.option("--connect", "endpoint", default="tcp/127.0.0.1:7447", show_default=True,
              help="zenoh router endpoint (started here unless one is reachable)")
@click.option("--rig", default="sim", show_default=True, help="rig name in the zenoh keys")
@click.option("--log-control", "log_control", type=click.Path(dir_okay=False), default=None,
              help="also record every 1 kHz control period (voltages, references, measured lengths) to this "
                   ".csv or .parquet file (Parquet needs pyarrow); the voltage plot is drawn from it")
@click.option("--effects", "effects_yaml", type=click.Path(dir_okay=False), default=None,
              help="motion effects YAML (e.g. config/effects.yaml; default: no effects)")
@click.option("--stage-logs", "stage_logs", type=click.Path(file_okay=False), default=None,
              help="over zenoh: write each process's log (router, fdm, washout, kinematics, controller, plant) "
                   "to DIR/NAME.log, appended (default: discarded)")
@click.option("--source", "source", default=None, metavar="SPEC",
              help="where the aircraft's motion comes from: jsbsim:SCENARIO (default), flightgear:udp://HOST:PORT, "
                   "xplane:udp://HOST:PORT, replay:FILE, zenoh (motioncue sources; docs/sources.md)")
@click.option("--record", "record", default=None, metavar="FILE.mcap",
              help="over zenoh: also record every key of the rig to this MCAP file (Foxglove, PlotJuggler; "
                   "docs/recordings.md)")
@_login_options
def fly_cmd(scenario, washout_yaml, sets, out_dir, fast, transport, as_json, no_plots, config, platform, duration, endpoint,
            rig, log_control, effects_yaml, stage_logs, source, record, user, password_file):
    """Fly a scripted JSBSim scenario through the motion-cueing chain; write logs, plots, summary.

    Default: every stage a zenoh node in its own process, in real time, with soft start and
    park; start-up, the raise, engagement and the flight's progress are printed on stderr.
    --fast: in-process as fast as possible; --fast --transport zenoh: lockstep over zenoh.

    SIGINT (Ctrl-C) or SIGTERM at any moment parks the platform, stops every stage and
    writes what was flown (summary.json "interrupted": true, "duration_s" the flown time);
    exit code 130 (SIGINT) or 143 (SIGTERM). A stage that dies ends the flight the same way,
    naming the stage; exit code 1. With --user, a router started here is secured with that
    login and every stage logs in with it. --effects adds the motion effects (docs/effects.md);
    summary.json then also has ``effects`` (from in-process reference flights without them and
    with each one alone).
    """
    from motioncue.flight.fly import FlyOptions, run_fly
    from motioncue.service.supervisor import StopRequest

    opts = FlyOptions(scenario=scenario, washout_yaml=washout_yaml, sets=sets, out_dir=out_dir, fast=fast,
                      transport=transport, as_json=as_json, no_plots=no_plots, config=config, platform=platform,
                      duration=duration, endpoint=endpoint, rig=rig, log_control=log_control,
                      effects_yaml=effects_yaml, stage_logs=stage_logs, source=source, record=record, user=user,
                      password_file=password_file)
    stop = StopRequest().install()
    try:
        code = run_fly(stop, opts, say=lambda m: click.echo(m, err=True), out=click.echo)
    finally:
        stop.restore()
    if code:
        sys.exit(code)


# ---------------------------------------------------------------- yardsticks
@main.command("evaluate")
@click.option("--platform", "platforms", multiple=True,
              help="platform: a profile name (paper, full-size), profile folder or a platform geometry YAML; repeat for several (default: paper)")
@click.option("--washout", "washouts", multiple=True, type=click.Path(dir_okay=False),
              help="washout YAML, or classical / mpc / optimal: the platform's own (optimal: the offline optimum of "
                   "each known flight); repeat for several (default: each platform profile's own washout, e.g. "
                   "config/platforms/full-size/washout.yaml)")
@click.option("--scenario", "scenarios", multiple=True,
              help="scenario name or script; repeat for several (default: every shipped scenario)")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out/evaluate", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="print evaluation.json to stdout")
@click.option("--duration", type=float, default=None, help="crop every scenario to this many simulated seconds")
@click.option("--workers", type=int, default=None, help="worker processes (default: one per core)")
@click.option("--no-plots", is_flag=True, help="skip the heat map and the perceived-signal plots")
@_set_option("washout (of every --washout file)")
@click.option("--effects", "effects_yaml", type=click.Path(dir_okay=False), default=None,
              help="motion effects YAML added to every flight (default: no effects)")
@click.option("--source", "sources", multiple=True, metavar="SPEC",
              help="a flight known in advance, as a scenario: jsbsim:SCENARIO or replay:FILE (.csv, .mcap); repeat")
def evaluate_cmd(platforms, washouts, scenarios, out_dir, as_json, duration, workers, no_plots, sets, effects_yaml,
                 sources):
    """Score the perceived cues of every platform x washout x scenario (and a no-motion baseline)."""
    from motioncue.cueing.sources import parse_source
    from motioncue.flight.evaluate import run_evaluation

    scenarios = list(scenarios)
    for spec in sources:             # a source known in advance is a scenario; a live one is refused there
        sp = parse_source(spec)
        scenarios.append(sp.target if sp.kind == "jsbsim" else sp.text)
    rep = run_evaluation(list(platforms) or None, list(washouts) or None, scenarios or None, out_dir,
                         workers=workers, max_duration_s=duration, progress=not as_json, plots=not no_plots,
                         washout_set=sets, effects=effects_yaml)
    if as_json:
        click.echo(json.dumps(_json_safe(rep)))
        return
    for r in rep["results"]:
        gap = r.get("gap_closed")
        click.echo(f"{r['scenario']:24s} {r['platform']:10s} {r['washout']:12s} mean nrmse "
                   f"{r['mean_nrmse']:.3f}  limit violations {r['limit_violations']}"
                   + ("" if "gap_closed" not in r else "  gap closed " + ("-" if gap is None else f"{gap:.0%}")))
    for pl, g in rep.get("gap_closed", {}).items():
        for w, v in g["washouts"].items():
            click.echo(f"gap closed on {pl} by {w} (({g['classical']} - {w}) / ({g['classical']} - "
                       f"{g['optimal']})), mean of the scenarios: " + ("-" if v["mean"] is None else f"{v['mean']:.0%}"))
    click.echo(f"{len(rep['results'])} rows in {rep['wall_time_s']:.1f} s on {rep['workers']} worker(s); "
               f"outputs in {out_dir}")


@main.command("tune")
@click.option("--washout", "washout_yaml", type=click.Path(dir_okay=False), required=True,
              help="the classical washout YAML to start from")
@click.option("--platform", default=None, help="platform: a profile name (paper, full-size), profile folder or a platform geometry YAML (default: paper)")
@click.option("--scenario", "scenarios", multiple=True,
              help="scenario; repeat (default: every shipped scenario); at least two")
@click.option("--holdout", multiple=True, help="scenario scored but not tuned on (default: the last one)")
@click.option("-o", "--output", "out_yaml", type=click.Path(dir_okay=False), required=True, help="tuned YAML")
@click.option("--max-evaluations", type=int, default=60, show_default=True,
              help="objective evaluations (each flies every training scenario)")
@click.option("--duration", type=float, default=None, help="crop every flight to this many simulated seconds")
@click.option("--workers", type=int, default=None, help="worker processes (default: 2)")
@click.option("--parameters", default=None,
              help="comma-separated subset of the tunable keys (e.g. pitch.hp_omega_rad_s,tilt.limit_deg; default: all)")
@click.option("--json", "as_json", is_flag=True, help="print the report as JSON")
def tune_cmd(washout_yaml, platform, scenarios, holdout, out_yaml, max_evaluations, duration, workers, parameters,
             as_json):
    """Tune the classical washout to minimise evaluate's mean NRMSE with zero limit violations."""
    from motioncue.flight.tune import tune

    rep = tune(washout_yaml, platform, list(scenarios) or None, list(holdout) or None, out_yaml,
               max_evaluations=max_evaluations, max_duration_s=duration, workers=workers, progress=not as_json,
               parameters=[p.strip() for p in parameters.split(",") if p.strip()] if parameters else None)
    if as_json:
        click.echo(json.dumps(_json_safe(rep)))
        return
    ob = rep["objective"]
    click.echo(f"mean NRMSE on {', '.join(rep['train'])}: {ob['train_before']:.4f} -> {ob['train_after']:.4f}")
    click.echo(f"held out {', '.join(rep['holdout'])}: {ob['holdout_before']:.4f} -> {ob['holdout_after']:.4f}")
    for name, s in rep["scenarios"].items():
        chans = "  ".join(f"{c.split('_')[-1]} {s['before']['channels'][c] or float('nan'):.2f}->"
                          f"{s['after']['channels'][c] or float('nan'):.2f}" for c in s["before"]["channels"])
        click.echo(f"  {name}: {chans}")
    click.echo(f"{rep['evaluations']} evaluations in {rep['wall_time_s']:.0f} s; wrote {out_yaml}")


@main.command("omct")
@click.option("--platform", default=None, help="platform: a profile name (paper, full-size), profile folder or a platform geometry YAML (default: paper)")
@click.option("--washout", "washout_yaml", type=click.Path(dir_okay=False), default=None,
              help="washout YAML (default: the platform profile's own washout)")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="out/omct", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="print omct.json to stdout")
@click.option("--test", "tests", multiple=True, help="run only these tests (default: all ten)")
@click.option("--frequency", "frequencies", multiple=True, type=float,
              help="run only at these frequencies, rad/s (default: the twelve of the standard)")
@click.option("--workers", type=int, default=None, help="worker processes (default: one per core)")
@click.option("--amplitude-scale", type=float, default=1.0, show_default=True,
              help="multiply every input amplitude (1.0: 1.25 x the perception threshold)")
@click.option("--no-plots", is_flag=True, help="skip the Bode figures")
def omct_cmd(platform, washout_yaml, out_dir, as_json, tests, frequencies, workers, amplitude_scale, no_plots):
    """Objective Motion Cueing Test (ICAO 9625 Att. F): gain and phase of the whole chain, ten tests."""
    from motioncue.flight.omct import run_omct

    rep = run_omct(platform, washout_yaml, out_dir, tests=list(tests) or None, frequencies=list(frequencies) or None,
                   workers=workers,
                   progress=not as_json, plots=not no_plots, amplitude_scale=amplitude_scale)
    if as_json:
        click.echo(json.dumps(_json_safe(rep)))
        return
    for t in rep["tests"]:
        hits = sum(t["limits_hit"])
        click.echo(f"{t['name']:15s} gain {t['gain'][0]:9.3g} .. {t['gain'][-1]:9.3g}  phase {t['phase_deg'][0]:7.1f} .. "
                   f"{t['phase_deg'][-1]:7.1f} deg  limits hit at {hits} of {len(t['gain'])} frequencies")
    click.echo(f"{len(rep['tests'])} tests in {rep['wall_time_s']:.1f} s; outputs in {out_dir}")


# ---------------------------------------------------------------- zenoh service
@main.command("router")
@click.option("--listen", "listen", multiple=True, help="endpoint(s) to listen on (default tcp/127.0.0.1:7447)")
@click.option("--zenoh-config", type=click.Path(dir_okay=False), default=None, help="zenohd-compatible JSON5 config")
@click.option("--exit-with-parent", is_flag=True, help="stop when the parent process dies (supervised runs)")
@click.option("--secure", is_flag=True, help="refuse unauthenticated sessions; only the controller may put leg commands")
@click.option("--credentials", type=click.Path(dir_okay=False), default=None,
              help="with --secure: user:password dictionary file")
@click.option("--controller-user", "controller_users", multiple=True, default=("controller",), show_default=True,
              help="with --secure: the user(s) allowed to put on motioncue/*/legs/command")
@click.option("--realtime/--no-realtime", default=False, show_default=True,
              help="run the process's zenoh and main threads SCHED_FIFO when permitted (docs/performance.md); "
                   "the controller's 1 kHz loop thread (controller.yaml realtime:) and the simulated plant's "
                   "command thread are real time either way")
@click.option("--user", default=None,
              help="user this router logs in as where it connects (e.g. the sim host's router to the motion "
                   "host's); or MOTIONCUE_ZENOH_USER")
@click.option("--password-file", type=click.Path(dir_okay=False), default=None,
              help="file holding that user's password; or MOTIONCUE_ZENOH_PASSWORD")
def router_cmd(listen, zenoh_config, exit_with_parent, secure, credentials, controller_users, realtime, user,
               password_file):
    """Run a zenoh router (zenoh's own router core, in this Python process)."""
    from motioncue.service.router import run_router
    from motioncue.service.security import credentials_from

    if secure and not credentials:
        _fail("--secure needs --credentials FILE (user:password lines)")
    if credentials and not secure:
        _fail("--credentials only applies with --secure")
    if secure:
        from motioncue.service.security import access_control, read_users

        access_control(read_users(credentials), tuple(controller_users))   # validate before opening
    user, password = credentials_from(user, password_file)
    sys.exit(run_router(list(listen) or None, zenoh_config, exit_with_parent,
                        credentials if secure else None, tuple(controller_users), realtime, user, password))


@main.command("certs")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="output folder, e.g. /etc/motioncue/tls (created if missing)")
@click.option("--hosts", default="sim-host,motion-host", show_default=True,
              help="comma-separated host names; each gets HOST.pem and HOST.key")
@click.option("--days", type=int, default=365, show_default=True, help="validity of every certificate (days)")
@click.option("--address", "addresses", multiple=True, metavar="HOST=IP",
              help="an IP address for HOST's certificate (repeatable; replaces the default: sim-host 192.0.2.10, "
                   "motion-host 192.0.2.20)")
@click.option("--force", is_flag=True, help="replace existing files of the same names")
def certs_cmd(out_dir, hosts, days, addresses, force):
    """Generate a private CA and a certificate and key per host for zenoh's mutual TLS.

    Writes ca.pem, HOST.pem and HOST.key (keys mode 0600) for the routers' TLS link
    (deploy/zenoh/*-secure.json5). The CA's own key is not kept. For a lab or a first install;
    deploy/README.md says how to use your own PKI instead.
    """
    from motioncue.service.certs import generate

    names = [h.strip() for h in hosts.split(",") if h.strip()]
    extra: dict[str, list[str]] = {}
    for a in addresses:
        host, sep, ip = a.partition("=")
        if not sep or not host or not ip:
            _fail(f"--address {a!r}: expected HOST=IP")
        extra.setdefault(host, []).append(ip)
    issued = generate(out_dir, names, days, extra, overwrite=force)
    click.echo(f"CA certificate {issued.ca_pem}", err=True)
    for h, (cert, key) in issued.hosts.items():
        click.echo(f"{h}: certificate {cert}, key {key}", err=True)


main.add_command(stage_cmd)        # its options and its run: motioncue.service.stages (the zygote runs it too)


@main.command("up")
@click.argument("scenario", required=False)
@click.option("--washout", "washout_yaml", type=click.Path(dir_okay=False), default=None,
              help="washout YAML, only the keys it changes")
@_set_option()
@click.option("--connect", "endpoint", default="tcp/127.0.0.1:7447", show_default=True, help="router endpoint")
@click.option("--rig", default="sim", show_default=True)
@click.option("--no-plant", is_flag=True, help="do not start the simulated plant (hardware publishes legs/measured)")
@click.option("--restart", is_flag=True, help="restart a stage that dies (the controller fades meanwhile)")
@click.option("--log-dir", type=click.Path(file_okay=False), default=None, help="one log file per stage")
@click.option("--effects", "effects_yaml", type=click.Path(dir_okay=False), default=None,
              help="motion effects YAML (live-tunable on config/effects; default: no effects)")
@_login_options
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: full-size]")
@click.option("--source", default=None, metavar="SPEC",
              help="the motion source: jsbsim:SCENARIO (default), flightgear:udp://HOST:PORT, xplane:udp://HOST:PORT, "
                   "replay:FILE, zenoh (motioncue sources)")
@click.option("--console", "console", is_flag=True, help="also serve the operator's console (motioncue console)")
@click.option("--console-listen", default=CONSOLE_LISTEN, show_default=True, metavar="HOST:PORT",
              help="with --console: the console's address")
@click.option("--operators", type=click.Path(dir_okay=False), default=None,
              help="with --console: the operators' user:password file (default: one operator, password printed)")
@click.option("--record", "record", default=None, metavar="FILE.mcap",
              help="record every key of the rig to this MCAP file until the service stops (docs/recordings.md)")
def up_cmd(scenario, washout_yaml, sets, endpoint, rig, no_plant, restart, log_dir, effects_yaml, user,
           password_file, platform, source, console, console_listen, operators, record):
    """Start the router (unless reachable) and every stage, supervised, until Ctrl-C.

    SIGINT or SIGTERM at any moment parks the platform and stops every stage; exit code
    130 (SIGINT) or 143 (SIGTERM). The controller's modes (raising, ready, engaged, ...) are
    printed on stderr as they change. With --user, a router started here is secured with that
    login and every stage logs in with it.
    """
    from motioncue.service.supervisor import StopRequest

    stop = StopRequest().install()
    console_argv = None
    if console:
        console_argv = ["console", "--listen", console_listen, "--connect", endpoint, "--rig", rig,
                        "--platform", str(platform or "full-size")] + (["--operators", operators] if operators else [])
    try:
        from motioncue.flight.up import UpOptions, run_up

        opts = UpOptions(scenario=scenario, washout_yaml=washout_yaml, sets=sets, endpoint=endpoint, rig=rig,
                         no_plant=no_plant, restart=restart, log_dir=log_dir, effects_yaml=effects_yaml,
                         platform=platform, source=source, console_argv=console_argv, record=record, user=user,
                         password_file=password_file)
        run_up(stop, opts, say=lambda m: click.echo(m, err=True))
    finally:
        stop.restore()
    sys.exit(stop.exit_code)


@main.command("console")
@click.option("--listen", default=CONSOLE_LISTEN, show_default=True, metavar="HOST:PORT",
              help="the web server's address (loopback unless you name another; then a warning)")
@click.option("--connect", "connect", multiple=True, help="router endpoint(s) (default tcp/127.0.0.1:7447)")
@click.option("--rig", default="sim", show_default=True, help="the rig shown first (the page lists every rig)")
@click.option("--operators", type=click.Path(dir_okay=False), default=None,
              help="user:password file of the operators who may act (e-stop, washout); default: one operator "
                   "'operator' with a random password printed on stderr")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: full-size, as up]")
@click.option("--frame-rate", "frame_hz", type=click.FloatRange(min=1, max=120), default=40.0, show_default=True,
              help="frames per second pushed to the page")
@_login_options
def console_cmd(listen, connect, rig, operators, platform, frame_hz, user, password_file):
    """Serve the operator's console: a web page of the running rig (docs/console.md).

    The rig in 3D from the measured leg lengths (the commanded pose as a ghost), the mode, each
    stage's health and rate, clamp counters, cue and voltage traces, e-stop and release buttons
    (as motioncue estop), live washout tuning. Fed from zenoh as a client session (with --user
    and --password-file on a secured router); actions need an operator login (--operators).
    """
    from motioncue.service.console.run import ConsoleOptions, run_console

    auth = _login(user, password_file)
    opts = ConsoleOptions(listen=listen, connect=tuple(connect), rig=rig, operators=operators, platform=platform,
                          frame_hz=frame_hz)
    sys.exit(run_console(opts, auth))


@main.command("record")
@click.argument("file", metavar="FILE.mcap")
@click.option("--connect", "connect", multiple=True, help="router endpoint(s) (default tcp/127.0.0.1:7447)")
@click.option("--rig", default="sim", show_default=True, help="rig name in the zenoh keys")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
              help="stop after S wall-clock seconds (default: until Ctrl-C)")
@_login_options
def record_cmd(file, connect, rig, duration, user, password_file):
    """Record every key of a rig (motioncue/RIG/**) to an MCAP file, until Ctrl-C or --duration.

    One channel per zenoh key (the key is the topic), JSON messages with JSON schemas, field
    names with their units as on the wire; opens in Foxglove and PlotJuggler (docs/recordings.md).
    The file is written under a temporary name and renamed when complete: Ctrl-C (or SIGTERM)
    finishes it cleanly (exit code 130 / 143), an error leaves no file.
    """
    from motioncue.flight.recording import McapRecordingWriter, check_record_path
    from motioncue.flight.recorder import record_keys
    from motioncue.service.supervisor import StopRequest
    from motioncue.service.transport import Keys, open_session

    keys = Keys(rig)
    check_record_path(file, "record")
    auth = _login(user, password_file)
    stop = StopRequest().install()
    try:
        with open_session("client", list(connect) or None, **auth) as session:
            with McapRecordingWriter(file, {"rig": rig, "command": "record"}) as w:
                click.echo(f"motioncue: recording {keys.key('**')} to {file}"
                           + (f" for {duration:g} s" if duration else "; Ctrl-C ends it"), err=True)
                took = record_keys(session, keys, w, stop, duration,
                                   say=lambda m: click.echo(f"motioncue: {m}", err=True))
        click.echo(f"motioncue: recorded {w.n_messages} messages on {len(w.counts)} keys in {took:.1f} s to {file}",
                   err=True)
    finally:
        stop.restore()
    if stop.signum:
        sys.exit(stop.exit_code)


@main.command("listen")
@click.argument("key")
@click.option("--json", "as_json", is_flag=True, help="one JSON object per line")
@click.option("--count", type=int, default=None, help="stop after N samples")
@click.option("--duration", type=float, default=None, help="stop after S seconds")
@click.option("--connect", "connect", multiple=True, help="router endpoint(s) (default tcp/127.0.0.1:7447)")
@click.option("--rig", default="sim", show_default=True)
@_login_options
def listen_cmd(key, as_json, count, duration, connect, rig, user, password_file):
    """Decode and print samples of KEY (full key, or a suffix such as legs/command)."""
    from motioncue.service.listen import listen

    auth = _login(user, password_file)
    out = click.get_text_stream("stdout")

    def emit(batch: list[dict]) -> None:
        out.write("\n".join(json.dumps(d) if as_json else " ".join(f"{a}={v}" for a, v in d.items()) for d in batch)
                  + "\n")
        out.flush()

    listen(key, emit, rig=rig, connect=list(connect) or None, auth=auth, count=count, duration_s=duration,
           warn=lambda m: click.echo(m, err=True))


ESTOP_TIMEOUT_S = 5.0


@main.command("estop")
@click.option("--release", is_flag=True, help="release the e-stop (the platform raises again)")
@click.option("--connect", "connect", multiple=True, help="router endpoint(s) (default tcp/127.0.0.1:7447)")
@click.option("--rig", default="sim", show_default=True)
@click.option("--timeout", "timeout_s", type=click.FloatRange(min=0.1), default=ESTOP_TIMEOUT_S, show_default=True,
              help="seconds to wait for the controller's acknowledgement; none in time: exit code 4")
@_login_options
def estop_cmd(release, connect, rig, timeout_s, user, password_file):
    """Engage (or release) the emergency stop: the controller parks the platform in a controlled way.

    Waits for the controller's acknowledgement on legs/command: mode ESTOP without
    FLAG_MEASUREMENT_LOST (mode ESTOP with that flag is 0 V for lost measurements, not an
    e-stop descent; docs/wire-format.md); on --release, a mode other than ESTOP. Exit code 0
    when acknowledged, 4 when no acknowledgement came within --timeout, 3 when no session
    could be opened (no router, or the login refused).
    """
    from motioncue.service.estop import request_estop
    from motioncue.service.transport import Keys, open_session

    auth = _login(user, password_file)
    keys = Keys(rig)
    with open_session("client", list(connect) or None, **auth) as session:
        res = request_estop(session, keys, not release, timeout_s)
    if res.acknowledged:
        click.echo(res.message(keys), err=True)
        return
    _fail(res.message(keys), EXIT_NO_ACK)


@main.command("bench")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
@click.option("--quick", is_flag=True, help="shorter runs (a smoke test, not figures to quote)")
@click.option("--runs", type=click.IntRange(1, 9), default=1, show_default=True,
              help="run the whole bench this many times and report each figure's median (the 2-core VM is noisy)")
@_login_options
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("--compare", "compare_json", type=click.Path(dir_okay=False), default=None, metavar="OLD.json",
              help="after the run, print each figure against a saved run (the output of bench --json) and flag "
                   f"one more than {REGRESSION_TOLERANCE_PCT} % worse; exit code {EXIT_REGRESSED} if any is")
def bench_cmd(as_json, quick, runs, user, password_file, platform, compare_json):
    """Measure speed in one run: JSBSim, pipeline, stages, zenoh hop, chain latency, 1 kHz loop, IK.

    The zenoh figures use a router of its own on a free loopback port; with --user it is
    secured with that login and every session and stage logs in (the secured transport's cost).

    --runs N: the whole bench N times, each figure the median of the N (``runs`` in the JSON);
    docs/figures/bench/last.json is such a run, rendered into docs/performance.md.

    --compare OLD.json: every figure against the saved run, the change in the worse direction
    (steps/s and ratios are better higher, times, missed periods and voltage steps lower), a
    figure more than 20 % worse flagged REGRESSED, then exit code 5 (0 when none is; a figure
    missing from this run is reported, not counted). With --json the object also has
    ``comparison``: {``regressed``, ``rows``}.
    """
    from motioncue.bench import compare_bench, format_bench, format_comparison, load_bench_json, median_of_runs, run_bench

    old = load_bench_json(compare_json) if compare_json else None
    login = _login(user, password_file)
    r = median_of_runs([run_bench(quick=quick, platform=platform, **login) for _ in range(runs)])
    rows = compare_bench(old, r) if old is not None else None
    if as_json:
        if rows is not None:
            r["comparison"] = {"saved": str(compare_json), "rows": rows,
                               "regressed": [x["key"] for x in rows if x["status"] == "regressed"]}
        click.echo(json.dumps(r))
    else:
        lines = format_bench(r)
        if rows is not None:
            lines += [f"against {compare_json}:", *format_comparison(rows)]
        for line in lines:
            click.echo(line)
    if rows is not None and any(x["status"] == "regressed" for x in rows):
        sys.exit(EXIT_REGRESSED)


if __name__ == "__main__":  # pragma: no cover
    main()
