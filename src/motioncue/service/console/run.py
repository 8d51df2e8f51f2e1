"""``motioncue console``: the bridge, the model and the web server together, until SIGINT/SIGTERM."""

from __future__ import annotations

import asyncio
import ipaddress
import signal
from dataclasses import dataclass

from motioncue.errors import ConfigError, port_number
from motioncue.service.console.auth import Operators, log

DEFAULT_LISTEN = "127.0.0.1:8080"


def parse_listen(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:8080`` for IPv6) -> (host, port); ConfigError naming the value."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host:
        raise ConfigError(f"--listen {text!r}: expected HOST:PORT, e.g. {DEFAULT_LISTEN}")
    return host, port_number(port, f"--listen {text!r}")


def is_loopback(host: str) -> bool:
    """Is ``host`` a loopback address (or ``localhost``)?"""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class ConsoleOptions:
    """What ``motioncue console`` was given.

    Parameters
    ----------
    listen : str
        ``HOST:PORT`` of the web server (loopback by default).
    connect : list of str, optional
        Router endpoints.
    rig : str
        The rig shown first.
    operators : str, optional
        A ``user:password`` file of operators; None: one operator with a password printed once.
    platform : str, optional
        The platform profile the service runs (its geometry and stroke).
    frame_hz : float
        Frames per second pushed to a page.
    """

    listen: str = DEFAULT_LISTEN
    connect: tuple[str, ...] = ()
    rig: str = "sim"
    operators: str | None = None
    platform: str | None = None
    frame_hz: float = 40.0


def _operators(path: str | None) -> Operators:
    if path is not None:
        ops = Operators.from_file(path)
        log(f"operators from {path}: {', '.join(ops.users)}")
        return ops
    ops, pw = Operators.generated()
    log(f"no --operators file: operator login {next(iter(ops.users))!r} with password {pw} (this run only)")
    return ops


def run_console(opts: ConsoleOptions, auth: dict) -> int:
    """Serve the console until SIGINT or SIGTERM; returns the exit code (0)."""
    from motioncue.cueing.perception import load_perception
    from motioncue.rig import FLIGHT_PROFILE, load_rig
    from motioncue.service.console.bridge import Bridge
    from motioncue.service.console.model import ConsoleModel
    from motioncue.service.transport import Keys

    host, port = parse_listen(opts.listen)
    Keys(opts.rig)                                   # a bad rig name fails here
    rig = load_rig(None, opts.platform or FLIGHT_PROFILE)
    head = load_perception().head_position_m
    operators = _operators(opts.operators)
    if not is_loopback(host):
        log(f"WARNING: listening on {host}, not on loopback: anyone who reaches this address sees the rig and "
            f"may try operator logins (use a loopback address and an SSH tunnel, or a firewall)")
    bridge = Bridge(list(opts.connect) or None, **auth)
    try:
        return asyncio.run(_serve(opts, host, port, bridge, operators,
                                  lambda r: ConsoleModel(rig.platform, r, head, frame_hz=opts.frame_hz,
                                                                       platform_name=rig.name), rig.name))
    finally:
        bridge.close()


async def _serve(opts, host, port, bridge, operators, make_model, platform_name) -> int:
    from aiohttp import web

    from motioncue.service.console.server import Console

    console = Console(bridge, make_model, operators, opts.rig, opts.frame_hz)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    runner = web.AppRunner(console.app(), access_log=None, handle_signals=False)
    await runner.setup()
    try:
        site = web.TCPSite(runner, host, port)
        try:
            await site.start()
        except OSError as exc:
            raise ConfigError(f"--listen {opts.listen}: cannot listen there: {exc.strerror or exc}") from None
        shown = f"[{host}]" if ":" in host else host
        log(f"serving http://{shown}:{port}/ (rig {opts.rig!r}, platform {platform_name}, "
            f"{opts.frame_hz:g} frames/s)")
        await console.run_frames(stop)
    finally:
        for ws in list(console.pages):
            await ws.close()
        await runner.cleanup()
    log(f"stopped after {console.frames} frames")
    return 0
