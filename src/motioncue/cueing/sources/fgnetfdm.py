"""FlightGear's native FDM packet, FGNetFDM version 24 (408 bytes, big-endian) -> a sample.

The layout is FlightGear's ``src/Network/net_fdm.hxx`` (v24, in every release; v25 lived only
on ``next`` and was reverted), which JSBSim's ``<output type="FLIGHTGEAR">`` (FGOutputFG) also
writes. What it means for motion cueing (shared/reference/live-sources.md, checked in
tests/cueing/test_sources_fg.py against JSBSim's own packets):

- ``phidot, thetadot, psidot`` are Euler angle rates, converted here to body p, q, r;
- ``A_X/Y/Z_pilot`` are the specific force at the pilot in body axes (ft/s^2, -32.2 on z at
  rest), converted to m/s^2 (with JSBSim as FlightGear's FDM; YASim leaves out the rotational
  terms);
- no angular acceleration is sent;
- ``cur_time`` (u32) is FlightGear's unix time in s, JSBSim's constant 1234567890, or JSBSim's
  sim time in ticks with a ``<time>`` child: used only as a counter that must not run backwards.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from motioncue.cueing.sources.packet import (ALT, EULER, F, FT2M, GROUND, H_AGL, KT2MPS, LAT, LON, SIM_T, V_NED,
                                             VC, W, PacketError, body_rates)

VERSION = 24
#: the whole v24 struct, big-endian (408 bytes)
STRUCT = struct.Struct(">II3d22fI4I36fI4fI3I9fIif10f")
SIZE = STRUCT.size
SIZE_V25 = 552
#: the part a decoder reads: version .. slip_deg (u32 x2, f64 x3, f32 x22)
HEAD = struct.Struct(">II3d22f")
_WOW = struct.Struct(">I3I")            # num_wheels, wow[3]
_WOW_OFF = 304
_TIME = struct.Struct(">I")
_TIME_OFF = 356
#: field names of the head, in order (for tests and the probe)
HEAD_FIELDS = ("version", "padding", "longitude", "latitude", "altitude", "agl", "phi", "theta", "psi",
               "alpha", "beta", "phidot", "thetadot", "psidot", "vcas", "climb_rate", "v_north", "v_east",
               "v_down", "v_body_u", "v_body_v", "v_body_w", "A_X_pilot", "A_Y_pilot", "A_Z_pilot",
               "stall_warning", "slip_deg")
SWAPPED_VERSION = int.from_bytes(VERSION.to_bytes(4, "little"), "big")   # 0x18000000


def _check_header(buf: bytes) -> None:
    n = len(buf)
    if n < 8:
        raise PacketError("short", f"FGNetFDM packet of {n} bytes: too short for a header (v24 is {SIZE} bytes)")
    version = int.from_bytes(buf[0:4], "big")
    if version == SWAPPED_VERSION:
        raise PacketError("byte_order", f"FGNetFDM version reads 0x{version:08X}: the packet is little-endian "
                                        f"(byte-swapped); FlightGear and JSBSim send network byte order")
    if version != VERSION:
        hint = " (v25 was never in a FlightGear release)" if version == 25 else ""
        raise PacketError("version", f"FGNetFDM version {version}{hint}: only version {VERSION} is decoded")
    if n != SIZE:
        raise PacketError("short" if n < SIZE else "long", f"FGNetFDM v24 packet of {n} bytes: expected {SIZE}")


def decode_into(buf: bytes, out: np.ndarray) -> None:
    """Decode one FGNetFDM v24 datagram into ``out`` (a sample, :mod:`.packet`); PacketError if refused."""
    _check_header(buf)
    h = HEAD.unpack_from(buf, 0)
    (_, _, lon, lat, alt, agl, phi, theta, psi, _, _, phidot, thetadot, psidot, vcas, _, vn, ve, vd,
     _, _, _, ax, ay, az, _, _) = h
    if not all(map(math.isfinite, h)):
        bad = next(n for n, v in zip(HEAD_FIELDS, h) if not math.isfinite(v))
        raise PacketError("nonfinite", f"FGNetFDM field {bad} is not finite")
    out[F] = (ax * FT2M, ay * FT2M, az * FT2M)
    out[W] = body_rates(phi, theta, phidot, thetadot, psidot)
    out[EULER] = (phi, theta, psi)
    out[H_AGL] = agl
    out[VC] = vcas * KT2MPS
    nw, w0, w1, w2 = _WOW.unpack_from(buf, _WOW_OFF)
    out[GROUND] = 1.0 if any((w0, w1, w2)[:min(int(nw), 3)]) else 0.0
    out[SIM_T] = _TIME.unpack_from(buf, _TIME_OFF)[0]
    out[LAT], out[LON], out[ALT] = lat, lon, alt
    out[V_NED] = (vn * FT2M, ve * FT2M, vd * FT2M)
