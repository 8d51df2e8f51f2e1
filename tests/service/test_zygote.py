"""The stages' zygote (motioncue.service.zygote): forked children behave as fresh interpreters would.

Oracles: the same command run as a fresh ``python -m motioncue`` (output, exit code), the
kernel's own signal numbers, and the process table (no child outlives its test). The zygote
forks ``motioncue stage`` only; a stage that runs until stopped connects to a router of this
module's on loopback.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

from motioncue import zygote_process as zp
from motioncue.service import zygote as zg
from motioncue.service.transport import free_port
from tests._support.net import start_router, stop_process, wait_for

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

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


@pytest.fixture(scope="module")
def router(tmp_path_factory):
    """A router on a loopback port of its own, for stages that run until stopped, with a subscriber to the
    kinematics stage's output (the stage waits up to 20 s for one before it declares itself up); stopped after."""
    from motioncue.service.transport import Keys, open_session

    proc, ep, _ = start_router(tmp_path_factory.mktemp("router") / "router.log")
    session = open_session("client", [ep])
    try:
        sub = session.declare_subscriber(Keys("zygote-test").legs_target, lambda _s: None)
        yield ep
        sub.undeclare()
    finally:
        session.close()
        stop_process(proc)


def _kinematics(ep: str) -> list[str]:
    """A stage that runs until stopped (on a rig of its own: nothing else is published there)."""
    return ["stage", "kinematics", "--connect", ep, "--rig", "zygote-test", "--platform", "paper"]


def _cli(args: list[str]):
    """The same command line run by the CLI, as the ``motioncue`` command (a zygote's child names itself so)."""
    from click.testing import CliRunner

    from motioncue.cli import main

    return CliRunner().invoke(main, args, prog_name="motioncue", terminal_width=78)


def test_a_forked_command_prints_and_exits_as_a_fresh_interpreter(z, tmp_path):
    cli = _cli(["stage", "--help"])
    log = tmp_path / "help.log"
    h = z.spawn(["stage", "--help"], dict(ENV, COLUMNS="80"), log)        # help 78 wide, as the runner's
    assert _wait(h) == cli.exit_code == 0
    assert h.pid is not None and h.pid != z.proc.pid
    assert log.read_text() == cli.output
    assert "Usage: motioncue stage [OPTIONS] {fdm|washout|kinematics|controller|plant}" in cli.output


def test_exit_codes_and_errors_reach_the_supervisor(z, tmp_path):
    log = tmp_path / "bad.log"
    h = z.spawn(["stage", "no-such-stage"], ENV, log)
    fresh = subprocess.run([sys.executable, "-m", "motioncue", "stage", "no-such-stage"], capture_output=True,
                           text=True, env=ENV, timeout=120)
    assert _wait(h) == fresh.returncode == 2           # click's usage error
    assert log.read_text() == _cli(["stage", "no-such-stage"]).output and "no-such-stage" in fresh.stderr
    h = z.spawn(["stage", "kinematics", "--set", "surge.gain=0.5"], ENV, tmp_path / "set.log")
    assert _wait(h) == 2                               # a motioncue error, reported as the CLI does
    assert (tmp_path / "set.log").read_text() == "motioncue: error: --set only applies to the washout stage\n"


def test_only_stages_are_forked(z, tmp_path, capfd):
    h = z.spawn(["scenarios"], ENV, tmp_path / "scenarios.log")
    assert _wait(h) == 255 and h.pid is None
    assert wait_for(lambda: "the zygote forks stages only" in capfd.readouterr().err, 10.0)
    assert not (tmp_path / "scenarios.log").exists()


def test_a_signal_before_the_fork_is_delivered_after_it(z, router, tmp_path):
    h = zg.ForkedProcess()
    h.send_signal(signal.SIGKILL)                      # queued: no pid yet
    assert h.poll() is None and h._pending == [signal.SIGKILL]
    real = z.spawn(_kinematics(router), ENV, tmp_path / "k.log")
    real.kill()                                        # may still be waiting for its pid: delivered then
    assert _wait(real) == -signal.SIGKILL


def test_a_stop_sent_as_the_stage_is_forked_is_not_lost(z, router, tmp_path):
    """The supervisor's SIGINT to a stage whose fork is pending reaches it the moment the pid is known;
    the child used to hold the zygote's SIG_IGN for a while after the fork, so that SIGINT could be
    lost and the stage ran on until killed (a SIGTERM during `up`'s start-up took 35 s to stop)."""
    for i in range(6):
        log = tmp_path / f"k{i}.log"
        h = z.spawn(_kinematics(router), ENV, log)
        h.send_signal(signal.SIGINT)                    # queued: delivered as soon as the zygote answers the pid
        try:
            code = _wait(h, 15.0)
        except subprocess.TimeoutExpired:
            pytest.fail(f"try {i}: the stage ignored the SIGINT sent at its fork; its log:\n{log.read_text()}")
        finally:
            h.kill()
        assert code in (0, 130), (code, log.read_text())
        assert "Traceback" not in log.read_text() and "Aborted" not in log.read_text(), log.read_text()


def test_sigint_stops_a_long_running_child_and_the_code_says_so(z, router, tmp_path):
    log = tmp_path / "k.log"
    h = z.spawn(_kinematics(router), ENV, log)
    up = "up: declared motioncue/zygote-test/health/kinematics"
    try:
        assert wait_for(lambda: log.exists() and up in log.read_text(), 60.0), log.read_text()
        h.send_signal(signal.SIGINT)
        assert _wait(h, 10.0) in (0, 130)
    finally:
        h.kill()
        _wait(h)


def test_a_child_runs_with_the_given_environment_in_its_own_session(z, router, tmp_path):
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
    h = z.spawn(_kinematics(router), ENV, tmp_path / "k.log")
    try:
        assert wait_for(lambda: h.pid is not None, 30.0)
        assert os.getsid(h.pid) == h.pid               # setsid(): a terminal's SIGINT is the supervisor's
        assert _ppid(h.pid) == z.proc.pid              # the zygote reaps it and reports its exit
        assert os.readlink(f"/proc/{h.pid}/fd/0") == "/dev/null"        # stdin, as a supervised stage's
        assert os.readlink(f"/proc/{h.pid}/fd/2") == str(tmp_path / "k.log")
        title = f"{sys.executable} -m motioncue stage kinematics --connect {router}"     # as ps shows it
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


def test_a_fly_refused_before_it_starts_leaves_no_traceback_from_the_zygote(tmp_path):
    """fly starts the zygote before it parses its arguments; refused, it exits at once, and the zygote
    (still importing) must end quietly when it finds its supervisor gone. The captured stderr closes
    only when the zygote, which holds it too, has exited."""
    out = subprocess.run([sys.executable, "-m", "motioncue", "fly", "--transport", "zenoh"], capture_output=True,
                         text=True, timeout=180, cwd=tmp_path)
    assert out.returncode == 2 and "--transport only applies with --fast" in out.stderr
    assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr, out.stderr


def _broken_profile(tmp_path, edit) -> Path:
    """A copy of the paper profile whose controller.yaml is ``edit(text)``."""
    from motioncue.profiles import profiles_dir

    import yaml

    src = profiles_dir() / "paper"
    prof = yaml.safe_load((src / "profile.yaml").read_text())
    d = tmp_path / "broken"
    d.mkdir()
    for key in ("platform", "model", "washout", "perception"):
        prof[key] = str((src / prof[key]).resolve())
    ctrl = (src / prof["controller"]).resolve()
    (d / "controller.yaml").write_text(edit(ctrl.read_text().replace("model: platform_model.yaml",
                                                                      f"model: {ctrl.parent / 'platform_model.yaml'}")))
    prof["controller"] = "controller.yaml"
    (d / "profile.yaml").write_text(yaml.safe_dump(prof))
    return d


@pytest.mark.parametrize("edit", [
    lambda t: t.replace("  priority: 50 ", "  priority: 200 "),          # the service's realtime section
    lambda t: t + "\nno_such_key: 1\n",                                    # the controller design's file
], ids=["realtime", "design"])
def test_up_refuses_a_rig_the_zygote_cannot_load_with_the_error_a_load_here_raises(tmp_path, edit):
    """``up`` leaves the rig's load to the zygote (issue 28): its refusal must be the very error a load in
    this process raises (the oracle), exit 2, no traceback, and no stage started."""
    from motioncue.errors import MotioncueError
    from motioncue.rig import load_rig
    from motioncue.service.rt import realtime_config

    prof = _broken_profile(tmp_path, edit)
    with pytest.raises(MotioncueError) as expected:
        realtime_config(load_rig(None, prof).design)
    logs = tmp_path / "logs"
    out = subprocess.run([sys.executable, "-m", "motioncue", "up", "--platform", str(prof), "--connect",
                          f"tcp/127.0.0.1:{free_port()}", "--log-dir", str(logs)],
                         capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert f"motioncue: error: {expected.value}" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr and "warm-up incomplete" not in out.stderr, out.stderr
    assert sorted(p.name for p in logs.iterdir()) == ["router.log"]       # no stage was started


def test_the_zygote_reports_its_rig_as_a_load_here_sees_it(z, tmp_path):
    """The facts ``up`` takes from the zygote instead of loading the rig itself, and a broken rig's error:
    the same class and message as a load in this process (the oracle)."""
    from motioncue.errors import MotioncueError
    from motioncue.rig import load_rig, rig_facts

    assert z.rig_verdict(5.0) == rig_facts(load_rig(None, "paper"))
    prof = _broken_profile(tmp_path, lambda t: t + "\nno_such_key: 1\n")
    with pytest.raises(MotioncueError) as expected:
        load_rig(None, prof)
    broken = zg.Zygote(ENV, stderr=subprocess.DEVNULL)
    try:
        broken.warm(str(prof))
        with pytest.raises(type(expected.value)) as got:
            broken.rig_verdict(120.0)
        assert str(got.value) == str(expected.value)
    finally:
        broken.close()
    assert zg.Zygote.rig_verdict(types.SimpleNamespace(warmed_for=None), 0.1) is None     # never asked: unknown


def test_up_leaves_the_rig_to_the_zygote(monkeypatch):
    """With the zygote's facts, ``up`` loads no rig of its own (the load it no longer does)."""
    import motioncue.rig
    from motioncue.flight import up

    def no_load(*a, **k):
        raise AssertionError("up loaded the rig itself")

    monkeypatch.setattr(motioncue.rig, "load_rig", no_load)
    facts = {"name": "paper", "plant_kind": "linear", "washout_path": "w.yaml"}
    assert up._check_rig(types.SimpleNamespace(preloaded_rig=lambda: facts), "paper") == facts
    with pytest.raises(AssertionError, match="up loaded the rig itself"):
        up._check_rig(types.SimpleNamespace(preloaded_rig=lambda: None), "paper")


@pytest.mark.parametrize("cold", [True, False])
def test_up_says_once_that_it_compiles_while_the_zygote_compiles(cold):
    """``up`` on a cold cache tells the operator what it is waiting for (issue 28), once; warm, nothing."""
    from motioncue.flight import up

    zyg = types.SimpleNamespace(cold=cold, warming=True, COMPILE_NOTICE=zg.Zygote.COMPILE_NOTICE)
    said, loops = [], []

    class Stop:                                  # set after a bounded number of supervision loops
        def is_set(self):
            return len(loops) >= 5

        def wait(self, t):
            loops.append(t)
            zyg.warming = len(loops) < 3         # warm after the second loop
            return self.is_set()

    sup = types.SimpleNamespace(zygote=zyg, poll=lambda: [])
    up._supervise(sup, Stop(), False, types.SimpleNamespace(poll=lambda: None), None, said.append)
    assert len(loops) == 5
    assert said == ([zg.Zygote.COMPILE_NOTICE] if cold else [])
    assert "compiling them" in zg.Zygote.COMPILE_NOTICE        # what motioncue bench's cold_runs looks for
