"""A zenoh router on a loopback port that this test really owns, and process clean-up.

``free_port()`` binds port 0 and releases it, so another process (another test run on the same
machine) can take the port before our router binds it, and a later ``reachable()`` would then find
the other process. :func:`start_router` therefore starts the router, waits until the kernel shows
a listening socket on that port held by the router's own process (``/proc``), and retries on a new
port if the router died or someone else holds it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from motioncue.service.transport import free_port


def _listen_inodes(port: int) -> set[str]:
    out = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) > 9 and f[3] == "0A" and int(f[1].rsplit(":", 1)[1], 16) == port:
                out.add(f[9])
    return out


def owns_listening_port(pid: int, port: int) -> bool:
    """Does process ``pid`` hold a socket listening on TCP ``port``?"""
    inodes = _listen_inodes(port)
    if not inodes:
        return False
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return False
    for fd in fds:
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:[") and link[8:-1] in inodes:
            return True
    return False


def start_router(log_path: Path, extra: list[str] | None = None, tries: int = 6, timeout_s: float = 20.0):
    """Start ``motioncue router`` on a free loopback port it provably owns: returns (Popen, endpoint, port)."""
    last = ""
    for _ in range(tries):
        port = free_port()
        ep = f"tcp/127.0.0.1:{port}"
        log = open(log_path, "ab")
        proc = subprocess.Popen([sys.executable, "-m", "motioncue", "router", "--listen", ep, *(extra or [])],
                                stdout=log, stderr=log, stdin=subprocess.DEVNULL, start_new_session=True)
        log.close()
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if owns_listening_port(proc.pid, port):
                return proc, ep, port
            if proc.poll() is not None:
                break
            time.sleep(0.05)
        last = f"router on {ep} exited with {proc.poll()}" if proc.poll() is not None else f"router on {ep} never listened"
        stop_process(proc)
    raise RuntimeError(f"could not start a router on a free port in {tries} tries ({last}); log: {log_path}")


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> None:
    """Stop a child: ``sig``, then SIGKILL after the timeout; always waited for (no zombie)."""
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        except ProcessLookupError:
            pass
    proc.wait(timeout=10)


def procs_with(text: str, exclude: set[int] = frozenset()) -> list[int]:
    """Pids of processes (not pytest) whose command line contains ``text``."""
    out = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) in exclude:
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmd and "pytest" not in cmd and state != "Z":
            out.append(int(pid))
    return out


class LeftoverProcesses(Exception):
    """Processes outlived what started them (killed now). Not an AssertionError: a wall-clock test's
    rerun (tests/conftest.py) never gets a second try at this, since a stage that outlives its shutdown
    is a bug however often it happens."""


def kill_leftovers(text: str, what: str, exclude: set[int] = frozenset(), wait_s: float = 15.0) -> None:
    """Wait (bounded) for processes matching ``text`` to end; kill any that remain, then raise
    :class:`LeftoverProcesses` naming them."""
    t0 = time.monotonic()
    while procs_with(text, exclude) and time.monotonic() - t0 < wait_s:
        time.sleep(0.1)
    left = procs_with(text, exclude)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if left:
        raise LeftoverProcesses(f"processes outlived {what} (killed now): {left}")


def wait_for(pred, timeout_s: float, step: float = 0.05):
    """Poll ``pred()`` every ``step`` s until it returns something truthy (returned) or ``timeout_s`` passes (None)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = pred()
        if v:
            return v
        time.sleep(step)
    return None


def decode_all(bufs) -> list:
    """The well-formed samples of ``bufs``, decoded (header, message); malformed ones are skipped."""
    from motioncue.service import wire

    out = []
    for b in bufs:
        try:
            out.append(wire.decode(b))
        except wire.WireError:
            pass
    return out


def collect_n(fifo, n: int, timeout_s: float) -> list:
    """At least n decoded samples from ``fifo``, waiting at most timeout_s (the event, not a rate)."""
    got = []
    t0 = time.monotonic()
    while len(got) < n and time.monotonic() - t0 < timeout_s:
        got += decode_all(fifo.drain())
        time.sleep(0.02)
    return got
