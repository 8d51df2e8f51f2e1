"""Live sources through the whole zenoh service: FlightGear packets from JSBSim's own encoder in another
process (with garbage and a flood on the same port), and the zenoh example publisher."""

import csv
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from _support.packets import fg_packet
from motioncue.cueing.fdm import RecordedFlight
from motioncue.cueing.sources.replay import ReplaySource
from motioncue.cueing.perception import load_perception, perceive, simulator_motion
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.flight.inprocess import _forward_batch_safe, fly, log_csv_text
from motioncue.rig import load_rig
from motioncue.service.transport import free_port

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

ROOT = Path(__file__).resolve().parents[2]
FLIGHT_S = 12.0


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class _Cmd:
    """A process with stderr collected line by line; killed (with its group) on close."""

    def __init__(self, argv):
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True, cwd=ROOT)
        self.err: list[str] = []
        self.out: list[str] = []
        self._t = [threading.Thread(target=lambda s=s, l=l: [l.append(x.rstrip()) for x in s], daemon=True)
                   for s, l in ((self.proc.stderr, self.err), (self.proc.stdout, self.out))]
        for t in self._t:
            t.start()

    def wait_line(self, pattern, timeout_s):
        rx = re.compile(pattern)
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s and self.proc.poll() is None:
            if any(rx.search(x) for x in self.err):
                return True
            time.sleep(0.05)
        return any(rx.search(x) for x in self.err)

    def wait(self, timeout_s):
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def close(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            if self.wait(30) is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        for t in self._t:
            t.join(timeout=5)


def _log(path: Path) -> dict:
    with path.open() as f:
        rows = list(csv.reader(f))
    h = rows[0]
    data = np.array([[float(x) for x in r[:h.index("on_ground")]] for r in rows[1:]])
    return {c: data[:, i] for i, c in enumerate(h[:h.index("on_ground")])}


def _perceived_platform(log: dict, pl, pcfg) -> np.ndarray:
    """Perceived specific force and rate of the platform the legs achieved (FK of the measured lengths)."""
    legs = np.column_stack([log[f"leg{i}_m"] for i in range(1, 7)])
    guess = pl.neutral_abs + np.column_stack([log[k] for k in ("pose_x_m", "pose_y_m", "pose_z_m", "pose_roll_rad",
                                                               "pose_pitch_rad", "pose_yaw_rad")])
    poses, _ = _forward_batch_safe(pl, legs, guess)
    df, w = simulator_motion(poses, 1 / 120, np.asarray(pcfg.head_position_m), 9.80665)
    pf, pw = perceive(pcfg, df, w, 1 / 120)
    return np.column_stack([pf, pw])


def _flood(port: int, seconds: float, stop: threading.Event) -> int:
    """10 000 bad packets per second (byte-swapped, short, NaN, impossible) for ``seconds``."""
    bad = [fg_packet(endian="<"), fg_packet()[:200], fg_packet(phi=float("nan")), fg_packet(f_mps2=(0, 0, -500.0))]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    n, t0 = 0, time.monotonic()
    try:
        for burst in range(int(seconds * 100)):                 # 100 bursts of 100 packets per second
            if stop.is_set():
                break
            for i in range(100):
                s.sendto(bad[i % 4], ("127.0.0.1", port))
                n += 1
            delay = t0 + (burst + 1) * 0.01 - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    finally:
        s.close()
    return n


@pytest.fixture(scope="module")
def paper():
    rg = load_rig(platform="paper")
    return rg, load_perception(rg.profile.perception_path)


# the sender's sleep-paced 120 Hz against the fdm's is a timing measurement: alone (beside the other
# worker's tests, a clean clone's run saw 66 % of the periods one step on, against its 75 %)
@pytest.mark.wallclock
@pytest.mark.alone
def test_flightgear_packets_from_jsbsim_fly_like_the_scripted_flight(tmp_path, paper):
    rg, pcfg = paper
    udp = _free_udp_port()
    out = tmp_path / "fg"
    fly_cmd = _Cmd([sys.executable, "-m", "motioncue", "fly", "--source",
                    f"flightgear:udp://127.0.0.1:{udp}?end_after_s=1", "--platform", "paper", "--duration",
                    str(FLIGHT_S), "--connect", f"tcp/127.0.0.1:{free_port()}", "--out", str(out), "--no-plots"])
    sender = None
    stop = threading.Event()
    try:
        assert fly_cmd.wait_line(r"platform raised \(READY\)", 120), "\n".join(fly_cmd.err)
        sender = _Cmd([sys.executable, "examples/jsbsim_flightgear_sender.py", "c172_takeoff", "--port", str(udp),
                       "--rate", "120", "--duration", str(FLIGHT_S + 3)])
        assert fly_cmd.wait_line(r"engaged: the platform follows", 30), "\n".join(fly_cmd.err)
        time.sleep(3.0)
        sent = _flood(udp, 1.0, stop)
        assert fly_cmd.wait(90) == 0, "\n".join(fly_cmd.err)
    finally:
        stop.set()
        fly_cmd.close()
        if sender is not None:
            sender.close()
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["limit_violations"] == 0 and summary["max_abs_voltage_v"] <= rg.design.config.voltage_limit_v
    st = summary["source_status"]
    assert summary["source"].startswith("flightgear:") and st["rate_hz"] == pytest.approx(120, rel=0.1)
    refused = sum(st["refused"].values())
    assert refused >= sent * 0.5 and {"byte_order", "short"} <= set(st["refused"]) | {"flood"}, st
    assert any("controller stopped in mode PARKED" in x for x in fly_cmd.err), "\n".join(fly_cmd.err)
    # 1. the source: every aircraft sample the fdm published is one JSBSim sent (to the packet's float32
    # precision), in the order it was sent. The fdm samples the newest packet at its own 120 Hz, so a
    # packet may be held for two periods or skipped where the sender's clock and the fdm's drift past
    # each other (or during the flood's second), never invented, reordered or altered. Matched on the
    # specific force; the rates JSBSim's FGOutputFG writes (Euler rates, turned back into p, q, r by the
    # decoder) are those of the step after the one its accelerations come from (measured: 6e-5 rad/s
    # to the next step's, up to 7e-3 to the same step's), so they are checked against that step
    rec = RecordedFlight.record("c172_takeoff", max_duration_s=FLIGHT_S + 4)
    ref_f = np.array([x.f_pilot_body_mps2 for x in rec.states])
    ref_w = np.array([x.omega_body_rad_s for x in rec.states])
    a = _log(out / "log.csv")
    got_f = np.column_stack([a[k] for k in ("f_x_mps2", "f_y_mps2", "f_z_mps2")])
    got_w = np.column_stack([a[k] for k in ("p_rad_s", "q_rad_s", "r_rad_s")])
    j, steps = 0, []
    for i in range(len(got_f)):                       # the next sent sample it equals, searching forward only
        d = np.abs(ref_f[j:j + 120 if i else None] - got_f[i]).max(axis=1)   # the log's t_s is the fdm's clock
        assert d.min() < 1e-5, f"published sample {i} (t {a['t_s'][i]:.3f} s) is none JSBSim sent after the last"
        k = j + int(np.argmax(d < 1e-5))
        steps.append(k - j)
        j = k
        assert np.abs(got_w[i] - ref_w[min(k + 1, len(ref_w) - 1)]).max() < 2e-4, (i, got_w[i], ref_w[k:k + 2])
    steps = np.array(steps[1:])
    # a Python sender's sleep-paced 120 Hz against the fdm's: measured 85-93 % of the periods one step on
    assert np.mean(steps == 1) > 0.75 and steps.max() <= 60, np.bincount(steps)   # the flood may skip 0.5 s
    # 2. the chain: the platform's achieved perceived cues in real time agree with the same aircraft
    # samples (the log's) flown in process
    ref_path = tmp_path / "ref.csv"
    replay = RecordedFlight.from_source(ReplaySource(out / "log.csv"))
    wo = make_washout(load_washout_config(str(rg.profile.washout_path)), replay.dt_s, rg.platform)
    ref_path.write_text(log_csv_text(fly(replay, wo, rg.design, rg.platform)))
    b = _log(ref_path)
    assert np.array_equal(a["f_x_mps2"], b["f_x_mps2"])                   # the same input, row for row
    pa, pb = _perceived_platform(a, rg.platform, pcfg), _perceived_platform(b, rg.platform, pcfg)
    sl = slice(int(2.0 * 120), len(pa))                 # after the 1 s engagement blend
    nrmse = np.sqrt(np.mean((pa[sl] - pb[sl]) ** 2, axis=0)) / np.maximum(np.ptp(pb[sl], axis=0), 1e-3)
    print("held/skipped", np.bincount(steps), "nrmse", np.round(nrmse, 4))
    # real time is not lockstep: a target a little late is applied a period later, and the cues are the
    # measured legs differentiated twice. Measured on this input, idle and loaded 2-core VM: x 0.027-0.093,
    # z 0.006-0.013, pitch 0.009-0.031 (y, roll, yaw: no cue). A unit or frame error gives about 1
    assert np.all(nrmse <= 0.15), nrmse


@pytest.mark.wallclock
def test_probe_sees_the_zenoh_example_publisher(tmp_path):
    import json

    from _support.net import start_router, stop_process

    router, ep, _ = start_router(tmp_path / "router.log")
    pub = None
    try:
        pub = _Cmd([sys.executable, "examples/aircraft_state_publisher.py", "--connect", ep, "--duration", "20"])
        r = subprocess.run([sys.executable, "-m", "motioncue", "source", "probe", "zenoh", "--connect", ep,
                            "--duration", "2", "--json"], capture_output=True, text=True, timeout=60, cwd=ROOT)
        assert r.returncode == 0, r.stderr
        st = json.loads(r.stdout)
        assert st["packets"] > 100 and st["refused"] == {} and st["rate_hz"] == pytest.approx(120, rel=0.15)
        assert st["age_ms"] < 100 and st["last"]["f_z_mps2"] <= -9.80
    finally:
        if pub is not None:
            pub.close()
        stop_process(router)


@pytest.mark.wallclock
def test_probe_counts_byte_swapped_and_short_flightgear_packets():
    import json

    udp = _free_udp_port()
    stop = threading.Event()

    def send():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            for k in range(400):                       # 60 Hz for at most ~6.7 s
                if stop.is_set():
                    break
                pkt = fg_packet(endian="<") if k % 10 == 0 else fg_packet()[:100] if k % 10 == 1 else fg_packet()
                s.sendto(pkt, ("127.0.0.1", udp))
                time.sleep(1 / 60)
        finally:
            s.close()

    th = threading.Thread(target=send, daemon=True)
    th.start()
    try:
        r = subprocess.run([sys.executable, "-m", "motioncue", "source", "probe", f"flightgear:udp://127.0.0.1:{udp}",
                            "--duration", "2", "--json"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    finally:
        stop.set()
        th.join(timeout=10)
    assert r.returncode == 0, r.stderr
    st = json.loads(r.stdout)
    assert {"packets", "rate_hz", "jitter_ms", "age_ms", "refused", "last"} <= set(st)
    assert set(st["refused"]) == {"byte_order", "short"} and st["accepted"] > 40
    assert st["last"]["f_z_mps2"] == pytest.approx(-9.80665, abs=1e-4) and st["last"]["p_rad_s"] == 0.0


def _sender_with_faults(port: int, stop: threading.Event, log: list) -> None:
    """A simulator at 60 Hz that turns, goes silent for 1 s, turns again, is reset to another place and
    attitude, then pauses (frozen packets) for 2 s, then quits."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    phases = [(3.0, "turn"), (1.0, "silent"), (3.0, "turn"), (2.5, "jumped"), (2.0, "paused")]
    frozen = None
    try:
        t0 = time.monotonic()
        k = 0
        for dur, name in phases:
            log.append((name, time.monotonic()))
            t_end = time.monotonic() + dur
            while time.monotonic() < t_end and not stop.is_set() and k < 5000:
                k += 1
                t = time.monotonic() - t0
                if name == "turn":
                    pkt = fg_packet(phi=0.3, psidot=0.05, f_mps2=(0.3, 0.0, -10.2), cur_time=int(t * 1000))
                elif name == "jumped":
                    pkt = fg_packet(phi=-0.3, psidot=-0.05, lat=0.61, f_mps2=(-0.3, 0.0, -10.2), cur_time=int(t * 1000))
                elif name == "paused":
                    frozen = frozen or pkt
                    pkt = frozen
                else:
                    pkt = None
                if pkt is not None:
                    s.sendto(pkt, ("127.0.0.1", port))
                time.sleep(1 / 60)
    finally:
        s.close()


@pytest.mark.wallclock
def test_silence_jump_and_pause_fade_and_reengage_inside_the_limits(tmp_path):
    import json

    from motioncue.service import wire
    from motioncue.service.transport import Fifo, Keys, open_session, reachable

    udp, zport = _free_udp_port(), free_port()
    ep = f"tcp/127.0.0.1:{zport}"
    out, logs = tmp_path / "fg", tmp_path / "logs"
    # the flight ends 2 s after the last packet: longer than the 1 s silence it must ride through
    fly_cmd = _Cmd([sys.executable, "-m", "motioncue", "fly", "--source", f"flightgear:udp://127.0.0.1:{udp}?end_after_s=2",
                    "--platform", "paper", "--connect", ep, "--out", str(out), "--no-plots", "--stage-logs", str(logs)])
    stop, phases = threading.Event(), []
    th = threading.Thread(target=_sender_with_faults, args=(udp, stop, phases), daemon=True)
    session = sub = None
    cmds = Fifo()
    try:
        assert fly_cmd.wait_line(r"platform raised \(READY\)", 120), "\n".join(fly_cmd.err)
        t_wait = time.monotonic()
        while not reachable(ep) and time.monotonic() - t_wait < 10:
            time.sleep(0.1)
        session = open_session("client", [ep])
        sub = session.declare_subscriber(Keys("sim").legs_command, cmds)
        th.start()
        assert fly_cmd.wait(90) == 0, "\n".join(fly_cmd.err)
    finally:
        stop.set()
        if th.ident is not None:
            th.join(timeout=20)
        if sub is not None:
            sub.undeclare()
            session.close()
        fly_cmd.close()
    modes = []
    for b in cmds.drain():
        m = wire.decode(b)[1].mode
        if not modes or modes[-1] != m:
            modes.append(m)
    names = [m.name for m in modes]
    # engaged on the turn; faded in the silence and after the reset; engaged again after each
    seq = "".join("E" if n == "ENGAGED" else "F" if n == "FADING" else "" for n in names)
    assert "EFEFE" in seq.replace("EE", "E").replace("FF", "F"), names
    summary = json.loads((out / "summary.json").read_text())
    assert summary["limit_violations"] == 0, summary["limit_violations_by_kind"]
    st = summary["source_status"]
    assert st["jumps"] >= 1 and st["restarts"] >= 3 and st["frozen"] >= 60, st
    washout_log = (logs / "washout.log").read_text()
    assert washout_log.count("the washout restarts from the new state") >= 2, washout_log
    fdm_log = (logs / "fdm.log").read_text()
    assert "jump (position jumped" in fdm_log or "jump (attitude stepped" in fdm_log, fdm_log
    assert "silent for 2 s after sending: the flight ends" in fdm_log


def test_a_replay_over_zenoh_in_lockstep_flies_the_recorded_leg_commands(tmp_path, paper):
    from _support.net import start_router, stop_process
    from motioncue.cueing.sources import parse_source
    from motioncue.cueing.sources.replay import ReplaySource
    from motioncue.flight.zenoh_runner import fly_zenoh

    rg, _ = paper
    rec = RecordedFlight.record("c172_takeoff", max_duration_s=3.0)
    wo = lambda: make_washout(load_washout_config(str(rg.profile.washout_path)), rec.dt_s, rg.platform)  # noqa: E731
    a = fly(rec, wo(), rg.design, rg.platform)
    path = tmp_path / "log.csv"
    path.write_text(log_csv_text(a))
    src = ReplaySource(path)
    router, ep, _ = start_router(tmp_path / "router.log")
    try:
        b = fly_zenoh(src.scenario, str(rg.profile.washout_path), rg.design, rg.platform, lockstep=True, endpoint=ep,
                      platform="paper", source=parse_source(f"replay:{path}"), timing=(src.dt_s, src.end_time_s))
    finally:
        stop_process(router)
    assert len(a.t) == len(b.t) and a.u_ctrl.shape == b.u_ctrl.shape
    for f in ("f_body", "w_body", "leg_target"):          # the replayed motion and the clamp's targets: exact
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    # the voltages as closely as a scripted flight's lockstep run matches in-process (test_zenoh.py)
    assert np.max(np.abs(a.u_ctrl - b.u_ctrl)) <= 1e-9


@pytest.mark.wallclock
def test_up_with_a_flightgear_source_engages_fades_when_it_stops_and_parks(tmp_path):
    from motioncue.service import wire
    from motioncue.service.transport import Fifo, Keys, open_session, reachable

    udp, zport = _free_udp_port(), free_port()
    ep = f"tcp/127.0.0.1:{zport}"
    up = _Cmd([sys.executable, "-m", "motioncue", "up", "--source", f"flightgear:udp://127.0.0.1:{udp}",
               "--platform", "paper", "--connect", ep])
    sender = session = sub = None
    cmds = Fifo()
    try:
        assert up.wait_line(r"controller: READY", 120), "\n".join(up.err)
        t_wait = time.monotonic()
        while not reachable(ep) and time.monotonic() - t_wait < 10:
            time.sleep(0.1)
        session = open_session("client", [ep])
        sub = session.declare_subscriber(Keys("sim").legs_command, cmds)
        sender = _Cmd([sys.executable, "examples/jsbsim_flightgear_sender.py", "c172_takeoff", "--port", str(udp),
                       "--duration", "6"])
        assert up.wait_line(r"controller: ENGAGED", 30), "\n".join(up.err)
        assert sender.wait(60) == 0
        assert up.wait_line(r"controller: FADING", 10), "\n".join(up.err)      # the simulator stopped
        os.killpg(up.proc.pid, signal.SIGINT)
        assert up.wait(60) == 130, "\n".join(up.err)
    finally:
        if sub is not None:
            sub.undeclare()
            session.close()
        if sender is not None:
            sender.close()
        up.close()
    modes = [wire.decode(b)[1].mode for b in cmds.drain()]
    assert modes and modes[-1] == wire.Mode.PARKED, [m.name for m in modes[-5:]]
    assert any("fdm: " in x and "exited" in x for x in up.err) is False      # the source never killed the stage
