"""X-Plane's UDP output -> a sample: legacy ``DATA`` rows (X-Plane 11 and 12) and RREF subscriptions.

Both are little-endian. Layouts and units (shared/reference/live-sources.md section 4; ArduPilot's
SIM_XPlane.cpp and X-Plane's DataRefs.txt):

``DATA``: ``b"DATA"`` + 1 byte, then records of 36 bytes (int32 row index, 8 float32 values).
Rows read (values numbered from 1 after the index):

| row | values | unit |
| --- | --- | --- |
| 4 "Mach, VVI, g-load" | v5 normal, v6 axial, v7 side | g; f = (v6, v7, -v5) g (ArduPilot's mapping) |
| 16 "angular velocities" | X-Plane 12: v1 P, v2 Q, v3 R in deg/s; X-Plane 11: v1 Q, v2 P, v3 R in rad/s | |
| 17 "pitch, roll, headings" | v1 pitch, v2 roll, v3 true heading | deg |
| 3 "speeds" (optional) | v1 indicated airspeed | kt |
| 20 "lat, lon, altitude" (optional) | v1 lat, v2 lon (deg), v3 ft MSL, v4 ft AGL | |
| 1 "times" (optional) | v3 total sim time | s |

Rows 4, 16 and 17 are required: a datagram without them is refused (``missing_rows``).

RREF: a subscription (:func:`rref_request`, sent to X-Plane's port 49000) makes X-Plane send
``b"RREF"`` + 1 byte, then (int32 index, float32 value) pairs; :class:`RrefDecoder` keeps the
latest value per index and gives a sample once every required dataref has arrived
(:data:`RREF_DATAREFS`: rates in rad/s, g-loads, attitude in deg, AGL in m, airspeed in kt,
on-ground flag, sim time). The same in X-Plane 10, 11 and 12 (these datarefs did not change).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from motioncue.cueing.sources.packet import (ALT, EULER, F, FT2M, G0, GROUND, H_AGL, KT2MPS, LAT, LON, SIM_T, VC,
                                             W, PacketError)

_REC = struct.Struct("<i8f")
REC_SIZE = _REC.size     # 36
DATA_HEADER = b"DATA"
RREF_HEADER = b"RREF"
REQUIRED_ROWS = {4: "g-load", 16: "angular velocities", 17: "pitch, roll, headings"}
VERSIONS = (11, 12)
D2R = math.pi / 180.0


def _records(buf: bytes) -> dict[int, tuple]:
    n = len(buf)
    if n < 5 or buf[:4] != DATA_HEADER:
        raise PacketError("header", f"X-Plane packet starts with {bytes(buf[:4])!r}: expected b'DATA'")
    body = n - 5
    if body == 0 or body % REC_SIZE:
        raise PacketError("short" if body < REC_SIZE else "length",
                          f"X-Plane DATA packet of {n} bytes: not 5 + a multiple of {REC_SIZE}")
    rows = {}
    for off in range(5, n, REC_SIZE):
        r = _REC.unpack_from(buf, off)
        rows[r[0] & 0xFF] = r[1:]
    return rows


def decode_data_into(buf: bytes, out: np.ndarray, version: int = 12) -> None:
    """Decode one X-Plane ``DATA`` datagram (rows above) into ``out``; PacketError if refused."""
    rows = _records(buf)
    missing = [f"{i} ({name})" for i, name in REQUIRED_ROWS.items() if i not in rows]
    if missing:
        raise PacketError("missing_rows", f"X-Plane DATA packet lacks row(s) {', '.join(missing)}: select them "
                                          f"in Settings > Data Output (Network via UDP)")
    g, rates, att = rows[4], rows[16], rows[17]
    vals = (*g[4:7], *rates[:3], *att[:3])
    if not all(map(math.isfinite, vals)) or -999.0 in vals:
        raise PacketError("nonfinite", "X-Plane DATA rows 4/16/17 carry a non-finite or -999 (no value) entry")
    out[F] = (g[5] * G0, g[6] * G0, -g[4] * G0)
    if version >= 12:
        out[W] = (rates[0] * D2R, rates[1] * D2R, rates[2] * D2R)
    else:
        out[W] = (rates[1], rates[0], rates[2])
    out[EULER] = (att[1] * D2R, att[0] * D2R, _wrap(att[2] * D2R))
    sp, pos, tm = rows.get(3), rows.get(20), rows.get(1)
    out[VC] = sp[0] * KT2MPS if sp is not None else math.nan
    if pos is not None:
        out[LAT], out[LON], out[ALT], out[H_AGL] = pos[0] * D2R, pos[1] * D2R, pos[2] * FT2M, pos[3] * FT2M
    else:
        out[LAT] = out[LON] = out[ALT] = out[H_AGL] = math.nan
    out[SIM_T] = tm[2] if tm is not None else math.nan
    out[GROUND] = math.nan
    out[16:19] = math.nan


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


#: (dataref, slot, scale) subscribed by RREF, index = position in this tuple; None slot: kept aside
RREF_DATAREFS = (
    ("sim/flightmodel/position/Prad", "p", 1.0),
    ("sim/flightmodel/position/Qrad", "q", 1.0),
    ("sim/flightmodel/position/Rrad", "r", 1.0),
    ("sim/flightmodel/forces/g_nrml", "g_nrml", 1.0),
    ("sim/flightmodel/forces/g_axil", "g_axil", 1.0),
    ("sim/flightmodel/forces/g_side", "g_side", 1.0),
    ("sim/flightmodel/position/phi", "phi", D2R),
    ("sim/flightmodel/position/theta", "theta", D2R),
    ("sim/flightmodel/position/psi", "psi", D2R),
    ("sim/flightmodel/position/y_agl", "agl", 1.0),
    ("sim/flightmodel/position/indicated_airspeed", "kias", 1.0),
    ("sim/flightmodel/failures/onground_any", "ground", 1.0),
    ("sim/time/total_running_time_sec", "time", 1.0),
    ("sim/flightmodel/position/latitude", "lat", D2R),
    ("sim/flightmodel/position/longitude", "lon", D2R),
    ("sim/flightmodel/position/elevation", "alt", 1.0),
)
RREF_REQUIRED = ("p", "q", "r", "g_nrml", "g_axil", "g_side", "phi", "theta", "psi")
_PAIR = struct.Struct("<if")
_REQ = struct.Struct("<4sxii400s")


def rref_request(index: int, dataref: str, freq_hz: int) -> bytes:
    """The 413-byte RREF subscription of ``dataref`` as ``index`` at ``freq_hz`` (0 unsubscribes)."""
    return _REQ.pack(RREF_HEADER, int(freq_hz), int(index), dataref.encode("ascii"))


def rref_requests(freq_hz: int) -> list[bytes]:
    """Every subscription of :data:`RREF_DATAREFS`."""
    return [rref_request(i, name, freq_hz) for i, (name, _, _) in enumerate(RREF_DATAREFS)]


class RrefDecoder:
    """RREF replies -> samples; keeps the latest value per subscribed index (replies may split)."""

    def __init__(self):
        self.values = {slot: math.nan for _, slot, _ in RREF_DATAREFS}
        self._slots = [(slot, scale) for _, slot, scale in RREF_DATAREFS]

    def reset(self) -> None:
        """Forget every value (e.g. after X-Plane restarted)."""
        for k in self.values:
            self.values[k] = math.nan

    def decode_into(self, buf: bytes, out: np.ndarray) -> None:
        """Take one RREF datagram; fill ``out`` once every required dataref is known, else PacketError."""
        n = len(buf)
        if n < 5 or buf[:4] != RREF_HEADER:
            raise PacketError("header", f"X-Plane packet starts with {bytes(buf[:4])!r}: expected b'RREF'")
        if (n - 5) % _PAIR.size or n == 5:
            raise PacketError("length", f"X-Plane RREF packet of {n} bytes: not 5 + a multiple of 8")
        for off in range(5, n, _PAIR.size):
            i, v = _PAIR.unpack_from(buf, off)
            if 0 <= i < len(self._slots):
                slot, scale = self._slots[i]
                if not math.isfinite(v):
                    raise PacketError("nonfinite", f"X-Plane RREF value of {RREF_DATAREFS[i][0]} is not finite")
                self.values[slot] = v * scale
        v = self.values
        missing = [k for k in RREF_REQUIRED if math.isnan(v[k])]
        if missing:
            raise PacketError("incomplete", f"X-Plane RREF: no value yet for {', '.join(missing)}")
        out[F] = (v["g_axil"] * G0, v["g_side"] * G0, -v["g_nrml"] * G0)
        out[W] = (v["p"], v["q"], v["r"])
        out[EULER] = (v["phi"], v["theta"], _wrap(v["psi"]))
        out[H_AGL] = v["agl"]
        out[VC] = v["kias"] * KT2MPS
        out[GROUND] = v["ground"]
        out[SIM_T] = v["time"]
        out[LAT], out[LON], out[ALT] = v["lat"], v["lon"], v["alt"]
        out[16:19] = math.nan
