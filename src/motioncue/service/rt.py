"""Real-time execution of a periodic loop: scheduling class, CPU pinning, GC, deadline waits.

The 1 kHz control loop (controller node, ``motioncue bench``) calls :func:`enter_realtime`
once, after its zenoh session is open (so zenoh's own threads keep the normal policy and
only the loop's thread is real time), then :func:`wait_until` every period: sleep until
``spin_us`` before the deadline, then spin to it. Sleeping alone wakes 50-100 us late on a
normal thread and occasionally milliseconds late; SCHED_FIFO removes most of that, the short
spin the rest that the kernel's timer adds. On a virtual machine an idle vCPU halts and
is resumed late by the hypervisor, milliseconds at times: ``idle_poll`` pins the loop to
one CPU and keeps that CPU busy with a SCHED_IDLE poller (:mod:`motioncue.service.idlepoll`), which
removes most missed periods (not the host's preemptions of a busy vCPU). Without the privilege (CAP_SYS_NICE, or
``CPUSchedulingPolicy=fifo`` in the systemd unit, see deploy/) the loop runs with the normal
policy and says so: never an error.
"""

from __future__ import annotations

import gc
import os
import time
from typing import Literal

from pydantic import Field

from motioncue.config import Strict, validate
from motioncue.service.idlepoll import IdlePoller, default_cpu, start_idle_poller

_poller: IdlePoller | None = None      # the idle poller started by enter_realtime, if any
try:
    _ALL_CPUS = os.sched_getaffinity(0)  # the CPUs this process may use, restored on leave_realtime
except AttributeError:                   # not Linux
    _ALL_CPUS = set()


class RealtimeCfg(Strict):
    """controller.yaml ``realtime:``: OS scheduling of the controller's 1 kHz loop thread.

    Parameters
    ----------
    scheduler : str
        fifo (SCHED_FIFO when permitted) or other (the normal policy).
    priority : int
        SCHED_FIFO priority, 1-99.
    cpu : int or None
        Pin the loop's thread to this CPU (null: not pinned, or with idle_poll the
        highest-numbered CPU).
    idle_poll : bool
        Keep the loop's CPU from halting between periods with a SCHED_IDLE busy loop.
    spin_us : float
        Spin this long before each deadline, after sleeping.
    freeze_gc : bool
        gc.freeze() after set-up, so that no long collection runs in the loop.
    """
    scheduler: Literal["fifo", "other"] = "fifo"     # fifo: SCHED_FIFO when permitted
    priority: int = Field(50, ge=1, le=99)            # SCHED_FIFO priority (1-99)
    cpu: int | None = Field(None, ge=0)               # pin the loop's thread to this CPU
    # keep the loop's CPU from halting between periods (motioncue.service.idlepoll); pins the loop to
    # ``cpu``, or when that is null to the highest-numbered CPU the process may use
    idle_poll: bool = False
    spin_us: float = Field(50.0, ge=0, le=1000)       # spin this long before each deadline
    freeze_gc: bool = True                            # gc.freeze() after setup: no long collections


def realtime_config(d) -> RealtimeCfg:
    """The ``realtime`` section of a design's controller YAML, validated (errors name key and file).

    Parameters
    ----------
    d : motioncue.control.controller.Design
        Its ``config.realtime`` mapping and ``source`` (the YAML's path) are used.
    """
    return validate(RealtimeCfg, d.config.realtime, d.source, prefix="controller.realtime")


def enter_realtime(cfg: RealtimeCfg | None = None) -> str:
    """Apply ``cfg`` to the calling thread; returns what was obtained (for the log). Never raises.

    Order: pin, start the idle poller (a child process, started before the thread turns
    SCHED_FIFO so that the child's start-up does not inherit the real-time policy), then
    the scheduling class, then the GC.
    """
    global _poller
    cfg = cfg or RealtimeCfg()
    placed = []
    cpu = cfg.cpu
    if cpu is None and cfg.idle_poll:
        cpu = default_cpu()
    pinned = False
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            placed.append(f"pinned to CPU {cpu}")
            pinned = True
        except (OSError, AttributeError, ValueError) as exc:
            placed.append(f"not pinned (CPU {cpu}: {exc})")
    if _poller is not None:          # from an earlier enter_realtime: at most one poller
        _poller.close()
        _poller = None
    if cfg.idle_poll:
        if pinned:
            _poller, said = start_idle_poller(cpu)
            placed.append(said)
        else:
            placed.append("no idle polling (loop not pinned)")
    if cfg.scheduler == "fifo":
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.priority))
            got = [f"SCHED_FIFO priority {cfg.priority}"]
        except (OSError, AttributeError) as exc:
            got = [f"SCHED_OTHER (SCHED_FIFO refused: {exc.__class__.__name__}: {exc})"]
    else:
        got = ["SCHED_OTHER"]
    got += placed
    if cfg.freeze_gc:
        gc.collect()
        gc.freeze()
        got.append("gc frozen")
    got.append(f"spin {cfg.spin_us:g} us")
    return ", ".join(got)


# SCHED_FIFO priorities of the stage processes' zenoh and main threads (the controller's loop
# thread runs above them all, at controller.yaml realtime.priority, default 50)
STAGE_PRIORITY = {"router": 45, "controller": 45, "washout": 40, "kinematics": 40, "fdm": 35, "plant": 30}
#: the simulated plant's command thread (the other 1 kHz loop: it answers every leg command), real
#: time by default like the controller's loop and below it, so that it never preempts the controller
PLANT_LOOP_PRIORITY = 48


def checked_rig(config, platform, *, keep: bool = False):
    """The rig of ``config``/``platform`` with everything ``up`` checks of it before a stage starts: the
    design, platform and plant (:func:`motioncue.rig.load_rig`) and the service's ``realtime`` section.
    ``keep``: loaded with :func:`motioncue.rig.preload_rig` (the zygote, whose children take it)."""
    from motioncue.rig import load_rig, preload_rig

    rig = (preload_rig if keep else load_rig)(config, platform)
    realtime_config(rig.design)
    return rig


def thread_realtime(priority: int) -> str:
    """SCHED_FIFO at ``priority`` for the calling thread when permitted; what was obtained. Never raises."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO priority {priority}"
    except (OSError, AttributeError) as exc:
        return f"SCHED_OTHER (SCHED_FIFO refused: {exc.__class__.__name__}: {exc})"


def process_realtime(priority: int) -> str:
    """SCHED_FIFO for this process's main thread and zenoh's runtime threads. Never raises.

    Called once a stage is set up (design, compiled kernels, session open), so that no long
    computation runs at RT priority. Threads named like the interpreter (BLAS workers, Python
    helper threads) keep the normal policy: a spinning BLAS worker at RT priority would starve
    its CPU. zenoh threads created later (new links) inherit the policy from their creator.
    """
    main = os.getpid()
    done, refused = 0, None
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError as exc:
        return f"SCHED_OTHER (no /proc/self/task: {exc})"
    for tid in tids:
        if tid != main:
            try:
                with open(f"/proc/self/task/{tid}/comm") as f:
                    if f.read().startswith("python"):
                        continue
            except OSError:
                continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            done += 1
        except (OSError, AttributeError) as exc:
            refused = exc
    if refused is not None and not done:
        return f"SCHED_OTHER (SCHED_FIFO refused: {refused.__class__.__name__}: {refused})"
    return f"SCHED_FIFO priority {priority} on {done} threads"


def leave_realtime() -> None:
    """Back to the normal policy, all CPUs, no idle poller (for code that continues after the loop)."""
    global _poller
    if _poller is not None:
        _poller.close()
        _poller = None
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass
    try:
        os.sched_setaffinity(0, _ALL_CPUS)
    except (OSError, AttributeError, ValueError):
        pass
    gc.unfreeze()


def wait_until(deadline: float, spin_s: float, clock=time.perf_counter) -> float:
    """Return at (never before) ``deadline`` on ``clock``: sleep, then spin the last ``spin_s``."""
    now = clock()
    slack = deadline - now - spin_s
    if slack > 0:
        time.sleep(slack)
        now = clock()
    while now < deadline:
        now = clock()
    return now


class PeriodicClock:
    """The period grid of a real-time loop: ``t = wait()`` returns at the start of each period.

    On an overrun (a whole period passed before ``wait`` was called, e.g. the machine
    stalled) the lost periods are skipped, not run back to back, and counted in ``missed``;
    ``overruns`` counts the episodes. ``lateness(s)`` holds how late each period started.
    """

    def __init__(self, period_s: float, spin_s: float = 0.0, clock=time.perf_counter, keep: int = 200_000):
        import numpy as np

        self.T = float(period_s)
        self.spin = float(spin_s)
        self.clock = clock
        self._late = np.zeros(keep)
        self.periods = 0
        self.missed = 0
        self.overruns = 0
        self.t0 = clock()
        self.k = 0

    def start(self) -> float:
        """Start the clock now; returns the start time (s, perf_counter)."""
        self.t0 = self.clock()
        self.k = 0
        return self.t0

    def wait(self) -> float:
        """Sleep and spin to the next period's deadline (skipping lost ones); returns the wake time (s)."""
        self.k += 1
        deadline = self.t0 + self.k * self.T
        now = self.clock()
        if now > deadline + self.T:
            lost = int((now - deadline) / self.T)
            self.missed += lost
            self.overruns += 1
            self.k += lost
            deadline = self.t0 + self.k * self.T
            t = now
        else:
            t = wait_until(deadline, self.spin, self.clock)
        if self.periods < len(self._late):
            self._late[self.periods] = t - deadline
        self.periods += 1
        return t

    @property
    def lateness(self):
        """Lateness of each period's wake-up so far (s)."""
        return self._late[: min(self.periods, len(self._late))]
