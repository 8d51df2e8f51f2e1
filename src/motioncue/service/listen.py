"""``motioncue listen``: the samples of one key, decoded, handed on in batches."""

from __future__ import annotations

import time

from motioncue.service import wire
from motioncue.service.transport import Keys, Queue, open_session


def listen(key: str, emit, *, rig: str = "sim", connect: list[str] | None = None, auth: dict | None = None,
           count: int | None = None, duration_s: float | None = None, warn=None) -> int:
    """Decode the samples on ``key`` (a full key, or a suffix of rig ``rig``'s keys such as ``legs/command``).

    Until ``count`` samples, ``duration_s`` wall seconds (from the session's opening) or Ctrl-C
    (KeyboardInterrupt, which ends it); returns the number decoded. Samples are drained from
    zenoh's own channel every 20 ms and handed to ``emit(list of wire.to_json dicts)`` in one go:
    at 1 kHz (leg commands) a Python callback and a write per sample cost a third of a CPU on the
    rig it watches. A malformed sample is skipped and told to ``warn(text)``.
    """
    k = Keys(rig).resolve(key)
    q = Queue()
    n = 0
    t0 = time.monotonic()
    with open_session("client", connect, **(auth or {})) as session:
        q.sub = session.declare_subscriber(k, q.handler())
        try:
            while (count is None or n < count) and (duration_s is None or time.monotonic() - t0 < duration_s):
                batch = []
                for b in q.drain():
                    if count is not None and n >= count:
                        break
                    try:
                        h, p = wire.decode(b)
                    except wire.WireError as exc:
                        if warn is not None:
                            warn(f"malformed sample on {k}: {exc}")
                        continue
                    n += 1
                    batch.append(wire.to_json(k, h, p))
                if batch:
                    emit(batch)
                else:
                    time.sleep(0.02)
        except KeyboardInterrupt:
            pass
        finally:
            q.sub.undeclare()
    return n
