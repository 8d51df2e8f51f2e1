"""Whole flights over zenoh, each with its own router and stages (no other service running beside it):
``fly`` in real time with an outside client and Ctrl-C, the lockstep run equal to the in-process one,
and ``fly --washout optimal`` in real time. Split from test_zenoh.py, whose module-wide service would
otherwise run beside them: two rigs on two cores lost the measurements (found in the suite).
Every wait is bounded; every process started here is stopped here.
"""

import csv
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.service.transport import Fifo, Keys, free_port, open_session

from _support.net import collect_n, decode_all, kill_leftovers, start_router, stop_process, wait_for

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

KEYS = Keys("sim")


def _reap(proc, port: int, what: str, router=None) -> None:
    """Stop ``proc`` if still running, then the test's router; kill and report processes that outlived it."""
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)
    keep = {router.pid} if router is not None else set()
    try:
        kill_leftovers(f"127.0.0.1:{port}", f"`{what}`", exclude=keep)
    finally:
        if router is not None:
            stop_process(router)


@pytest.mark.wallclock
def test_fly_realtime_external_client_and_sigint(tmp_path):
    """`motioncue fly` as a user runs it; a plain client on the endpoint; Ctrl-C stops everything."""
    router, ep, port = start_router(tmp_path / "router.log")
    out = tmp_path / "out"
    with open(tmp_path / "fly.log", "wb") as log:        # a file, not a pipe nobody reads
        proc = subprocess.Popen([sys.executable, "-m", "motioncue", "fly", "--connect", ep, "--out", str(out),
                                 "--no-plots"], stdout=log, stderr=log, start_new_session=True)
    try:
        session, cmds, sub = _join_and_wait_engaged(ep)
        cmds.drain()
        n = len(collect_n(cmds, 1500, 30.0))        # 1.5 s engaged: the flight log must cover > 1 s
        assert n >= 1500, f"only {n} leg commands in 30 s"
        sub.undeclare()
        session.close()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=90)
        assert proc.returncode == 130, (tmp_path / "fly.log").read_text()[-2000:]
        summary = json.loads((out / "summary.json").read_text())     # what was flown is written, whole files
        assert summary["interrupted"] is True and summary["duration_s"] > 1.0
    finally:
        _reap(proc, port, "motioncue fly", router)   # the stages notice their supervisor is gone and stop


def _join_and_wait_engaged(ep):
    """A plain client of the run's router, subscribed to leg commands, once the controller engaged."""
    session = wait_for(lambda: _try_open(ep), 30.0)
    assert session is not None, "no router came up"
    cmds = Fifo()
    sub = session.declare_subscriber(KEYS.legs_command, cmds)
    assert wait_for(lambda: any(p.mode == wire.Mode.ENGAGED for _, p in decode_all(cmds.drain())), 60.0)
    return session, cmds, sub


def _try_open(ep):
    from motioncue.service.transport import reachable

    if not reachable(ep):
        return None
    return open_session("client", [ep])


# the take-off roll's first 5 s: its clamp events are at 3.4 to 4.5 s (asserted below)
LOCKSTEP_S = 5.0


def test_lockstep_over_zenoh_equals_in_process_on_the_default_scenario(dsg, platform, tmp_path):
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.flight.inprocess import fly
    from motioncue.flight.zenoh_runner import fly_zenoh
    from motioncue.cueing.washout import load_washout_config, make_washout

    sc = resolve_scenario(None)
    # the first LOCKSTEP_S of the take-off roll, with clamp events (asserted below); the whole 60 s
    # flight over zenoh is 'motioncue fly --fast --transport zenoh' (docs/platforms.md)
    a = fly(sc, make_washout(load_washout_config(), 1 / 120), dsg, platform, max_duration_s=LOCKSTEP_S)
    router, ep, port = start_router(tmp_path / "router.log")
    try:
        b = fly_zenoh(sc, None, dsg, platform, lockstep=True, endpoint=ep, duration_s=LOCKSTEP_S)
        kill_leftovers(f"127.0.0.1:{port}", "the lockstep run", exclude={router.pid})
    finally:
        stop_process(router)
    assert a.r_ctrl.shape == b.r_ctrl.shape and len(a.t) == len(b.t)
    # every logged field (log.csv and summary.json are made of these): the clamped pose too
    for f in ("t", "pose_req", "pose_cmd", "leg_target", "r_ctrl", "u_ctrl", "leg_true_ctrl", "f_body", "w_body"):
        x, y = np.asarray(getattr(a, f), float), np.asarray(getattr(b, f), float)
        assert x.shape == y.shape, f
        assert np.max(np.abs(x - y), initial=0.0) <= 1e-9, f"{f} differs by {np.max(np.abs(x - y)):.3g}"
    assert np.array_equal(a.on_ground, b.on_ground)
    assert a.clamp_limits == b.clamp_limits
    assert {k: v for k, v in a.clamp_counts.items() if v} == {k: v for k, v in b.clamp_counts.items() if v}
    assert sum(a.clamp_counts.values()) > 0, "no clamp acted: the clamped pose was not compared where it matters"
    # the plant's answer at the FDM rate (true lengths after each FDM period's last command)
    assert np.max(np.abs(a.leg_true - b.leg_true)) <= 1e-9
    assert np.max(np.abs(a.u_fdm - b.u_fdm)) <= 1e-9


@pytest.mark.wallclock
def test_fly_optimal_in_real_time_replays_the_precomputed_targets(tmp_path):
    """``fly --washout optimal`` over zenoh: the washout stage replays the solved pose targets (the
    precomputed washout follows its flight by its inputs), so the requested poses in the real-time
    log are those of the ``--fast`` flight of the same solution, row for row; 0 violations, parked."""
    env = {**os.environ, "MOTIONCUE_CACHE_DIR": str(tmp_path / "cache")}
    common = ["c172_takeoff", "--washout", "optimal", "--platform", "paper", "--duration", "4", "--no-plots"]
    fast = subprocess.run([sys.executable, "-m", "motioncue", "fly", *common, "--fast", "--out", str(tmp_path / "fast")],
                          capture_output=True, text=True, timeout=300, env=env)
    assert fast.returncode == 0, fast.stderr[-2000:]
    port = free_port()
    rt = subprocess.run([sys.executable, "-m", "motioncue", "fly", *common, "--out", str(tmp_path / "rt"),
                         "--connect", f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=300, env=env)
    assert rt.returncode == 0, rt.stderr[-3000:]
    assert "solved in" not in rt.stderr and "controller stopped in mode PARKED" in rt.stderr, rt.stderr[-3000:]
    s = json.loads((tmp_path / "rt" / "summary.json").read_text())
    assert s["limit_violations"] == 0

    def req(path):
        with open(path) as f:
            rows = list(csv.reader(f))
        cols = [rows[0].index(c) for c in ("t_s", "req_x_m", "req_z_m", "req_pitch_rad")]
        return np.array([[float(r[c]) for c in cols] for r in rows[1:]])

    a, b = req(tmp_path / "fast" / "log.csv"), req(tmp_path / "rt" / "log.csv")
    n = min(len(a), len(b))
    assert n > 400 and np.max(np.abs(a[:n, 0] - b[:n, 0])) < 1e-6
    assert np.max(np.abs(a[:n, 1:] - b[:n, 1:])) < 1e-6, np.max(np.abs(a[:n, 1:] - b[:n, 1:]), axis=0)
    assert np.ptp(b[:n, 1]) > 1e-3                                         # it moved
