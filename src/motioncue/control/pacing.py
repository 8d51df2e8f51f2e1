"""Pacing of cue targets in real time: apply each target at the period its time stamp gives.

The FDM samples at 120 Hz on its own clock; over zenoh (fdm -> washout -> kinematics ->
controller) each sample arrives a little early or late, by a period or more. The reference
shaper joins the samples by ramps whose length it learns from the arrivals
(:mod:`motioncue.control.shaping`), so jittered arrivals make the ramps restart at random
points and the feedforward voltage jump at every sample: replayed on the full-size platform,
arrival jitter of up to 1 to 3 periods raised the per-period voltage step p99 from 1.6 V to
7.9 to 10.6 V. The pacer holds each target until the period ``delay_periods`` after the one its
time stamp maps to, so the shaper sees the samples as regularly as in-process (one sample
every 8 or 9 periods at 120 Hz), at the cost of that delay.

The mapping from stamps to periods: ``slot = round(t_s / T) + base``, ``base`` the smallest
``arrival period - round(t_s / T)`` of the last ``window`` samples (the least delayed
arrival, which tracks a changed offset within a window). A stamp that goes backwards (the FDM
restarted its scenario) starts the window anew. A target that arrives after its slot is due at
once (a late sample is never held back further).
"""

from __future__ import annotations

from collections import deque


class TargetPacer:
    """Holds targets until their stamped period plus a delay (transport-free; one per controller loop).

    Parameters
    ----------
    period_s : float
        The control period T (s).
    delay_periods : int
        Periods a target waits after its stamped period (the arrival jitter it absorbs).
    window : int
        Samples over which the stamp-to-period offset is the minimum.
    """

    def __init__(self, period_s: float, delay_periods: int = 4, window: int = 120):
        if not period_s > 0 or delay_periods < 0 or window < 1:
            raise ValueError("TargetPacer: need period_s > 0, delay_periods >= 0, window >= 1")
        self.T = float(period_s)
        self.delay = int(delay_periods)
        self._offsets: deque[int] = deque(maxlen=int(window))
        self._pending: deque[tuple[int, object]] = deque()
        self._last_stamp = None

    def reset(self) -> None:
        """Forget every held target and the stamp-to-period offset."""
        self._offsets.clear()
        self._pending.clear()
        self._last_stamp = None

    def arrive(self, k: int, t_s: float, item) -> None:
        """A target stamped ``t_s`` (s, the FDM's clock) arrived in period ``k``."""
        s = round(t_s / self.T)
        if self._last_stamp is not None and s < self._last_stamp:
            self._offsets.clear()                 # the stamps started again: a new offset
            self._pending.clear()
        self._last_stamp = s
        self._offsets.append(k - s)
        base = min(self._offsets)
        self._pending.append((s + base + self.delay, item))

    def due(self, k: int):
        """The newest target due by period ``k`` (older due ones are dropped), or None."""
        out = None
        p = self._pending
        while p and p[0][0] <= k:
            out = p.popleft()[1]
        return out

    @property
    def held(self) -> int:
        """Targets waiting."""
        return len(self._pending)


class MeasurementGate:
    """Which leg measurement the observer may use, from the command it answers (``command_seq``).

    A measurement counts once, when it answers one of the last ``max_age`` + 1 commands sent
    and a newer command than the last one used: its age is ``last_command_seq - command_seq``
    periods (0: the measurement after the last command). A repeat (a driver publishing faster
    than the commands come, the plant's keep-alive), an older one, one far too late, or one
    naming a command never sent (another controller run) gives no age: the observer predicts.
    Before the loop has started a measurement says where the legs are (``position``) unless it
    answers one of our own commands older than ``max_age``: that one is stale (a plant or driver
    that fell behind by more than ``max_age`` periods), and the loop never restarts from where the
    legs were that long ago (found in real time: a plant stage starved for 0.3 s answered the
    measurement-lost 0 V commands so late that the loop restarted from a 6 mm old position, and
    the reference jumped by it). A measurement naming a command never sent (``command_seq`` above
    the last one: a plant's keep-alive for another controller run) is the legs' current position.
    """

    def __init__(self, max_age: int):
        self.max_age = int(max_age)
        self.last_used = -1

    def reset(self) -> None:
        """Forget the last measurement used."""
        self.last_used = -1

    def accept(self, last_command_seq: int, command_seq: int, started: bool) -> tuple[int | None, bool]:
        """(age or None, whether its lengths are the legs' position to use)."""
        a = int(last_command_seq) - int(command_seq)
        if 0 <= a <= self.max_age and command_seq > self.last_used:
            self.last_used = int(command_seq)
            return a, True
        return None, not started and a <= self.max_age
