#!/usr/bin/env python3
"""A complete motioncue hardware driver for an ideal actuator, with only eclipse-zenoh and the standard library.

It does what docs/driver.md asks of every driver, so that it can replace the simulated plant
(``motioncue up --no-plant``) and serve as the template of a real one:

- publishes LEGS_MEASURED on ``motioncue/{rig}/legs/measured`` at a fixed rate (1 kHz by
  default) from the moment it starts, BEFORE any command: the controller starts raising the
  platform only after measurements arrive, from the lengths they report;
- subscribes to LEGS_COMMAND on ``motioncue/{rig}/legs/command``, checks every sample (size,
  magic, version, type, mode, finite numbers) and applies the good ones;
- brakes when no valid command has arrived for ``--command-timeout`` seconds (and until the
  first command), and on a command that says the controller lost the measurements
  (mode ESTOP with flag bit 1); releases on the next normal command;
- logs in to a secured router (``--user`` and ``--password-file``, or MOTIONCUE_ZENOH_USER and
  MOTIONCUE_ZENOH_PASSWORD), connects to a loopback router only, with multicast scouting off.

The actuator is ideal: each leg goes exactly to the commanded length (``lengths_m``, clamped
to the stroke) and holds it while braked. A real driver replaces the three methods of
:class:`IdealActuator` by its hardware I/O; a voltage-mode amplifier applies ``voltages_v``
instead of servoing to ``lengths_m`` (one or the other, never both).

    python3 examples/ideal_actuator_driver.py --connect tcp/127.0.0.1:7447
    python3 examples/ideal_actuator_driver.py --user driver --password-file /etc/motioncue/driver.pw

Events go to stderr, one line each (``ideal-driver: ...``). SIGINT or SIGTERM brakes and stops.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import struct
import sys
import threading
import time

import zenoh

# ---------------------------------------------------------------- wire format (docs/wire-format.md)
HEADER = struct.Struct("<2sBBIQdd")          # magic, version, type, payload length, seq, t_s, wall_time_s
LEGS_COMMAND = struct.Struct("<6d6dQII")     # lengths_m, voltages_v, target_seq, mode, flags (112-byte payload)
LEGS_MEASURED = struct.Struct("<6dQ")        # lengths_m, command_seq (56-byte payload)
MAGIC, VERSION = b"MC", 1
TYPE_LEGS_COMMAND, TYPE_LEGS_MEASURED = 4, 5
# The shipped profiles' strokes (config/platforms/NAME/platform.yaml: leg_min_length_m,
# leg_max_length_m, and where motioncue parks: the minimum plus park_margin_m);
# tests/service/test_driver.py checks them against the profiles.
STROKES = {
    "full-size": {"min_m": 0.7186, "max_m": 1.05896, "parked_m": 0.7186 + 0.02036},
    "paper": {"min_m": 0.25, "max_m": 0.60, "parked_m": 0.26},
}
MODES = ("parked", "raising", "ready", "engaged", "fading", "parking", "estop")
MODE_ESTOP = 6
FLAG_MEASUREMENT_LOST = 2                    # with mode ESTOP: 0 V because the controller has no measurements
CONTROL_PERIOD_S = 0.001                     # the controller's period (controller.yaml sample_rate_hz: 1000)


def decode_command(buf: bytes) -> dict:
    """One LEGS_COMMAND sample as a dict; raises ValueError naming what is wrong with it."""
    if len(buf) != HEADER.size + LEGS_COMMAND.size:
        raise ValueError(f"{len(buf)} bytes, a leg command has {HEADER.size + LEGS_COMMAND.size}")
    magic, version, mtype, size, seq, t_s, wall = HEADER.unpack_from(buf)
    if magic != MAGIC or version != VERSION or mtype != TYPE_LEGS_COMMAND or size != LEGS_COMMAND.size:
        raise ValueError(f"not a version-1 LEGS_COMMAND (magic {magic!r}, version {version}, type {mtype}, "
                         f"payload {size})")
    v = LEGS_COMMAND.unpack_from(buf, HEADER.size)
    if not all(math.isfinite(x) for x in (t_s, wall, *v[0:12])):
        raise ValueError("non-finite number")
    if v[13] >= len(MODES):
        raise ValueError(f"unknown mode {v[13]}")
    return {"seq": seq, "t_s": t_s, "lengths_m": list(v[0:6]), "voltages_v": list(v[6:12]),
            "target_seq": v[12], "mode": v[13], "flags": v[14]}


def encode_measured(lengths_m, command_seq: int, seq: int, t_s: float) -> bytes:
    """One LEGS_MEASURED sample: joint-to-joint leg lengths (m) and the seq of the last command applied."""
    body = LEGS_MEASURED.pack(*lengths_m, command_seq)
    return HEADER.pack(MAGIC, VERSION, TYPE_LEGS_MEASURED, len(body), seq, t_s, time.time()) + body


# ---------------------------------------------------------------- the actuator (replace by hardware I/O)
class IdealActuator:
    """Six legs that go exactly where they are told, within their stroke, and hold while braked.

    Parameters
    ----------
    start_m : float
        Joint-to-joint length of every leg at start (m); motioncue parks at the minimum length
        plus ``park_margin_m`` (0.7186 + 0.02036 m on the full-size profile, 0.25 + 0.01 m on the paper's).
    min_m, max_m : float
        The stroke: shortest and longest joint-to-joint length (m).
    """

    def __init__(self, start_m: float, min_m: float, max_m: float):
        if not min_m < max_m or not min_m <= start_m <= max_m:
            raise ValueError(f"need min <= start <= max, got {min_m}, {start_m}, {max_m}")
        self.min_m, self.max_m = min_m, max_m
        self.lengths_m = [float(start_m)] * 6
        self.braked = True
        self.clamped = 0            # setpoints outside the stroke (clamped)

    def apply(self, lengths_m, voltages_v) -> None:
        """Drive the legs: here to the setpoints (a servo); a voltage-mode amplifier would apply ``voltages_v``."""
        if self.braked:
            return
        out = []
        for x in lengths_m:
            c = min(max(x, self.min_m), self.max_m)
            self.clamped += c != x
            out.append(c)
        self.lengths_m = out

    def read(self) -> list[float]:
        """The six joint-to-joint leg lengths (m), as the encoders see them."""
        return list(self.lengths_m)

    def brake(self) -> None:
        """Engage the brakes (and switch the drives off): the legs hold where they are."""
        self.braked = True

    def release(self) -> None:
        self.braked = False


# ---------------------------------------------------------------- the driver
def _loopback(endpoint: str) -> bool:
    for proto in ("tcp/", "tls/", "quic/", "udp/"):
        if endpoint.startswith(proto):
            host = endpoint[len(proto):].rpartition(":")[0]
            return host.startswith("127.") or host in ("[::1]", "localhost")
    return False


def open_session(endpoint: str, user: str | None, password: str | None):
    """A zenoh client session to one loopback router, multicast scouting and gossip off, logged in if asked."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")   # loopback only, never multicast
    conf.insert_json5("scouting/gossip/enabled", "false")
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return zenoh.open(conf)


class Driver:
    """Measurements out at a fixed rate, commands in and applied, brake on timeout (module docstring).

    Parameters
    ----------
    session : zenoh.Session
    actuator : IdealActuator
        Or anything with ``apply(lengths_m, voltages_v)``, ``read()``, ``brake()``, ``release()``.
    rig : str
        The rig name in the keys (``motioncue/{rig}/legs/...``).
    rate_hz : float
        Measurement rate (Hz): the control rate, 1000, so that every control period closes on a
        fresh measurement; at the very least well above 1 / measurement timeout (0.25 s).
    command_timeout_s : float
        Brake when no valid command has arrived for this long (s).
    """

    def __init__(self, session, actuator, rig: str = "sim", rate_hz: float = 1000.0,
                 command_timeout_s: float = 0.05):
        self.session, self.act = session, actuator
        self.period_s = 1.0 / rate_hz
        self.timeout_s = command_timeout_s
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.last_cmd_time = None       # monotonic time of the last valid command
        self.cmd_seq = 0                # seq of the last command applied (0 before the first)
        self.cmd_t_s = None             # its t_s (the controller's clock)
        self.mode = None
        self.commands = self.malformed = self.published = self.brakes = 0
        self.pub = session.declare_publisher(f"motioncue/{rig}/legs/measured",
                                             congestion_control=zenoh.CongestionControl.DROP,
                                             priority=zenoh.Priority.REAL_TIME, express=True)
        self.sub = session.declare_subscriber(f"motioncue/{rig}/legs/command", self._on_command)

    def log(self, msg: str) -> None:
        print(f"ideal-driver: {msg}", file=sys.stderr, flush=True)

    def _on_command(self, sample) -> None:
        """Runs on zenoh's thread for every sample: check it, then apply it at once (no queue)."""
        try:
            c = decode_command(sample.payload.to_bytes())
        except ValueError as exc:
            with self.lock:
                self.malformed += 1
                if self.malformed <= 3:
                    self.log(f"dropped a malformed command: {exc}")
            return
        with self.lock:
            self.commands += 1
            self.last_cmd_time = time.monotonic()
            if c["mode"] != self.mode:
                lost = c["mode"] == MODE_ESTOP and c["flags"] & FLAG_MEASUREMENT_LOST
                self.log(f"mode {MODES[c['mode']]}{' (measurement lost)' if lost else ''} "
                         f"at command {c['seq']} (t_s {c['t_s']:.3f})")
                self.mode = c["mode"]
            if c["mode"] == MODE_ESTOP and c["flags"] & FLAG_MEASUREMENT_LOST:
                # the controller has no loop to close and commands 0 V: hold on the brakes
                self._brake("the controller lost the measurements")
            else:
                if self.act.braked:
                    self.act.release()
                    self.log(f"brake released at command {c['seq']}")
                self.act.apply(c["lengths_m"], c["voltages_v"])
            self.cmd_seq, self.cmd_t_s = c["seq"], c["t_s"]

    def _brake(self, why: str) -> None:
        if not self.act.braked:
            self.act.brake()
            self.brakes += 1
            self.log(f"BRAKE: {why}")

    def run(self) -> None:
        """Publish measurements at the rate and watch the command stream until :attr:`stop` is set."""
        self.log(f"publishing legs/measured at {1.0 / self.period_s:.0f} Hz; brake after "
                 f"{self.timeout_s * 1e3:.0f} ms without a command; braked until the first command")
        seq = 0
        t_next = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            with self.lock:
                if self.last_cmd_time is not None and now - self.last_cmd_time > self.timeout_s:
                    self._brake(f"no command for {(now - self.last_cmd_time) * 1e3:.0f} ms")
                lengths = self.act.read()
                # t_s: the controller's clock at which this measurement holds: the last command's
                # time plus one control period; 0.0 before the first command
                t_s = 0.0 if self.cmd_t_s is None else self.cmd_t_s + CONTROL_PERIOD_S
                cmd_seq = self.cmd_seq
            seq += 1
            self.pub.put(encode_measured(lengths, cmd_seq, seq, t_s))
            self.published += 1
            t_next += self.period_s
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -10 * self.period_s:
                t_next = time.monotonic()      # far behind (the process was stopped): do not catch up
        with self.lock:
            self._brake("stopping")

    def close(self) -> None:
        self.sub.undeclare()
        self.pub.undeclare()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447", help="the local router (loopback only)")
    ap.add_argument("--rig", default="sim")
    ap.add_argument("--user", default=os.environ.get("MOTIONCUE_ZENOH_USER"),
                    help="zenoh user on a secured router (or MOTIONCUE_ZENOH_USER)")
    ap.add_argument("--password-file", default=None,
                    help="file holding the password (or MOTIONCUE_ZENOH_PASSWORD); never on the command line")
    ap.add_argument("--rate-hz", type=float, default=1000.0, help="measurement rate (Hz)")
    ap.add_argument("--command-timeout", type=float, default=0.05, help="brake after this long without a command (s)")
    ap.add_argument("--platform", choices=sorted(STROKES), default="full-size",
                    help="the shipped profile whose stroke the legs have (motioncue up's --platform; default full-size)")
    ap.add_argument("--start-length", type=float, default=None,
                    help="every leg's length at start (m, joint to joint; default: the profile's parked length)")
    ap.add_argument("--min-length", type=float, default=None, help="shortest leg length (m, joint to joint)")
    ap.add_argument("--max-length", type=float, default=None, help="longest leg length (m, joint to joint)")
    a = ap.parse_args(argv)
    stroke = STROKES[a.platform]
    a.start_length = stroke["parked_m"] if a.start_length is None else a.start_length
    a.min_length = stroke["min_m"] if a.min_length is None else a.min_length
    a.max_length = stroke["max_m"] if a.max_length is None else a.max_length
    if not _loopback(a.connect):
        print(f"ideal-driver: error: {a.connect!r} is not a loopback endpoint; connect to this host's router "
              "(it links to the other hosts)", file=sys.stderr)
        return 2
    if not (0 < a.rate_hz <= 10000 and 0 < a.command_timeout <= 1.0):
        print("ideal-driver: error: need 0 < --rate-hz <= 10000 and 0 < --command-timeout <= 1 s", file=sys.stderr)
        return 2
    password = os.environ.get("MOTIONCUE_ZENOH_PASSWORD")
    if a.password_file:
        try:
            with open(a.password_file) as f:
                password = f.read().strip()
        except OSError as exc:
            print(f"ideal-driver: error: cannot read the password file: {exc}", file=sys.stderr)
            return 2
    if (a.user is None) != (password is None):
        print("ideal-driver: error: give both a user and a password (or neither)", file=sys.stderr)
        return 2
    try:
        actuator = IdealActuator(a.start_length, a.min_length, a.max_length)
    except ValueError as exc:
        print(f"ideal-driver: error: {exc}", file=sys.stderr)
        return 2
    try:
        session = open_session(a.connect, a.user, password)
    except Exception as exc:  # noqa: BLE001 - zenoh raises its own error type
        who = f" as {a.user!r}" if a.user else " without a login"
        print(f"ideal-driver: error: cannot open a session to {a.connect}{who}: {exc} (no router there, or "
              "the router refused the login)", file=sys.stderr)
        return 3
    drv = Driver(session, actuator, a.rig, a.rate_hz, a.command_timeout)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: drv.stop.set())
    try:
        drv.run()
    finally:
        drv.close()
        session.close()
    drv.log(f"stopped: {drv.commands} commands applied, {drv.malformed} malformed dropped, "
            f"{drv.published} measurements published, {drv.brakes} brakes, {actuator.clamped} setpoints clamped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
