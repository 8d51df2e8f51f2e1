"""Process supervision: the router and every stage as separate processes.

Stages are started with ``motioncue stage NAME``: forked from a zygote
(:mod:`motioncue.service.zygote`, a process that has imported every stage and compiled its
kernels, and never opens a zenoh session) once :meth:`Supervisor.preload` has started one, else
as fresh ``python -m motioncue`` interpreters (``MOTIONCUE_ZYGOTE=0`` forces those). A stage that dies is reported and the others keep running: the
controller's watchdog fades the platform to neutral when its inputs stop.

Stopping (:meth:`Supervisor.shutdown`): SIGINT to the sources and the controller at once
(the controller parks the platform, then exits), then to the plant and the router once the
controller is gone. A process that has not exited within ``STOP_GRACE_S`` of its SIGINT is
killed; the controller is given the park as well (up to ``PARK_WAIT_S``), unless it never
commanded the legs. So everything has stopped within max(STOP_GRACE_S, park) + STOP_GRACE_S,
at most 5 s more than the park.

:class:`StopRequest` turns SIGINT and SIGTERM into a flag that the supervising loops poll,
so that a signal never lands as a KeyboardInterrupt in the middle of a zenoh call or a
``Popen``, and the exit code says which signal it was (130, 143).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from motioncue.errors import MotioncueError
from motioncue.service.transport import DEFAULT_ENDPOINT, reachable

ORDER = ("plant", "controller", "kinematics", "washout", "fdm")
#: stages that feed the controller (stopped together with it)
SOURCES = ("fdm", "washout", "kinematics")
#: seconds a process other than a parking controller gets to exit after SIGINT before SIGKILL
STOP_GRACE_S = 2.5
#: seconds the controller gets to park after SIGINT (its safety.park_timeout_s is 30 s) before SIGKILL
PARK_WAIT_S = 35.0


class RigBusy(MotioncueError, RuntimeError):
    """Another service already runs stages of this rig on this router (two controllers on one platform)."""


def alive_tokens(session, keys, timeout_s: float = 0.5) -> set[str]:
    """The names whose liveliness tokens ``motioncue/{rig}/health/NAME`` answer within ``timeout_s``."""
    alive = set()
    for reply in session.liveliness().get(keys.health("*"), timeout=timeout_s):
        try:
            alive.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        except Exception:  # noqa: BLE001 - an error reply
            pass
    return alive


def refuse_busy_rig(session, keys, endpoint: str, timeout_s: float = 0.5) -> None:
    """Raise :class:`RigBusy` when stages of ``keys``' rig are alive on the router (their liveliness
    tokens answer within ``timeout_s``): a second ``fly`` or ``up`` would publish on the same keys as
    the first, and two controllers would command one platform. A console, recorder or listener
    (no stage) does not count."""
    alive = alive_tokens(session, keys, timeout_s)
    busy = [n for n in ORDER if n in alive]
    if busy:
        raise RigBusy(f"rig {keys.rig!r} is already running on {endpoint} (stages {', '.join(busy)} alive: another "
                      f"motioncue fly or up?): stop it first, or give this one another --rig NAME")


class StopRequest:
    """SIGINT / SIGTERM as a flag (see module docstring); also settable by code (``request``).

    ``install()`` replaces the handlers of both signals (main thread only) and ``restore()``
    puts the previous ones back. The first signal is kept: ``signum`` and ``exit_code``
    (128 + signal number: 130 for SIGINT, 143 for SIGTERM). Later signals are counted in
    ``count`` and change nothing: a platform that parks keeps parking.
    """

    def __init__(self):
        self.event = threading.Event()
        self.signum: int | None = None
        self.count = 0
        self._old: dict = {}

    def install(self) -> "StopRequest":
        """Handle SIGINT and SIGTERM with this flag (main thread only; elsewhere a no-op); returns self."""
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._on_signal)
        return self

    def restore(self) -> None:
        """Put back the handlers that :meth:`install` replaced."""
        for sig, h in self._old.items():
            signal.signal(sig, h)
        self._old = {}

    def _on_signal(self, signum, frame) -> None:      # no printing here: stderr may be mid-write
        self.count += 1
        if self.signum is None:
            self.signum = signum
        self.event.set()

    def request(self) -> None:
        """Ask for a stop from code (no signal: ``exit_code`` stays 1)."""
        self.event.set()

    def is_set(self) -> bool:
        """Has a stop been requested?"""
        return self.event.is_set()

    def wait(self, timeout_s: float) -> bool:
        """Sleep up to ``timeout_s`` (s), waking early on a stop request; True if one came."""
        return self.event.wait(timeout_s)

    @property
    def name(self) -> str:
        """The first signal's name ("SIGINT"), or "a stop request"."""
        return signal.Signals(self.signum).name if self.signum else "a stop request"

    @property
    def exit_code(self) -> int:
        """128 + the first signal's number (130 SIGINT, 143 SIGTERM); 1 without a signal."""
        return 128 + self.signum if self.signum else 1


class Supervisor:
    """The router (unless one is reachable) and the stages of one rig, as child processes.

    Parameters
    ----------
    endpoint : str
        The router's endpoint (loopback).
    rig : str
        Rig name in the zenoh keys.
    log_dir : path, optional
        One log file per process; else their output goes to this process's stderr (or
        nowhere with ``quiet``).
    user, password : str, optional
        A zenoh login. Every stage started here logs in with it (passed in the environment,
        never on a command line), and a router started here is secured with exactly that
        login (a temporary credentials file, that user the controller user): an unsecured
        router refuses every login.
    """

    def __init__(self, endpoint: str = DEFAULT_ENDPOINT, rig: str = "sim", log_dir: str | Path | None = None,
                 quiet: bool = False, user: str | None = None, password: str | None = None):
        if (user is None) != (password is None):
            raise ValueError("give both a user and a password (or neither)")
        self.user, self.password = user, password
        self._cred_dir: str | None = None
        self.endpoint = endpoint
        self.rig = rig
        self.procs: dict[str, subprocess.Popen] = {}
        self.args: dict[str, list[str]] = {}
        self.log_dir = Path(log_dir) if log_dir else None
        self.quiet = quiet
        self.reported: set[str] = set()
        self._signalled: dict[str, float] = {}
        self._logs = []
        self.zygote = None

    def preload(self, platform: str | None = None, config: str | None = None, dt_s: float | None = None) -> None:
        """Start the router (unless one is reachable) and the zygote the stages are forked from, compiling for that rig.

        Call it first: both start while this process does its own preparation;
        :meth:`start_router` then waits for the router, and :meth:`start_stage` forks from the
        zygote once it is warm. ``MOTIONCUE_ZYGOTE=0`` in the environment: no zygote.
        """
        if "router" not in self.procs and not reachable(self.endpoint):
            self._spawn_router()
        from motioncue.service.zygote import Zygote, adopt_early, enabled

        if self.zygote is not None or not enabled():
            return

        self.zygote = adopt_early() or Zygote(self._env(), stderr=self._out("zygote"))
        self.zygote.warm(platform, config, dt_s)

    def preloaded_rig(self, timeout_s: float = 60.0) -> dict | None:
        """The facts of the rig :meth:`preload` asked the zygote for, once it has loaded and checked it
        (:meth:`motioncue.service.zygote.Zygote.rig_verdict`: raises its error); None without a zygote."""
        return None if self.zygote is None else self.zygote.rig_verdict(timeout_s)

    def _log_path(self, name: str) -> Path | None:
        """Process ``name``'s log file (its folder made), or None without a log folder."""
        if self.log_dir is None:
            return None
        self.log_dir.mkdir(parents=True, exist_ok=True)
        return self.log_dir / f"{name}.log"

    def _out(self, name: str):
        """Where process ``name``'s output goes: its log file, /dev/null (quiet) or this process's stderr (None)."""
        path = self._log_path(name)
        if path is not None:
            f = open(path, "ab")
            self._logs.append(f)
            return f
        return subprocess.DEVNULL if self.quiet else None

    def _env(self) -> dict:
        env = dict(os.environ)
        env.setdefault("PYTHONUNBUFFERED", "1")
        # one BLAS thread: the stages' matrices are small, and a spinning BLAS worker competes
        # with the real-time threads on a small machine
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        env.setdefault("OMP_NUM_THREADS", "1")
        if self.user is not None:
            env["MOTIONCUE_ZENOH_USER"] = self.user
            env["MOTIONCUE_ZENOH_PASSWORD"] = self.password
        return env

    def _popen(self, name: str, argv: list[str]) -> subprocess.Popen:
        out = self._out(name)
        return subprocess.Popen([sys.executable, "-m", "motioncue", *argv], stdout=out, stderr=out,
                                stdin=subprocess.DEVNULL, env=self._env(), start_new_session=True)

    def _fork(self, name: str, argv: list[str]):
        """``motioncue ARGV`` forked from the zygote (its log file opened by the child, appended)."""
        out = self._log_path(name) or ("devnull" if self.quiet else None)
        return self.zygote.spawn(argv, self._env(), out)

    def start_router(self, wait_s: float = 60.0, stop: "StopRequest | None" = None) -> bool:
        """Start a router unless one is reachable (or :meth:`preload` started it); True if this supervisor started it.

        Waits up to ``wait_s`` for it to listen (a loaded machine takes seconds to start an
        interpreter); returns at once, the router still starting, when ``stop`` is set.
        """
        if "router" not in self.procs:
            if reachable(self.endpoint):
                return False
            self._spawn_router()
        t0 = time.monotonic()
        while time.monotonic() - t0 < wait_s:
            if reachable(self.endpoint) or (stop is not None and stop.is_set()):
                return True
            if self.procs["router"].poll() is not None:
                break
            time.sleep(0.05)
        raise RuntimeError(f"the zenoh router did not come up on {self.endpoint}")

    def _spawn_router(self) -> None:
        argv = ["router", "--listen", self.endpoint, "--exit-with-parent"]
        if self.user is not None:
            self._cred_dir = tempfile.mkdtemp(prefix="motioncue-router-")
            cred = Path(self._cred_dir) / "credentials.txt"
            fd = os.open(cred, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(f"{self.user}:{self.password}\n")
            argv += ["--secure", "--credentials", str(cred), "--controller-user", self.user]
        self.procs["router"] = self._popen("router", argv)

    def start_stage(self, name: str, extra: list[str] | None = None) -> None:
        """Start ``motioncue stage NAME`` connected to the router, with extra flags."""
        argv = ["stage", name, "--connect", self.endpoint, "--rig", self.rig, "--exit-with-parent", *(extra or [])]
        self.args[name] = argv
        self.reported.discard(name)
        self.procs[name] = self._fork(name, argv) if self.zygote is not None else self._popen(name, argv)

    def start_process(self, name: str, argv: list[str]) -> None:
        """Start ``motioncue ARGV...`` as the supervised process ``name`` (the console of ``up --console``).

        It gets the login in its environment like a stage, is reported by :meth:`poll` when it
        dies, and is stopped by :meth:`shutdown` after the controller, with the plant.
        """
        self.args[name] = list(argv)
        self.reported.discard(name)
        self.procs[name] = self._popen(name, list(argv))

    def restart(self, name: str) -> None:
        """Start a stage (or a process of :meth:`start_process`) again with the flags it was started with."""
        if self.args[name][:2] != ["stage", name]:
            self.start_process(name, self.args[name])
            return
        self.start_stage(name, self.args[name][7:])

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to a stage's process (default SIGKILL)."""
        p = self.procs.get(name)
        if p is not None and p.poll() is None:
            p.send_signal(sig)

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

    def signal_stop(self, names) -> list[str]:
        """SIGINT to each running process of ``names`` (SIGCONT first: a stopped one must see it); returns those signalled."""
        sent = []
        for n in names:
            p = self.procs.get(n)
            if p is None or p.poll() is not None:
                continue
            try:
                p.send_signal(signal.SIGCONT)
                p.send_signal(signal.SIGINT)
                sent.append(n)
                self._signalled[n] = time.monotonic()
            except ProcessLookupError:
                continue
        return sent

    def wait_exit(self, names, timeout_s: float, on_wait=None, kill: bool = True) -> list[str]:
        """Wait until every process of ``names`` has exited or ``timeout_s`` passed; SIGKILL the rest.

        ``on_wait()`` is called every 50 ms meanwhile (a recorder draining its queues).
        Returns the names still running at the deadline (killed, unless ``kill`` is False).
        """
        deadline = time.monotonic() + timeout_s
        while True:
            if all(self.procs.get(n) is None or self.procs[n].poll() is not None for n in names):
                return []
            if time.monotonic() >= deadline:
                break
            if on_wait is not None:
                on_wait()
            time.sleep(0.05)
        if not kill:
            return [n for n in names if self.alive(n)]
        killed = []
        for n in names:
            p = self.procs.get(n)
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=5)
                killed.append(n)
        return killed

    def shutdown(self, controller_commanded=True, on_wait=None, on_parking=None) -> list[str]:
        """Stop everything (module docstring): sources and controller at once, then the plant and router.

        Parameters
        ----------
        controller_commanded : bool or callable
            Whether the controller has published leg commands (asked, if a callable, when it
            is still running ``STOP_GRACE_S`` after its SIGINT). One that never did has
            nothing to park and is killed then like the others; one that did gets the park.
        on_wait : callable, optional
            Called every 50 ms while waiting (drain a recorder).
        on_parking : callable, optional
            Called once, after the sources are gone, if the controller is still parking.

        Returns
        -------
        list of str
            Processes that had to be killed (did not exit in time).
        """
        first = [n for n in (*SOURCES, "controller") if n in self.procs]
        self.signal_stop(first)
        killed = self.wait_exit([n for n in first if n != "controller"], STOP_GRACE_S, on_wait)
        if "controller" in first and self.alive("controller"):
            if on_parking is not None:
                on_parking()
            left = STOP_GRACE_S - (time.monotonic() - self._signalled.get("controller", time.monotonic()))
            if self.wait_exit(["controller"], max(left, 0.0), on_wait, kill=False):
                commanded = controller_commanded() if callable(controller_commanded) else controller_commanded
                killed += self.wait_exit(["controller"], PARK_WAIT_S - STOP_GRACE_S if commanded else 0.0, on_wait)
        rest = [n for n in self.procs if n not in first]        # the plant, the router, anything else
        self.signal_stop(rest)
        killed += self.wait_exit(rest, STOP_GRACE_S, on_wait)
        return killed

    def close(self) -> None:
        """Stop every process (:meth:`shutdown`), close the log files, remove a temporary credentials file."""
        self.shutdown()
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=5)
        if self.zygote is not None:
            self.zygote.close()
            self.zygote = None
        for f in self._logs:
            f.close()
        self._logs = []
        if self._cred_dir is not None:
            shutil.rmtree(self._cred_dir, ignore_errors=True)
            self._cred_dir = None
