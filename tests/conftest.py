import fcntl
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# the test helpers (tests/_support: independent oracles, router plumbing) import as ``_support``
sys.path.insert(0, str(Path(__file__).resolve().parent))

#: A test marked ``wallclock`` waits on the wall clock for real processes (engagement within a timeout,
#: a command rate, a park time): on a 2-core machine shared with other work such a wait can run out
#: without anything being wrong, so its *assertion* failing is run again, at most twice, five seconds
#: later. Nothing else is ever rerun: no pure test, no lockstep equality, no exception raised by the
#: code (TypeError, ConfigError, ...), and no leftover-process check (``_support.net.LeftoverProcesses``
#: is not an AssertionError, and excluded by name even when raised while an assertion unwinds).
WALLCLOCK_RERUN = pytest.mark.flaky(reruns=2, reruns_delay=5, only_rerun=["AssertionError"],
                                    rerun_except=["LeftoverProcesses"])


#: Tests that start a rig's processes (routers, stages, `motioncue fly/up`) or measure real-time
#: behaviour run one after the other, on one pytest-xdist worker (group ``rig``): two rigs at once on
#: a 2-core machine would measure each other. Every other test runs on either worker.
RIG_GROUP = pytest.mark.xdist_group("rig")


def _starts_a_rig(item) -> bool:
    return any(item.get_closest_marker(m) is not None for m in ("wallclock", "rig", "alone"))


#: Tests that measure the machine's timing (missed control periods, frame rates, command rates,
#: latencies; marked ``alone``) run with nothing beside them: an flock on a file the controller names,
#: exclusive for them, shared around every other test. On the 2-core CI machine a CPU-bound test
#: beside the rig's processes starved them (a controller missing READY for 60 s, a console drawing
#: 16 frames/s, a starved plant at its end stops), so every rig test ran alone, and the other worker
#: sat idle through the rig group (about 80 % of the suite's wall time, mostly waits on the wall
#: clock). The other rig tests now share the machine with tests that start no rig, and those run at
#: nice 19: the rig's processes (nice 0, the 1 kHz loops SCHED_FIFO) take the CPU whenever they want it.
_RIG_LOCK_KEY = "motioncue_rig_lock"
#: the niceness of a worker while it runs a test that starts no rig
IDLE_NICE = 19


def _kind(item) -> str:
    """``alone`` (measures timing), ``rig`` (starts a rig's processes) or ``other``."""
    if item.get_closest_marker("alone") is not None:
        return "alone"
    return "rig" if _starts_a_rig(item) else "other"


class _RigPhase:
    """This process's hold on the rig lock (exclusive for an ``alone`` test, else shared) and its niceness."""

    def __init__(self, path: str):
        self.fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        self.exclusive = False
        self.nice0 = os.getpriority(os.PRIO_PROCESS, 0)

    def _renice(self, nice: int) -> bool:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, nice)       # this thread: the one that runs the tests
            return True
        except OSError:                                    # lowering it back needs CAP_SYS_NICE
            return False

    def before(self, kind: str) -> None:
        if kind == "other":
            self._renice(max(self.nice0, IDLE_NICE))
        elif os.getpriority(os.PRIO_PROCESS, 0) != self.nice0 and not self._renice(self.nice0):
            kind = "alone"                 # cannot start a rig at its own priority: then nothing beside it
        if kind == "alone":
            if not self.exclusive:
                fcntl.flock(self.fd, fcntl.LOCK_EX)
                self.exclusive = True
            return
        if self.exclusive:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            self.exclusive = False
        fcntl.flock(self.fd, fcntl.LOCK_SH)

    def after(self) -> None:
        if not self.exclusive:
            fcntl.flock(self.fd, fcntl.LOCK_UN)


def pytest_configure(config):
    if hasattr(config, "workerinput"):              # an xdist worker: the controller named the lock
        path = config.workerinput.get(_RIG_LOCK_KEY)
        config._rig_phase = _RigPhase(path) if path else None
    else:
        config._rig_phase = None
        if config.pluginmanager.hasplugin("xdist") and config.getoption("numprocesses", None):
            fd, config._rig_lock_path = tempfile.mkstemp(prefix="motioncue-rig-", suffix=".lock")
            os.close(fd)


def pytest_unconfigure(config):
    path = getattr(config, "_rig_lock_path", None)
    if path:
        Path(path).unlink(missing_ok=True)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    path = getattr(node.config, "_rig_lock_path", None)
    if path:
        node.workerinput[_RIG_LOCK_KEY] = path


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    phase = item.config._rig_phase
    if phase is not None:
        phase.before(_kind(item))
    try:
        yield
    finally:
        if phase is not None:
            phase.after()


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("wallclock") is not None and item.get_closest_marker("sequence") is None:
            item.add_marker(WALLCLOCK_RERUN)
        if _starts_a_rig(item):
            item.add_marker(RIG_GROUP)
    # the rig group first (the alone tests first in it): it is the longest serial chain, so it starts at
    # once on one worker, and a worker that runs it has not been reniced for the other tests yet
    items.sort(key=lambda it: {"alone": 0, "rig": 1, "other": 2}[_kind(it)])


def pytest_terminal_summary(terminalreporter):
    """Every rerun by name, with the failure that caused it and the final outcome (also under ``-q``)."""
    tr = terminalreporter
    reruns = tr.stats.get("rerun", [])
    if not reruns:
        return
    final = {r.nodeid: r.outcome for key in ("passed", "failed", "error") for r in tr.stats.get(key, [])
             if getattr(r, "when", "call") in ("call", "setup", "teardown") and r.nodeid}
    tr.write_sep("=", f"{len(reruns)} rerun(s) of wall-clock tests", yellow=True, bold=True)
    for r in reruns:
        crash = getattr(r.longrepr, "reprcrash", None)
        why = crash.message.splitlines()[0] if crash is not None and crash.message else str(r.longrepr)[:200]
        tr.write_line(f"RERUN {r.nodeid} ({r.when}): {why}; finally {final.get(r.nodeid, 'unknown')}")


@pytest.fixture(scope="session")
def model():
    from motioncue.control.model import load_model

    return load_model()


@pytest.fixture(scope="session")
def dsg(model):
    from motioncue.control.controller import design

    return design(model)


@pytest.fixture(scope="session")
def platform(dsg):
    from motioncue.rig import platform_for

    return platform_for(dsg)


@pytest.fixture(scope="session")
def oracle(platform, model, dsg):
    """Independent limits of the default platform (tests/_support/oracle.py)."""
    from _support.oracle import Oracle

    return Oracle.of(platform, model, dsg.config.voltage_limit_v)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
