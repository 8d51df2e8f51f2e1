"""The shipped deployment files (deploy/): a unit set per host, consistent with the CLI and each other.

Issue 18.5: the simulation host runs router + fdm + washout + kinematics, the motion host router +
controller + hardware driver and no simulated plant; each with its host's router config, its own
system user and zenoh login. Checked statically (every option exists in the command it is given
to, every user is in the credentials example and the sysusers file) and by
``systemd-analyze verify`` in a scratch root.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from motioncue.cli import main

ROOT = Path(__file__).resolve().parents[1]
SYSTEMD = ROOT / "deploy" / "systemd"
HOSTS = {
    "sim-host": ({"router", "fdm", "washout", "kinematics"}, "motioncue-sim.target"),
    "motion-host": ({"router", "controller", "driver"}, "motioncue-motion.target"),
}
ONE_HOST = {"router", "fdm", "washout", "kinematics", "controller", "plant"}


def parse_unit(path: Path) -> dict[str, list[tuple[str, str]]]:
    """A unit file as {section: [(key, value), ...]} (keys may repeat, as in systemd)."""
    out: dict[str, list[tuple[str, str]]] = {}
    section = None
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith(("#", ";")):
            continue
        m = re.fullmatch(r"\[(\w+)\]", line)
        if m:
            section = m.group(1)
            out.setdefault(section, [])
            continue
        key, sep, value = line.partition("=")
        assert sep and section, f"{path}: not KEY=VALUE in a section: {line!r}"
        out[section].append((key.strip(), value.strip()))
    return out


def get(unit, section, key):
    vals = [v for k, v in unit.get(section, []) if k == key]
    return vals[-1] if vals else None


def units_of(host: str) -> dict[str, dict]:
    return {p.name[len("motioncue-"):-len(".service")]: parse_unit(p) for p in (SYSTEMD / host).glob("*.service")}


def credentials_example_users() -> set[str]:
    lines = (ROOT / "deploy" / "credentials.example").read_text().splitlines()
    return {l.split(":", 1)[0] for l in lines if l.strip() and not l.startswith("#")}


def sysusers(host: str) -> set[str]:
    text = (ROOT / "deploy" / "sysusers.d" / f"motioncue-{host}.conf").read_text()
    return {l.split()[1] for l in text.splitlines() if l.startswith("u ")}


def click_options(*path: str) -> set[str]:
    cmd = main
    for p in path:
        cmd = cmd.commands[p]
    return {o for prm in cmd.params for o in (*prm.opts, *prm.secondary_opts)}


@pytest.mark.parametrize("host", sorted(HOSTS))
def test_each_host_runs_its_own_stages_under_its_target(host):
    """Each host's units are the stages of its table, wanted by and part of its target, and none of them
    starts the simulated plant under another name (the driver's host: the test below, on the files)."""
    want, target = HOSTS[host]
    units = units_of(host)
    assert set(units) == want
    t = parse_unit(SYSTEMD / host / target)
    assert set(get(t, "Unit", "Wants").split()) == {f"motioncue-{n}.service" for n in want}
    for name, u in units.items():
        assert get(u, "Unit", "PartOf") == target and get(u, "Install", "WantedBy") == target, name
        assert "stage plant" not in get(u, "Service", "ExecStart")


def test_the_one_host_set_runs_every_stage_with_the_simulated_plant():
    """One host: everything including the simulated plant, no driver (checked once, not per host above)."""
    assert set(units_of("one-host")) == ONE_HOST


def test_no_shipped_unit_set_runs_a_simulated_plant_beside_a_driver():
    """Of every set in deploy/systemd/ (the files, not this module's tables): a host with the hardware driver
    has no simulated plant, and each set has one of the two."""
    sets = {d.name: set(units_of(d.name)) for d in SYSTEMD.iterdir() if d.is_dir()}
    assert set(sets) == {*HOSTS, "one-host"}
    for name, units in sets.items():
        assert not {"plant", "driver"} <= units, name
    assert sum("driver" in u for u in sets.values()) == 1 and sum("plant" in u for u in sets.values()) == 1


@pytest.mark.parametrize("host", sorted(HOSTS))
def test_every_process_has_its_own_user_and_zenoh_login(host):
    users = credentials_example_users()
    declared = sysusers(host)
    for name, u in units_of(host).items():
        user = get(u, "Service", "User")
        assert user == f"mc-{name}" and user in declared, (name, user)
        assert get(u, "Service", "Group") == "motioncue"
        if name == "router":
            continue
        argv = shlex.split(get(u, "Service", "ExecStart"))
        assert argv[argv.index("--connect") + 1] == "tcp/127.0.0.1:7447"     # the local router, loopback
        zuser = argv[argv.index("--user") + 1]
        assert zuser == name and zuser in users, (name, zuser)
        pwfile = argv[argv.index("--password-file") + 1]
        cred = re.fullmatch(r"%d/([\w-]+)", pwfile)
        assert cred, f"{name}: the password must come from the unit's credentials directory, got {pwfile}"
        loads = [v for k, v in u["Service"] if k == "LoadCredential"]
        assert f"{cred.group(1)}:/etc/motioncue/passwords/{name}" in loads
    assert "controller" in users and "driver" in users


@pytest.mark.parametrize("host", [*sorted(HOSTS), "one-host"])
def test_every_option_in_the_units_exists_in_its_command(host):
    drv = subprocess.run([sys.executable, str(ROOT / "examples" / "ideal_actuator_driver.py"), "--help"],
                         capture_output=True, text=True, timeout=60)
    assert drv.returncode == 0 and "--" in drv.stdout, drv.stderr      # else every driver option reads unknown
    drv_help = drv.stdout
    for p in (SYSTEMD / host).glob("*.service"):
        argv = shlex.split(get(parse_unit(p), "Service", "ExecStart"))
        opts = [a for a in argv if a.startswith("--")]
        if argv[0].endswith("/motioncue"):
            known = click_options(argv[1])
            if argv[1] == "stage":
                assert argv[2] in main.commands["stage"].params[0].type.choices
        else:
            assert argv[1].endswith("examples/ideal_actuator_driver.py")
            known = set(re.findall(r"--[\w-]+", drv_help))
        assert set(opts) <= known, f"{p.name}: unknown options {sorted(set(opts) - known)}"


@pytest.mark.parametrize("host, config", [("sim-host", "sim-host"), ("motion-host", "motion-host")])
def test_the_router_runs_its_hosts_config(host, config):
    argv = shlex.split(get(units_of(host)["router"], "Service", "ExecStart"))
    cfg = Path(argv[argv.index("--zenoh-config") + 1])
    assert cfg.name.startswith(config)
    shipped = ROOT / "deploy" / "zenoh" / cfg.name
    assert shipped.is_file(), f"{cfg.name} is not in deploy/zenoh/ (the secured per-host configs of issue 18.3)"
    text = shipped.read_text()
    assert '"tcp/127.0.0.1:7447"' in text and "multicast: { enabled: false }" in text
    if host == "sim-host":
        # its config logs in at the motion host as "sim-host": the unit supplies the real password
        u = units_of(host)["router"]
        assert argv[argv.index("--user") + 1] == "sim-host" and "sim-host" in credentials_example_users()
        cred = re.fullmatch(r"%d/([\w-]+)", argv[argv.index("--password-file") + 1])
        assert cred and f"{cred.group(1)}:/etc/motioncue/passwords/sim-host" in [
            v for k, v in u["Service"] if k == "LoadCredential"]


def test_the_fdm_unit_says_what_happens_when_the_scenario_ends():
    p = SYSTEMD / "sim-host" / "motioncue-fdm.service"
    u = parse_unit(p)
    assert get(u, "Service", "Restart") == "on-failure"       # exit 0 at the end: not restarted
    text = p.read_text()
    assert "When the scenario ends the fdm exits with code 0" in text and "Restart=always" in text
    readme = (ROOT / "deploy" / "README.md").read_text()
    assert "scenario ends" in readme


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="needs systemd-analyze")
@pytest.mark.parametrize("host", [*sorted(HOSTS), "one-host"])
def test_systemd_accepts_every_unit(host, tmp_path):
    """``systemd-analyze verify`` in a scratch root holding the system's units and stub executables."""
    root = tmp_path / "root"
    shutil.copytree("/usr/lib/systemd/system", root / "usr" / "lib" / "systemd" / "system", symlinks=True)
    dest = root / "etc" / "systemd" / "system"
    dest.mkdir(parents=True)
    for p in (SYSTEMD / host).iterdir():
        shutil.copy2(p, dest / p.name)
    for u in dest.glob("*.service"):
        exe = shlex.split(get(parse_unit(u), "Service", "ExecStart"))[0]
        stub = root / exe.lstrip("/")
        stub.parent.mkdir(parents=True, exist_ok=True)
        stub.write_text("#!/bin/sh\n")
        stub.chmod(0o755)
    out = subprocess.run(["systemd-analyze", "verify", f"--root={root}", "--man=no",
                          *sorted(str(p) for p in dest.iterdir())], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "" and out.stderr.strip() == "", out.stdout + out.stderr
    # and it does catch a mistake
    bad = dest / "motioncue-router.service"
    bad.write_text(bad.read_text().replace("KillSignal=", "KillSignall="))
    out = subprocess.run(["systemd-analyze", "verify", f"--root={root}", "--man=no", str(bad)],
                         capture_output=True, text=True, timeout=120)
    assert "Unknown key 'KillSignall'" in out.stderr


def test_sysusers_files_are_accepted(tmp_path):
    if shutil.which("systemd-sysusers") is None:
        pytest.skip("needs systemd-sysusers")
    (tmp_path / "etc").mkdir()
    files = [str(ROOT / "deploy" / "sysusers.d" / f"motioncue-{h}.conf") for h in HOSTS]
    out = subprocess.run(["systemd-sysusers", f"--root={tmp_path}", *files], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    passwd = (tmp_path / "etc" / "passwd").read_text()
    for h in HOSTS:
        run_as = {get(u, "Service", "User") for u in units_of(h).values()}   # from the units, not the files
        assert run_as and sysusers(h) == run_as, (h, run_as, sysusers(h))
        for user in run_as:
            assert re.search(rf"^{user}:x:\d+:\d+:", passwd, re.M), (h, user)
