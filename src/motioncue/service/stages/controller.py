"""The controller stage: the 1 kHz loop with its safety policy, ``legs/target`` -> ``legs/command``.

The per-period decisions (raise, follow, fade, park, e-stop, 0 V on lost measurements, when
to stop) are :class:`motioncue.control.safety.SafetyPolicy`'s, transport-free; this module
only moves samples between zenoh and that policy, in real time and in lockstep alike.
"""

from __future__ import annotations

import json
import time

import numpy as np

from motioncue.control.loop import ControlLoop, periods_through
from motioncue.control.pacing import MeasurementGate, TargetPacer
from motioncue.control.safety import Action, SafetyPolicy
from motioncue.service import wire
from motioncue.service.node import Node, _zenoh, log
from motioncue.service.rt import PeriodicClock, enter_realtime, realtime_config
from motioncue.service.transport import Fifo, Ring

# Real time: a cue target waits this many periods after the period its FDM time stamp maps to,
# so that arrival jitter up to that much does not reach the reference shaper (4 ms of delay).
PACING_DELAY_PERIODS = 4
#: periods between two controller/status messages (1 s at 1 kHz)
STATUS_PERIODS = 1000


def warm(rig, dt_s: float) -> ControlLoop:
    """The rig's control loop with every kernel the loop and the sequencer use compiled (also the zygote's warm-up)."""
    d, pl = rig.design, rig.platform
    cl = ControlLoop(d, pl, simulate_plant=False)
    cl.reset(pl.parked_lengths_m)
    cl.step(pl.neutral_lengths_m, pl.parked_lengths_m)
    pl.feasible(pl.neutral_abs[None])
    pl.joints.lengths(pl.neutral_abs[None])          # the IK of the sequencer's blended poses
    return cl


class ControllerNode(Node):
    """The 1 kHz loop: shaper + observer + eigenstructure controller, with the safety policy."""

    name = "controller"     # its options: the common ones (its safety settings: controller.yaml ``safety:``)

    def loop(self) -> int:
        """Design, compile, then run the loop in real time or lockstep until stopped (parks first)."""
        d, pl = self.design_and_platform()
        self.d, self.pl = d, pl
        self.rt_cfg = realtime_config(d)
        self.cl = warm(self.rig, float(self.opts.dt_s))     # compiled before the first period
        self.cl.reset(pl.parked_lengths_m)     # setpoints published before the first measurement
        self.policy = SafetyPolicy(self.cl, d.config.safety, lockstep=self.args.lockstep)
        self.pub = None
        if self.args.lockstep:
            return self._lockstep(float(self.opts.dt_s))
        return self._realtime()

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
        cl, policy = self.cl, self.policy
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
            n_ctrl = max(periods_through(h.t_s, dt, T) - j, 0)
            t_target = j * T
            for i in range(n_ctrl):
                new = i == 0
                dec = policy.step(j * T, measured=True, target_pose=tg.pose_offset if new else None,
                                  target_lengths_m=tg.lengths_m if new else None, target_time_s=t_target,
                                  legs_now_m=y)
                for e in dec.events:
                    log(self.name, e)
                flags = dec.flags | (wire.FLAG_END_OF_PERIOD if i == n_ctrl - 1 else 0)
                self.pub.put(self._command(dec.u_v, h.seq, dec.mode, flags, (j + 1) * T))
                j += 1
                y = self._wait_measured(meas, self._seq)
                if y is None:
                    return 0 if self.stop.is_set() else 7
            # tell the FDM this period is done (a command-shaped marker on the sync key)
            sync.put(wire.encode(wire.LegsCommand(cl.r + cl.neutral, cl.u, h.seq, policy.mode,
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

    def _realtime_inputs(self) -> tuple[Ring, Ring, Ring, set[str], list]:
        """Subscribe the loop's inputs: targets, measurements and e-stop into rings, the stages' liveliness into a set."""
        targets, meas, estop = Ring(), Ring(), Ring()
        alive: set[str] = set()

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
        return targets, meas, estop, alive, subs

    def _realtime(self) -> int:
        """Run the 1 kHz loop on its own clock: the latest inputs through the safety policy each period, until final."""
        policy = self.policy
        targets, meas, estop, alive, subs = self._realtime_inputs()
        self.pub = self.publisher(self.keys.legs_command)
        # DROP: a congested or partitioned link must never block the 1 kHz loop for a status report
        pub_status = self.publisher(self.keys.controller_status, express=False, realtime=False, drop=True)
        self.announce()
        rt_cfg = self.rt_cfg
        log(self.name, f"1 kHz loop: {enter_realtime(rt_cfg)}")
        T = self.cl.T
        y = None
        target_seq = 0
        gate = MeasurementGate(ControlLoop.MAX_MEASUREMENT_AGE)
        t_target = -np.inf
        # targets applied at their stamped period + PACING_DELAY_PERIODS (control/pacing.py)
        pacer = TargetPacer(T, PACING_DELAY_PERIODS)
        pc = PeriodicClock(T, rt_cfg.spin_us * 1e-6)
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
            dm = self.decode(self.keys.legs_measured, meas.take(), wire.MsgType.LEGS_MEASURED)
            # a measurement counts once, when it answers one of our last MAX_MEASUREMENT_AGE
            # commands (control/pacing.py MeasurementGate); none for measurement_timeout_s is
            # measurement loss (0 V)
            age, position = None, False
            if dm is not None:
                age, position = gate.accept(self._seq, dm[1].command_seq, policy.started)
                if position:
                    y = dm[1].lengths_m
            dt_ = self.decode(self.keys.legs_target, targets.take(), wire.MsgType.LEGS_TARGET)
            pose = lengths = None
            k_now = round(now / T)
            if dt_ is not None:
                pacer.arrive(k_now, dt_[0].t_s, (dt_[1].pose_offset, dt_[1].lengths_m, dt_[0].seq))
            due = pacer.due(k_now)
            if due is not None:
                pose, lengths, target_seq = due
                t_target = now
            de = self.decode(self.keys.estop, estop.take(), wire.MsgType.ESTOP)
            # measured: a fresh answer (age), or, before the (re)start, one the gate takes as the legs'
            # position; a stale answer is neither, so the loop never restarts from where the legs were
            dec = policy.step(now, measured=position,
                              measurement_age=age or 0, target_pose=pose, target_lengths_m=lengths,
                              target_time_s=t_target, estop=None if de is None else de[1].engage,
                              stop_requested=self.stop.is_set(), alive=alive, legs_now_m=y)
            for e in dec.events:
                log(self.name, e)
            if dec.action != Action.SILENT:
                self.pub.put(self._command(dec.u_v, target_seq, dec.mode, dec.flags, now))
            if pc.periods % STATUS_PERIODS == 0:
                pub_status.put(json.dumps({"periods": pc.periods, "missed": pc.missed, "overruns": pc.overruns,
                                           "mode": policy.mode.name, "t_s": round(now, 3)}))
            if dec.final:
                break
        for s in subs:
            s.undeclare()
        self._log_timing(pc, body[:nb], T)
        return 0

    def _log_timing(self, pc: PeriodicClock, bt: np.ndarray, T: float) -> None:
        """The run's closing lines: lateness and body-time percentiles, then periods, misses and overruns."""
        late = pc.lateness
        if len(late) and len(bt):
            pl_, pb = np.percentile(late * 1e6, [50, 99]), np.percentile(bt * 1e6, [50, 99])
            log(self.name, f"period lateness p50 {pl_[0]:.0f} us p99 {pl_[1]:.0f} us; "
                           f"body p50 {pb[0]:.0f} us p99 {pb[1]:.0f} us max {1e6 * bt.max():.0f} us, "
                           f"{int(np.sum(bt > T))} bodies over one period")
        log(self.name, f"stopped in mode {self.policy.mode.name}; {pc.periods} periods, {pc.missed} missed deadlines "
                       f"in {pc.overruns} overruns")
