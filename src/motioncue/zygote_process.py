"""The zygote process (``python -m motioncue.zygote``): imports every stage, compiles, then forks them.

What it is for, and its protocol: :mod:`motioncue.service.zygote` (the supervisor's side).
An entry point like ``motioncue.__main__``, but of the service only: its children run
``motioncue stage`` through the stage command of :mod:`motioncue.service.stages.command` (the
one the CLI registers), never the CLI itself (tests/test_layering.py); nothing imports it.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import threading
import time

from motioncue.service.zygote import STOP_SIGNALS

#: the stage modules warmed, in the order the supervisor starts them
WARM_STAGES = ("plant", "controller", "kinematics", "washout", "fdm")
#: with a cold numba cache (a fresh install) the stages compile in two processes at once, in
#: groups of about equal compile time (measured on the full-size rig, each stage alone on a cold
#: cache, session 18's VM: controller 5.9 s, washout 2.1; kinematics 5.1, plant 3.7, fdm 0.1), and
#: the zygote then loads what they cached
COLD_GROUPS = (("controller", "washout"), ("plant", "kinematics", "fdm"))
#: the modules whose compiled kernels the stages run (their cache decides cold or warm)
KERNEL_MODULES = ("motioncue._jit", "motioncue.control._kernels", "motioncue.cueing._kernels",
                  "motioncue.stewart._kernels", "motioncue.stewart._plant_kernels")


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
            if index is None:
                continue                          # not a kernel
            try:
                ok = bool(index())                # {} when absent or stale (the source changed)
            except Exception:  # noqa: BLE001 - an unreadable cache is a cold one
                ok = False
            have, missing = have + ok, missing + (not ok)
    return missing > have


def _warm_stages(rig, names, dt_s: float) -> None:
    from motioncue.service.stages import stage_module

    for name in names:
        stage_module(name).warm(rig, dt_s)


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


class _RigRefused(Exception):
    """The rig did not load: the supervisor was told (``rig_error``) and reports it itself."""


def _load_rig(platform: str | None, config: str | None, send):
    """The rig the stages will run, checked as ``up`` checks it; its facts or its error sent as soon as known."""
    from motioncue.rig import rig_facts
    from motioncue.service.rt import checked_rig

    try:
        rig = checked_rig(config, platform, keep=True)     # the children take this one (rig.load_rig)
    except Exception as exc:  # noqa: BLE001 - reported whole to the supervisor, which raises it
        send({"rig_error": {"type": exc.__class__.__name__, "message": str(exc)}})
        raise _RigRefused from exc
    send({"rig": rig_facts(rig)})
    return rig


def _warm(platform: str | None, config: str | None, dt_s: float, send) -> None:
    """Compile every stage's kernels on the rig the stages will load (every module imported)."""
    rig = _load_rig(platform, config, send)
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
        if fd not in (null, 0, 1, 2):
            os.close(fd)
    if null > 2:
        os.close(null)


def _retitle(argv: list[str]) -> None:
    """Show ``argv`` as this process's command line (/proc/PID/cmdline, ps): the command a fresh interpreter would have."""
    try:
        import setproctitle
    except ImportError:          # a dependency; without it ps shows the zygote's command line
        return
    setproctitle.setproctitle(" ".join(argv))


def _child(req: dict, close_fds) -> None:
    """In the forked child: become ``motioncue stage ...`` (ARGV) in its own session; never returns."""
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
        from motioncue.service.stages.command import run_argv

        try:
            run_argv(list(req["argv"]))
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
    """What every rig needs: the stage command, every stage module, JSBSim, and numba's compiler set up (one cached kernel)."""
    try:
        import setproctitle

        setproctitle.getproctitle()           # set up while argv and environ are the interpreter's own
    except ImportError:
        pass
    import motioncue.service.stages.command  # noqa: F401 - the children run it
    from motioncue import _jit
    from motioncue.service.stages import STAGES, stage_module

    for name in STAGES:
        stage_module(name)
    import motioncue.cueing.sources  # noqa: F401 - what run_stage checks a stage's flags with
    import motioncue.cueing.washout  # noqa: F401
    import motioncue.service.security  # noqa: F401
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
        try:
            os.write(reply, (json.dumps(msg) + "\n").encode())
        except BrokenPipeError:            # the supervisor is gone (e.g. fly refused its arguments): end quietly
            raise SystemExit(0) from None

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
            if argv_[:1] != ["stage"]:
                send({"error": f"the zygote forks stages only (motioncue stage NAME ...), not {' '.join(argv_)!r}"})
                continue
            n = _threads()
            if n != 1:
                send({"error": f"the zygote has {n} threads: forking it is unsafe"})
                continue
            # the child starts with SIGINT/SIGTERM blocked until its stage handles them (Node): a stop sent as
            # soon as the supervisor learns the pid would otherwise meet this process's SIG_IGN and be lost
            signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
            pid = os.fork()
            if pid == 0:
                _child({"argv": argv_, "env": env, "out": req.get("out")}, (reply, wake_r, wake_w))   # stdin: /dev/null
            signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
            send({"pid": pid})


def _warm_request(platform, config, dt_s: float, send) -> None:
    t0 = time.perf_counter()
    try:
        _warm(platform, config, dt_s, send)
    except _RigRefused:
        pass                                     # the supervisor says why (and refuses to start the stages)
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


if __name__ == "__main__":
    sys.exit(serve(sys.argv[1:]))
