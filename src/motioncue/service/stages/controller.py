"""The controller stage: the 1 kHz loop with the safety sequencer, ``legs/target`` -> ``legs/command``."""

from __future__ import annotations

import time

import numpy as np

from motioncue.control.model import RATE_STATES
from motioncue.service import wire
from motioncue.service.node import Node, _zenoh, log
from motioncue.service.rt import PeriodicClock, enter_realtime
from motioncue.service.transport import Fifo, Ring


class ControllerNode(Node):
    """The 1 kHz loop: shaper + observer + eigenstructure controller, with the safety sequencer."""

    name = "controller"

    def loop(self) -> int:
        from motioncue.control.loop import ControlLoop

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
        from motioncue.control.sequencer import SafetyConfig, Sequencer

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
        from motioncue.service.rt import realtime_config

        rt_cfg = realtime_config(self.d)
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
        E_rate = np.ascontiguousarray(cl.d.model.P)     # leg rates from the state estimate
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
            speed = E_rate @ cl.observer.x[RATE_STATES] if cl.observer is not None else zeros6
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
