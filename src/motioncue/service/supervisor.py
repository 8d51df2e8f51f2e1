"""Process supervision: the router and every stage as separate, fresh interpreters.

Stages are started with ``python -m motioncue stage NAME`` (never fork() after a
zenoh session exists). A stage that dies is reported and the others keep running: the
controller's watchdog fades the platform to neutral when its inputs stop.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from motioncue.service.transport import DEFAULT_ENDPOINT, reachable

ORDER = ("plant", "controller", "kinematics", "washout", "fdm")


class Supervisor:
    """Starts and watches the router and the stage processes of a rig (fresh interpreters).

    Parameters
    ----------
    endpoint : str
        The router endpoint (loopback).
    rig : str
        Rig name in the keys.
    log_dir : str or Path, optional
        One log file per process there (default: the parent's stderr unless ``quiet``).
    quiet : bool
        Discard the processes' output.
    """
    def __init__(self, endpoint: str = DEFAULT_ENDPOINT, rig: str = "sim", log_dir: str | Path | None = None,
                 quiet: bool = False):
        self.endpoint = endpoint
        self.rig = rig
        self.procs: dict[str, subprocess.Popen] = {}
        self.args: dict[str, list[str]] = {}
        self.log_dir = Path(log_dir) if log_dir else None
        self.quiet = quiet
        self.reported: set[str] = set()
        self._logs = []

    def _popen(self, name: str, argv: list[str]) -> subprocess.Popen:
        out = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            f = open(self.log_dir / f"{name}.log", "ab")
            self._logs.append(f)
            out = f
        elif self.quiet:
            out = subprocess.DEVNULL
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        # one BLAS thread: the stages' matrices are small, and a spinning BLAS worker competes
        # with the real-time threads on a small machine
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        env.setdefault("OMP_NUM_THREADS", "1")
        return subprocess.Popen([sys.executable, "-m", "motioncue", *argv], stdout=out, stderr=out,
                                stdin=subprocess.DEVNULL, env=env, start_new_session=True)

    def start_router(self, wait_s: float = 10.0) -> bool:
        """Start a router unless one is reachable; returns True if this supervisor started it."""
        if reachable(self.endpoint):
            return False
        self.procs["router"] = self._popen("router", ["router", "--listen", self.endpoint, "--exit-with-parent"])
        t0 = time.monotonic()
        while time.monotonic() - t0 < wait_s:
            if reachable(self.endpoint):
                return True
            if self.procs["router"].poll() is not None:
                break
            time.sleep(0.05)
        raise RuntimeError(f"the zenoh router did not come up on {self.endpoint}")

    def start_stage(self, name: str, extra: list[str] | None = None) -> None:
        """Start ``motioncue stage NAME`` connected to the router, with extra flags."""
        argv = ["stage", name, "--connect", self.endpoint, "--rig", self.rig, "--exit-with-parent", *(extra or [])]
        self.args[name] = argv
        self.reported.discard(name)
        self.procs[name] = self._popen(name, argv)

    def restart(self, name: str) -> None:
        """Start a stage again with the flags it was started with."""
        self.start_stage(name, self.args[name][7:])

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to a stage's process (default SIGKILL)."""
        p = self.procs.get(name)
        if p is not None and p.poll() is None:
            os.kill(p.pid, sig)

    def poll(self) -> list[tuple[str, int]]:
        """Newly dead processes: [(name, returncode)]."""
        dead = []
        for n, p in self.procs.items():
            rc = p.poll()
            if rc is not None and n not in self.reported:
                self.reported.add(n)
                dead.append((n, rc))
        return dead

    def alive(self, name: str) -> bool:
        """Is the named process running?"""
        p = self.procs.get(name)
        return p is not None and p.poll() is None

    def stop(self, names=None, timeout_s: float = 40.0) -> None:
        """SIGINT in pipeline order (sources first, router last), then SIGKILL after the timeout."""
        names = list(names) if names is not None else [n for n in (*reversed(ORDER), "router") if n in self.procs]
        for n in names:
            p = self.procs.get(n)
            if p is None or p.poll() is not None:
                continue
            try:
                os.kill(p.pid, signal.SIGCONT)
                os.kill(p.pid, signal.SIGINT)
            except ProcessLookupError:
                continue
            try:
                p.wait(timeout=timeout_s if n == "controller" else 10.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)

    def close(self) -> None:
        """Stop every process (see stop) and close the log files."""
        self.stop()
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)
        for f in self._logs:
            f.close()
