"""Real-time loop plumbing: scheduling policy, deadline waits, overrun accounting."""

import os
import time

import pytest

from motioncue.errors import ConfigError
from motioncue.service.rt import PeriodicClock, RealtimeCfg, enter_realtime, leave_realtime, wait_until

pytestmark = [pytest.mark.rig, pytest.mark.alone]      # times real-time loops: nothing beside them


class FakeClock:
    """A clock that advances ``step`` per reading (and can jump)."""

    def __init__(self, step):
        self.t = 100.0
        self.step = step

    def __call__(self):
        self.t += self.step
        return self.t


def test_wait_until_never_returns_before_the_deadline():
    clock = time.perf_counter
    for k in range(40):
        deadline = clock() + 2e-4 * (k % 4)
        t = wait_until(deadline, 1e-4)
        assert t >= deadline and clock() >= deadline


def test_periodic_clock_keeps_the_grid_and_skips_lost_periods():
    c = FakeClock(1e-6)
    pc = PeriodicClock(1e-3, spin_s=1e-3, clock=c)      # spin the whole period: no real sleeping
    t0 = pc.start()
    for k in range(1, 4):
        t = pc.wait()
        assert t0 + k * 1e-3 <= t < t0 + k * 1e-3 + 2e-6
    assert pc.missed == 0 and pc.overruns == 0
    c.t += 5.5e-3                      # a stall: periods 4..8 pass while the loop is away
    t = pc.wait()
    assert pc.missed == 4 and pc.overruns == 1
    assert pc.k == 8 and t - (t0 + 8e-3) == pytest.approx(0.5e-3, abs=1e-5)   # runs the current period, late
    t = pc.wait()
    assert t >= t0 + 9e-3 and pc.missed == 4       # back on the grid
    assert pc.periods == 5 and len(pc.lateness) == 5


def test_enter_realtime_reports_what_it_got_and_leave_restores():
    before = os.sched_getscheduler(0)
    assert before == os.SCHED_OTHER
    try:
        got = enter_realtime(RealtimeCfg(scheduler="other", freeze_gc=False))
        assert got.startswith("SCHED_OTHER") and os.sched_getscheduler(0) == os.SCHED_OTHER
        got = enter_realtime(RealtimeCfg(priority=7, freeze_gc=True, spin_us=50))
        if got.startswith("SCHED_FIFO priority 7"):
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
            assert os.sched_getparam(0).sched_priority == 7
        else:                              # not permitted here: the normal policy, said so
            assert "SCHED_FIFO refused" in got and os.sched_getscheduler(0) == os.SCHED_OTHER
        assert "gc frozen" in got and "spin 50 us" in got
    finally:
        leave_realtime()
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_realtime_config_is_validated_with_the_key_named(tmp_path):
    from motioncue.config import config_dir
    from motioncue.rig import load_design
    from motioncue.service.rt import realtime_config

    text = (config_dir() / "controller.yaml").read_text().replace("priority: 50", "priority: 120")
    text = text.replace("model: platform_model.yaml", f"model: {config_dir() / 'platform_model.yaml'}")
    p = tmp_path / "controller.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=r"controller\.realtime\.priority: .*120.*controller\.yaml"):
        realtime_config(load_design(p))


def _policy_and_cpu(pid):
    """(scheduling policy, CPU affinity) of a process, read from the kernel."""
    return os.sched_getscheduler(pid), os.sched_getaffinity(pid)


def test_idle_poll_pins_the_loop_and_runs_a_sched_idle_poller_until_leave():
    import motioncue.service.rt as rt

    all_cpus = os.sched_getaffinity(0)
    try:
        got = enter_realtime(RealtimeCfg(scheduler="other", idle_poll=True, freeze_gc=False))
        cpu = max(all_cpus)
        assert f"pinned to CPU {cpu}" in got and f"CPU {cpu} idle-polled" in got, got
        assert os.sched_getaffinity(0) == {cpu}
        poller = rt._poller
        assert poller is not None and poller.running
        assert _policy_and_cpu(poller.proc.pid) == (os.SCHED_IDLE, {cpu})     # lowest class, same CPU
        got = enter_realtime(RealtimeCfg(scheduler="other", idle_poll=True, freeze_gc=False))   # again: one poller
        assert not poller.running and rt._poller is not None and rt._poller.running
        poller = rt._poller
        enter_realtime(RealtimeCfg(scheduler="other", idle_poll=False, freeze_gc=False))   # no poller now
        assert not poller.running and rt._poller is None
    finally:
        leave_realtime()
    assert not poller.running and rt._poller is None
    assert os.sched_getaffinity(0) == all_cpus


def test_idle_poller_dies_with_its_parent():
    import subprocess
    import sys

    code = ("from motioncue.service.idlepoll import IdlePoller\n"
            "p = IdlePoller(0)\nprint(p.proc.pid, flush=True)\n"
            "import os\nos._exit(0)\n")            # the parent vanishes without closing it
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    pid = int(out.stdout.split()[0])
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        try:                               # reaped by init, or a zombie we can see in /proc
            with open(f"/proc/{pid}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                    break
        except OSError:
            break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        pytest.fail("the idle poller outlived its parent")


def test_idle_poller_refuses_a_cpu_it_cannot_use():
    from motioncue.service.idlepoll import IdlePoller, start_idle_poller

    bad = max(os.sched_getaffinity(0)) + 64
    with pytest.raises(OSError, match=rf"not polling CPU {bad}"):
        IdlePoller(bad)
    p, said = start_idle_poller(bad)
    assert p is None and f"CPU {bad} not idle-polled" in said


def test_a_poller_that_never_reports_ready_is_stopped_and_refused(tmp_path, monkeypatch):
    import sys

    from motioncue.service.idlepoll import IdlePoller

    hang = tmp_path / "hang.sh"
    pidfile = tmp_path / "child.pid"
    hang.write_text(f"#!/bin/sh\necho $$ > {pidfile}\nexec sleep 30\n")   # exec keeps the pid
    hang.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(hang))     # a child that starts and never says "ready"
    t0 = time.monotonic()
    with pytest.raises(OSError, match=r"idle poller for CPU 0 did not start"):
        IdlePoller(0, timeout_s=0.5)
    assert time.monotonic() - t0 < 30                     # gave up and did not hang
    # ... and the child it started is gone (dead or reaped), not left sleeping
    t1 = time.monotonic()
    while not pidfile.exists() and time.monotonic() - t1 < 10:
        time.sleep(0.05)
    pid = int(pidfile.read_text())
    alive = True
    while time.monotonic() - t1 < 10:
        try:
            with open(f"/proc/{pid}/stat") as f:
                alive = f.read().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:
            alive = False
        if not alive:
            break
        time.sleep(0.05)
    if alive:
        os.kill(pid, 9)
        pytest.fail(f"the idle poller's child {pid} was left running")
