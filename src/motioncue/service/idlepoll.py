"""Keep the control loop's CPU out of its idle state: a lowest-priority busy loop on that CPU.

Why: on a virtual machine a vCPU with nothing to run halts, and the hypervisor resumes it
when its timer fires, sometimes milliseconds late. A 1 kHz loop that sleeps between periods
therefore misses deadlines whatever it does (measured on the 2-vCPU Firecracker VM the
project is built on: the same loop with an empty body, and the same loop written in C, lose
3-30 periods per 10 s, lateness up to 6-9 ms; docs/performance.md). The kernel's own remedies
are boot parameters (``idle=poll``, ``cpuidle_haltpoll`` with a large
``guest_halt_poll_ns``), which an operator may not be allowed to set. This is the same thing
in user space: a process pinned to the loop's CPU, in ``SCHED_IDLE`` (the lowest class: any
other task that wakes on that CPU preempts it at once), that spins, so the vCPU never halts.
With it the loop alone missed no period in 18 of 20 runs of 10 s there, lateness p99 mostly
under 10 us; what is left are the host's preemptions of even a busy vCPU.

Cost: that CPU shows 100 % busy and draws power as such. Poll one CPU only: on this VM, with
both vCPUs fully busy the host preempts them far more often (10-34 gaps over 1 ms per 10 s
on each, up to 15 ms).

The poller exits with its parent (``PR_SET_PDEATHSIG`` and a parent-pid check) and refuses to
spin unless ``SCHED_IDLE`` was granted, so it can never compete with real work.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

_CHECK_EVERY = 200_000        # loop iterations between parent checks (~5 ms of spinning)


def default_cpu() -> int | None:
    """The highest-numbered CPU this process may run on (CPU 0 takes most interrupts)."""
    try:
        return max(os.sched_getaffinity(0))
    except (AttributeError, OSError, ValueError):     # not Linux
        return None


def _poll(cpu: int, parent: int) -> int:
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    try:
        os.sched_setaffinity(0, {cpu})
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (OSError, AttributeError, ValueError) as exc:
        print(f"idle poller: not polling CPU {cpu}: {exc.__class__.__name__}: {exc}", file=sys.stderr)
        return 3
    print("ready", flush=True)
    while os.getppid() == parent:
        for _ in range(_CHECK_EVERY):
            pass
    return 0


class IdlePoller:
    """A running idle poller for one CPU; ``close()`` (or leaving the ``with``) stops it."""

    def __init__(self, cpu: int, timeout_s: float = 10.0):
        self.cpu = int(cpu)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "motioncue.service.idlepoll", str(self.cpu), str(os.getpid())],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        line = self.proc.stdout.readline() if ready else ""     # "ready", or EOF when it refused
        if line.strip() != "ready":
            err = self.proc.stderr.read().strip() if self._reap(timeout_s) else ""
            self.close()
            raise OSError(err or f"idle poller for CPU {self.cpu} did not start")

    def _reap(self, timeout_s: float) -> bool:
        try:
            self.proc.wait(timeout_s)
            return True
        except subprocess.TimeoutExpired:
            return False

    @property
    def running(self) -> bool:
        """Is the poller process still running?"""
        return self.proc.poll() is None

    def close(self) -> None:
        """Stop the poller process (terminate, then kill) and reap it."""
        if self.proc.poll() is None:
            self.proc.terminate()
            if not self._reap(2.0):
                self.proc.kill()
                self._reap(2.0)
        for f in (self.proc.stdout, self.proc.stderr):
            if f is not None:
                f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def start_idle_poller(cpu: int) -> tuple[IdlePoller | None, str]:
    """Start a poller on ``cpu``; returns (poller or None, what happened, for the log). Never raises."""
    t0 = time.monotonic()
    try:
        p = IdlePoller(cpu)
    except (OSError, ValueError) as exc:
        return None, f"CPU {cpu} not idle-polled ({exc})"
    return p, f"CPU {cpu} idle-polled (SCHED_IDLE poller pid {p.proc.pid}, {1e3 * (time.monotonic() - t0):.0f} ms to start)"


if __name__ == "__main__":
    sys.exit(_poll(int(sys.argv[1]), int(sys.argv[2])))
