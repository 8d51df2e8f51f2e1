"""Every key of a rig into an MCAP recording: the zenoh side of ``motioncue record`` and ``--record``.

:class:`KeyTap` subscribes to ``motioncue/{rig}/**`` into zenoh's own FIFO channel (no Python
callback on zenoh's network thread, so a busy recorder never holds up the router's delivery to
the stages) and a thread stamps each sample's receive time as it takes it from there (within a
millisecond or so, more when the process is busy); the stages' liveliness tokens come through a
callback (rare). :meth:`KeyTap.drain`, called from the owner's loop, turns each sample into a
message with :func:`sample_message` and hands it to a
:class:`~motioncue.flight.recording.McapRecordingWriter` (the file format lives there, free of
any transport). docs/recordings.md.
"""

from __future__ import annotations

import collections
import json
import math
import threading
import time
from enum import IntEnum

import numpy as np

from motioncue.flight.recording import McapRecordingWriter
from motioncue.service import wire
from motioncue.service.transport import Keys

#: the wire's message types -> the recording's message kinds
WIRE_KINDS = {
    wire.MsgType.AIRCRAFT_STATE: "aircraft_state",
    wire.MsgType.POSE_TARGET: "pose_target",
    wire.MsgType.LEGS_TARGET: "legs_target",
    wire.MsgType.LEGS_COMMAND: "legs_command",
    wire.MsgType.LEGS_MEASURED: "legs_measured",
    wire.MsgType.ESTOP: "estop",
    wire.MsgType.EFFECT_INPUTS: "effect_inputs",
    wire.MsgType.AIRCRAFT_FORECAST: "aircraft_forecast",
}


def wire_message(h: wire.Header, p) -> dict:
    """The recording's message of a decoded wire sample: the header's seq and times, then the payload's fields.

    Arrays become lists of Python floats (JSON writes them at repr precision); a leg command's
    mode is kept as its number (``mode``) and its name (``mode_name``); a legs target also
    lists its limits by name.
    """
    d: dict = {"seq": int(h.seq), "t_s": float(h.t_s), "wall_time_s": float(h.wall_time_s)}
    for k, v in vars(p).items():
        if isinstance(v, np.ndarray):
            d[k] = v.tolist()
        elif isinstance(v, IntEnum):
            d[k] = int(v)
            d[f"{k}_name"] = v.name
        elif isinstance(v, (bool, np.bool_)):
            d[k] = bool(v)
        elif isinstance(v, (int, np.integer)):
            d[k] = int(v)
        else:
            d[k] = float(v)
    if isinstance(p, wire.LegsTarget):
        d["limits"] = p.limits
    return d


#: each wire payload's values in order as (field, count, kind): the layout of wire.decode, without
#: numpy (the recorder decodes every 1 kHz sample; tests/flight/test_recording.py checks the two agree)
_LAYOUT = {
    wire.MsgType.AIRCRAFT_STATE: (("f_pilot_body_mps2", 3, "f"), ("omega_body_rad_s", 3, "f"),
                                  ("omega_dot_body_rad_s2", 3, "f"), ("euler_rad", 3, "f"), ("h_agl_m", 1, "f"),
                                  ("vc_mps", 1, "f"), ("on_ground", 1, "b")),
    wire.MsgType.POSE_TARGET: (("pose_offset", 6, "f"),),
    wire.MsgType.LEGS_TARGET: (("lengths_m", 6, "f"), ("pose_offset", 6, "f"), ("source_seq", 1, "i"),
                               ("limits_mask", 1, "i"), ("flags", 1, "i")),
    wire.MsgType.LEGS_COMMAND: (("lengths_m", 6, "f"), ("voltages_v", 6, "f"), ("target_seq", 1, "i"),
                                ("mode", 1, "m"), ("flags", 1, "i")),
    wire.MsgType.LEGS_MEASURED: (("lengths_m", 6, "f"), ("command_seq", 1, "i")),
    wire.MsgType.ESTOP: (("engage", 1, "e"), ("reason", 1, "i")),
    wire.MsgType.EFFECT_INPUTS: tuple((n, 1, "f") for n in (
        "ground_speed_mps", "sink_rate_mps", "vc_mps", "qbar_pa", "alpha_rad", "alpha_stall_rad", "flap_pos_norm",
        "spoiler_pos_norm", "speedbrake_pos_norm", "gear_pos_norm", "engine_rpm", "engine_n2_pct"))
    + (("gear_wow", 3, "b"), ("gear_compression_velocity_mps", 3, "f")),
}
_MODES = {int(m): m.name for m in wire.Mode}


def _fast_wire_message(buf: bytes) -> tuple[wire.MsgType, dict] | None:
    """The message of a valid wire sample decoded with the wire's structs alone; None: let wire.decode judge it."""
    if len(buf) < wire.HEADER_SIZE:
        return None
    _, ver, typ, size, seq, t_s, wall = wire.HEADER.unpack_from(buf)
    try:
        mtype = wire.MsgType(typ)
    except ValueError:
        return None
    st = wire.PAYLOADS.get(mtype)
    if st is None:              # variable length (AIRCRAFT_FORECAST): wire.decode
        return None
    if ver != wire.VERSION or size != st.size or len(buf) != wire.HEADER_SIZE + st.size:
        return None
    vals = st.unpack_from(buf, wire.HEADER_SIZE)
    if not all(math.isfinite(v) for v in (t_s, wall, *vals) if isinstance(v, float)):
        return None
    d: dict = {"seq": seq, "t_s": t_s, "wall_time_s": wall}
    i = 0
    for name, n, kind in _LAYOUT[mtype]:
        v = vals[i:i + n]
        i += n
        if kind == "f":
            d[name] = list(v) if n > 1 else v[0]
        elif kind == "b":
            d[name] = [x > 0.5 for x in v] if n > 1 else v[0] > 0.5
        elif kind == "m":
            if v[0] not in _MODES:
                return None
            d[name], d[f"{name}_name"] = v[0], _MODES[v[0]]
        else:
            d[name] = (v[0] != 0) if kind == "e" else v[0]
    if mtype == wire.MsgType.LEGS_TARGET:
        d["limits"] = wire.mask_to_limits(d["limits_mask"])
    return mtype, d


def sample_message(key: str, payload: bytes) -> tuple[str, dict, int | None, int] | None:
    """(kind, message, publish time in ns or None, sequence) of one sample on ``key``; None: malformed.

    A binary wire message (``MC`` magic) is decoded with :mod:`motioncue.service.wire`
    (publish time and sequence from its header); ``.../status`` keys hold JSON
    (``source_status``, ``config_status``); ``config/washout`` and ``config/effects`` hold YAML text
    (``config_document``); any other JSON object is kept as ``json``, other UTF-8 text as ``text``.
    """
    if payload[:2] == wire.MAGIC:
        fast = _fast_wire_message(payload)
        if fast is not None:
            t, d = fast
            return WIRE_KINDS[t], d, int(round(d["wall_time_s"] * 1e9)), d["seq"]
        try:                    # not a valid sample: wire.decode says why (or, should the two differ, decodes it)
            h, p = wire.decode(payload)
        except wire.WireError:
            return None
        return WIRE_KINDS[h.type], wire_message(h, p), int(round(h.wall_time_s * 1e9)), int(h.seq)
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError:
        return None
    tail = key.split("/", 2)[-1] if key.startswith("motioncue/") else key
    if tail in ("config/washout", "config/effects"):
        return "config_document", {"yaml": text}, None, 0
    try:
        doc = json.loads(text)
    except ValueError:
        doc = None
    if isinstance(doc, dict):
        if tail == "source/status":
            return "source_status", doc, None, 0
        if tail.startswith("config/") and tail.endswith("/status"):
            return "config_status", doc, None, 0
        return "json", doc, None, 0
    return "text", {"text": text}, None, 0


class KeyTap:
    """Every sample of one rig's keys, with its receive time, written to ``writer`` by :meth:`drain`.

    Parameters
    ----------
    session : zenoh.Session
    keys : Keys
        The rig (``motioncue/{rig}/**``).
    writer : McapRecordingWriter
    poll_s : float
        How long the stamping thread sleeps when zenoh's queue is empty (s).
    """

    def __init__(self, session, keys: Keys, writer: McapRecordingWriter, poll_s: float = 0.001):
        import zenoh

        self.writer = writer
        self.malformed = 0
        self.poll_s = poll_s
        self._buf: collections.deque = collections.deque()
        self._put = zenoh.SampleKind.PUT
        # zenoh's FIFO channel blocks its network thread only when full: make that never happen
        self._fifo = session.declare_subscriber(keys.key("**"), zenoh.handlers.FifoChannel(1 << 20))
        self._tokens = session.liveliness().declare_subscriber(keys.health("*"), self._on_token, history=True)
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._stamp, name="motioncue-record", daemon=True)
        self._thread.start()

    def _take(self) -> bool:
        """Move what zenoh's queue holds into the buffer, stamped now; whether there was any."""
        got = False
        while True:
            s = self._fifo.try_recv()
            if s is None:
                return got
            self._buf.append((time.time_ns(), str(s.key_expr), s.payload.to_bytes()))
            got = True

    def _stamp(self) -> None:
        while not self._halt.is_set():
            if not self._take():
                self._halt.wait(self.poll_s)

    def _on_token(self, sample) -> None:
        self._buf.append((time.time_ns(), str(sample.key_expr), sample.kind == self._put))

    @property
    def backlog(self) -> int:
        """Samples received and not yet written."""
        return len(self._buf)

    def drain(self, max_s: float | None = None) -> int:
        """Write what was received since the last drain (for at most about ``max_s`` s: the rest waits for
        the next call, so that the owner's loop stays responsive); the number of samples taken."""
        n = 0
        buf, w = self._buf, self.writer
        t_end = None if max_s is None else time.monotonic() + max_s
        while buf:
            if t_end is not None and n % 64 == 63 and time.monotonic() > t_end:
                break
            t_ns, key, payload = buf.popleft()
            n += 1
            if isinstance(payload, bool):
                w.write(key, "health", {"stage": key.rsplit("/", 1)[-1], "alive": payload}, t_ns)
                continue
            got = sample_message(key, payload)
            if got is None:
                self.malformed += 1
                continue
            kind, msg, pub_ns, seq = got
            w.write(key, kind, msg, t_ns, pub_ns, seq)
        return n

    def close(self) -> None:
        """Stop receiving: what was received stays to be drained (idempotent)."""
        if self._thread is None:
            return
        self._halt.set()
        self._thread.join(timeout=5.0)
        self._thread = None
        try:
            self._take()
        except Exception:  # noqa: BLE001 - the session may be closing
            pass
        for s in (self._fifo, self._tokens):
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001 - the session may be closing
                pass


def record_keys(session, keys: Keys, writer: McapRecordingWriter, stop, duration_s: float | None = None,
                poll_s: float = 0.1, on_drain=None, say=None) -> float:
    """Record until ``stop`` is set (a :class:`~motioncue.service.supervisor.StopRequest`) or ``duration_s``
    (wall s) has passed; the seconds recorded. ``on_drain(tap)`` runs after each drain; ``say(text)``
    hears of a large backlog at the end (:func:`finish_tap`)."""
    tap = KeyTap(session, keys, writer)
    t0 = time.monotonic()
    try:
        while not stop.is_set():
            left = None if duration_s is None else duration_s - (time.monotonic() - t0)
            if left is not None and left <= 0:
                break
            stop.wait(poll_s if left is None else min(poll_s, left))
            tap.drain(max_s=0.5)
            if on_drain is not None:
                on_drain(tap)
    finally:
        finish_tap(tap, say)
    return time.monotonic() - t0


def finish_tap(tap: KeyTap, say=None) -> None:
    """Stop receiving and write everything still buffered; ``say(text)`` is told first when that is much."""
    tap.close()
    if say is not None and tap.backlog > 20000:
        say(f"writing the {tap.backlog} samples still buffered to {tap.writer.path}")
    tap.drain()
