"""Binary wire format of every zenoh sample (docs/wire-format.md), version 1.

Little-endian. A 32-byte header, then a fixed-size payload per message type:

    offset size type   field
    0      2    bytes  magic b"MC"
    2      1    u8     version (1)
    3      1    u8     message type (MsgType)
    4      4    u32    payload length in bytes
    8      8    u64    sequence number (per publisher, from 1)
    16     8    f64    sim time t_s (s)
    24     8    f64    publisher wall-clock time (s since the Unix epoch)

One message has a payload of variable length: ``AIRCRAFT_FORECAST``, rows of 6 doubles (1 to
:data:`MAX_FORECAST_ROWS` of them; the header's payload length says how many).

Decoders never raise past a node: :func:`decode` raises :class:`WireError` (a
``MotioncueError``) with the reason, and nodes count and drop such samples.
Non-finite numbers are rejected: a command or target must never carry NaN.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from motioncue.control.sequencer import FLAG_MEASUREMENT_LOST, Mode  # noqa: F401 - wire API (LegsCommand)
from motioncue.errors import MotioncueError
from motioncue.stewart.limits import CLAMP_LIMITS, limits_to_mask, mask_to_limits  # noqa: F401 - wire API

MAGIC = b"MC"
VERSION = 1
HEADER = struct.Struct("<2sBBIQdd")
HEADER_SIZE = HEADER.size  # 32


class WireError(MotioncueError):
    """A sample that is not a valid motioncue message."""


class MsgType(IntEnum):
    """The wire's message types (header byte 3)."""
    AIRCRAFT_STATE = 1
    POSE_TARGET = 2
    LEGS_TARGET = 3
    LEGS_COMMAND = 4
    LEGS_MEASURED = 5
    ESTOP = 6
    EFFECT_INPUTS = 7
    AIRCRAFT_FORECAST = 8


#: flags of a leg command
FLAG_END_OF_PERIOD = 1   # last control period of the FDM period named by target_seq (lockstep)
# FLAG_MEASUREMENT_LOST = 2 (control.sequencer): mode ESTOP with 0 V because leg measurements are lost

PAYLOADS = {
    MsgType.AIRCRAFT_STATE: struct.Struct("<15d"),
    MsgType.POSE_TARGET: struct.Struct("<6d"),
    MsgType.LEGS_TARGET: struct.Struct("<12dQII"),
    MsgType.LEGS_COMMAND: struct.Struct("<12dQII"),
    MsgType.LEGS_MEASURED: struct.Struct("<6dQ"),
    MsgType.ESTOP: struct.Struct("<II"),
    MsgType.EFFECT_INPUTS: struct.Struct("<18d"),
}

#: AIRCRAFT_FORECAST: at most this many rows (10 s at 120 Hz)
MAX_FORECAST_ROWS = 1200
_FORECAST_ROW = 48          # 6 doubles

LIMIT_BITS = CLAMP_LIMITS    # bit i of LegsTarget.limits_mask (stewart.limits, the one registry)


@dataclass
class Header:
    """A decoded header: type, sequence number, sim time (s), publisher wall time (s since the epoch)."""
    type: MsgType
    seq: int
    t_s: float
    wall_time_s: float


@dataclass
class AircraftState:
    """aircraft/state: specific force at the pilot (m/s^2, body), rates (rad/s) and accelerations, Euler angles, altitude, speed, on ground."""
    f_pilot_body_mps2: np.ndarray
    omega_body_rad_s: np.ndarray
    omega_dot_body_rad_s2: np.ndarray
    euler_rad: np.ndarray
    h_agl_m: float
    vc_mps: float
    on_ground: bool


@dataclass
class PoseTarget:
    """platform/pose_target: the washout's pose offset (m, rad; platform frame, from neutral), before clamping."""
    pose_offset: np.ndarray     # platform frame, offset from neutral (m, rad), before clamping


@dataclass
class LegsTarget:
    """legs/target: the clamped pose, its leg lengths (m, joint to joint), the source FDM sequence and the limits that acted."""
    lengths_m: np.ndarray       # clamped leg-length targets
    pose_offset: np.ndarray     # the clamped pose (offset from neutral) whose IK gives lengths_m
    source_seq: int             # seq of the pose target it came from
    limits_mask: int
    flags: int = 0

    @property
    def limits(self) -> list[str]:
        """Names of the limits that acted (stewart.limits.CLAMP_LIMITS)."""
        return mask_to_limits(self.limits_mask)


@dataclass
class LegsCommand:
    """legs/command: leg-length setpoints (m), motor voltages (V), target sequence, mode and flags."""
    lengths_m: np.ndarray       # six leg-length setpoints (the shaped references)
    voltages_v: np.ndarray      # six motor voltages
    target_seq: int             # seq of the legs target in use
    mode: Mode
    flags: int = 0


@dataclass
class LegsMeasured:
    """legs/measured: measured leg lengths (m, joint to joint) and the command they answer."""
    lengths_m: np.ndarray
    command_seq: int            # seq of the last command applied (0: none yet)


@dataclass
class Estop:
    """estop: engage (True) or release (False)."""
    engage: bool
    reason: int = 0


@dataclass
class EffectInputs:
    """aircraft/effect_inputs: what the motion effects need at one FDM sample (SI; docs/wire-format.md).

    The fields of :class:`motioncue.cueing.fdm.EffectInputs`, which :meth:`to_inputs` and
    :meth:`from_inputs` convert to and from.
    """
    ground_speed_mps: float
    sink_rate_mps: float
    vc_mps: float
    qbar_pa: float
    alpha_rad: float
    alpha_stall_rad: float
    flap_pos_norm: float
    spoiler_pos_norm: float
    speedbrake_pos_norm: float
    gear_pos_norm: float
    engine_rpm: float
    engine_n2_pct: float
    gear_wow: np.ndarray                        # (3,) bool: nose, left main, right main
    gear_compression_velocity_mps: np.ndarray   # (3,)

    @classmethod
    def from_inputs(cls, e) -> "EffectInputs":
        """The message of a cueing.fdm.EffectInputs."""
        a = e.to_array()
        return cls(*map(float, a[:12]), a[12:15] > 0.5, a[15:18].copy())

    def to_inputs(self):
        """The cueing.fdm.EffectInputs of this message."""
        from motioncue.cueing.fdm import EffectInputs as Inputs

        return Inputs.from_array(self.values())

    def values(self) -> np.ndarray:
        """The 18 numbers in wire order."""
        return np.array([self.ground_speed_mps, self.sink_rate_mps, self.vc_mps, self.qbar_pa, self.alpha_rad,
                         self.alpha_stall_rad, self.flap_pos_norm, self.spoiler_pos_norm, self.speedbrake_pos_norm,
                         self.gear_pos_norm, self.engine_rpm, self.engine_n2_pct,
                         *np.asarray(self.gear_wow, float), *self.gear_compression_velocity_mps], float)


@dataclass
class AircraftForecast:
    """aircraft/forecast: the aircraft's look-ahead from the state of the same seq (motioncue.cueing.lookahead).

    ``rows`` (n, 6): per following FDM sample, ``f_pilot_body_mps2`` (3) and ``omega_body_rad_s`` (3), as
    in AIRCRAFT_STATE; the first row is the sample after the state's.
    """
    rows: np.ndarray


def _header(t: MsgType, seq: int, t_s: float, wall: float | None, size: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, int(t), size, seq, t_s, time.time() if wall is None else wall)


def encode(msg, seq: int, t_s: float, wall_time_s: float | None = None) -> bytes:
    """Serialise one message (any of the payload dataclasses)."""
    if isinstance(msg, AircraftState):
        t = MsgType.AIRCRAFT_STATE
        body = PAYLOADS[t].pack(*msg.f_pilot_body_mps2, *msg.omega_body_rad_s, *msg.omega_dot_body_rad_s2,
                                *msg.euler_rad, msg.h_agl_m, msg.vc_mps, 1.0 if msg.on_ground else 0.0)
    elif isinstance(msg, PoseTarget):
        t = MsgType.POSE_TARGET
        body = PAYLOADS[t].pack(*msg.pose_offset)
    elif isinstance(msg, LegsTarget):
        t = MsgType.LEGS_TARGET
        body = PAYLOADS[t].pack(*msg.lengths_m, *msg.pose_offset, msg.source_seq, msg.limits_mask, msg.flags)
    elif isinstance(msg, LegsCommand):
        t = MsgType.LEGS_COMMAND
        body = PAYLOADS[t].pack(*msg.lengths_m, *msg.voltages_v, msg.target_seq, int(msg.mode), msg.flags)
    elif isinstance(msg, LegsMeasured):
        t = MsgType.LEGS_MEASURED
        body = PAYLOADS[t].pack(*msg.lengths_m, msg.command_seq)
    elif isinstance(msg, Estop):
        t = MsgType.ESTOP
        body = PAYLOADS[t].pack(1 if msg.engage else 0, msg.reason)
    elif isinstance(msg, EffectInputs):
        t = MsgType.EFFECT_INPUTS
        body = PAYLOADS[t].pack(*msg.values())
    elif isinstance(msg, AircraftForecast):
        t = MsgType.AIRCRAFT_FORECAST
        rows = np.ascontiguousarray(msg.rows, _F8)
        if rows.ndim != 2 or rows.shape[1] != 6 or not 1 <= rows.shape[0] <= MAX_FORECAST_ROWS:
            raise WireError(f"AIRCRAFT_FORECAST: rows must be (1..{MAX_FORECAST_ROWS}, 6), got {rows.shape}")
        body = rows.tobytes()
    else:
        raise TypeError(f"cannot encode {type(msg).__name__}")
    return _header(t, seq, t_s, wall_time_s, len(body)) + body


def _n_doubles(st: struct.Struct) -> int:
    """How many doubles lead a payload's format ("<12dQII" -> 12)."""
    f = st.format.lstrip("<")
    return int(f[:f.index("d")] or 1) if "d" in f else 0


#: per type: (payload struct, how many doubles lead it)
_LAYOUT = {t: (st, _n_doubles(st)) for t, st in PAYLOADS.items()}
_TYPES = {int(t): t for t in MsgType}
_MODES = {int(m): m for m in Mode}
_F8 = np.dtype("<f8")


def decode(buf: bytes, expect: MsgType | None = None):
    """Parse one sample: returns (Header, payload). Raises WireError naming the problem.

    Runs for every sample of every stage (1 kHz commands and measurements): one struct unpack
    for the header, one copy of the payload's doubles into a numpy array (the payload's arrays
    are views of it), one finiteness check, no per-value Python loop.
    """
    if not isinstance(buf, (bytes, bytearray, memoryview)):
        raise WireError(f"payload must be bytes, got {type(buf).__name__}")
    n_buf = len(buf)
    if n_buf < HEADER_SIZE:
        raise WireError(f"sample too short: {n_buf} bytes, the header alone is {HEADER_SIZE}")
    magic, ver, typ, size, seq, t_s, wall = HEADER.unpack_from(buf)
    if magic != MAGIC:
        raise WireError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if ver != VERSION:
        raise WireError(f"unsupported wire version {ver}, this decoder reads version {VERSION}")
    mtype = _TYPES.get(typ)
    if mtype is None:
        raise WireError(f"unknown message type {typ}")
    if expect is not None and mtype is not expect:
        raise WireError(f"expected a {expect.name} message, got {mtype.name}")
    if mtype is MsgType.AIRCRAFT_FORECAST:
        return _decode_forecast(buf, n_buf, size, seq, t_s, wall)
    st, nd = _LAYOUT[mtype]
    if size != st.size or n_buf != HEADER_SIZE + st.size:
        raise WireError(f"{mtype.name}: payload is {n_buf - HEADER_SIZE} bytes (header says {size}), expected {st.size}")
    if not (math.isfinite(t_s) and math.isfinite(wall)):
        raise WireError(f"{mtype.name}: non-finite time in header")
    vals = st.unpack_from(buf, HEADER_SIZE)
    # a finite sum means every double is finite; an infinite or NaN one is checked one by one, so
    # that finite values whose sum overflows are not refused
    if nd and not math.isfinite(sum(vals[:nd])) and not all(map(math.isfinite, vals[:nd])):
        raise WireError(f"{mtype.name}: non-finite value in payload")
    v = np.frombuffer(buf, _F8, nd, HEADER_SIZE).copy() if nd else None
    ints = vals[nd:]
    h = Header(mtype, seq, t_s, wall)
    if mtype is MsgType.LEGS_COMMAND:
        mode = _MODES.get(ints[1])
        if mode is None:
            raise WireError(f"LEGS_COMMAND: unknown mode {ints[1]}")
        p = LegsCommand(v[0:6], v[6:12], ints[0], mode, ints[2])
    elif mtype is MsgType.LEGS_MEASURED:
        p = LegsMeasured(v[0:6], ints[0])
    elif mtype is MsgType.LEGS_TARGET:
        p = LegsTarget(v[0:6], v[6:12], ints[0], ints[1], ints[2])
    elif mtype is MsgType.AIRCRAFT_STATE:
        p = AircraftState(v[0:3], v[3:6], v[6:9], v[9:12], float(v[12]), float(v[13]), bool(v[14] > 0.5))
    elif mtype is MsgType.POSE_TARGET:
        p = PoseTarget(v)
    elif mtype is MsgType.EFFECT_INPUTS:
        p = EffectInputs(*map(float, v[:12]), v[12:15] > 0.5, v[15:18])
    else:
        p = Estop(ints[0] != 0, ints[1])
    return h, p


def _decode_forecast(buf, n_buf: int, size: int, seq: int, t_s: float, wall: float):
    """The variable-length AIRCRAFT_FORECAST (see :func:`decode`)."""
    n, rest = divmod(size, _FORECAST_ROW)
    if size != n_buf - HEADER_SIZE or rest or not 1 <= n <= MAX_FORECAST_ROWS:
        raise WireError(f"AIRCRAFT_FORECAST: payload is {n_buf - HEADER_SIZE} bytes (header says {size}), expected "
                        f"1 to {MAX_FORECAST_ROWS} rows of {_FORECAST_ROW}")
    if not (math.isfinite(t_s) and math.isfinite(wall)):
        raise WireError("AIRCRAFT_FORECAST: non-finite time in header")
    rows = np.frombuffer(buf, _F8, 6 * n, HEADER_SIZE).reshape(n, 6).copy()
    if not np.isfinite(rows).all():
        raise WireError("AIRCRAFT_FORECAST: non-finite value in payload")
    return Header(MsgType.AIRCRAFT_FORECAST, seq, t_s, wall), AircraftForecast(rows)


def to_json(key: str, h: Header, p) -> dict:
    """A JSON-ready view of a decoded sample (``motioncue listen --json``)."""
    d = {"key": key, "type": h.type.name.lower(), "seq": h.seq, "t_s": h.t_s, "wall_time_s": h.wall_time_s}
    for k, v in vars(p).items():
        if isinstance(v, np.ndarray):
            d[k] = v.tolist()
        elif isinstance(v, IntEnum):
            d[k] = v.name.lower()
        else:
            d[k] = v
    if isinstance(p, LegsTarget):
        d["limits"] = p.limits
    return d
