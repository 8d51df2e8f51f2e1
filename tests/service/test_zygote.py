"""The stages' zygote (motioncue.service.zygote): forked children behave as fresh interpreters would.

Oracles: the same command run as a fresh ``python -m motioncue`` (output, exit code), the
kernel's own signal numbers, and the process table (no child outlives its test).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import types

import pytest

from motioncue import zygote_process as zp
from motioncue.service import zygote as zg
from motioncue.service.transport import free_port
from tests._support.net import wait_for

ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")


@pytest.fixture(scope="module")
def z():
    """One zygote for the module, warmed on the paper rig; closed (and checked gone) after."""
    zy = zg.Zygote(ENV, stderr=subprocess.DEVNULL)
    zy.warm("paper")
    t0 = time.monotonic()
    while zy.warming and time.monotonic() - t0 < 300:
        time.sleep(0.05)
    assert zy.ready_s is not None and zy.imported_s is not None, "the zygote never became ready"
    yield zy
    zy.close()
    assert zy.proc.returncode == 0


def _wait(h, timeout_s=60.0) -> int:
    return h.wait(timeout=timeout_s)


def test_a_forked_command_prints_and_exits_as_a_fresh_interpreter(z, tmp_path):
    fresh = subprocess.run([sys.executable, "-m", "motioncue", "scenarios"], capture_output=True, text=True,
                           env=ENV, timeout=120)
    log = tmp_path / "scenarios.log"
    h = z.spawn(["scenarios"], ENV, log)
    assert _wait(h) == fresh.returncode == 0
    assert h.pid is not None and h.pid != z.proc.pid
    assert log.read_text() == fresh.stdout + fresh.stderr


def test_exit_codes_and_errors_reach_the_supervisor(z, tmp_path):
    log = tmp_path / "bad.log"
    h = z.spawn(["stage", "no-such-stage"], ENV, log)
    fresh = subprocess.run([sys.executable, "-m", "motioncue", "stage", "no-such-stage"], capture_output=True,
                           text=True, env=ENV, timeout=120)
    assert _wait(h) == fresh.returncode == 2           # click's usage error
    assert "no-such-stage" in log.read_text()


def test_a_signal_before_the_fork_is_delivered_after_it(z, tmp_path):
    h = zg.ForkedProcess()
    h.send_signal(signal.SIGKILL)                      # queued: no pid yet
    assert h.poll() is None and h._pending == [signal.SIGKILL]
    real = z.spawn(["router", "--listen", f"tcp/127.0.0.1:{free_port()}"], ENV, tmp_path / "r.log")
    real.kill()                                        # may still be waiting for its pid: delivered then
    assert _wait(real) == -signal.SIGKILL


def test_sigint_stops_a_long_running_child_and_the_code_says_so(z, tmp_path):
    # a router on a free loopback port runs until SIGINT
    port = free_port()
    h = z.spawn(["router", "--listen", f"tcp/127.0.0.1:{port}"], ENV, tmp_path / "r.log")

    def listening():
        with socket.socket() as s:
            s.settimeout(0.2)
            return s.connect_ex(("127.0.0.1", port)) == 0

    assert wait_for(listening, 30.0), (tmp_path / "r.log").read_text()
    h.send_signal(signal.SIGINT)
    assert _wait(h, 10.0) in (0, 130)
    assert not listening()


def test_a_child_runs_with_the_given_environment_in_its_own_session(z, tmp_path):
    # a login user without a password is refused before any connection: only the request's
    # environment has the user (the zygote's own has none)
    args = ["stage", "kinematics", "--connect", "tcp/127.0.0.1:9"]
    env = dict(ENV, MOTIONCUE_ZENOH_USER="pilot")
    env.pop("MOTIONCUE_ZENOH_PASSWORD", None)
    fresh = subprocess.run([sys.executable, "-m", "motioncue", *args], capture_output=True, text=True, env=env,
                           timeout=120)
    h = z.spawn(args, env, tmp_path / "env.log")
    assert _wait(h) == fresh.returncode != 0
    assert "give both a user and a password" in (tmp_path / "env.log").read_text()
    assert "give both a user and a password" in fresh.stderr
    h = z.spawn(["router", "--listen", f"tcp/127.0.0.1:{free_port()}"], ENV, tmp_path / "r.log")
    try:
        assert wait_for(lambda: h.pid is not None, 30.0)
        assert os.getsid(h.pid) == h.pid               # setsid(): a terminal's SIGINT is the supervisor's
        assert _ppid(h.pid) == z.proc.pid              # the zygote reaps it and reports its exit
        assert os.readlink(f"/proc/{h.pid}/fd/0") == "/dev/null"        # stdin, as a supervised stage's
        assert os.readlink(f"/proc/{h.pid}/fd/2") == str(tmp_path / "r.log")
        title = f"{sys.executable} -m motioncue router --listen tcp/127.0.0.1:"     # as ps shows it
        assert wait_for(lambda: _cmdline(h.pid).startswith(title), 10.0), _cmdline(h.pid)
    finally:
        h.kill()
        _wait(h)


def _cmdline(pid: int) -> str:
    return open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode()


def _ppid(pid: int) -> int:
    stat = open(f"/proc/{pid}/stat").read()
    return int(stat[stat.rindex(")") + 2:].split()[1])


def test_the_rig_is_loaded_once_and_given_to_the_same_arguments_only(monkeypatch):
    from motioncue import rig as rig_mod

    monkeypatch.setattr(rig_mod, "_PRELOADED", {})
    r = rig_mod.preload_rig(None, "paper")
    assert rig_mod.load_rig(None, "paper") is r
    assert rig_mod.load_rig(None, "full-size") is not r
    assert rig_mod.load_rig(None, None, default_profile="full-size") is not r


def test_cold_means_most_kernels_have_no_cache(monkeypatch):
    def kernel(valid):
        cache_file = types.SimpleNamespace(_load_index=lambda: {"sig": 1} if valid else {})
        return types.SimpleNamespace(_cache=types.SimpleNamespace(_cache_file=cache_file), targetoptions={})

    inline = kernel(False)
    inline.targetoptions = {"inline": "always"}
    mod = types.ModuleType("fake_kernels")
    mod.a, mod.b, mod.c, mod.helper, mod.number = kernel(True), kernel(True), kernel(False), inline, 3
    monkeypatch.setitem(sys.modules, "fake_kernels", mod)
    monkeypatch.setattr(zp, "KERNEL_MODULES", ("fake_kernels",))
    assert zp.cache_is_cold() is False                 # 2 cached, 1 missing; the inlined helper not counted
    mod.a = kernel(False)
    assert zp.cache_is_cold() is True


def test_an_empty_numba_cache_is_cold(tmp_path):
    code = "from motioncue.zygote_process import cache_is_cold; print(cache_is_cold())"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env=dict(ENV, NUMBA_CACHE_DIR=str(tmp_path / "empty")))
    assert r.stdout.strip() == "True", r.stderr


@pytest.mark.parametrize("argv, starts", [
    (["fly"], True), (["up", "--platform", "paper"], True), (["fly", "--fast", "--transport", "zenoh"], True),
    (["fly", "--fast"], False), (["evaluate"], False), (["fly", "--help"], False), ([], False)])
def test_the_entry_point_starts_a_zygote_only_for_commands_that_start_stages(monkeypatch, argv, starts):
    started = []
    monkeypatch.setattr(zg, "Zygote", lambda env, stderr=None: started.append(env) or types.SimpleNamespace(
        proc=types.SimpleNamespace(poll=lambda: None)))
    monkeypatch.setattr(zg, "_EARLY", None)
    monkeypatch.delenv("MOTIONCUE_ZYGOTE", raising=False)
    zg.start_early(argv)
    assert bool(started) == starts
    z = zg.adopt_early()
    assert (z is not None) == starts and zg.adopt_early() is None       # handed over once
    monkeypatch.setenv("MOTIONCUE_ZYGOTE", "0")
    zg.start_early(["fly"])
    assert len(started) == int(starts)


def test_a_supervisor_adopts_the_early_zygote_and_closes_it(monkeypatch, tmp_path):
    from motioncue.service.supervisor import Supervisor

    monkeypatch.setattr(zg, "_EARLY", None)
    monkeypatch.delenv("MOTIONCUE_ZYGOTE", raising=False)
    zg.start_early(["up"])
    early = zg._EARLY
    sup = Supervisor(f"tcp/127.0.0.1:{free_port()}", log_dir=tmp_path)
    try:
        sup.preload(platform="paper")
        assert sup.zygote is early and early.warmed_for == ("paper", None, None)
        assert "router" in sup.procs                      # started at once, beside the zygote
    finally:
        sup.close()
    # closed while still warming up: stopped at once (SIGTERM), nothing forked
    assert early.proc.poll() in (0, -signal.SIGTERM) and sup.procs["router"].poll() is not None
