"""A bounded soak (20 s in the suite, MOTIONCUE_SOAK_S to change) of the real-time service: steady command flow and memory.

No wall-clock rate is asserted at its nominal value (the machine is shared): every 10 s window
must carry commands at no less than 50 Hz (1 kHz nominal), i.e. the loop never stalls; the
rate itself is measured by ``motioncue bench``."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.service.transport import Fifo, Keys, open_session

from _support.net import kill_leftovers, start_router, stop_process

pytestmark = [pytest.mark.rig, pytest.mark.alone]      # a command rate and memory over time: nothing beside it

KEYS = Keys("sim")
# 20 s in the suite (two 10 s windows: the suite's longest test was this one at 30 s and a 10 s settle);
# a long soak: MOTIONCUE_SOAK_S=3600 pytest tests/service/test_soak.py
SOAK_S = float(os.environ.get("MOTIONCUE_SOAK_S", "20"))


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _stage_pids(port: int) -> dict:
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if f"127.0.0.1:{port}" in cmd and "-m motioncue " in cmd and " up " not in cmd:
            name = cmd.split("-m motioncue ", 1)[1].split()[:2]
            out[name[1] if name[0] == "stage" else name[0]] = int(pid)
    return out


@pytest.mark.wallclock
def test_soak_rate_and_memory_stay_steady(tmp_path):
    router, ep, port = start_router(tmp_path / "router.log")
    proc = subprocess.Popen([sys.executable, "-m", "motioncue", "up", "--connect", ep],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    session = None
    try:
        session = open_session("client", [ep])
        cmds = Fifo()
        sub = session.declare_subscriber(KEYS.legs_command, cmds)
        # wait for the flight to engage
        engaged = False
        t0 = time.monotonic()
        while not engaged and time.monotonic() - t0 < 60:
            for b in cmds.drain():
                engaged |= wire.decode(b)[1].mode == wire.Mode.ENGAGED
            time.sleep(0.1)
        assert engaged
        pids = _stage_pids(port)
        assert {"plant", "controller", "kinematics", "washout"} <= set(pids)
        time.sleep(5.0)                  # past the engagement's first allocations
        rss0 = {n: _rss_mb(p) for n, p in pids.items() if n != "fdm"}
        windows, peaks = [], []
        t_start = time.monotonic()
        n, vmax, t_win = 0, 0.0, time.monotonic()
        while time.monotonic() - t_start < SOAK_S:
            for b in cmds.drain():
                n += 1
                vmax = max(vmax, float(np.max(np.abs(wire.decode(b)[1].voltages_v))))
            if time.monotonic() - t_win >= 10.0:
                windows.append(n / (time.monotonic() - t_win))
                peaks.append(vmax)
                n, vmax, t_win = 0, 0.0, time.monotonic()
            time.sleep(0.2)
        rss1 = {n_: _rss_mb(p) for n_, p in pids.items() if n_ != "fdm"}
        sub.undeclare()
        assert proc.poll() is None, "motioncue up died during the soak"
        assert len(windows) >= int(SOAK_S // 10) - 1 and min(windows) >= 50, f"command rate per 10 s window: {np.round(windows)}"
        from motioncue.rig import FLIGHT_PROFILE, load_rig        # what 'motioncue up' flies by default

        assert max(peaks) <= load_rig(platform=FLIGHT_PROFILE).design.config.voltage_limit_v
        growth = {k: rss1[k] - rss0[k] for k in rss0}
        assert all(g < 25.0 for g in growth.values()), f"memory growth (MB) over the soak: {growth}"
    finally:
        if session is not None:
            session.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        try:
            kill_leftovers(f"127.0.0.1:{port}", "motioncue up", exclude={router.pid})
        finally:
            stop_process(router)
