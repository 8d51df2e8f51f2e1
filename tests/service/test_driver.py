"""The driver's contract (docs/driver.md) and the shipped ideal-actuator driver (issue 18.4).

``examples/ideal_actuator_driver.py`` runs as a separate process against a router on loopback
(a free port, scouting off): it measures before the first command, follows commands, brakes on
a command timeout and on a measurement-lost e-stop, drops malformed commands, logs in to a
secured router; with ``motioncue up --no-plant`` the platform engages, and when the driver
stops, the controller commands 0 V in mode ESTOP. Every wait is bounded; every process is
stopped by the test that started it, also on failure.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from motioncue.rig import load_rig
from motioncue.service import wire
from motioncue.service.transport import Fifo, Keys, free_port, open_session, reachable

from _support.net import wait_for

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

ROOT = Path(__file__).resolve().parents[2]
DRIVER = ROOT / "examples" / "ideal_actuator_driver.py"
KEYS = Keys("sim")
FLAG_MEASUREMENT_LOST = 2          # written out, as a driver outside motioncue would (wire.FLAG_MEASUREMENT_LOST)


def _wait(pred, timeout_s, step=0.02):
    return wait_for(pred, timeout_s, step)


def _stop(proc, sig=signal.SIGINT, timeout_s=15.0):
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


def _popen(argv, log: Path, env=None):
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=log.open("w"), stdin=subprocess.DEVNULL,
                            env=env, start_new_session=True)


def _driver(ep, log: Path, *extra, env=None):
    return _popen([sys.executable, str(DRIVER), "--connect", ep, *extra], log, env)


class Rx:
    """Every sample of one key, decoded (malformed ones dropped)."""

    def __init__(self, session, key):
        self.fifo = Fifo()
        self.sub = session.declare_subscriber(key, self.fifo)
        self.got = []

    def pump(self):
        for b in self.fifo.drain():
            try:
                self.got.append(wire.decode(b))
            except wire.WireError:
                pass
        return self.got

    def fresh(self, timeout_s=5.0, n=1):
        """Wait for n new samples; return them."""
        start = len(self.pump())
        _wait(lambda: len(self.pump()) >= start + n, timeout_s)
        return self.got[start:]


@pytest.fixture
def router(tmp_path):
    ep = f"tcp/127.0.0.1:{free_port()}"
    proc = _popen([sys.executable, "-m", "motioncue", "router", "--listen", ep], tmp_path / "router.log")
    try:
        assert _wait(lambda: reachable(ep), 20.0), "the router did not come up"
        yield ep
    finally:
        _stop(proc)


def _cmd(seq, lengths, mode=wire.Mode.ENGAGED, flags=0, t_s=None, volts=None):
    v = np.zeros(6) if volts is None else volts
    return wire.encode(wire.LegsCommand(np.asarray(lengths, float), v, seq, mode, flags), seq,
                       seq * 1e-3 if t_s is None else t_s)


@pytest.mark.wallclock
def test_the_driver_measures_before_any_command_follows_commands_and_brakes_on_timeout(router, tmp_path):
    ep = router
    log = tmp_path / "driver.log"
    drv = _driver(ep, log, "--platform", "paper", "--command-timeout", "0.05", "--start-length", "0.27")
    s = None
    try:
        s = open_session("client", [ep])
        meas = Rx(s, KEYS.legs_measured)
        # 1. before any command: measurements of the starting lengths, command_seq 0, t_s 0.0
        first = meas.fresh(20.0, n=50)
        assert len(first) >= 50, log.read_text()
        for h, m in first:
            assert h.type == wire.MsgType.LEGS_MEASURED and m.command_seq == 0 and h.t_s == 0.0
            assert np.array_equal(m.lengths_m, np.full(6, 0.27))
        seqs = [h.seq for h, _ in first]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)            # the driver's own counter
        # 2. commands are applied: the legs go to the setpoints; the measurement names the command
        pub = s.declare_publisher(KEYS.legs_command)
        assert _wait(lambda: pub.matching_status.matching, 10.0)
        target = np.array([0.30, 0.31, 0.32, 0.33, 0.34, 0.35])
        for k in range(1, 41):
            pub.put(_cmd(k, target, t_s=2.0 + k * 1e-3))
            time.sleep(0.002)
        got = meas.fresh(5.0, n=20)
        h, m = got[-1]
        assert np.array_equal(m.lengths_m, target) and m.command_seq == 40
        assert h.t_s == pytest.approx(2.0 + 40e-3 + 1e-3)                     # the command's t_s + one period
        # 3. no command for longer than the timeout: the brake engages, the legs hold
        assert _wait(lambda: "BRAKE: no command for" in log.read_text(), 5.0), log.read_text()
        gap_ms = int(re.search(r"BRAKE: no command for (\d+) ms", log.read_text()).group(1))
        assert gap_ms >= 50                                                     # not before the timeout
        held = meas.fresh(5.0, n=20)
        assert all(np.array_equal(mm.lengths_m, target) for _, mm in held)
        # 4. commands again: released, following
        target2 = target - 0.02
        for k in range(41, 61):
            pub.put(_cmd(k, target2))
            time.sleep(0.002)
        assert _wait(lambda: "brake released at command 41" in log.read_text(), 5.0), log.read_text()
        _, m = meas.fresh(5.0, n=20)[-1]
        assert np.allclose(m.lengths_m, target2, atol=0) and m.command_seq == 60
        # 5. malformed commands are dropped (wrong size, NaN, unknown mode), the legs do not move
        bad = _cmd(61, target)
        nan = bytearray(_cmd(62, np.full(6, 0.4)))
        nan[32:40] = np.float64(np.nan).tobytes()
        mode9 = bytearray(_cmd(63, np.full(6, 0.4)))
        mode9[32 + 104:32 + 108] = (9).to_bytes(4, "little")
        for b in (bad[:-1], bytes(nan), bytes(mode9), b"MC", b""):
            pub.put(b)
        time.sleep(0.2)
        _, m = meas.fresh(5.0, n=10)[-1]
        assert np.array_equal(m.lengths_m, target2) and m.command_seq == 60
        assert _wait(lambda: log.read_text().count("dropped a malformed command") >= 3, 5.0)
        # 6. setpoints beyond the stroke are clamped to it
        pub.put(_cmd(64, [0.7, 0.2, 0.4, 0.4, 0.4, 0.4]))
        _wait(lambda: meas.fresh(1.0)[-1][1].command_seq == 64, 5.0)
        _, m = meas.fresh(5.0)[-1]
        assert np.array_equal(m.lengths_m, [0.60, 0.25, 0.4, 0.4, 0.4, 0.4])
        # 7. measurement-lost e-stop from the controller: brake, the setpoints are not followed
        for k in range(65, 70):
            pub.put(_cmd(k, np.full(6, 0.45), mode=wire.Mode.ESTOP, flags=FLAG_MEASUREMENT_LOST))
            time.sleep(0.002)
        assert _wait(lambda: "BRAKE: the controller lost the measurements" in log.read_text(), 5.0)
        _, m = meas.fresh(5.0, n=10)[-1]
        assert np.array_equal(m.lengths_m, [0.60, 0.25, 0.4, 0.4, 0.4, 0.4])
        # ... while an e-stop DESCENT (no flag) is followed
        for k in range(70, 75):
            pub.put(_cmd(k, np.full(6, 0.3), mode=wire.Mode.ESTOP))
            time.sleep(0.002)
        _wait(lambda: meas.fresh(1.0)[-1][1].command_seq == 74, 5.0)
        assert np.array_equal(meas.fresh(5.0)[-1][1].lengths_m, np.full(6, 0.3))
        pub.undeclare()
        meas.sub.undeclare()
    finally:
        if s is not None:
            s.close()
        _stop(drv)
    assert drv.returncode == 0
    assert re.search(r"stopped: \d+ commands applied, 5 malformed dropped, \d+ measurements published, "
                     r"\d+ brakes, 2 setpoints clamped", log.read_text()), log.read_text()


def test_the_driver_logs_in_to_a_secured_router_and_a_wrong_password_is_refused(tmp_path):
    users = {"controller": "c-secret", "driver": "d-secret"}
    cred = tmp_path / "credentials.txt"
    cred.write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    ep = f"tcp/127.0.0.1:{free_port()}"
    rt = _popen([sys.executable, "-m", "motioncue", "router", "--listen", ep, "--secure", "--credentials", str(cred)],
                tmp_path / "router.log")
    drv = s = None
    try:
        assert _wait(lambda: reachable(ep), 20.0)
        pw = tmp_path / "driver.pw"
        pw.write_text("d-secret\n")
        # wrong password: a clear refusal, exit 3, no traceback
        wrong = tmp_path / "wrong.pw"
        wrong.write_text("nope\n")
        bad = subprocess.run([sys.executable, str(DRIVER), "--connect", ep, "--user", "driver", "--password-file",
                              str(wrong)], capture_output=True, text=True, timeout=60)
        assert bad.returncode == 3 and "as 'driver'" in bad.stderr and "refused the login" in bad.stderr
        assert "Traceback" not in bad.stderr
        none = subprocess.run([sys.executable, str(DRIVER), "--connect", ep], capture_output=True, text=True,
                              timeout=60, env={k: v for k, v in os.environ.items() if not k.startswith("MOTIONCUE_ZENOH")})
        assert none.returncode == 3 and "without a login" in none.stderr
        # the right one (from the environment for the user, a file for the password)
        env = dict(os.environ, MOTIONCUE_ZENOH_USER="driver")
        env.pop("MOTIONCUE_ZENOH_PASSWORD", None)
        drv = _driver(ep, tmp_path / "driver.log", "--platform", "paper", "--password-file", str(pw), env=env)
        s = open_session("client", [ep], user="controller", password="c-secret")
        meas = Rx(s, KEYS.legs_measured)
        assert len(meas.fresh(20.0, n=20)) >= 20, (tmp_path / "driver.log").read_text()
        pub = s.declare_publisher(KEYS.legs_command)
        assert _wait(lambda: pub.matching_status.matching, 10.0)
        for k in range(1, 11):
            pub.put(_cmd(k, np.full(6, 0.33)))
            time.sleep(0.002)
        assert _wait(lambda: meas.fresh(1.0)[-1][1].command_seq == 10, 5.0)
        assert np.array_equal(meas.fresh(5.0)[-1][1].lengths_m, np.full(6, 0.33))
        pub.undeclare()
        meas.sub.undeclare()
    finally:
        if s is not None:
            s.close()
        _stop(drv)
        _stop(rt)


def test_a_login_is_refused_by_a_router_without_logins(router, tmp_path):
    """docs/driver.md: log in only where the router asks for logins."""
    pw = tmp_path / "pw"
    pw.write_text("secret\n")
    out = subprocess.run([sys.executable, str(DRIVER), "--connect", router, "--user", "driver", "--password-file",
                          str(pw)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 3 and "refused the login" in out.stderr


def test_the_driver_doc_numbers_are_the_codes():
    """Every number docs/driver.md and docs/wire-format.md state about the contract, from the code."""
    from motioncue.control.sequencer import SafetyConfig
    from motioncue.rig import load_rig

    doc = " ".join((ROOT / "docs" / "driver.md").read_text().split())     # line breaks as spaces
    wf = (ROOT / "docs" / "wire-format.md").read_text()
    rig = load_rig()
    d, pl = rig.design, rig.platform
    cmd, meas = wire.PAYLOADS[wire.MsgType.LEGS_COMMAND].size, wire.PAYLOADS[wire.MsgType.LEGS_MEASURED].size
    assert f"32-byte header + {cmd}-byte payload = {wire.HEADER_SIZE + cmd} bytes" in doc
    assert f"32 + {meas} = {wire.HEADER_SIZE + meas} bytes" in doc
    for t, size in wire.PAYLOADS.items():      # every heading of wire-format.md: payload and message
        m = re.search(rf"### {int(t)} {t.name}, `[^`]+` \(payload (\d+) bytes, message (\d+)\)", wf)
        assert m and (int(m.group(1)), int(m.group(2))) == (size.size, wire.HEADER_SIZE + size.size), t.name
    assert f"{d.config.sample_rate_hz:g} Hz" in doc and f"{d.T:g} s" in doc
    assert f"{SafetyConfig().measurement_timeout_s:g} s" in doc
    assert f"`FLAG_MEASUREMENT_LOST` = {wire.FLAG_MEASUREMENT_LOST}" in doc
    assert wire.FLAG_MEASUREMENT_LOST == FLAG_MEASUREMENT_LOST         # the example's and this test's copy
    assert f"({d.config.voltage_limit_v:g} V" in doc
    c = pl.cfg
    assert f"`leg_min_length_m` {c.leg_min_length_m:g}" in doc and f"`leg_max_length_m` {c.leg_max_length_m:.2f}" in doc
    assert f"`park_margin_m` {c.park_margin_m:g}" in doc
    assert f"parked lengths ({pl.parked_lengths_m[0]:g} m" in doc and np.ptp(pl.parked_lengths_m) == 0
    assert f"{pl.neutral_lengths_m[0]:.3f} at neutral" in doc and np.ptp(pl.neutral_lengths_m) < 1e-12
    # the command timeout: the example's default, and what a leg covers at the speed limit in it
    src = DRIVER.read_text()
    timeout = float(re.search(r'"--command-timeout", type=float, default=([\d.]+)', src).group(1))
    assert f"{timeout * 1e3:g} ms" in doc and f"`--command-timeout {timeout:g}`" in doc
    assert f"{timeout / d.T:g} control periods" in doc
    assert f"({c.leg_max_speed_mps:g} m/s" in doc and f"{c.leg_max_speed_mps * timeout * 1e3:g} mm in" in doc
    # the example's strokes per profile: test_the_drivers_strokes_are_the_profiles
    assert f"CONTROL_PERIOD_S = {d.T:g}" in src


@pytest.mark.parametrize("args, match", [
    (["--connect", "tcp/192.0.2.20:7447"], "not a loopback endpoint"),
    (["--user", "driver"], "give both a user and a password"),
    (["--password-file", "/nonexistent/pw"], "cannot read the password file"),
    (["--command-timeout", "0"], "--command-timeout"),
    (["--start-length", "0.1"], "need min <= start <= max"),
])
def test_the_driver_refuses_bad_options_before_connecting(args, match):
    env = {k: v for k, v in os.environ.items() if not k.startswith("MOTIONCUE_ZENOH")}
    out = subprocess.run([sys.executable, str(DRIVER), *args], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 2 and match in out.stderr


def test_the_drivers_strokes_are_the_profiles():
    """The example's --platform presets: each shipped profile's stroke and parked length."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("ideal_actuator_driver", DRIVER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert set(mod.STROKES) == {"paper", "full-size"}
    for name, st in mod.STROKES.items():
        c = load_rig(platform=name).platform
        assert st["min_m"] == pytest.approx(c.cfg.leg_min_length_m, abs=1e-12), name
        assert st["max_m"] == pytest.approx(c.cfg.leg_max_length_m, abs=1e-12), name
        np.testing.assert_allclose(c.parked_lengths_m, st["parked_m"], atol=1e-12, err_msg=name)


@pytest.mark.wallclock
def test_up_no_plant_engages_with_the_driver_and_reacts_when_it_stops(tmp_path):
    """`motioncue up --no-plant` + the ideal driver: ENGAGED; driver stopped -> 0 V, mode ESTOP, flag set.

    On a loaded machine the controller may lose the measurements now and then (and raise again);
    what is checked holds regardless: ENGAGED is reached, and once the driver is gone every command
    is the measurement-lost 0 V.
    """
    ep = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ)
    up = _popen([sys.executable, "-m", "motioncue", "up", "--no-plant", "--connect", ep, "--log-dir",
                 str(tmp_path / "logs")], tmp_path / "up.log", env)
    drv = s = None
    try:
        # (generous: on a loaded machine the start-up imports alone take tens of seconds)
        assert _wait(lambda: reachable(ep) or up.poll() is not None, 120.0, 0.2) and up.poll() is None, \
            (tmp_path / "up.log").read_text()
        s = open_session("client", [ep])
        cmds = Rx(s, KEYS.legs_command)
        meas = Rx(s, KEYS.legs_measured)

        def controller_up():
            for reply in s.liveliness().get(KEYS.health("controller"), timeout=1.0):
                try:
                    return str(reply.ok.key_expr).endswith("/controller")
                except Exception:  # noqa: BLE001 - an error reply
                    pass
            return False
        assert _wait(controller_up, 120.0, 0.2), (tmp_path / "logs" / "controller.log").read_text()
        time.sleep(1.0)
        assert cmds.pump() == []          # no measurement yet: the controller commands nothing
        drv = _driver(ep, tmp_path / "driver.log")

        def engaged():
            return any(c.mode == wire.Mode.ENGAGED for _, c in cmds.pump())
        assert _wait(engaged, 150.0, 0.1), \
            (tmp_path / "driver.log").read_text() + (tmp_path / "logs" / "controller.log").read_text()
        time.sleep(1.0)
        got = cmds.pump()
        modes = [c.mode for _, c in got]
        assert wire.Mode.RAISING in modes and modes.index(wire.Mode.RAISING) < modes.index(wire.Mode.ENGAGED)
        U = np.array([c.voltages_v for _, c in got])
        # motioncue up flies the full-size profile by default, and so does the driver
        fs = load_rig(platform="full-size")
        assert np.all(np.isfinite(U)) and np.max(np.abs(U)) <= fs.design.config.voltage_limit_v
        # the ideal actuator follows the setpoints: every measurement is the lengths of the command it names
        by_seq = {h.seq: c.lengths_m for h, c in got}
        answered = [(m.command_seq, m.lengths_m) for _, m in meas.pump() if m.command_seq in by_seq]
        assert len(answered) > 500
        assert max(np.max(np.abs(L - by_seq[k])) for k, L in answered) < 1e-12
        # the platform rose from the parked pose: the legs moved by centimetres, within the stroke
        L = np.array([L for _, L in answered])
        c = fs.platform.cfg
        assert np.ptp(L, axis=0).max() > 0.01 and L.min() >= c.leg_min_length_m and L.max() <= c.leg_max_length_m
        # stop the driver: the controller loses the measurements (timeout 0.25 s) and, with none
        # coming back, commands 0 V in mode ESTOP with the measurement-lost flag, period after period
        _stop(drv, signal.SIGTERM)
        assert drv.returncode == 0
        time.sleep(1.0)
        n0 = len(cmds.pump())
        time.sleep(2.0)
        after = [c for _, c in cmds.pump()[n0:]]
        assert len(after) >= 200, "the controller stopped publishing"
        assert all(c.mode == wire.Mode.ESTOP and not np.any(c.voltages_v) for c in after)
        assert all(c.flags & FLAG_MEASUREMENT_LOST for c in after)              # not an e-stop descent
        assert "leg measurements lost" in (tmp_path / "logs" / "controller.log").read_text()
        cmds.sub.undeclare()
        meas.sub.undeclare()
    finally:
        if s is not None:
            s.close()
        _stop(drv)
        _stop(up, signal.SIGINT, 60.0)
    assert up.returncode is not None
