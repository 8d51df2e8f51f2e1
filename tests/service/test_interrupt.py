"""SIGINT / SIGTERM in every phase of `motioncue fly` (real time, lockstep) and `motioncue up`.

Each run is a real `motioncue` process on a free loopback port; the test watches its stderr and
the leg commands (a plain client of the run's router), signals it in one phase, and checks: the
platform parked, every process stopped, what was flown written, exit code 128 + signal, no
traceback. Every wait is bounded and every process started here is stopped here.
"""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.service.supervisor import PARK_WAIT_S, STOP_GRACE_S, StopRequest, Supervisor
from motioncue.service.transport import Fifo, Keys, free_port, open_session, reachable

from _support.net import LeftoverProcesses, wait_for

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

KEYS = Keys("sim")
ROOT = Path(__file__).resolve().parents[2]
#: a bound for a whole stop (park, stages, writing the outputs) on a loaded 2-core machine; the
#: stop's own budget (STOP_GRACE_S, PARK_WAIT_S) is enforced by the supervisor (tested below)
STOP_BOUND_S = 90.0


def _procs_with(text: str) -> list[int]:
    out = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if text in cmd and "pytest" not in cmd:
            out.append(int(pid))
    return out


def _wait(pred, timeout_s, step=0.05):
    return wait_for(pred, timeout_s, step)


class Run:
    """A `motioncue` command in its own session; stderr collected line by line."""

    def __init__(self, *args, env=None):
        self.port = free_port()
        self.ep = f"tcp/127.0.0.1:{self.port}"
        argv = [a.replace("{ep}", self.ep) for a in args]
        self.proc = subprocess.Popen([sys.executable, "-m", "motioncue", *argv], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, start_new_session=True,
                                     env={**os.environ, **(env or {})})
        self.err: list[str] = []
        self.out: list[str] = []
        self.t_signal = None
        self.session = None
        self.cmds = Fifo()
        self.seen: list = []          # (monotonic time, LegsCommand) of every command observed
        self._threads = [threading.Thread(target=self._read, args=(self.proc.stderr, self.err), daemon=True),
                         threading.Thread(target=self._read, args=(self.proc.stdout, self.out), daemon=True)]
        for t in self._threads:
            t.start()

    @staticmethod
    def _read(stream, lines):
        for line in stream:
            lines.append(line.rstrip("\n"))

    def line(self, pattern: str, timeout_s: float = 120.0) -> str:
        rx = re.compile(pattern)
        got = _wait(lambda: next((l for l in self.err if rx.search(l)), None), timeout_s)
        assert got, f"no stderr line matching {pattern!r} within {timeout_s} s; stderr:\n" + "\n".join(self.err)
        return got

    def join(self, timeout_s: float = 120.0) -> None:
        """Subscribe to the run's leg commands (once its router is up)."""
        assert _wait(lambda: reachable(self.ep), timeout_s), "the run's router never came up"
        self.session = open_session("client", [self.ep])
        self.sub = self.session.declare_subscriber(KEYS.legs_command, self.cmds)

    def pump(self) -> None:
        now = time.monotonic()
        for b in self.cmds.drain():
            try:
                self.seen.append((now, wire.decode(b)[1]))
            except wire.WireError:
                pass

    def mode(self, modes, timeout_s: float = 120.0) -> bool:
        return self.seen_command(lambda c: c.mode in modes, timeout_s)

    def seen_command(self, pred, timeout_s: float = 120.0) -> bool:
        """Whether a command satisfying ``pred`` is observed within ``timeout_s``."""
        def check():
            self.pump()
            return any(pred(c) for _, c in self.seen)
        return bool(_wait(check, timeout_s, 0.02))

    def signal(self, sig) -> None:
        self.t_signal = time.monotonic()
        self.proc.send_signal(sig)

    def finish(self, timeout_s: float = STOP_BOUND_S) -> int:
        t0 = time.monotonic()
        while self.proc.poll() is None and time.monotonic() - t0 < timeout_s:
            if self.session is not None:
                self.pump()
            time.sleep(0.05)
        assert self.proc.poll() is not None, "the command did not end; stderr:\n" + "\n".join(self.err)
        for t in self._threads:
            t.join(timeout=10)
        if self.session is not None:
            self.pump()
        return self.proc.returncode

    def after_signal(self) -> list:
        return [c for t, c in self.seen if t >= self.t_signal]

    def close(self) -> None:
        if self.session is not None:
            self.sub.undeclare()
            self.session.close()
            self.session = None
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)
        left = _wait(lambda: not _procs_with(f"127.0.0.1:{self.port}"), 15.0)
        if left is None:
            for pid in _procs_with(f"127.0.0.1:{self.port}"):
                os.kill(pid, signal.SIGKILL)
            raise LeftoverProcesses("processes outlived the command: " + " ".join(self.err[-5:]))

    def no_traceback(self) -> None:
        text = "\n".join(self.err + self.out)
        assert "Traceback" not in text, text

    def out_of_order(self, *patterns) -> str | None:
        """None when each pattern matches a stderr line after the previous pattern's line, else what is missing."""
        i = -1
        for pat in patterns:
            rx = re.compile(pat)
            nxt = next((k for k in range(i + 1, len(self.err)) if rx.search(self.err[k])), None)
            if nxt is None:
                return f"no line matching {pat!r} after line {i}"
            i = nxt
        return None

    def in_order(self, *patterns) -> None:
        """Each pattern matches a stderr line after the previous pattern's line."""
        why = self.out_of_order(*patterns)
        assert why is None, f"{why}; stderr:\n" + "\n".join(self.err)


@pytest.fixture(scope="module")
def flown():
    """The platform 'motioncue fly' and 'up' fly by default (the full-size profile)."""
    from motioncue.rig import FLIGHT_PROFILE, load_rig

    return load_rig(platform=FLIGHT_PROFILE).platform


@pytest.fixture
def run():
    runs = []

    def start(*args, **kw):
        r = Run(*args, **kw)
        runs.append(r)
        return r

    yield start
    for r in runs:
        r.close()


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def _log_t(out: Path) -> np.ndarray:
    with (out / "log.csv").open() as f:
        return np.array([float(r["t_s"]) for r in csv.DictReader(f)])


def key_paths(d, prefix=""):
    out = set()
    for k, v in d.items():
        out.add(prefix + k)
        if isinstance(v, dict):
            out |= key_paths(v, prefix + k + ".")
    return out


# ---------------------------------------------------------------- real-time fly, phase by phase
@pytest.mark.wallclock
def test_fly_sigterm_during_start_up_stops_everything_and_writes_nothing(run, tmp_path):
    out = tmp_path / "out"
    r = run("fly", "--connect", "{ep}", "--out", str(out), "--no-plots")
    r.line("start-up: router at")
    assert _wait(lambda: reachable(r.ep), 60.0)                       # the stages are being started
    r.signal(signal.SIGTERM)
    assert r.finish() == 143
    assert any("SIGTERM" in l and "nothing was flown" in l for l in r.err), r.err
    assert not out.exists()
    r.no_traceback()


@pytest.mark.wallclock
def test_fly_sigint_while_raising_parks_from_where_it_is(run, tmp_path, flown):
    platform = flown
    out = tmp_path / "out"
    r = run("fly", "--connect", "{ep}", "--out", str(out), "--no-plots")
    r.join()
    assert r.mode({wire.Mode.RAISING}), "the controller never started raising"
    # partly raised: a third of the way from parked to neutral, so the park has a way to go
    # (signalled at the raise's first command, the legs are still within the settle tolerance of
    # parked and the controller goes straight to PARKED)
    way_m = np.max(np.abs(platform.neutral_lengths_m - platform.parked_lengths_m))
    assert r.seen_command(lambda c: c.mode == wire.Mode.RAISING
                          and np.max(np.abs(c.lengths_m - platform.parked_lengths_m)) > way_m / 3), \
        "the raise never got a third of the way"
    r.signal(signal.SIGINT)
    assert r.finish() == 130
    modes = [c.mode for c in r.after_signal()]
    assert wire.Mode.PARKING in modes and modes[-1] == wire.Mode.PARKED, set(modes)
    assert np.max(np.abs(r.after_signal()[-1].lengths_m - platform.parked_lengths_m)) < 1e-3
    assert any("nothing was flown" in l for l in r.err), r.err
    assert not out.exists()
    r.no_traceback()


@pytest.mark.wallclock
def test_fly_sigint_when_engaged_parks_and_writes_what_was_flown(run, tmp_path, flown, dsg):
    """Also 18.7: its summary has the keys of an in-process flight's, and the phases are printed."""
    platform = flown
    out = tmp_path / "out"
    r = run("fly", "--connect", "{ep}", "--out", str(out))          # with the plots
    r.join()
    assert r.mode({wire.Mode.ENGAGED}), "never engaged"
    # a progress line after the run's own "engaged" before the signal: the controller's ENGAGED, seen
    # here, can come before the run prints it, and its first progress line before or after it (two clean
    # clones' runs: "engaged" after "flight 0.0 / 60.0", then the signal 3 s later, before the next one)
    assert _wait(lambda: r.out_of_order("engaged", r"flight \d+\.\d / 60\.0 s simulated") is None, 60.0), \
        "\n".join(r.err)
    time.sleep(3.0)                                  # more than 2 s flown, whichever line came first
    r.signal(signal.SIGINT)
    assert r.finish() == 130
    after = r.after_signal()
    modes = [c.mode for c in after]
    assert wire.Mode.PARKING in modes and modes[-1] == wire.Mode.PARKED, set(modes)
    assert np.max(np.abs(after[-1].lengths_m - platform.parked_lengths_m)) < 1e-3
    s = _summary(out)
    assert s["interrupted"] is True and s["stop_reason"].startswith("interrupted by SIGINT at t = ")
    assert 2.0 < s["duration_s"] < s["scenario_duration_s"] == 60.0
    t = _log_t(out)
    assert len(t) == round(s["duration_s"] * 120) and np.allclose(np.diff(t), 1 / 120, atol=1e-6)
    assert s["plots"] and all(Path(p).exists() for p in s["plots"])
    assert s["limit_violations"] == 0
    # the phases, in order, on a stderr that is not a terminal
    r.in_order("start-up:", "stages up", "platform raised", "engaged", r"flight \d+\.\d / 60\.0 s simulated",
               "SIGINT: stopping during flight", "controller stopped in mode PARKED", "interrupted by SIGINT")
    r.no_traceback()
    # the same summary keys as in-process (18.7)
    fast = subprocess.run([sys.executable, "-m", "motioncue", "fly", "--fast", "--duration", "2", "--no-plots",
                           "--json", "--out", str(tmp_path / "fast")], capture_output=True, text=True, timeout=600)
    assert fast.returncode == 0, fast.stderr
    inproc = json.loads(fast.stdout.strip().splitlines()[-1])
    assert key_paths(s) == key_paths(inproc)
    assert s["clamp_events_by_limit"].keys() == inproc["clamp_events_by_limit"].keys()
    assert all(isinstance(s["stage_time_s"][k], float) for k in ("fdm", "washout", "kinematics", "controller+plant"))
    assert (s["stage_time_basis"], inproc["stage_time_basis"]) == ("cpu", "wall")


@pytest.mark.wallclock
def test_fly_sigterm_while_parking_finishes_the_park_and_writes_the_whole_flight(run, tmp_path):
    out = tmp_path / "out"
    r = run("fly", "--duration", "3", "--connect", "{ep}", "--out", str(out), "--no-plots")
    r.join()
    r.line(r"flight done \(3\.\d s\); parking the platform", 180.0)
    r.signal(signal.SIGTERM)
    assert r.finish() == 143
    assert r.seen[-1][1].mode == wire.Mode.PARKED
    s = _summary(out)
    assert s["interrupted"] is False and s["duration_s"] == pytest.approx(3.0, abs=0.02)
    r.no_traceback()


@pytest.mark.wallclock
def test_a_stage_that_dies_ends_the_flight_naming_it(run, tmp_path):
    """12.3: the flight says which stage died, parks, writes what it has, within seconds."""
    out = tmp_path / "out"
    r = run("fly", "--connect", "{ep}", "--out", str(out), "--no-plots", "--json")
    r.join()
    assert r.mode({wire.Mode.ENGAGED})
    time.sleep(3.0)
    victims = [p for p in _procs_with(f"127.0.0.1:{r.port}")
               if "stage kinematics" in Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ").decode()]
    assert victims
    r.t_signal = time.monotonic()
    os.kill(victims[0], signal.SIGKILL)
    assert r.finish() == 1
    r.line(r"stage kinematics exited with code -9: ending the flight", 1.0)
    assert r.seen[-1][1].mode == wire.Mode.PARKED
    s = json.loads(r.out[-1])
    assert s["interrupted"] is True and "stage kinematics exited with code -9" in s["stop_reason"]
    assert s["limit_violations"] == 0
    t = _log_t(out)
    assert t[0] < 0.05 and t[-1] > 2.0 and np.allclose(np.diff(t), 1 / 120, atol=1e-6)
    r.no_traceback()


@pytest.mark.wallclock
def test_fly_lockstep_sigint_writes_what_was_flown(run, tmp_path):
    out = tmp_path / "out"
    r = run("fly", "--fast", "--transport", "zenoh", "--connect", "{ep}", "--out", str(out), "--no-plots")
    r.line(r"flight \d+\.\d / 60\.0 s simulated; about \d+ s to go", 240.0)
    r.signal(signal.SIGINT)
    assert r.finish() == 130
    s = _summary(out)
    assert s["interrupted"] is True and s["transport"] == "zenoh-lockstep" and 0.0 < s["duration_s"] < 60.0
    assert len(_log_t(out)) == round(s["duration_s"] * 120)
    r.no_traceback()


# ---------------------------------------------------------------- motioncue up
@pytest.mark.wallclock
def test_up_sigterm_during_start_up_exits_143(run):
    r = run("up", "--connect", "{ep}")
    assert _wait(lambda: reachable(r.ep), 60.0)
    r.signal(signal.SIGTERM)
    assert r.finish() == 143
    r.line("SIGTERM: parking the platform, then stopping every stage", 1.0)
    stopped = r.line("every stage stopped after", 1.0)
    # each stage stopped on its SIGINT, none killed at the deadline: a stage forked after the stop
    # was asked for used to lose its SIGINT and run on until killed (35 s; test_zygote has the oracle)
    assert "killed" not in stopped, stopped
    r.no_traceback()


@pytest.mark.wallclock
def test_up_sigint_when_engaged_parks_and_exits_130(run):
    r = run("up", "--connect", "{ep}")
    r.join()
    assert r.mode({wire.Mode.ENGAGED})
    r.line("controller: ENGAGED", 5.0)                   # up prints the controller's modes
    r.signal(signal.SIGINT)
    assert r.finish() == 130
    assert r.seen[-1][1].mode == wire.Mode.PARKED
    r.line("controller's last mode PARKED", 1.0)
    r.no_traceback()


# ---------------------------------------------------------------- the parts
@pytest.mark.wallclock
def test_shutdown_kills_what_does_not_stop_and_gives_the_park_only_to_a_commanding_controller():
    sup = Supervisor(f"tcp/127.0.0.1:{free_port()}")
    deaf = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(120)"
    polite = "import time\ntry:\n    time.sleep(120)\nexcept KeyboardInterrupt:\n    pass"
    try:
        for name, code in (("washout", deaf), ("fdm", polite), ("controller", deaf), ("plant", polite)):
            sup.procs[name] = subprocess.Popen([sys.executable, "-c", code])
        time.sleep(1.0)                                   # the handlers are installed
        t0 = time.monotonic()
        asked = []
        killed = sup.shutdown(controller_commanded=lambda: asked.append(1) or False)
        took = time.monotonic() - t0
        assert killed == ["washout", "controller"] and asked == [1]
        assert all(p.poll() is not None for p in sup.procs.values())
        assert sup.procs["fdm"].returncode == 0 and sup.procs["plant"].returncode == 0
        assert took < PARK_WAIT_S                         # a controller that never commanded gets no park
    finally:
        sup.close()


def test_stop_request_turns_signals_into_a_flag_and_an_exit_code():
    old = signal.getsignal(signal.SIGTERM)
    stop = StopRequest().install()
    try:
        assert not stop.is_set() and stop.exit_code == 1
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.wait(5.0) and stop.signum == signal.SIGTERM and stop.exit_code == 143 and stop.name == "SIGTERM"
        os.kill(os.getpid(), signal.SIGINT)
        assert _wait(lambda: stop.count == 2, 5.0)
        assert stop.exit_code == 143                      # the first signal counts
    finally:
        stop.restore()
    assert signal.getsignal(signal.SIGTERM) == old


def test_the_park_time_in_the_docs_is_the_controllers(dsg, platform):
    from motioncue.flight.zenoh_runner import park_time_s

    text = (ROOT / "docs" / "service.md").read_text()
    m = re.search(r"The park itself takes\s+([\d.]+) s from neutral", text)
    assert m, "docs/service.md must state the park time"
    assert float(m.group(1)) == round(park_time_s(dsg, platform), 2)
    assert f"`STOP_GRACE_S` ({STOP_GRACE_S:g} s)" in text and 2 * STOP_GRACE_S <= 5.0


def test_flight_report_phases_and_progress_at_the_real_rate():
    import io

    from motioncue.flight.zenoh_runner import FlightReport

    buf = io.StringIO()
    rep = FlightReport(buf, tty=False, every_s=0.0)
    rep.line("start-up: router")
    rep.progress(-0.004, 60.0, realtime=True)         # the first sample's stamp, rounded: never "-0.0"
    rep.progress(12.0, 60.0, realtime=True)
    rep.progress(30.0, 60.0, realtime=False, rate=0.5)
    assert buf.getvalue().splitlines() == ["motioncue: start-up: router",
                                           "motioncue: flight 0.0 / 60.0 s simulated; 60 s to go (real time)",
                                           "motioncue: flight 12.0 / 60.0 s simulated; 48 s to go (real time)",
                                           "motioncue: flight 30.0 / 60.0 s simulated; about 60 s to go (0.50x real time)"]
    tty = io.StringIO()
    rep = FlightReport(tty, tty=True, every_s=0.0)
    rep.progress(15.0, 60.0, realtime=True)
    assert tty.getvalue() == "\r\033[Kflight   15.0 / 60.0 s [#####               ] 45 s to go (real time)"
    rep.line("SIGINT: stopping")                      # a phase line clears the live line first
    assert tty.getvalue().endswith("\r\033[Kmotioncue: SIGINT: stopping\n")
    quiet = io.StringIO()
    rep = FlightReport(quiet, tty=False, every_s=5.0)
    for t in range(10):                               # many updates within 5 s: one line
        rep.progress(float(t), 60.0, realtime=True)
    assert len(quiet.getvalue().splitlines()) == 1


@pytest.mark.wallclock
def test_a_stalled_plant_is_a_measurement_loss_the_loop_recovers_from(run, tmp_path):
    """Found flying in real time on a loaded machine: the plant stage starved for 0.3 s. The controller must
    command the measurement-lost 0 V, restart from where the legs are now (never from an answer to a command
    long gone: that restarted it from a 6 mm old position, a reference jump), raise and engage again, and the
    flight ends normally with the fault reported and no limit violated. The stall is a SIGSTOP of the plant."""
    out, logs = tmp_path / "out", tmp_path / "logs"
    r = run("fly", "--duration", "14", "--connect", "{ep}", "--out", str(out), "--no-plots", "--json",
            "--stage-logs", str(logs))
    r.join()
    assert r.mode({wire.Mode.ENGAGED}), "never engaged"
    time.sleep(1.0)
    plant = [p for p in _procs_with(f"127.0.0.1:{r.port}")
             if "stage plant" in Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ").decode()]
    assert len(plant) == 1
    r.t_signal = time.monotonic()
    os.kill(plant[0], signal.SIGSTOP)
    try:
        time.sleep(0.6)
    finally:
        os.kill(plant[0], signal.SIGCONT)
    assert r.seen_command(lambda c: c.flags & wire.FLAG_MEASUREMENT_LOST and r.t_signal is not None, 20.0)

    def engaged_again():
        after = r.after_signal()
        i = next((k for k, c in enumerate(after) if c.flags & wire.FLAG_MEASUREMENT_LOST), None)
        return i is not None and any(c.mode == wire.Mode.ENGAGED for c in after[i:])
    assert r.seen_command(lambda c: engaged_again(), 60.0), "did not engage again after the loss"
    after = r.after_signal()
    i = next(k for k, c in enumerate(after) if c.flags & wire.FLAG_MEASUREMENT_LOST)
    modes = [c.mode for c in after[i:]]
    assert wire.Mode.RAISING in modes and modes.index(wire.Mode.RAISING) < modes.index(wire.Mode.ENGAGED)
    assert r.finish() == 0
    s = json.loads(r.out[-1])
    assert s["interrupted"] is False
    assert s["measurement_lost_periods"] > 0 and s["loop_restarts"] >= 1
    assert s["limit_violations"] == 0, s["limit_violations_by_kind"]
    assert s["max_abs_voltage_v"] <= s["voltage_limit_v"]
    r.line(r"warning: the controller lost the leg measurements for \d+ control periods \(0 V commanded\) "
           r"and restarted \d+ time", 1.0)
    assert "leg measurements lost" in (logs / "controller.log").read_text()
    r.no_traceback()
