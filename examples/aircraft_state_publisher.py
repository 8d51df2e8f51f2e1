"""Publish aircraft motion on motioncue/{rig}/aircraft/state yourself: the ``zenoh`` source.

Uses only eclipse-zenoh and the standard library (docs/wire-format.md has the layout). It flies a
synthetic profile at 120 Hz: level flight (1 g), a roll into a 30 deg coordinated right turn, the
turn, and the roll back out, with the specific force and body rates physics gives:

    motioncue up --source zenoh &
    python3 examples/aircraft_state_publisher.py --duration 30

Connects as a client to tcp/127.0.0.1:7447 with multicast scouting off (loopback only).
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
import time

import zenoh

G = 9.80665
HEADER = struct.Struct("<2sBBIQdd")        # magic, version, type, payload length, seq, t_s, wall time
PAYLOAD = struct.Struct("<15d")            # f(3), omega(3), omega_dot(3), euler(3), h_agl, vc, on_ground
AIRCRAFT_STATE = 1


def motion(t: float, speed_mps: float = 60.0) -> tuple:
    """(f_pilot_body_mps2, omega_body_rad_s, euler_rad) of the profile at ``t`` (s)."""
    ramp = min(max((t - 5.0) / 5.0, 0.0), 1.0) - min(max((t - 20.0) / 5.0, 0.0), 1.0)
    bank = math.radians(30.0) * (0.5 - 0.5 * math.cos(math.pi * ramp))
    omega = G * math.tan(bank) / speed_mps            # turn rate of a coordinated turn
    f = (0.0, 0.0, -G / math.cos(bank))
    return f, (0.0, omega * math.sin(bank), omega * math.cos(bank)), (bank, 0.0, 0.0)


def encode(seq: int, t: float) -> bytes:
    f, w, e = motion(t)
    payload = PAYLOAD.pack(*f, *w, 0.0, 0.0, 0.0, *e, 300.0, 60.0, 0.0)
    return HEADER.pack(b"MC", 1, AIRCRAFT_STATE, PAYLOAD.size, seq, t, time.time()) + payload


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--rig", default="sim")
    ap.add_argument("--duration", type=float, default=30.0)
    a = ap.parse_args(argv)
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    pub = session.declare_publisher(f"motioncue/{a.rig}/aircraft/state")
    t0, k = time.perf_counter(), 0
    try:
        while k / 120.0 <= a.duration:
            delay = t0 + k / 120.0 - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            pub.put(encode(k + 1, k / 120.0))
            k += 1
    except KeyboardInterrupt:
        pass
    finally:
        pub.undeclare()
        session.close()
    print(f"published {k} aircraft states on motioncue/{a.rig}/aircraft/state", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
