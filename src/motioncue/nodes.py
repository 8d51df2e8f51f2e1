"""Zenoh nodes: each stage's transport-free core behind a thin shell.

A node decodes, steps its core, encodes, publishes; malformed samples are dropped and
counted; SIGINT/SIGTERM close the session cleanly. Every node declares a liveliness
token ``motioncue/{rig}/health/{stage}`` once its subscribers and publishers are in place.

Two timing modes:
- real time (default): the FDM paces on the wall clock, the controller runs its own
  1 kHz clock on the LATEST leg target and measurement;
- lockstep (``--lockstep``): every sample is processed in order and the FDM waits for
  the controller to finish each FDM period, so the run is deterministic and equals the
  in-process pipeline (tests/test_zenoh.py).
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import wire
from .errors import MotioncueError
from .rt import STAGE_PRIORITY, PeriodicClock, enter_realtime, process_realtime
from .transport import Fifo, Keys, Latest, Ring, open_session

def _zenoh():
    import zenoh

    return zenoh


def log(stage: str, msg: str) -> None:
    print(f"motioncue[{stage}] {msg}", file=sys.stderr, flush=True)


@dataclass
class NodeArgs:
    rig: str = "sim"
    connect: list[str] | None = None
    config_file: str | None = None
    lockstep: bool = False
    extra: dict = field(default_factory=dict)
    user: str | None = None
    password: str | None = None


class Node:
    name = "node"

    def __init__(self, args: NodeArgs):
        self.args = args
        self.keys = Keys(args.rig)
        self.stop = threading.Event()
        self.malformed: dict[str, int] = {}
        self.errors: dict[str, int] = {}       # samples whose handling raised (see on_each)
        self.lock = threading.Lock()            # the stage's core: zenoh callbacks vs main thread
        self.session = None
        self._token = None
        self._seq = 0

    # ---------------------------------------------------------------- plumbing
    def _install_signals(self) -> None:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self.stop.set())
        if self.args.extra.get("exit_with_parent"):
            import os

            ppid = os.getppid()

            def watch():
                while not self.stop.wait(0.5):
                    if os.getppid() != ppid:       # the supervisor died: stop like on SIGINT
                        log(self.name, "supervisor gone: stopping")
                        self.stop.set()

            threading.Thread(target=watch, daemon=True, name="parent-watch").start()

    def publisher(self, key: str, express: bool = True, realtime: bool = True):
        z = _zenoh()
        return self.session.declare_publisher(key, congestion_control=z.CongestionControl.BLOCK,
                                              priority=z.Priority.REAL_TIME if realtime else z.Priority.DATA,
                                              express=express)

    def subscribe(self, key: str, handler):
        return self.session.declare_subscriber(key, handler)

    def on_each(self, key: str, expect: wire.MsgType, fn):
        """Subscribe to ``key`` and run ``fn(header, msg)`` for every well-formed sample.

        ``fn`` runs on zenoh's receiving thread, under ``self.lock``, as the sample arrives:
        no hand-off to a main thread through a queue (a context switch and a GIL transfer
        per sample saved). Zenoh delivers one subscriber's samples in order, one at a time.
        Malformed samples are dropped and counted; an error in ``fn`` is logged and counted
        and the stage keeps running (the controller fades to neutral when targets go stale).
        """
        def cb(sample):
            try:
                d = self.decode(key, sample.payload.to_bytes(), expect)
                if d is None or self.stop.is_set():
                    return
                with self.lock:
                    fn(*d)
            except Exception as exc:  # noqa: BLE001 - a running stage never dies of one sample
                n = self.errors.get(key, 0) + 1
                self.errors[key] = n
                if n <= 3 or n % 1000 == 0:
                    log(self.name, f"error #{n} handling a sample on {key}: {exc.__class__.__name__}: {exc}")

        return self.session.declare_subscriber(key, cb)

    def wait_matching(self, pubs, timeout_s: float = 20.0) -> bool:
        t0 = time.monotonic()
        while not self.stop.is_set() and time.monotonic() - t0 < timeout_s:
            if all(p.matching_status.matching for p in pubs):
                return True
            time.sleep(0.01)
        return False

    def design_and_platform(self):
        """The controller design and platform this stage's --config / --platform name."""
        from .cli import _load_design, _load_platform

        d = _load_design(self.args.extra.get("config"))
        return d, _load_platform(self.args.extra.get("platform"), d)

    def announce(self) -> None:
        """Declare this stage alive; first (once set up) raise its threads to real-time priority."""
        if self.args.extra.get("realtime", False):
            log(self.name, f"threads: {process_realtime(STAGE_PRIORITY[self.name])}")
        self._token = self.session.liveliness().declare_token(self.keys.health(self.name))

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def decode(self, key: str, buf: bytes | None, expect: wire.MsgType):
        if buf is None:
            return None
        try:
            return wire.decode(buf, expect)
        except wire.WireError as exc:
            n = self.malformed.get(key, 0) + 1
            self.malformed[key] = n
            if n <= 3 or n % 1000 == 0:
                log(self.name, f"dropped malformed sample #{n} on {key}: {exc}")
            return None

    def run(self) -> int:
        self._install_signals()
        try:
            auth = {"user": self.args.user, "password": self.args.password} if self.args.user else {}
            self.session = open_session("client", self.args.connect, None, self.args.config_file, **auth)
        except Exception as exc:  # noqa: BLE001 - zenoh errors are not MotioncueErrors
            log(self.name, f"cannot open a zenoh session: {exc}")
            return 3
        rc = 0
        try:
            rc = self.loop() or 0
        except MotioncueError as exc:
            log(self.name, f"error: {exc}")
            rc = 2
        finally:
            try:
                if self._token is not None:
                    self._token.undeclare()
            finally:
                self.session.close()
        if self.malformed:
            log(self.name, f"malformed samples dropped: {self.malformed}")
        if self.errors:
            log(self.name, f"samples whose handling failed: {self.errors}")
        return rc

    def loop(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError


# ==================================================================== FDM
class FdmNode(Node):
    """Runs the JSBSim scenario and publishes ``aircraft/state`` at the FDM rate."""

    name = "fdm"

    def loop(self) -> int:
        from .fdm import FlightDynamics

        x = self.args.extra
        fdm = FlightDynamics(x.get("scenario"))
        fdm.reset()
        duration = x.get("duration") or fdm.end_time_s
        pub = self.publisher(self.keys.aircraft_state)
        cmds = Fifo() if self.args.lockstep else Latest()
        sub = self.subscribe(self.keys.sync_period if self.args.lockstep else self.keys.legs_command, cmds)
        self.announce()
        if not self.wait_matching([pub]):
            log(self.name, "nobody subscribes to aircraft/state; exiting")
            return 4
        if not self.args.lockstep and x.get("wait_ready", True):
            ok = self._wait_ready(cmds, x.get("ready_timeout_s", 60.0))
            sub.undeclare()          # 1 kHz callbacks are not needed any more
            sub = None
            if not ok:
                return 0 if self.stop.is_set() else 5
        t_wall0 = time.perf_counter()
        n = 0
        try:
            while not self.stop.is_set():
                s = fdm.step()
                if s is None or s.t_s > duration + 1e-9:
                    break
                msg = wire.AircraftState(s.f_pilot_body_mps2, s.omega_body_rad_s, s.omega_dot_body_rad_s2,
                                         s.euler_rad, s.h_agl_m, s.vc_mps, s.on_ground)
                seq = self.next_seq()
                if not self.args.lockstep:
                    delay = t_wall0 + s.t_s - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                pub.put(wire.encode(msg, seq, s.t_s))
                n += 1
                if self.args.lockstep and not self._wait_period(cmds, seq):
                    log(self.name, f"lockstep: no end-of-period command for FDM step {seq}; stopping")
                    return 6
        finally:
            fdm.close()
            if sub is not None:
                sub.undeclare()
        log(self.name, f"scenario done: {n} samples published")
        return 0

    def _wait_ready(self, cmds, timeout_s: float) -> bool:
        t0 = time.monotonic()
        while not self.stop.is_set() and time.monotonic() - t0 < timeout_s:
            d = self.decode(self.keys.legs_command, cmds.take(), wire.MsgType.LEGS_COMMAND)
            if d is not None and d[1].mode in (wire.Mode.READY, wire.Mode.ENGAGED):
                return True
            time.sleep(0.005)
        if not self.stop.is_set():
            log(self.name, f"the controller did not report READY within {timeout_s} s")
        return False

    def _wait_period(self, cmds: Fifo, seq: int, timeout_s: float = 20.0) -> bool:
        t0 = time.monotonic()
        while not self.stop.is_set() and time.monotonic() - t0 < timeout_s:
            d = self.decode(self.keys.legs_command, cmds.get(0.05), wire.MsgType.LEGS_COMMAND)
            if d is not None and d[1].target_seq == seq and d[1].flags & wire.FLAG_END_OF_PERIOD:
                return True
        return False


# ==================================================================== washout
class WashoutNode(Node):
    """``aircraft/state`` -> washout -> ``platform/pose_target``; live-tunable."""

    name = "washout"

    def loop(self) -> int:
        from .config import load_yaml
        from .washout import RetunableWashout, load_washout_config

        x = self.args.extra
        path = x.get("washout")
        cfg = load_washout_config(path)
        dt = float(x.get("dt_s", 1.0 / 120.0))
        wo = RetunableWashout(cfg, dt, blend_time_s=float(x.get("blend_time_s", 2.0)))
        wo.step(np.array([0.0, 0.0, -9.80665]), np.zeros(3))    # compile the kernel before announcing
        wo.reset()
        tunes = Fifo()
        pub = self.publisher(self.keys.pose_target)
        status = self.publisher(self.keys.config_washout_status, express=False, realtime=False)
        last_t = None

        def on_state(h, s):
            nonlocal last_t
            if last_t is not None and abs((h.t_s - last_t) - dt) > 1e-6 and h.t_s > last_t:
                log(self.name, f"FDM step {h.t_s - last_t:.6f} s differs from the washout's {dt:.6f} s")
            last_t = h.t_s
            pose = wo.step(s.f_pilot_body_mps2, s.omega_body_rad_s)
            pub.put(wire.encode(wire.PoseTarget(pose), h.seq, h.t_s))

        sub = self.on_each(self.keys.aircraft_state, wire.MsgType.AIRCRAFT_STATE, on_state)
        sub_cfg = self.subscribe(self.keys.config_washout, tunes)
        self.wait_matching([pub])
        self.announce()
        mtime = Path(path).stat().st_mtime if path else None
        last_check = time.monotonic()
        while not self.stop.wait(0.05):
            # live tuning: a put on config/washout, or the YAML file changing on disk
            for text in tunes.drain():
                self._retune(wo, text.decode("utf-8", "replace"), self.keys.config_washout, status, load_yaml,
                             load_washout_config)
            if path and time.monotonic() - last_check > 0.5:
                last_check = time.monotonic()
                try:
                    mt = Path(path).stat().st_mtime
                except OSError:
                    mt = mtime
                if mt != mtime:
                    mtime = mt
                    self._retune(wo, None, path, status, load_yaml, load_washout_config)
        sub.undeclare()
        sub_cfg.undeclare()
        return 0

    def _retune(self, wo, text, source, status, load_yaml, load_washout_config) -> None:
        import yaml

        from .errors import ConfigError

        try:
            if text is None:
                cfg = load_washout_config(source)
            else:
                try:
                    data = yaml.safe_load(text)
                except yaml.YAMLError as exc:
                    raise ConfigError(f"malformed YAML on {source}: {exc}") from None
                if not isinstance(data, dict):
                    raise ConfigError(f"{source}: top level must be a mapping")
                cfg = load_washout_config(source, data=data)
        except ConfigError as exc:
            log(self.name, f"refused washout update, keeping the old one: {exc}")
            status.put(json.dumps({"ok": False, "error": str(exc), "source": str(source)}))
            return
        with self.lock:                 # parsed above, outside the lock: the callback waits only for this
            wo.retune(cfg)
        log(self.name, f"washout retuned from {source} (blend {wo.blend_time_s} s)")
        status.put(json.dumps({"ok": True, "source": str(source), "retunes": wo.retunes}))


# ==================================================================== kinematics
class KinematicsNode(Node):
    """``platform/pose_target`` -> IK + workspace clamp -> ``legs/target``."""

    name = "kinematics"

    def loop(self) -> int:
        from .workspace import WorkspaceClamp

        x = self.args.extra
        d, pl = self.design_and_platform()
        clamp = WorkspaceClamp(pl, float(x.get("dt_s", 1.0 / 120.0)))
        clamp.step(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0]))    # compile (static and speed paths) before announcing
        clamp = WorkspaceClamp(pl, float(x.get("dt_s", 1.0 / 120.0)))
        clamp.reset()
        pub = self.publisher(self.keys.legs_target)

        def on_pose(h, p):
            res = clamp.step(p.pose_offset)
            msg = wire.LegsTarget(res.lengths_m, res.pose_offset, h.seq, wire.limits_to_mask(res.limits))
            pub.put(wire.encode(msg, h.seq, h.t_s))

        sub = self.on_each(self.keys.pose_target, wire.MsgType.POSE_TARGET, on_pose)
        self.wait_matching([pub])
        self.announce()
        self.stop.wait()
        sub.undeclare()
        return 0


# ==================================================================== plant
class PlantNode(Node):
    """The simulated platform: applies each ``legs/command`` for one period, publishes ``legs/measured``."""

    name = "plant"

    def loop(self) -> int:
        from .plant import SimulatedPlant

        x = self.args.extra
        d, pl = self.design_and_platform()
        noise = d.config.plant.sensor_noise_m if x.get("sensor_noise_m") is None else x["sensor_noise_m"]
        plant = SimulatedPlant(d.Phi, d.Gam, d.model.H, d.model.E, pl.neutral_lengths_m, noise, d.config.plant.seed)
        start = pl.neutral_lengths_m if x.get("start", "parked") == "neutral" else pl.parked_lengths_m
        plant.reset(plant.state_for_lengths(start))
        vmax = d.config.voltage_limit_v
        T = d.T
        pub = self.publisher(self.keys.legs_measured)
        st = {"y": plant.measure().copy(), "last_cmd": 0, "t_s": 0.0, "last_pub": 0.0}

        def on_command(h, c):
            st["y"] = plant.step(np.clip(c.voltages_v, -vmax, vmax)).copy()
            st["last_cmd"], st["t_s"] = h.seq, h.t_s + T
            pub.put(wire.encode(wire.LegsMeasured(plant.neutral + st["y"], h.seq), h.seq, st["t_s"]))
            st["last_pub"] = time.monotonic()

        sub = self.on_each(self.keys.legs_command, wire.MsgType.LEGS_COMMAND, on_command)
        self.wait_matching([pub])
        self.announce()
        while not self.stop.wait(0.02):
            # no command for a while: keep publishing the current measurement (a sensor does),
            # so that a (re)started controller can close the loop
            with self.lock:
                if time.monotonic() - st["last_pub"] > 0.02:
                    n = st["last_cmd"]
                    pub.put(wire.encode(wire.LegsMeasured(plant.neutral + st["y"], n), n, st["t_s"]))
                    st["last_pub"] = time.monotonic()
        sub.undeclare()
        return 0


# ==================================================================== controller
class ControllerNode(Node):
    """The 1 kHz loop: shaper + observer + eigenstructure controller, with the safety sequencer."""

    name = "controller"

    def loop(self) -> int:
        from .loop import ControlLoop

        x = self.args.extra
        d, pl = self.design_and_platform()
        self.d, self.pl = d, pl
        self.cl = ControlLoop(d, pl, simulate_plant=False)
        # compile every kernel the loop and the sequencer use before the first period
        self.cl.reset(pl.parked_lengths_m)
        self.cl.step(pl.neutral_lengths_m, pl.parked_lengths_m)
        pl.feasible(pl.neutral_abs[None])
        self.pub = None
        if self.args.lockstep:
            return self._lockstep(float(x.get("dt_s", 1.0 / 120.0)))
        return self._realtime(x)

    def _command(self, u, target_seq, mode, flags, t_s) -> bytes:
        lengths = self.cl.r + self.cl.neutral
        return wire.encode(wire.LegsCommand(lengths, u, target_seq, mode, flags), self.next_seq(), t_s)

    def _lockstep(self, dt: float) -> int:
        targets, meas = Fifo(), Fifo()
        s1 = self.subscribe(self.keys.legs_target, targets)
        s2 = self.subscribe(self.keys.legs_measured, meas)
        self.pub = self.publisher(self.keys.legs_command)
        sync = self.publisher(self.keys.sync_period)
        self.wait_matching([self.pub])
        self.announce()
        cl = self.cl
        cl.reset(self.pl.neutral_lengths_m)
        T = cl.T
        j = 0
        y = self._wait_measured(meas, 0)
        if y is None:
            return 0 if self.stop.is_set() else 7
        while not self.stop.is_set():
            dd = self.decode(self.keys.legs_target, targets.get(0.05), wire.MsgType.LEGS_TARGET)
            if dd is None:
                continue
            h, tg = dd
            n_ctrl = max(int(round((h.t_s + dt) / T)) - j, 0)
            for i in range(n_ctrl):
                u = cl.step(tg.lengths_m, y)
                flags = wire.FLAG_END_OF_PERIOD if i == n_ctrl - 1 else 0
                self.pub.put(self._command(u, h.seq, wire.Mode.ENGAGED, flags, (j + 1) * T))
                j += 1
                y = self._wait_measured(meas, self._seq)
                if y is None:
                    return 0 if self.stop.is_set() else 7
            # tell the FDM this period is done (a command-shaped marker on the sync key)
            sync.put(wire.encode(wire.LegsCommand(cl.r + cl.neutral, cl.u, h.seq, wire.Mode.ENGAGED,
                                                  wire.FLAG_END_OF_PERIOD), self._seq, j * T))
        s1.undeclare()
        s2.undeclare()
        return 0

    def _wait_measured(self, meas: Fifo, cmd_seq: int, timeout_s: float = 10.0):
        t0 = time.monotonic()
        while not self.stop.is_set() and time.monotonic() - t0 < timeout_s:
            dd = self.decode(self.keys.legs_measured, meas.get(0.05), wire.MsgType.LEGS_MEASURED)
            if dd is not None and dd[1].command_seq == cmd_seq:
                return dd[1].lengths_m
        if not self.stop.is_set():
            log(self.name, f"no measurement for command {cmd_seq} within {timeout_s} s")
        return None

    def _realtime(self, x: dict) -> int:
        from .sequencer import SafetyConfig, Sequencer

        cl, pl = self.cl, self.pl
        seq = Sequencer(pl, SafetyConfig(**x.get("safety", {})))

        targets, meas, estop = Ring(), Ring(), Ring()
        alive: set[str] = set()
        upstream = tuple(x.get("upstream", ("fdm", "washout", "kinematics")))

        def on_health(sample):
            stage = str(sample.key_expr).rsplit("/", 1)[-1]
            z = _zenoh()
            if sample.kind == z.SampleKind.PUT:
                alive.add(stage)
            else:
                alive.discard(stage)

        subs = []
        for ring, key in ((targets, self.keys.legs_target), (meas, self.keys.legs_measured), (estop, self.keys.estop)):
            ring.sub = self.subscribe(key, ring.handler())
            subs.append(ring.sub)
        subs.append(self.session.liveliness().declare_subscriber(self.keys.health("*"), on_health, history=True))
        self.pub = self.publisher(self.keys.legs_command)
        self.announce()
        rt_cfg = self.d.config.realtime
        log(self.name, f"1 kHz loop: {enter_realtime(rt_cfg)}")
        spin = rt_cfg.spin_us * 1e-6
        cl.reset(pl.parked_lengths_m)     # setpoints published before the first measurement
        T = cl.T
        started = False
        y = None
        y_time = -np.inf
        estop_on = False
        target_seq = 0
        t_target = -np.inf
        park_deadline = None
        mode = wire.Mode.PARKED
        pc = PeriodicClock(T, spin)
        E_rate = np.ascontiguousarray(cl.d.model.E[:, 1::2])     # leg rates from the state estimate
        zeros6 = np.zeros(6)
        body = np.zeros(200000)           # body time per period (s), for the log and bench
        nb = 0
        t_body = None
        pc.start()
        while True:
            if t_body is not None and nb < len(body):
                body[nb] = time.perf_counter() - t_body
                nb += 1
            t_body = pc.wait()
            now = t_body - pc.t0
            # inputs
            b = meas.take()
            dm = self.decode(self.keys.legs_measured, b, wire.MsgType.LEGS_MEASURED)
            if dm is not None:
                y = dm[1].lengths_m
                y_time = now
            dt_ = self.decode(self.keys.legs_target, targets.take(), wire.MsgType.LEGS_TARGET)
            fresh_pose = None
            if dt_ is not None:
                fresh_pose, target_seq, t_target = dt_[1].pose_offset, dt_[0].seq, now
            de = self.decode(self.keys.estop, estop.take(), wire.MsgType.ESTOP)
            if de is not None:
                estop_on = de[1].engage
                log(self.name, "E-STOP engaged: parking" if estop_on else "e-stop released")
            if self.stop.is_set() and park_deadline is None:
                seq.request_park()
                park_deadline = now + float(x.get("park_timeout_s", 30.0))
                log(self.name, "stop requested: parking the platform")
            if y is None or now - y_time > 0.25:
                # no (fresh) measurement: no closed loop is possible; command zero volts
                if started:
                    log(self.name, "leg measurements lost: commanding 0 V until they return")
                    started = False
                if y is not None:   # before the first measurement there is no loop to close: publish nothing
                    self.pub.put(self._command(np.zeros(6), target_seq, wire.Mode.ESTOP, 0, now))
                if self.stop.is_set():
                    break
                continue
            if not started:
                cl.reset(y)
                seq.reset(wire.Mode.PARKED)
                seq.start()
                started = True
            ok = all(s in alive for s in upstream)
            speed = E_rate @ cl.observer.x[0::2] if cl.observer is not None else zeros6
            goal, mode = seq.step(now, fresh_pose, t_target, estop=estop_on, upstream_ok=ok, legs_now=y, legs_speed=speed)
            u = cl.step(goal, y)
            self.pub.put(self._command(u, target_seq, mode, 0, now))
            if park_deadline is not None and (mode == wire.Mode.PARKED or now > park_deadline):
                break
        for s in subs:
            s.undeclare()
        late, bt = pc.lateness, body[:nb]
        if len(late) and len(bt):
            pl_, pb = np.percentile(late * 1e6, [50, 99]), np.percentile(bt * 1e6, [50, 99])
            log(self.name, f"period lateness p50 {pl_[0]:.0f} us p99 {pl_[1]:.0f} us; "
                           f"body p50 {pb[0]:.0f} us p99 {pb[1]:.0f} us max {1e6 * bt.max():.0f} us, "
                           f"{int(np.sum(bt > T))} bodies over one period")
        log(self.name, f"stopped in mode {mode.name}; {pc.periods} periods, {pc.missed} missed deadlines "
                       f"in {pc.overruns} overruns")
        return 0


STAGES = {"fdm": FdmNode, "washout": WashoutNode, "kinematics": KinematicsNode, "controller": ControllerNode,
          "plant": PlantNode}


def run_router(listen: list[str] | None, config_file: str | None = None, exit_with_parent: bool = False,
               credentials: str | None = None, controller_users: tuple[str, ...] = ("controller",),
               realtime: bool = False) -> int:
    """A zenoh router in this process (zenoh's own router core); stops on SIGINT/SIGTERM."""
    import os

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    auth = {}
    if credentials is not None:
        from .security import access_control, read_users

        auth = {"credentials_file": credentials, "acl": access_control(read_users(credentials), controller_users)}
    session = open_session("router", None, listen, config_file, **auth)
    log("router", f"listening on {listen or ['tcp/127.0.0.1:7447']}" + (" (secured: usrpwd + ACL)" if auth else ""))
    if realtime:
        log("router", f"threads: {process_realtime(STAGE_PRIORITY['router'])}")
    ppid = os.getppid()
    try:
        while not stop.wait(0.2):
            if exit_with_parent and os.getppid() != ppid:
                log("router", "supervisor gone: stopping")
                break
    finally:
        session.close()
    return 0
