"""Access control on loopback: a secured router refuses intruders, and only the controller moves the platform."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from motioncue.service import wire
from motioncue.errors import ConfigError
from motioncue.service.security import DATA_KEY_SUFFIXES, access_control, read_users
from motioncue.service.transport import Fifo, Keys, free_port, open_session, reachable

KEYS = Keys("sim")
DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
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
            intruder.put("motioncue/**", cmd)         # a wildcard put would reach every subscriber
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
    f.write_text("# a comment\ncontroller:x\n")
    with pytest.raises(ConfigError, match=r"c.txt: line 1: comments are not allowed"):
        read_users(f)
    f.write_text("controller:x\n\n washout : y \ncontroller:z\n")
    with pytest.raises(ConfigError, match=r"line 4: user 'controller' given twice"):
        read_users(f)
    f.write_text("controller:x\n\n washout : y \n")
    assert read_users(f) == ["controller", "washout"]
    with pytest.raises(ConfigError, match=r"controller user\(s\) \['boss'\] are not in the credentials file"):
        access_control(["controller", "washout"], ("boss",))
    with pytest.raises(ConfigError, match=r"at least one controller user"):
        access_control(["controller"], ())
    acl = access_control(["controller", "washout", "plant"])
    assert acl["default_permission"] == "deny"
    assert {"id": "controller", "usernames": ["controller"]} in acl["subjects"]
    leg = [r for r in acl["rules"] if r["id"] == "leg_commands"][0]
    assert leg["key_exprs"] == ["motioncue/*/legs/command"] and leg["permission"] == "allow"
    # nobody but the controller subject gets an allow rule whose keys include legs/command
    others = [r for p in acl["policies"] if p["subjects"] == ["anyone"] for r in acl["rules"] if r["id"] in p["rules"]]
    assert not any(k.endswith("legs/command") and r["flows"] != ["egress"] for r in others for k in r["key_exprs"])


def test_the_shipped_credentials_example_is_a_valid_zenoh_dictionary():
    users = read_users(DEPLOY / "credentials.example")
    assert {"controller", "fdm", "washout", "kinematics", "plant", "observer", "sim-host"} <= set(users)


def test_the_data_keys_of_the_allow_list_cover_every_key_but_leg_commands():
    """A key added to transport.Keys without adding it to the allow-list would be refused to every user."""
    k = Keys("r")
    props = [n for n, v in vars(Keys).items() if isinstance(v, property)]
    keys = {getattr(k, n) for n in props}
    allowed = {k.key(sfx) for sfx in DATA_KEY_SUFFIXES}
    assert keys - allowed == {k.legs_command}
    assert allowed <= keys


def _zenoh_section(conf, key):
    return json.loads(conf.get_json(key))


def _normalised_acl(acl: dict):
    import zenoh

    c = zenoh.Config()
    c.insert_json5("access_control", json.dumps(acl))
    return _zenoh_section(c, "access_control")


@pytest.mark.parametrize("name", ["router-secure.json5", "motion-host-secure.json5"])
def test_shipped_secure_configs_carry_the_same_allow_list_as_router_secure(name):
    import zenoh

    conf = zenoh.Config.from_file(str(DEPLOY / "zenoh" / name))
    assert _zenoh_section(conf, "access_control") == _normalised_acl(access_control(["controller"]))
    assert _zenoh_section(conf, "transport/auth/usrpwd")["dictionary_file"] == "/etc/motioncue/credentials.txt"


def _shipped_router_secure(tmp_path, users: dict) -> tuple[str, list]:
    """deploy/zenoh/router-secure.json5 with its /etc/motioncue prefix rewritten (the documented way)
    and the loopback port made free, run by `motioncue router --zenoh-config`."""
    etc = tmp_path / "etc" / "motioncue"
    etc.mkdir(parents=True)
    (etc / "credentials.txt").write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    port = free_port()
    text = (DEPLOY / "zenoh" / "router-secure.json5").read_text()
    assert text.count("tcp/127.0.0.1:7447") == 1
    cfg = tmp_path / "router-secure.json5"
    cfg.write_text(text.replace("/etc/motioncue", str(etc)).replace("tcp/127.0.0.1:7447", f"tcp/127.0.0.1:{port}"))
    return f"tcp/127.0.0.1:{port}", [sys.executable, "-m", "motioncue.cli", "router", "--zenoh-config", str(cfg)]


def test_a_user_added_to_the_credentials_cannot_command_legs_on_the_shipped_secure_config(tmp_path):
    """Issue 18.3: the shipped router-secure.json5 is an allow-list. A user it does not name
    (hwdriver, added to the credentials file) gets no leg command through, exact or wildcard key."""
    users = {**USERS, "hwdriver": "h-secret"}
    ep, argv = _shipped_router_secure(tmp_path, users)
    log = open(tmp_path / "router.log", "wb")
    proc = subprocess.Popen(argv, stdout=log, stderr=log)
    sessions = []
    try:
        t0 = time.monotonic()
        while not reachable(ep) and time.monotonic() - t0 < 20 and proc.poll() is None:
            time.sleep(0.05)
        assert reachable(ep), (tmp_path / "router.log").read_text()
        t0 = time.monotonic()
        while b"listening on" not in (tmp_path / "router.log").read_bytes() and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert f"listening on ['{ep}']" in (tmp_path / "router.log").read_text()     # the config's endpoint

        def login(u):
            s = open_session("client", [ep], user=u, password=users[u])
            sessions.append(s)
            return s

        plant, intruder, ctrl = login("plant"), login("hwdriver"), login("controller")
        got = Fifo()
        sub = plant.declare_subscriber(KEYS.legs_command, got)
        meas = Fifo()
        sub2 = plant.declare_subscriber(KEYS.legs_measured, meas)
        time.sleep(0.5)
        cmd = wire.encode(wire.LegsCommand(np.full(6, 0.3), np.full(6, 12.0), 1, wire.Mode.ENGAGED), 1, 0.0)
        for key in (KEYS.legs_command, "motioncue/**", "motioncue/*/legs/*", "**"):
            for _ in range(20):
                intruder.put(key, cmd)
        intruder.put(KEYS.legs_measured, b"measurements are fine")
        time.sleep(0.5)
        assert got.drain() == []                        # none of the 80 arrived
        assert meas.drain() == [b"measurements are fine"]
        ctrl.put(KEYS.legs_command, cmd)
        time.sleep(0.5)
        assert got.drain() == [cmd]                     # the controller's does
        sub.undeclare()
        sub2.undeclare()
    finally:
        for s in sessions:
            s.close()
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        log.close()
