"""Two hosts on one machine: network namespaces joined by a veth pair, and the documented split.

For tests/service/test_two_host.py and tools/two_host_latency.py. Needs root (network
namespaces and veth links) and iproute2's ``ip netns``. :class:`NetnsPair` creates two
namespaces, each with its own loopback, joined by one veth pair whose only addresses are
the documentation addresses of the shipped configs: 192.0.2.10 (sim host) and 192.0.2.20
(motion host). Nothing touches the machine's own interfaces, and deleting the pair removes
the veth with the namespaces.

:class:`TwoHostDeployment` installs the shipped router configs (deploy/zenoh/sim-host*.json5,
motion-host*.json5) per "host" under a work folder, the secure ones with their
``/etc/motioncue`` prefix rewritten to that host's folder, a fresh CA from
:mod:`motioncue.service.certs`, and per-host credentials with random passwords; it then
starts routers and stages inside the namespaces as deploy/README.md documents (sim host:
router, fdm, washout, kinematics; motion host: router, controller, plant) and stops them.
Every process's stdout and stderr go to files in the work folder, never to pipes.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

SIM, MOTION = "sim-host", "motion-host"
HOSTS = (SIM, MOTION)
ADDRESSES = {SIM: "192.0.2.10", MOTION: "192.0.2.20"}
#: The stages of each host (deploy/README.md); the motion host's "plant" stands in for a driver.
SPLIT = {SIM: ("fdm", "washout", "kinematics"), MOTION: ("controller", "plant")}
#: Users of each host's credentials file in the secure deployment. The motion host's
#: "sim-host" user is the sim host's router logging in over the TLS link.
USERS = {SIM: ("fdm", "washout", "kinematics", "observer"), MOTION: ("controller", "plant", "observer", "sim-host")}
LOCAL_ENDPOINT = "tcp/127.0.0.1:7447"


def _deploy_dir() -> Path:
    from motioncue.config import project_dir

    return project_dir() / "deploy"


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be used here, or None when they can."""
    if os.geteuid() != 0:
        return "network namespaces need root (run as root to test the two-host deployment)"
    if shutil.which("ip") is None:
        return "iproute2's `ip` is not installed"
    name = f"mc-probe-{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", name], capture_output=True, text=True, timeout=10)
    if r.returncode != 0:
        return f"`ip netns add` failed: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=10)
    return None


class NetnsPair:
    """Two network namespaces ("sim-host", "motion-host") joined by a veth pair.

    Parameters
    ----------
    tag : str, optional
        Suffix of the namespace and veth names (default: this process's id), at most
        11 characters so that the veth names fit Linux's 15.
    """

    def __init__(self, tag: str | None = None):
        tag = str(os.getpid()) if tag is None else tag
        if not tag or len(tag) > 11 or not tag.replace("-", "").isalnum():
            raise ValueError(f"netns tag {tag!r}: 1-11 letters, digits or '-'")
        self.ns = {SIM: f"mc-sim-{tag}", MOTION: f"mc-mot-{tag}"}
        self.veth = {SIM: f"mcs{tag}", MOTION: f"mcm{tag}"}
        self._created: list[str] = []

    @staticmethod
    def _ip(*args: str) -> None:
        r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
        if r.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")

    def create(self) -> "NetnsPair":
        """Create both namespaces, the veth pair, addresses, and bring every link up."""
        for h in HOSTS:
            self._ip("netns", "add", self.ns[h])
            self._created.append(self.ns[h])
        self._ip("link", "add", self.veth[SIM], "type", "veth", "peer", "name", self.veth[MOTION])
        for h in HOSTS:
            self._ip("link", "set", self.veth[h], "netns", self.ns[h])
            self._ip("-n", self.ns[h], "addr", "add", f"{ADDRESSES[h]}/24", "dev", self.veth[h])
            self._ip("-n", self.ns[h], "link", "set", "lo", "up")
            self._ip("-n", self.ns[h], "link", "set", self.veth[h], "up")
        return self

    def set_link(self, up: bool) -> None:
        """Bring the link between the hosts up or down (both ends)."""
        for h in HOSTS:
            self._ip("-n", self.ns[h], "link", "set", self.veth[h], "up" if up else "down")

    def popen(self, host: str, argv: list[str], stdout, stderr, env: dict | None = None) -> subprocess.Popen:
        """Start ``argv`` inside ``host``'s namespace (``ip netns exec`` execs it: same pid)."""
        return subprocess.Popen(["ip", "netns", "exec", self.ns[host], *argv], stdin=subprocess.DEVNULL,
                                stdout=stdout, stderr=stderr, env=env, start_new_session=True)

    def pids(self) -> list[int]:
        """Processes still inside the namespaces (only ever ones started in them by this object's user)."""
        out = []
        for ns in self._created:
            r = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True, timeout=10)
            out += [int(p) for p in r.stdout.split() if p.isdigit()]
        return out

    def delete(self) -> None:
        """Kill whatever still runs inside the namespaces, then delete them (and the veth with them)."""
        for pid in self.pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        for ns in reversed(self._created):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
        self._created.clear()

    @staticmethod
    def remove_stale() -> list[str]:
        """Delete namespaces this class created in runs that died without cleaning up.

        Only ``mc-sim-TAG`` / ``mc-mot-TAG`` (and :func:`netns_unavailable`'s ``mc-probe-PID``)
        namespaces whose TAG ends in the id of a process that no longer exists and that hold no
        process; returns their names.
        """
        r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, timeout=10)
        gone = []
        for line in r.stdout.splitlines():
            name = line.split()[0] if line.split() else ""
            m = re.fullmatch(r"mc-(?:sim-|mot-|probe-)[A-Za-z-]*?(\d+)", name)
            if not m or Path(f"/proc/{m.group(1)}").exists():
                continue
            pids = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True, timeout=10).stdout
            if pids.strip():
                continue
            subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=10)
            gone.append(name)
        return gone

    def __enter__(self):
        return self.create()

    def __exit__(self, *exc):
        self.delete()


class TwoHostDeployment:
    """The documented two-host split inside a :class:`NetnsPair`, with the shipped configs.

    Parameters
    ----------
    netns : NetnsPair
        Created namespaces.
    workdir : str or Path
        Folder for each host's files (``HOST/etc/motioncue/...``, ``HOST/router.json5``) and
        the logs (``logs/NAME.out`` and ``logs/NAME.err``).
    secure : bool
        Use deploy/zenoh/*-secure.json5 (mutual TLS, logins, the leg-command allow-list),
        else the open deploy/zenoh/sim-host.json5 and motion-host.json5.
    rig : str
        Rig name in the zenoh keys.
    """

    def __init__(self, netns: NetnsPair, workdir: str | Path, secure: bool, rig: str = "sim"):
        self.netns = netns
        self.root = Path(workdir)
        self.secure = secure
        self.rig = rig
        self.procs: dict[str, tuple[str, subprocess.Popen]] = {}
        self.argv: dict[str, tuple[str, list[str]]] = {}
        self.passwords: dict[tuple[str, str], str] = {}
        self._files = []
        self._up_before: dict[str, int] = {}
        self.logs = self.root / "logs"
        self.env = dict(os.environ, PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")

    # ------------------------------------------------------------ files
    def etc(self, host: str) -> Path:
        """The host's stand-in for /etc/motioncue."""
        return self.root / host / "etc" / "motioncue"

    def config(self, host: str) -> Path:
        """The host's installed router config."""
        return self.root / host / "router.json5"

    def prepare(self) -> None:
        """Write each host's router config, and for the secure deployment certificates and credentials."""
        from motioncue.service.certs import generate

        self.logs.mkdir(parents=True, exist_ok=True)
        for h in HOSTS:
            src = _deploy_dir() / "zenoh" / f"{h}{'-secure' if self.secure else ''}.json5"
            text = src.read_text()
            if self.secure:
                text = text.replace("/etc/motioncue", str(self.etc(h)))    # the documented substitution
            self.config(h).parent.mkdir(parents=True, exist_ok=True)
            self.config(h).write_text(text)
        if not self.secure:
            return
        pki = self.root / "pki"
        generate(pki, HOSTS)
        for h in HOSTS:
            tls = self.etc(h) / "tls"
            tls.mkdir(parents=True, exist_ok=True)
            for name in ("ca.pem", f"{h}.pem", f"{h}.key"):       # a host gets its own key only
                shutil.copy2(pki / name, tls / name)
            lines = []
            for user in USERS[h]:
                pw = self.passwords.setdefault((h, user), secrets.token_urlsafe(18))
                lines.append(f"{user}:{pw}\n")
                self._write_secret(self.password_file(h, user), pw)
            self._write_secret(self.etc(h) / "credentials.txt", "".join(lines))
        # the sim host's router logs in at the motion host with the motion host's "sim-host" password
        self._write_secret(self.password_file(SIM, SIM), self.passwords[(MOTION, SIM)])

    def password_file(self, host: str, user: str) -> Path:
        """Where ``user``'s password lives on ``host`` (``/etc/motioncue/passwords/USER``, as the systemd units).

        On the sim host, ``sim-host`` is the password its router logs in with at the motion host.
        """
        return self.etc(host) / "passwords" / user

    @staticmethod
    def _write_secret(path: Path, text: str) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(text)

    def login(self, host: str, user: str) -> list[str]:
        """``--user U --password-file F`` for a user of ``host`` (secure deployment), else nothing."""
        if not self.secure:
            return []
        return ["--user", user, "--password-file", str(self.password_file(host, user))]

    # ------------------------------------------------------------ processes
    def start(self, name: str, host: str, argv: list[str]) -> subprocess.Popen:
        """Start ``python -m motioncue ARGV`` (or ``python ARGV`` when ARGV[0] is a .py file) in ``host``."""
        cmd = [sys.executable, *argv] if argv and argv[0].endswith(".py") else [sys.executable, "-m", "motioncue", *argv]
        out = open(self.logs / f"{name}.out", "ab")
        err = open(self.logs / f"{name}.err", "ab")
        self._files += [out, err]
        p = self.netns.popen(host, cmd, out, err, self.env)
        self.procs[name] = (host, p)
        self.argv[name] = (host, list(argv))
        return p

    def restart(self, name: str) -> subprocess.Popen:
        """Start ``name`` again with the arguments it was last started with."""
        host, argv = self.argv[name]
        return self.start(name, host, argv)

    def start_router(self, host: str, timeout_s: float = 20.0) -> subprocess.Popen:
        """Start ``host``'s router with its config; wait until it reports that it listens."""
        name = f"router-{host}"
        log = self.logs / f"{name}.err"
        seen = log.read_bytes().count(b"listening on") if log.exists() else 0
        argv = ["router", "--zenoh-config", str(self.config(host)), "--exit-with-parent"]
        if self.secure and host == SIM:
            argv += ["--user", SIM, "--password-file", str(self.password_file(SIM, SIM))]
        p = self.start(name, host, argv)
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            if log.read_bytes().count(b"listening on") > seen:
                return p
            if p.poll() is not None:
                break
            time.sleep(0.05)
        raise RuntimeError(f"the {host} router did not come up: {log.read_text(errors='replace')[-2000:]}")

    def start_stage(self, host: str, stage: str, extra: list[str] | None = None) -> subprocess.Popen:
        """Start a stage on ``host``, connected to the host's router on loopback (logged in as ``stage``)."""
        log = self.logs / f"{stage}.err"
        self._up_before[stage] = log.read_bytes().count(b"up: declared") if log.exists() else 0
        return self.start(stage, host, ["stage", stage, "--rig", self.rig, "--connect", LOCAL_ENDPOINT,
                                        "--exit-with-parent", *self.login(host, stage), *(extra or [])])

    def wait_up(self, names, timeout_s: float = 120.0) -> None:
        """Wait until each named stage (started last) logs that it declared its health token."""
        t0 = time.monotonic()
        pending = list(names)
        while pending and time.monotonic() - t0 < timeout_s:
            for n in list(pending):
                log = self.logs / f"{n}.err"
                if log.exists() and log.read_bytes().count(b"up: declared") > self._up_before.get(n, 0):
                    pending.remove(n)
                elif not self.alive(n):
                    raise RuntimeError(f"stage {n} exited during start-up:\n{self.log_tail(n)}")
            time.sleep(0.1)
        if pending:
            raise RuntimeError(f"stages {pending} not up within {timeout_s} s")

    def start_routers(self) -> None:
        """Both routers, the motion host's first (the sim host's connects to it)."""
        self.start_router(MOTION)
        self.start_router(SIM)

    def start_stages(self, scenario: str | None = None, fdm_args: list[str] | None = None,
                     timeout_s: float = 120.0) -> None:
        """Every stage of the split; the fdm (if ``scenario`` or ``fdm_args``) once the others are up."""
        self.start_stage(MOTION, "plant")
        self.start_stage(MOTION, "controller")
        self.start_stage(SIM, "kinematics")
        self.start_stage(SIM, "washout")
        self.wait_up(["plant", "controller", "kinematics", "washout"], timeout_s)
        if scenario is not None or fdm_args is not None:
            self.start_stage(SIM, "fdm", (["--scenario", scenario] if scenario else []) + list(fdm_args or []))
            self.wait_up(["fdm"], timeout_s)

    def alive(self, name: str) -> bool:
        """Is the process started as ``name`` still running?"""
        p = self.procs.get(name)
        return p is not None and p[1].poll() is None

    def stop(self, names: list[str] | None = None, timeout_s: float = 20.0) -> None:
        """SIGINT (after SIGCONT) to every named process at once, SIGKILL what is left after the timeout."""
        names = list(self.procs) if names is None else names
        ps = [self.procs[n][1] for n in names if n in self.procs and self.procs[n][1].poll() is None]
        for p in ps:
            for sig in (signal.SIGCONT, signal.SIGINT):
                try:
                    os.kill(p.pid, sig)
                except ProcessLookupError:
                    pass
        t0 = time.monotonic()
        for p in ps:
            try:
                p.wait(timeout=max(0.1, timeout_s - (time.monotonic() - t0)))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)

    def close(self) -> None:
        """Stop every process (stages first, routers last), close the log files."""
        try:
            self.stop([n for n in self.procs if not n.startswith("router-")])
            self.stop([n for n in self.procs if n.startswith("router-")], 10.0)
        finally:
            for _, p in self.procs.values():
                if p.poll() is None:
                    p.kill()
                    p.wait(timeout=5)
            for f in self._files:
                f.close()
            self._files.clear()

    def log_tail(self, name: str, n: int = 2000) -> str:
        """The last ``n`` characters of ``name``'s stderr and stdout files."""
        parts = []
        for ext in ("err", "out"):
            f = self.logs / f"{name}.{ext}"
            if f.exists():
                parts.append(f"--- {f.name}\n" + f.read_text(errors="replace")[-n:])
        return "\n".join(parts)
