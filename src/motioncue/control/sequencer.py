"""Safety sequencing of the platform, transport-free: soft start, fade, re-engage, e-stop, park.

The controller node asks :class:`Sequencer` every control period which leg target to
hand to the shaped 1 kHz loop. Inputs: the latest cue target (a clamped pose offset)
and when it arrived, the e-stop flag, whether the upstream stages are alive, and the
legs' current lengths. Everything it outputs is then shaped (speed, acceleration,
voltage, stroke), so every transition is smooth by construction; the sequencer adds
time-based blends so that fades and re-engagements also take a predictable time.

Modes (wire.Mode): PARKED -> RAISING -> READY -> ENGAGED <-> FADING -> READY;
any -> ESTOP (controlled descent to parked; RAISING again when released; PARKED once parked if a
stop was asked for);
any -> PARKING -> PARKED at the end.
Blends interpolate the pose offset (the clamp's own direction: towards neutral) and
fall back to the previous output if a blended pose were infeasible.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from pydantic import Field

from motioncue.config import Strict
from motioncue.stewart.geometry import Platform


class Mode(IntEnum):
    """Controller mode carried by every leg command."""

    PARKED = 0
    RAISING = 1       # soft start: parked -> neutral
    READY = 2         # at neutral, waiting for cue targets
    ENGAGED = 3       # following cue targets
    FADING = 4        # inputs stale or gone: fading to neutral
    PARKING = 5       # end of session: neutral -> parked
    ESTOP = 6         # emergency stop: controlled descent to parked (or, with FLAG_MEASUREMENT_LOST, 0 V)


#: leg-command flag: 0 V commanded because the leg measurements are lost (mode ESTOP), not an e-stop descent
FLAG_MEASUREMENT_LOST = 2



class SequencerConfig(Strict):
    """The sequencer's timing (controller.yaml ``safety:``, with :class:`~motioncue.control.safety.SafetyConfig`).

    Parameters
    ----------
    stale_timeout_s : float
        Cue targets older than this (s) are stale: the platform fades.
    fade_time_s, reengage_time_s : float
        Durations (s) of the fade to neutral and of the blend back onto fresh targets.
    settle_tolerance_m, settle_speed_mps : float
        "Arrived" at neutral or parked: every leg within this distance (m) and below this speed (m/s).
    """

    stale_timeout_s: float = Field(0.1, gt=0)        # targets older than this are stale
    fade_time_s: float = Field(2.0, gt=0)            # stale/lost inputs: fade to neutral in this time
    reengage_time_s: float = Field(1.0, gt=0)        # fresh inputs again: blend in over this time
    settle_tolerance_m: float = Field(5e-4, gt=0)    # "arrived" at neutral/parked
    settle_speed_mps: float = Field(2e-3, gt=0)


class SafetyConfig(SequencerConfig):
    """controller.yaml ``safety:``: the sequencer's blends plus the loop's own watchdogs
    (used by :class:`motioncue.control.safety.SafetyPolicy`).

    Parameters
    ----------
    measurement_timeout_s : float
        No leg measurement for this long (s): no closed loop is possible; 0 V is commanded.
    measurement_tolerance_m : float
        A measured leg length more than this (m) outside the stroke, or non-finite, is a sensor
        fault: it is ignored (counts as no measurement), so the loop never restarts from it.
    park_timeout_s : float
        After a stop request the loop ends when parked, or after this long (s) at the latest.
    upstream : list of str
        Stages whose liveliness tokens must be present for cue targets to count as fresh.
    """

    measurement_timeout_s: float = Field(0.25, gt=0)
    measurement_tolerance_m: float = Field(0.005, ge=0)
    park_timeout_s: float = Field(30.0, gt=0)
    upstream: tuple[str, ...] = ("fdm", "washout", "kinematics")


def _smooth(x: float) -> float:
    """C1 ramp 0 -> 1 on [0, 1]."""
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


class Sequencer:
    """Modes and blends of the platform's safety sequence (module docstring); ``step`` once per period.

    Parameters
    ----------
    platform : Platform
        Neutral and parked leg lengths, IK and feasibility of blended poses.
    cfg : SequencerConfig, optional
    """

    def __init__(self, platform: Platform, cfg: SequencerConfig | None = None):
        self.pl = platform
        self.cfg = cfg or SequencerConfig()
        self.mode = Mode.PARKED
        self.out_pose = np.zeros(6)          # the pose offset currently output (when not parked)
        self._from = np.zeros(6)
        self._t0 = 0.0
        self._last_target = np.zeros(6)
        self._last_target_t = -np.inf
        self._estop = False
        self._end = False
        self.lengths = platform.parked_lengths_m.copy()
        self._ik_pose = None
        self._ik_out = None
        self._last_lengths = None            # leg lengths published with _last_target (m), if any
        self._at_target = False              # the output pose is _last_target itself (blend complete)

    # ------------------------------------------------------------------ commands
    def reset(self, mode: Mode = Mode.PARKED) -> None:
        """Forget targets and blends; start in ``mode`` (PARKED, or at neutral for the others)."""
        self.mode = mode
        self._last_lengths = None
        self._at_target = False
        self.out_pose[:] = 0.0
        self._last_target_t = -np.inf
        self._estop = False
        self._end = False
        self.lengths = (self.pl.parked_lengths_m if mode == Mode.PARKED else self.pl.neutral_lengths_m).copy()

    def engage_now(self) -> None:
        """Be ENGAGED at neutral with no blend: the next target is followed at once (lockstep runs)."""
        self.reset(Mode.ENGAGED)
        self._from = np.zeros(6)
        self._t0 = -np.inf

    def start(self) -> None:
        """Parked -> RAISING (soft start), unless an e-stop holds."""
        if self.mode == Mode.PARKED and not self._estop:
            self.mode = Mode.RAISING

    def request_park(self) -> None:
        """End of session: park (PARKING, then PARKED)."""
        self._end = True

    def follow(self, target_pose: np.ndarray, target_lengths: np.ndarray, target_time_s: float) -> None:
        """ENGAGED on this target, as :meth:`step` leaves it once the blend is complete (the
        in-process chain's compiled stretches, :meth:`SafetyPolicy.followed`)."""
        self._last_target = np.asarray(target_pose, float).copy()
        self._last_target_t = target_time_s
        self._last_lengths = np.asarray(target_lengths, float).copy()
        self.out_pose[:] = self._last_target
        self.lengths = self._last_lengths
        self._at_target = True

    def _ik(self, pose_offset: np.ndarray) -> np.ndarray:
        # cached: while ENGAGED the pose changes at the FDM rate, not every control period
        if self._ik_pose is not None and np.array_equal(pose_offset, self._ik_pose):
            return self._ik_out
        self._ik_pose = pose_offset.copy()
        self._ik_out = self.pl.joints.lengths((self.pl.neutral_abs + pose_offset)[None])[0]
        return self._ik_out

    def _arrived(self, legs_now: np.ndarray, legs_speed: np.ndarray, goal: np.ndarray) -> bool:
        c = self.cfg
        return bool(np.max(np.abs(legs_now - goal)) < c.settle_tolerance_m and np.max(np.abs(legs_speed)) < c.settle_speed_mps)

    def _blend_to(self, now: float, goal: np.ndarray, duration: float) -> np.ndarray:
        x = (now - self._t0) / duration
        if x >= 1.0:
            self.out_pose[:] = goal      # goal is a clamped (feasible) pose or neutral
            self._at_target = goal is self._last_target
            return self.out_pose
        self._at_target = False
        w = _smooth(x)
        cand = self._from + w * (goal - self._from)
        if self.pl.feasible((self.pl.neutral_abs + cand)[None])[0]:
            self.out_pose[:] = cand
        return self.out_pose

    # ------------------------------------------------------------------ step
    def step(self, now_s: float, target_pose: np.ndarray | None, target_time_s: float, *, estop: bool = False,
             upstream_ok: bool = True, legs_now: np.ndarray | None = None,
             legs_speed: np.ndarray | None = None, target_lengths: np.ndarray | None = None) -> tuple[np.ndarray, Mode]:
        """Leg target for this control period and the mode.

        ``target_pose`` is the newest cue target (clamped pose offset) or None when none
        has arrived since the last call; ``target_time_s`` is when the newest one arrived;
        ``target_lengths`` (m), when given, are the leg lengths the kinematics stage computed
        for that pose: while the output is the target itself they are returned as they are
        (one IK per pose, docs/architecture.md), and IK runs only for blended poses.
        """
        c = self.cfg
        legs_now = self.lengths if legs_now is None else legs_now
        legs_speed = np.zeros(6) if legs_speed is None else legs_speed
        if target_pose is not None:
            self._last_target = np.asarray(target_pose, float).copy()
            self._last_target_t = target_time_s
            self._last_lengths = None if target_lengths is None else np.asarray(target_lengths, float).copy()
        fresh = upstream_ok and (now_s - self._last_target_t) <= c.stale_timeout_s
        # e-stop has priority; park requests next
        if estop and not self._estop:
            self._estop = True
            self.mode = Mode.ESTOP
        elif not estop and self._estop:
            self._estop = False
            if self.mode == Mode.ESTOP:
                self.mode = Mode.PARKED if self._end else Mode.RAISING
                self.out_pose[:] = 0.0
        if self._end and self.mode not in (Mode.ESTOP, Mode.PARKED):
            self.mode = Mode.PARKING
        m = self.mode
        if m in (Mode.ESTOP, Mode.PARKING, Mode.PARKED):
            goal = self.pl.parked_lengths_m
            # parking ends once parked; so does an e-stop's descent when a stop was asked for (the process
            # ends: before, it waited out the park timeout, 30 s, with the platform parked)
            if (m == Mode.PARKING or m == Mode.ESTOP and self._end) and self._arrived(legs_now, legs_speed, goal):
                self.mode = Mode.PARKED
            self.lengths = goal.copy()
            self.out_pose[:] = 0.0
            return self.lengths, self.mode
        if m == Mode.RAISING:
            goal = self.pl.neutral_lengths_m
            if self._arrived(legs_now, legs_speed, goal):
                self.mode = Mode.READY
            self.out_pose[:] = 0.0
            self.lengths = goal.copy()
            return self.lengths, self.mode
        if m == Mode.READY:
            if fresh:
                self.mode, self._from, self._t0 = Mode.ENGAGED, self.out_pose.copy(), now_s
            else:
                self.out_pose[:] = 0.0
        elif m == Mode.ENGAGED and not fresh:
            self.mode, self._from, self._t0 = Mode.FADING, self.out_pose.copy(), now_s
        elif m == Mode.FADING and fresh:
            self.mode, self._from, self._t0 = Mode.ENGAGED, self.out_pose.copy(), now_s
        if self.mode == Mode.ENGAGED:
            self._blend_to(now_s, self._last_target, c.reengage_time_s)
        elif self.mode == Mode.FADING:
            self._blend_to(now_s, np.zeros(6), c.fade_time_s)
            if now_s - self._t0 >= c.fade_time_s:
                self.mode = Mode.READY
                self.out_pose[:] = 0.0
        if self.mode == Mode.ENGAGED and self._at_target and self._last_lengths is not None:
            self.lengths = self._last_lengths
        else:
            self.lengths = self._ik(self.out_pose)
        return self.lengths, self.mode

