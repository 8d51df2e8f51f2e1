"""Where the aircraft's motion comes from: a source spec -> the transport-free source core.

| spec | kind |
| --- | --- |
| ``jsbsim:SCENARIO`` (or a bare scenario name) | the scripted JSBSim flight (:mod:`motioncue.cueing.fdm`) |
| ``flightgear[:udp://HOST:PORT]`` | FlightGear's native FDM packet, v24 (:mod:`.fgnetfdm`); default 127.0.0.1:5500 |
| ``xplane[:udp://HOST:PORT]`` | X-Plane's UDP output, DATA rows or RREF (:mod:`.xplane`); default 127.0.0.1:49001 |
| ``replay:FILE`` | recorded aircraft motion, a log.csv or washout input CSV, or an MCAP recording (``replay:X.mcap?rig=R``; :mod:`.replay`) |
| ``zenoh`` | an external process publishes ``motioncue/{rig}/aircraft/state`` itself |

Options follow a ``?``: ``flightgear:udp://127.0.0.1:5500?silence_timeout_s=0.3&allow=127.0.0.1``
(every key of :class:`~.live.LiveConfig`; X-Plane also ``format=data|rref``, ``version=11|12``
for DATA rows, ``xplane=HOST:PORT`` where X-Plane listens for RREF requests, ``rref_hz``).
Errors name the spec and the key.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field
from urllib.parse import parse_qsl

from pydantic import ValidationError

from motioncue.cueing.sources.live import LiveConfig, LiveSource
from motioncue.errors import ConfigError, port_number

#: kind -> (spec form, what it is, default endpoint)
KINDS = {
    "jsbsim": ("jsbsim:SCENARIO", "a scripted JSBSim scenario (the default; a bare name means this)", None),
    "flightgear": ("flightgear:udp://HOST:PORT", "FlightGear's native FDM packet (FGNetFDM v24, 408 bytes, "
                   "big-endian): fgfs --native-fdm=socket,out,60,127.0.0.1,5500,udp, or JSBSim's FLIGHTGEAR "
                   "output", ("127.0.0.1", 5500)),
    "xplane": ("xplane:udp://HOST:PORT", "X-Plane 11/12 UDP output: DATA rows 4, 16, 17 (format=data, "
               "version=11|12) or RREF subscriptions (format=rref)", ("127.0.0.1", 49001)),
    "replay": ("replay:FILE", "recorded aircraft motion (fly's log.csv, the washout command's input CSV, or an "
               "MCAP recording's aircraft/state: replay:FILE.mcap[?rig=R]), paced in real time or --fast", None),
    "zenoh": ("zenoh", "an external process publishes motioncue/{rig}/aircraft/state (docs/wire-format.md; "
              "examples/aircraft_state_publisher.py)", None),
}
LIVE_KINDS = ("flightgear", "xplane", "zenoh")
_XP_KEYS = {"format": ("data", "rref"), "version": ("11", "12")}


@dataclass(frozen=True)
class SourceSpec:
    """A parsed ``--source`` value."""

    kind: str
    text: str
    target: str | None = None          # jsbsim: scenario; replay: file
    host: str = "127.0.0.1"
    port: int = 0
    live: LiveConfig = field(default_factory=LiveConfig)
    xplane: dict = field(default_factory=dict)
    rig: str | None = None             # replay of an .mcap recording: whose aircraft/state (None: the first)

    @property
    def is_live(self) -> bool:
        """A running simulator or publisher (not known in advance)."""
        return self.kind in LIVE_KINDS

    @property
    def loopback(self) -> bool:
        """Whether it binds a loopback address only."""
        if self.host in ("localhost",):
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


def _options(spec: str, query: str, kind: str) -> tuple[LiveConfig, dict]:
    live: dict = {}
    xp: dict = {}
    names = set(LiveConfig.model_fields)
    for k, v in parse_qsl(query, keep_blank_values=True, strict_parsing=False):
        if kind == "xplane" and k in (*_XP_KEYS, "xplane", "rref_hz"):
            if k in _XP_KEYS and v not in _XP_KEYS[k]:
                raise ConfigError(f"source {spec!r}: {k}={v!r} is not one of {', '.join(_XP_KEYS[k])}")
            xp[k] = v
        elif k in names:
            if k == "allow":
                live[k] = tuple(a for a in v.split(",") if a)
            elif v.lower() in ("none", "null", ""):
                live[k] = None
            else:
                try:
                    live[k] = float(v)
                except ValueError:
                    raise ConfigError(f"source {spec!r}: {k}={v!r} is not a number") from None
        else:
            extra = ", format, version, xplane, rref_hz" if kind == "xplane" else ""
            raise ConfigError(f"source {spec!r}: unknown option {k!r} (known: {', '.join(sorted(names))}{extra})")
    try:
        return LiveConfig(**live), xp
    except ValidationError as exc:
        e = exc.errors()[0]
        raise ConfigError(f"source {spec!r}: {'.'.join(map(str, e['loc']))}: {e['msg']}") from None


def _endpoint(spec: str, rest: str, default: tuple[str, int]) -> tuple[str, int]:
    if not rest:
        return default
    if not rest.startswith("udp://"):
        raise ConfigError(f"source {spec!r}: expected udp://HOST:PORT after the kind")
    hp = rest[len("udp://"):]
    host, sep, port = hp.rpartition(":")
    if not sep:
        host, port = hp, str(default[1])
    host = host.strip("[]") or default[0]
    return host, port_number(port, f"source {spec!r}")


def parse_source(spec: str | None) -> SourceSpec:
    """Parse a ``--source`` value (None: the default scenario); ConfigError names what is wrong."""
    if spec is None or spec == "":
        return SourceSpec("jsbsim", "jsbsim:", None)
    text = str(spec)
    head = text.split("?", 1)[0]
    if head in KINDS:                            # a bare kind with options: flightgear?allow=...
        text = text.replace("?", ":?", 1) if "?" in text else text
    kind, sep, rest = text.partition(":")
    text = str(spec)
    if kind not in KINDS:
        if not sep or len(kind) == 1:            # a bare scenario name (or a Windows drive letter)
            return SourceSpec("jsbsim", f"jsbsim:{text}", text)
        raise ConfigError(f"source {text!r}: unknown kind {kind!r} (known: {', '.join(KINDS)}; motioncue sources)")
    rest, _, query = rest.partition("?")
    if kind == "replay" and query and rest.lower().endswith(".mcap"):
        return SourceSpec(kind, text, rest, rig=_replay_rig(text, query))
    if kind in ("jsbsim", "replay"):
        if query:
            raise ConfigError(f"source {text!r}: {kind} takes no options"
                              + (" (an .mcap recording takes rig=NAME)" if kind == "replay" else ""))
        if kind == "replay" and not rest:
            raise ConfigError(f"source {text!r}: replay needs a file (replay:out/c172_takeoff/log.csv)")
        return SourceSpec(kind, text, rest or None)
    if kind == "zenoh":
        if rest:
            raise ConfigError(f"source {text!r}: zenoh takes no address (the stages' router is used)")
        live, _ = _options(text, query, kind)
        return SourceSpec(kind, text, live=live)
    host, port = _endpoint(text, rest, KINDS[kind][2])
    live, xp = _options(text, query, kind)
    return SourceSpec(kind, text, None, host, port, live, xp)


def _replay_rig(spec: str, query: str) -> str:
    """The ``rig=NAME`` option of a replay of an .mcap recording (the only option it takes)."""
    opts = parse_qsl(query, keep_blank_values=True)
    bad = [k for k, _ in opts if k != "rig"]
    if bad:
        raise ConfigError(f"source {spec!r}: unknown option {bad[0]!r} (an .mcap replay takes rig=NAME)")
    rig = opts[-1][1]
    if not rig or any(c in rig for c in "/*$#?"):
        raise ConfigError(f"source {spec!r}: rig={rig!r} must be a non-empty key chunk without / * $ # ?")
    return rig


def make_replay(spec: SourceSpec, dt_s: float | None = None):
    """The :class:`~.replay.ReplaySource` of a ``replay:`` spec (its file; an .mcap recording's rig)."""
    from motioncue.cueing.sources.replay import ReplaySource

    return ReplaySource(spec.target, rig=spec.rig) if dt_s is None else ReplaySource(spec.target, dt_s, spec.rig)


def make_live(spec: SourceSpec, name: str | None = None) -> LiveSource:
    """The live core of a UDP source spec (FlightGear or X-Plane)."""
    if spec.kind == "flightgear":
        from motioncue.cueing.sources.fgnetfdm import decode_into
        return LiveSource(decode_into, spec.live, name or "flightgear")
    if spec.kind == "xplane":
        from motioncue.cueing.sources import xplane

        if spec.xplane.get("format", "data") == "rref":
            return LiveSource(xplane.RrefDecoder().decode_into, spec.live, name or "xplane")
        version = int(spec.xplane.get("version", "12"))
        return LiveSource(lambda b, o: xplane.decode_data_into(b, o, version), spec.live, name or "xplane")
    raise ConfigError(f"source {spec.text!r}: {spec.kind} has no UDP decoder")
