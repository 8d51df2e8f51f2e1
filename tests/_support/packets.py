"""Datagrams built from the protocols' documented layouts, for the live-source tests.

FlightGear: the v24 struct of net_fdm.hxx written field by field (big-endian by default);
X-Plane: DATA records and RREF pairs (little-endian). The physics oracles (a coordinated turn,
level flight, a steady climb) give the fields a simulator would send for a known motion.
"""

from __future__ import annotations

import math
import struct

G = 9.80665
FT = 0.3048
KT = 0.514444
FG_FMT = "II3d22fI4I36fI4fI3I9fIif10f"


def fg_packet(*, version=24, phi=0.0, theta=0.0, psi=0.0, phidot=0.0, thetadot=0.0, psidot=0.0,
              f_mps2=(0.0, 0.0, -G), lat=0.6, lon=-2.1, alt=300.0, agl=100.0, vcas_kt=100.0,
              v_ned_mps=(50.0, 0.0, 0.0), wow=(0, 0, 0), cur_time=1234567890, endian=">") -> bytes:
    """One FGNetFDM v24 datagram (408 bytes) with these values (SI in, the protocol's units out)."""
    head = [version, 0, lon, lat, alt, agl, phi, theta, psi, 0.0, 0.0, phidot, thetadot, psidot, vcas_kt,
            -v_ned_mps[2] / FT, *(v / FT for v in v_ned_mps), 0.0, 0.0, 0.0, *(f / FT for f in f_mps2), 0.0, 0.0]
    engines = [1, 2, 0, 0, 0] + [0.0] * 36
    tanks = [1, 10.0, 0.0, 0.0, 0.0]
    wheels = [3, *wow] + [0.0] * 9
    tail = [cur_time, 0, 25000.0] + [0.0] * 10
    return struct.pack(endian + FG_FMT, *head, *engines, *tanks, *wheels, *tail)


def coordinated_turn(bank_rad: float, speed_mps: float) -> dict:
    """Level coordinated turn: turn rate g tan(bank) / V about the vertical, load factor 1/cos(bank)."""
    omega = G * math.tan(bank_rad) / speed_mps
    return {"phi": bank_rad, "theta": 0.0, "psidot": omega, "f_mps2": (0.0, 0.0, -G / math.cos(bank_rad)),
            "expect_pqr": (0.0, omega * math.sin(bank_rad), omega * math.cos(bank_rad))}


def steady_climb(pitch_rad: float) -> dict:
    """Unaccelerated climb at zero angle of attack: specific force = -gravity in body axes."""
    return {"phi": 0.0, "theta": pitch_rad, "f_mps2": (G * math.sin(pitch_rad), 0.0, -G * math.cos(pitch_rad)),
            "expect_pqr": (0.0, 0.0, 0.0)}


def xp_data(rows: dict[int, list[float]]) -> bytes:
    """An X-Plane DATA datagram: b"DATA" + 1 byte + (int32 index, 8 float32) per row."""
    body = b"".join(struct.pack("<i8f", i, *(list(v) + [-999.0] * (8 - len(v)))) for i, v in rows.items())
    return b"DATA\x00" + body


def xp_rows(*, f_mps2, pqr_rad_s, euler_rad, version=12, kias=100.0, agl_m=100.0, sim_t=10.0) -> dict:
    """DATA rows 1, 3, 4, 16, 17, 20 of a motion, as X-Plane 11 or 12 lays them out."""
    p, q, r = pqr_rad_s
    rates = [math.degrees(p), math.degrees(q), math.degrees(r)] if version >= 12 else [q, p, r]
    g_nrml, g_axil, g_side = -f_mps2[2] / G, f_mps2[0] / G, f_mps2[1] / G
    phi, theta, psi = (math.degrees(a) for a in euler_rad)
    return {1: [0.0, 0.0, sim_t, 0.0], 3: [kias, kias, kias, kias], 4: [0.3, 0.0, 0.0, 0.0, g_nrml, g_axil, g_side, 0.0],
            16: rates + [0.0] * 5, 17: [theta, phi, psi % 360.0, psi % 360.0], 20: [34.0, -118.0, 1000.0, agl_m / FT]}


def xp_rref(pairs: dict[int, float]) -> bytes:
    """An X-Plane RREF reply: b"RREF" + 1 byte + (int32 index, float32 value) pairs."""
    return b"RREF\x00" + b"".join(struct.pack("<if", i, v) for i, v in pairs.items())
