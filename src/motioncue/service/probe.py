"""``motioncue source probe``: what arrives from a source, for an integrator ("is my simulator sending, and is it right?")."""

from __future__ import annotations

import math
import time

import numpy as np

from motioncue.cueing.sources import SourceSpec, make_live
from motioncue.cueing.sources.live import LiveSource
from motioncue.cueing.sources.packet import EULER, F, GROUND, H_AGL, VC, W, PacketError


def decode_wire_into(buf: bytes, out: np.ndarray) -> None:
    """A motioncue AIRCRAFT_STATE sample (docs/wire-format.md) -> a source sample; PacketError if refused."""
    from motioncue.service import wire

    try:
        _, m = wire.decode(buf, wire.MsgType.AIRCRAFT_STATE)
    except wire.WireError as exc:
        raise PacketError("wire", str(exc)) from None
    out[:] = math.nan
    out[F], out[W], out[EULER] = m.f_pilot_body_mps2, m.omega_body_rad_s, m.euler_rad
    out[H_AGL], out[VC], out[GROUND] = m.h_agl_m, m.vc_mps, 1.0 if m.on_ground else 0.0


def _probe_udp(spec: SourceSpec, duration_s: float, warn) -> dict:
    from motioncue.service.udp import UdpReceiver

    core = make_live(spec)
    rx = UdpReceiver(spec, core, warn=warn).start()
    try:
        time.sleep(duration_s)
    finally:
        rx.stop()
    st = core.stats(time.monotonic())
    st["listening"] = f"{spec.host}:{rx.port}"
    st["events"] = list(core.events)
    return st


def _probe_zenoh(spec: SourceSpec, duration_s: float, session, keys) -> dict:
    core = LiveSource(decode_wire_into, spec.live, "zenoh")
    sub = session.declare_subscriber(keys.aircraft_state,
                                     lambda s: core.feed(s.payload.to_bytes(), time.monotonic()))
    try:
        time.sleep(duration_s)
    finally:
        sub.undeclare()
    st = core.stats(time.monotonic())
    st["listening"] = keys.aircraft_state
    st["events"] = list(core.events)
    return st


def _probe_recorded(spec: SourceSpec, duration_s: float) -> dict:
    """jsbsim: and replay: are known in advance: their samples over ``duration_s`` of sim time."""
    if spec.kind == "replay":
        from motioncue.cueing.sources import make_replay

        src = make_replay(spec)
    else:
        from motioncue.cueing.fdm import FlightDynamics

        src = FlightDynamics(spec.target)
    src.reset()
    n, s, last = 0, None, None
    try:
        while True:
            s = src.step()
            if s is None:
                break
            n += 1
            last = s
            if s.t_s >= duration_s:
                break
    finally:
        src.close()
    out = {"source": spec.kind, "phase": "recorded", "packets": n, "accepted": n, "refused": {},
           "rate_hz": 1.0 / src.dt_s, "jitter_ms": 0.0, "age_ms": None, "end_time_s": src.end_time_s, "last": None}
    if last is not None:
        f, w, e = last.f_pilot_body_mps2, last.omega_body_rad_s, last.euler_rad
        out["last"] = {"t_s": last.t_s, "f_x_mps2": f[0], "f_y_mps2": f[1], "f_z_mps2": f[2], "p_rad_s": w[0],
                       "q_rad_s": w[1], "r_rad_s": w[2], "roll_rad": e[0], "pitch_rad": e[1], "yaw_rad": e[2],
                       "h_agl_m": last.h_agl_m, "vc_mps": last.vc_mps, "on_ground": bool(last.on_ground)}
        out["last"] = {k: (float(v) if not isinstance(v, bool) else v) for k, v in out["last"].items()}
    return out


def probe(spec: SourceSpec, duration_s: float, *, warn=None, session=None, keys=None, endpoint: str | None = None,
          rig: str = "sim", user: str | None = None, password_file: str | None = None) -> dict:
    """What ``spec`` delivers over ``duration_s`` (live: wall-clock seconds; recorded: simulated).

    The zenoh source is read on ``session`` and ``keys``, or, without a session, on one opened
    here as a client of ``endpoint`` (``user`` / ``password_file``: its login) on rig ``rig``'s keys.
    """
    if spec.kind in ("flightgear", "xplane"):
        st = _probe_udp(spec, duration_s, warn)
    elif spec.kind == "zenoh" and session is None:
        from motioncue.service.security import session_auth
        from motioncue.service.transport import Keys, open_session

        with open_session("client", [endpoint], **session_auth(user, password_file)) as own:
            st = _probe_zenoh(spec, duration_s, own, Keys(rig))
    elif spec.kind == "zenoh":
        st = _probe_zenoh(spec, duration_s, session, keys)
    else:
        st = _probe_recorded(spec, duration_s)
    st["spec"] = spec.text
    st["duration_s"] = float(duration_s)
    return st
