"""Access control on loopback: a secured router refuses intruders, and only the controller moves the platform."""

import subprocess
import sys
import time

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.errors import ConfigError
from motioncue.service.security import access_control, read_users
from motioncue.service.transport import Fifo, Keys, open_session

from _support.net import start_router, stop_process

KEYS = Keys("sim")
USERS = {"controller": "c-secret", "washout": "w-secret", "plant": "p-secret", "observer": "o-secret"}


@pytest.fixture
def secure_router(tmp_path):
    cred = tmp_path / "credentials.txt"
    cred.write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    proc, ep, _ = start_router(tmp_path / "router.log", ["--secure", "--credentials", str(cred)])
    procs = [proc]
    try:
        yield ep, tmp_path, procs
    finally:
        for p in reversed(procs):
            stop_process(p)


def _until(pred, timeout_s):
    """Poll ``pred`` until true, at most timeout_s (every wait bounded)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if pred():
            return True
        time.sleep(0.02)
    return bool(pred())


def _client(ep, user=None):
    auth = {"user": user, "password": USERS[user]} if user else {}
    return open_session("client", [ep], **auth)


def test_unauthenticated_and_wrong_password_sessions_are_refused(secure_router):
    ep, _, _ = secure_router
    with pytest.raises(Exception, match="Unable to connect"):
        open_session("client", [ep])
    with pytest.raises(Exception, match="Unable to connect") as wrong:
        open_session("client", [ep], user="washout", password="wrong")
    assert type(wrong.value).__module__.startswith("zenoh") or "zenoh" in type(wrong.value).__name__.lower() \
        or type(wrong.value).__name__ == "ZError"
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
        # events, not sleeps: the subscriptions are known to the publishers' side before anything is put
        pub_t = intruder.declare_publisher(KEYS.legs_target)
        assert _until(lambda: pub_t.matching_status.matching, 10.0)
        cmd = wire.encode(wire.LegsCommand(np.full(6, 0.3), np.full(6, 12.0), 1, wire.Mode.ENGAGED), 1, 0.0)
        seen_t = []
        for i in range(5):
            intruder.put(KEYS.legs_command, cmd)
            pub_t.put(b"targets are fine %d" % i)
        # the five targets, put after each command on the same session, arrive: the commands had their chance
        assert _until(lambda: seen_t.extend(targets.drain()) or len(seen_t) >= 5, 10.0)
        assert len(seen_t) == 5                        # other keys work for that user
        assert got.drain() == []                       # the intruder's commands never arrived
        ctrl.put(KEYS.legs_command, cmd)
        first = got.get(10.0)
        assert first == cmd                            # the controller's does
        ctrl.put(KEYS.legs_target, b"sentinel")        # after it on the controller's session
        assert _until(lambda: targets.get(0.1) == b"sentinel", 10.0)
        assert got.drain() == []                       # exactly one command arrived
        pub_t.undeclare()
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
    with open(tmp / "plant.log", "wb") as log:        # a file: a pipe nobody reads blocks the child at 64 KB
        plant = subprocess.Popen([sys.executable, "-m", "motioncue", "stage", "plant", "--connect", ep, "--user",
                                  "plant", "--password-file", str(pw), "--exit-with-parent"], stdout=log, stderr=log)
    procs.append(plant)
    obs, intruder = _client(ep, "observer"), _client(ep, "washout")
    try:
        meas = Fifo()
        sub = obs.declare_subscriber(KEYS.legs_measured, meas)
        t0 = time.monotonic()
        first = None
        while first is None and time.monotonic() - t0 < 120:       # generous: a loaded 2-core machine
            b = meas.get(0.1)
            if b is not None:
                first = wire.decode(b)[1]
        assert first is not None and first.command_seq == 0
        sentinel = Fifo()
        sub_s = obs.declare_subscriber(KEYS.legs_target, sentinel)
        pub_s = intruder.declare_publisher(KEYS.legs_target)
        assert _until(lambda: pub_s.matching_status.matching, 10.0)
        for i in range(200):
            intruder.put(KEYS.legs_command, wire.encode(
                wire.LegsCommand(np.full(6, 0.3), np.full(6, 12.0), 1, wire.Mode.ENGAGED), i + 1, 0.0))
        pub_s.put(b"after the commands")                # routed after them: the router has handled all 200
        assert sentinel.get(10.0) == b"after the commands"
        meas.drain()
        later = []
        assert _until(lambda: later.extend(wire.decode(b)[1] for b in meas.drain()) or len(later) >= 50, 20.0)
        assert all(m.command_seq == 0 for m in later)        # no command was ever applied
        assert np.allclose(later[-1].lengths_m, first.lengths_m)
        sub_s.undeclare()
        pub_s.undeclare()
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
