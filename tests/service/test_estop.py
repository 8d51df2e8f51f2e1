"""`motioncue estop` waits for the controller's acknowledgement (issue 18.2), on loopback.

Acknowledged: mode ESTOP without FLAG_MEASUREMENT_LOST (an e-stop descent); on --release a mode
other than ESTOP. No acknowledgement within --timeout: exit code 4 and a message saying what was
seen. Every process started here is stopped here.
"""

import subprocess
import sys
import time

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.service.supervisor import Supervisor
from motioncue.service.transport import Fifo, Keys, free_port, open_session

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

KEYS = Keys("sim")


def _estop(ep, *args, timeout=60):
    return subprocess.run([sys.executable, "-m", "motioncue", "estop", "--connect", ep, *args], capture_output=True,
                          text=True, timeout=timeout)


def _last(fifo, timeout_s=1.0):
    t0 = time.monotonic()
    last = None
    while time.monotonic() - t0 < timeout_s or last is None and time.monotonic() - t0 < 5 * timeout_s:
        for b in fifo.drain():
            last = wire.decode(b)[1]
        time.sleep(0.02)
    return last


@pytest.fixture
def rig(tmp_path):
    ep = f"tcp/127.0.0.1:{free_port()}"
    sup = Supervisor(ep, "sim", log_dir=tmp_path / "logs")
    session = None
    try:
        sup.start_router()
        session = open_session("client", [ep])
        cmds = Fifo()
        sub = session.declare_subscriber(KEYS.legs_command, cmds)
        yield ep, sup, cmds
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
        sup.close()


def test_no_controller_no_acknowledgement(rig):
    ep, _, _ = rig
    p = _estop(ep, "--timeout", "1.5")
    assert p.returncode == 4, p.stderr
    assert "e-stop NOT acknowledged within 1.5 s: no leg command on motioncue/sim/legs/command at all" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.wallclock
def test_acknowledged_descent_release_and_measurement_loss_is_not_an_acknowledgement(rig, platform):
    ep, sup, cmds = rig
    sup.start_stage("plant")
    sup.start_stage("controller")
    t0 = time.monotonic()
    c = None
    while time.monotonic() - t0 < 120 and (c is None or c.mode != wire.Mode.READY):
        c = _last(cmds, 0.5)
    assert c is not None and c.mode == wire.Mode.READY, "the controller never raised the platform"
    p = _estop(ep, "--timeout", "10")
    assert p.returncode == 0 and "e-stop engaged: the controller acknowledged (mode ESTOP)" in p.stderr, p.stderr
    c = _last(cmds, 0.5)
    assert c.mode == wire.Mode.ESTOP and not c.flags & wire.FLAG_MEASUREMENT_LOST and np.any(c.voltages_v != 0.0)
    p = _estop(ep, "--release", "--timeout", "10")
    assert p.returncode == 0 and "e-stop released: the controller acknowledged (mode RAISING)" in p.stderr, p.stderr
    # the plant gone: 0 V in mode ESTOP flagged FLAG_MEASUREMENT_LOST, which is no acknowledgement
    sup.kill("plant")
    t0 = time.monotonic()
    while time.monotonic() - t0 < 20 and not (c.mode == wire.Mode.ESTOP and c.flags & wire.FLAG_MEASUREMENT_LOST):
        c = _last(cmds, 0.2)
    assert c.mode == wire.Mode.ESTOP and c.flags & wire.FLAG_MEASUREMENT_LOST and np.all(c.voltages_v == 0.0)
    p = _estop(ep, "--timeout", "2")
    assert p.returncode == 4, p.stderr
    assert "the controller commands 0 V because its leg measurements are lost" in p.stderr and "Traceback" not in p.stderr
