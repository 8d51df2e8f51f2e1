"""The console's zenoh side: a client session, its subscribers polled at the frame rate, its actions.

No Python callback runs per sample: the 1 kHz keys (``legs/command``, ``legs/measured``) are
zenoh ring channels of one sample (the newest per frame: decimation), the FDM-rate keys and
the JSON statuses FIFO channels drained once a frame (every legs/target counts for the clamp
counters), the liveliness tokens of every rig (``motioncue/*/health/*``) a FIFO channel too.
:meth:`Bridge.poll` hands what arrived to the :class:`~.model.ConsoleModel` and the
:class:`~.model.RigDirectory`. The actions (:meth:`Bridge.estop`, :meth:`Bridge.retune`,
:meth:`Bridge.washout_current`) block: the web shell runs them in a worker thread.
"""

from __future__ import annotations

import json
import threading
import time

from motioncue.service import wire
from motioncue.service.console.auth import log
from motioncue.service.transport import Fifo, Keys, open_session

#: key suffix -> message type of the keys read every frame
RING_KEYS = {"legs/command": wire.MsgType.LEGS_COMMAND, "legs/measured": wire.MsgType.LEGS_MEASURED}
FIFO_KEYS = {"aircraft/state": wire.MsgType.AIRCRAFT_STATE, "platform/pose_target": wire.MsgType.POSE_TARGET,
             "legs/target": wire.MsgType.LEGS_TARGET}
JSON_KEYS = ("source/status", "config/washout/status", "controller/status")
#: seconds the console waits for the washout stage's answer to an update
RETUNE_TIMEOUT_S = 5.0


def _zenoh():
    import zenoh

    return zenoh


class Bridge:
    """A client session to the router and the subscribers of one rig (``select`` switches rig).

    Parameters
    ----------
    connect : list of str, optional
        Router endpoints (default tcp/127.0.0.1:7447).
    auth : dict
        ``user`` and ``password`` for a secured router (empty: none).
    """

    def __init__(self, connect: list[str] | None = None, **auth):
        self.session = open_session("client", connect, **auth)
        self.keys: Keys | None = None
        self.subs: dict[str, object] = {}
        self.malformed = 0
        self.lock = threading.Lock()        # the subscribers vs a rig switch
        z = _zenoh()
        self._live = self.session.liveliness().declare_subscriber("motioncue/*/health/*",
                                                                  z.handlers.FifoChannel(4096), history=True)
        self._seen = [self.session.declare_subscriber(f"motioncue/*/{k}", z.handlers.FifoChannel(256))
                      for k in JSON_KEYS]

    def select(self, rig: str) -> None:
        """Subscribe to rig ``rig``'s keys (dropping the previous rig's)."""
        z = _zenoh()
        keys = Keys(rig)
        with self.lock:
            self._undeclare()
            self.keys = keys
            for k in RING_KEYS:
                self.subs[k] = self.session.declare_subscriber(keys.key(k), z.handlers.RingChannel(1))
            for k in (*FIFO_KEYS, *JSON_KEYS):
                self.subs[k] = self.session.declare_subscriber(keys.key(k), z.handlers.FifoChannel(4096))

    def _undeclare(self) -> None:
        for s in self.subs.values():
            s.undeclare()
        self.subs = {}

    def poll(self, model, directory, now_s: float | None = None) -> None:
        """Hand everything that arrived since the last poll to ``model`` (this rig) and ``directory`` (all rigs)."""
        now = time.time() if now_s is None else now_s
        z = _zenoh()
        while (s := self._live.try_recv()) is not None:
            key = str(s.key_expr)
            alive = s.kind == z.SampleKind.PUT
            rig = directory.on_key(key, alive)
            if self.keys is not None and rig == self.keys.rig:
                model.on_health(key.rsplit("/", 1)[-1], alive)
        for sub in self._seen:
            while (s := sub.try_recv()) is not None:
                directory.on_key(str(s.key_expr))
        with self.lock:
            for k, typ in (*RING_KEYS.items(), *FIFO_KEYS.items()):
                self._drain(k, typ, model, now)
            for k in JSON_KEYS:
                sub = self.subs.get(k)
                while sub is not None and (s := sub.try_recv()) is not None:
                    try:
                        model.on_json(k, json.loads(s.payload.to_bytes()), now)
                    except ValueError:
                        self.malformed += 1

    def _drain(self, key: str, typ, model, now: float) -> None:
        sub = self.subs.get(key)
        while sub is not None and (s := sub.try_recv()) is not None:
            try:
                h, m = wire.decode(s.payload.to_bytes(), typ)
            except wire.WireError:
                self.malformed += 1
                continue
            model.on_sample(key, h, m, now)

    # ------------------------------------------------------------------ actions (blocking)
    def estop(self, engage: bool, timeout_s: float):
        """``motioncue estop`` from the console: put until acknowledged; an :class:`~motioncue.service.estop.EstopResult`."""
        from motioncue.service.estop import request_estop

        return request_estop(self.session, self.keys, engage, timeout_s, reason=2)

    def washout_current(self, timeout_s: float = 2.0) -> dict | None:
        """The running washout's configuration (its stage's answer on ``config/washout/current``), or None."""
        from motioncue.service.stages.washout import CURRENT_SUFFIX

        for reply in self.session.get(self.keys.key(CURRENT_SUFFIX), timeout=timeout_s):
            try:
                return json.loads(reply.ok.payload.to_bytes())
            except Exception:  # noqa: BLE001 - an error reply, or not JSON
                continue
        return None

    def retune(self, document: str, timeout_s: float = RETUNE_TIMEOUT_S) -> dict | None:
        """Put a partial washout YAML on ``config/washout``; the stage's answer on its status key, or None."""
        keys = self.keys
        fifo = Fifo()
        sub = self.session.declare_subscriber(keys.config_washout_status, fifo)
        try:
            self.session.put(keys.config_washout, document.encode())
            t0 = time.monotonic()
            while time.monotonic() - t0 < timeout_s:
                b = fifo.get(0.1)
                if b is None:
                    continue
                try:
                    st = json.loads(b)
                except ValueError:
                    continue
                if st.get("source") == keys.config_washout:
                    return st
            return None
        finally:
            sub.undeclare()

    def close(self) -> None:
        """Undeclare everything and close the session."""
        with self.lock:
            self._undeclare()
        self._live.undeclare()
        for s in self._seen:
            s.undeclare()
        self.session.close()
        log("zenoh session closed")
