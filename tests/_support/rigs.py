"""The clamp tests' three rigs: the shipped paper platform, one without the hold-voltage limit
(leg accelerations of 1 m/s^2), one with wide joint cones and thick legs, each with its oracle
and the pose box (rad) to clamp with."""

from __future__ import annotations

from motioncue.config import load
from motioncue.stewart.geometry import GeometryConfig, build_platform, default_platform_path

from _support.oracle import Oracle

RIGS = ("shipped", "no_hold", "wide_cones")
_CACHE: dict = {}


def clamp_rig(name: str, platform, oracle):
    """(platform, oracle, pose box in rad) of a rig, built once per test session (per ``platform``:
    mutmut forks every mutant's session from one that has run the tests, and a rig cached across
    sessions would keep the unmutated platform's cached kernel arguments)."""
    if name == "shipped":
        return platform, oracle, 1.0
    if _CACHE.get("session") is not platform:
        _CACHE.clear()
        _CACHE["session"] = platform
    if name not in _CACHE:
        cfg = load(GeometryConfig, default_platform_path(), prefix="platform").model_copy(update={"leg_max_accel_mps2": 1.0})
        box = 1.0
        if name == "wide_cones":
            cfg = cfg.model_copy(update={"base_joint_max_angle_deg": 80.0, "platform_joint_max_angle_deg": 80.0,
                                         "leg_diameter_m": 0.055})
            box = 2.0
        pl = build_platform(cfg, None, name)
        _CACHE[name] = (pl, Oracle.of(pl, None), box)
    return _CACHE[name]
