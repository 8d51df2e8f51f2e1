"""The two-host deployment of deploy/README.md, in two network namespaces joined by a veth pair.

Sim host (192.0.2.10): router, fdm, washout, kinematics. Motion host (192.0.2.20): router,
controller, plant (the driver's stand-in), and an observer (`motioncue listen legs/command
--json`, as a driver would subscribe). Parametrised: "secure" runs the shipped
deploy/zenoh/*-secure.json5 (mutual TLS between the routers, logins, the leg-command
allow-list) with certificates from `motioncue certs`' module; "open" runs the shipped
deploy/zenoh/sim-host.json5 and motion-host.json5 and pins today's behaviour, exposure included.

Only the veth's two documentation addresses and each namespace's loopback are used;
multicast scouting is off in every config. The module fixture removes the namespaces and
every process (stdout/stderr in files under the test's tmp folder) even when a test fails.
Needs root and `ip netns`; skipped otherwise.
"""

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tests._support.twohost import MOTION, SIM, NetnsPair, TwoHostDeployment, netns_unavailable
from motioncue.service.wire import FLAG_MEASUREMENT_LOST

REASON = netns_unavailable()
# two rigs in namespaces: every test of the module is in the rig group (tests/conftest.py), so none runs
# beside another worker's test (CI, stop 33: its tests outside the group lost READY for 60 s)
pytestmark = [pytest.mark.skipif(REASON is not None, reason=REASON or ""), pytest.mark.rig,
              pytest.mark.alone]                   # the control rate across the hosts, a partition's timing

PROBE = Path(__file__).with_name("zprobe.py")
SCENARIO = "c172_takeoff"
KEY = "motioncue/sim/legs/command"
NETWORK = "192.0.2.20:7447"
INTRUDER_SEQ = 4_000_000_000          # header seq of the intruder's commands (the controller's are far below)


class Rows(Sequence):
    """The observer's lines, each parsed as JSON only when a test looks at it: the observer sees 1,000
    commands a second, and parsing every one in the test process took a third of a CPU from the
    deployment it observes."""

    def __init__(self):
        self.raw: list[bytes] = []
        self.parsed: dict[int, dict] = {}

    def __len__(self) -> int:
        return len(self.raw)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self.raw)))]
        i = range(len(self.raw))[i]
        row = self.parsed.get(i)
        if row is None:
            row = self.parsed[i] = json.loads(self.raw[i])
        return row


class Commands:
    """The observer's `listen --json` output, read as it grows."""

    def __init__(self, path: Path):
        self.path = path
        self.pos = 0
        self.rows = Rows()

    def poll(self) -> int:
        if self.path.exists():
            with self.path.open("rb") as f:
                f.seek(self.pos)
                data = f.read()
            end = data.rfind(b"\n") + 1
            self.pos += end
            self.rows.raw += [line for line in data[:end].splitlines() if line.startswith(b"{")]
        return len(self.rows)

    def wait(self, pred, timeout_s: float) -> bool:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            self.poll()
            if pred():
                return True
            time.sleep(0.1)
        return False

    def wait_mode(self, mode: str, timeout_s: float, since: int = 0) -> bool:
        """Whether a command of ``mode`` arrives (among the newest 3,000 from ``since``) within ``timeout_s``."""
        tag = f'"mode": "{mode}"'.encode()
        return self.wait(lambda: any(tag in line for line in self.rows.raw[max(since, len(self.rows) - 3000):]),
                         timeout_s)

    def collect(self, seconds: float) -> list[dict]:
        i = self.poll()
        time.sleep(seconds)
        self.poll()
        return self.rows[i:]


@pytest.fixture(scope="module", params=["secure", "open"])
def rig(request, tmp_path_factory):
    secure = request.param == "secure"
    tmp = tmp_path_factory.mktemp(f"twohost-{request.param}")
    NetnsPair.remove_stale()                  # left by an earlier run that was killed
    ns = NetnsPair(f"{request.param[0]}{os.getpid()}")
    dep = TwoHostDeployment(ns, tmp, secure)
    try:
        ns.create()
        dep.prepare()
        dep.start_routers()
        dep.start("observer", MOTION, ["listen", "legs/command", "--json", *dep.login(MOTION, "observer")])
        dep.start_stages(SCENARIO)
        cmds = Commands(dep.logs / "observer.out")
        if not cmds.wait_mode("engaged", 90.0):
            pytest.fail("the controller never engaged:\n" + "\n".join(dep.log_tail(n) for n in dep.procs))
        yield SimpleNamespace(dep=dep, ns=ns, cmds=cmds, secure=secure, tmp=tmp)
    finally:
        try:
            dep.close()
        finally:
            ns.delete()
        left = [n for n in ns.ns.values() if Path(f"/run/netns/{n}").exists()]
        assert not left, f"namespaces left behind: {left}"


# ---------------------------------------------------------------- helpers
def _diag(rig) -> str:
    """What went on: modes of the last 5000 commands seen, who is alive, the stages' log tails."""
    from collections import Counter

    modes = Counter(r["mode"] for r in rig.cmds.rows[-5000:])
    alive = {n: rig.dep.alive(n) for n in rig.dep.procs if not n.startswith("probe")}
    logs = "\n".join(rig.dep.log_tail(n, 800) for n in ("controller", "fdm", "washout", "kinematics", "plant",
                                                         "router-motion-host", "router-sim-host"))
    return f"{len(rig.cmds.rows)} commands seen; last modes {dict(modes)}; alive {alive}\n{logs}"


def _all_alive(dep) -> None:
    for name, (_, p) in dep.procs.items():
        if name.startswith("probe"):
            continue
        if name == "fdm" and p.poll() == 0:          # the scenario may end: that is not a death
            continue
        assert p.poll() is None, f"{name} exited with {p.poll()}:\n{dep.log_tail(name)}"


def _keep_flying(dep) -> None:
    """Restart the fdm if its 60 s scenario ended (the controller then re-engages)."""
    if not dep.alive("fdm"):
        dep.restart("fdm")


def _lengths(rows) -> np.ndarray:
    return np.array([r["lengths_m"] for r in rows])


def _assert_smooth(platform, rows, what: str) -> None:
    """Consecutive commands (1 ms apart) within the platform's leg speed and acceleration limits."""
    seqs = np.array([r["seq"] for r in rows])
    assert np.all(np.diff(seqs) == 1), f"{what}: commands lost at the motion host (seq gaps {np.unique(np.diff(seqs))})"
    L = _lengths(rows)
    v = np.diff(L, axis=0) / 1e-3
    a = np.diff(v, axis=0) / 1e-3
    assert np.max(np.abs(v)) <= platform.leg_max_speed_mps * (1 + 1e-6), f"{what}: leg speed {np.max(np.abs(v))} m/s"
    assert np.max(np.abs(a)) <= platform.leg_max_accel_mps2 * (1 + 1e-6), f"{what}: leg accel {np.max(np.abs(a))} m/s^2"
    _assert_within_limits(platform, rows, what)


def _assert_within_limits(platform, rows, what: str) -> None:
    """Every commanded length inside the stroke, every voltage inside +-12 V."""
    lo, hi = platform.stroke_bounds(with_margin=False)
    L = _lengths(rows)
    assert np.all((L >= lo - 1e-9) & (L <= hi + 1e-9)), f"{what}: commanded lengths {L.min():.3f}..{L.max():.3f} m"
    assert np.max(np.abs([r["voltages_v"] for r in rows])) <= 12.0, f"{what}: voltage beyond 12 V"


def _probe(rig, name: str, host: str, timeout_s: float = 40.0, **args) -> dict:
    return _probes(rig, {name: (host, args)}, timeout_s)[name]


def _probes(rig, specs: dict, timeout_s: float = 40.0) -> dict:
    """Run zprobe.py sessions concurrently (name -> (host, args)); their JSON answers."""
    dep = rig.dep
    procs = {}
    for name, (host, args) in specs.items():
        a = {"mode": "client", "seconds": 1.0, **args}
        procs[name] = dep.start(f"probe-{name}", host, [str(PROBE), json.dumps(a)])
    out = {}
    for name, p in procs.items():
        try:
            p.wait(timeout=timeout_s)
        except Exception:
            p.kill()
            p.wait(timeout=5)
            raise AssertionError(f"probe {name} hung:\n{dep.log_tail('probe-' + name)}") from None
        lines = (dep.logs / f"probe-{name}.out").read_text().strip().splitlines()
        assert lines, f"probe {name} printed nothing:\n{dep.log_tail('probe-' + name)}"
        out[name] = json.loads(lines[-1])
    return out


def _tls(rig, cert_dir: Path | None, host: str = SIM, ca: Path | None = None) -> dict:
    ca = ca or rig.dep.etc(SIM) / "tls" / "ca.pem"
    t = {"root_ca_certificate": str(ca), "verify_name_on_connect": True}
    if cert_dir is not None:
        t.update(connect_certificate=str(cert_dir / f"{host}.pem"), connect_private_key=str(cert_dir / f"{host}.key"),
                 enable_mtls=True)
    return t


def _wire_command(seq: int) -> str:
    """A well-formed legs/command sample (0 V, neutral-ish lengths) with the intruder's header seq."""
    from motioncue.service import wire

    return wire.encode(wire.LegsCommand(np.full(6, 0.36), np.zeros(6), 1, wire.Mode.ENGAGED), seq, 0.0).hex()


# ---------------------------------------------------------------- tests
@pytest.mark.wallclock
def test_leg_commands_reach_the_motion_host_at_the_control_rate(rig, platform):
    _keep_flying(rig.dep)
    assert rig.cmds.wait_mode("engaged", 60.0), _diag(rig)
    rows = rig.cmds.collect(2.0)
    assert len(rows) >= 1000, f"{len(rows)} leg commands in 2 s at the motion host"
    wall = np.array([r["wall_time_s"] for r in rows])
    rate_hz = (len(rows) - 1) / (wall[-1] - wall[0])
    assert 500.0 <= rate_hz <= 1500.0, f"leg commands at {rate_hz:.0f} Hz"
    assert all(r["mode"] == "engaged" for r in rows)
    _assert_smooth(platform, rows, "engaged")
    # the targets come from the other host: fresh ones keep arriving at the FDM rate (120 Hz)
    tseq = np.array([r["target_seq"] for r in rows])
    assert np.all(np.diff(tseq) >= 0) and len(np.unique(tseq)) >= 60, f"{len(np.unique(tseq))} targets in 2 s"
    _all_alive(rig.dep)


def test_the_motion_network_endpoint_admits_only_routers_of_the_ca(rig, tmp_path):
    """Secure: only a certificate of the deployment's CA opens the motion host's network endpoint.
    Open: anyone on the motion network joins with plain TCP and reads the leg commands (pinned)."""
    dep = rig.dep
    login = {"user": "observer", "password_file": str(dep.password_file(MOTION, "observer"))} if rig.secure else {}
    listen = {"listen_key": KEY, "seconds": 1.5}
    if not rig.secure:
        r = _probe(rig, "plain", SIM, connect=[f"tcp/{NETWORK}"], **listen)
        assert r["opened"] and r["received"] > 300, r
        return
    from motioncue.service.certs import generate

    other = tmp_path / "other-ca"
    generate(other)                                       # a CA of its own, same host names and addresses
    good = dep.etc(SIM) / "tls"
    ep = [f"tls/{NETWORK}"]
    res = _probes(rig, {
        # positive controls: the same probe with the deployment's certificate gets in
        "client_good": (SIM, dict(connect=ep, tls=_tls(rig, good), **login, **listen)),
        "router_good": (SIM, dict(mode="router", connect=ep, tls=_tls(rig, good), **login, listen_key=KEY,
                                  seconds=3.0)),
        "client_no_cert": (SIM, dict(connect=ep, tls=_tls(rig, None), **login, **listen)),
        "client_other_ca": (SIM, dict(connect=ep, tls=_tls(rig, other), **login, **listen)),
        "client_other_ca_trusting_it": (SIM, dict(connect=ep, tls=_tls(rig, other, ca=other / "ca.pem"), **login,
                                                  **listen)),
        "client_plain_tcp": (SIM, dict(connect=[f"tcp/{NETWORK}"], **login, **listen)),
        "router_no_cert": (SIM, dict(mode="router", connect=ep, tls=_tls(rig, None), **login, listen_key=KEY,
                                     seconds=3.0)),
        "router_other_ca": (SIM, dict(mode="router", connect=ep, tls=_tls(rig, other), **login, listen_key=KEY,
                                      seconds=3.0)),
    })
    assert res["client_good"]["opened"] and res["client_good"]["received"] > 300, res["client_good"]
    assert res["router_good"]["received"] > 300, res["router_good"]
    for name in ("client_no_cert", "client_other_ca", "client_other_ca_trusting_it", "client_plain_tcp"):
        assert not res[name]["opened"] and "Unable to connect" in res[name]["error"], (name, res[name])
    for name in ("router_no_cert", "router_other_ca"):
        assert res[name]["received"] == 0, (name, res[name])     # a router opens, but no link forms
    _all_alive(dep)


def test_only_the_controller_commands_legs_across_the_hosts(rig):
    """A session on the sim host puts leg commands (and a wildcard key that covers them).
    Secure: the motion host's allow-list refuses them. Open: they reach the driver (pinned)."""
    dep = rig.dep
    login = {"user": "observer", "password_file": str(dep.password_file(SIM, "observer"))} if rig.secure else {}
    i0 = rig.cmds.poll()
    res = _probes(rig, {
        "intruder": (SIM, dict(connect=["tcp/127.0.0.1:7447"], put_key=KEY, put_hex=_wire_command(INTRUDER_SEQ),
                               put_count=20, seconds=1.5, **login)),
        "intruder_wildcard": (SIM, dict(connect=["tcp/127.0.0.1:7447"], put_key="motioncue/**",
                                        put_hex=_wire_command(INTRUDER_SEQ + 1), put_count=20, seconds=1.5, **login)),
    })
    assert res["intruder"]["put"] == 20 and res["intruder_wildcard"]["put"] == 20, res
    time.sleep(0.5)
    rig.cmds.poll()
    got = [r["seq"] for r in rig.cmds.rows[i0:] if r["seq"] >= INTRUDER_SEQ]
    if rig.secure:
        assert got == [], f"{len(got)} intruder commands reached the motion host"
    else:
        assert got.count(INTRUDER_SEQ) == 20 and got.count(INTRUDER_SEQ + 1) == 20
    _all_alive(dep)


@pytest.mark.wallclock
def test_a_partition_of_the_link_fades_and_reengages_without_a_jump(rig, platform):
    dep, cmds = rig.dep, rig.cmds
    _keep_flying(dep)
    assert cmds.wait_mode("engaged", 60.0), _diag(rig)
    i0 = cmds.poll()
    rig.ns.set_link(False)
    try:
        time.sleep(3.0)
    finally:
        rig.ns.set_link(True)
    i_up = cmds.poll()
    assert cmds.wait_mode("engaged", 40.0, since=i_up), "no re-engagement after the link came back: " + _diag(rig)
    time.sleep(1.0)
    cmds.poll()
    rows = [r for r in cmds.rows[i0:] if r["seq"] < INTRUDER_SEQ]
    modes = [r["mode"] for r in rows]
    assert "fading" in modes and modes[-1] == "engaged", set(modes)
    first_fade = modes.index("fading")
    assert "engaged" in modes[first_fade:]
    # the controller and the local driver never lost each other: not one command missing, and
    # the controller kept its 1 kHz (no pause in its own timestamps)
    _assert_smooth(platform, rows, "partition")
    wall = np.array([r["wall_time_s"] for r in rows])
    assert np.max(np.diff(wall)) < 0.25, f"the commands paused {np.max(np.diff(wall)):.3f} s"
    ready = [r for r in rows[first_fade:] if r["mode"] == "ready"]
    if ready:                          # faded all the way: the shaped references settle at neutral
        assert np.max(np.abs(_lengths(ready[-1:]) - platform.neutral_lengths_m)) < 1e-3
    _all_alive(dep)


@pytest.mark.wallclock
def test_a_restart_of_the_motion_hosts_router_is_survived(rig, platform):
    dep, cmds = rig.dep, rig.cmds
    _keep_flying(dep)
    assert cmds.wait_mode("engaged", 60.0), _diag(rig)
    i0 = cmds.poll()
    # a second of commands observed before the restart, so there is a "before" to judge
    assert cmds.wait(lambda: len(cmds.rows) > i0 + 1000, 30.0), "too few commands before the restart: " + _diag(rig)
    dep.stop(["router-motion-host"], 10.0)
    time.sleep(1.0)
    dep.start_router(MOTION)
    i_up = cmds.poll()
    assert cmds.wait(lambda: len(cmds.rows) > i_up + 10, 30.0), "no command reached the observer again: " + _diag(rig)
    assert cmds.wait_mode("engaged", 60.0, since=i_up + 10), "no re-engagement after the router restart: " + _diag(rig)
    time.sleep(1.0)
    cmds.poll()
    rows = [r for r in cmds.rows[i0:] if r["seq"] < INTRUDER_SEQ]
    seqs = np.array([r["seq"] for r in rows])
    d = np.diff(seqs)
    k = int(np.argmax(d))
    before, after = rows[:k + 1], rows[k + 1:]
    assert d[k] > 500, "the router restart left no gap at the observer?"
    assert np.all(d[:k] == 1) and np.all(d[k + 1:] == 1), "commands lost other than during the restart"
    # the controller's loop ran on through the restart: its seq advanced at ~1 kHz meanwhile
    dt_s = after[0]["wall_time_s"] - before[-1]["wall_time_s"]
    assert 0.5 <= d[k] / (1000.0 * dt_s) <= 1.5, (d[k], dt_s)
    _assert_smooth(platform, before, "before the restart")
    # after it: 0 V while the measurements are missing, then a soft start (raising -> ready -> engaged)
    modes_after = [r["mode"] for r in after]
    assert modes_after[-1] == "engaged" and ("raising" in modes_after or "ready" in modes_after), set(modes_after)
    _assert_within_limits(platform, after, "after the restart")
    live = next(i for i, r in enumerate(after) if r["mode"] != "estop")
    assert all(not any(r["voltages_v"]) and r["flags"] & FLAG_MEASUREMENT_LOST for r in after[:live])
    # no jump: the controller starts again from the measured pose, where the plant stopped
    jump = np.max(np.abs(np.array(after[live]["lengths_m"]) - np.array(before[-1]["lengths_m"])))
    assert jump < 0.01, f"commanded leg lengths jumped {jump * 1000:.1f} mm across the restart"
    _assert_smooth(platform, after[live:], "after the restart")
    _all_alive(dep)


def test_stale_namespaces_of_dead_runs_are_removed_and_live_ones_kept():
    """NetnsPair.remove_stale deletes only this tooling's namespaces whose creator is gone."""
    import subprocess

    dead = 5_000_000 + os.getpid() % 1000          # above any pid_max (2**22): no such process
    names = [f"mc-sim-x{dead}", f"mc-probe-{dead}", f"mc-mot-x{os.getpid()}"]
    try:
        for n in names:
            subprocess.run(["ip", "netns", "add", n], check=True, capture_output=True, timeout=10)
        gone = NetnsPair.remove_stale()
        assert set(names[:2]) <= set(gone) and names[2] not in gone
        assert Path(f"/run/netns/{names[2]}").exists() and not Path(f"/run/netns/{names[0]}").exists()
    finally:
        for n in names:
            subprocess.run(["ip", "netns", "del", n], capture_output=True, timeout=10)
