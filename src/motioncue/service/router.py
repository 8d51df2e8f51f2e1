"""A zenoh router in this process (zenoh's own router core), optionally secured."""

from __future__ import annotations

import signal
import threading

from motioncue.service.node import log
from motioncue.service.rt import STAGE_PRIORITY, process_realtime
from motioncue.service.transport import SessionError, listening_endpoints, open_session


def _wait_listening(asked: list[str] | None, timeout_s: float = 2.0) -> list[str]:
    """This process's listening TCP endpoints, once there are any (zenoh binds asynchronously)."""
    import time

    t0 = time.monotonic()
    while True:
        eps = listening_endpoints()
        if eps or time.monotonic() - t0 > timeout_s:
            return eps or list(asked or ["tcp/127.0.0.1:7447"])
        time.sleep(0.02)


def run_router(listen: list[str] | None, config_file: str | None = None, exit_with_parent: bool = False,
               credentials: str | None = None, controller_users: tuple[str, ...] = ("controller",),
               realtime: bool = False, user: str | None = None, password: str | None = None) -> int:
    """A zenoh router in this process (zenoh's own router core); stops on SIGINT/SIGTERM.

    Parameters
    ----------
    listen : list of str or None
        Endpoints to listen on (None: the config file's, or ``tcp/127.0.0.1:7447``).
    config_file : str, optional
        A zenohd-compatible JSON5 config.
    exit_with_parent : bool
        Stop when the parent process dies (supervised runs).
    credentials : str, optional
        Secure the router: this usrpwd dictionary and the leg-command allow-list
        (:func:`motioncue.service.security.access_control`).
    controller_users : tuple of str
        With ``credentials``: the users allowed to command legs.
    realtime : bool
        Raise the process's threads to real-time priority when permitted.
    user, password : str, optional
        The login this router presents where it connects (the sim host's router to the
        motion host's); they override the config file's ``transport/auth/usrpwd`` user and
        password.

    Returns
    -------
    int
        The process exit code (0).
    """
    import os

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    auth = {}
    if credentials is not None:
        from motioncue.service.security import access_control, read_users

        auth = {"credentials_file": credentials, "acl": access_control(read_users(credentials), controller_users)}
    if user is not None:
        auth.update(user=user, password=password)
    try:
        session = open_session("router", None, listen, config_file, **auth)
    except SessionError as exc:
        log("router", f"error: {exc}")
        return 3
    # the sockets it really listens on (a config's endpoints, port 0 resolved), not what was asked for
    eps = _wait_listening(listen)
    log("router", f"listening on {eps}" + (" (secured: usrpwd + ACL)" if credentials is not None else ""))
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
