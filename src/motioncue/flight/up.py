"""``motioncue up``: the whole service, supervised until stopped.

Everything is checked before anything starts (the source or scenario, the platform profile,
the washout and effects files, the recording path); then the router (unless reachable) and the
zygote's warm-up on the rig, whose load of the rig (design, platform, plant) is the rig's check:
its error refuses the run before any stage starts; then the stages in order (plant, controller,
kinematics, washout, fdm; forked from the zygote) and the console; then a loop that reports
the controller's mode changes and dead stages (restarted with ``restart``) and drains the
recording, until ``stop``; then the park and the shutdown.
What it has to say goes to ``say(text)`` (the CLI: stderr).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from motioncue.errors import MotioncueError
from motioncue.service import wire
from motioncue.service.supervisor import Supervisor, refuse_busy_rig
from motioncue.service.transport import Keys, Ring, open_session


@dataclass
class UpOptions:
    """What ``motioncue up`` runs (its flags; ``console_argv``: the console's command line, or None;
    ``user``, ``password_file``: the zenoh login of every session and stage, or MOTIONCUE_ZENOH_USER / _PASSWORD)."""

    scenario: str | None = None
    washout_yaml: str | None = None
    sets: tuple = ()
    endpoint: str = "tcp/127.0.0.1:7447"
    rig: str = "sim"
    no_plant: bool = False
    restart: bool = False
    log_dir: str | None = None
    effects_yaml: str | None = None
    platform: str | None = None
    source: str | None = None
    console_argv: list[str] | None = None
    record: str | None = None
    user: str | None = None
    password_file: str | None = None


class ModeWatch:
    """The controller's leg commands on the rig, polled: counts them and reports each change of mode."""

    def __init__(self, say):
        self.say = say
        self.ring = Ring()
        self.commands = 0
        self.mode = None

    def subscribe(self, session, keys: Keys) -> None:
        """Subscribe to ``keys``' leg commands on ``session`` (the newest one kept)."""
        self.ring.sub = session.declare_subscriber(keys.legs_command, self.ring.handler())

    def poll(self) -> None:
        """Take the newest leg command (if any) and say the controller's mode when it changed."""
        b = self.ring.take() if self.ring.sub is not None else None
        if b is None:
            return
        try:
            m = wire.decode(b, wire.MsgType.LEGS_COMMAND)[1].mode
        except wire.WireError:
            return
        self.commands += 1
        if m != self.mode:
            self.mode = m
            self.say(f"controller: {m.name}")

    def close(self) -> None:
        """Undeclare the subscriber."""
        if self.ring.sub is not None:
            self.ring.sub.undeclare()


def _fdm_source(opts: UpOptions) -> list[str]:
    """The fdm stage's flags for the scenario or source of ``opts``, refused before anything starts."""
    from motioncue.cueing.fdm import check_scenario, resolve_scenario
    from motioncue.cueing.sources import parse_source

    spec = parse_source(opts.source) if opts.source else None
    if spec is not None and opts.scenario:
        raise MotioncueError(f"give a scenario or --source, not both (got {opts.scenario!r} and --source {opts.source!r})")
    if spec is not None and spec.kind != "jsbsim" and opts.effects_yaml:
        raise MotioncueError(f"--effects needs a JSBSim scenario (its effect inputs); --source {spec.text} has none")
    if spec is not None and spec.kind == "replay":
        from motioncue.cueing.sources import make_replay

        make_replay(spec)                  # refuse a bad file before anything starts
    sc = check_scenario(resolve_scenario(spec.target if spec is not None and spec.kind == "jsbsim" else opts.scenario))
    return ["--source", spec.text] if spec is not None and spec.kind != "jsbsim" else ["--scenario", str(sc.script)]


def _check_files(opts: UpOptions, platform: str) -> str:
    """The profile, washout, effects and recording path checked (before anything starts): the washout file."""
    from motioncue.cueing.washout import load_washout_config
    from motioncue.profiles import resolve_profile

    prof, _ = resolve_profile(platform)
    washout_yaml = opts.washout_yaml or str(prof.washout_path)
    load_washout_config(washout_yaml, overrides=opts.sets)
    if opts.effects_yaml is not None:
        from motioncue.cueing.effects import load_effects_config

        load_effects_config(opts.effects_yaml)
    if opts.record is not None:
        from motioncue.flight.recording import check_record_path

        check_record_path(opts.record)
    return washout_yaml


def _check_rig(sup, platform: str) -> dict:
    """The rig (controller design, platform, plant) checked before any stage starts: its facts.

    It is the one the stages' zygote loads for them (its error raised here as if loaded here);
    only without a zygote does this process load it. Loading it here as well kept both cores
    busy while the zygote imported: the first ENGAGED came that much later (issue 28).
    """
    rg = sup.preloaded_rig()
    if rg is None:
        from motioncue.rig import rig_facts
        from motioncue.service.rt import checked_rig

        rg = rig_facts(checked_rig(None, platform))
    return rg


def _tap(session, rig: str, record):
    """up's MCAP recording: a KeyTap of the rig writing to ``record``."""
    from motioncue.flight.recorder import KeyTap
    from motioncue.flight.recording import McapRecordingWriter

    writer = McapRecordingWriter(record, {"rig": rig, "command": "up"})
    try:
        return KeyTap(session, Keys(rig), writer)
    except BaseException:
        writer.abort()
        raise


def _start(sup, stop, opts: UpOptions, prof: list[str], washout_yaml: str, fdm_src: list[str]) -> None:
    """Start every stage in order (and the console), unless a stop comes first."""
    from motioncue.cueing import FDM_DT_S
    from motioncue.cueing.lookahead import stage_args

    fx = ["--effects", opts.effects_yaml] if opts.effects_yaml else []
    starts = ([("plant", prof)] if not opts.no_plant else []) + [
        ("controller", prof), ("kinematics", prof),
        ("washout", prof + ["--washout", washout_yaml] + [x for kv in opts.sets for x in ("--set", kv)] + fx),
        ("fdm", fdm_src + (["--effect-inputs"] if opts.effects_yaml else [])
         + (stage_args(washout_yaml, opts.sets, FDM_DT_S) if fdm_src[0] == "--scenario" else []))]
    for name, extra in starts:
        if stop.is_set():
            return
        sup.start_stage(name, extra)
    if opts.console_argv is not None and not stop.is_set():
        sup.start_process("console", opts.console_argv)


def _supervise(sup, stop, restart: bool, watch: ModeWatch, tap, say) -> None:
    """Until ``stop``: report dead stages (restarting them with ``restart``), mode changes, and record; while the
    stages' zygote compiles their kernels (a cold cache), say so once."""
    told = False
    while not stop.is_set():
        z = sup.zygote
        if not told and z is not None and z.cold and z.warming:
            say(z.COMPILE_NOTICE)
            told = True
        for n, rc in sup.poll():
            if n == "fdm" and rc == 0:
                say("fdm: the source ended; the platform fades to neutral (Ctrl-C parks and stops)")
                continue
            say(f"stage {n} exited with code {rc}; the controller keeps the platform safe")
            if restart and n != "router":
                sup.restart(n)
                say(f"restarted {n}")
        watch.poll()
        if tap is not None:
            tap.drain(max_s=0.1)
        stop.wait(0.05)          # a mode change is printed within 50 ms (motioncue bench times them)


def _stop_all(sup, stop, watch: ModeWatch, tap, session, say) -> None:
    """Park the platform and stop every stage; finish the recording; say how long it took."""
    say(f"{stop.name}: parking the platform, then stopping every stage" if stop.signum
        else "stopping: parking the platform, then every stage")
    t0 = time.monotonic()
    killed = sup.shutdown(controller_commanded=lambda: watch.poll() or watch.commands > 0,
                          on_wait=lambda: (watch.poll(), tap is not None and tap.drain(max_s=0.05)))
    if tap is not None:
        from motioncue.flight.recorder import finish_tap

        finish_tap(tap, say)
        say(f"recorded {tap.writer.n_messages} messages on {len(tap.writer.counts)} keys to {tap.writer.finish()}")
    watch.close()
    if session is not None:
        session.close()
    sup.close()
    say(f"every stage stopped after {time.monotonic() - t0:.1f} s"
        + (f"; controller's last mode {watch.mode.name}" if watch.mode is not None else "")
        + (f" (killed: {', '.join(killed)})" if killed else ""))


def run_up(stop, opts: UpOptions, say) -> None:
    """Run the service of ``opts`` until ``stop`` (a :class:`~motioncue.service.supervisor.StopRequest`) is set.

    A bad scenario, source, login or file is refused (:class:`~motioncue.errors.MotioncueError`)
    before anything starts.
    """
    from motioncue.profiles import FLIGHT_PROFILE
    from motioncue.service.security import session_auth

    fdm_src = _fdm_source(opts)
    platform = opts.platform or FLIGHT_PROFILE
    auth = session_auth(opts.user, opts.password_file)
    washout_yaml = _check_files(opts, platform)        # the files, before anything starts
    sup = Supervisor(opts.endpoint, opts.rig, log_dir=opts.log_dir, **auth)
    sup.preload(platform=platform)         # the router, and the zygote's warm-up on this rig
    try:
        rg = _check_rig(sup, platform)     # the rig, as the zygote loaded it, before any stage starts
    except BaseException:
        sup.close()
        raise
    say(f"platform {rg['name']} ({rg['plant_kind']} plant)")
    watch, session, tap = ModeWatch(say), None, None
    try:
        own = sup.start_router()
        say(f"router {'started' if own else 'reachable'} at {opts.endpoint}")
        session = open_session("client", [opts.endpoint], **auth)       # fails here, clearly, on a refused login
        refuse_busy_rig(session, Keys(opts.rig), opts.endpoint)        # a second service on this rig: refused
        watch.subscribe(session, Keys(opts.rig))
        if opts.record is not None:
            tap = _tap(session, opts.rig, opts.record)
        _start(sup, stop, opts, ["--platform", str(platform)], washout_yaml, fdm_src)
        _supervise(sup, stop, opts.restart, watch, tap, say)
    finally:
        _stop_all(sup, stop, watch, tap, session, say)
