"""The FDM stage: runs the JSBSim scenario and publishes ``aircraft/state`` (and ``aircraft/effect_inputs``)."""

from __future__ import annotations

import time

from motioncue.service import wire
from dataclasses import dataclass

from motioncue.service.node import Node, StageOptions, log
from motioncue.service.transport import Fifo, Latest


@dataclass(frozen=True)
class FdmOptions(StageOptions):
    """The fdm stage's options.

    Parameters
    ----------
    scenario : str, optional
        Scenario name or JSBSim script path (default: the default scenario).
    duration : float, optional
        Stop after this many simulated seconds (s); default: the script's end time.
    wait_ready : bool
        Real time: start only once the controller reports READY (or ENGAGED).
    ready_timeout_s : float
        How long to wait for READY (s).
    effect_inputs : bool
        Also publish ``aircraft/effect_inputs`` (EFFECT_INPUTS) before each state: what the
        washout stage's motion effects need.
    """

    scenario: str | None = None
    duration: float | None = None
    wait_ready: bool = True
    ready_timeout_s: float = 60.0
    effect_inputs: bool = False


class FdmNode(Node):
    """Runs the JSBSim scenario and publishes ``aircraft/state`` at the FDM rate."""

    name = "fdm"
    Options = FdmOptions

    def loop(self) -> int:
        """Run the scenario, publishing aircraft/state paced on the wall clock (or in lockstep)."""
        from motioncue.cueing.fdm import FlightDynamics

        x = self.opts
        fdm = FlightDynamics(x.scenario, effect_inputs=x.effect_inputs)
        fdm.reset()
        duration = x.duration or fdm.end_time_s
        pub = self.publisher(self.keys.aircraft_state)
        pub_fx = self.publisher(self.keys.aircraft_effect_inputs) if x.effect_inputs else None
        cmds = Fifo() if self.args.lockstep else Latest()
        sub = self.subscribe(self.keys.sync_period if self.args.lockstep else self.keys.legs_command, cmds)
        self.announce()
        # the washout may still be starting (it compiles its kernel first): wait as long as for READY
        wait_s = float(x.ready_timeout_s)
        if not self.wait_matching([pub], timeout_s=wait_s):
            if self.stop.is_set():
                return 0
            log(self.name, f"nobody subscribed to aircraft/state within {wait_s:g} s; exiting")
            return 4
        if pub_fx is not None and not self.wait_matching([pub_fx], timeout_s=5.0):
            log(self.name, "nobody subscribes to aircraft/effect_inputs (a washout stage without --effects?)")
        if not self.args.lockstep and x.wait_ready:
            ok = self._wait_ready(cmds, x.ready_timeout_s)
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
                if pub_fx is not None:      # first: the washout pairs it with the state of the same seq
                    pub_fx.put(wire.encode(wire.EffectInputs.from_inputs(s.effects), seq, s.t_s))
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
