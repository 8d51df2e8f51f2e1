"""A zenoh session that tries to join, listen or put, for tests/service/test_two_host.py.

Run inside a network namespace: ``python zprobe.py '{JSON}'``; prints one JSON line
``{"opened": bool, "error": str | null, "received": int, "put": int}``. Only zenoh and the
standard library: what a stranger on the motion network would have.

JSON keys: ``mode`` ("client" or "router"), ``connect`` (endpoints), ``tls`` (the
transport/link/tls section, or null), ``user`` and ``password_file`` (a login, or null),
``listen_key`` (subscribe to it and count samples), ``seconds`` (how long), ``put_key``,
``put_hex`` and ``put_count`` (put that payload that many times, 2 ms apart).
Multicast scouting and gossip are off; a router probe listens nowhere.
"""

import json
import sys
import time

import zenoh


def main() -> None:
    a = json.loads(sys.argv[1])
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(a["mode"]))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("connect/endpoints", json.dumps(a["connect"]))
    c.insert_json5("listen/endpoints", "[]")
    if a.get("tls"):
        c.insert_json5("transport/link/tls", json.dumps(a["tls"]))
    if a.get("user"):
        with open(a["password_file"]) as f:
            pw = f.read().strip()
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(a["user"]))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(pw))
    out = {"opened": False, "error": None, "received": 0, "put": 0}
    try:
        s = zenoh.open(c)
    except Exception as exc:  # noqa: BLE001 - refused: that is the answer
        out["error"] = str(exc)[:300]
        print(json.dumps(out), flush=True)
        return
    out["opened"] = True
    n = [0]

    def on_sample(_sample):
        n[0] += 1

    sub = s.declare_subscriber(a["listen_key"], on_sample) if a.get("listen_key") else None
    try:
        t0 = time.monotonic()
        if a.get("put_key"):
            pub = s.declare_publisher(a["put_key"])
            payload = bytes.fromhex(a["put_hex"])
            time.sleep(0.5)
            for _ in range(int(a.get("put_count", 1))):
                pub.put(payload)
                out["put"] += 1
                time.sleep(0.002)
            pub.undeclare()
        while time.monotonic() - t0 < float(a.get("seconds", 1.0)):
            time.sleep(0.05)
    finally:
        if sub is not None:
            sub.undeclare()
        s.close()
    out["received"] = n[0]
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
