"""The UDP shell of a live source: a socket thread that timestamps datagrams and feeds the core.

The core (:class:`motioncue.cueing.sources.live.LiveSource`) decodes, checks and counts; this only
binds, receives and, for X-Plane's RREF format, (re-)sends the subscriptions every 5 s so that they
survive an X-Plane restart. Binds loopback unless the spec names another address (then a warning).
"""

from __future__ import annotations

import os
import socket
import threading
import time

from motioncue.cueing.sources import SourceSpec
from motioncue.cueing.sources.live import LiveSource
from motioncue.errors import ConfigError

RCVBUF_BYTES = 1 << 20
RESUBSCRIBE_S = 5.0
#: the receiver thread's nice value (Linux: per thread): under a flood it yields to every other stage
RECEIVER_NICE = 10


class UdpReceiver:
    """Receive ``spec``'s datagrams into ``core`` on a daemon thread (``start`` / ``stop``)."""

    def __init__(self, spec: SourceSpec, core: LiveSource, warn=None):
        self.spec = spec
        self.core = core
        family = socket.AF_INET6 if ":" in spec.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            self.sock.bind((spec.host, spec.port))
        except OSError as exc:
            self.sock.close()
            raise ConfigError(f"source {spec.text!r}: cannot bind udp {spec.host}:{spec.port}: {exc}") from None
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        if not spec.loopback and warn is not None:
            warn(f"source {spec.text}: listening on {spec.host}:{self.port}, not loopback: any host that "
                 f"reaches it can move the platform" + ("" if spec.live.allow else " (no allow-list set)"))
        self._rref = None
        if spec.kind == "xplane" and spec.xplane.get("format") == "rref":
            from motioncue.cueing.sources.xplane import rref_requests

            host, _, port = spec.xplane.get("xplane", "127.0.0.1:49000").rpartition(":")
            self._rref = ((host.strip("[]") or "127.0.0.1", int(port)), rref_requests(int(spec.xplane.get("rref_hz", 60))))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"udp-{spec.kind}", daemon=True)

    def start(self) -> "UdpReceiver":
        """Start receiving."""
        self._thread.start()
        return self

    def _subscribe(self) -> None:
        addr, reqs = self._rref
        for r in reqs:
            try:
                self.sock.sendto(r, addr)
            except OSError:
                pass

    def _run(self) -> None:
        try:                # a flood on the socket must not take CPU from the 1 kHz loop's processes
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), RECEIVER_NICE)
        except (AttributeError, OSError):
            pass
        feed, recv, clock = self.core.feed, self.sock.recvfrom, time.monotonic
        t_sub = -RESUBSCRIBE_S
        while not self._stop.is_set():
            if self._rref is not None and clock() - t_sub >= RESUBSCRIBE_S:
                t_sub = clock()
                self._subscribe()
            try:
                data, addr = recv(2048)
            except socket.timeout:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            feed(data, clock(), addr[0])

    def stop(self) -> None:
        """Stop the thread and close the socket."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.sock.close()
