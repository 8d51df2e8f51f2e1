"""The controller's per-period step with its safety policy, transport-free.

:class:`SafetyPolicy` owns the 1 kHz :class:`~motioncue.control.loop.ControlLoop` and
decides, every period, what it does: close the loop on a leg goal (from the
:class:`~motioncue.control.sequencer.Sequencer`: raise, follow, fade, park, e-stop descent),
command 0 V because the leg measurements were lost, publish nothing (no measurement has
ever arrived: there is no loop to close), and when to stop (parked after a stop request,
or the park timeout passed). The controller stage feeds it what arrived on the wire, in
real time and in lockstep alike; tests feed it directly. Configured by controller.yaml
``safety:``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from motioncue.control.loop import ControlLoop
from motioncue.control.model import RATE_STATES
from motioncue.control.sequencer import FLAG_MEASUREMENT_LOST, Mode, SafetyConfig, Sequencer

class Action(IntEnum):
    """What the loop does this period."""

    SILENT = 0     # no measurement yet: publish nothing
    ZERO = 1       # measurements lost: command 0 V (mode ESTOP, FLAG_MEASUREMENT_LOST)
    RUN = 2        # the loop closed on ``goal_m``: publish ``u_v``


@dataclass
class Decision:
    """One period's decision of :meth:`SafetyPolicy.step`.

    Attributes
    ----------
    action : Action
    mode : Mode
        The mode to publish with the command.
    u_v : (6,) array or None
        The motor voltages to publish (V); None when SILENT. A view of the loop's buffer:
        encode it before the next step.
    goal_m : (6,) array or None
        Leg-length goal (m, joint to joint) the loop was given (RUN).
    flags : int
        Leg-command flags to add (FLAG_MEASUREMENT_LOST).
    final : bool
        The loop ends after this period (parked after a stop request, the park timeout
        passed, or a stop request with no loop to close).
    events : list of str
        What changed this period, for the log.
    """

    action: Action
    mode: Mode
    u_v: np.ndarray | None = None
    goal_m: np.ndarray | None = None
    flags: int = 0
    final: bool = False
    events: list[str] = field(default_factory=list)


class SafetyPolicy:
    """Per-period safety decisions of the controller (see module docstring).

    Parameters
    ----------
    loop : ControlLoop
        The loop it steps (without a simulated plant when hardware or the plant stage measures).
    cfg : SafetyConfig, optional
    lockstep : bool
        Deterministic batch runs: the platform starts engaged at neutral (no raise, no
        re-engagement blend) and liveliness is not checked, so the commands equal the
        in-process chain's.
    own_plant : bool
        The loop's own simulated plant is the sensor (the in-process chain,
        :class:`motioncue.flight.chain.CueChain`): every period measures it, the loop is not
        reset from the first measurement (its owner placed it), and a plausible measurement
        reaches the loop as the plant's own output, so the periods equal
        :meth:`ControlLoop.run_periods` bit for bit.
    """

    def __init__(self, loop: ControlLoop, cfg: SafetyConfig | None = None, lockstep: bool = False,
                 own_plant: bool = False):
        self.cfg = cfg or SafetyConfig()
        self.loop = loop
        self.pl = loop.pl
        self.lockstep = bool(lockstep)
        self.own_plant = bool(own_plant)
        if self.own_plant and loop.plant is None:
            raise ValueError("own_plant: the loop has no simulated plant to measure")
        self.seq = Sequencer(self.pl, self.cfg)
        self._zeros = np.zeros(loop.d.model.m)
        self._P = np.ascontiguousarray(loop.d.model.P)
        lo, hi = self.pl.stroke_bounds(with_margin=False)
        self._lo, self._hi = lo - self.cfg.measurement_tolerance_m, hi + self.cfg.measurement_tolerance_m
        self._last_good = None
        self.reset()

    def _plausible(self, legs_m) -> bool:
        """A measurement the loop may use: six finite lengths inside the stroke (plus the tolerance)."""
        L = np.asarray(legs_m, float)
        return bool(L.shape == (6,) and not self.refused(L[None])[0])

    def refused(self, legs_rows_m: np.ndarray) -> np.ndarray:
        """Per row of leg lengths (N, 6; m): would :meth:`step` refuse it (non-finite, or outside the
        stroke plus the tolerance)? The in-process chain checks its compiled stretches with it."""
        L = np.asarray(legs_rows_m, float)
        return ~(np.all(np.isfinite(L), axis=1) & np.all((L >= self._lo) & (L <= self._hi), axis=1))

    def _screen(self, now_s: float, measured: bool, legs_now_m, ev: list) -> tuple[bool, np.ndarray | None]:
        """(measured, legs) after the plausibility check: a sensor fault, not a leg, is never closed on
        (or restarted from): a length outside the stroke or non-finite counts as no measurement, so the
        loop falls to 0 V after the timeout; a good one is remembered."""
        if measured and not self._plausible(legs_now_m):
            self.bad_measurements += 1
            if self.bad_measurements <= 3 or self.bad_measurements % 1000 == 0:
                ev.append(f"leg measurement outside the stroke or non-finite (#{self.bad_measurements}): ignored")
            return False, self._last_good
        if measured:
            self.y_time = now_s
            self.has_measurement = True
            self._last_good = np.array(legs_now_m, float)
        return measured, legs_now_m

    def reset(self) -> None:
        """Forget everything: no measurement yet, parked (or, in lockstep, engaged at neutral)."""
        self.started = False
        self.y_time = -np.inf
        self.has_measurement = False
        self.estop = False
        self.stop_time = None
        self.mode = Mode.PARKED
        self.seq.reset(Mode.PARKED)
        self.bad_measurements = 0
        self.runs = 0                  # times the loop was closed (restarts after a measurement loss: runs - 1)

    def step(self, now_s: float, *, measured: bool, target_pose: np.ndarray | None = None,
             target_lengths_m: np.ndarray | None = None, target_time_s: float = -np.inf,
             estop: bool | None = None, stop_requested: bool = False, alive: set[str] | frozenset = frozenset(),
             legs_now_m: np.ndarray | None = None, measurement_age: int = 0) -> Decision:
        """Decide this period.

        Parameters
        ----------
        now_s : float
            Loop time (s).
        measured : bool
            A new leg measurement arrived this period (``legs_now_m`` holds it, m).
        target_pose, target_lengths_m : (6,) arrays, optional
            A new cue target this period: the clamped pose offset (m, rad; platform frame
            relative to neutral) and its leg lengths (m), as the kinematics stage published them.
        target_time_s : float
            When the newest target arrived (s, loop time).
        estop : bool, optional
            A new e-stop message this period: True engages, False releases.
        stop_requested : bool
            The process is asked to stop: park, then end.
        alive : set of str
            Stages whose liveliness tokens are present.
        legs_now_m : (6,) array
            The latest measured leg lengths (m, joint to joint).
        measurement_age : int
            How many commands older than the last one sent the new measurement answers (its
            ``command_seq``): 0 for the measurement after the last command; a late one corrects
            the observer through its own period's prediction (:meth:`ControlLoop.step`).
        """
        ev: list[str] = []
        c = self.cfg
        lp = self.loop
        if self.own_plant:
            measured, legs_now_m, measurement_age = True, lp.measured_lengths_m, 0
        measured, legs_now_m = self._screen(now_s, measured, legs_now_m, ev)
        if estop is not None and estop != self.estop:
            self.estop = bool(estop)
            ev.append("E-STOP engaged: parking" if estop else "e-stop released")
        if stop_requested and self.stop_time is None:
            self.stop_time = now_s
            self.seq.request_park()
            ev.append("stop requested: parking the platform")
        if not self.has_measurement or now_s - self.y_time > c.measurement_timeout_s:
            if self.started:
                ev.append("leg measurements lost: commanding 0 V until they return")
                self.started = False
            done = self.stop_time is not None
            if not self.has_measurement:
                return Decision(Action.SILENT, self.mode, final=done, events=ev)
            self.mode = Mode.ESTOP
            return Decision(Action.ZERO, Mode.ESTOP, self._zeros, flags=FLAG_MEASUREMENT_LOST, final=done, events=ev)
        if not self.started:
            if not self.own_plant or self.runs:      # the owner placed its own plant's loop for the first run
                lp.reset(legs_now_m, keep_plant=self.own_plant)     # a restart never moves the platform
            self.runs += 1
            if self.lockstep:
                self.seq.engage_now()
            else:
                self.seq.reset(Mode.PARKED)
                self.seq.start()
            self.started = True
        ok = self.lockstep or all(s in alive for s in c.upstream)
        speed = self._P @ lp.observer.x[RATE_STATES] if lp.observer is not None else self._zeros
        goal, mode = self.seq.step(now_s, target_pose, target_time_s, estop=self.estop, upstream_ok=ok,
                                   legs_now=legs_now_m, legs_speed=speed, target_lengths=target_lengths_m)
        self.mode = mode
        y_in = None if self.own_plant and measured else legs_now_m     # None: the loop reads its own plant
        u = lp.step(goal, y_in, age=int(measurement_age) if measured else None)
        final = self.stop_time is not None and (mode == Mode.PARKED or now_s - self.stop_time > c.park_timeout_s)
        return Decision(Action.RUN, mode, u, goal, final=final, events=ev)

    @property
    def following(self) -> bool:
        """Engaged on the cue targets themselves with nothing pending (lockstep): while the targets
        stay fresh and the measurements plausible, every period's goal is the newest target's
        lengths. The in-process chain runs such stretches in one compiled call
        (:meth:`motioncue.flight.chain.CueChain.run`) and tells the policy with :meth:`followed`."""
        return (self.lockstep and self.started and not self.estop and self.stop_time is None
                and self.seq.mode == Mode.ENGAGED and self.seq._at_target and self.seq._last_lengths is not None)

    def followed(self, now_s: float, target_pose: np.ndarray, target_lengths_m: np.ndarray, target_time_s: float,
                 legs_now_m: np.ndarray) -> None:
        """Bookkeeping after periods up to ``now_s`` followed the targets outside :meth:`step` (see
        :attr:`following`): the newest target and measurement are what :meth:`step` would hold."""
        self.seq.follow(target_pose, target_lengths_m, target_time_s)
        self.y_time = now_s
        self._last_good = np.array(legs_now_m, float)
