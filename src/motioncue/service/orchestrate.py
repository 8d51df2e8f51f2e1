"""The flight as a service: every stage its own process on zenoh, recorded by the orchestrator.

:func:`fly_zenoh` starts the router (unless one is reachable) and the five stages under a
:class:`~motioncue.service.supervisor.Supervisor`, records every key of the chain, and returns the
same :class:`~motioncue.flight.inprocess.FlightResult` as the in-process path, so the outputs
(log.csv, summary.json, plots) are the same. ``lockstep=True`` is the deterministic
batch run over zenoh; otherwise it runs in real time with soft start and park.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from motioncue.service import wire
from motioncue.flight.inprocess import FlightResult
from motioncue.service.supervisor import Supervisor
from motioncue.service.transport import DEFAULT_ENDPOINT, Keys, Queue, open_session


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

    def collect(self) -> int:
        """Move raw samples out of the queues (cheap: decoding waits for :meth:`pump`)."""
        n = 0
        for name, fifo in self.q.items():
            got = fifo.drain()
            self.raw[name].extend(got)
            n += len(got)
        return n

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


def result_from_recording(rec: Recording, scenario, dt_fdm: float, T: float, pl, wall: float,
                          lockstep: bool, effects_cfg=None) -> FlightResult:
    """The :class:`FlightResult` of a recording (FDM samples with their targets, commands and measurements).

    With ``effects_cfg`` (the configuration the washout stage ran), the effects' log is
    recomputed from the recorded effect inputs with the same generator: the effects are a
    deterministic function of those inputs, so this equals what the stage added as long as
    no sample was lost and the effects were not retuned during the flight.
    """
    seqs = sorted(s for s in rec.aircraft if s in rec.targets and s in rec.poses)
    if not seqs:
        raise RuntimeError("no complete FDM sample was recorded (aircraft state + pose target + legs target)")
    t = np.array([rec.aircraft[s][0].t_s for s in seqs])
    ac = [rec.aircraft[s][1] for s in seqs]
    tg = [rec.targets[s][1] for s in seqs]
    cmds = sorted(rec.commands, key=lambda c: c[0].seq)
    if lockstep:
        cmds = [c for c in cmds if c[0].seq > 0]
    r_ctrl = np.array([c[1].lengths_m for c in cmds]) if cmds else np.empty((0, 6))
    u_ctrl = np.array([c[1].voltages_v for c in cmds]) if cmds else np.empty((0, 6))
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
    counts: dict = {}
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
        u_ctrl=u_ctrl, clamp_counts=counts, wall_time_s=wall, t_ctrl=t_ctrl)


def _effects_log(rec: Recording, seqs: list, effects_cfg, dt_fdm: float):
    """The effects' log of the recorded flight: the generator re-run on the recorded effect inputs, in seq order."""
    from motioncue.cueing.effects import EFFECT_NAMES, EffectsGenerator
    from motioncue.cueing.fdm import EffectInputs
    from motioncue.flight.inprocess import EffectsLog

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


def wait_tokens(session, keys: Keys, stages, timeout_s: float, sup: Supervisor | None = None) -> None:
    """Wait until every stage in ``stages`` has declared its liveliness token; raises naming the missing ones."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        have = set()
        for reply in session.liveliness().get(keys.health("*"), timeout=1.0):
            try:
                have.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
            except Exception:  # noqa: BLE001 - an error reply
                pass
        if all(s in have for s in stages):
            return
        if sup is not None:
            for name, rc in sup.poll():
                raise RuntimeError(f"stage {name} exited with code {rc} while starting")
        time.sleep(0.1)
    raise RuntimeError(f"stages {[s for s in stages]} did not all come up within {timeout_s} s")


def fly_zenoh(scenario, washout_yaml, d, pl, *, lockstep: bool, endpoint: str = DEFAULT_ENDPOINT, rig: str = "sim",
              log_dir=None, duration_s: float | None = None, config: str | None = None, platform: str | None = None,
              progress: bool = False, on_running=None, effects_yaml: str | None = None) -> FlightResult:
    """Fly a scenario with every stage a zenoh process (real time, or lockstep): the same result as in-process.

    ``effects_yaml``: the washout stage adds the motion effects of that file (the fdm stage
    publishes their inputs); the result's effects log is recomputed from the recording.
    """
    from motioncue.cueing.fdm import FlightDynamics

    probe = FlightDynamics(scenario)
    probe.reset()
    dt = probe.dt_s
    end = probe.end_time_s if duration_s is None else min(duration_s, probe.end_time_s)
    probe.close()
    keys = Keys(rig)
    sup = Supervisor(endpoint, rig, log_dir=log_dir, quiet=log_dir is None)
    common = []
    if config:
        common += ["--config", str(config)]
    if platform:
        common += ["--platform", str(platform)]
    ls = ["--lockstep"] if lockstep else []
    t0 = time.perf_counter()
    session = None
    rec = None
    try:
        sup.start_router()
        session = open_session("client", [endpoint])
        rec = Recorder(session, keys)
        sup.start_stage("plant", [*common, *ls, "--start", "neutral" if lockstep else "parked"])
        sup.start_stage("controller", [*common, *ls, "--dt", repr(dt)])
        sup.start_stage("kinematics", [*common, *ls, "--dt", repr(dt)])
        sup.start_stage("washout", [*ls, "--dt", repr(dt)] + (["--washout", str(washout_yaml)] if washout_yaml else [])
                        + (["--effects", str(effects_yaml)] if effects_yaml else []))
        wait_tokens(session, keys, ("plant", "controller", "kinematics", "washout"), 60.0, sup)
        fdm_args = [*ls, "--scenario", str(getattr(scenario, "script", scenario))]
        if effects_yaml:
            fdm_args.append("--effect-inputs")
        if duration_s is not None:
            fdm_args += ["--duration", repr(float(duration_s))]
        sup.start_stage("fdm", fdm_args)
        if on_running is not None:
            on_running(sup)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round(end, 1), unit="sim s", disable=not sys.stderr.isatty(), leave=False)
        last_t = 0.0
        while True:
            rec.collect()
            for name, rc in sup.poll():
                if name == "fdm" and rc == 0:
                    continue
                print(f"motioncue: stage {name} exited with code {rc}; the others keep the platform safe",
                      file=sys.stderr, flush=True)
            if not sup.alive("fdm"):
                break
            tt = rec.latest_t() if bar is not None else None
            if tt is not None:
                bar.update(max(0.0, round(tt - last_t, 1)))
                last_t = tt
            time.sleep(0.05)
        if bar is not None:
            bar.close()
        # end of the flight: sources first; the controller fades, then parks on SIGINT
        sup.stop(["fdm", "washout", "kinematics"])
        if not lockstep:
            time.sleep(0.3)
        sup.stop(["controller"])
        time.sleep(0.2)
        rec.pump()
        if sup.procs.get("fdm") is not None and sup.procs["fdm"].returncode not in (0, None):
            raise RuntimeError(f"the fdm stage failed with code {sup.procs['fdm'].returncode}")
        wall = time.perf_counter() - t0
        fx_cfg = None
        if effects_yaml:
            from motioncue.cueing.effects import load_effects_config

            fx_cfg = load_effects_config(effects_yaml)
        return result_from_recording(rec.rec, scenario, dt, d.T, pl, wall, lockstep, fx_cfg)
    finally:
        if rec is not None:
            rec.close()
        if session is not None:
            session.close()
        sup.close()
