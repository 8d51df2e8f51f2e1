"""An e-stop request that waits for the controller's acknowledgement (``motioncue estop``, the console).

The request is put on ``motioncue/{rig}/estop`` every 0.1 s (a controller that (re)starts
meanwhile gets it too) until the controller acknowledges it on ``legs/command``: mode ESTOP
without ``FLAG_MEASUREMENT_LOST`` for an engage (mode ESTOP with that flag is 0 V for lost
measurements, not an e-stop descent: docs/wire-format.md), any other mode for a release.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from motioncue.service import wire

#: seconds between two puts of the request
REPEAT_S = 0.1


def acknowledges(cmd: wire.LegsCommand, engage: bool) -> bool:
    """Does this leg command acknowledge an e-stop (``engage``) or its release?"""
    lost = bool(cmd.flags & wire.FLAG_MEASUREMENT_LOST)
    return (cmd.mode == wire.Mode.ESTOP and not lost) if engage else cmd.mode != wire.Mode.ESTOP


@dataclass
class EstopResult:
    """What came of a request: the acknowledgement's delay (s; None: none came) and the last command seen."""

    engage: bool
    timeout_s: float
    ack_s: float | None = None
    last: wire.LegsCommand | None = None
    puts: int = 0

    @property
    def acknowledged(self) -> bool:
        """Did the controller acknowledge within the timeout?"""
        return self.ack_s is not None

    def message(self, keys) -> str:
        """One line saying what happened: the acknowledgement, or why none came (``keys``: the rig's Keys)."""
        what = "e-stop engaged" if self.engage else "e-stop released"
        if self.ack_s is not None:
            return (f"{what}: the controller acknowledged (mode {self.last.mode.name}) after {self.ack_s:.2f} s"
                    + ("; the platform descends to parked" if self.engage else ""))
        key = keys.legs_command
        if self.last is None:
            why = (f"no leg command on {key} at all: is a controller running for rig {keys.rig!r} (with leg "
                   f"measurements: before the first one it publishes nothing)?")
        elif self.last.flags & wire.FLAG_MEASUREMENT_LOST:
            why = ("the controller commands 0 V because its leg measurements are lost (mode ESTOP with "
                   "FLAG_MEASUREMENT_LOST): that is not an e-stop descent; it cannot act on the e-stop until "
                   "measurements return")
        else:
            why = f"the controller keeps publishing mode {self.last.mode.name} on {key}"
        return f"{'e-stop' if self.engage else 'release'} NOT acknowledged within {self.timeout_s:g} s: {why}"


def request_estop(session, keys, engage: bool, timeout_s: float, reason: int = 0) -> EstopResult:
    """Put an e-stop (or its release) on ``keys.estop`` until acknowledged or ``timeout_s`` passed.

    Parameters
    ----------
    session : zenoh.Session
        An open session (client of the router).
    keys : Keys
        The rig's keys.
    engage : bool
        True: e-stop; False: release.
    timeout_s : float
        Seconds to wait for the acknowledgement.
    reason : int
        The message's reason code (free for the sender).

    Returns
    -------
    EstopResult
    """
    from motioncue.service.transport import Ring

    res = EstopResult(engage, timeout_s)
    ring = Ring()
    ring.sub = session.declare_subscriber(keys.legs_command, ring.handler())
    pub = session.declare_publisher(keys.estop)
    try:
        t0 = time.monotonic()
        t_put = -1.0
        while time.monotonic() - t0 < timeout_s:
            now = time.monotonic()
            if now - t_put >= REPEAT_S:
                res.puts += 1
                pub.put(wire.encode(wire.Estop(engage, reason), res.puts, 0.0))
                t_put = now
            b = ring.take()
            if b is None:
                time.sleep(0.005)
                continue
            try:
                c = wire.decode(b, wire.MsgType.LEGS_COMMAND)[1]
            except wire.WireError:
                continue
            res.last = c
            if acknowledges(c, engage):
                res.ack_s = time.monotonic() - t0
                break
    finally:
        ring.sub.undeclare()
        pub.undeclare()
    return res
