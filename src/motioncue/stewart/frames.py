"""Frame conversions, in one place (docs/conventions.md).

Aircraft body axes (JSBSim): x forward, y right, z down.
Platform frames F and M (the seed paper): x forward (between joints 1 and 6), y left, z up.
A vector in body axes maps to the platform-aligned cabin frame by S = diag(1, -1, -1); the
same S maps angular rates (a proper rotation by 180 deg about x, so handedness is kept).
"""

from __future__ import annotations

import numpy as np

#: body (x fwd, y right, z down) -> platform/cabin (x fwd, y left, z up)
S_BODY2PLATFORM = np.diag([1.0, -1.0, -1.0])


def body_to_platform(v_body: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Map a body-axis vector (..., 3) to platform axes: (x, -y, -z)."""
    v = np.asarray(v_body, float)
    if out is None:
        out = np.empty_like(v)
    out[..., 0] = v[..., 0]
    out[..., 1] = -v[..., 1]
    out[..., 2] = -v[..., 2]
    return out


def euler_rate_matrix(roll: float, pitch: float) -> np.ndarray:
    """T(beta) with [roll', pitch', yaw'] = T omega for R = Rz(yaw) Ry(pitch) Rx(roll), omega in the moving frame."""
    sr, cr = np.sin(roll), np.cos(roll)
    cp = np.cos(pitch)
    tp = np.tan(pitch)
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])
