"""``motioncue stage NAME``: the command's options, then one call (:func:`~motioncue.service.stages.run_stage`).

One click command for both ways a stage starts: the CLI registers it (``motioncue stage``, a
fresh interpreter) and the stages' zygote runs it in each forked child (:func:`run_argv`), so
the options, messages and exit codes are the same either way.
"""

from __future__ import annotations

import sys

import click

from motioncue.cueing import FDM_DT_S
from motioncue.service.cmdline import PLATFORM_HELP, ReportErrors, login_options, set_option
from motioncue.service.stages import STAGES, run_stage


class _StageCommand(ReportErrors, click.Command):
    pass


@click.command("stage", cls=_StageCommand, context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("name", type=click.Choice(list(STAGES)))
@click.option("--connect", "connect", multiple=True, help="router endpoint(s) (default tcp/127.0.0.1:7447)")
@click.option("--rig", default="sim", show_default=True, help="rig name in the zenoh keys")
@click.option("--zenoh-config", type=click.Path(dir_okay=False), default=None, help="zenoh JSON5 config")
@click.option("--lockstep", is_flag=True, help="process every sample in order (deterministic batch runs)")
@click.option("--scenario", default=None, help="fdm: scenario name or script path")
@click.option("--duration", type=float, default=None, help="fdm: stop after this many simulated seconds")
@click.option("--no-wait-ready", is_flag=True, help="fdm: do not wait for the controller to report READY")
@click.option("--source", default=None, metavar="SPEC", help="fdm: the motion source (motioncue sources; default the scenario)")
@click.option("--end-after", "end_after_s", type=float, default=None,
              help="fdm, live source: end after the source has been silent this long (s; default: never)")
@click.option("--washout", "washout_yaml", type=click.Path(dir_okay=False), default=None,
              help="washout: YAML, only the keys it changes")
@set_option("washout stage")
@click.option("--effects", "effects_yaml", type=click.Path(dir_okay=False), default=None,
              help="washout: add the motion effects of this YAML (needs an fdm stage with --effect-inputs)")
@click.option("--effect-inputs", is_flag=True, help="fdm: also publish aircraft/effect_inputs (for --effects)")
@click.option("--lookahead-s", "lookahead_s", type=click.FloatRange(min=0, min_open=True), default=None,
              help="fdm, a JSBSim scenario: also publish aircraft/forecast, the aircraft flown this far ahead (s) "
                   "from its state, controls held (for an MPC washout with predictor.kind: lookahead)")
@click.option("--lookahead-every", "lookahead_every", type=click.IntRange(min=1), default=1, show_default=True,
              help="fdm: forecast on every n-th sample (the MPC's solve)")
@click.option("--dt", "dt_s", type=float, default=FDM_DT_S, show_default=True, help="FDM step (s)")
@click.option("--config", type=click.Path(dir_okay=False), default=None, help="controller YAML")
@click.option("--platform", default=None, help=PLATFORM_HELP + " [default: paper]")
@click.option("--start", type=click.Choice(["parked", "neutral"]), default="parked", help="plant: initial pose")
@click.option("--sensor-noise-m", type=float, default=None, help="plant: leg sensor noise (1-sigma, m)")
@click.option("--exit-with-parent", is_flag=True, help="stop (cleanly) when the parent process dies (supervised runs)")
@login_options
@click.option("--realtime/--no-realtime", default=False, show_default=True,
              help="run the process's zenoh and main threads SCHED_FIFO when permitted (docs/performance.md); "
                   "the controller's 1 kHz loop thread (controller.yaml realtime:) and the simulated plant's "
                   "command thread are real time either way")
def stage_cmd(name, connect, rig, zenoh_config, lockstep, scenario, duration, no_wait_ready, source, end_after_s,
              washout_yaml, sets, effects_yaml, effect_inputs, lookahead_s, lookahead_every, dt_s, config, platform,
              start, sensor_noise_m, exit_with_parent, user, password_file, realtime):
    """Run one stage of the chain as a zenoh node: fdm, washout, kinematics, controller or plant."""
    sys.exit(run_stage(name, connect=list(connect) or None, rig=rig, zenoh_config=zenoh_config, lockstep=lockstep,
                       user=user, password_file=password_file, scenario=scenario, duration=duration,
                       wait_ready=not no_wait_ready, source=source, end_after_s=end_after_s, washout=washout_yaml,
                       washout_set=tuple(sets), effects=effects_yaml, effect_inputs=effect_inputs,
                       lookahead_s=lookahead_s, lookahead_every=lookahead_every, dt_s=dt_s,
                       config=config, platform=platform, start=start, sensor_noise_m=sensor_noise_m,
                       exit_with_parent=exit_with_parent, realtime=realtime))


def run_argv(argv: list[str]) -> None:
    """``motioncue ARGV`` for a stage (``argv``: ``["stage", NAME, ...]``), as the command line runs it; exits."""
    if not argv or argv[0] != "stage":
        raise ValueError(f"not a stage command line: {argv!r}")
    stage_cmd.main(args=list(argv[1:]), prog_name="motioncue stage")
