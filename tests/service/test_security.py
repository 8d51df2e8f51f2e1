"""Access control on loopback: a secured router refuses intruders, and only the controller moves the platform."""

import subprocess
import sys
import time

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.errors import ConfigError
from motioncue.service.security import access_control, read_users
from motioncue.service.transport import Fifo, Keys, free_port, open_session, reachable

KEYS = Keys("sim")
USERS = {"controller": "c-secret", "washout": "w-secret", "plant": "p-secret", "observer": "o-secret"}


@pytest.fixture
def secure_router(tmp_path):
    cred = tmp_path / "credentials.txt"
    cred.write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    ep = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen([sys.executable, "-m", "motioncue", "router", "--listen", ep, "--secure",
                             "--credentials", str(cred)], stderr=subprocess.PIPE)
    procs = [proc]
    try:
        t0 = time.monotonic()
        while not reachable(ep) and time.monotonic() - t0 < 20:
            time.sleep(0.05)
        assert reachable(ep)
        yield ep, tmp_path, procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(2)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=5)


def _client(ep, user=None):
    auth = {"user": user, "password": USERS[user]} if user else {}
    return open_session("client", [ep], **auth)


def test_unauthenticated_and_wrong_password_sessions_are_refused(secure_router):
    ep, _, _ = secure_router
    with pytest.raises(Exception, match="Unable to connect"):
        open_session("client", [ep])
    with pytest.raises(Exception):
        open_session("client", [ep], user="washout", password="wrong")
    s = _client(ep, "observer")
    s.close()


def test_only_the_controller_can_put_leg_commands(secure_router):
    ep, _, _ = secure_router
    plant, intruder, ctrl = _client(ep, "plant"), _client(ep, "washout"), _client(ep, "controller")
    try:
        got = Fifo()
        sub = plant.declare_subscriber(KEYS.legs_command, got)
        targets = Fifo()
        sub2 = plant.declare_subscriber(KEYS.legs_target, targets)
        time.sleep(0.5)
        cmd = wire.encode(wire.LegsCommand(np.full(6, 0.3), np.full(6, 12.0), 1, wire.Mode.ENGAGED), 1, 0.0)
        for _ in range(5):
            intruder.put(KEYS.legs_command, cmd)
            intruder.put(KEYS.legs_target, b"targets are fine")
        time.sleep(0.5)
        assert got.drain() == []                      # the intruder's commands never arrive
        assert len(targets.drain()) == 5              # other keys work for that user
        ctrl.put(KEYS.legs_command, cmd)
        time.sleep(0.5)
        assert got.drain() == [cmd]
        sub.undeclare()
        sub2.undeclare()
    finally:
        for s in (plant, intruder, ctrl):
            s.close()


def test_a_stage_without_the_controller_role_cannot_move_the_platform(secure_router):
    """The real plant stage on the secured router: 12 V from a non-controller user does nothing."""
    ep, tmp, procs = secure_router
    pw = tmp / "plant.pw"
    pw.write_text(USERS["plant"])
    plant = subprocess.Popen([sys.executable, "-m", "motioncue", "stage", "plant", "--connect", ep, "--user", "plant",
                              "--password-file", str(pw), "--exit-with-parent"], stderr=subprocess.PIPE)
    procs.append(plant)
    obs, intruder = _client(ep, "observer"), _client(ep, "washout")
    try:
        meas = Fifo()
        sub = obs.declare_subscriber(KEYS.legs_measured, meas)
        t0 = time.monotonic()
        first = None
        while first is None and time.monotonic() - t0 < 30:
            b = meas.get(0.1)
            if b is not None:
                first = wire.decode(b)[1]
        assert first is not None and first.command_seq == 0
        for i in range(200):
            intruder.put(KEYS.legs_command, wire.encode(
                wire.LegsCommand(np.full(6, 0.3), np.full(6, 12.0), 1, wire.Mode.ENGAGED), i + 1, 0.0))
            time.sleep(0.001)
        time.sleep(0.5)
        later = [wire.decode(b)[1] for b in meas.drain()]
        assert later and all(m.command_seq == 0 for m in later)        # no command was ever applied
        assert np.allclose(later[-1].lengths_m, first.lengths_m)
        sub.undeclare()
    finally:
        obs.close()
        intruder.close()


def test_acl_and_credentials_validation(tmp_path):
    f = tmp_path / "c.txt"
    f.write_text("controller:x\nbroken-line\n")
    with pytest.raises(ConfigError, match=r"line 2: expected user:password"):
        read_users(f)
    with pytest.raises(ConfigError, match=r"controller user\(s\) \['boss'\] are not in the credentials file"):
        access_control(["controller", "washout"], ("boss",))
    acl = access_control(["controller", "washout", "plant"])
    assert acl["subjects"][0]["usernames"] == ["washout", "plant"]
    assert acl["rules"][0]["key_exprs"] == ["motioncue/*/legs/command"]
