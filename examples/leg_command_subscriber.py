#!/usr/bin/env python3
"""Subscribe to motioncue leg commands with nothing but eclipse-zenoh and the standard library.

Decodes LEGS_COMMAND by the documented byte layout (docs/wire-format.md), e.g. for a
hardware driver or a visualiser written outside motioncue:

    python3 examples/leg_command_subscriber.py --connect tcp/127.0.0.1:7447 --count 10
"""

import argparse
import json
import struct
import time

import zenoh

HEADER = struct.Struct("<2sBBIQdd")         # magic, version, type, payload length, seq, t_s, wall_time_s
LEGS_COMMAND = struct.Struct("<6d6dQII")    # lengths_m, voltages_v, target_seq, mode, flags
MODES = ["parked", "raising", "ready", "engaged", "fading", "parking", "estop"]


def decode(buf: bytes):
    if len(buf) != HEADER.size + LEGS_COMMAND.size:
        raise ValueError(f"wrong size {len(buf)}")
    magic, version, mtype, size, seq, t_s, wall = HEADER.unpack_from(buf)
    if magic != b"MC" or version != 1 or mtype != 4 or size != LEGS_COMMAND.size:
        raise ValueError(f"not a version-1 LEGS_COMMAND (magic {magic!r}, version {version}, type {mtype})")
    v = LEGS_COMMAND.unpack_from(buf, HEADER.size)
    return {"seq": seq, "t_s": t_s, "wall_time_s": wall, "lengths_m": list(v[0:6]), "voltages_v": list(v[6:12]),
            "target_seq": v[12], "mode": MODES[v[13]] if v[13] < len(MODES) else v[13], "flags": v[14]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--rig", default="sim")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--timeout", type=float, default=30.0)
    a = ap.parse_args()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")   # loopback only, never multicast
    conf.insert_json5("scouting/gossip/enabled", "false")
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(f"motioncue/{a.rig}/legs/command", zenoh.handlers.FifoChannel(4096))
        n, t0 = 0, time.monotonic()
        while n < a.count and time.monotonic() - t0 < a.timeout:
            s = sub.try_recv()
            if s is None:
                time.sleep(0.001)
                continue
            try:
                print(json.dumps(decode(s.payload.to_bytes())))
                n += 1
            except ValueError as exc:
                print(f"skipped a malformed sample: {exc}")
        sub.undeclare()


if __name__ == "__main__":
    main()
