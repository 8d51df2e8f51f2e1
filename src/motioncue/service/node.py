"""Zenoh nodes: each stage's transport-free core behind a thin shell.

A node decodes, steps its core, encodes, publishes; malformed samples are dropped and
counted; SIGINT/SIGTERM close the session cleanly. Every node declares a liveliness
token ``motioncue/{rig}/health/{stage}`` once its subscribers and publishers are in place.

Two timing modes:
- real time (default): the FDM paces on the wall clock, the controller runs its own
  1 kHz clock on the LATEST leg target and measurement;
- lockstep (``--lockstep``): every sample is processed in order and the FDM waits for
  the controller to finish each FDM period, so the run is deterministic and equals the
  in-process pipeline (tests/test_zenoh.py).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from dataclasses import dataclass, field, fields



from motioncue.service import wire
from motioncue.cueing.fdm import FDM_DT_S
from motioncue.errors import MotioncueError
from motioncue.service.rt import STAGE_PRIORITY, process_realtime
from motioncue.service.transport import Keys, open_session
from motioncue.service.zygote import STOP_SIGNALS

def _zenoh():
    import zenoh

    return zenoh


def log(stage: str, msg: str) -> None:
    """One log line of a stage on stderr: ``motioncue[stage] msg``."""
    print(f"motioncue[{stage}] {msg}", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class StageOptions:
    """What every stage takes from ``motioncue stage`` (each stage's ``Options`` adds its own).

    Parameters
    ----------
    config : str, optional
        Controller YAML (design, limits, ``safety:``); default config/controller.yaml.
    platform : str, optional
        Platform profile: a name, a profile folder, or a geometry YAML (the paper's profile with
        that geometry); default the paper's profile.
    dt_s : float
        The FDM step (s).
    realtime : bool
        Raise the process's zenoh and main threads to SCHED_FIFO once set up.
    exit_with_parent : bool
        Stop (cleanly) when the parent process (the supervisor) dies.
    """

    config: str | None = None
    platform: str | None = None
    dt_s: float = FDM_DT_S
    realtime: bool = False
    exit_with_parent: bool = False

    @classmethod
    def from_flags(cls, **flags):
        """The options of this stage from ``motioncue stage``'s flags (flags of other stages are ignored)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in flags.items() if k in names})


@dataclass
class NodeArgs:
    """How a stage joins zenoh, and its typed options.

    Parameters
    ----------
    rig : str
        Rig name in the keys ``motioncue/{rig}/...``.
    connect : list of str, optional
        Router endpoints (default tcp/127.0.0.1:7447).
    config_file : str, optional
        A zenoh JSON5 config.
    lockstep : bool
        Process every sample in order (deterministic batch runs).
    options : StageOptions
        The stage's options (its ``Options`` class).
    user, password : str, optional
        Credentials for a secured router.
    """

    rig: str = "sim"
    connect: list[str] | None = None
    config_file: str | None = None
    lockstep: bool = False
    options: StageOptions = field(default_factory=StageOptions)
    user: str | None = None
    password: str | None = None


class Node:
    """The thin shell around a stage's transport-free core: session, decode, step, encode, publish.

    Subclasses implement :meth:`loop` and name their options class ``Options``.
    """

    name = "node"
    Options = StageOptions

    def __init__(self, args: NodeArgs):
        self.args = args
        self.opts = args.options
        self.keys = Keys(args.rig)
        self.stop = threading.Event()
        self.malformed: dict[str, int] = {}
        self.errors: dict[str, int] = {}       # samples whose handling raised (see on_each)
        self.lock = threading.Lock()            # the stage's core: zenoh callbacks vs main thread
        self.session = None
        self._token = None
        self._seq = 0

    # ---------------------------------------------------------------- plumbing
    def _install_signals(self) -> None:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                signal.signal(sig, lambda *_: self.stop.set())
            # a stage forked by the zygote starts with these blocked (motioncue.zygote_process): one sent
            # before this point is pending, and is delivered to the handler now: the stop is not lost
            signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
        if self.opts.exit_with_parent:
            import os

            ppid = os.getppid()

            def watch():
                while not self.stop.wait(0.5):
                    if os.getppid() != ppid:       # the supervisor died: stop like on SIGINT
                        log(self.name, "supervisor gone: stopping")
                        self.stop.set()

            threading.Thread(target=watch, daemon=True, name="parent-watch").start()

    def publisher(self, key: str, express: bool = True, realtime: bool = True, drop: bool = False):
        """A publisher on ``key``: BLOCK congestion control (DROP with ``drop``: a report that must never
        hold up its caller), REAL_TIME priority unless ``realtime`` is False."""
        z = _zenoh()
        cc = z.CongestionControl.DROP if drop else z.CongestionControl.BLOCK
        return self.session.declare_publisher(key, congestion_control=cc,
                                              priority=z.Priority.REAL_TIME if realtime else z.Priority.DATA,
                                              express=express)

    def subscribe(self, key: str, handler):
        """A subscriber on ``key`` calling ``handler(sample)`` (or a channel handler)."""
        return self.session.declare_subscriber(key, handler)

    def on_each(self, key: str, expect: wire.MsgType, fn):
        """Subscribe to ``key`` and run ``fn(header, msg)`` for every well-formed sample.

        ``fn`` runs on zenoh's receiving thread, under ``self.lock``, as the sample arrives:
        no hand-off to a main thread through a queue (a context switch and a GIL transfer
        per sample saved). Zenoh delivers one subscriber's samples in order, one at a time.
        Malformed samples are dropped and counted; an error in ``fn`` is logged and counted
        and the stage keeps running (the controller fades to neutral when targets go stale).
        """
        def cb(sample):
            try:
                d = self.decode(key, sample.payload.to_bytes(), expect)
                if d is None or self.stop.is_set():
                    return
                with self.lock:
                    fn(*d)
            except Exception as exc:  # noqa: BLE001 - a running stage never dies of one sample
                n = self.errors.get(key, 0) + 1
                self.errors[key] = n
                if n <= 3 or n % 1000 == 0:
                    log(self.name, f"error #{n} handling a sample on {key}: {exc.__class__.__name__}: {exc}")

        return self.session.declare_subscriber(key, cb)

    def wait_matching(self, pubs, timeout_s: float = 20.0) -> bool:
        """Wait until every publisher in ``pubs`` has a matching subscriber (True), the stop flag or ``timeout_s``."""
        t0 = time.monotonic()
        while not self.stop.is_set() and time.monotonic() - t0 < timeout_s:
            if all(p.matching_status.matching for p in pubs):
                return True
            time.sleep(0.01)
        return False

    def design_and_platform(self):
        """The controller design and platform this stage's --config / --platform name."""
        from motioncue.rig import load_rig

        rig = load_rig(self.opts.config, self.opts.platform)
        self.rig = rig
        return rig.design, rig.platform

    def announce(self) -> None:
        """Declare this stage alive; first (once set up) raise its threads to real-time priority."""
        if self.opts.realtime:
            log(self.name, f"threads: {process_realtime(STAGE_PRIORITY[self.name])}")
        self._token = self.session.liveliness().declare_token(self.keys.health(self.name))
        log(self.name, f"up: declared {self.keys.health(self.name)}")

    def next_seq(self) -> int:
        """The next sequence number of this stage's publications (from 1)."""
        self._seq += 1
        return self._seq

    def decode(self, key: str, buf: bytes | None, expect: wire.MsgType):
        """Decode a sample on ``key`` expected to be ``expect``: (header, message), or None (counted) when malformed."""
        if buf is None:
            return None
        try:
            return wire.decode(buf, expect)
        except wire.WireError as exc:
            n = self.malformed.get(key, 0) + 1
            self.malformed[key] = n
            if n <= 3 or n % 1000 == 0:
                log(self.name, f"dropped malformed sample #{n} on {key}: {exc}")
            return None

    def run(self) -> int:
        """Open the session, run :meth:`loop`, close everything; the process exit code."""
        self._install_signals()
        try:
            auth = {"user": self.args.user, "password": self.args.password} if self.args.user else {}
            self.session = open_session("client", self.args.connect, None, self.args.config_file, **auth)
        except Exception as exc:  # noqa: BLE001 - zenoh errors are not MotioncueErrors
            log(self.name, f"cannot open a zenoh session: {exc}")
            return 3
        rc = 0
        try:
            rc = self.loop() or 0
        except MotioncueError as exc:
            log(self.name, f"error: {exc}")
            rc = 2
        finally:
            try:
                if self._token is not None:
                    self._token.undeclare()
            finally:
                self.session.close()
        if self.malformed:
            log(self.name, f"malformed samples dropped: {self.malformed}")
        if self.errors:
            log(self.name, f"samples whose handling failed: {self.errors}")
        return rc

    def loop(self) -> int:  # pragma: no cover - overridden
        """The stage's work until stopped; returns the exit code (overridden by every stage)."""
        raise NotImplementedError
