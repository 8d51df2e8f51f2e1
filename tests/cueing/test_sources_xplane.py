"""X-Plane's DATA rows (11 and 12) and RREF replies, built from the documented layouts: units, signs, refusals.

The axial and side g-load signs follow ArduPilot's mapping (x = +axial, y = +side); X-Plane's
DataRefs.txt does not state them and no X-Plane was at hand to check (docs/sources.md)."""

import math

import numpy as np
import pytest

from _support.packets import G, coordinated_turn, steady_climb, xp_data, xp_rows, xp_rref
from motioncue.cueing.sources import xplane
from motioncue.cueing.sources.packet import EULER, F, SAMPLE_SIZE, SIM_T, VC, W, PacketError

CASES = {
    "turn-right-30": coordinated_turn(math.radians(30), 60.0),
    "climb-8": steady_climb(math.radians(8)),
    "level-1g": {"phi": 0.0, "theta": 0.0, "f_mps2": (0.0, 0.0, -G), "expect_pqr": (0.0, 0.0, 0.0)},
}


def _motion(case):
    return dict(f_mps2=case["f_mps2"], pqr_rad_s=case["expect_pqr"],
                euler_rad=(case.get("phi", 0.0), case.get("theta", 0.0), 0.3))


@pytest.mark.parametrize("version", [11, 12])
@pytest.mark.parametrize("name", list(CASES))
def test_data_rows_give_the_motion(name, version):
    case = CASES[name]
    out = np.zeros(SAMPLE_SIZE)
    xplane.decode_data_into(xp_data(xp_rows(**_motion(case), version=version)), out, version)
    assert out[F] == pytest.approx(case["f_mps2"], abs=1e-5)
    assert out[W] == pytest.approx(case["expect_pqr"], abs=1e-6)
    assert out[EULER] == pytest.approx((case.get("phi", 0.0), case.get("theta", 0.0), 0.3), abs=1e-6)
    assert out[VC] == pytest.approx(100 * 0.514444) and out[SIM_T] == 10.0
    if name.startswith("turn"):
        assert out[4] > 0 and out[5] > 0 and out[2] < -G     # right turn: pitching and yawing right, > 1 g


def test_version_11_and_12_rate_rows_differ():
    rows = xp_rows(f_mps2=(0, 0, -G), pqr_rad_s=(0.1, 0.2, 0.3), euler_rad=(0, 0, 0), version=12)
    out = np.zeros(SAMPLE_SIZE)
    xplane.decode_data_into(xp_data(rows), out, 11)          # XP12 rows read as XP11: wrong order and unit
    assert not np.allclose(out[W], (0.1, 0.2, 0.3), atol=1e-3)


@pytest.mark.parametrize("buf, reason, match", [
    (xp_data({3: [1.0]}), "missing_rows", r"lacks row\(s\) 4 \(g-load\), 16 \(angular velocities\), 17"),
    (b"DATB\x00" + b"\0" * 36, "header", r"expected b'DATA'"),
    (b"DATA\x00" + b"\0" * 30, "short", r"not 5 \+ a multiple of 36"),
    (xp_data({4: [0, 0, 0, 0, math.nan, 0, 0], 16: [0, 0, 0], 17: [0, 0, 0]}), "nonfinite", r"non-finite or -999"),
    (xp_data({4: [0, 0, 0, 0, 1.0, 0], 16: [0, 0, 0], 17: [0, 0, 0]}), "nonfinite", r"-999"),
])
def test_data_refusals(buf, reason, match):
    with pytest.raises(PacketError, match=match) as e:
        xplane.decode_data_into(buf, np.zeros(SAMPLE_SIZE))
    assert e.value.reason == reason


def _rref_values(case):
    f, (p, q, r) = case["f_mps2"], case["expect_pqr"]
    idx = {slot: i for i, (_, slot, _) in enumerate(xplane.RREF_DATAREFS)}
    v = {"p": p, "q": q, "r": r, "g_nrml": -f[2] / G, "g_axil": f[0] / G, "g_side": f[1] / G,
         "phi": math.degrees(case.get("phi", 0.0)), "theta": math.degrees(case.get("theta", 0.0)), "psi": 17.0}
    return {idx[k]: x for k, x in v.items()}


@pytest.mark.parametrize("name", list(CASES))
def test_rref_replies_give_the_motion_even_when_split(name):
    case = CASES[name]
    pairs = list(_rref_values(case).items())
    dec = xplane.RrefDecoder()
    out = np.zeros(SAMPLE_SIZE)
    with pytest.raises(PacketError, match=r"no value yet for .*phi"):
        dec.decode_into(xp_rref(dict(pairs[:5])), out)          # the first half of the values
    dec.decode_into(xp_rref(dict(pairs[5:])), out)
    assert out[F] == pytest.approx(case["f_mps2"], abs=1e-5)
    assert out[W] == pytest.approx(case["expect_pqr"], abs=1e-6)
    assert out[EULER][:2] == pytest.approx((case.get("phi", 0.0), case.get("theta", 0.0)), abs=1e-6)


def test_rref_request_layout():
    r = xplane.rref_request(3, "sim/flightmodel/forces/g_nrml", 60)
    assert len(r) == 413 and r[:5] == b"RREF\x00" and int.from_bytes(r[5:9], "little") == 60
    assert int.from_bytes(r[9:13], "little") == 3 and r[13:].rstrip(b"\0") == b"sim/flightmodel/forces/g_nrml"
    assert len(xplane.rref_requests(60)) == len(xplane.RREF_DATAREFS)


def _capture_from_jsbsim(n: int = 240) -> tuple[list[bytes], object]:
    """X-Plane 12 DATA datagrams of the 737's turn at 60 Hz (every second JSBSim step), and the last state.

    A capture built in the documented layout from a JSBSim flight: no X-Plane was at hand."""
    from motioncue.cueing.fdm import FlightDynamics

    fdm = FlightDynamics("b737_turn_turbulence")
    packets, last = [], None
    try:
        fdm.reset()
        for k in range(2 * n):
            s = fdm.step()
            if k % 2:
                continue
            f, w, e = s.f_pilot_body_mps2, s.omega_body_rad_s, s.euler_rad
            packets.append(xp_data(xp_rows(f_mps2=tuple(f), pqr_rad_s=tuple(w), euler_rad=tuple(e), sim_t=s.t_s)))
            last = s.copy()
    finally:
        fdm.close()
    return packets, last


def _udp_bound(port: int) -> bool:
    from pathlib import Path

    for name in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        if any(int(ln.split()[1].rsplit(":", 1)[1], 16) == port for ln in lines if len(ln.split()) > 1):
            return True
    return False


@pytest.mark.wallclock
def test_probe_of_a_replayed_capture_reports_the_flight_in_si():
    import json
    import socket
    import subprocess
    import sys
    import threading
    import time

    packets, last = _capture_from_jsbsim()
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    stop = threading.Event()

    def replay():
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            t_wait = time.monotonic()                        # the probe binds first
            while not _udp_bound(port) and time.monotonic() - t_wait < 30 and not stop.is_set():
                time.sleep(0.05)
            t0 = time.monotonic()
            for i, b in enumerate(packets):
                if stop.is_set():
                    break
                tx.sendto(b, ("127.0.0.1", port))
                delay = t0 + (i + 1) / 60 - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
        finally:
            tx.close()

    th = threading.Thread(target=replay, daemon=True)
    th.start()
    try:
        r = subprocess.run([sys.executable, "-m", "motioncue", "source", "probe",
                            f"xplane:udp://127.0.0.1:{port}?version=12", "--duration", "8", "--json"],
                           capture_output=True, text=True, timeout=60)
    finally:
        stop.set()
        th.join(timeout=10)
    assert r.returncode == 0, r.stderr
    st = json.loads(r.stdout)
    assert st["accepted"] == len(packets) and st["refused"] == {}
    assert st["rate_hz"] == pytest.approx(60, rel=0.1)
    got = st["last"]
    assert [got["f_x_mps2"], got["f_y_mps2"], got["f_z_mps2"]] == pytest.approx(list(last.f_pilot_body_mps2), abs=1e-5)
    assert [got["p_rad_s"], got["q_rad_s"], got["r_rad_s"]] == pytest.approx(list(last.omega_body_rad_s), abs=1e-6)
    assert [got["roll_rad"], got["pitch_rad"]] == pytest.approx(list(last.euler_rad[:2]), abs=1e-6)
    assert got["roll_rad"] > 0.4 and got["f_z_mps2"] < -9.81       # the 737 in its 30-deg right bank
