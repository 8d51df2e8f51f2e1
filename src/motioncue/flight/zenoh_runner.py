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
from motioncue.service.supervisor import StopRequest, Supervisor, alive_tokens, refuse_busy_rig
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

@dataclass
class _ControlLog:
    """The recorded leg commands in seq order and their 1 kHz arrays (references, voltages, measured legs)."""

    cmds: list
    r: np.ndarray
    u: np.ndarray
    lengths: np.ndarray
    lost: np.ndarray
    restart: np.ndarray


def _control_log(rec: Recording, lockstep: bool, pl) -> _ControlLog:
    """Every recorded command's period: references, voltages, 0 V runs, restarts, the plant's measured legs."""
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
    return _ControlLog(cmds, r_ctrl, u_ctrl, l_ctrl, lost, restart)


def _at_fdm_rate(seqs: list, c: _ControlLog, pl) -> tuple[np.ndarray, np.ndarray]:
    """(voltages, plant legs) in force at each FDM sample: its target's last command while flying."""
    cmds = c.cmds
    # the last command of each FDM period, and the plant's answer to it
    last_of = {}
    flying = (wire.Mode.ENGAGED, wire.Mode.FADING)
    for i, cm in enumerate(cmds):
        if cm[1].mode in flying:       # not the soft start or the park after the flight
            last_of[cm[1].target_seq] = i
    # an FDM sample whose target the 1 kHz loop never used (it reads the latest one) takes
    # the command in force at that time: the one for the previous sample
    idx_list, cur = [], -1
    for s in seqs:
        cur = last_of.get(s, cur)
        idx_list.append(cur)
    idx = np.array(idx_list, dtype=int)
    have = idx >= 0
    idx_c = np.where(have, idx, 0)
    u_fdm = np.where(have[:, None], c.u[idx_c] if len(cmds) else 0.0, 0.0)
    leg_true = np.where(have[:, None], c.lengths[idx_c] if len(cmds) else pl.neutral_lengths_m, pl.neutral_lengths_m)
    return u_fdm, leg_true


def _control_times(rec: Recording, seqs: list, t: np.ndarray, cmds: list, lockstep: bool) -> np.ndarray:
    """Sim time of every control period (real time: the controller's clock shifted onto the FDM's)."""
    if lockstep:
        return np.array([c[0].t_s for c in cmds]) + (t[0] if len(t) else 0.0)
    tmap = {s: rec.aircraft[s][0].t_s for s in seqs}
    offs = [tmap[c[1].target_seq] - c[0].t_s for c in cmds if c[1].target_seq in tmap and c[1].mode == wire.Mode.ENGAGED]
    off = float(np.median(offs)) if offs else 0.0
    return np.array([c[0].t_s for c in cmds]) + off


def _clamp_limits(tg: list) -> tuple[list[str], dict]:
    """Each target's clamp limits ("a|b"), and how often each limit acted (every limit named, as in-process)."""
    counts: dict = {k: 0 for k in CLAMP_LIMITS}      # every limit, as in-process: the same summary keys
    limits = []
    for g in tg:
        names = g.limits
        limits.append("|".join(names))
        for n in names:
            counts[n] = counts.get(n, 0) + 1
    return limits, counts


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
    c = _control_log(rec, lockstep, pl)
    u_fdm, leg_true = _at_fdm_rate(seqs, c, pl)
    t_ctrl = _control_times(rec, seqs, t, c.cmds, lockstep)
    first = next((i for i, cm in enumerate(c.cmds) if cm[1].mode == wire.Mode.ENGAGED), None)
    lag_from = float(t_ctrl[first]) + float(engage_blend_s) if first is not None and engage_blend_s > 0 else None
    limits, counts = _clamp_limits(tg)
    effects = _effects_log(rec, seqs, effects_cfg, dt_fdm) if effects_cfg is not None else None
    return FlightResult(
        effects=effects,
        scenario=scenario, dt_fdm=dt_fdm, T_ctrl=T, t=t,
        pose_cmd=np.array([g.pose_offset for g in tg]), pose_req=np.array([rec.poses[s][1].pose_offset for s in seqs]),
        leg_target=np.array([g.lengths_m for g in tg]), leg_meas=leg_true.copy(), leg_true=leg_true, u_fdm=u_fdm,
        f_body=np.array([a.f_pilot_body_mps2 for a in ac]), w_body=np.array([a.omega_body_rad_s for a in ac]),
        on_ground=np.array([a.on_ground for a in ac]), clamp_limits=limits, r_ctrl=c.r, leg_true_ctrl=c.lengths,
        u_ctrl=c.u, clamp_counts=counts, wall_time_s=wall, t_ctrl=t_ctrl, lost_ctrl=c.lost,
        restart_ctrl=c.restart, lag_from_s=lag_from)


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
                say(z.COMPILE_NOTICE)
                told = True
        have = alive_tokens(session, keys, 0.5)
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


@dataclass(frozen=True)
class _FlightSpec:
    """What a zenoh flight flies and how: the scenario or source, the stages' options, the FDM's timing."""

    scenario: object
    washout_yaml: object
    lockstep: bool
    endpoint: str
    config: str | None
    platform: str | None
    duration_s: float | None
    washout_set: tuple
    effects_yaml: str | None
    source: object
    live: bool
    record: object
    on_running: object
    dt: float
    end: float

    def common(self) -> list[str]:
        """The options every stage but the fdm gets: ``--config``, ``--platform``."""
        common = []
        if self.config:
            common += ["--config", str(self.config)]
        if self.platform:
            common += ["--platform", str(self.platform)]
        return common

    def ls(self) -> list[str]:
        """``--lockstep`` for a lockstep flight, else nothing."""
        return ["--lockstep"] if self.lockstep else []

    def fdm_args(self) -> list[str]:
        """The fdm stage's options: its source or scenario, effect inputs, duration."""
        ls, source = self.ls(), self.source
        if source is not None:
            fdm_args = [*ls, "--source", source.text]
            if self.live and source.live.end_after_s is None:
                fdm_args += ["--end-after", repr(LIVE_END_AFTER_S)]
        else:
            fdm_args = [*ls, "--scenario", str(getattr(self.scenario, "script", self.scenario))]
        if self.effects_yaml:
            fdm_args.append("--effect-inputs")
        if source is None or source.kind == "jsbsim":
            fdm_args += _lookahead_args(self.washout_yaml, self.platform, self.washout_set, self.dt)
        if self.duration_s is not None:
            fdm_args += ["--duration", repr(float(self.duration_s))]
        return fdm_args


def _lookahead_args(washout_yaml, platform, sets, dt_s: float) -> list[str]:
    """:func:`motioncue.cueing.lookahead.stage_args` of the washout stage's file (``washout_yaml``, or the profile's)."""
    from motioncue.cueing.lookahead import stage_args
    from motioncue.rig import resolve_profile

    path = washout_yaml if washout_yaml is not None else str(resolve_profile(platform)[0].washout_path)
    return stage_args(path, sets, dt_s)


def _fdm_timing(scenario, live: bool, timing, duration_s: float | None, sup: Supervisor) -> tuple[float, float]:
    """The FDM period and the flight's end (s): a live source's, the given ones or JSBSim's, cut at ``duration_s``."""
    from motioncue.cueing.fdm import FlightDynamics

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
    return dt, (end_time if duration_s is None else min(duration_s, end_time))


class _ZenohFlight:
    """One zenoh flight under way: its processes and recording, its phase, and why it ended early (if it did)."""

    def __init__(self, spec: _FlightSpec, d, pl, sup: Supervisor, rep: FlightReport, stop: StopRequest,
                 keys: Keys, auth: dict):
        """A flight of ``spec`` not yet started: nothing recorded, phase start-up."""
        self.spec, self.d, self.pl, self.sup, self.rep, self.stop = spec, d, pl, sup, rep, stop
        self.keys, self.auth = keys, auth
        self.t0 = time.perf_counter()
        self.session = None
        self.rec = None
        self.tap = None                   # the MCAP recording (record=...)
        self.reason = None                # why the flight ended before the scenario did
        self.cpu0: dict = {}
        self.cpu_flight: dict = {}
        self.phase = "start-up"
        self.needed = list(NEEDED)
        self.t_flight0 = None
        self.engaged = False

    def fly(self) -> FlightResult:
        """Start up, fly, park: the result of what was flown; every process stopped, whatever happens."""
        try:
            self.start_up()
            self.watch()
            self.park()
            return self.result()
        finally:
            self.close()

    def start_up(self) -> None:
        """Start the router (unless reachable), the recording and the stages; the fdm stage once the others are up."""
        sp, sup, stop, rep = self.spec, self.sup, self.stop, self.rep
        rep.line(f"start-up: router at {sp.endpoint}, then the stages")
        own = sup.start_router(stop=stop)
        if not stop.is_set():
            self.session = open_session("client", [sp.endpoint], **self.auth)
            refuse_busy_rig(self.session, self.keys, sp.endpoint)     # before anything of ours publishes on the rig
            self.rec = Recorder(self.session, self.keys)
            self.tap = _mcap_tap(self.session, self.keys, sp.record, sp.scenario, sp.lockstep) if sp.record is not None else None
        self.needed = [*NEEDED, "router"] if own else list(NEEDED)
        if self.rec is not None:
            common, ls, dt = sp.common(), sp.ls(), sp.dt
            sup.start_stage("plant", [*common, *ls, "--start", "neutral" if sp.lockstep else "parked"])
            sup.start_stage("controller", [*common, *ls, "--dt", repr(dt)])
            sup.start_stage("kinematics", [*common, *ls, "--dt", repr(dt)])
            sup.start_stage("washout", [*common, *ls, "--dt", repr(dt)]
                            + (["--washout", str(sp.washout_yaml)] if sp.washout_yaml else [])
                            + [a for kv in sp.washout_set for a in ("--set", kv)]
                            + (["--effects", str(sp.effects_yaml)] if sp.effects_yaml else []))
        if self.rec is not None:
            # the summary's forward kinematics loads its compiled kernels now, while the stages start (about
            # 1 s here), not after the park, when the user waits for the result
            self.pl.joints.forward_batch(self.pl.neutral_lengths_m[None], self.pl.neutral_abs)
        if not stop.is_set() and wait_tokens(self.session, self.keys, ("plant", "controller", "kinematics", "washout"),
                                             60.0, sup, stop, say=rep.line):
            sup.start_stage("fdm", sp.fdm_args())
            rep.line(f"stages up in {time.perf_counter() - self.t0:.1f} s"
                     + ("" if sp.lockstep else "; raising the platform"))
            self.phase = "raising" if not sp.lockstep else "flight"
            if sp.on_running is not None:
                sp.on_running(sup)

    def watch(self) -> None:
        """Until the flight ends, a stop or a needed process's exit: record, and tell the phases and progress."""
        while not self.stop.is_set() and self.phase != "start-up":
            self.rec.collect()
            if self.tap is not None:
                self.tap.drain(max_s=0.05)
            self._note_exits()
            if self.reason is not None or not self.sup.alive("fdm"):
                break
            self._tell_progress()
            self.stop.wait(0.05)
        self.rep.close()

    def _note_exits(self) -> None:
        """The reason to end early, if a needed process exited (the fdm stage ending short of the scenario too)."""
        sp = self.spec
        dead = [(n, rc) for n, rc in self.sup.poll()]
        for name, rc in dead:
            if name == "fdm" and rc == 0 and sp.live:
                continue                     # a live source ends when it falls silent
            if name == "fdm" and rc == 0:
                # the FDM's last sample is not at the script's end: JSBSim's last step, the pairing
                # and the settle leave it 7 frames short (59.942 s of a 60 s script at 120 Hz)
                tt = self.rec.latest_t()
                if tt is None or tt < sp.end - FDM_END_SHORTFALL_FRAMES * sp.dt:
                    self.reason = (f"the fdm stage stopped at t = {tt if tt is not None else 0.0:.1f} s, before the "
                                   f"scenario's end ({sp.end:.1f} s)")
                continue
            if name in self.needed:
                what = "the router" if name == "router" else f"stage {name}"
                self.reason = f"{what} exited with code {rc}"

    def _tell_progress(self) -> None:
        """The phase lines (raised, engaged) and the progress line; the flight's start noted (time, CPU)."""
        sp, rep, rec, end = self.spec, self.rep, self.rec, self.spec.end
        mode = rec.latest_mode()
        if self.phase == "raising" and mode in (wire.Mode.READY, wire.Mode.ENGAGED):
            rep.line(f"platform raised (READY); flying {getattr(sp.scenario, 'name', sp.scenario)}, "
                     + (f"{end:.1f} s in real time" if math.isfinite(end) else
                        f"live from {sp.source.text} until it stops (or Ctrl-C)"))
            self.phase = "flight"
        tt = rec.latest_t()
        if tt is not None and self.t_flight0 is None:
            self.t_flight0 = time.perf_counter()
            self.cpu0 = {n: _cpu_s(p.pid) for n, p in self.sup.procs.items()}
            self.phase = "flight"
        if not self.engaged and mode == wire.Mode.ENGAGED and not sp.lockstep:
            rep.line("engaged: the platform follows the flight")
            self.engaged = True
        if tt is not None:
            el = time.perf_counter() - self.t_flight0
            rep.progress(tt, end if math.isfinite(end) else tt, realtime=not sp.lockstep,
                         rate=(tt / el if el > 1.0 else None))

    def park(self) -> None:
        """Stop every stage (the controller parks the platform first), saying why the flight ended and how the park went."""
        sp, sup, rep, rec, stop = self.spec, self.sup, self.rep, self.rec, self.stop
        if rec is None:                   # stopped while the router was starting
            rep.line(f"{stop.name}: stopping during start-up")
            sup.shutdown(controller_commanded=False)
            raise RecordingError(f"interrupted by {stop.name} during start-up: nothing was flown")
        # end of the flight: the CPU each stage used while flying, then stop everything
        if self.t_flight0 is not None:
            for n, p in sup.procs.items():
                c1 = _cpu_s(p.pid)
                if c1 is not None and self.cpu0.get(n) is not None:
                    self.cpu_flight[n] = c1 - self.cpu0[n]
        t_stop = rec.latest_t() or 0.0
        if stop.is_set():
            self.reason = f"interrupted by {stop.name} at t = {t_stop:.1f} s ({self.phase})"
            rep.line(f"{stop.name}: stopping during {self.phase}"
                     + ("" if sp.lockstep or rec.n_raw_commands == 0 else ": parking the platform, then every stage"))
        elif self.reason is not None:
            rep.line(f"{self.reason}: ending the flight; parking the platform, then every stage")
        else:
            rep.line(f"flight done ({t_stop:.1f} s)" + ("" if sp.lockstep else "; parking the platform"))
        t_park = time.perf_counter()
        tap = self.tap
        killed = sup.shutdown(controller_commanded=lambda: rec.collect() >= 0 and rec.n_raw_commands > 0,
                              on_wait=lambda: (rec.collect(), tap is not None and tap.drain(max_s=0.05)))
        rec.pump()
        if not sp.lockstep and rec.n_raw_commands:
            m = rec.last_mode
            park = park_duration_s(rec.rec.commands)
            rep.line(f"controller stopped in mode {m.name if m is not None else '?'}"
                     + (f" (the park took {park:.1f} s)" if park is not None else "")
                     + f"; every stage stopped {time.perf_counter() - t_park:.1f} s after the stop"
                     + (f" (killed: {', '.join(killed)})" if killed else ""))
        elif killed:
            rep.line(f"every stage stopped (killed: {', '.join(killed)})")
        fdm_rc = sup.procs["fdm"].returncode if "fdm" in sup.procs else None
        if self.reason is None and fdm_rc not in (0, None):
            self.reason = f"the fdm stage failed with code {fdm_rc}"

    def result(self) -> FlightResult:
        """The result of what was recorded, with why it ended early and the stages' CPU; the MCAP file finished."""
        sp, d, reason = self.spec, self.d, self.reason
        wall = time.perf_counter() - self.t0
        try:
            fx_cfg = None
            if sp.effects_yaml:
                from motioncue.cueing.effects import load_effects_config

                fx_cfg = load_effects_config(sp.effects_yaml)
            res = result_from_recording(self.rec.rec, sp.scenario, sp.dt, d.T, self.pl, wall, sp.lockstep, fx_cfg,
                                        0.0 if sp.lockstep else d.config.safety.reengage_time_s)
        except RecordingError as exc:
            if reason is not None:
                raise RecordingError(f"{reason}: {exc}") from None
            raise
        res.interrupted = reason is not None
        res.stop_reason = reason
        res.scenario_duration_s = float(sp.end) if math.isfinite(sp.end) else res.scenario_duration_s
        res.source_status = self.rec.source_status
        res.stage_time_s = _stage_times(self.cpu_flight)
        res.stage_time_basis = "cpu"
        if self.tap is not None:
            from motioncue.flight.recorder import finish_tap

            finish_tap(self.tap, self.rep.line)
            self.tap.writer.finish()
        return res

    def close(self) -> None:
        """Drop an unfinished MCAP file, undeclare the recording, close the session and every process."""
        if self.tap is not None:
            self.tap.close()
            self.tap.writer.abort()           # nothing flown, or an error: no file (a no-op once finished)
        if self.rec is not None:
            self.rec.close()
        if self.session is not None:
            self.session.close()
        self.sup.close()
        self.rep.close()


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
    stop = stop if stop is not None else StopRequest()
    rep = report if report is not None else FlightReport(enabled=progress)
    sup = supervisor
    if sup is None:
        sup = Supervisor(endpoint, rig, log_dir=log_dir, quiet=log_dir is None, user=user, password=password)
        sup.preload(platform=platform, config=config)    # the stages' zygote compiles while the flight is prepared
    live = source is not None and source.is_live
    dt, end = _fdm_timing(scenario, live, timing, duration_s, sup)
    spec = _FlightSpec(scenario, washout_yaml, lockstep, endpoint, config, platform, duration_s, washout_set,
                       effects_yaml, source, live, record, on_running, dt, end)
    auth = {"user": user, "password": password} if user is not None else {}
    return _ZenohFlight(spec, d, pl, sup, rep, stop, Keys(rig), auth).fly()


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
