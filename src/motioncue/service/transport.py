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

from motioncue.errors import ConfigError, MotioncueError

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
    def aircraft_forecast(self) -> str:
        """``motioncue/{rig}/aircraft/forecast`` (fdm -> washout, when the washout looks ahead: an MPC with
        ``predictor.kind: lookahead``)."""
        return self.key("aircraft/forecast")

    @property
    def aircraft_effect_inputs(self) -> str:
        """``motioncue/{rig}/aircraft/effect_inputs`` (fdm -> washout, when a run has motion effects)."""
        return self.key("aircraft/effect_inputs")

    @property
    def source_status(self) -> str:
        """``motioncue/{rig}/source/status`` (fdm, a live source: JSON counters once a second)."""
        return self.key("source/status")

    @property
    def controller_status(self) -> str:
        """``motioncue/{rig}/controller/status`` (controller: JSON pacing counters once a second)."""
        return self.key("controller/status")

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


class SessionError(MotioncueError):
    """A zenoh session could not be opened; the message says why (no router, login refused, ...)."""


def _endpoints(conf, what: str, mode: str | None) -> list[str]:
    """The ``connect`` or ``listen`` endpoints of a zenoh Config (per-mode defaults resolved)."""
    try:
        v = json.loads(conf.get_json(f"{what}/endpoints"))
    except Exception:  # noqa: BLE001 - not set, or zenoh's own error type
        return []
    if isinstance(v, dict):
        v = v.get(mode or "client", [])
    return [str(e) for e in v] if isinstance(v, list) else []


LOGIN_HINT = "--user and --password-file, or MOTIONCUE_ZENOH_USER and MOTIONCUE_ZENOH_PASSWORD"


def explain_open_failure(mode: str | None, endpoints: list[str], user: str | None, exc: Exception | str) -> str:
    """Why opening a session failed, in words an operator can act on.

    Zenoh reports an unreachable router, a refused login and a router that wants no login
    alike ("Unable to connect to any of ..."); a TCP probe of each endpoint tells the first
    apart from the others.

    Parameters
    ----------
    mode : str or None
        The session's mode ("client", "peer", "router").
    endpoints : list of str
        The endpoints it connected to (client) or listened on (router).
    user : str or None
        The login it offered (None: none).
    exc : Exception or str
        Zenoh's error.
    """
    zmsg = str(exc).split("  at ")[0].strip()
    if mode == "router":
        return f"cannot open a zenoh {mode} session on {endpoints or 'the default endpoints'}: {zmsg}"
    probed, up = [], []
    for ep in endpoints:
        try:
            ok = reachable(ep)
        except ConfigError:
            continue                    # not a tcp endpoint: cannot probe it
        probed.append(ep)
        if ok:
            up.append(ep)
    shown = ", ".join(endpoints) or DEFAULT_ENDPOINT
    if probed and not up and len(probed) == len(endpoints):
        return (f"no zenoh router reachable at {shown} (nothing listens there): start one "
                f"(`motioncue router`, or `motioncue up`) or give the right --connect endpoint")
    if up:
        if user is not None:
            return (f"the zenoh router at {', '.join(up)} refused the login of user {user!r}: wrong user or "
                    f"password (or the router is not secured: an unsecured router refuses every login)")
        return (f"the zenoh router at {', '.join(up)} refused a session without login: it is secured; "
                f"give {LOGIN_HINT}")
    return f"cannot open a zenoh session to {shown}: {zmsg}"


def open_session(mode: str = "client", connect: list[str] | None = None, listen: list[str] | None = None,
                 config_file: str | Path | None = None, **auth):
    """Open a session (``auth``: user, password, credentials_file, acl; see :func:`session_config`).

    Raises
    ------
    SessionError
        When zenoh cannot open it, saying whether no router is reachable, the router refused
        the login (or wants one), or a listening endpoint is taken.
    """
    import zenoh

    conf = session_config(mode, connect, listen, config_file, **auth)
    try:
        return zenoh.open(conf)
    except Exception as exc:  # noqa: BLE001 - zenoh raises its own ZError
        eff_mode = json.loads(conf.get_json("mode")) if mode is None else mode
        which = "listen" if eff_mode == "router" else "connect"
        raise SessionError(explain_open_failure(eff_mode, _endpoints(conf, which, eff_mode), auth.get("user"),
                                                exc)) from None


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


def listening_endpoints(pid: int | str = "self") -> list[str]:
    """The TCP endpoints a process really listens on (Linux: its sockets in /proc), e.g. a router's.

    Returns ``tcp/HOST:PORT`` strings (IPv6 in brackets), sorted; empty where /proc cannot be read.
    """
    import ipaddress
    import os

    base = Path(f"/proc/{pid}")
    inodes = set()
    try:
        for fd in os.listdir(base / "fd"):
            try:
                link = os.readlink(base / "fd" / fd)
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    except OSError:
        return []
    out = set()
    for table, v6 in (("tcp", False), ("tcp6", True)):
        try:
            lines = (base / "net" / table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) < 10 or f[3] != "0A" or f[9] not in inodes:       # 0A: LISTEN
                continue
            addr, port = f[1].split(":")
            raw = bytes.fromhex(addr)
            if v6:      # four little-endian 32-bit words
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                host = f"[{ipaddress.IPv6Address(raw)}]"
            else:
                host = str(ipaddress.IPv4Address(raw[::-1]))
            out.add(f"tcp/{host}:{int(port, 16)}")
    return sorted(out)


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
