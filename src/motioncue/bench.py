"""``motioncue bench``: speed measured in one run, so that ratios hold on a noisy machine.

Measures bare JSBSim, the whole in-process pipeline, per-stage step times, one zenoh hop
between two processes, the chain latency from a published aircraft state to the matching
leg command at an external subscriber, the 1 kHz loop's deadlines and jitter, and IK
throughput. Everything on loopback (a router on a free port), bounded in time.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from motioncue.errors import MotioncueError
from motioncue.service.rt import realtime_config



def _pct(x) -> dict:
    x = np.asarray(x, float) * 1e6
    if not x.size:
        return {"p50": None, "p99": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99))}


def bench_jsbsim(scenario) -> float:
    """JSBSim alone on ``scenario``: FDM steps per second (the pipeline's ceiling)."""
    from motioncue.cueing.fdm import FlightDynamics

    f = FlightDynamics(scenario)
    f.reset()
    fdm = f.fdm
    n = 0
    t0 = time.perf_counter()
    while fdm.run() and n < 20000:
        n += 1
    dt = time.perf_counter() - t0
    f.close()
    return n / dt


def bench_pipeline(scenario, d, pl, physical=None, washout_path=None, rounds: int = 3) -> dict:
    """The offline pipeline's FDM steps per second (fused path) against JSBSim's, and per-stage step times.

    ``rounds`` times JSBSim alone (:func:`bench_jsbsim`) and then the fused flight (``motioncue fly
    --fast``, timed over its stepping loop alone, as JSBSim is), one right after the other: the
    ratio is the median of the rounds' ratios, each of two runs seconds apart (the VM's speed
    drifts by half over minutes). Stage times come from one more flight through each stage's own
    ``step`` (what the zenoh nodes run), timed around every call. Returns ``jsbsim`` and
    ``pipeline`` (steps/s, medians), ``ratio``, ``wall`` (s, the last fused flight), ``stages``
    and ``stepwise`` (steps/s).
    """
    import statistics

    from motioncue.flight.inprocess import fly
    from motioncue.cueing.washout import load_washout_config, make_washout

    cfg = load_washout_config(washout_path)
    fly(scenario, make_washout(cfg, 1 / 120), d, pl, max_duration_s=1.0, physical=physical)   # load compiled kernels
    js, pipe = [], []
    for _ in range(max(int(rounds), 1)):
        js.append(bench_jsbsim(scenario))
        res = fly(scenario, make_washout(cfg, 1 / 120), d, pl, physical=physical)
        pipe.append(len(res.t) / res.loop_time_s)
    times: dict = {}
    res_steps = fly(scenario, make_washout(cfg, 1 / 120), d, pl, step_times=times, physical=physical)
    return {"jsbsim": statistics.median(js), "pipeline": statistics.median(pipe),
            "ratio": statistics.median(p / j for p, j in zip(pipe, js)), "wall": res.wall_time_s,
            "stages": {k: _pct(v) for k, v in times.items()}, "stepwise": len(res_steps.t) / res_steps.loop_time_s}


def bench_ik(pl) -> tuple[float, dict]:
    """Batch IK and the workspace clamp on random poses: (poses per second, per-stage figures)."""
    from motioncue.stewart.workspace import WorkspaceClamp

    rng = np.random.default_rng(0)
    P = pl.neutral_abs + rng.uniform(-1, 1, (1_000_000, 6)) * [0.01, 0.01, 0.02, 0.05, 0.05, 0.05]
    pl.joints.lengths(P[:1000])
    t0 = time.perf_counter()
    pl.joints.lengths(P)
    ik_rate = len(P) / (time.perf_counter() - t0)
    clamp = WorkspaceClamp(pl, 1 / 120)
    clamp.reset()
    ts = []
    for p in P[:3000] - pl.neutral_abs:
        t = time.perf_counter()
        clamp.step(p * 3.0)
        ts.append(time.perf_counter() - t)
    return ik_rate, _pct(ts)


def bench_loop_1khz(d, pl, seconds: float = 10.0, work: bool = True, rt_cfg=None, physical=None) -> dict:
    """The controller's real-time 1 kHz loop (shaper + observer + controller + plant), alone.

    Same waiting and scheduling as the controller node (controller.yaml ``realtime``).
    A deadline is missed when a period starts more than one period late (its command
    would be published after the next period's start). ``work=False`` runs the same clock
    with an empty body: the machine's own floor (on a VM, a halted vCPU is sometimes
    resumed milliseconds late, whatever the loop does). ``rt_cfg`` overrides the
    configuration's ``realtime`` section (the bench also runs the loop with ``idle_poll``).
    """
    from motioncue.control.loop import ControlLoop
    from motioncue.service.rt import PeriodicClock, enter_realtime, leave_realtime

    cl = ControlLoop(d, pl, physical=physical)
    cl.reset(pl.neutral_lengths_m)
    target = pl.neutral_lengths_m
    for _ in range(100):          # load every kernel before timing
        cl.step(target)
    rt_cfg = rt_cfg or realtime_config(d)
    pc = PeriodicClock(cl.T, rt_cfg.spin_us * 1e-6)
    sched = enter_realtime(rt_cfg)
    try:
        pc.start()
        while pc.k * cl.T < seconds:
            pc.wait()
            if work:
                cl.step(target)
    finally:
        leave_realtime()
    late = pc.lateness
    jit = np.abs(np.diff(late))
    return {"missed": int(pc.missed), "overruns": int(pc.overruns), "periods": int(pc.periods),
            "jitter_p99_us": float(np.percentile(jit, 99) * 1e6),
            "lateness_p50_us": float(np.percentile(late, 50) * 1e6), "lateness_p99_us": float(np.percentile(late, 99) * 1e6),
            "lateness_max_us": float(late.max() * 1e6), "scheduler": sched}


_HOP_CHILD = r"""
import sys, time
sys.path.insert(0, {src!r})
from motioncue.service.security import credentials_from
from motioncue.service.transport import open_session
import zenoh
u, pw = credentials_from(None, None)      # the bench's login, if any, from the environment
s = open_session("client", [{ep!r}], **({{"user": u, "password": pw}} if u else {{}}))
pub = s.declare_publisher("bench/hop", congestion_control=zenoh.CongestionControl.BLOCK, express=True,
                          priority=zenoh.Priority.REAL_TIME)
t0 = time.monotonic()
while not pub.matching_status.matching and time.monotonic() - t0 < 10: time.sleep(0.01)
time.sleep(0.3)
for i in range({n}):
    pub.put(repr(time.time()).encode())
    time.sleep({gap_s!r})
time.sleep(0.3)
s.close()
"""


def bench_hop(ep: str, n: int = 3000, user: str | None = None, password: str | None = None,
              gap_s: float = 0.001) -> dict:
    """One zenoh hop through the router at ``ep``: ``n`` samples ``gap_s`` apart, latency percentiles (us).

    ``user``: log in. At the FDM's 120 Hz (``gap_s`` 1/120) the processes sleep between samples and
    each sample pays the wake-up (measured: about 200 us more per hop than at 1 kHz on the 2-core VM).
    """
    from motioncue.service.transport import open_session

    src = str(Path(__file__).resolve().parents[1])
    auth = {"user": user, "password": password} if user is not None else {}
    s = open_session("client", [ep], **auth)
    lat: list[float] = []
    done = threading.Event()

    def on_sample(smp):               # timestamp on arrival, on zenoh's thread
        lat.append(time.time() - float(smp.payload.to_bytes()))
        if len(lat) >= n:
            done.set()

    sub = s.declare_subscriber("bench/hop", on_sample)
    env = dict(os.environ)
    for k in ("MOTIONCUE_ZENOH_USER", "MOTIONCUE_ZENOH_PASSWORD"):
        env.pop(k, None)
    if user is not None:
        env.update(MOTIONCUE_ZENOH_USER=user, MOTIONCUE_ZENOH_PASSWORD=password)
    child = subprocess.Popen([sys.executable, "-c", _HOP_CHILD.format(src=src, ep=ep, n=n, gap_s=gap_s)], env=env)
    try:
        done.wait(30 + n * gap_s)
    finally:
        child.wait(timeout=30 + n * gap_s)
        sub.undeclare()
        s.close()
    return _pct(lat[100:])


class _ChainProbe:
    """The bench's subscriber on the chain: when each state was sent, and when its pose target, legs
    target and leg command arrived (timestamped on zenoh's thread, no polling delay)."""

    def __init__(self):
        """Nothing sent or seen yet; READY not yet commanded."""
        from motioncue.service import wire

        self._wire = wire
        self.sent: dict[int, float] = {}
        self.got: dict[int, float] = {}
        self.commands: list = []      # (t_s, voltages) of every ENGAGED leg command, for the smoothness figures
        self.seen: dict[str, dict[int, float]] = {"pose_target": {}, "legs_target": {}}
        self.ready = threading.Event()

    def on_command(self, smp) -> None:
        """A leg command: READY noted, ENGAGED voltages kept, the first answer to a sent state timed."""
        t = time.perf_counter()
        wire = self._wire
        try:
            h, c = wire.decode(smp.payload.to_bytes())
        except wire.WireError:
            return
        if c.mode == wire.Mode.READY:
            self.ready.set()
        if c.mode == wire.Mode.ENGAGED:
            self.commands.append((h.t_s, np.array(c.voltages_v, float)))
        if c.target_seq in self.sent and c.target_seq not in self.got:
            self.got[c.target_seq] = t

    def on_stage(self, name: str):
        """The callback that times the first arrival of each seq of a stage's output ``name``."""
        def cb(smp):
            t = time.perf_counter()
            try:
                h = self._wire.decode(smp.payload.to_bytes())[0]
            except self._wire.WireError:
                return
            self.seen[name].setdefault(h.seq, t)
        return cb

    def subscribe(self, s, keys) -> list:
        """Declare the three subscribers on session ``s``; they are the caller's to undeclare."""
        return [s.declare_subscriber(keys.legs_command, self.on_command),
                s.declare_subscriber(keys.pose_target, self.on_stage("pose_target")),
                s.declare_subscriber(keys.legs_target, self.on_stage("legs_target"))]

    def latencies(self) -> list[float]:
        """Sent state to its first leg command (s), in seq order."""
        return [tg - self.sent[q] for q, tg in sorted(self.got.items())]

    def hops(self) -> dict:
        """Each stage's hop (s) for the states after the first 24 (warm-up)."""
        sent, got = self.sent, self.got
        warm = {q for q in sent if q > 24}
        pose, legs = self.seen["pose_target"], self.seen["legs_target"]
        return {"aircraft_state->pose_target": [pose[q] - sent[q] for q in warm if q in pose],
                "pose_target->legs_target": [legs[q] - pose[q] for q in warm if q in legs and q in pose],
                "legs_target->legs_command": [got[q] - legs[q] for q in warm if q in got and q in legs]}


def _play_fdm(s, keys, probe: _ChainProbe, seconds: float) -> None:
    """Play the FDM stage: its token, then once the controller is READY ``seconds`` of states at 120 Hz."""
    from motioncue.service import wire
    from motioncue.cueing.fdm import FlightDynamics
    import zenoh

    pub = s.declare_publisher(keys.aircraft_state, congestion_control=zenoh.CongestionControl.BLOCK,
                              express=True, priority=zenoh.Priority.REAL_TIME)
    # the bench plays the FDM stage: its liveliness token lets the controller engage on the cues
    fdm_token = s.liveliness().declare_token(keys.health("fdm"))
    probe.ready.wait(60)
    fdm = FlightDynamics(None)
    fdm.reset()
    n = int(seconds * 120)
    t_start = time.perf_counter()
    for k in range(1, n + 1):
        st = fdm.step()
        msg = wire.AircraftState(st.f_pilot_body_mps2, st.omega_body_rad_s, st.omega_dot_body_rad_s2,
                                 st.euler_rad, st.h_agl_m, st.vc_mps, st.on_ground)
        buf = wire.encode(msg, k, st.t_s)
        delay = t_start + k / 120.0 - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        probe.sent[k] = time.perf_counter()
        pub.put(buf)
    time.sleep(0.1)
    fdm.close()
    fdm_token.undeclare()
    pub.undeclare()


def _loop_from_log(log_dir: Path | None) -> dict:
    """The controller stage's 1 kHz loop figures, read from its log's closing lines (empty without a log)."""
    loop = {}
    if log_dir is not None:
        txt = (Path(log_dir) / "controller.log").read_text(errors="replace")
        m = re.search(r"lateness p50 (\d+) us p99 (\d+) us; body p50 (\d+) us p99 (\d+) us max (\d+) us, "
                      r"(\d+) bodies over", txt)
        m2 = re.search(r"(\d+) periods, (\d+) missed deadlines in (\d+) overruns", txt)
        if m:
            loop = {"lateness_p50_us": float(m.group(1)), "lateness_p99_us": float(m.group(2)),
                    "body_p50_us": float(m.group(3)), "body_p99_us": float(m.group(4)),
                    "body_max_us": float(m.group(5)), "bodies_over_one_period": int(m.group(6))}
        if m2:
            loop.update(periods=int(m2.group(1)), missed=int(m2.group(2)), overruns=int(m2.group(3)))
    return loop


def bench_chain(ep: str, d, pl, seconds: float = 12.0, log_dir: Path | None = None, user: str | None = None,
                password: str | None = None, platform: str | None = None) -> tuple[dict, dict, dict, dict, dict]:
    """Publish aircraft states at 120 Hz as the FDM would; time the matching leg command's arrival.

    Also times each stage's output at the same subscriber (``chain_hops_us``): the first hop
    includes two router traversals and the washout, the others one traversal and one stage
    (the controller's includes the wait for its next 1 kHz period, up to 1 ms).
    """
    from motioncue.flight.zenoh_runner import wait_tokens
    from motioncue.service.supervisor import Supervisor
    from motioncue.service.transport import Keys, open_session

    keys = Keys("bench")
    sup = Supervisor(ep, "bench", log_dir=log_dir, quiet=log_dir is None, user=user, password=password)
    auth = {"user": user, "password": password} if user is not None else {}
    try:
        for st in ("plant", "controller", "kinematics", "washout"):
            sup.start_stage(st, ["--platform", str(platform)] if platform else [])
        s = open_session("client", [ep], **auth)
        wait_tokens(s, keys, ("plant", "controller", "kinematics", "washout"), 60.0, sup)
        probe = _ChainProbe()
        subs = probe.subscribe(s, keys)
        _play_fdm(s, keys, probe, seconds)
        for x in subs:               # before the source phase: its fdm stage numbers its states from 1 again,
            x.undeclare()            # and its commands would match this phase's unanswered seqs (a 15 s "p99")
        source = bench_source(s, keys, sup, seconds)
        s.close()
        lat = probe.latencies()
        hops_pct = {k: _pct(v) for k, v in probe.hops().items()}
        smooth = command_smoothness(probe.commands, d.T)
    finally:
        sup.close()
    return _pct(lat[24:]), _loop_from_log(log_dir), hops_pct, smooth, source


def bench_source(session, keys, sup, seconds: float, rate_hz: float = 60.0) -> dict:
    """``source_to_command_us``: a FlightGear packet's send (its arrival on loopback, to ~20 us) to the first
    leg command whose target came from it, through an fdm stage with ``--source flightgear``.

    Each packet's f_x carries its index (1 mm/s^2 steps); the bench matches the aircraft state that
    carries it to the first command whose ``target_seq`` is that state's (after the state). The delay
    includes the source's hold until the next FDM period (up to 8.3 ms, 4.2 ms on average), which a
    scripted flight does not have. The fdm stage stays up until the supervisor closes.
    """
    import socket

    from motioncue.cueing.fdm import FT2M
    from motioncue.cueing.sources.fgnetfdm import HEAD, SIZE
    from motioncue.service import wire
    from motioncue.flight.zenoh_runner import wait_tokens

    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    port = udp.getsockname()[1]
    udp.close()
    state_seq: dict[int, int] = {}     # packet index -> seq of the first aircraft state carrying it
    state_t: dict[int, float] = {}     # state seq -> its arrival here
    got_commands: dict[int, float] = {}

    def on_state(smp):
        t = time.perf_counter()
        try:
            h, m = wire.decode(smp.payload.to_bytes(), wire.MsgType.AIRCRAFT_STATE)
        except wire.WireError:
            return
        state_seq.setdefault(int(round(m.f_pilot_body_mps2[0] / 0.001)), h.seq)
        state_t.setdefault(h.seq, t)

    def on_command(smp):
        t = time.perf_counter()
        try:
            c = wire.decode(smp.payload.to_bytes(), wire.MsgType.LEGS_COMMAND)[1]
        except wire.WireError:
            return
        if c.target_seq in state_t and c.target_seq not in got_commands and t >= state_t[c.target_seq]:
            got_commands[c.target_seq] = t

    subs = [session.declare_subscriber(keys.aircraft_state, on_state),
            session.declare_subscriber(keys.legs_command, on_command)]
    sup.start_stage("fdm", ["--source", f"flightgear:udp://127.0.0.1:{port}?resume_after_s=0.2", "--no-wait-ready"])
    sent: dict[int, float] = {}
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if not wait_tokens(session, keys, ("fdm",), 30.0, sup):
            return {}
        tail = bytes(SIZE - HEAD.size)
        t0 = time.perf_counter()
        for k in range(1, int(seconds * rate_hz) + 1):
            delay = t0 + k / rate_hz - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            head = HEAD.pack(24, 0, 0.0, 0.6, 300.0, 100.0, *([0.0] * 16), k * 0.001 / FT2M, 0.0,
                             -9.80665 / FT2M, 0.0, 0.0)
            sent[k] = time.perf_counter()
            tx.sendto(head + tail, ("127.0.0.1", port))
        time.sleep(0.2)
    finally:
        tx.close()
        for x in subs:
            x.undeclare()
    warm = int(rate_hz)                # the first second: the source's resume and the re-engagement
    lat = [got_commands[state_seq[k]] - sent[k] for k in sent
           if k > warm and k in state_seq and state_seq[k] in got_commands]
    return _pct(lat) if lat else {}


def command_smoothness(commands: list, T: float, f_hz: float = 120.0) -> dict:
    """``voltage_step_p99_v`` and ``fdm_rate_line_v`` of recorded leg commands (t_s, voltages) (control.smoothness)."""
    from motioncue.control.smoothness import line_amplitude_v, voltage_step_p99_v

    if len(commands) < 8:
        return {"voltage_step_p99_v": None, "fdm_rate_line_v": None, "commands": len(commands)}
    cmds = sorted(commands, key=lambda c: c[0])
    t = np.array([c[0] for c in cmds])
    u = np.array([c[1] for c in cmds])
    return {"voltage_step_p99_v": voltage_step_p99_v(u, t, T), "fdm_rate_line_v": line_amplitude_v(u, t, f_hz),
            "commands": len(cmds)}


def _idle_settings() -> dict:
    """How this machine's idle CPUs wait (it decides the 1 kHz loop's missed periods on a VM)."""
    out = {}
    for key, path in (("cpuidle_governor", "/sys/devices/system/cpu/cpuidle/current_governor"),
                      ("guest_halt_poll_ns", "/sys/module/haltpoll/parameters/guest_halt_poll_ns")):
        try:
            v = Path(path).read_text().strip()
        except OSError:
            continue
        out[key] = int(v) if v.isdigit() else v
    return out


#: seconds a start-up run may take to ENGAGED (a cold numba cache compiles first), and to stop
STARTUP_LIMIT_S = 180.0
STOP_LIMIT_S = 60.0


def _startup_once(platform: str) -> dict:
    """One ``motioncue up`` (its own router on a free loopback port): the times of its stderr lines."""
    import tempfile

    from motioncue.service.transport import free_port

    marks: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-m", "motioncue", "up", "--platform", platform, "--connect",
                                 f"tcp/127.0.0.1:{free_port()}", "--log-dir", tmp],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

        def read():
            for line in proc.stderr:
                for key, text in (("raising", "controller: RAISING"), ("engaged", "controller: ENGAGED"),
                                  ("parked", "controller: PARKED"), ("compiling", "compiling them")):
                    if text in line and key not in marks:
                        marks[key] = time.monotonic() - t0

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        try:
            while "engaged" not in marks and proc.poll() is None and time.monotonic() - t0 < STARTUP_LIMIT_S:
                time.sleep(0.01)
            t_sig = time.monotonic() - t0
            proc.send_signal(2)                       # SIGINT: park, then stop every stage
            proc.wait(timeout=STOP_LIMIT_S)
            t_exit = time.monotonic() - t0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
            reader.join(timeout=5)
    if "engaged" not in marks:
        raise RuntimeError(f"motioncue up never engaged within {STARTUP_LIMIT_S:.0f} s (exit {proc.returncode})")
    parked = marks.get("parked", t_exit)
    return {"to_engaged": marks["engaged"], "raise": marks["engaged"] - marks.get("raising", marks["engaged"]),
            "park": parked - t_sig, "after_park": t_exit - parked, "cold": "compiling" in marks}


def bench_startup(platform: str = "full-size", runs: int = 3) -> dict:
    """``motioncue up`` from launch to its first ENGAGED command (the physical raise included, and
    alone), the park after SIGINT and every process stopped after the park: medians of ``runs``.

    The first run after an install or a kernel change compiles (``cold_runs`` counts those).
    """
    rs = [_startup_once(platform) for _ in range(runs)]
    med = {k: float(np.median([r[k] for r in rs])) for k in ("to_engaged", "raise", "park", "after_park")}
    return {**med, "runs": runs, "cold_runs": sum(r["cold"] for r in rs), "platform": platform}


def bench_mpc(scenario, rig, seconds: float) -> dict:
    """The rig's own MPC washout, as the real-time stage runs it (time-bounded solves), on the scenario's
    aircraft motion: solve p50, p99, max (us), the period (us) and what the bound did.

    ``p99_vs_half_period`` below 1 means the p99 solve fits in half the MPC's solve period;
    ``max_vs_period`` below 1 that no solve took a whole period. ``timeouts``: solves OSQP stopped
    at the time budget; ``failures``: solves the plan braked for instead (any cause);
    ``unfinished``: stopped solves applied because their constraints held.
    """
    from motioncue.cueing.fdm import FDM_DT_S, FlightDynamics
    from motioncue.cueing.washout import load_washout_config, make_washout
    from motioncue.flight.selection import profile_word_path

    from motioncue.cueing.lookahead import for_washout

    pl = rig.platform
    wo = make_washout(load_washout_config(profile_word_path("mpc", rig.name)), FDM_DT_S, pl, realtime=True)
    la = for_washout(wo)                 # a look-ahead MPC: the source forecasts, as the fdm stage does
    fdm = FlightDynamics(scenario, lookahead=la)
    fdm.reset()
    f, w, fc = [], [], []
    for _ in range(int(seconds / FDM_DT_S)):
        s = fdm.step()
        if s is None:
            break
        f.append(s.f_pilot_body_mps2.copy())
        w.append(s.omega_body_rad_s.copy())
        fc.append(s.forecast)
    fdm.close()
    for fk, wk, ck in zip(f, w, fc):
        if ck is not None:
            wo.take_forecast(ck)
        wo.step(fk, wk)
    t = np.array(wo.solve_times_s) * 1e6
    period_us = wo.T_solve * 1e6
    p50, p99 = np.percentile(t, [50, 99]) if len(t) else (float("nan"), float("nan"))
    mx = float(t.max()) if len(t) else float("nan")
    out = {"p50": float(p50), "p99": float(p99), "max": mx,
           "solves": int(len(t)), "failures": wo.failures, "timeouts": wo.timeouts, "unfinished": wo.unfinished,
           "overruns": wo.overruns, "period_us": period_us,
           "p99_vs_half_period": float(p99 / (0.5 * period_us)), "max_vs_period": mx / period_us}
    if la is not None:                   # the fdm stage's own cost of it, per solve (before the state goes out)
        ft = np.array(la.times_s) * 1e6
        out["forecast_us"] = {"p50": float(np.percentile(ft, 50)), "p99": float(np.percentile(ft, 99)),
                              "max": float(ft.max()), "forecasts": int(len(ft)), "failures": la.failures}
    return out


def run_bench(quick: bool = False, user: str | None = None, password: str | None = None,
              platform: str | None = None) -> dict:
    """Every figure of ``motioncue bench``; ``user``/``password``: its router is secured with that login
    and every session and stage logs in with it (the secured transport's cost is then in the figures);
    ``platform``: the profile to measure on (default the paper's)."""
    import platform as _platform
    import tempfile

    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.rig import load_rig
    from motioncue.service.supervisor import Supervisor
    from motioncue.service.transport import free_port

    rig = load_rig(platform=platform)
    d, pl = rig.design, rig.platform
    phys = rig.plant_physics
    sc = resolve_scenario(None)
    out: dict = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                             "processor": _platform.processor() or _platform.machine(), **_idle_settings()},
                 "scenario": sc.name, "platform": rig.name, "quick": bool(quick)}
    t_all = time.perf_counter()
    pb = bench_pipeline(sc, d, pl, phys, rig.profile.washout_path, rounds=1 if quick else 3)
    out["jsbsim_steps_per_s"] = pb["jsbsim"]
    out["pipeline_steps_per_s"] = pb["pipeline"]
    out["pipeline_vs_jsbsim"] = pb["ratio"]
    out["pipeline_stepwise_steps_per_s"] = pb["stepwise"]
    out["pipeline_realtime_factor"] = pb["pipeline"] / 120.0
    out["pipeline_wall_time_s"] = pb["wall"]
    out["stage_step_us"] = pb["stages"]
    ik, clamp_t = bench_ik(pl)
    by_rig = {}
    for name in dict.fromkeys((rig.name, "paper", "full-size")):       # the bench's rig first, then both
        by_rig[name] = bench_mpc(sc, rig if name == rig.name else load_rig(platform=name), 4.0 if quick else 30.0)
    out["mpc_solve_us"] = by_rig[rig.name]
    out["mpc_solve_by_rig_us"] = by_rig
    out["ik_poses_per_s"] = ik
    out["ik_clamp_single_us"] = clamp_t
    out["loop_1khz"] = bench_loop_1khz(d, pl, 1.5 if quick else 10.0, physical=phys)
    out["loop_1khz_empty_body"] = bench_loop_1khz(d, pl, 1.5 if quick else 10.0, work=False, physical=phys)
    rt_cfg = realtime_config(d).model_copy(update={"idle_poll": True})
    out["loop_1khz_idle_poll"] = bench_loop_1khz(d, pl, 1.5 if quick else 10.0, rt_cfg=rt_cfg, physical=phys)
    ep = f"tcp/127.0.0.1:{free_port()}"
    sup = Supervisor(ep, "bench", quiet=True, user=user, password=password)
    try:
        sup.start_router()
        out["zenoh_hop_latency_us"] = bench_hop(ep, 1000 if quick else 3000, user, password)
        out["zenoh_hop_latency_120hz_us"] = bench_hop(ep, 150 if quick else 900, user, password, gap_s=1.0 / 120.0)
        with tempfile.TemporaryDirectory() as tmp:
            chain, loop_service, hops, smooth, source = bench_chain(ep, d, pl, 3.0 if quick else 12.0, Path(tmp),
                                                                    user, password, platform)
        out["chain_latency_us"] = chain
        # the chain's one deliberate delay, named: the controller holds each target PACING_DELAY_PERIODS
        # periods after its stamped period (control/pacing.py: arrival jitter would otherwise reach the
        # reference shaper and the voltages); the chain's latency without it, and the washout stage's
        # own part of its hop (the hop minus a 120 Hz zenoh hop in and one out)
        from motioncue.service.stages.controller import PACING_DELAY_PERIODS

        pacing = PACING_DELAY_PERIODS * d.T * 1e6
        out["pacing_delay_us"] = pacing
        out["chain_latency_less_pacing_us"] = {k: (v - pacing if v is not None else None) for k, v in chain.items()}
        hop120 = out["zenoh_hop_latency_120hz_us"]["p50"]
        wo_hop = hops.get("aircraft_state->pose_target", {}).get("p50")
        out["washout_stage_added_us"] = {"p50": wo_hop - 2 * hop120 if wo_hop is not None and hop120 else None}
        out["source_to_command_us"] = source
        out["chain_hops_us"] = hops
        out["loop_1khz_in_service"] = loop_service
        # the real-time service's command stream (ENGAGED legs/command at 1 kHz, FDM states at 120 Hz)
        out["voltage_step_p99_v"] = smooth["voltage_step_p99_v"]
        out["fdm_rate_line_v"] = smooth["fdm_rate_line_v"]
        out["smoothness_commands"] = smooth["commands"]
    finally:
        sup.close()
    out["startup_time_s"] = bench_startup("full-size", 1 if quick else 3)
    out["bench_wall_time_s"] = time.perf_counter() - t_all
    return out


def median_of_runs(results: list[dict]) -> dict:
    """One result of several ``run_bench`` results: each number the median over the runs (``runs``: how many).

    Text and other values are the first run's; a figure missing from a run is the median of the
    runs that have it. One run is returned as it is, with ``runs`` 1.
    """
    def merge(vals: list):
        first = vals[0]
        if isinstance(first, dict):
            keys = list(dict.fromkeys(k for v in vals if isinstance(v, dict) for k in v))
            return {k: merge([v[k] for v in vals if isinstance(v, dict) and k in v]) for k in keys}
        nums = [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
        if nums and all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in vals):
            m = float(np.median(nums))
            return int(round(m)) if all(isinstance(v, int) for v in nums) and m.is_integer() else m
        return first

    if len(results) == 1:             # as it is (the same object), with ``runs``
        results[0]["runs"] = 1
        return results[0]
    out = merge(list(results))
    out["runs"] = len(results)
    return out


# ---------------------------------------------------------------- bench --compare
#: a figure is flagged when it got more than this much worse than the saved run's (0.20: 20 %)
REGRESSION_TOLERANCE = 0.20
#: figures (dotted keys) that describe the run, not its speed: printed, never flagged
_INFO_KEYS = re.compile(r"(machine|scenario|platform|quick|comparison)(\..*)?|bench_wall_time_s|smoothness_commands|runs"
                        r"|.*\.(periods|solves|scheduler|runs|cold_runs|platform)|mpc_solve_(us|by_rig_us\.[^.]+)\.period_us")


def figure_direction(key: str) -> str | None:
    """Which way a figure of ``motioncue bench --json`` (dotted key) is better: "higher", "lower", or
    "info" (describes the run: machine, counts of work done, the MPC's period); None: no rule.

    Throughputs (``*_per_s``) and the pipeline's ratios are better higher; times (``*_us`` and what
    they hold, ``*_time_s``), missed periods, overruns, failures, control bodies longer than a
    period and voltages (``*_v``: the command stream's steps) lower.
    """
    if _INFO_KEYS.fullmatch(key):
        return "info"
    last = key.rsplit(".", 1)[-1]
    if key.endswith(("_per_s", "pipeline_vs_jsbsim", "pipeline_realtime_factor")):
        return "higher"
    if (any(part.endswith(("_us", "_time_s")) for part in key.split("."))
            or last in ("missed", "overruns", "failures", "timeouts", "unfinished", "bodies_over_one_period")
            or key.endswith(("_time_s", "_v", "_vs_half_period", "_vs_period"))):
        return "lower"
    return None


def flatten_figures(r: dict, prefix: str = "") -> dict:
    """The leaves of a bench result under dotted keys (``chain_latency_us.p50``)."""
    out = {}
    for k, v in r.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten_figures(v, key + "."))
        else:
            out[key] = v
    return out


def _number(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
        return None
    return float(v)


def _worse_fraction(old: float, new: float, direction: str) -> float:
    """How much worse ``new`` is than ``old`` (0.25: 25 %; < 0: better): the drop of a figure better
    higher, the rise of one better lower, relative to ``old`` (from 0: +-inf, or 0 if equal)."""
    rise = new - old if direction == "lower" else old - new
    if old == 0:
        return 0.0 if rise == 0 else math.copysign(math.inf, rise)
    return rise / abs(old)


def compare_bench(old: dict, new: dict, tolerance: float = REGRESSION_TOLERANCE) -> list[dict]:
    """Every figure of ``new`` (a ``motioncue bench --json`` result) against a saved run ``old``.

    One row per dotted key of either: {``key``, ``old``, ``new``, ``direction``
    (:func:`figure_direction`), ``worse`` (the fraction it got worse, < 0 better, None when not
    compared), ``status``}. ``status`` is "regressed" (more than ``tolerance`` worse), "ok",
    "info" (describes the run; "differs" when the two differ: another machine, scenario or
    platform, a --quick run against a full one), "missing" (in the saved run, not in this one),
    "new" (not in the saved run), "not measured" (None or NaN in either), or "no rule" (a
    figure :func:`figure_direction` does not know).
    """
    fo, fn = (flatten_figures({k: v for k, v in r.items() if k != "comparison"}) for r in (old, new))
    rows = []
    for key in list(fn) + [k for k in fo if k not in fn]:
        a, b = fo.get(key), fn.get(key)
        d = figure_direction(key)
        row = {"key": key, "old": a, "new": b, "direction": d, "worse": None}
        if key not in fn:
            row["status"] = "missing"
        elif key not in fo:
            row["status"] = "new"
        elif d == "info":
            row["status"] = "info" if a == b else "differs"
        elif d is None:
            row["status"] = "no rule"
        elif _number(a) is None or _number(b) is None:
            row["status"] = "not measured"
        else:
            row["worse"] = _worse_fraction(_number(a), _number(b), d)
            row["status"] = "regressed" if row["worse"] > tolerance else "ok"
        rows.append(row)
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.0f}" if math.isfinite(v) and abs(v) >= 1000 else f"{v:.4g}"
    return "-" if v is None else str(v)


def format_comparison(rows: list[dict], tolerance: float = REGRESSION_TOLERANCE) -> list[str]:
    """The comparison as text lines: one per figure (saved, now, change; REGRESSED flagged), then a summary."""
    w = max([len(r["key"]) for r in rows] + [6])
    lines = [f"{'figure':<{w}}  {'saved':>10}  {'now':>10}  change"]
    for r in rows:
        if r["status"] == "info":
            continue
        if r["worse"] is None:
            change = r["status"]
        else:
            pct = f"{abs(r['worse']):.0%}" if math.isfinite(r["worse"]) else "from 0"
            change = ("same" if r["worse"] == 0 else f"{pct} {'worse' if r['worse'] > 0 else 'better'}"
                      f" ({r['direction']} is better)")
            if r["status"] == "regressed":
                change += f"  REGRESSED (> {tolerance:.0%} worse)"
        lines.append(f"{r['key']:<{w}}  {_fmt(r['old']):>10}  {_fmt(r['new']):>10}  {change}")
    bad = [r["key"] for r in rows if r["status"] == "regressed"]
    gone = [r["key"] for r in rows if r["status"] == "missing"]
    lines.append(f"{len(bad)} figure(s) more than {tolerance:.0%} worse than the saved run"
                 + (f": {', '.join(bad)}" if bad else "")
                 + (f"; missing from this run: {', '.join(gone)}" if gone else ""))
    return lines


def load_bench_json(path: str | Path) -> dict:
    """A saved ``bench --json`` result (``--compare``); a :class:`MotioncueError` naming the file when it is not one."""
    try:
        old = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise MotioncueError(f"--compare: cannot read a saved bench run from {path}: {exc}") from None
    if not isinstance(old, dict) or "pipeline_steps_per_s" not in old:
        raise MotioncueError(f"--compare: {path} is not the output of 'motioncue bench --json' (no pipeline_steps_per_s)")
    return old


def format_bench(r: dict) -> list[str]:
    """The readable summary of a bench result, as text lines."""
    lines = [f"JSBSim bare            {r['jsbsim_steps_per_s']:10.0f} steps/s",
             f"pipeline (in-process)  {r['pipeline_steps_per_s']:10.0f} FDM steps/s "
             f"({r['pipeline_vs_jsbsim']:.3f} of JSBSim, {r['pipeline_realtime_factor']:.1f}x real time)"]
    for k, v in r["stage_step_us"].items():
        lines.append(f"  {k:20s} p50 {v['p50']:8.1f} us  p99 {v['p99']:8.1f} us")
    lines.append(f"IK                     {r['ik_poses_per_s']:10.3g} poses/s; IK + clamp one pose p50 "
                 f"{r['ik_clamp_single_us']['p50']:.0f} us")
    for name, key in (("1 kHz loop alone", "loop_1khz"), ("same, empty body", "loop_1khz_empty_body"),
                      ("same, idle-polled CPU", "loop_1khz_idle_poll")):
        l = r[key]
        lines.append(f"{name:22s} missed {l['missed']} of {l['periods']} in {l['overruns']} overruns, lateness p99 "
                     f"{l['lateness_p99_us']:.0f} us, max {l['lateness_max_us']:.0f} us ({l['scheduler']})")
    h, c = r["zenoh_hop_latency_us"], r["chain_latency_us"]
    lines.append(f"zenoh hop              p50 {h['p50']:.0f} us  p99 {h['p99']:.0f} us")
    lines.append(f"chain state->command   p50 {c['p50']:.0f} us  p99 {c['p99']:.0f} us")
    for k, v in r["chain_hops_us"].items():
        if isinstance(v, dict):
            lines.append(f"  {k:32s} p50 {v['p50']:6.0f} us  p99 {v['p99']:6.0f} us")
    lines.append(f"1 kHz loop in service  {r['loop_1khz_in_service']}")
    if r.get("voltage_step_p99_v") is not None:
        lines.append(f"command stream         voltage step p99 {r['voltage_step_p99_v']:.3f} V, line at 120 Hz "
                     f"{r['fdm_rate_line_v']:.3g} V ({r['smoothness_commands']} ENGAGED commands)")
    lines.append(f"bench took {r['bench_wall_time_s']:.0f} s")
    return lines
