"""The FDM stage: the aircraft's source -> ``aircraft/state`` (and ``aircraft/effect_inputs``).

Sources (``--source``, docs/sources.md): a scripted JSBSim scenario or a replayed recording (paced on
the wall clock, or in lockstep), a live simulator over UDP (FlightGear, X-Plane: one state per FDM
period, the newest sample held; nothing while the source is silent, so the controller fades), or
``zenoh`` (an external process publishes ``aircraft/state``; this stage only watches it and ends the
flight when it stops). A live source's counters go out on ``source/status`` (JSON) every second.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass

from motioncue.service import wire

from motioncue.service.node import Node, StageOptions, log
from motioncue.service.transport import Fifo, Latest


def warm(rig, dt_s: float) -> None:
    """Import JSBSim and the flight-dynamics wrapper (the zygote's warm-up; a scenario is loaded per flight)."""
    import motioncue.cueing.fdm  # noqa: F401
    import motioncue.cueing.sources  # noqa: F401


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
    lookahead_s : float, optional
        A JSBSim scenario: also publish ``aircraft/forecast`` (AIRCRAFT_FORECAST) before the state on
        every ``lookahead_every``-th sample: the aircraft flown this far ahead (s) from that state with
        its controls held (:mod:`motioncue.cueing.lookahead`), for an MPC washout with
        ``predictor.kind: lookahead``. Other sources have no flight model to fly ahead: nothing is
        published (the washout then predicts as ``split`` does, counted).
    lookahead_every : int
        Forecast on every n-th sample (the MPC's solve period in FDM samples).
    """

    scenario: str | None = None
    duration: float | None = None
    wait_ready: bool = True
    ready_timeout_s: float = 60.0
    effect_inputs: bool = False
    lookahead_s: float | None = None
    lookahead_every: int = 1
    source: str | None = None
    end_after_s: float | None = None


#: a live source's schedule slips by more than this many periods: skip ahead (counted)
_SLIP_PERIODS = 5


class FdmNode(Node):
    """Runs the JSBSim scenario and publishes ``aircraft/state`` at the FDM rate."""

    name = "fdm"
    Options = FdmOptions

    def loop(self) -> int:
        """Publish the source's states: paced on the wall clock, in lockstep, or as a live source delivers them."""
        from motioncue.cueing.sources import parse_source

        x = self.opts
        spec = parse_source(x.source) if x.source else None
        if spec is not None and spec.is_live:
            if self.args.lockstep:
                log(self.name, f"source {spec.text}: a live source cannot run in lockstep")
                return 2
            if x.effect_inputs:
                log(self.name, f"source {spec.text}: live sources carry no effect inputs (no --effects)")
                return 2
            return self._watch_zenoh(spec) if spec.kind == "zenoh" else self._live(spec)
        if spec is not None and spec.kind == "replay":
            from motioncue.cueing.sources import make_replay

            fdm = make_replay(spec, float(x.dt_s))
            if x.lookahead_s:
                log(self.name, f"source {spec.text}: a recording has no flight model to fly ahead: no aircraft/forecast")
        else:
            from motioncue.cueing.fdm import FlightDynamics
            from motioncue.cueing.lookahead import Lookahead

            la = Lookahead(x.lookahead_s, x.lookahead_every) if x.lookahead_s else None
            fdm = FlightDynamics(spec.target if spec is not None else x.scenario, effect_inputs=x.effect_inputs,
                                 lookahead=la)
        fdm.reset()
        duration = x.duration or fdm.end_time_s
        pub = self.publisher(self.keys.aircraft_state)
        pub_fx = self.publisher(self.keys.aircraft_effect_inputs) if x.effect_inputs else None
        pub_fc = self.publisher(self.keys.aircraft_forecast) if getattr(fdm, "lookahead", None) is not None else None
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
                if pub_fc is not None and s.forecast is not None:      # first too, for the same reason
                    pub_fc.put(wire.encode(wire.AircraftForecast(s.forecast), seq, s.t_s))
                pub.put(wire.encode(msg, seq, s.t_s))
                n += 1
                if self.args.lockstep and not self._wait_period(cmds, seq):
                    log(self.name, f"lockstep: no end-of-period command for FDM step {seq}; stopping")
                    return 6
        finally:
            fdm.close()
            if sub is not None:
                sub.undeclare()
        la = getattr(fdm, "lookahead", None)
        extra = f", {la.forecasts} forecasts ({la.failures} failed)" if la is not None else ""
        log(self.name, f"scenario done: {n} samples published{extra}")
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

    # ---------------------------------------------------------------- live sources
    def _start_publishing(self, pub) -> int | None:
        """Wait for a subscriber and the controller's READY; the exit code if the stage should end instead."""
        x = self.opts
        cmds = Latest()
        sub = self.subscribe(self.keys.legs_command, cmds)
        self.announce()
        try:
            if not self.wait_matching([pub], timeout_s=float(x.ready_timeout_s)):
                if self.stop.is_set():
                    return 0
                log(self.name, f"nobody subscribed to aircraft/state within {x.ready_timeout_s:g} s; exiting")
                return 4
            if x.wait_ready and not self._wait_ready(cmds, x.ready_timeout_s):
                return 0 if self.stop.is_set() else 5
        finally:
            sub.undeclare()
        return None

    def _status(self, pub_status, core, now: float, extra: dict) -> None:
        st = core.stats(now)
        st.update(extra)
        pub_status.put(json.dumps(st).encode())
        for line in list(core.events):
            log(self.name, line)
        core.events.clear()

    def _live(self, spec) -> int:
        """A live UDP source: one state per FDM period from the newest sample; nothing while it is silent."""
        from motioncue.cueing.sources import make_live
        from motioncue.service.udp import UdpReceiver

        x = self.opts
        live = spec.live if x.end_after_s is None else spec.live.model_copy(update={"end_after_s": x.end_after_s})
        core = make_live(dataclasses.replace(spec, live=live))
        rx = UdpReceiver(spec, core, warn=lambda m: log(self.name, "warning: " + m)).start()
        log(self.name, f"source {spec.text}: listening on udp {spec.host}:{rx.port}")
        pub = self.publisher(self.keys.aircraft_state)
        pub_status = self.publisher(self.keys.source_status, express=False, realtime=False)
        try:
            rc = self._start_publishing(pub)
            if rc is not None:
                return rc
            return self._live_loop(spec, core, pub, pub_status)
        finally:
            rx.stop()

    def _live_loop(self, spec, core, pub, pub_status) -> int:
        x = self.opts
        dt = float(x.dt_s)
        duration = x.duration if x.duration is not None else math.inf
        t0 = time.monotonic()
        k, n, slips, t_status = 0, 0, 0, t0
        while not self.stop.is_set() and k * dt <= duration + 1e-9:
            delay = t0 + k * dt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            s = core.step(now)
            if s is not None:
                s.t_s = k * dt
                pub.put(wire.encode(wire.AircraftState(s.f_pilot_body_mps2, s.omega_body_rad_s,
                                                       s.omega_dot_body_rad_s2, s.euler_rad, s.h_agl_m, s.vc_mps,
                                                       s.on_ground), self.next_seq(), s.t_s))
                n += 1
            elif core.finished(now):
                log(self.name, f"source {spec.text}: silent for {core.cfg.end_after_s:g} s after sending: the "
                               f"flight ends")
                break
            if now - t_status >= 1.0:
                t_status = now
                self._status(pub_status, core, now, {"published": n, "slips": slips})
            k += 1
            behind = int((time.monotonic() - t0) / dt) - k
            if behind > _SLIP_PERIODS:
                k += behind
                slips += 1
        self._status(pub_status, core, time.monotonic(), {"published": n, "slips": slips, "final": True})
        log(self.name, f"source {spec.text}: {n} states published, {core.packets} packets, refused {core.refused}")
        return 0

    def _watch_zenoh(self, spec) -> int:
        """``--source zenoh``: another process publishes aircraft/state; watch it, end when it stops."""
        x = self.opts
        arrivals = Latest()
        sub = self.subscribe(self.keys.aircraft_state, arrivals)
        pub_status = self.publisher(self.keys.source_status, express=False, realtime=False)
        self.announce()
        log(self.name, f"source zenoh: waiting for an external publisher on {self.keys.aircraft_state}")
        end_after = x.end_after_s if x.end_after_s is not None else spec.live.end_after_s
        t_first = t_last = None
        n = bad = 0
        t_status = time.monotonic()
        try:
            while not self.stop.is_set():
                b = arrivals.take()
                now = time.monotonic()
                if b is not None:
                    try:
                        wire.decode(b, wire.MsgType.AIRCRAFT_STATE)
                        n += 1
                        t_last = now
                        t_first = t_first or now
                    except wire.WireError:
                        bad += 1
                if t_first is not None and x.duration is not None and now - t_first > x.duration:
                    break
                if t_last is not None and end_after is not None and now - t_last > end_after:
                    log(self.name, f"source zenoh: silent for {end_after:g} s after sending: the flight ends")
                    break
                if now - t_status >= 1.0:
                    t_status = now
                    pub_status.put(json.dumps({"source": "zenoh", "packets": n + bad, "accepted": n,
                                               "refused": {"wire": bad} if bad else {},
                                               "age_ms": None if t_last is None else (now - t_last) * 1e3}).encode())
                time.sleep(0.002)
        finally:
            sub.undeclare()
        log(self.name, f"source zenoh: {n} states seen, {bad} malformed")
        return 0
