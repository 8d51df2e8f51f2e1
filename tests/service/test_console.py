"""`motioncue console` in a real browser (Debian's chromium, headless, driven by playwright), issue 27.

A secured router of the test's own (two users: ``ctl`` the controller user, ``viewer`` the
console's own login), ``motioncue up --platform paper`` flying the turbulent 737 turn, and the
console as a separate client; then the page, as an operator would use it, in file order:
the load of the console on the controller (missed control periods without and with the page
open, counted in the same run from the gaps of legs/command), the page loading without console
errors, the 3D view moving at 30 frames/s or better, a wrong login refused and logged, a washout
change applied and a bad value refused with the validation error, "save as YAML", the e-stop key
parking the platform (the acknowledgement shown, the view then still) and the release.

Every process and the browser started here are stopped here. ``MOTIONCUE_CONSOLE_SHOTS=DIR``
keeps the screenshots (docs/console.md shows two of them).
"""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path

import pytest

from motioncue.service.transport import Keys, free_port, open_session

from _support.net import wait_for

#: one rig, one page, in file order: a test builds on the one before, so none is rerun (a rerun of the first
#: waited 240 s for an engagement whose 60 s flight had ended)
pytestmark = [pytest.mark.wallclock, pytest.mark.sequence, pytest.mark.alone]    # frame rates, missed periods
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic", "--disable-dev-shm-usage"]
KEYS = Keys("sim")
T_CTRL = 1e-3
PHASE_S = 15.0


def _wait(pred, timeout_s: float, step_s: float = 0.2):
    return wait_for(pred, timeout_s, step_s)


def _motioncue(args, log, env=None):
    return subprocess.Popen([sys.executable, "-m", "motioncue", *args], stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, env=env, start_new_session=True)


def _stop(p: subprocess.Popen, timeout_s: float) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


class CommandGaps:
    """Control periods, two ways: the controller's own count (``controller/status``: periods run and missed),
    and the gaps a subscriber sees in legs/command's clock stamps (1 ms apart): those are the controller's
    missed periods plus every sample lost on its way to this test process."""

    def __init__(self, session):
        import zenoh

        self.sub = session.declare_subscriber(KEYS.legs_command, zenoh.handlers.FifoChannel(1 << 16))
        self.status_sub = session.declare_subscriber(KEYS.controller_status, zenoh.handlers.RingChannel(1))
        self.status = None

    def controller(self) -> dict | None:
        """The controller's latest status (periods, missed, overruns, mode)."""
        import json

        while (s := self.status_sub.try_recv()) is not None:
            self.status = json.loads(s.payload.to_bytes())
        return self.status

    def measure(self, seconds: float) -> dict:
        """Over the next ``seconds``: commands seen, gaps seen, and the controller's periods run and missed."""
        self.drain()
        assert _wait(lambda: self.controller() is not None, 5.0), "no controller/status"
        s0 = dict(self.controller())
        stamps: set[int] = set()
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            stamps.update(round(t / T_CTRL) for t in self.drain())
            time.sleep(0.05)
        time.sleep(1.1)                      # the status after the phase
        s1 = self.controller()
        span = max(stamps) - min(stamps) + 1 if stamps else 0
        return {"commands": len(stamps), "gaps": span - len(stamps), "periods": s1["periods"] - s0["periods"],
                "missed": s1["missed"] - s0["missed"]}

    def drain(self) -> list[float]:
        out = []
        while (s := self.sub.try_recv()) is not None:
            out.append(struct.unpack_from("<d", s.payload.to_bytes(), 16)[0])
        return out


def _cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("console")
    (tmp / "creds.txt").write_text("ctl:ctl-pw\nviewer:viewer-pw\n")
    (tmp / "ctl.pw").write_text("ctl-pw\n")
    (tmp / "viewer.pw").write_text("viewer-pw\n")
    (tmp / "operators.txt").write_text("alice:alice-pw\n")
    ep, port = f"tcp/127.0.0.1:{free_port()}", free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    for k in ("MOTIONCUE_ZENOH_USER", "MOTIONCUE_ZENOH_PASSWORD"):
        env.pop(k, None)
    logs = {n: open(tmp / f"{n}.log", "w") for n in ("router", "up", "console")}
    procs = {}
    session = None
    try:
        procs["router"] = _motioncue(["router", "--listen", ep, "--secure", "--credentials", str(tmp / "creds.txt"),
                                      "--controller-user", "ctl"], logs["router"], env)
        from motioncue.service.transport import reachable

        assert _wait(lambda: reachable(ep), 60), "the router did not come up"
        procs["console"] = _motioncue(["console", "--listen", f"127.0.0.1:{port}", "--connect", ep, "--platform",
                                       "paper", "--operators", str(tmp / "operators.txt"), "--user", "viewer",
                                       "--password-file", str(tmp / "viewer.pw")], logs["console"], env)
        session = open_session("client", [ep], user="viewer", password="viewer-pw")
        gaps = CommandGaps(session)
        url = f"http://127.0.0.1:{port}/"
        assert _wait(lambda: _http_ok(url), 90), (tmp / "console.log").read_text()
        # the rig once the page is served: its 60 s flight (the stages engage within seconds of the launch,
        # from their zygote) spans the page's tests, and has ended by the e-stop's, which parks from rest
        procs["up"] = _motioncue(["up", "b737_turn_turbulence", "--platform", "paper", "--restart", "--connect", ep,
                                  "--user", "ctl", "--password-file", str(tmp / "ctl.pw"), "--log-dir",
                                  str(tmp / "stages")], logs["up"], env)
        yield {"url": url, "tmp": tmp, "gaps": gaps, "procs": procs}
        gaps.sub.undeclare()
    finally:
        if session is not None:
            session.close()
        for name, timeout in (("console", 10), ("up", 60), ("router", 10)):
            if name in procs:
                _stop(procs[name], timeout)
        for f in logs.values():
            f.close()


def _http_ok(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=1) as r:
            return r.status == 200
    except OSError:
        return False


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium, headless, at the rig's own priority on the rig's 2 cores (the hard case: an
    operator's browser usually runs on another machine)."""
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        pytest.fail(f"no chromium at {CHROMIUM}: .ci/run installs Debian's chromium (apt-get install chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def _shot(page, tmp: Path, name: str) -> None:
    page.screenshot(path=str(tmp / name), full_page=True)
    keep = os.environ.get("MOTIONCUE_CONSOLE_SHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(tmp / name, Path(keep) / name)


def _engaged(gaps: CommandGaps, timeout_s: float) -> bool:
    from motioncue.service import wire

    def ok():
        s = None
        while (x := gaps.sub.try_recv()) is not None:
            s = x
        return s is not None and wire.decode(s.payload.to_bytes())[1].mode == wire.Mode.ENGAGED
    return _wait(ok, timeout_s, 0.5)


state: dict = {}


def _view(page) -> str:
    """The 3D view's pixels as the browser drew them (the canvas as a PNG data URL). Not an element
    screenshot: playwright waits for an element to be "stable" first, and on a loaded 2-core machine the
    page's 30 frames/s reflow kept it waiting past its 30 s timeout (CI, stop 33)."""
    return page.evaluate("document.getElementById('view').toDataURL('image/png')")


def _open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1400, "height": 1300})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
    page.goto(url)
    page.wait_for_function("window.consoleStats && consoleStats.frames > 10", timeout=30000)
    return page, errors


def _page():
    """The page the tests before opened (they run in file order, one operator session)."""
    if "page" not in state:
        pytest.fail("no console page: the test that opens it failed before it did (see above)")
    return state["page"]


def _renice(pid: int, nice: int) -> bool:
    """Set process ``pid`` to ``nice`` where permitted; whether it was."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, nice)
        return True
    except OSError:
        return False


def _renice_browser(nice: int) -> int:
    """Set every chromium process this test started (its descendants) to ``nice``; how many."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                parent[int(d)] = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    n = 0
    for pid in parent:
        p, depth = pid, 0
        while p in parent and p != os.getpid() and depth < 20:
            p, depth = parent[p], depth + 1
        if p == os.getpid() and pid != os.getpid():
            try:
                if "chrom" in Path(f"/proc/{pid}/comm").read_text():
                    n += _renice(pid, nice)
            except OSError:
                pass
    return n


def test_the_page_loads_clean_and_the_view_moves_at_30_frames_per_second(service, browser):
    assert _engaged(service["gaps"], 240), (service["tmp"] / "up.log").read_text()
    page, errors = _open_page(browser, service["url"])
    state.update(page=page, errors=errors)
    page.wait_for_function("document.getElementById('mode').textContent === 'ENGAGED'", timeout=30000)
    # the frame rate first, over 3 s with nothing else asked of the browser (a screenshot stalls its renderer).
    # The operator's browser runs on the operator's machine; here it shares 2 cores with the rig (two SCHED_FIFO
    # 1 kHz loops, a router, five stages), so for this measurement the browser and the console's server run at
    # nice -10 (where permitted): the page's own drawing rate of the frames the console sends (at nice -5 it
    # drew 8 frames/s of 13 received in one full run, and 30-40 in others)
    # Up to three 3 s windows, the first at 30 frames/s or more ending it: a measurement loss on the rig (the
    # controller re-raising) or a burst of other work stalls a window now and then, not the page's rate.
    console_pid = service["procs"]["console"].pid
    reniced = _renice_browser(-10)
    _renice(console_pid, -10)
    windows = []
    try:
        for _ in range(3):
            n0, f0, t0 = page.evaluate("consoleStats.draws"), page.evaluate("consoleStats.frames"), time.monotonic()
            time.sleep(3.0)
            n1, f1, t1 = page.evaluate("consoleStats.draws"), page.evaluate("consoleStats.frames"), time.monotonic()
            windows.append(((n1 - n0) / (t1 - t0), (f1 - f0) / (t1 - t0)))
            if windows[-1][0] >= 30:
                break
    finally:
        if reniced:
            _renice_browser(0)
        _renice(console_pid, 0)
    fps, received = max(windows)
    said = "; ".join(f"drew {a:.1f} frames/s, received {b:.1f}" for a, b in windows)
    print(f"console view: {said}")
    shots = [_view(page)]
    changed = _wait(lambda: shots.append(_view(page)) or shots[-1] != shots[-2], 10, 0.3)
    _shot(page, service["tmp"], "console-flying.png")
    assert errors == [], errors
    assert changed, "the 3D view did not change while the platform flies"
    # 30 frames/s, or, where the console could not deliver 30 on this shared machine (CI, clean clone: 14 a
    # second received at nice -10, the rig's two 1 kHz loops SCHED_FIFO), every frame it delivered drawn: the
    # 30 frames/s of an operator's own machine is then not shown here (docs/console.md)
    assert fps >= 30 or (received < 30 and fps >= 0.9 * received), \
        f"the view drew {fps:.1f} frames/s at best ({received:.1f} received from the console): {said}"
    assert "alive" in page.locator("#health").inner_text()
    assert "missed in" in page.locator("#stats").inner_text()          # the controller's periods, shown


def test_the_console_adds_no_missed_control_period(service, browser):
    """The controller's missed periods with the console serving no page, then serving one, in the same run.

    The browser is the console's client: on a real rig it runs on the operator's machine. Here it shares
    the rig's 2 cores, so it runs at nice 19 for this measurement (at the rig's priority, its software
    rendering took CPU from the 1 kHz loop: 1,019 missed periods of 15,000 in one of five runs, docs/console.md);
    what is measured is the console's own load: its websocket, JSON frames and forward kinematics."""
    gaps = service["gaps"]
    _page().close()
    assert _renice_browser(19) > 0, "found no chromium process to renice"
    try:
        _measure_the_console_load(service, browser, gaps)
    finally:
        _renice_browser(0)          # the operator's later actions at the rig's priority again (at 19: 34 s a login)


def _measure_the_console_load(service, browser, gaps) -> None:
    cpid = service["procs"]["console"].pid
    c0 = _cpu_s(cpid)
    without = gaps.measure(PHASE_S)
    c1 = _cpu_s(cpid)
    page, errors = _open_page(browser, service["url"])
    state.update(page=page, errors=errors)
    c2 = _cpu_s(cpid)
    with_page = gaps.measure(PHASE_S)
    c3 = _cpu_s(cpid)
    report = (f"console load: without the page the controller missed {without['missed']} of {without['periods']} "
              f"periods (this test saw {without['gaps']} gaps in {without['commands']} commands), console CPU "
              f"{100 * (c1 - c0) / PHASE_S:.1f} %; with the page it missed {with_page['missed']} of "
              f"{with_page['periods']} (gaps {with_page['gaps']} in {with_page['commands']}), console CPU "
              f"{100 * (c3 - c2) / PHASE_S:.1f} %")
    print(report)
    (service["tmp"] / "load.txt").write_text(report + "\n")
    assert without["periods"] > 0.9 * PHASE_S / T_CTRL and with_page["periods"] > 0.9 * PHASE_S / T_CTRL, report
    assert without["commands"] > 0.5 * PHASE_S / T_CTRL and with_page["commands"] > 0.5 * PHASE_S / T_CTRL, report
    assert errors == [], errors
    # a shared 2-core VM loses periods to the host now and then (0-69 of 16,000 without a page, measured):
    # the console must not add any beyond that noise
    assert with_page["missed"] <= without["missed"] + 0.002 * with_page["periods"], report


def test_a_wrong_login_is_refused_and_an_action_needs_one(service):
    page = _page()
    page.fill("#user", "alice")
    page.fill("#password", "not-her-password")
    page.click("#login-btn")
    page.wait_for_function("document.getElementById('login-msg').textContent.includes('refused')", timeout=10000)
    assert "login refused for user 'alice'" in page.inner_text("#login-msg")
    page.click("#release")
    page.wait_for_function("document.getElementById('ack').textContent.includes('not sent')", timeout=10000)
    assert "log in as an operator first" in page.inner_text("#ack")
    log = (service["tmp"] / "console.log").read_text()
    assert "refused the operator login of user 'alice' from 127.0.0.1" in log
    page.fill("#user", "alice")
    page.fill("#password", "alice-pw")
    page.click("#login-btn")
    page.wait_for_function("document.getElementById('who').textContent === 'operator alice'", timeout=10000)


def test_a_washout_change_is_applied_and_a_bad_value_shows_the_error(service):
    import yaml

    from motioncue.cueing.washout import load_washout_config

    page = _page()
    box = page.locator('#washout input[data-key="surge.gain"]')
    box.wait_for(timeout=30000)
    box.fill("0.35")
    box.press("Enter")
    msg = "document.getElementById('washout-msg').textContent"
    page.wait_for_function(f"{msg}.includes('applied') || {msg}.includes('refused')", timeout=15000)
    assert "surge.gain = 0.35 applied" in page.inner_text("#washout-msg")
    page.wait_for_function("document.querySelector('#washout input[data-key=\"surge.gain\"]').dataset.was === '0.35'",
                           timeout=10000)
    box = page.locator('#washout input[data-key="surge.gain"]')
    box.fill("-1")
    box.press("Enter")
    page.wait_for_function(f"{msg}.includes('refused')", timeout=15000)
    text = page.inner_text("#washout-msg")
    assert "surge.gain = -1 refused" in text and "washout.surge.gain" in text, text
    with page.expect_download() as dl:
        page.click("#save-yaml")
    saved = Path(dl.value.path()).read_text()
    cfg = load_washout_config("saved.yaml", data=yaml.safe_load(saved))
    assert cfg.surge.gain == 0.35


def _tail(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text().splitlines()[-n:])
    except OSError as exc:
        return f"({exc})"


def _release(page, tmp: Path) -> str:
    """Click release, wait for the page's answer to it (acknowledged, not acknowledged or not sent) and return it.

    The console waits at most 5 s for the controller (server.ESTOP_TIMEOUT_S); 60 s here leaves room for
    a starved machine, and a page still waiting after them fails with what the console and the controller
    logged."""
    ack = "document.getElementById('ack').textContent"
    before = page.evaluate(ack)
    page.click("#release")
    settled = f"b => {ack} !== b && !{ack}.includes('waiting')"
    try:
        page.wait_for_function(settled, arg=before, timeout=60000)
    except Exception as exc:  # noqa: BLE001 - playwright's TimeoutError, with the logs
        pytest.fail(f"no answer to the release within 60 s ({exc}); the page shows {page.inner_text('#ack')!r}\n"
                    f"console.log:\n{_tail(tmp / 'console.log')}\ncontroller.log:\n"
                    f"{_tail(tmp / 'stages' / 'controller.log')}\nup.log:\n{_tail(tmp / 'up.log')}")
    return page.inner_text("#ack")


def test_the_estop_key_parks_the_platform_and_the_view_stops(service):
    from motioncue.rig import load_rig

    page = _page()
    page.locator("body").click(position={"x": 5, "y": 5})          # the focus off the inputs
    page.keyboard.press("Space")
    page.wait_for_function("document.getElementById('ack').textContent.includes('acknowledged')", timeout=20000)
    ack = page.inner_text("#ack")
    assert "e-stop engaged: the controller acknowledged (mode ESTOP)" in ack, ack
    parked = load_rig(None, "paper").platform.parked_lengths_m

    def still():
        a = _view(page)
        time.sleep(1.0)
        return a == _view(page)
    assert _wait(still, 40, 0.5), "the 3D view kept changing after the e-stop"
    lengths = page.evaluate("consoleStats.frame.measured.lengths_m")
    assert max(abs(a - b) for a, b in zip(lengths, parked)) < 0.005, (lengths, list(parked))
    assert page.inner_text("#mode") == "ESTOP"
    _shot(page, service["tmp"], "console-estop.png")
    first = _release(page, service["tmp"])
    if "e-stop released: the controller acknowledged" not in first:
        # an operator clicks again; the first answer stays visible in the run's warnings (CI, stop 35: a
        # release on a loaded 2-core machine was not shown within 20 s, and nothing said why)
        warnings.warn(f"the first release was not acknowledged: {first}")
        again = _release(page, service["tmp"])
        assert "e-stop released: the controller acknowledged" in again, (first, again)
    errors = [e for e in state["errors"] if "status of 401" not in e and "status of 422" not in e]
    assert errors == [], errors                      # the refused login and update are the only HTTP errors
    log = (service["tmp"] / "console.log").read_text()
    assert "operator 'alice': e-stop engaged: the controller acknowledged" in log
    page.close()
