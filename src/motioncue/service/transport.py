"""Zenoh plumbing in one place: session configs, keys, handlers.

Every session motioncue opens has multicast scouting and gossip DISABLED and, by
default, talks to ``tcp/127.0.0.1:7447`` only. Endpoints come from the JSON5 files in
``config/zenoh/`` or from ``--connect`` / ``--listen``. Nothing else in motioncue
imports zenoh except the nodes built on this module.
"""

from __future__ import annotations

import json
import queue
import socket
import threading
from dataclasses import dataclass
from pathlib import Path

from motioncue.errors import ConfigError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
# Batches in each link's REAL_TIME transmission queue (zenoh's default is 2). Leg commands are
# put at 1 kHz with CongestionControl.BLOCK and express (a batch each): with 2 batches, a put
# blocks the control loop whenever zenoh's sending thread (normal priority) has been off the
# CPU for two periods. Measured in the service: most loop bodies over 1 ms were spent in put.
RT_QUEUE_BATCHES = 16


@dataclass(frozen=True)
class Keys:
    """The key expressions of one rig (``motioncue/{rig}/...``)."""

    rig: str = "sim"

    def __post_init__(self):
        if not self.rig or any(c in self.rig for c in "/*$#?"):
            raise ConfigError(f"rig name {self.rig!r} must be a non-empty key chunk without / * $ # ?")

    def key(self, suffix: str) -> str:
        """The full key ``motioncue/{rig}/{suffix}``."""
        return f"motioncue/{self.rig}/{suffix}"

    @property
    def aircraft_state(self) -> str:
        """``motioncue/{rig}/aircraft/state`` (fdm -> washout)."""
        return self.key("aircraft/state")

    @property
    def aircraft_effect_inputs(self) -> str:
        """``motioncue/{rig}/aircraft/effect_inputs`` (fdm -> washout, when a run has motion effects)."""
        return self.key("aircraft/effect_inputs")

    @property
    def pose_target(self) -> str:
        """``motioncue/{rig}/platform/pose_target`` (washout -> kinematics)."""
        return self.key("platform/pose_target")

    @property
    def legs_target(self) -> str:
        """``motioncue/{rig}/legs/target`` (kinematics -> controller)."""
        return self.key("legs/target")

    @property
    def legs_command(self) -> str:
        """``motioncue/{rig}/legs/command`` (controller -> plant or hardware)."""
        return self.key("legs/command")

    @property
    def legs_measured(self) -> str:
        """``motioncue/{rig}/legs/measured`` (plant or hardware -> controller)."""
        return self.key("legs/measured")

    @property
    def estop(self) -> str:
        """``motioncue/{rig}/estop``."""
        return self.key("estop")

    @property
    def config_washout(self) -> str:
        """``motioncue/{rig}/config/washout`` (live retuning: a YAML document)."""
        return self.key("config/washout")

    @property
    def config_washout_status(self) -> str:
        """``motioncue/{rig}/config/washout/status`` (the washout stage's answer, JSON)."""
        return self.key("config/washout/status")

    @property
    def config_effects(self) -> str:
        """``motioncue/{rig}/config/effects`` (live retuning of the motion effects: a YAML document)."""
        return self.key("config/effects")

    @property
    def config_effects_status(self) -> str:
        """``motioncue/{rig}/config/effects/status`` (the washout stage's answer to an effects update, JSON)."""
        return self.key("config/effects/status")

    @property
    def sync_period(self) -> str:
        """Lockstep only: the controller's 'FDM period done' marker for the FDM."""
        return self.key("sync/period_done")

    def health(self, stage: str = "*") -> str:
        """``motioncue/{rig}/health/{stage}`` (liveliness tokens; ``*`` for all)."""
        return self.key(f"health/{stage}")

    def resolve(self, key: str) -> str:
        """Accept a full key or a suffix like ``legs/command``."""
        return key if key.startswith("motioncue/") else self.key(key)


def session_config(mode: str | None = "client", connect: list[str] | None = None, listen: list[str] | None = None,
                   config_file: str | Path | None = None, user: str | None = None, password: str | None = None,
                   credentials_file: str | Path | None = None, acl: dict | None = None):
    """A zenoh Config with multicast scouting and gossip forced off.

    Without ``config_file``: ``mode`` with the loopback defaults (a router listens on
    ``tcp/127.0.0.1:7447``, clients connect to it). With it: the file's settings, and
    ``mode`` / ``connect`` / ``listen`` override the file when given.
    """
    import zenoh

    if config_file is not None:
        try:
            conf = zenoh.Config.from_file(str(config_file))
        except Exception as exc:  # noqa: BLE001 - zenoh raises its own error type
            raise ConfigError(f"cannot read zenoh config {config_file}: {exc}") from None
    else:
        conf = zenoh.Config()
        mode = mode or "client"
        if mode == "router" and listen is None:
            listen = [DEFAULT_ENDPOINT]
        if mode != "router" and connect is None:
            connect = [DEFAULT_ENDPOINT]
        if mode != "router" and listen is None:
            listen = []
        conf.insert_json5("transport/link/tx/queue/size/real_time", str(RT_QUEUE_BATCHES))
    if mode is not None:
        conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    if connect is not None:
        conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if credentials_file is not None:
        conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(credentials_file)))
    if acl is not None:
        conf.insert_json5("access_control", json.dumps(acl))
    return conf


def open_session(mode: str = "client", connect: list[str] | None = None, listen: list[str] | None = None,
                 config_file: str | Path | None = None, **auth):
    """Open a session (``auth``: user, password, credentials_file, acl; see :func:`session_config`)."""
    import zenoh

    return zenoh.open(session_config(mode, connect, listen, config_file, **auth))


def endpoint_hostport(endpoint: str) -> tuple[str, int]:
    """``tcp/127.0.0.1:7447`` -> ("127.0.0.1", 7447); ``tcp/[::1]:7447`` -> ("::1", 7447)."""
    if not endpoint.startswith("tcp/"):
        raise ConfigError(f"endpoint {endpoint!r}: only tcp/HOST:PORT endpoints are supported here")
    rest = endpoint[4:]
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    try:
        return host, int(port)
    except ValueError:
        raise ConfigError(f"endpoint {endpoint!r}: bad port") from None


def reachable(endpoint: str, timeout_s: float = 0.3) -> bool:
    """Is something listening at this tcp endpoint?"""
    host, port = endpoint_hostport(endpoint)
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.settimeout(timeout_s)
        try:
            s.connect((host, port))
            return True
        except OSError:
            return False


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (tests and supervised runs)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Latest:
    """Latest-value slot filled by a zenoh callback (what a control loop wants)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._value: bytes | None = None
        self._count = 0

    def __call__(self, sample) -> None:
        b = sample.payload.to_bytes()
        with self._lock:
            self._value = b
            self._count += 1

    def take(self) -> bytes | None:
        """The newest payload since the last take, or None."""
        with self._lock:
            v, self._value = self._value, None
            return v

    @property
    def count(self) -> int:
        """Samples received so far."""
        return self._count


class Ring:
    """Latest-value input polled from the main loop: a zenoh RingChannel(1), no Python callback.

    Pass ``ring.handler()`` to declare_subscriber and keep the subscriber in ``ring.sub``;
    ``take()`` returns the newest payload since the last take, or None (no GIL contention
    with a callback thread: what a 1 kHz loop wants).
    """

    def __init__(self):
        self.sub = None

    @staticmethod
    def handler():
        """A zenoh RingChannel(1) handler: the subscriber keeps only the newest sample."""
        import zenoh

        return zenoh.handlers.RingChannel(1)

    def take(self) -> bytes | None:
        """The newest sample's payload since the last take, or None."""
        s = self.sub.try_recv()
        return None if s is None else s.payload.to_bytes()


class Queue:
    """Every sample, in order, held in zenoh's own FIFO channel (no Python callback thread).

    For recorders that drain periodically from their main loop: cheaper than :class:`Fifo`
    under load. The capacity is large because a full FifoChannel blocks zenoh's network thread.
    """

    def __init__(self, capacity: int = 1 << 20):
        self.capacity = capacity
        self.sub = None

    def handler(self):
        """A zenoh FIFO channel handler."""
        import zenoh

        return zenoh.handlers.FifoChannel(self.capacity)

    def drain(self) -> list[bytes]:
        """Every payload received since the last drain, in order."""
        out = []
        while True:
            s = self.sub.try_recv()
            if s is None:
                return out
            out.append(s.payload.to_bytes())


class Fifo:
    """Every sample, in order, with a timed get (lockstep stages and recorders)."""

    def __init__(self, maxsize: int = 0):
        self.q: queue.Queue = queue.Queue(maxsize)

    def __call__(self, sample) -> None:
        try:
            self.q.put_nowait(sample.payload.to_bytes())
        except queue.Full:
            pass

    def get(self, timeout_s: float) -> bytes | None:
        """The next payload, waiting up to ``timeout_s`` (s); None on timeout."""
        try:
            return self.q.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def drain(self) -> list[bytes]:
        """Every payload received so far, in order, without waiting."""
        out = []
        while True:
            try:
                out.append(self.q.get_nowait())
            except queue.Empty:
                return out
