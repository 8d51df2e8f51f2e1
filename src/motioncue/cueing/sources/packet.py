"""What every live-source decoder produces: one sample in SI, in the project's frames.

A decoder fills a float64 array of :data:`SAMPLE_SIZE` slots (the layout below) from one
datagram, or raises :class:`PacketError` with a short ``reason`` (the key it is counted
under in ``refused``) and a message for the log. Fields a protocol does not carry are NaN.

Frames and units (docs/conventions.md): specific force at the pilot in aircraft body axes
(x fwd, y right, z down; at rest f_z = -9.81 m/s^2), inertial body rates p, q, r (rad/s),
Euler angles roll, pitch, yaw (rad), heights in m, speeds in m/s, positions geodetic (rad, m).
"""

from __future__ import annotations

import math

from motioncue.cueing.fdm import FT2M, KTS2MPS as KT2MPS  # noqa: F401 - the project's one set of conversions
from motioncue.errors import MotioncueError

G0 = 9.80665

#: slots of a decoded sample
F = slice(0, 3)          # f_pilot_body_mps2
W = slice(3, 6)          # omega_body_rad_s (p, q, r)
EULER = slice(6, 9)      # roll, pitch, yaw (rad)
H_AGL = 9                # m
VC = 10                  # calibrated airspeed (m/s)
GROUND = 11              # 1.0 on the ground, 0.0 airborne, NaN unknown
SIM_T = 12               # the sender's own clock (s, or ticks), NaN when it sends none
LAT, LON, ALT = 13, 14, 15   # geodetic rad, rad, m (NaN unknown)
V_NED = slice(16, 19)    # m/s north, east, down (NaN unknown)
SAMPLE_SIZE = 19

#: the slots that must be finite in every sample a source uses
REQUIRED = (F, W, EULER)


class PacketError(MotioncueError):
    """A datagram a source refuses: ``reason`` is its counter's key, the message says why."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


def body_rates(phi: float, theta: float, phidot: float, thetadot: float, psidot: float) -> tuple[float, float, float]:
    """Body rates p, q, r (rad/s) from ZYX Euler angles and their rates (singular at theta = +-90 deg)."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return (phidot - psidot * sth,
            thetadot * cphi + psidot * sphi * cth,
            psidot * cphi * cth - thetadot * sphi)
