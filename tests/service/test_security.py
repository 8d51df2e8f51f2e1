"""Access control on loopback: a secured router refuses intruders, and only the controller moves the platform."""

import json
import os
import re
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

from _support.net import start_router, stop_process

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

KEYS = Keys("sim")
DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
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
    from motioncue.service.transport import SessionError

    with pytest.raises(SessionError, match="refused a session without login: it is secured"):
        open_session("client", [ep])
    with pytest.raises(SessionError, match="refused the login of user 'washout': wrong user or password"):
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
        # events, not sleeps: the subscriptions are known to the publishers' side before anything is put
        pub_t = intruder.declare_publisher(KEYS.legs_target)
        assert _until(lambda: pub_t.matching_status.matching, 10.0)
        cmd = wire.encode(wire.LegsCommand(np.full(6, 0.3), np.full(6, 12.0), 1, wire.Mode.ENGAGED), 1, 0.0)
        seen_t = []
        for i in range(5):
            intruder.put(KEYS.legs_command, cmd)
            intruder.put("motioncue/**", cmd)         # a wildcard put would reach every subscriber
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
    assert leg["key_exprs"] == ["motioncue/*/legs/command", "motioncue/*/controller/status"] and leg["permission"] == "allow"
    # nobody but the controller subject gets an allow rule whose keys include legs/command
    others = [r for p in acl["policies"] if p["subjects"] == ["anyone"] for r in acl["rules"] if r["id"] in p["rules"]]
    assert not any(k.endswith("legs/command") and r["flows"] != ["egress"] for r in others for k in r["key_exprs"])


# ---------------------------------------------------------------- logins on every command, clear messages
def _motioncue(*args, env=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "motioncue", *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def _stage(ep, tmp, name, user):
    pw = tmp / f"{user}.pw"
    pw.write_text(USERS[user])
    return subprocess.Popen([sys.executable, "-m", "motioncue", "stage", name, "--connect", ep, "--user", user,
                             "--password-file", str(pw), "--exit-with-parent"], stderr=subprocess.DEVNULL)


def _latest_command(fifo, timeout_s):
    t0 = time.monotonic()
    last = None
    while time.monotonic() - t0 < timeout_s:
        for b in fifo.drain():
            last = wire.decode(b)[1]
        if last is not None:
            return last
        time.sleep(0.02)
    return last


def test_estop_on_a_secured_router_with_and_without_credentials(secure_router, platform):
    """12.4: with a login the e-stop parks a running controller (and is acknowledged); without, or with a
    wrong password, it fails with a message saying which, exit code 3, no traceback."""
    ep, tmp, procs = secure_router
    procs += [_stage(ep, tmp, "plant", "plant"), _stage(ep, tmp, "controller", "controller")]
    obs = _client(ep, "observer")
    try:
        cmds = Fifo()
        sub = obs.declare_subscriber(KEYS.legs_command, cmds)
        t0 = time.monotonic()
        mode = None
        while mode != wire.Mode.READY and time.monotonic() - t0 < 120:
            c = _latest_command(cmds, 1.0)
            mode = c.mode if c is not None else None
        assert mode == wire.Mode.READY, "the controller never raised the platform"
        (tmp / "observer.pw").write_text(USERS["observer"])
        (tmp / "wrong.pw").write_text("not-the-password")
        none = _motioncue("estop", "--connect", ep, "--timeout", "3")
        assert none.returncode == 3 and "refused a session without login: it is secured" in none.stderr
        assert "--user and --password-file" in none.stderr and "Traceback" not in none.stderr
        wrong = _motioncue("estop", "--connect", ep, "--user", "observer", "--password-file", str(tmp / "wrong.pw"))
        assert wrong.returncode == 3 and "refused the login of user 'observer'" in wrong.stderr, wrong.stderr
        assert "Traceback" not in wrong.stderr
        assert _latest_command(cmds, 1.0).mode == wire.Mode.READY          # neither reached the controller
        ok = _motioncue("estop", "--connect", ep, "--user", "observer", "--password-file", str(tmp / "observer.pw"))
        assert ok.returncode == 0 and "e-stop engaged: the controller acknowledged (mode ESTOP)" in ok.stderr, ok.stderr
        t0 = time.monotonic()
        c = None
        while time.monotonic() - t0 < 30:
            c = _latest_command(cmds, 1.0)
            if c is not None and np.max(np.abs(c.lengths_m - platform.parked_lengths_m)) < 1e-3:
                break
        assert c.mode == wire.Mode.ESTOP and not c.flags & wire.FLAG_MEASUREMENT_LOST
        assert np.max(np.abs(c.lengths_m - platform.parked_lengths_m)) < 1e-3          # parked
        env = {"MOTIONCUE_ZENOH_USER": "observer", "MOTIONCUE_ZENOH_PASSWORD": USERS["observer"]}
        rel = _motioncue("estop", "--release", "--connect", ep, env=env)             # the login from the environment
        assert rel.returncode == 0 and "e-stop released: the controller acknowledged (mode RAISING)" in rel.stderr
        sub.undeclare()
    finally:
        obs.close()


def test_every_session_command_says_why_it_cannot_connect(secure_router, tmp_path):
    """18.7: unreachable router vs refused login vs missing login, for listen, estop, stage and fly: no traceback."""
    ep, tmp, _ = secure_router
    dead = f"tcp/127.0.0.1:{free_port()}"
    (tmp / "wrong.pw").write_text("nope")
    cases = [
        (["listen", "legs/command", "--count", "1", "--connect", dead], "no zenoh router reachable at " + dead),
        (["estop", "--connect", dead], "no zenoh router reachable at " + dead),
        (["listen", "legs/command", "--count", "1", "--connect", ep], "refused a session without login"),
        (["listen", "legs/command", "--count", "1", "--connect", ep, "--user", "plant", "--password-file",
          str(tmp / "wrong.pw")], "refused the login of user 'plant'"),
        (["fly", "--connect", ep, "--out", str(tmp_path / "o"), "--no-plots"], "refused a session without login"),
    ]
    for args, msg in cases:
        p = _motioncue(*args)
        assert p.returncode == 3 and msg in p.stderr and "Traceback" not in p.stderr, (args, p.stderr)
    st = _motioncue("stage", "kinematics", "--connect", ep, "--user", "plant", "--password-file", str(tmp / "wrong.pw"))
    assert st.returncode == 3 and "refused the login of user 'plant'" in st.stderr and "Traceback" not in st.stderr


def test_a_supervisor_with_a_login_secures_the_router_it_starts(tmp_path):
    from motioncue.service.supervisor import Supervisor
    from motioncue.service.transport import SessionError

    ep = f"tcp/127.0.0.1:{free_port()}"
    sup = Supervisor(ep, user="pilot", password="s3cret")
    try:
        assert sup.start_router()
        cred = Path(sup._cred_dir) / "credentials.txt"
        assert oct(cred.stat().st_mode & 0o777) == "0o600"
        open_session("client", [ep], user="pilot", password="s3cret").close()
        with pytest.raises(SessionError, match="refused a session without login: it is secured"):
            open_session("client", [ep])
        with pytest.raises(SessionError, match="refused the login of user 'pilot'"):
            open_session("client", [ep], user="pilot", password="wrong")
    finally:
        sup.close()
    assert not cred.exists()                      # the temporary credentials are removed


def test_router_prints_the_endpoints_it_really_listens_on(tmp_path):
    cfg = tmp_path / "router.json5"
    cfg.write_text('{ mode: "router", listen: { endpoints: ["tcp/127.0.0.1:0"] },'
                   ' scouting: { multicast: { enabled: false }, gossip: { enabled: false } } }')
    proc = subprocess.Popen([sys.executable, "-m", "motioncue", "router", "--zenoh-config", str(cfg)],
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        m = re.search(r"listening on \['tcp/127\.0\.0\.1:(\d+)'\]", line)
        assert m and int(m.group(1)) > 0, line               # port 0 in the config: the real port printed
        ep = f"tcp/127.0.0.1:{m.group(1)}"
        assert reachable(ep)
        open_session("client", [ep]).close()
    finally:
        proc.send_signal(2)
        proc.wait(timeout=20)


def test_the_shipped_credentials_example_is_a_valid_zenoh_dictionary():
    users = read_users(DEPLOY / "credentials.example")
    assert {"controller", "fdm", "washout", "kinematics", "plant", "observer", "sim-host"} <= set(users)


def test_the_data_keys_of_the_allow_list_cover_every_key_but_the_controllers_own():
    """A key added to transport.Keys without adding it to the allow-list would be refused to every user;
    leg commands and the controller's status are the controller users' only."""
    k = Keys("r")
    props = [n for n, v in vars(Keys).items() if isinstance(v, property)]
    keys = {getattr(k, n) for n in props}
    allowed = {k.key(sfx) for sfx in DATA_KEY_SUFFIXES}
    assert keys - allowed == {k.legs_command, k.controller_status}
    assert allowed <= keys
    ctl = next(r for r in access_control(["controller"])["rules"] if r["id"] == "leg_commands")
    assert ctl["key_exprs"] == ["motioncue/*/legs/command", "motioncue/*/controller/status"]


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
        intruder.put(KEYS.legs_measured, b"measurements are fine")     # routed after the 80 (one session)
        fine = []
        assert _until(lambda: fine.extend(meas.drain()) or fine, 10.0), "the sentinel never arrived"
        assert fine == [b"measurements are fine"]
        assert got.drain() == []                        # none of the 80 arrived
        ctrl.put(KEYS.legs_command, cmd)
        ctrl.put(KEYS.legs_measured, b"after the command")              # and after the controller's
        assert _until(lambda: fine.extend(meas.drain()) or len(fine) > 1, 10.0), "the sentinel never arrived"
        assert got.drain() == [cmd]                     # the controller's does, exactly once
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
