"""The one registry of the platform's limits: names, bits and messages.

Two bit words exist, both defined here and nowhere else:

* the **pose check word** of :meth:`.geometry.Platform.limit_mask` and the compiled
  ``check_poses`` kernel: one bit per static limit of a pose (``CHECK_BITS``);
* the **clamp word** of :meth:`.workspace.WorkspaceClamp.step`, the compiled
  ``clamp_step`` and the wire's ``LegsTarget.limits_mask``: bit ``i`` is
  ``CLAMP_LIMITS[i]`` (the order is a wire contract, docs/wire-format.md).
"""

from __future__ import annotations

#: pose check word (Platform.limit_mask, stewart._kernels.check_poses)
LIM_STROKE, LIM_JOINT, LIM_CLEARANCE, LIM_HOLD, LIM_NONFINITE = 1, 2, 4, 8, 16
#: (bit, name) of the four static limits a clamp searches against, in clamp-word order
CHECK_BITS = ((LIM_STROKE, "stroke"), (LIM_JOINT, "joint_angle"), (LIM_CLEARANCE, "leg_clearance"),
              (LIM_HOLD, "hold_voltage"))

#: clamp word: bit i is CLAMP_LIMITS[i] (wire contract)
CLAMP_LIMITS = ("nonfinite", "box", "stroke", "joint_angle", "leg_clearance", "hold_voltage", "leg_speed")
CLAMP_NONFINITE, CLAMP_BOX, CLAMP_SPEED = 1, 2, 64
#: the static check word's four limit bits land at this shift of the clamp word
CLAMP_STATIC_SHIFT = 2
CLAMP_STATIC_MASK = LIM_STROKE | LIM_JOINT | LIM_CLEARANCE | LIM_HOLD

#: the limits :meth:`.geometry.Platform.check` reports, plus the rate limits of a leg trajectory
LIMITS = ("nonfinite", "stroke", "joint_angle", "leg_clearance", "hold_voltage", "leg_speed", "leg_accel")
#: the limits that decide kinematic reachability (the hold voltage is reported separately)
KINEMATIC_LIMITS = ("nonfinite", "stroke", "joint_angle", "leg_clearance")

#: one line per limit, for reports and error messages
MESSAGES = {
    "nonfinite": "a pose or leg value is NaN or infinite",
    "box": "the request lies outside the clamp's pose box",
    "stroke": "a leg length lies outside the actuator's usable stroke",
    "joint_angle": "a joint's cone angle exceeds its limit",
    "leg_clearance": "two legs come closer than the leg diameter plus the clearance margin",
    "hold_voltage": "holding the pose needs more static voltage than the hold budget",
    "leg_speed": "a leg would move faster than its speed limit",
    "leg_accel": "a leg would accelerate faster than its acceleration limit",
}


def limits_to_mask(limits) -> int:
    """Clamp word of an iterable of limit names (unknown names are ignored).

    Parameters
    ----------
    limits : iterable of str
        Names from :data:`CLAMP_LIMITS`.
    """
    m = 0
    for name in limits:
        if name in CLAMP_LIMITS:
            m |= 1 << CLAMP_LIMITS.index(name)
    return m


def mask_to_limits(mask: int) -> list[str]:
    """Names of the limits set in a clamp word, in :data:`CLAMP_LIMITS` order."""
    return [n for i, n in enumerate(CLAMP_LIMITS) if mask >> i & 1]
