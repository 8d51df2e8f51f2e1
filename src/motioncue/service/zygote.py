"""A pre-imported, pre-compiled process that forks the stages (a zygote): stages up in a fraction of a second.

A stage started as ``python -m motioncue stage NAME`` spends about two seconds importing numpy,
numba, scipy and zenoh and loading its numba kernels from the cache (on a fresh install:
compiling them, tens of seconds), and a rig starts four or five such stages at once on a
small machine. The zygote pays it once: it imports every stage module, loads the rig the
stages will run and steps each stage's core once (each stage module's ``warm``), so every
kernel is compiled in its memory. Then it forks one child per stage, which runs
``motioncue stage ...`` exactly as a fresh interpreter would (the same command line, also as
ps shows it, the same environment, the same exit code), its kernels already in memory.

Fork is safe because the zygote never opens a zenoh session and never starts a thread: it is
checked to be single-threaded before every fork (OpenBLAS is held to one thread by the
environment the supervisor gives it), and a request it cannot fork safely is refused.

It starts in two steps, so that the part every rig needs begins before the command line is
even parsed (:func:`start_early`, from the ``motioncue`` entry point of ``fly`` and ``up``):
imports (the CLI, every stage module, JSBSim, numba's compiler), then, once the supervisor
knows the rig, the warm-up for that rig.

Protocol, one JSON object per line. The supervisor writes ``{"warm": {"platform": P, "config":
C, "dt_s": DT}}`` once, then ``{"argv": [...], "env": {...}, "out": PATH | "devnull" | null}``
(null: the zygote's own stderr) per child, to the zygote's stdin; the zygote answers
``{"imported": SECONDS}``, ``{"cold": true}`` when it has to compile (a fresh install: the
terminal says so), ``{"ready": SECONDS}`` once warm (requests wait until then), ``{"pid": N}`` or
``{"error": TEXT}`` for each request in order, and ``{"exit": N, "code": RC}`` when a child
ends (RC as :attr:`subprocess.Popen.returncode`: -N for a signal). It exits when its stdin
closes: its children then see their parent change and stop as after a SIGINT (``--exit-with-parent``).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections import deque

#: the stage modules warmed, in the order the supervisor starts them
WARM_STAGES = ("plant", "controller", "kinematics", "washout", "fdm")
#: with a cold numba cache (a fresh install) the stages compile in two processes at once, in
#: groups of about equal compile time (measured on the full-size rig: controller 16 s; plant 8,
#: kinematics 5, washout 5 s), and the zygote then loads what they cached
COLD_GROUPS = (("controller", "washout"), ("plant", "kinematics", "fdm"))
#: the modules whose compiled kernels the stages run (their cache decides cold or warm)
KERNEL_MODULES = ("motioncue._jit", "motioncue.control._kernels", "motioncue.cueing._kernels",
                  "motioncue.stewart._kernels", "motioncue.stewart._plant_kernels")


# ----------------------------------------------------------------------------- the zygote process
def _threads() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:              # not Linux: trust the interpreter's own count
        return threading.active_count()


def cache_is_cold() -> bool:
    """True when most of the stages' kernels have no valid numba cache entry (a fresh install)."""
    import importlib

    have = missing = 0
    for name in KERNEL_MODULES:
        for obj in vars(importlib.import_module(name)).values():
            index = getattr(getattr(getattr(obj, "_cache", None), "_cache_file", None), "_load_index", None)
            if index is None or getattr(obj, "targetoptions", {}).get("inline") == "always":
                continue                          # not a kernel, or one only ever compiled into its callers
            try:
                ok = bool(index())                # {} when absent or stale (the source changed)
            except Exception:  # noqa: BLE001 - an unreadable cache is a cold one
                ok = False
            have, missing = have + ok, missing + (not ok)
    return missing > have


def _warm_stages(rig, names, dt_s: float) -> None:
    import importlib

    from motioncue.service.stages import STAGES

    for name in names:
        importlib.import_module(f"motioncue.service.stages.{STAGES[name][0]}").warm(rig, dt_s)


def _compile_in_parallel(rig, dt_s: float) -> None:
    """Fill a cold cache: one forked process per :data:`COLD_GROUPS` group compiles its stages at once."""
    pids = []
    for group in COLD_GROUPS:
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                _warm_stages(rig, group, dt_s)
                code = 0
            except BaseException:  # noqa: BLE001 - the zygote compiles whatever is missing itself
                pass
            finally:
                os._exit(code)
        pids.append(pid)
    for pid in pids:
        os.waitpid(pid, 0)


def _warm(platform: str | None, config: str | None, dt_s: float, send) -> None:
    """Compile every stage's kernels on the rig the stages will load (every module imported)."""
    from motioncue.rig import preload_rig

    rig = preload_rig(config, platform)        # the children take this one (rig.load_rig)
    if cache_is_cold():
        send({"cold": True})
        _compile_in_parallel(rig, dt_s)
    _warm_stages(rig, WARM_STAGES, dt_s)


def _redirect(out) -> None:
    """The child's stdin from /dev/null, stdout and stderr to ``out`` (a path, "devnull", or the zygote's stderr)."""
    null = os.open(os.devnull, os.O_RDWR)
    os.dup2(null, 0)
    if out is None:
        os.dup2(2, 1)
    else:
        fd = null if out == "devnull" else os.open(out, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        if fd != null:
            os.close(fd)
    os.close(null)


def _retitle(argv: list[str]) -> None:
    """Show ``argv`` as this process's command line (/proc/PID/cmdline, ps): the command a fresh interpreter would have."""
    try:
        import setproctitle
    except ImportError:          # a dependency; without it ps shows the zygote's command line
        return
    setproctitle.setproctitle(" ".join(argv))


def _child(req: dict, close_fds) -> None:
    """In the forked child: become ``motioncue ARGV`` in its own session; never returns."""
    code = 1
    try:
        for fd in close_fds:
            os.close(fd)
        signal.set_wakeup_fd(-1)
        for sig in (signal.SIGCHLD, signal.SIGTERM, signal.SIGPIPE):
            signal.signal(sig, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        os.setsid()
        _redirect(req.get("out"))
        _retitle([sys.executable, "-m", "motioncue", *req["argv"]])      # before the environment changes
        os.environ.clear()
        os.environ.update(req["env"])
        sys.argv = ["motioncue", *req["argv"]]
        from motioncue.cli import main

        try:
            main.main(args=list(req["argv"]), prog_name="motioncue")
            code = 0
        except SystemExit as exc:
            if exc.code is None or isinstance(exc.code, int):
                code = exc.code or 0
            else:
                print(exc.code, file=sys.stderr)
        except KeyboardInterrupt:
            code = 130
    except BaseException:  # noqa: BLE001 - a child must end in os._exit, whatever happened
        import traceback

        traceback.print_exc()
    finally:
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except Exception:  # noqa: BLE001
                pass
        os._exit(code)


def _import_all() -> None:
    """What every rig needs: the CLI, every stage module, JSBSim, and numba's compiler set up (one cached kernel)."""
    import importlib

    try:
        import setproctitle

        setproctitle.getproctitle()           # set up while argv and environ are the interpreter's own
    except ImportError:
        pass
    import motioncue.cli  # noqa: F401 - the children run its commands
    from motioncue import _jit
    from motioncue.service.stages import STAGES

    for mod, _ in STAGES.values():
        importlib.import_module(f"motioncue.service.stages.{mod}")
    import motioncue.cueing.fdm  # noqa: F401 - JSBSim
    _jit.clip(0.0, -1.0, 1.0)                # numba's target, once per process (about 1 s)


def serve(argv: list[str]) -> int:
    """The zygote's main: import everything, then warm up for the rig of a ``warm`` request and fork on request."""
    reply = os.dup(1)                      # answers go here; a stray print goes to stderr instead
    os.dup2(2, 1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # the supervisor stops the zygote by closing its stdin
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_r, False)
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)

    def send(msg: dict) -> None:
        os.write(reply, (json.dumps(msg) + "\n").encode())

    t0 = time.perf_counter()
    try:
        _import_all()
    except Exception as exc:  # noqa: BLE001 - the children import what is missing themselves
        print(f"motioncue[zygote] import incomplete ({exc.__class__.__name__}: {exc})", file=sys.stderr, flush=True)
    send({"imported": round(time.perf_counter() - t0, 3)})
    buf = b""
    stdin = sys.stdin.fileno()
    while True:
        r, _, _ = select.select([stdin, wake_r], [], [], 1.0)
        if wake_r in r:
            while True:
                try:
                    if not os.read(wake_r, 512):
                        break
                except BlockingIOError:
                    break
        _reap(send)
        if stdin not in r:
            continue
        chunk = os.read(stdin, 1 << 16)
        if not chunk:
            return 0
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            try:
                req = json.loads(line)
                if "warm" in req:
                    w = dict(req["warm"])
                    _warm_request(w.get("platform"), w.get("config"), float(w.get("dt_s") or 1.0 / 120.0), send)
                    continue
                argv_, env = list(req["argv"]), dict(req["env"])
            except (ValueError, KeyError, TypeError) as exc:
                send({"error": f"malformed request: {exc}"})
                continue
            n = _threads()
            if n != 1:
                send({"error": f"the zygote has {n} threads: forking it is unsafe"})
                continue
            pid = os.fork()
            if pid == 0:
                _child({"argv": argv_, "env": env, "out": req.get("out")}, (reply, wake_r, wake_w, stdin))
            send({"pid": pid})


def _warm_request(platform, config, dt_s: float, send) -> None:
    t0 = time.perf_counter()
    try:
        _warm(platform, config, dt_s, send)
    except Exception as exc:  # noqa: BLE001 - a stage reports its own configuration errors properly
        print(f"motioncue[zygote] warm-up incomplete ({exc.__class__.__name__}: {exc}); "
              f"the stages compile what is missing themselves", file=sys.stderr, flush=True)
    send({"ready": round(time.perf_counter() - t0, 3)})


def _reap(send) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        send({"exit": pid, "code": os.waitstatus_to_exitcode(status)})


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

    def terminate(self) -> None:
        """SIGTERM."""
        self.send_signal(signal.SIGTERM)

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

    def __init__(self, env: dict, stderr=None):
        env = dict(env, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        env.setdefault("PYTHONUNBUFFERED", "1")      # the children's stdio are the zygote's: stage logs unbuffered
        self.proc = subprocess.Popen([sys.executable, "-m", "motioncue.service.zygote"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr,
                                     env=env, start_new_session=True)
        self.warmed_for: tuple | None = None
        self.imported_s: float | None = None
        self.ready_s: float | None = None
        self.cold = False               # it is compiling the kernels (a cold cache)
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

    def _write(self, msg: dict) -> bool:
        line = (json.dumps(msg) + "\n").encode()
        with self._lock:
            if self.proc.poll() is not None or self.proc.stdin is None:
                return False
            try:
                self.proc.stdin.write(line)
                self.proc.stdin.flush()
                return True
            except (BrokenPipeError, ValueError):
                return False

    def spawn(self, argv: list[str], env: dict, out=None) -> ForkedProcess:
        """Ask for ``motioncue ARGV`` in a child; returns at once (the fork happens once the zygote is warm)."""
        h = ForkedProcess()
        line = (json.dumps({"argv": list(argv), "env": dict(env), "out": None if out is None else str(out)})
                + "\n").encode()
        with self._lock:
            if self.proc.poll() is not None or self.proc.stdin is None:
                h._ended(255)
                return h
            self._waiting.append(h)
            try:
                self.proc.stdin.write(line)
                self.proc.stdin.flush()
            except (BrokenPipeError, ValueError):
                self._waiting.remove(h)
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
        with self._lock:          # the zygote is gone: nothing more will be forked or reported
            for h in self._waiting:
                h._ended(255)
            self._waiting.clear()
            orphans = list(self._children.items())
        for pid, h in orphans:    # its children stop as their parent changed; wait for them here
            threading.Thread(target=_await_orphan, args=(pid, h), daemon=True).start()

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
    if _EARLY is not None or os.environ.get("MOTIONCUE_ZYGOTE", "1") == "0" or flags & {"--help", "-h"}:
        return
    over_zenoh = cmd == "up" or (cmd == "fly" and ("--fast" not in flags or "zenoh" in flags))
    if over_zenoh:
        _EARLY = Zygote(dict(os.environ), stderr=subprocess.DEVNULL)


def adopt_early() -> Zygote | None:
    """The zygote :func:`start_early` started (still running), handed over once; else None."""
    global _EARLY
    z, _EARLY = _EARLY, None
    if z is not None and z.proc.poll() is not None:
        return None
    return z


if __name__ == "__main__":
    sys.exit(serve(sys.argv[1:]))
