"""A pre-imported, pre-compiled process that forks the stages (a zygote): stages up in a fraction of a second.

A stage started as ``python -m motioncue stage NAME`` spends about two seconds importing numpy,
numba, scipy and zenoh and loading its numba kernels from the cache (on a fresh install:
compiling them, tens of seconds), and a rig starts four or five such stages at once on a
small machine. The zygote pays it once: it imports every stage module, loads the rig the
stages will run and steps each stage's core once (each stage module's ``warm``), so every
kernel is compiled in its memory. Then it forks one child per stage, which runs
``motioncue stage ...`` exactly as a fresh interpreter would (the same command line, also as
ps shows it, the same environment, the same exit code), its kernels already in memory.
This module is the supervisor's side (:class:`Zygote`, :class:`ForkedProcess`); the process
itself is :mod:`motioncue.zygote_process`, an entry point of its own: it forks stages only, each
running the stage command the CLI registers (:mod:`motioncue.service.stages.command`), and
refuses any other command line.

Fork is safe because the zygote never opens a zenoh session and never starts a thread: it is
checked to be single-threaded before every fork (OpenBLAS is held to one thread by the
environment the supervisor gives it), and a request it cannot fork safely is refused.

It starts in two steps, so that the part every rig needs begins before the command line is
even parsed (:func:`start_early`, from the ``motioncue`` entry point of ``fly`` and ``up``):
imports (the stage command, every stage module, JSBSim, numba's compiler), then, once the supervisor
knows the rig, the warm-up for that rig.

Protocol, one JSON object per line. The supervisor writes ``{"warm": {"platform": P, "config":
C, "dt_s": DT}}`` once, then ``{"argv": [...], "env": {...}, "out": PATH | "devnull" | null}``
(null: the zygote's own stderr) per child, to the zygote's stdin; the zygote answers
``{"imported": SECONDS}``, ``{"rig": FACTS}`` once the rig of the warm request has loaded and
passed ``up``'s checks (its name, plant kind and washout file: ``up`` needs no rig of its own) or
``{"rig_error": {"type": NAME, "message": TEXT}}`` when it did not, ``{"cold": true}`` when it has
to compile (a fresh install: the terminal says so), ``{"ready": SECONDS}`` once warm (requests
wait until then), ``{"pid": N}`` or ``{"error": TEXT}`` for each request in order, and
``{"exit": N, "code": RC}`` when a child ends (RC as :attr:`subprocess.Popen.returncode`: -N for
a signal). It exits when its stdin closes: its children then see their parent change and stop as after a SIGINT (``--exit-with-parent``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque

#: the stop signals a forked stage holds blocked from the fork until its node handles them
#: (:meth:`motioncue.service.node.Node.run`): a stop sent before then is pending, not lost
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


# ----------------------------------------------------------------------------- the supervisor's side
class ForkedProcess:
    """A process the zygote forked, with the part of :class:`subprocess.Popen` the supervisor uses.

    ``pid`` is None until the zygote has forked it; a signal sent before then is delivered
    as soon as it has. ``returncode`` is set when the zygote reports the exit.
    """

    def __init__(self):
        self.pid: int | None = None
        self.returncode: int | None = None
        self._pending: list[int] = []
        self._cv = threading.Condition()

    def poll(self) -> int | None:
        """The exit code, or None while running (or not yet forked)."""
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the exit; :class:`subprocess.TimeoutExpired` after ``timeout`` seconds."""
        with self._cv:
            if not self._cv.wait_for(lambda: self.returncode is not None, timeout):
                raise subprocess.TimeoutExpired(f"forked pid {self.pid}", timeout)
            return self.returncode

    def send_signal(self, sig: int) -> None:
        """Signal the process (queued until it exists; nothing once it has exited)."""
        with self._cv:
            if self.returncode is not None:
                return
            if self.pid is None:
                self._pending.append(sig)
                return
            pid = self.pid
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass

    def kill(self) -> None:
        """SIGKILL."""
        self.send_signal(signal.SIGKILL)

    def _forked(self, pid: int) -> None:
        with self._cv:
            self.pid = pid
            pending, self._pending = self._pending, []
        for sig in pending:
            self.send_signal(sig)

    def _ended(self, code: int) -> None:
        with self._cv:
            self.returncode = code
            self._cv.notify_all()


class Zygote:
    """The supervisor's handle on a zygote process (module docstring): :meth:`warm`, then :meth:`spawn` stages.

    Parameters
    ----------
    env : dict
        Its environment (OpenBLAS held to one thread there: the zygote must stay single-threaded).
    stderr : file or int, optional
        Where the zygote's own messages go.
    """

    #: what ``fly`` and ``up`` tell the operator while it compiles the kernels (:attr:`cold`)
    COMPILE_NOTICE = ("first run of these kernels: compiling them for the stages once (cached afterwards; "
                      "up to a minute on a 2-core machine)")

    def __init__(self, env: dict, stderr=None):
        env = dict(env, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        env.setdefault("PYTHONUNBUFFERED", "1")      # the children's stdio are the zygote's: stage logs unbuffered
        self.proc = subprocess.Popen([sys.executable, "-m", "motioncue.zygote_process"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr,
                                     env=env, start_new_session=True)
        self.warmed_for: tuple | None = None
        self.imported_s: float | None = None
        self.ready_s: float | None = None
        self.cold = False               # it is compiling the kernels (a cold cache)
        self.rig: dict | None = None    # the warm request's rig: its facts, or {"error": {...}}
        self._rig_known = threading.Event()
        self._waiting: deque[ForkedProcess] = deque()
        self._children: dict[int, ForkedProcess] = {}
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True, name="zygote-reader")
        self._reader.start()

    def warm(self, platform: str | None = None, config: str | None = None, dt_s: float | None = None) -> None:
        """Ask for the warm-up on that rig (once; :meth:`spawn` forks after it)."""
        if self.warmed_for is not None:
            return
        self.warmed_for = (platform, config, dt_s)
        self._write({"warm": {"platform": None if platform is None else str(platform),
                              "config": None if config is None else str(config), "dt_s": dt_s}})

    def _write(self, msg: dict, child: ForkedProcess | None = None) -> bool:
        """Send one request; ``child``: the handle its answer belongs to (queued in the same lock, in order)."""
        line = (json.dumps(msg) + "\n").encode()
        with self._lock:
            if self.proc.poll() is not None or self.proc.stdin is None:
                return False
            if child is not None:
                self._waiting.append(child)
            try:
                self.proc.stdin.write(line)
                self.proc.stdin.flush()
                return True
            except (BrokenPipeError, ValueError):
                if child is not None:
                    self._waiting.remove(child)
                return False

    def spawn(self, argv: list[str], env: dict, out=None) -> ForkedProcess:
        """Ask for ``motioncue ARGV`` (``["stage", NAME, ...]``) in a child; returns at once (the fork happens
        once the zygote is warm). Another command line is refused: the handle ends with code 255."""
        h = ForkedProcess()
        if not self._write({"argv": list(argv), "env": dict(env), "out": None if out is None else str(out)}, h):
            h._ended(255)
        return h

    def _read(self) -> None:
        for raw in self.proc.stdout:
            try:
                msg = json.loads(raw)
            except ValueError:
                continue
            with self._lock:
                if "imported" in msg:
                    self.imported_s = float(msg["imported"])
                elif "ready" in msg:
                    self.ready_s = float(msg["ready"])
                elif "cold" in msg:
                    self.cold = True
                elif "rig" in msg or "rig_error" in msg:
                    self.rig = dict(msg["rig"]) if "rig" in msg else {"error": dict(msg["rig_error"])}
                    self._rig_known.set()
                elif "pid" in msg and self._waiting:
                    h = self._waiting.popleft()
                    self._children[int(msg["pid"])] = h
                    h._forked(int(msg["pid"]))
                elif "error" in msg and self._waiting:
                    print(f"motioncue: zygote: {msg['error']}", file=sys.stderr, flush=True)
                    self._waiting.popleft()._ended(255)
                elif "exit" in msg:
                    h = self._children.pop(int(msg["exit"]), None)
                    if h is not None:
                        h._ended(int(msg["code"]))
        self._rig_known.set()     # the zygote is gone: its rig stays unknown (None)
        with self._lock:          # the zygote is gone: nothing more will be forked or reported
            for h in self._waiting:
                h._ended(255)
            self._waiting.clear()
            orphans = list(self._children.items())
        for pid, h in orphans:    # its children stop as their parent changed; wait for them here
            threading.Thread(target=_await_orphan, args=(pid, h), daemon=True).start()

    def rig_verdict(self, timeout_s: float) -> dict | None:
        """The warm request's rig as the zygote loaded it: its facts (:func:`motioncue.rig.rig_facts`).

        Raises the :class:`~motioncue.errors.MotioncueError` it met loading it (the same class and
        message as a load here would); None when it is not known within ``timeout_s`` (no warm
        request, the zygote gone) or its error is not one of motioncue's (load it here to see it).
        """
        from motioncue import errors

        if self.warmed_for is None or not self._rig_known.wait(timeout_s) or self.rig is None:
            return None
        if "error" not in self.rig:
            return dict(self.rig)
        cls = getattr(errors, str(self.rig["error"].get("type")), None)
        if isinstance(cls, type) and issubclass(cls, errors.MotioncueError):
            raise cls(str(self.rig["error"].get("message")))
        return None

    @property
    def warming(self) -> bool:
        """Still importing and compiling (running, not yet ready)?"""
        return self.ready_s is None and self.proc.poll() is None

    def close(self, timeout_s: float = 2.0) -> None:
        """Close the zygote's stdin (it exits) and wait for it; SIGKILL after ``timeout_s``.

        One still importing or warming up has forked nothing and reads its stdin only after
        that: it gets a SIGTERM at once instead.
        """
        with self._lock:
            try:
                if self.proc.stdin is not None:
                    self.proc.stdin.close()
            except BrokenPipeError:
                pass
            if self.ready_s is None and not self._children and self.proc.poll() is None:
                self.proc.terminate()
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=5)
        self._reader.join(timeout=1.0)


def _await_orphan(pid: int, h: ForkedProcess) -> None:
    while True:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    h._ended(255)             # its real exit code went to the init process that reaped it


#: a zygote started by :func:`start_early`, waiting for the supervisor that adopts it
_EARLY: Zygote | None = None


def enabled() -> bool:
    """Stages fork from a zygote unless ``MOTIONCUE_ZYGOTE=0`` is in the environment."""
    return os.environ.get("MOTIONCUE_ZYGOTE", "1") != "0"


def start_early(argv: list[str]) -> None:
    """From the ``motioncue`` entry point: start the zygote now if ``argv`` will start stages (``fly``, ``up``).

    Its imports then run while this process imports the CLI and checks the command; the
    :class:`~motioncue.service.supervisor.Supervisor` adopts it (:func:`adopt_early`). A
    zygote nobody adopts (the command failed first) exits with this process (its stdin closes).
    ``MOTIONCUE_ZYGOTE=0`` in the environment: none.
    """
    global _EARLY
    cmd = argv[0] if argv else ""
    flags = set(argv[1:])
    if _EARLY is not None or not enabled() or flags & {"--help", "-h"}:
        return
    over_zenoh = cmd == "up" or (cmd == "fly" and ("--fast" not in flags or "zenoh" in flags))
    if over_zenoh:
        _EARLY = Zygote(dict(os.environ))       # its stderr is this terminal's, as a stage's without a log


def adopt_early() -> Zygote | None:
    """The zygote :func:`start_early` started (still running), handed over once; else None."""
    global _EARLY
    z, _EARLY = _EARLY, None
    if z is not None and z.proc.poll() is not None:
        return None
    return z

