"""Chain latency across two hosts (open and TLS) next to one host, in network namespaces.

    sudo PYTHONPATH=src python3 tools/two_host_latency.py [--setup one-host|open|tls ...] [--seconds 8] [--json]

Measures what ``motioncue bench`` calls the chain latency: from an aircraft state published
at 120 Hz (a sender standing in for the fdm stage, replaying the default scenario) to the
first leg command carrying that state's sequence number (``target_seq``) at a subscriber on
the motion host (where a driver listens). The sender runs on the sim host, the receiver on
the motion host; both timestamp with ``time.perf_counter`` (CLOCK_MONOTONIC, one clock for
every network namespace), so the two are comparable without clock synchronisation.

Setups (docs/performance.md quotes this script's output):
- ``one-host``: one router and every stage in one namespace, on loopback (as ``motioncue up``);
- ``open``: the documented split with deploy/zenoh/sim-host.json5 and motion-host.json5
  (plain TCP between the routers over a veth pair);
- ``tls``: the same split with deploy/zenoh/*-secure.json5 (mutual TLS, logins, allow-list)
  and certificates from ``motioncue certs``' module.

Needs root (network namespaces). Each setup takes about 15-25 s; everything it starts is
stopped and the namespaces deleted, also on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # tests/_support/twohost.py: the test rig


# ---------------------------------------------------------------- the two probe processes
def _open(args: dict):
    from motioncue.service.transport import open_session

    auth = {}
    if args.get("user"):
        auth = {"user": args["user"], "password": Path(args["password_file"]).read_text().strip()}
    return open_session("client", ["tcp/127.0.0.1:7447"], **auth)


def run_sender(args: dict) -> None:
    """Publish aircraft states at 120 Hz once the controller is READY; write their send times."""
    import zenoh

    from motioncue.cueing.fdm import FlightDynamics
    from motioncue.service import wire
    from motioncue.service.transport import Keys, Latest

    keys = Keys("sim")
    s = _open(args)
    cmds = Latest()
    sub = s.declare_subscriber(keys.legs_command, cmds)
    t0 = time.monotonic()
    ready = False
    while not ready and time.monotonic() - t0 < 120:
        b = cmds.take()
        if b is not None:
            try:
                ready = wire.decode(b)[1].mode in (wire.Mode.READY, wire.Mode.ENGAGED)
            except wire.WireError:
                pass
        time.sleep(0.01)
    sub.undeclare()                     # as the fdm stage: no 1 kHz traffic back to the sim host
    if not ready:
        raise SystemExit("the controller never reported READY")
    pub = s.declare_publisher(keys.aircraft_state, congestion_control=zenoh.CongestionControl.BLOCK, express=True,
                              priority=zenoh.Priority.REAL_TIME)
    fdm = FlightDynamics(None)
    fdm.reset()
    n = int(float(args["seconds"]) * 120)
    sent = []
    t_start = time.perf_counter()
    for k in range(1, n + 1):
        st = fdm.step()
        if st is None:
            break
        msg = wire.AircraftState(st.f_pilot_body_mps2, st.omega_body_rad_s, st.omega_dot_body_rad_s2, st.euler_rad,
                                 st.h_agl_m, st.vc_mps, st.on_ground)
        buf = wire.encode(msg, k, st.t_s)
        delay = t_start + k / 120.0 - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        sent.append((k, time.perf_counter()))
        pub.put(buf)
    time.sleep(0.3)
    fdm.close()
    pub.undeclare()
    s.close()
    Path(args["out"]).write_text(json.dumps(sent))


def run_receiver(args: dict) -> None:
    """Timestamp the first leg command of every target_seq until told to stop; write the times."""
    from motioncue.service import wire
    from motioncue.service.transport import Keys

    keys = Keys("sim")
    s = _open(args)
    got: dict[int, float] = {}
    lock = threading.Lock()

    def on_command(smp):              # on zenoh's thread, timestamp first
        t = time.perf_counter()
        try:
            c = wire.decode(smp.payload.to_bytes())[1]
        except wire.WireError:
            return
        with lock:
            got.setdefault(c.target_seq, t)

    sub = s.declare_subscriber(keys.legs_command, on_command)
    stop = Path(args["stop"])
    t0 = time.monotonic()
    while not stop.exists() and time.monotonic() - t0 < 300:
        time.sleep(0.05)
    sub.undeclare()
    s.close()
    with lock:
        Path(args["out"]).write_text(json.dumps(sorted(got.items())))


# ---------------------------------------------------------------- orchestration
def _pct(lat_s) -> dict:
    import numpy as np

    x = np.asarray(lat_s, float) * 1e6
    return {"n": int(x.size), "p50_us": float(np.percentile(x, 50)), "p90_us": float(np.percentile(x, 90)),
            "p99_us": float(np.percentile(x, 99)), "max_us": float(x.max())}


def measure(setup: str, seconds: float, workdir: Path) -> dict:
    """Run one setup and return the chain latency statistics (us)."""
    from tests._support.twohost import MOTION, SIM, NetnsPair, TwoHostDeployment

    ns = NetnsPair(f"l{setup[0]}{os.getpid() % 100000}")
    dep = TwoHostDeployment(ns, workdir / setup, secure=setup == "tls")
    here = str(Path(__file__).resolve())
    out_s, out_r, stop = workdir / setup / "sent.json", workdir / setup / "got.json", workdir / setup / "stop"
    load0 = os.getloadavg()
    try:
        ns.create()
        dep.prepare()
        if setup == "one-host":
            dep.start_router(MOTION)
            hosts = {"plant": MOTION, "controller": MOTION, "kinematics": MOTION, "washout": MOTION}
        else:
            dep.start_routers()
            hosts = {"plant": MOTION, "controller": MOTION, "kinematics": SIM, "washout": SIM}
        for st, h in hosts.items():
            dep.start_stage(h, st)
        dep.wait_up(list(hosts), 120.0)
        sim_host = MOTION if setup == "one-host" else SIM
        rx = dep.start("receiver", MOTION, [here, "recv", json.dumps(
            {"out": str(out_r), "stop": str(stop), **_login(dep, MOTION, "observer")})])
        tx = dep.start("sender", sim_host, [here, "send", json.dumps(
            {"out": str(out_s), "seconds": seconds,
             **_login(dep, sim_host, "fdm")})])
        tx.wait(timeout=seconds + 150)
        if tx.returncode != 0:
            raise RuntimeError(f"sender failed:\n{dep.log_tail('sender')}")
        stop.touch()
        rx.wait(timeout=30)
        if rx.returncode != 0:
            raise RuntimeError(f"receiver failed:\n{dep.log_tail('receiver')}")
    finally:
        dep.close()
        ns.delete()
    sent = dict(json.loads(out_s.read_text()))
    got = dict(json.loads(out_r.read_text()))
    lat = [got[k] - t for k, t in sorted(sent.items()) if k > 24 and k in got]      # 0.2 s of warm-up left out
    r = {"setup": setup, "seconds": seconds, "states_sent": len(sent), "matched": len(lat), **_pct(lat),
         "loadavg_1min_before_after": [round(load0[0], 2), round(os.getloadavg()[0], 2)]}
    return r


def _login(dep, host: str, user: str) -> dict:
    """The probe's login on ``host`` in the TLS setup (its user is in that host's credentials)."""
    if not dep.secure:
        return {}
    return {"user": user, "password_file": str(dep.password_file(host, user))}


def main() -> None:
    """Command line: run the probes (send/recv, inside a namespace) or the measurement."""
    if len(sys.argv) > 2 and sys.argv[1] in ("send", "recv"):
        (run_sender if sys.argv[1] == "send" else run_receiver)(json.loads(sys.argv[2]))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--setup", action="append", choices=["one-host", "open", "tls"],
                    help="setup(s) to measure (default: all three, in that order)")
    ap.add_argument("--seconds", type=float, default=8.0, help="seconds of 120 Hz states per setup")
    ap.add_argument("--json", action="store_true", help="print one JSON object per setup")
    a = ap.parse_args()
    from tests._support.twohost import NetnsPair, netns_unavailable

    why = netns_unavailable()
    if why:
        raise SystemExit(f"two_host_latency: {why}")
    NetnsPair.remove_stale()
    with tempfile.TemporaryDirectory(prefix="mc-latency-") as tmp:
        for setup in a.setup or ["one-host", "open", "tls"]:
            r = measure(setup, a.seconds, Path(tmp))
            if a.json:
                print(json.dumps(r), flush=True)
            else:
                print(f"{setup:9s} chain state->command p50 {r['p50_us']:6.0f} us  p90 {r['p90_us']:6.0f} us  "
                      f"p99 {r['p99_us']:6.0f} us  max {r['max_us']:6.0f} us  ({r['matched']} of {r['states_sent']} "
                      f"states; load {r['loadavg_1min_before_after']})", flush=True)


if __name__ == "__main__":
    main()
