"""``motioncue fly``: one flight through the cueing chain, checked, flown, summarised and written.

Everything is checked before anything moves: the flags' combinations, the recording path, the
washout (``optimal`` is refused for a live source), the scenario or source (a JSBSim scenario
is loaded once, and refused here if it cannot fly), the platform profile, the control log's
path and the effects file; over zenoh the stages' zygote compiles meanwhile. Then, for the
``optimal`` washout, the offline optimum of the known flight (solved, or from the cache); the
flight, in this process (:func:`motioncue.flight.inprocess.fly`) or over zenoh
(:func:`motioncue.flight.zenoh_runner.fly_zenoh`); with effects, the in-process reference
flights; the summary, the output folder and the report. Stderr lines go to ``say(text)``,
stdout lines to ``out(text)`` (the CLI: click.echo); a refusal is a :class:`FlyError` that
carries its exit code.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motioncue.errors import MotioncueError


@dataclass
class FlyOptions:
    """What ``motioncue fly`` flies (its flags; ``user``, ``password_file``: the zenoh login of every
    session and stage, or MOTIONCUE_ZENOH_USER / _PASSWORD)."""

    scenario: str | None = None
    washout_yaml: str | None = None
    sets: tuple = ()
    out_dir: str | None = None
    fast: bool = False
    transport: str | None = None
    as_json: bool = False
    no_plots: bool = False
    config: str | None = None
    platform: str | None = None
    duration: float | None = None
    endpoint: str = "tcp/127.0.0.1:7447"
    rig: str = "sim"
    log_control: str | None = None
    effects_yaml: str | None = None
    stage_logs: str | None = None
    source: str | None = None
    record: str | None = None
    user: str | None = None
    password_file: str | None = None

    @property
    def inprocess(self) -> bool:
        """Does the flight run in this process (``--fast`` without ``--transport zenoh``)?"""
        return bool(self.fast) and self.transport in (None, "inprocess")


class FlyError(MotioncueError):
    """A flight refused or ended without output; the CLI says the message and exits with ``exit_code``."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class _Flight:
    """The flight as it is prepared: its source, files, configurations and (``optimal``) the optimum."""

    sc: Any                    # the scenario (a replay's: the recording's)
    src: Any                   # what flies: the scenario, the Replay, or a live source's Scenario
    spec: Any                  # the SourceSpec of --source (not jsbsim), or None
    source_text: str
    word: str | None           # the bare --washout word (classical, mpc, optimal), or None
    washout_path: str | None
    platform: str
    rg: Any = None
    wcfg: Any = None
    pcfg: Any = None
    auth: dict | None = None
    fx_cfg: Any = None
    fx: Any = None
    dt: float = 0.0
    timing: tuple | None = None
    final: Path | None = None
    prep: Any = None           # the optimum (flight.optimal.prepare), or None
    fly_cfg: Any = None        # the washout flown (the optimum's precomputed one, or wcfg)
    fly_path: str | None = None
    fly_sets: tuple = ()
    flown: Any = None


def _check_flags(opts: FlyOptions) -> None:
    """Refuse flags that do not go together, and a recording that cannot be made, before anything."""
    if opts.transport is not None and not opts.fast:
        raise FlyError("--transport only applies with --fast (the default run is real time over zenoh)")
    if opts.stage_logs is not None and opts.inprocess:
        raise FlyError("--stage-logs only applies over zenoh (the default run, or --fast --transport zenoh)")
    if opts.record is not None:
        from motioncue.flight.recording import check_record_path

        if opts.inprocess:
            raise FlyError("--record records the zenoh keys the stages publish; an in-process --fast flight "
                           "publishes none (its aircraft attitude, altitude, airspeed, controller modes and "
                           "wall-clock stamps are not kept): use --fast --transport zenoh for the same flight "
                           "(lockstep, deterministic)")
        check_record_path(opts.record)


def _washout_choice(opts: FlyOptions, platform: str) -> tuple[str | None, str | None]:
    """(the bare --washout word or None, the washout file or None: the profile's); ``optimal`` refused live."""
    from motioncue.cueing.washout import load_washout_config
    from motioncue.flight.selection import WASHOUT_WORDS, profile_word_path

    w = opts.washout_yaml
    word = w if w in WASHOUT_WORDS and not Path(w).is_file() else None
    washout_path = profile_word_path(word, platform) if word else w
    if (washout_path is not None and load_washout_config(washout_path, overrides=opts.sets).algorithm == "optimal"
            and opts.source):
        from motioncue.cueing.sources import parse_source
        from motioncue.flight.optimal import refuse_live

        refuse_live(parse_source(opts.source))      # before the other refusals: this is the reason
    return word, washout_path


def _flight_source(opts: FlyOptions):
    """(scenario or motion source, live SourceSpec or None, spec text) of fly's arguments; refusals name why."""
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.cueing.sources import parse_source

    scenario, source = opts.scenario, opts.source
    spec = parse_source(source) if source else None
    if spec is not None and scenario:
        raise FlyError(f"give a scenario or --source, not both (got {scenario!r} and --source {source!r})")
    if spec is None or spec.kind == "jsbsim":
        sc = resolve_scenario(spec.target if spec is not None else scenario)
        return sc, None, f"jsbsim:{sc.name}"
    if opts.effects_yaml:
        raise FlyError(f"--effects needs a JSBSim scenario (its effect inputs); --source {spec.text} has none")
    if spec.kind == "replay":
        from motioncue.cueing.sources import make_replay

        return make_replay(spec), spec, spec.text
    if opts.fast:
        raise FlyError(f"--source {spec.text} is live: it runs in real time (--fast needs a flight known in "
                       f"advance: jsbsim:SCENARIO or replay:FILE)")
    from motioncue.cueing.fdm import Scenario

    name = spec.kind if spec.kind == "zenoh" else f"{spec.kind}-{spec.port}"
    return Scenario(name, Path(spec.text), f"live source {spec.text}", spec.kind), spec, spec.text


def _probe_scenario(sc, effect_inputs: bool, say) -> tuple[float, float]:
    """Load and initialise ``sc`` in JSBSim once (refused here if it cannot fly); its FDM step and end time (s).

    What the loaded copy of the script left out (its file output) is said as a note.
    """
    from motioncue.cueing.fdm import FlightDynamics

    probe = FlightDynamics(sc, effect_inputs=effect_inputs)
    try:
        probe.reset()
    finally:
        probe.close()
    if probe.ignored:
        say(f"motioncue: note: {sc.name}: left out of the script (motioncue runs JSBSim without file "
            f"output): {'; '.join(probe.ignored)}")
    return probe.dt_s, probe.end_time_s


def _prepare(stop, opts: FlyOptions, fl: _Flight, say) -> None:
    """The profile, configurations, timing and effects of ``fl``, every file validated; refused if stopped."""
    from motioncue.cueing import FDM_DT_S
    from motioncue.cueing.perception import load_perception
    from motioncue.cueing.washout import load_washout_config
    from motioncue.rig import load_rig
    from motioncue.service.rt import realtime_config
    from motioncue.service.security import session_auth

    fl.rg = load_rig(opts.config, fl.platform)
    realtime_config(fl.rg.design)
    fl.washout_path = fl.washout_path or str(fl.rg.profile.washout_path)
    fl.wcfg = load_washout_config(fl.washout_path, overrides=opts.sets)
    fl.pcfg = load_perception(fl.rg.profile.perception_path)
    fl.auth = session_auth(opts.user, opts.password_file)
    if opts.log_control is not None:
        from motioncue.flight.controllog import check_path

        check_path(opts.log_control)
    if opts.effects_yaml is not None:
        from motioncue.cueing.effects import load_effects_config

        fl.fx_cfg = load_effects_config(opts.effects_yaml)
    if fl.spec is None:
        fl.dt, end_time = _probe_scenario(fl.sc, fl.fx_cfg is not None, say)
        fl.timing = (fl.dt, end_time)
    else:
        fl.dt = fl.src.dt_s if fl.spec.kind == "replay" else FDM_DT_S
        fl.timing = None if fl.spec.is_live else (fl.src.dt_s, fl.src.end_time_s)
    if fl.fx_cfg is not None:
        from motioncue.cueing.effects import EffectsGenerator

        fl.fx = EffectsGenerator(fl.fx_cfg, fl.dt, str(opts.effects_yaml))
    fl.final = Path(opts.out_dir) if opts.out_dir else Path("out") / fl.sc.name
    if stop.is_set():
        raise FlyError(f"interrupted by {stop.name} before the flight started: nothing was flown; nothing "
                       f"written to {fl.final}", stop.exit_code)
    fl.fly_cfg, fl.fly_path, fl.fly_sets = fl.wcfg, fl.washout_path, opts.sets
    fl.flown = fl.sc if fl.spec is None else fl.src


def _optimal(opts: FlyOptions, fl: _Flight, say) -> None:
    """The offline optimum: the known flight once (JSBSim as fast as it goes, or the recording), solved or
    taken from the cache, then flown as a precomputed washout through the normal chain."""
    from motioncue.flight.optimal import prepare, record_known

    known = fl.spec is None
    motion = record_known(fl.sc if known else None, None if known else fl.src, max_duration_s=opts.duration,
                          effect_inputs=fl.fx_cfg is not None, progress=not opts.as_json)
    fl.prep = prepare(motion, fl.wcfg, fl.rg, progress=not opts.as_json)
    say(f"motioncue: optimal washout for {fl.sc.name} on {fl.rg.name}: "
        + ("from the cache" if fl.prep.cache_hit else f"solved in {fl.prep.solve_s:.1f} s")
        + f" ({fl.prep.config.poses})")
    fl.fly_cfg, fl.fly_path, fl.fly_sets, fl.flown = fl.prep.config, str(fl.prep.yaml_path), (), motion


def _run(stop, sup, opts: FlyOptions, fl: _Flight):
    """Fly ``fl``: in this process without a supervisor, else over zenoh; (FlightResult, transport name)."""
    from motioncue.cueing.washout import make_washout

    d, pl = fl.rg.design, fl.rg.platform
    if sup is None:
        from motioncue.flight.inprocess import fly

        res = fly(fl.flown, make_washout(fl.fly_cfg, fl.dt, pl), d, pl, progress=not opts.as_json,
                  max_duration_s=opts.duration, stop=stop.is_set, effects=fl.fx, physical=fl.rg.plant_physics)
        if res.interrupted:
            res.stop_reason = f"interrupted by {stop.name} at t = {res.t[-1] if len(res.t) else 0.0:.1f} s"
        return res, "in-process"
    from motioncue.flight.zenoh_runner import RecordingError, fly_zenoh

    lockstep = bool(opts.fast)
    try:
        res = fly_zenoh(fl.sc, fl.fly_path, d, pl, lockstep=lockstep, endpoint=opts.endpoint, rig=opts.rig,
                        log_dir=opts.stage_logs, duration_s=opts.duration, config=opts.config, platform=fl.platform,
                        progress=True, stop=stop, washout_set=fl.fly_sets,
                        effects_yaml=opts.effects_yaml, source=fl.spec, timing=fl.timing, record=opts.record,
                        supervisor=sup, **fl.auth)
    except RecordingError as exc:
        raise FlyError(f"{exc}; nothing written to {fl.final}", stop.exit_code if stop.signum else 1) from exc
    except RuntimeError as exc:
        raise FlyError(str(exc), stop.exit_code if stop.signum else 2) from exc
    return res, "zenoh-lockstep" if lockstep else "zenoh-realtime"


def _project_relative(p) -> str:
    """A config path as the summaries name it: relative to the project folder when inside it."""
    from motioncue.config import project_dir

    q = Path(p).resolve()
    try:
        return str(q.relative_to(project_dir().resolve()))
    except ValueError:
        return str(p)


def _summary(opts: FlyOptions, fl: _Flight, res, mode: str, say):
    """summary.json's dict and the plotted series of the flight ``res`` (with effects: from the reference flights)."""
    from motioncue.flight.inprocess import summarize

    d, pl = fl.rg.design, fl.rg.platform
    ref = singles = None
    if fl.fx_cfg is not None:
        from motioncue.cueing.washout import make_washout
        from motioncue.flight.effect_summary import counterfactual_flights

        ref, singles = counterfactual_flights(fl.sc, lambda: make_washout(fl.fly_cfg, fl.dt, pl), d, pl, fl.fx_cfg,
                                              res, max_duration_s=opts.duration, physical=fl.rg.plant_physics)
    summary, series = summarize(res, pl, d, fl.pcfg, fl.wcfg.g_mps2)
    summary["platform"] = fl.rg.name
    summary["source"] = fl.source_text
    if getattr(res, "source_status", None) is not None:
        summary["source_status"] = res.source_status
    summary["washout_config"] = (opts.washout_yaml if opts.washout_yaml and not fl.word
                                 else _project_relative(fl.washout_path))
    summary["washout_overrides"] = list(opts.sets)
    if fl.prep is not None:
        summary["optimal"] = fl.prep.summary()
    if fl.fx_cfg is not None:
        from motioncue.flight.effect_summary import add_effects_summary

        add_effects_summary(summary, res, ref, singles, pl, d, fl.pcfg, fl.wcfg.g_mps2)
        summary["effects_config"] = str(opts.effects_yaml)
    summary["voltage_limit_v"] = d.config.voltage_limit_v
    summary["transport"] = mode
    if opts.record is not None:
        summary["recording"] = str(opts.record)
    if summary["measurement_lost_periods"]:
        say(f"motioncue: warning: the controller lost the leg measurements for "
            f"{summary['measurement_lost_periods']} control periods (0 V commanded) and restarted "
            f"{summary['loop_restarts']} time(s): see the controller's log (--stage-logs DIR)")
    if opts.log_control is not None:
        summary["control_log"] = str(opts.log_control)
    return summary, series


def _report(opts: FlyOptions, fl: _Flight, summary: dict, files: list, mode: str, out) -> None:
    """The flight's stdout: summary.json (``--json``), or one line, a line per active effect and the outputs."""
    from motioncue.io import json_clean

    if opts.as_json:
        summary["plots"] = files[2:]
        out(json.dumps(json_clean(summary)))
        return
    out(f"{fl.sc.name} on {fl.rg.name} ({mode}): {summary['duration_s']:.1f} s simulated in "
        f"{summary['wall_time_s']:.2f} s ({summary['realtime_factor']:.1f}x real time); limit violations "
        f"{summary['limit_violations']}; clamp events {summary['clamp_events']}; max stroke usage "
        f"{summary['max_stroke_usage']:.1%}; max |u| {summary['max_abs_voltage_v']:.2f} V")
    for name, e in (summary.get("effects") or {}).items():
        if e["active_s"] > 0:
            pk = e["peak_frequency_hz"]
            out(f"effect {name:16s} active {e['active_s']:6.1f} s  rms {e['rms_accel_mps2']:.3f} m/s^2 at the "
                f"pilot  peak {'-' if pk is None else f'{pk:.1f} Hz'}")
    out(f"outputs in {fl.final}: " + ", ".join(Path(f).name for f in files))


def _fly_prepared(stop, sup, opts: FlyOptions, fl: _Flight, say, out) -> int:
    """:func:`run_fly` once the source is known and (over zenoh) the supervisor's zygote is starting."""
    from motioncue.flight.inprocess import write_outputs

    _prepare(stop, opts, fl, say)
    if fl.wcfg.algorithm == "optimal":
        _optimal(opts, fl, say)
    res, mode = _run(stop, sup, opts, fl)
    if res.interrupted and not len(res.t):
        raise FlyError(f"{res.stop_reason}: nothing was flown; nothing written to {fl.final}",
                       stop.exit_code if stop.signum else 1)
    if opts.record is not None:
        say(f"motioncue: recorded every key of rig {opts.rig} to {opts.record} (docs/recordings.md)")
    summary, series = _summary(opts, fl, res, mode, say)
    files = write_outputs(fl.final, res, summary, series, fl.rg.platform, plots=not opts.no_plots,
                          control_log=opts.log_control)
    _report(opts, fl, summary, files, mode, out)
    for note in summary["notes"]:
        say(f"motioncue: note: {note}")
    if res.interrupted:
        say(f"motioncue: {res.stop_reason}: wrote the {summary['duration_s']:.1f} s flown (of "
            f"{summary['scenario_duration_s']:.1f} s) to {fl.final}")
        return stop.exit_code if stop.signum else 1
    return stop.exit_code if stop.signum else 0      # a signal after the flight: it was written whole


def run_fly(stop, opts: FlyOptions, say, out) -> int:
    """Fly ``opts`` until its end or ``stop`` (a :class:`~motioncue.service.supervisor.StopRequest`); the exit code.

    0 for a whole flight; for one cut short, what was flown is written and the code is 1 (a stage
    died) or the signal's (130 SIGINT, 143 SIGTERM), likewise for a signal after a whole flight.
    A bad flag, file, scenario or source is refused (:class:`~motioncue.errors.MotioncueError`, a
    :class:`FlyError` with its exit code) before anything moves.
    """
    from motioncue.rig import FLIGHT_PROFILE

    _check_flags(opts)
    platform = opts.platform or FLIGHT_PROFILE
    word, washout_path = _washout_choice(opts, platform)
    src, spec, source_text = _flight_source(opts)
    sc = src if spec is None else src.scenario if spec.kind == "replay" else src
    fl = _Flight(sc, src, spec, source_text, word, washout_path, platform)
    sup = None
    if not opts.inprocess:
        from motioncue.service.security import session_auth
        from motioncue.service.supervisor import Supervisor

        # the stages' zygote imports and compiles while this process checks and prepares the flight
        sup = Supervisor(opts.endpoint, opts.rig, log_dir=opts.stage_logs, quiet=opts.stage_logs is None,
                         **session_auth(opts.user, opts.password_file))
        sup.preload(platform=platform, config=opts.config)
    try:
        return _fly_prepared(stop, sup, opts, fl, say, out)
    except BaseException:
        if sup is not None:
            sup.close()
        raise
