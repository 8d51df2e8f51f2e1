"""The flight as a service: every stage its own process on zenoh, recorded by the orchestrator.

:func:`fly_zenoh` starts the router (unless one is reachable) and the five stages under a
:class:`~motioncue.service.supervisor.Supervisor`, records every key of the chain, and returns the
same :class:`~motioncue.flight.inprocess.FlightResult` as the in-process path, so the outputs
(log.csv, summary.json, plots) are the same. ``lockstep=True`` is the deterministic
batch run over zenoh; otherwise it runs in real time with soft start and park.

A flight ends when the scenario does, on SIGINT/SIGTERM (a :class:`StopRequest`), or when
a stage it needs dies; in every case the platform parks, every stage is stopped, and the
result holds what was flown (``FlightResult.interrupted`` / ``stop_reason`` say why it
ended early). :class:`FlightReport` prints the phases (start-up, raising, engaged, the
flight's progress, parking) on stderr: a live line on a terminal, a line every few seconds
otherwise.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from motioncue.cueing.fdm import FDM_DT_S
from motioncue.errors import MotioncueError
from motioncue.flight.result import FlightResult
from motioncue.service import wire
from motioncue.service.supervisor import StopRequest, Supervisor, refuse_busy_rig
from motioncue.service.transport import DEFAULT_ENDPOINT, Keys, Queue, open_session
from motioncue.stewart.limits import CLAMP_LIMITS

#: every stage a flight needs (the router too, when the flight started it)
NEEDED = ("plant", "controller", "kinematics", "washout", "fdm")


class RecordingError(MotioncueError):
    """A recording that holds no flight (nothing to summarise)."""


@dataclass
class Recording:
    """What a zenoh flight recorded, per key, by sequence number."""
    aircraft: dict = field(default_factory=dict)    # seq -> (header, AircraftState)
    poses: dict = field(default_factory=dict)
    targets: dict = field(default_factory=dict)
    commands: list = field(default_factory=list)    # (header, LegsCommand)
    measured: dict = field(default_factory=dict)    # command_seq -> (header, LegsMeasured)
    effect_inputs: dict = field(default_factory=dict)   # seq -> (header, EffectInputs), runs with effects
    malformed: int = 0


class Recorder:
    """Subscribes to every key of the chain and keeps every sample (FIFO, in order)."""

    def __init__(self, session, keys: Keys):
        self.keys = keys
        self.q = {k: Queue() for k in ("aircraft", "poses", "targets", "commands", "measured", "effect_inputs")}
        keymap = {"aircraft": keys.aircraft_state, "poses": keys.pose_target, "targets": keys.legs_target,
                  "commands": keys.legs_command, "measured": keys.legs_measured,
                  "effect_inputs": keys.aircraft_effect_inputs}
        self.subs = []
        for k, q in self.q.items():
            q.sub = session.declare_subscriber(keymap[k], q.handler())
            self.subs.append(q.sub)
        self.rec = Recording()
        self.raw = {k: [] for k in self.q}
        self.last_mode = None
        self.n_commands = 0
        self.n_raw_commands = 0           # commands seen by collect (decoded or not yet)
        self.source_status = None         # the newest source/status (a live source's counters)

        def on_status(sample):
            try:
                self.source_status = json.loads(sample.payload.to_bytes())
            except ValueError:
                pass

        self.subs.append(session.declare_subscriber(keys.source_status, on_status))

    def collect(self) -> int:
        """Move raw samples out of the queues (cheap: decoding waits for :meth:`pump`)."""
        n = 0
        for name, fifo in self.q.items():
            got = fifo.drain()
            self.raw[name].extend(got)
            n += len(got)
            if name == "commands":
                self.n_raw_commands += len(got)
        return n

    def latest_mode(self) -> wire.Mode | None:
        """Mode of the newest leg command collected so far (None: none yet)."""
        lst = self.raw["commands"]
        if not lst:
            return self.last_mode
        try:
            return wire.decode(lst[-1])[1].mode
        except wire.WireError:
            return self.last_mode

    def latest_t(self, name: str = "aircraft") -> float | None:
        """Sim time of the newest sample recorded on ``name`` (None before the first)."""
        lst = self.raw[name]
        if not lst:
            return None
        try:
            return wire.decode(lst[-1])[0].t_s
        except wire.WireError:
            return None

    def pump(self) -> Recording:
        """Decode everything received so far into the recording."""
        r = self.rec
        self.collect()
        for name in self.q:
            items, self.raw[name] = self.raw[name], []
            for b in items:
                try:
                    h, p = wire.decode(b)
                except wire.WireError:
                    r.malformed += 1
                    continue
                if name == "commands":
                    r.commands.append((h, p))
                    self.last_mode = p.mode
                    self.n_commands += 1
                elif name == "measured":
                    r.measured[p.command_seq] = (h, p)
                else:
                    getattr(r, name)[h.seq] = (h, p)
        return r

    def close(self) -> None:
        """Undeclare the subscribers."""
        for s in self.subs:
            s.undeclare()


#: a live source that falls silent this long (s) after sending ends a flight (``fly --source``)
LIVE_END_AFTER_S = 3.0

# frames (and one more) by which a complete flight's last FDM sample falls short of the script's end
FDM_END_SHORTFALL_FRAMES = 8.5

def result_from_recording(rec: Recording, scenario, dt_fdm: float, T: float, pl, wall: float,
                          lockstep: bool, effects_cfg=None, engage_blend_s: float = 0.0) -> FlightResult:
    """The :class:`FlightResult` of a recording: the FDM samples that went through every stage.

    ``engage_blend_s``: how long the controller blends onto the first cue targets after the raise
    (safety ``reengage_time_s`` in real time; 0 in lockstep, which starts engaged); the response
    lag is judged after it (``FlightResult.lag_from_s``).

    Raises
    ------
    RecordingError
        When no FDM sample has its aircraft state, pose target and legs target all recorded.

    With ``effects_cfg`` (the configuration the washout stage ran), the effects' log is
    recomputed from the recorded effect inputs with the same generator: the effects are a
    deterministic function of those inputs, so this equals what the stage added as long as
    no sample was lost and the effects were not retuned during the flight.
    """
    seqs = sorted(s for s in rec.aircraft if s in rec.targets and s in rec.poses)
    if not seqs:
        raise RecordingError("no complete FDM sample was recorded (aircraft state + pose target + legs target): "
                             "nothing was flown")
    t = np.array([rec.aircraft[s][0].t_s for s in seqs])
    ac = [rec.aircraft[s][1] for s in seqs]
    tg = [rec.targets[s][1] for s in seqs]
    cmds = sorted(rec.commands, key=lambda c: c[0].seq)
    if lockstep:
        cmds = [c for c in cmds if c[0].seq > 0]
    r_ctrl = np.array([c[1].lengths_m for c in cmds]) if cmds else np.empty((0, 6))
    u_ctrl = np.array([c[1].voltages_v for c in cmds]) if cmds else np.empty((0, 6))
    # the measurement-lost 0 V periods, and where the loop does not continue the period before:
    # the first period after such a run (the loop restarts from the measured legs), or a command
    # missing from the recording
    lost = np.array([bool(c[1].flags & wire.FLAG_MEASUREMENT_LOST) for c in cmds], bool)
    hseq = np.array([c[0].seq for c in cmds], np.int64)
    restart = np.zeros(len(cmds), bool)
    if len(cmds) > 1:
        restart[1:] = (lost[:-1] & ~lost[1:]) | (np.diff(hseq) != 1)
    meas = [rec.measured.get(c[0].seq) for c in cmds]
    last = pl.neutral_lengths_m
    l_ctrl = np.empty((len(cmds), 6))
    for i, m in enumerate(meas):
        if m is not None:
            last = m[1].lengths_m
        l_ctrl[i] = last
    # the last command of each FDM period, and the plant's answer to it
    last_of = {}
    flying = (wire.Mode.ENGAGED, wire.Mode.FADING)
    for i, c in enumerate(cmds):
        if c[1].mode in flying:       # not the soft start or the park after the flight
            last_of[c[1].target_seq] = i
    # an FDM sample whose target the 1 kHz loop never used (it reads the latest one) takes
    # the command in force at that time: the one for the previous sample
    idx_list, cur = [], -1
    for s in seqs:
        cur = last_of.get(s, cur)
        idx_list.append(cur)
    idx = np.array(idx_list, dtype=int)
    have = idx >= 0
    idx_c = np.where(have, idx, 0)
    u_fdm = np.where(have[:, None], u_ctrl[idx_c] if len(cmds) else 0.0, 0.0)
    leg_true = np.where(have[:, None], l_ctrl[idx_c] if len(cmds) else pl.neutral_lengths_m, pl.neutral_lengths_m)
    # sim time of every control period
    if lockstep:
        t_ctrl = np.array([c[0].t_s for c in cmds]) + (t[0] if len(t) else 0.0)
    else:
        tmap = {s: rec.aircraft[s][0].t_s for s in seqs}
        offs = [tmap[c[1].target_seq] - c[0].t_s for c in cmds if c[1].target_seq in tmap and c[1].mode == wire.Mode.ENGAGED]
        off = float(np.median(offs)) if offs else 0.0
        t_ctrl = np.array([c[0].t_s for c in cmds]) + off
    first = next((i for i, c in enumerate(cmds) if c[1].mode == wire.Mode.ENGAGED), None)
    lag_from = float(t_ctrl[first]) + float(engage_blend_s) if first is not None and engage_blend_s > 0 else None
    counts: dict = {k: 0 for k in CLAMP_LIMITS}      # every limit, as in-process: the same summary keys
    limits = []
    for g in tg:
        names = g.limits
        limits.append("|".join(names))
        for n in names:
            counts[n] = counts.get(n, 0) + 1
    effects = _effects_log(rec, seqs, effects_cfg, dt_fdm) if effects_cfg is not None else None
    return FlightResult(
        effects=effects,
        scenario=scenario, dt_fdm=dt_fdm, T_ctrl=T, t=t,
        pose_cmd=np.array([g.pose_offset for g in tg]), pose_req=np.array([rec.poses[s][1].pose_offset for s in seqs]),
        leg_target=np.array([g.lengths_m for g in tg]), leg_meas=leg_true.copy(), leg_true=leg_true, u_fdm=u_fdm,
        f_body=np.array([a.f_pilot_body_mps2 for a in ac]), w_body=np.array([a.omega_body_rad_s for a in ac]),
        on_ground=np.array([a.on_ground for a in ac]), clamp_limits=limits, r_ctrl=r_ctrl, leg_true_ctrl=l_ctrl,
        u_ctrl=u_ctrl, clamp_counts=counts, wall_time_s=wall, t_ctrl=t_ctrl, lost_ctrl=lost,
        restart_ctrl=restart, lag_from_s=lag_from)


def _effects_log(rec: Recording, seqs: list, effects_cfg, dt_fdm: float):
    """The effects' log of the recorded flight: the generator re-run on the recorded effect inputs, in seq order."""
    from motioncue.cueing.effects import EFFECT_NAMES, EffectsGenerator
    from motioncue.cueing.fdm import EffectInputs
    from motioncue.flight.result import EffectsLog

    gen = EffectsGenerator(effects_cfg, dt_fdm)
    ne = len(EFFECT_NAMES)
    n = len(seqs)
    off, parts = np.zeros((n, 6)), np.zeros((n, ne, 6))
    act, inten = np.zeros((n, ne), bool), np.zeros((n, ne))
    last = EffectInputs()
    keep = set(seqs)
    i = 0
    for s in sorted(set(rec.effect_inputs) | keep):
        got = rec.effect_inputs.get(s)
        if got is not None:
            last = got[1].to_inputs()
        o = gen.step(last)
        if s in keep:
            off[i], parts[i], act[i], inten[i] = o, gen.parts, gen.active, gen.intensity
            i += 1
    steps = {s: j for j, s in enumerate(sorted(set(rec.effect_inputs) | keep))}
    to_row = {steps[s]: j for j, s in enumerate(seqs)}
    events = [(to_row.get(k, k), e, d, x) for k, e, d, x in gen.events]
    return EffectsLog(EFFECT_NAMES, off, parts, act, inten, events)


#: seconds a zygote may take to compile the stages' kernels (a fresh install: 26-51 s measured on 2 cores)
ZYGOTE_COMPILE_LIMIT_S = 600.0


def wait_tokens(session, keys: Keys, stages, timeout_s: float, sup: Supervisor | None = None,
                stop: StopRequest | None = None, say=None) -> bool:
    """Wait for the liveliness tokens of ``stages``; False if ``stop`` was set meanwhile.

    ``timeout_s`` counts from the moment the supervisor's zygote is warm (it may compile for
    up to :data:`ZYGOTE_COMPILE_LIMIT_S` first); ``say(text)`` is told once when it compiles.

    Raises
    ------
    RuntimeError
        When a supervised process exits meanwhile, or the tokens do not all appear in time.
    """
    t0 = t_start = time.monotonic()
    told = False
    while time.monotonic() - t0 < timeout_s:
        if stop is not None and stop.is_set():
            return False
        z = sup.zygote if sup is not None else None
        if z is not None and z.warming and time.monotonic() - t_start < ZYGOTE_COMPILE_LIMIT_S:
            t0 = time.monotonic()            # the stages are not started before it is warm
            if z.cold and not told and say is not None:
                say("first run of these kernels: compiling them for the stages once (cached afterwards; "
                    "up to a minute on a 2-core machine)")
                told = True
        have = set()
        for reply in session.liveliness().get(keys.health("*"), timeout=0.5):
            try:
                have.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
            except Exception:  # noqa: BLE001 - an error reply
                pass
        if all(s in have for s in stages):
            return True
        if sup is not None:
            for name, rc in sup.poll():
                raise RuntimeError(f"stage {name} exited with code {rc} while starting")
        if stop is not None and stop.wait(0.1):
            return False
        if stop is None:
            time.sleep(0.1)
    raise RuntimeError(f"stages {[s for s in stages]} did not all come up within {timeout_s} s")


class FlightReport:
    """The phases and progress of a flight on stderr (module docstring).

    Parameters
    ----------
    stream : file, optional
        Where to print (default: stderr).
    tty : bool, optional
        Live progress line (a terminal) or a line every ``every_s`` (default: ``stream.isatty()``).
    every_s : float
        Seconds between progress lines when not on a terminal.
    enabled : bool
        False prints nothing.
    """

    def __init__(self, stream=None, tty: bool | None = None, every_s: float = 5.0, enabled: bool = True):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(self.stream.isatty()) if tty is None else tty
        self.every_s = every_s
        self.enabled = enabled
        self._live = False
        self._last = -np.inf

    def line(self, msg: str) -> None:
        """One phase line (clears a live progress line first)."""
        if not self.enabled:
            return
        if self._live:
            self.stream.write("\r\033[K")
            self._live = False
        self.stream.write(f"motioncue: {msg}\n")
        self.stream.flush()

    def progress(self, t_s: float, total_s: float, realtime: bool, rate: float | None = None) -> None:
        """The flight's progress: ``t_s`` of ``total_s`` simulated seconds.

        Real time: the time to go is the simulated time left (the flight runs at the wall
        clock's rate). Otherwise it is that divided by ``rate`` (simulated s per wall s,
        measured over the flight alone), if known.
        """
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < (0.2 if self.tty else self.every_s):
            return
        self._last = now
        t_s = max(t_s, 0.0)           # the first sample's stamp can round to -0.0 (printed "-0.0 / 60.0 s")
        left = max(total_s - t_s, 0.0)
        if realtime:
            togo = f"{left:.0f} s to go (real time)"
        elif rate:
            togo = f"about {left / rate:.0f} s to go ({rate:.2f}x real time)"
        else:
            togo = ""
        frac = min(max(t_s / total_s, 0.0), 1.0) if total_s > 0 else 0.0
        if self.tty:
            bar = "#" * int(round(20 * frac))
            self.stream.write(f"\r\033[Kflight {t_s:6.1f} / {total_s:.1f} s [{bar:<20}] {togo}")
            self._live = True
        else:
            self.stream.write(f"motioncue: flight {t_s:.1f} / {total_s:.1f} s simulated; {togo}\n")
        self.stream.flush()

    def close(self) -> None:
        """End a live progress line (a terminal) so that what follows starts on a clean line."""
        if self._live:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._live = False


def park_time_s(d, pl) -> float:
    """How long the controller's park from rest at neutral takes (s).

    The controller's own policy (:class:`~motioncue.control.safety.SafetyPolicy`, default
    ``safety:``) and loop on the simulated plant without sensor noise: the time from the
    stop request to the period that ends the loop (PARKED: every leg within the settle
    tolerance of parked and slower than the settle speed). docs/service.md quotes it.
    """
    from motioncue.control.loop import ControlLoop
    from motioncue.control.safety import SafetyPolicy

    lp = ControlLoop(d, pl, sensor_noise_m=0.0)
    pol = SafetyPolicy(lp, lockstep=True)          # engaged at neutral at once: no raise first
    lp.reset(pl.neutral_lengths_m)
    T = lp.T
    pol.step(0.0, measured=True, legs_now_m=lp.measured_lengths_m)        # starts (engaged at neutral)
    for k in range(1, int(120.0 / T)):
        dec = pol.step(k * T, measured=True, legs_now_m=lp.measured_lengths_m, stop_requested=True)
        if dec.final:
            return k * T
    raise RuntimeError("the park did not finish within 120 s of simulated time")


def park_duration_s(commands) -> float | None:
    """Controller-clock seconds from the first PARKING command to the first PARKED one after it
    (``commands``: recorded (header, LegsCommand) pairs); None without a completed park."""
    t_start = None
    for h, c in sorted(commands, key=lambda x: x[0].seq):
        if c.mode == wire.Mode.PARKING and t_start is None:
            t_start = h.t_s
        elif c.mode == wire.Mode.PARKED and t_start is not None:
            return h.t_s - t_start
    return None


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process so far (Linux /proc), or None."""
    import os

    try:
        stat = open(f"/proc/{pid}/stat").read()
    except OSError:
        return None
    f = stat[stat.rindex(")") + 2:].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def fly_zenoh(scenario, washout_yaml, d, pl, *, lockstep: bool, endpoint: str = DEFAULT_ENDPOINT, rig: str = "sim",
              log_dir=None, duration_s: float | None = None, config: str | None = None, platform: str | None = None,
              progress: bool = False, on_running=None, stop: StopRequest | None = None,
              user: str | None = None, password: str | None = None,
              report: FlightReport | None = None, washout_set=(), effects_yaml: str | None = None,
              source=None, timing: tuple[float, float] | None = None, record=None,
              supervisor: Supervisor | None = None) -> FlightResult:
    """Fly ``scenario`` with every stage a zenoh process; the result of what was recorded.

    Parameters
    ----------
    scenario : Scenario or str
    washout_yaml : path or None
    d, pl : Design, Platform
    lockstep : bool
        Deterministic batch run (every sample in order) instead of real time.
    endpoint, rig : str
        The router (started here unless reachable) and the rig name in the keys.
    log_dir : path, optional
        One log file per process.
    duration_s : float, optional
        Stop the scenario after this many simulated seconds.
    config, platform : path, optional
        Passed to the stages.
    progress : bool
        Print the phases and progress (``report`` says how; default a :class:`FlightReport`).
    on_running : callable, optional
        ``on_running(supervisor)`` once the fdm stage is started (tests).
    stop : StopRequest, optional
        Set (by SIGINT/SIGTERM) to end the flight early: the platform parks and every stage
        stops; the result holds what was flown, ``interrupted`` True.
    user, password : str, optional
        Zenoh login for this process's session and every stage (see :class:`Supervisor`).
    washout_set : sequence of str
        ``KEY=VALUE`` overrides handed to the washout stage (``--set``).
    effects_yaml : path, optional
        The washout stage adds the motion effects of that file (the fdm stage publishes their
        inputs); the result's effects log is recomputed from the recording.
    source : SourceSpec, optional
        Where the fdm stage takes the aircraft's motion from (default: ``scenario``'s JSBSim
        script). A live source flies until ``duration_s``, its end (silent for ``end_after_s``,
        :data:`LIVE_END_AFTER_S` unless the spec sets it) or a stop; its last ``source/status``
        is the result's ``source_status``.
    timing : (dt_s, end_time_s), optional
        The FDM period and end of the scenario or recorded source (replay), instead of probing JSBSim.
    supervisor : Supervisor, optional
        The supervisor to start the stages with (its zygote already warming: ``preload``);
        by default one of its own. Closed at the end either way.
    record : path, optional
        Also record every key of the rig to this MCAP file (:mod:`motioncue.flight.recorder`),
        finished when the result is (an interrupted flight's too); removed when nothing was flown.

    Returns
    -------
    FlightResult
        ``interrupted`` / ``stop_reason`` set when the flight ended before the scenario did
        (a stop request, or a stage that died: ``stop_reason`` names it).

    Raises
    ------
    RecordingError
        When nothing was flown (stopped during start-up or the raise, or no sample made it
        through the chain); every process is stopped first.
    RuntimeError
        When the router or a stage fails to start.
    """
    from motioncue.cueing.fdm import FlightDynamics

    stop = stop if stop is not None else StopRequest()
    rep = report if report is not None else FlightReport(enabled=progress)
    sup = supervisor
    if sup is None:
        sup = Supervisor(endpoint, rig, log_dir=log_dir, quiet=log_dir is None, user=user, password=password)
        sup.preload(platform=platform, config=config)    # the stages' zygote compiles while the flight is prepared
    live = source is not None and source.is_live
    if live:
        dt, end_time = FDM_DT_S, math.inf
    elif timing is not None:
        dt, end_time = timing
    else:
        try:
            probe = FlightDynamics(scenario)
            probe.reset()
            dt, end_time = probe.dt_s, probe.end_time_s
            probe.close()
        except BaseException:
            sup.close()
            raise
    end = end_time if duration_s is None else min(duration_s, end_time)
    keys = Keys(rig)
    auth = {"user": user, "password": password} if user is not None else {}
    common = []
    if config:
        common += ["--config", str(config)]
    if platform:
        common += ["--platform", str(platform)]
    ls = ["--lockstep"] if lockstep else []
    t0 = time.perf_counter()
    session = None
    rec = None
    tap = None                   # the MCAP recording (record=...)
    reason = None                # why the flight ended before the scenario did
    cpu0: dict = {}
    cpu_flight: dict = {}
    phase = "start-up"
    try:
        rep.line(f"start-up: router at {endpoint}, then the stages")
        own = sup.start_router(stop=stop)
        if not stop.is_set():
            session = open_session("client", [endpoint], **auth)
            refuse_busy_rig(session, keys, endpoint)          # before anything of ours publishes on the rig
            rec = Recorder(session, keys)
            tap = _mcap_tap(session, keys, record, scenario, lockstep) if record is not None else None
        needed = [*NEEDED, "router"] if own else list(NEEDED)
        if rec is not None:
            sup.start_stage("plant", [*common, *ls, "--start", "neutral" if lockstep else "parked"])
            sup.start_stage("controller", [*common, *ls, "--dt", repr(dt)])
            sup.start_stage("kinematics", [*common, *ls, "--dt", repr(dt)])
            sup.start_stage("washout", [*common, *ls, "--dt", repr(dt)]
                            + (["--washout", str(washout_yaml)] if washout_yaml else [])
                            + [a for kv in washout_set for a in ("--set", kv)]
                            + (["--effects", str(effects_yaml)] if effects_yaml else []))
        if not stop.is_set() and wait_tokens(session, keys, ("plant", "controller", "kinematics", "washout"), 60.0,
                                             sup, stop, say=rep.line):
            if source is not None:
                fdm_args = [*ls, "--source", source.text]
                if live and source.live.end_after_s is None:
                    fdm_args += ["--end-after", repr(LIVE_END_AFTER_S)]
            else:
                fdm_args = [*ls, "--scenario", str(getattr(scenario, "script", scenario))]
            if effects_yaml:
                fdm_args.append("--effect-inputs")
            if duration_s is not None:
                fdm_args += ["--duration", repr(float(duration_s))]
            sup.start_stage("fdm", fdm_args)
            rep.line(f"stages up in {time.perf_counter() - t0:.1f} s"
                     + ("" if lockstep else "; raising the platform"))
            phase = "raising" if not lockstep else "flight"
            if on_running is not None:
                on_running(sup)
        t_flight0 = None
        engaged = False
        while not stop.is_set() and phase != "start-up":
            rec.collect()
            if tap is not None:
                tap.drain(max_s=0.05)
            dead = [(n, rc) for n, rc in sup.poll()]
            for name, rc in dead:
                if name == "fdm" and rc == 0 and live:
                    continue                     # a live source ends when it falls silent
                if name == "fdm" and rc == 0:
                    # the FDM's last sample is not at the script's end: JSBSim's last step, the pairing
                    # and the settle leave it 7 frames short (59.942 s of a 60 s script at 120 Hz)
                    tt = rec.latest_t()
                    if tt is None or tt < end - FDM_END_SHORTFALL_FRAMES * dt:
                        reason = (f"the fdm stage stopped at t = {tt if tt is not None else 0.0:.1f} s, before the "
                                  f"scenario's end ({end:.1f} s)")
                    continue
                if name in needed:
                    what = "the router" if name == "router" else f"stage {name}"
                    reason = f"{what} exited with code {rc}"
            if reason is not None or not sup.alive("fdm"):
                break
            mode = rec.latest_mode()
            if phase == "raising" and mode in (wire.Mode.READY, wire.Mode.ENGAGED):
                rep.line(f"platform raised (READY); flying {getattr(scenario, 'name', scenario)}, "
                         + (f"{end:.1f} s in real time" if math.isfinite(end) else
                            f"live from {source.text} until it stops (or Ctrl-C)"))
                phase = "flight"
            tt = rec.latest_t()
            if tt is not None and t_flight0 is None:
                t_flight0 = time.perf_counter()
                cpu0 = {n: _cpu_s(p.pid) for n, p in sup.procs.items()}
                phase = "flight"
            if not engaged and mode == wire.Mode.ENGAGED and not lockstep:
                rep.line("engaged: the platform follows the flight")
                engaged = True
            if tt is not None:
                el = time.perf_counter() - t_flight0
                rep.progress(tt, end if math.isfinite(end) else tt, realtime=not lockstep,
                             rate=(tt / el if el > 1.0 else None))
            stop.wait(0.05)
        rep.close()
        if rec is None:                   # stopped while the router was starting
            rep.line(f"{stop.name}: stopping during start-up")
            sup.shutdown(controller_commanded=False)
            raise RecordingError(f"interrupted by {stop.name} during start-up: nothing was flown")
        # end of the flight: the CPU each stage used while flying, then stop everything
        if t_flight0 is not None:
            for n, p in sup.procs.items():
                c1 = _cpu_s(p.pid)
                if c1 is not None and cpu0.get(n) is not None:
                    cpu_flight[n] = c1 - cpu0[n]
        t_stop = rec.latest_t() or 0.0
        if stop.is_set():
            reason = f"interrupted by {stop.name} at t = {t_stop:.1f} s ({phase})"
            rep.line(f"{stop.name}: stopping during {phase}"
                     + ("" if lockstep or rec.n_raw_commands == 0 else ": parking the platform, then every stage"))
        elif reason is not None:
            rep.line(f"{reason}: ending the flight; parking the platform, then every stage")
        else:
            rep.line(f"flight done ({t_stop:.1f} s)" + ("" if lockstep else "; parking the platform"))
        t_park = time.perf_counter()
        killed = sup.shutdown(controller_commanded=lambda: rec.collect() >= 0 and rec.n_raw_commands > 0,
                              on_wait=lambda: (rec.collect(), tap is not None and tap.drain(max_s=0.05)))
        rec.pump()
        if not lockstep and rec.n_raw_commands:
            m = rec.last_mode
            park = park_duration_s(rec.rec.commands)
            rep.line(f"controller stopped in mode {m.name if m is not None else '?'}"
                     + (f" (the park took {park:.1f} s)" if park is not None else "")
                     + f"; every stage stopped {time.perf_counter() - t_park:.1f} s after the stop"
                     + (f" (killed: {', '.join(killed)})" if killed else ""))
        elif killed:
            rep.line(f"every stage stopped (killed: {', '.join(killed)})")
        fdm_rc = sup.procs["fdm"].returncode if "fdm" in sup.procs else None
        if reason is None and fdm_rc not in (0, None):
            reason = f"the fdm stage failed with code {fdm_rc}"
        wall = time.perf_counter() - t0
        try:
            fx_cfg = None
            if effects_yaml:
                from motioncue.cueing.effects import load_effects_config

                fx_cfg = load_effects_config(effects_yaml)
            res = result_from_recording(rec.rec, scenario, dt, d.T, pl, wall, lockstep, fx_cfg,
                                        0.0 if lockstep else d.config.safety.reengage_time_s)
        except RecordingError as exc:
            if reason is not None:
                raise RecordingError(f"{reason}: {exc}") from None
            raise
        res.interrupted = reason is not None
        res.stop_reason = reason
        res.scenario_duration_s = float(end) if math.isfinite(end) else res.scenario_duration_s
        res.source_status = rec.source_status
        res.stage_time_s = _stage_times(cpu_flight)
        res.stage_time_basis = "cpu"
        if tap is not None:
            from motioncue.flight.recorder import finish_tap

            finish_tap(tap, rep.line)
            tap.writer.finish()
        return res
    finally:
        if tap is not None:
            tap.close()
            tap.writer.abort()           # nothing flown, or an error: no file (a no-op once finished)
        if rec is not None:
            rec.close()
        if session is not None:
            session.close()
        sup.close()
        rep.close()


def _mcap_tap(session, keys: Keys, path, scenario, lockstep: bool):
    """The MCAP recording of a flight (fly_zenoh's ``record``): a KeyTap writing to ``path``."""
    from motioncue.flight.recording import McapRecordingWriter
    from motioncue.flight.recorder import KeyTap

    meta = {"rig": keys.rig, "command": "fly", "scenario": getattr(scenario, "name", str(scenario)),
            "mode": "zenoh-lockstep" if lockstep else "zenoh-realtime"}
    writer = McapRecordingWriter(path, meta)
    try:
        return KeyTap(session, keys, writer)
    except BaseException:
        writer.abort()
        raise


def _stage_times(cpu: dict) -> dict:
    """CPU seconds of each stage process while flying, under the summary's stage keys."""
    out = {"fdm": cpu.get("fdm"), "washout": cpu.get("washout"), "kinematics": cpu.get("kinematics")}
    cp = [cpu.get("controller"), cpu.get("plant")]
    out["controller+plant"] = sum(cp) if all(v is not None for v in cp) else None
    return {k: v for k, v in out.items() if v is not None}
