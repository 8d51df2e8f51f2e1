"""MCAP recordings of a rig's keys: one channel per zenoh key, JSON messages with JSON schemas.

Transport-free: :class:`McapRecordingWriter` takes messages as dicts (``flight.recorder`` turns
the wire's samples into them) and writes an MCAP file (https://mcap.dev) that Foxglove,
PlotJuggler and the ``mcap`` Python reader open. Each channel's topic is the zenoh key
(``motioncue/sim/legs/command``), its schema encoding ``jsonschema``, its message encoding
``json``; field names carry their units as on the wire (docs/wire-format.md); every message of a
wire sample keeps the header's ``seq``, sim time ``t_s`` and publisher ``wall_time_s``. Floats
are written with ``repr`` precision, so a reader gets the published numbers bit for bit (a replay
of the recording flies the same leg commands).

The file is written under a temporary name in the same folder and renamed when
:meth:`~McapRecordingWriter.finish` has written the summary: a run that fails leaves nothing
half-written (:meth:`~McapRecordingWriter.abort` removes the temporary file). docs/recordings.md.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from motioncue.errors import MotioncueError
from motioncue.io import check_writable, json_clean

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
#: the MCAP ``profile`` field: empty (not a ROS 1 / ROS 2 file)
PROFILE = ""


class RecordingPathError(MotioncueError):
    """A recording path that cannot be written (refused before anything runs)."""


def _num(desc: str) -> dict:
    return {"type": "number", "description": desc}


def _int(desc: str) -> dict:
    return {"type": "integer", "minimum": 0, "description": desc}


def _vec(n: int, desc: str) -> dict:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n, "description": desc}


#: the header fields every wire message keeps
HEADER_FIELDS = {
    "seq": _int("sequence number of the publisher (FDM-rate messages: the FDM step's)"),
    "t_s": _num("sim time of the message, s (header t_s)"),
    "wall_time_s": _num("publisher wall-clock time, s since the Unix epoch (the MCAP publish_time)"),
}
_POSE = "x, y, z (m), roll, pitch, yaw (rad): platform frame, offset from neutral"
_LEGS = "six leg lengths, m, joint centre to joint centre"

#: kind -> (schema name, properties); wire kinds carry HEADER_FIELDS too
_WIRE = {
    "aircraft_state": ("motioncue.AircraftState", {
        "f_pilot_body_mps2": _vec(3, "specific force at the pilot's eyepoint, body axes (x fwd, y right, z down), "
                                     "m/s^2; at rest z = -9.81"),
        "omega_body_rad_s": _vec(3, "inertial angular rate p, q, r, body axes, rad/s"),
        "omega_dot_body_rad_s2": _vec(3, "angular acceleration, body axes, rad/s^2"),
        "euler_rad": _vec(3, "roll, pitch, yaw of the aircraft, rad"),
        "h_agl_m": _num("height above ground level, m"),
        "vc_mps": _num("calibrated airspeed, m/s"),
        "on_ground": {"type": "boolean", "description": "on the ground"}}),
    "pose_target": ("motioncue.PoseTarget", {
        "pose_offset": _vec(6, "washout output before clamping: " + _POSE)}),
    "legs_target": ("motioncue.LegsTarget", {
        "lengths_m": _vec(6, "leg-length targets (IK of the clamped pose): " + _LEGS),
        "pose_offset": _vec(6, "the clamped pose: " + _POSE),
        "source_seq": _int("seq of the pose target it came from"),
        "limits_mask": _int("limits that acted, bit 0 nonfinite, 1 box, 2 stroke, 3 joint_angle, 4 leg_clearance, "
                            "5 hold_voltage, 6 leg_speed"),
        "limits": {"type": "array", "items": {"type": "string"}, "description": "names of the limits that acted"},
        "flags": _int("flags (0)")}),
    "legs_command": ("motioncue.LegsCommand", {
        "lengths_m": _vec(6, "leg-length setpoints (shaped references): " + _LEGS),
        "voltages_v": _vec(6, "motor voltages, V"),
        "target_seq": _int("seq of the legs target in use"),
        "mode": _int("0 PARKED, 1 RAISING, 2 READY, 3 ENGAGED, 4 FADING, 5 PARKING, 6 ESTOP"),
        "mode_name": {"type": "string", "description": "the mode's name (PARKED ... ESTOP)"},
        "flags": _int("bit 0 FLAG_END_OF_PERIOD (lockstep), bit 1 FLAG_MEASUREMENT_LOST (0 V, mode ESTOP)")}),
    "legs_measured": ("motioncue.LegsMeasured", {
        "lengths_m": _vec(6, "measured leg lengths: " + _LEGS),
        "command_seq": _int("seq of the last command applied (0 before the first)")}),
    "estop": ("motioncue.Estop", {
        "engage": {"type": "boolean", "description": "engage (true) or release (false)"},
        "reason": _int("reason code (free for the sender)")}),
    "effect_inputs": ("motioncue.EffectInputs", {
        **{k: _num(d) for k, d in (
            ("ground_speed_mps", "ground speed, m/s"), ("sink_rate_mps", "sink rate, m/s (> 0 descending)"),
            ("vc_mps", "calibrated airspeed, m/s"), ("qbar_pa", "dynamic pressure, Pa"),
            ("alpha_rad", "angle of attack, rad"), ("alpha_stall_rad", "stall angle of attack, rad (0: none)"),
            ("flap_pos_norm", "flaps, 0 .. 1"), ("spoiler_pos_norm", "ground spoilers, 0 .. 1"),
            ("speedbrake_pos_norm", "speedbrake, 0 .. 1"), ("gear_pos_norm", "gear, 0 up .. 1 down"),
            ("engine_rpm", "engine 0 rpm (piston; else 0)"), ("engine_n2_pct", "engine 0 N2, % (turbine; else 0)"))},
        "gear_wow": {"type": "array", "items": {"type": "boolean"}, "minItems": 3, "maxItems": 3,
                     "description": "weight on wheels: nose, left main, right main"},
        "gear_compression_velocity_mps": _vec(3, "gear compression velocities, m/s (> 0 compressing)")}),
    "aircraft_forecast": ("motioncue.AircraftForecast", {
        "rows": {"type": "array", "items": _vec(6, "f_pilot_body_mps2 (3, m/s^2) and omega_body_rad_s (3, rad/s) "
                                                   "of one following FDM sample, as in aircraft_state"),
                 "minItems": 1, "description": "the aircraft's look-ahead from the state of the same seq "
                                               "(an MPC with predictor.kind: lookahead), first row the next sample"}}),
}

#: kinds that are not wire messages: kind -> (schema name, properties, required)
_OTHER = {
    "source_status": ("motioncue.SourceStatus", {}, []),
    "config_status": ("motioncue.ConfigStatus", {
        "ok": {"type": "boolean", "description": "the document was applied"},
        "error": {"type": "string", "description": "why it was refused"},
        "source": {"type": "string", "description": "where the document came from"},
        "retunes": {"type": "integer", "description": "retunes applied so far"}}, ["ok"]),
    "config_document": ("motioncue.ConfigDocument", {
        "yaml": {"type": "string", "description": "the YAML document as published"}}, ["yaml"]),
    "health": ("motioncue.Health", {
        "stage": {"type": "string", "description": "the stage whose liveliness token this is"},
        "alive": {"type": "boolean", "description": "the token appeared (true) or went (false)"}}, ["stage", "alive"]),
    "json": ("motioncue.Json", {}, []),
    "text": ("motioncue.Text", {"text": {"type": "string", "description": "the payload as UTF-8 text"}}, ["text"]),
}
_DESCRIPTIONS = {
    "source_status": "a live source's counters, JSON as published once a second on source/status (docs/sources.md)",
    "json": "a JSON document published on this key",
}

#: every message kind a recording can hold
KINDS = tuple(_WIRE) + tuple(_OTHER)


def schema_of(kind: str) -> tuple[str, dict]:
    """(schema name, JSON Schema) of a message kind (one of :data:`KINDS`)."""
    if kind in _WIRE:
        name, props = _WIRE[kind]
        props = {**HEADER_FIELDS, **props}
        required = list(props)
    elif kind in _OTHER:
        name, props, required = _OTHER[kind]
    else:
        raise ValueError(f"unknown message kind {kind!r} (known: {', '.join(KINDS)})")
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": name, "type": "object",
              "properties": props, "required": required}
    if kind in _DESCRIPTIONS:
        schema["description"] = _DESCRIPTIONS[kind]
    return name, schema


def encode_message(msg: dict) -> bytes:
    """A message as compact JSON (floats at repr precision; a non-finite number becomes null)."""
    try:
        return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
    except ValueError:
        return json.dumps(json_clean(msg), separators=(",", ":"), allow_nan=False).encode()


def check_record_path(path: str | Path, what: str = "--record") -> Path:
    """The recording path, refused before anything runs when it cannot be written.

    Missing folders are created. Raises :class:`RecordingPathError` naming ``what`` and the path:
    not an ``.mcap`` name, a folder, a parent that is a file, a folder that cannot be created or
    written in (tried with a temporary file there).
    """
    p = Path(path)
    if p.suffix.lower() != ".mcap":
        raise RecordingPathError(f"{what} {p}: not an .mcap file name (give FILE.mcap)")
    if p.is_dir():
        raise RecordingPathError(f"{what} {p}: is a folder (give FILE.mcap)")
    return check_writable(p, what, RecordingPathError)


class McapRecordingWriter:
    """Writes one MCAP recording atomically (module docstring); a context manager.

    Parameters
    ----------
    path : path
        The ``.mcap`` file (checked with :func:`check_record_path`); written as ``.NAME.*.part``
        in the same folder until :meth:`finish`.
    metadata : dict of str, optional
        Written as the file's ``motioncue`` metadata record (rig, command, version, ...).

    Leaving the ``with`` block normally or by KeyboardInterrupt finishes the file; any other
    exception removes it.
    """

    def __init__(self, path: str | Path, metadata: dict | None = None):
        from mcap.writer import Writer

        self.path = check_record_path(path)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".part")
        self.tmp = Path(tmp)
        self._f = os.fdopen(fd, "wb")
        self._w = Writer(self._f)
        self._w.start(profile=PROFILE, library=f"motioncue {_version()}")
        if metadata:
            self._w.add_metadata("motioncue", {str(k): str(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self.counts: dict[str, int] = {}
        self.done = False

    def channel(self, topic: str, kind: str) -> int:
        """The channel id of (topic, kind), registering its schema and channel on first use."""
        key = (topic, kind)
        cid = self._channels.get(key)
        if cid is None:
            sid = self._schemas.get(kind)
            if sid is None:
                name, schema = schema_of(kind)
                sid = self._w.register_schema(name, SCHEMA_ENCODING, json.dumps(schema, indent=1).encode())
                self._schemas[kind] = sid
            cid = self._w.register_channel(topic, MESSAGE_ENCODING, sid)
            self._channels[key] = cid
        return cid

    def write(self, topic: str, kind: str, msg: dict, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Add one message: ``log_time_ns`` its receive time, ``publish_time_ns`` its header's (ns since the epoch)."""
        cid = self.channel(topic, kind)
        self._w.add_message(cid, log_time=int(log_time_ns), data=encode_message(msg),
                            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                            sequence=int(sequence) & 0xFFFFFFFF)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    @property
    def n_messages(self) -> int:
        """Messages written so far."""
        return sum(self.counts.values())

    def finish(self) -> Path:
        """Write the summary, then rename the file to its path; returns the path."""
        if self.done:
            return self.path
        try:
            self._w.finish()
            self._f.flush()
            os.fsync(self._f.fileno())
            self._f.close()
            os.chmod(self.tmp, 0o666 & ~_umask())          # as open() would have made it (mkstemp: 0600)
            os.replace(self.tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self.done = True
        return self.path

    def abort(self) -> None:
        """Remove the unfinished file (nothing half-written stays)."""
        if self.done:
            return
        self.done = True
        try:
            self._f.close()
        except OSError:
            pass
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> "McapRecordingWriter":
        return self

    def __exit__(self, typ, exc, tb) -> None:
        if typ is None or issubclass(typ, KeyboardInterrupt):
            self.finish()
        else:
            self.abort()


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("motioncue")
    except Exception:  # noqa: BLE001 - not installed (a source tree)
        return "unknown"
