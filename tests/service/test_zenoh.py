"""The service over zenoh: real processes on loopback (127.0.0.1, a port the test's router owns, scouting off).

Every wait is bounded; every process started here is stopped here (fixtures close the
supervisor, stop the router, and kill, then report, anything left running). No wall-clock
rates are asserted (a shared 2-core machine): the tests wait for events (a mode, N samples)
with generous time bounds; rates and latencies belong to ``motioncue bench``.
"""

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.service.supervisor import Supervisor
from motioncue.service.transport import Fifo, Keys, open_session

from _support.net import collect_n, decode_all, kill_leftovers, procs_with, start_router, stop_process, wait_for

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

KEYS = Keys("sim")


def _procs_with(text: str, exclude=frozenset()) -> list[int]:
    return procs_with(text, exclude)


_decode_all = decode_all


def _wait(pred, timeout_s, step=0.05):
    return wait_for(pred, timeout_s, step)


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    logs = tmp_path_factory.mktemp("logs")
    router, ep, port = start_router(logs / "router.log")
    sup = Supervisor(ep, "sim", log_dir=logs)
    session = None
    try:
        assert sup.start_router() is False          # ours is there: the supervisor starts only stages
        session = open_session("client", [ep])
        cmds = Fifo()
        sub = session.declare_subscriber(KEYS.legs_command, cmds)
        for st in ("plant", "controller", "kinematics", "washout"):
            sup.start_stage(st)
        # the default scenario, 600 s instead of 60: the rig must fly for the whole module however slow the
        # machine (on a loaded fresh install the 60 s flight had ended before the module's last tests); a
        # restarted fdm stage (test_killing_...[fdm]) flies it from the start again
        from motioncue.config import aircraft_dir

        text = (aircraft_dir() / "scripts" / "c172_takeoff.xml").read_text()
        assert text.count('end="60"') == 1, "the default scenario's run element changed"
        script = logs / "c172_takeoff_600s.xml"
        script.write_text(text.replace('end="60"', 'end="600"'))
        sup.start_stage("fdm", ["--scenario", str(script)])
        yield {"sup": sup, "session": session, "cmds": cmds, "ep": ep, "logs": logs}
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
        try:
            sup.close()
            kill_leftovers(f"127.0.0.1:{port}", "the service fixture", exclude={router.pid})
        finally:
            stop_process(router)


def _mode_reached(svc, modes, timeout_s):
    def check():
        got = _decode_all(svc["cmds"].drain())
        svc.setdefault("seen", []).extend(got)
        return any(p.mode in modes for _, p in got)
    return _wait(check, timeout_s)


def _collect(svc, seconds):
    t0 = time.monotonic()
    got = []
    while time.monotonic() - t0 < seconds:
        got += _decode_all(svc["cmds"].drain())
        time.sleep(0.02)
    return got


_collect_n = collect_n


def _assert_smooth(platform, got):
    """Commands in order; speed and acceleration judged over runs of consecutive sequence numbers
    (a sample lost in transport is not a limit violation, and its absence is not asserted here)."""
    assert got, "no commands"
    L = np.array([p.lengths_m for _, p in got])
    seqs = np.array([h.seq for h, _ in got])
    assert np.all(np.diff(seqs) > 0), "commands out of order or duplicated"
    step1 = np.diff(seqs) == 1
    v = np.diff(L, axis=0) / 1e-3
    assert np.max(np.abs(v[step1]), initial=0.0) <= platform.leg_max_speed_mps * (1 + 1e-6)
    step2 = step1[1:] & step1[:-1]
    a = np.diff(v, axis=0) / 1e-3
    assert np.max(np.abs(a[step2]), initial=0.0) <= platform.leg_max_accel_mps2 * (1 + 1e-6)
    lo, hi = platform.stroke_bounds(with_margin=False)
    assert np.all(L >= lo) and np.all(L <= hi)
    U = np.array([p.voltages_v for _, p in got])
    assert np.all(np.isfinite(U)) and np.max(np.abs(U)) <= 12.0


@pytest.mark.wallclock
def test_service_engages_and_every_key_carries_data(service, platform):
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0), "the controller never engaged"
    s = service["session"]
    fifos = {k: Fifo() for k in (KEYS.aircraft_state, KEYS.pose_target, KEYS.legs_target, KEYS.legs_measured)}
    subs = [s.declare_subscriber(k, f) for k, f in fifos.items()]
    service["cmds"].drain()
    got = _collect_n(service["cmds"], 2000, 60.0)
    assert len(got) >= 2000, f"only {len(got)} leg commands in 60 s"
    for k, f in fifos.items():
        n = len(_collect_n(f, 100, 30.0))
        assert n >= 100, f"{k}: {n} samples in 30 s"
    for sb in subs:
        sb.undeclare()
    _assert_smooth(platform, got)


@pytest.mark.wallclock
def test_engaged_command_stream_does_not_buzz_at_the_fdm_rate(service):
    """Issue 18 over zenoh, in real time: per-period voltage step p99 <= 0.2 V, no 120 Hz line above 0.1 V."""
    from motioncue.control.smoothness import line_amplitude_v, voltage_step_p99_v

    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0), "the controller never engaged"
    service["cmds"].drain()
    got = [(h, p) for h, p in _collect_n(service["cmds"], 3000, 60.0) if p.mode == wire.Mode.ENGAGED]
    assert len(got) >= 2000, f"only {len(got)} ENGAGED commands"
    t = np.array([h.t_s for h, _ in got])
    u = np.array([p.voltages_v for _, p in got])
    assert voltage_step_p99_v(u, t, 1e-3) <= 0.2            # missed periods (gaps in t) are not steps
    assert line_amplitude_v(u, t, 120.0) <= 0.1


@pytest.mark.wallclock
@pytest.mark.parametrize("stage", ["washout", "kinematics", "fdm"])
def test_killing_an_upstream_stage_fades_to_neutral_and_restart_reengages(service, platform, stage):
    sup = service["sup"]
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0)
    service["cmds"].drain()
    sup.kill(stage, signal.SIGKILL)
    got = _collect(service, 5.0)
    modes = [p.mode for _, p in got]
    assert wire.Mode.FADING in modes and modes[-1] == wire.Mode.READY, f"modes after killing {stage}: {set(modes)}"
    final = got[-1][1].lengths_m
    assert np.max(np.abs(final - platform.neutral_lengths_m)) < 1e-3
    _assert_smooth(platform, got)
    sup.poll()
    sup.restart(stage)
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0), f"no re-engagement after restarting {stage}"
    got = _collect(service, 2.0)
    _assert_smooth(platform, got)


@pytest.mark.wallclock
@pytest.mark.parametrize("stage", ["plant", "controller"])
def test_losing_the_plant_or_the_controller_is_survived_and_recovered(service, platform, stage):
    """Plant gone: the controller commands 0 V (ESTOP) until measurements return, then starts again.
    Controller gone: nothing commands the legs; a restarted controller soft-starts from the measured pose."""
    sup = service["sup"]
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0)
    service["cmds"].drain()
    sup.kill(stage, signal.SIGKILL)
    got = _collect(service, 2.0)
    if stage == "plant":
        assert got and got[-1][1].mode == wire.Mode.ESTOP and np.all(got[-1][1].voltages_v == 0.0)
    else:
        # commands stop with the controller: once it is dead and what it sent has drained, nothing comes
        sup.procs["controller"].wait(timeout=10)
        assert _wait(lambda: not _collect(service, 0.3), 10.0), "commands kept arriving after the controller died"
        assert _collect(service, 1.5) == []
    for name in ("plant", "controller", "kinematics", "washout"):
        if name != stage:
            assert sup.alive(name), f"{name} died after {stage} was killed"
    sup.poll()
    sup.restart(stage)
    assert _mode_reached(service, {wire.Mode.RAISING, wire.Mode.READY}, 60.0)
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0), f"no re-engagement after restarting {stage}"
    got = _collect(service, 2.0)
    _assert_smooth(platform, got)


@pytest.mark.wallclock
def test_sigstop_of_a_stage_is_detected_by_staleness(service, platform):
    sup = service["sup"]
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0)
    service["cmds"].drain()
    sup.kill("washout", signal.SIGSTOP)
    try:
        got = _collect(service, 4.0)
    finally:
        sup.kill("washout", signal.SIGCONT)
    assert wire.Mode.FADING in [p.mode for _, p in got]
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 30.0)


def test_live_washout_tuning_accepts_valid_and_refuses_invalid(service):
    from motioncue.config import config_dir

    s = service["session"]
    status = Fifo()
    sub = s.declare_subscriber(KEYS.config_washout_status, status)
    pub = s.declare_publisher(KEYS.config_washout)
    assert _wait(lambda: pub.matching_status.matching, 10.0)
    good = (config_dir() / "washout" / "transport.yaml").read_text()
    pub.put(good)
    ok = _wait(lambda: status.get(0.1), 10.0)
    assert json.loads(ok)["ok"] is True
    # a partial document changes only its keys, merged over the configuration in use
    pub.put("surge: {gain: 0.25}\n")
    ok = json.loads(_wait(lambda: status.get(0.1), 10.0))
    assert ok["ok"] is True and ok["retunes"] == 2
    pub.put('tilt: {enabled: "yes"}\n')                   # strict types: a string is not a boolean
    bad = json.loads(_wait(lambda: status.get(0.1), 10.0))
    assert bad["ok"] is False and "washout.tilt.enabled: Input should be a valid boolean, got 'yes'" in bad["error"]
    pub.put(good.replace("lp_zeta: 1.0", "lp_zeta: -3"))
    bad = json.loads(_wait(lambda: status.get(0.1), 10.0))
    assert bad["ok"] is False and "washout.tilt.lp_zeta" in bad["error"]
    pub.put("surge: [1, 2")
    bad = json.loads(_wait(lambda: status.get(0.1), 10.0))
    assert bad["ok"] is False and "malformed YAML" in bad["error"]
    sub.undeclare()
    pub.undeclare()
    assert service["sup"].alive("washout")


@pytest.mark.wallclock
def test_garbage_on_every_input_key_is_dropped(service, platform):
    s = service["session"]
    assert _mode_reached(service, {wire.Mode.ENGAGED}, 60.0)
    rng = np.random.default_rng(1)
    keys = [KEYS.aircraft_state, KEYS.pose_target, KEYS.legs_target, KEYS.legs_measured, KEYS.estop,
            KEYS.config_washout]
    pubs = [s.declare_publisher(k) for k in keys]
    good = wire.encode(wire.LegsTarget(np.full(6, np.nan), np.zeros(6), 1, 0), 1, 0.0)
    payloads = [b"", b"MC", rng.bytes(7), rng.bytes(5000), good, good[:-3]]
    for _ in range(20):
        for p in pubs:
            for b in payloads:
                p.put(b)
    for p in pubs:
        p.undeclare()
    got = _collect(service, 1.5)
    assert len(got) > 500
    for name in ("plant", "controller", "kinematics", "washout", "fdm"):
        assert service["sup"].alive(name), f"{name} died on garbage"
    U = np.array([p.voltages_v for _, p in got])
    assert np.all(np.isfinite(U)) and np.max(np.abs(U)) <= 12.0


@pytest.mark.wallclock
def test_estop_parks_and_release_raises_again(service, platform):
    s = service["session"]
    pub = s.declare_publisher(KEYS.estop)
    assert _wait(lambda: pub.matching_status.matching, 10.0)
    pub.put(wire.encode(wire.Estop(True), 1, 0.0))
    assert _mode_reached(service, {wire.Mode.ESTOP}, 5.0)
    got = _collect(service, 8.0)
    assert got[-1][1].mode == wire.Mode.ESTOP
    assert np.max(np.abs(got[-1][1].lengths_m - platform.parked_lengths_m)) < 1e-3
    _assert_smooth(platform, got)
    pub.put(wire.encode(wire.Estop(False), 2, 0.0))
    assert _mode_reached(service, {wire.Mode.RAISING}, 5.0)
    pub.undeclare()


@pytest.mark.wallclock
def test_listen_command_prints_the_contract_fields(service, platform):
    assert _mode_reached(service, {wire.Mode.ENGAGED, wire.Mode.READY, wire.Mode.FADING}, 60.0)
    out = subprocess.run([sys.executable, "-m", "motioncue", "listen", "legs/command", "--json", "--count", "50",
                          "--duration", "20", "--connect", service["ep"]], capture_output=True, text=True, timeout=60)
    lines = [json.loads(l) for l in out.stdout.splitlines() if l.strip()]
    assert len(lines) == 50, out.stderr
    lo, hi = platform.stroke_bounds(with_margin=False)
    modes = {m.name.lower() for m in wire.Mode}
    for d in lines:
        assert d["key"] == KEYS.legs_command and d["type"] == "legs_command"
        assert len(d["lengths_m"]) == 6 and all(lo <= x <= hi for x in d["lengths_m"])
        assert len(d["voltages_v"]) == 6 and max(abs(v) for v in d["voltages_v"]) <= 12.0
        assert d["mode"] in modes and isinstance(d["target_seq"], int) and d["flags"] in (0, 1)
        assert d["t_s"] >= 0 and abs(d["wall_time_s"] - time.time()) < 600
    assert all(b["seq"] > a["seq"] and b["t_s"] > a["t_s"] for a, b in zip(lines, lines[1:]))


@pytest.mark.wallclock
def test_example_subscriber_decodes_by_the_documented_layout(service):
    ex = Path(__file__).resolve().parents[2] / "examples" / "leg_command_subscriber.py"
    src = ex.read_text()
    assert "import motioncue" not in src and "from motioncue" not in src
    out = subprocess.run([sys.executable, str(ex), "--connect", service["ep"], "--count", "20", "--timeout", "20"],
                         capture_output=True, text=True, timeout=60)
    lines = [json.loads(l) for l in out.stdout.splitlines() if l.startswith("{")]
    assert len(lines) == 20, out.stderr
    assert all(len(d["voltages_v"]) == 6 and max(abs(v) for v in d["voltages_v"]) <= 12.0 for d in lines), lines


# Ctrl-C / SIGTERM in every phase of fly and up, and a stage dying mid-flight: tests/service/test_interrupt.py


@pytest.mark.wallclock
@pytest.mark.parametrize("cmd", [["fly", "c172_takeoff", "--duration", "3"], ["up"]], ids=["fly", "up"])
def test_a_second_service_on_a_running_rig_is_refused(service, cmd, tmp_path):
    """Two services on one rig would be two controllers commanding one platform: the second is refused
    before it starts a stage, naming the rig and the stages alive, and the first runs on untouched."""
    from motioncue.service.supervisor import ORDER

    assert _mode_reached(service, {wire.Mode.ENGAGED, wire.Mode.READY, wire.Mode.FADING}, 60.0)
    before = [n for n in ORDER if service["sup"].alive(n)]       # the fdm ends with its 60 s scenario
    assert {"plant", "controller", "kinematics", "washout"} <= set(before)
    out = subprocess.run([sys.executable, "-m", "motioncue", *cmd, "--connect", service["ep"], "--rig", "sim"],
                         capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert "rig 'sim' is already running on " + service["ep"] in out.stderr, out.stderr
    # the stages alive, named in start order (the fdm's scenario may have ended by now: it stops then)
    assert re.search(r"\(stages plant, controller, kinematics, washout(, fdm)? alive", out.stderr), out.stderr
    assert not (tmp_path / "out").exists()                    # nothing flown, nothing written
    assert all(service["sup"].alive(n) for n in before)       # the running service untouched
    assert _mode_reached(service, {wire.Mode.ENGAGED, wire.Mode.READY, wire.Mode.FADING}, 30.0)
