"""A zenoh router in this process (zenoh's own router core), optionally secured."""

from __future__ import annotations

import signal
import threading

from motioncue.service.node import log
from motioncue.service.rt import STAGE_PRIORITY, process_realtime
from motioncue.service.transport import open_session


def run_router(listen: list[str] | None, config_file: str | None = None, exit_with_parent: bool = False,
               credentials: str | None = None, controller_users: tuple[str, ...] = ("controller",),
               realtime: bool = False) -> int:
    """A zenoh router in this process (zenoh's own router core); stops on SIGINT/SIGTERM."""
    import os

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    auth = {}
    if credentials is not None:
        from motioncue.service.security import access_control, read_users

        auth = {"credentials_file": credentials, "acl": access_control(read_users(credentials), controller_users)}
    session = open_session("router", None, listen, config_file, **auth)
    log("router", f"listening on {listen or ['tcp/127.0.0.1:7447']}" + (" (secured: usrpwd + ACL)" if auth else ""))
    if realtime:
        log("router", f"threads: {process_realtime(STAGE_PRIORITY['router'])}")
    ppid = os.getppid()
    try:
        while not stop.wait(0.2):
            if exit_with_parent and os.getppid() != ppid:
                log("router", "supervisor gone: stopping")
                break
    finally:
        session.close()
    return 0
