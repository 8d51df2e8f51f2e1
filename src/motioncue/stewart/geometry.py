"""Platform geometry and limits, loaded from YAML: the :class:`Platform` object.

A :class:`Platform` knows its joints, neutral and parked poses, stroke, joint
cones, leg clearance, leg speed/acceleration limits and the static hold-voltage
limit implied by the linear model (holding a pose off the operating point costs
voltage on this negative-stiffness platform). ``check(poses)`` evaluates every
static limit for many poses at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from motioncue.config import Strict, config_dir, load
from motioncue.errors import ConfigError
from motioncue.stewart.kinematics import Joints, R_platform2base, joints


class GeometryConfig(Strict):
    """``config/platform.yaml``: geometry and limits of the 6-6 platform (frames: docs/conventions.md).

    The joints are given either as the paper's circles and angles (``base_radius_m``,
    ``lambda_f_deg``, ``platform_radius_m``, ``lambda_m_deg``, eqs. 1-4) or as joint pairs, the
    way motion-base data sheets give them: each pair's centre ``*_pair_radius_m`` from the
    middle and its two joints ``*_joint_half_spacing_m`` to either side (perpendicular to the
    radius). The pair form is converted to the circle form on load (radius sqrt(R^2 + s^2),
    angle atan(s / R)); the pair layout itself is the paper's (base pairs around 60, 180 and
    300 deg, platform pairs turned 60 deg, each leg to the nearer joint of the next pair).

    Parameters
    ----------
    base_radius_m : float
        Radius of the base joint circle (rf, eq. 1).
    platform_radius_m : float
        Radius of the platform joint circle (rm, eq. 2).
    lambda_f_deg : float
        Half the angle between the two base joints of a pair (eqs. 3-4).
    lambda_m_deg : float
        Half the angle between the two platform joints of a pair.
    neutral_pose : 6 floats
        Absolute pose of frame M in frame F at neutral: x, y, z (m), roll, pitch, yaw (rad).
    leg_min_length_m : float
        Joint-to-joint length of a fully retracted leg.
    leg_max_length_m : float
        Joint-to-joint length of a fully extended leg.
    stroke_margin_m : float
        The clamp keeps every leg this far inside its stroke.
    park_margin_m : float
        Parked legs sit this far above the minimum length.
    base_joint_max_angle_deg : float
        Cone half-angle of a base joint about the neutral leg direction.
    platform_joint_max_angle_deg : float
        Cone half-angle of a platform joint, fixed in the platform frame.
    joint_angle_margin_deg : float
        The clamp keeps joint angles this far inside their cones.
    leg_diameter_m : float
        Legs are cylinders of this diameter (clearance check).
    leg_clearance_margin_m : float
        Smallest allowed gap between two legs' cylinders.
    leg_max_speed_mps : float or None
        Largest leg speed; null: no speed limit from the geometry file.
    leg_max_accel_mps2 : float or None
        Largest leg acceleration; null derives it from the linear model and the voltage
        limit (docs/platform.md).
    hold_voltage_fraction : float
        Fraction of the voltage limit a static pose may need to be held (negative stiffness).
    accel_voltage_fraction : float
        Fraction of the voltage limit spent accelerating the legs; the rest of the budget
        (1 - hold - accel) is feedback headroom.
    """

    base_radius_m: float = Field(gt=0)
    platform_radius_m: float = Field(gt=0)
    lambda_f_deg: float = Field(ge=0, lt=30)
    lambda_m_deg: float = Field(ge=0, lt=30)
    neutral_pose: tuple[float, float, float, float, float, float]
    leg_min_length_m: float = Field(gt=0)
    leg_max_length_m: float = Field(gt=0)
    stroke_margin_m: float = Field(0.005, ge=0)
    park_margin_m: float = Field(0.01, ge=0)
    base_joint_max_angle_deg: float = Field(gt=0, lt=90)
    platform_joint_max_angle_deg: float = Field(gt=0, lt=90)
    joint_angle_margin_deg: float = Field(1.0, ge=0)
    leg_diameter_m: float = Field(ge=0)
    leg_clearance_margin_m: float = Field(0.002, ge=0)
    leg_max_speed_mps: float | None = Field(None, gt=0)
    leg_max_accel_mps2: float | None = Field(None, gt=0)
    hold_voltage_fraction: float = Field(0.5, gt=0, lt=1)
    accel_voltage_fraction: float = Field(0.3, gt=0, lt=1)

    @model_validator(mode="before")
    @classmethod
    def _pairs(cls, data):
        if not isinstance(data, dict):
            return data
        pair_keys = ("base_pair_radius_m", "base_joint_half_spacing_m", "platform_pair_radius_m",
                     "platform_joint_half_spacing_m")
        given = [k for k in pair_keys if k in data]
        if not given:
            return data
        if len(given) != 4:
            raise ValueError(f"the joint-pair form needs all of {', '.join(pair_keys)}; got only {', '.join(given)}")
        clash = [k for k in ("base_radius_m", "platform_radius_m", "lambda_f_deg", "lambda_m_deg") if k in data]
        if clash:
            raise ValueError(f"give the joints either as joint pairs or as {', '.join(clash)}, not both")
        d = dict(data)
        vals = {}
        for k in pair_keys:
            v = d.pop(k)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0:
                raise ValueError(f"{k} must be a number > 0, got {v!r}")
            vals[k] = float(v)
        for side, lam in (("base", "lambda_f_deg"), ("platform", "lambda_m_deg")):
            R, h = vals[f"{side}_pair_radius_m"], vals[f"{side}_joint_half_spacing_m"]
            d[f"{side}_radius_m"] = float(np.hypot(R, h))
            d[lam] = float(np.degrees(np.arctan2(h, R)))
        return d

    @model_validator(mode="after")
    def _stroke(self):
        if self.hold_voltage_fraction + self.accel_voltage_fraction >= 1.0:
            raise ValueError(f"hold_voltage_fraction + accel_voltage_fraction must be < 1 (the rest is feedback "
                             f"headroom), got {self.hold_voltage_fraction} + {self.accel_voltage_fraction}")
        if self.leg_max_length_m <= self.leg_min_length_m + 2 * self.stroke_margin_m:
            raise ValueError(f"leg_max_length_m ({self.leg_max_length_m}) must exceed leg_min_length_m "
                             f"({self.leg_min_length_m}) plus twice stroke_margin_m")
        return self


LIMITS = ("nonfinite", "stroke", "joint_angle", "leg_clearance", "hold_voltage", "leg_speed", "leg_accel")


def _segment_distances(P0: np.ndarray, P1: np.ndarray, Q0: np.ndarray, Q1: np.ndarray) -> np.ndarray:
    """Minimum distance between segments [P0, P1] and [Q0, Q1], vectorised over leading axes."""
    d1 = P1 - P0
    d2 = Q1 - Q0
    r = P0 - Q0
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    den = a * e - b * b
    s = np.where(den > 1e-15, np.clip((b * f - c * e) / np.where(den > 1e-15, den, 1.0), 0, 1), 0.0)
    t = (b * s + f) / e
    t_cl = np.clip(t, 0, 1)
    s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = t_cl
    diff = (P0 + d1 * s[..., None]) - (Q0 + d2 * t[..., None])
    return np.sqrt(np.sum(diff * diff, -1))


_PAIRS = np.array([(i, j) for i in range(6) for j in range(i + 1, 6)])


@dataclass
class Platform:
    """The platform's geometry and limits, built by :func:`build_platform`; ``check`` is the numpy oracle of every static limit."""
    cfg: GeometryConfig
    joints: Joints
    neutral_abs: np.ndarray
    neutral_lengths_m: np.ndarray
    parked_abs: np.ndarray
    parked_lengths_m: np.ndarray
    base_axes: np.ndarray       # neutral leg directions (6 x 3) in F
    platform_axes: np.ndarray   # neutral leg directions (6 x 3) in M
    leg_max_speed_mps: float
    leg_max_accel_mps2: float
    hold_gain: np.ndarray | None   # (6 x 6): static voltage per metre of leg deviation
    hold_voltage_limit_v: float
    _kargs: dict | None = None                    # cached kernel arguments
    accel_voltage_map: np.ndarray | None = None   # (6 x 6) V per (m/s^2) of leg acceleration
    accel_voltage_v: float = float("inf")         # voltage budget for accelerating the legs
    guaranteed_accel_mps2: float = 0.0            # any leg-acceleration box this size fits the budget
    speed_voltage_v: float = 0.0                  # back-EMF at the leg speed limit (worst leg, all legs at it)
    speed_voltage_map: np.ndarray | None = None   # (6 x 6) V per (m/s) of steady leg rate (back-EMF), or None
    source: str = ""

    # ---- limits with margins (the clamp's targets) and without (violations) ----
    def stroke_bounds(self, with_margin: bool = True) -> tuple[float, float]:
        """(shortest, longest) allowed leg length (m), with or without the stroke margin."""
        m = self.cfg.stroke_margin_m if with_margin else 0.0
        return self.cfg.leg_min_length_m + m, self.cfg.leg_max_length_m - m

    def usable_stroke_m(self) -> float:
        """Usable stroke (m): longest minus shortest allowed length, margins included."""
        lo, hi = self.stroke_bounds(True)
        return hi - lo

    def check(self, poses_abs: np.ndarray, with_margin: bool = True) -> dict[str, np.ndarray]:
        """Static limits for (N, 6) absolute poses: {limit: bool array (N,) True where violated}."""
        P = np.atleast_2d(np.asarray(poses_abs, float))
        finite = np.all(np.isfinite(P), axis=1)
        P = np.where(finite[:, None], P, self.neutral_abs)
        V = self.joints.leg_vectors(P)               # (N, 6, 3) in F
        L = np.linalg.norm(V, axis=2)
        lo, hi = self.stroke_bounds(with_margin)
        out = {"nonfinite": ~finite}
        out["stroke"] = np.any((L < lo) | (L > hi), axis=1)
        n = V / L[..., None]
        am = np.deg2rad(self.cfg.joint_angle_margin_deg) if with_margin else 0.0
        cos_b = np.sum(n * self.base_axes[None], axis=2)
        R = R_platform2base(P[:, 3], P[:, 4], P[:, 5])
        ax_p = np.einsum("nij,kj->nki", R, self.platform_axes)
        cos_p = np.sum(n * ax_p, axis=2)
        out["joint_angle"] = (np.any(cos_b < np.cos(np.deg2rad(self.cfg.base_joint_max_angle_deg) - am), axis=1)
                              | np.any(cos_p < np.cos(np.deg2rad(self.cfg.platform_joint_max_angle_deg) - am), axis=1))
        Fj = np.broadcast_to(self.joints.base_joints_m, V.shape)
        Mj = Fj + V
        i, j = _PAIRS[:, 0], _PAIRS[:, 1]
        dist = _segment_distances(Fj[:, i], Mj[:, i], Fj[:, j], Mj[:, j])
        need = self.cfg.leg_diameter_m + (self.cfg.leg_clearance_margin_m if with_margin else 0.0)
        out["leg_clearance"] = np.any(dist < need, axis=1)
        if self.hold_gain is not None:
            hv = np.abs((L - self.neutral_lengths_m) @ self.hold_gain.T).max(axis=1)
            lim = self.hold_voltage_limit_v if with_margin else self.hold_voltage_limit_v / self.cfg.hold_voltage_fraction
            out["hold_voltage"] = hv > lim
        else:
            out["hold_voltage"] = np.zeros(len(P), bool)
        out["nonfinite"] = ~finite
        return out

    def hold_voltages(self, poses_abs: np.ndarray) -> np.ndarray:
        """Peak static motor voltage |G (L - L_neutral)|_inf needed to hold each pose (V); 0 without a model."""
        P = np.atleast_2d(np.asarray(poses_abs, float))
        if self.hold_gain is None:
            return np.zeros(len(P))
        P = np.where(np.all(np.isfinite(P), axis=1)[:, None], P, self.neutral_abs)
        L = self.joints.lengths(P)
        return np.abs((L - self.neutral_lengths_m) @ self.hold_gain.T).max(axis=1)

    def feasible(self, poses_abs: np.ndarray, with_margin: bool = True) -> np.ndarray:
        """True where every static limit holds (compiled kernel; equals ``check``, tested)."""
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(poses_abs, float)))
        return self.limit_mask(P, with_margin) == 0

    def kernel_args(self, with_margin: bool = True):
        """The compiled limit check's arguments (a ``stewart._kernels.PoseChecks``), built once per margin setting."""
        from motioncue.stewart import _kernels as K

        if self._kargs is None:
            self._kargs = {}
        args = self._kargs.get(with_margin)
        if args is None:
            c = self.cfg
            lo, hi = self.stroke_bounds(with_margin)
            am = np.deg2rad(c.joint_angle_margin_deg) if with_margin else 0.0
            need = c.leg_diameter_m + (c.leg_clearance_margin_m if with_margin else 0.0)
            lim = self.hold_voltage_limit_v if with_margin else self.hold_voltage_limit_v / c.hold_voltage_fraction
            G = self.hold_gain if self.hold_gain is not None else np.zeros((6, 6))
            args = K.PoseChecks(np.ascontiguousarray(self.joints.base_joints_m), np.ascontiguousarray(self.joints.platform_joints_m),
                    np.ascontiguousarray(self.base_axes), np.ascontiguousarray(self.platform_axes), lo, hi,
                    float(np.cos(np.deg2rad(c.base_joint_max_angle_deg) - am)),
                    float(np.cos(np.deg2rad(c.platform_joint_max_angle_deg) - am)), need,
                    np.ascontiguousarray(self.neutral_lengths_m), self.hold_gain is not None, np.ascontiguousarray(G),
                    float(lim))
            self._kargs[with_margin] = args
        return args

    def limit_mask(self, P: np.ndarray, with_margin: bool = True, lengths_out: np.ndarray | None = None) -> np.ndarray:
        """Bitmask per pose (stewart.limits.LIM_*): stroke 1, joint angle 2, clearance 4, hold voltage 8, non-finite 16."""
        from motioncue.stewart import _kernels as K

        out = np.empty(len(P), np.int64)
        L = np.empty((len(P), 6)) if lengths_out is None else lengths_out
        K.check_poses(P, *self.kernel_args(with_margin), out, L)
        return out

    def geometry_json(self) -> dict:
        """The geometry and limits as a JSON-able dict (reports)."""
        c = self.cfg
        return {
            "base_radius_m": c.base_radius_m,
            "platform_radius_m": c.platform_radius_m,
            "lambda_f_rad": float(np.deg2rad(c.lambda_f_deg)),
            "lambda_m_rad": float(np.deg2rad(c.lambda_m_deg)),
            "base_joints_m": self.joints.base_joints_m.tolist(),
            "platform_joints_m": self.joints.platform_joints_m.tolist(),
            "neutral_pose": self.neutral_abs.tolist(),
            "neutral_lengths_m": self.neutral_lengths_m.tolist(),
            "parked_pose": self.parked_abs.tolist(),
            "leg_min_length_m": c.leg_min_length_m,
            "leg_max_length_m": c.leg_max_length_m,
            "stroke_margin_m": c.stroke_margin_m,
            "base_joint_max_angle_rad": float(np.deg2rad(c.base_joint_max_angle_deg)),
            "platform_joint_max_angle_rad": float(np.deg2rad(c.platform_joint_max_angle_deg)),
            "leg_diameter_m": c.leg_diameter_m,
            "leg_max_speed_mps": self.leg_max_speed_mps,
            "leg_max_accel_mps2": self.leg_max_accel_mps2,
            "hold_voltage_limit_v": self.hold_voltage_limit_v,
            "accel_voltage_v": self.accel_voltage_v,
            "guaranteed_accel_mps2": self.guaranteed_accel_mps2,
        }


@dataclass(frozen=True)
class LegCapability:
    """What the actuators can do in leg space, from the platform's linear model (SI).

    Parameters
    ----------
    hold_gain : (6, 6) array
        G: static motor voltages (V) that hold a leg-length deviation (m) from neutral at rest.
    box_accel_mps2 : float
        Largest a such that every leg-acceleration vector with |a_i| <= a is produced at the
        voltage limit.
    accel_voltage_map : (6, 6) array
        (P B6)^-1: motor voltages (V) per leg acceleration (m/s^2).
    voltage_limit_v : float
        The voltage limit those figures are for (V).
    operating_voltage_v : float
        Largest |u0_i|: the voltage the legs need at the operating point itself (V; 0 for the
        paper's model, the payload's weight for a physics-built one). Holding any pose costs
        u0 + G dl, so the hold-voltage limit for G dl is the hold budget minus this.
    speed_voltage_map : (6, 6) array, optional
        Motor voltages (V) per leg rate (m/s) at steady speed (back-EMF and viscous friction;
        None when the model has no velocity terms, as the paper's).
    """

    hold_gain: np.ndarray
    box_accel_mps2: float
    accel_voltage_map: np.ndarray
    voltage_limit_v: float
    operating_voltage_v: float = 0.0
    speed_voltage_map: np.ndarray | None = None


def default_platform_path() -> Path:
    """The shipped config/platform.yaml."""
    return config_dir() / "platform.yaml"


def load_platform(path: str | Path | None = None, capability: LegCapability | None = None) -> Platform:
    """Load a geometry-and-limits YAML (default ``config/platform.yaml``) and build the platform.

    Parameters
    ----------
    path : str or Path, optional
        The YAML file; errors name its keys and the file.
    capability : LegCapability, optional
        The actuators' leg-space capability from the linear model (:func:`motioncue.rig.load_rig`
        supplies it); without it the platform has no hold-voltage limit and needs an explicit
        ``leg_max_accel_mps2``.
    """
    p = Path(path) if path is not None else default_platform_path()
    cfg = load(GeometryConfig, p, prefix="platform")
    return build_platform(cfg, capability, str(p))


def build_platform(cfg: GeometryConfig, capability: LegCapability | None, src: str = "") -> Platform:
    """The :class:`Platform` of a validated geometry config and an optional leg capability (see load_platform)."""
    F, M = joints(cfg.base_radius_m, cfg.platform_radius_m, np.deg2rad(cfg.lambda_f_deg), np.deg2rad(cfg.lambda_m_deg))
    J = Joints(F, M)
    neutral = np.array(cfg.neutral_pose, float)
    V = J.leg_vectors(neutral[None])[0]
    Ln = np.linalg.norm(V, axis=1)          # eq. (6); numpy: loading a platform starts no compiler
    lo, hi = cfg.leg_min_length_m + cfg.stroke_margin_m, cfg.leg_max_length_m - cfg.stroke_margin_m
    if np.any(Ln < lo) or np.any(Ln > hi):
        raise ConfigError(f"platform.neutral_pose: neutral leg lengths {np.round(Ln, 4).tolist()} m are outside the "
                          f"usable stroke [{lo}, {hi}] m ({src})")
    base_axes = V / np.linalg.norm(V, axis=1)[:, None]
    Rn = R_platform2base(*neutral[3:])
    platform_axes = base_axes @ Rn  # R^T n, row-wise
    Lpark = np.full(6, cfg.leg_min_length_m + cfg.park_margin_m)
    guess = neutral.copy()
    guess[2] = neutral[2] - (Ln[0] - Lpark[0])
    try:
        parked, _, _ = J.forward(Lpark, guess)
    except Exception as exc:  # noqa: BLE001 - re-raised with the culprit named
        raise ConfigError(f"platform: cannot find the parked pose with all legs at {Lpark[0]:.4f} m: {exc} ({src})") from None
    G, a_box, iPB = (None, None, None)
    hold_lim = np.inf
    v_acc = np.inf
    a_guaranteed = 0.0
    speed = cfg.leg_max_speed_mps if cfg.leg_max_speed_mps is not None else 0.05
    v_speed = 0.0
    if capability is not None:
        voltage_limit_v = capability.voltage_limit_v
        G, a_box, iPB = capability.hold_gain, capability.box_accel_mps2, capability.accel_voltage_map
        hold_lim = cfg.hold_voltage_fraction * voltage_limit_v
        if capability.operating_voltage_v > 0:
            hold_lim -= capability.operating_voltage_v
            if hold_lim <= 0:
                raise ConfigError(f"platform.hold_voltage_fraction: {cfg.hold_voltage_fraction} of "
                                  f"{voltage_limit_v} V does not even hold the operating point "
                                  f"({capability.operating_voltage_v:.1f} V) ({src})")
        v_acc = cfg.accel_voltage_fraction * voltage_limit_v
        a_guaranteed = a_box * v_acc / voltage_limit_v
        if capability.speed_voltage_map is not None:
            # a model with back-EMF: the legs' speed costs voltage too; the shaper's acceleration budget
            # pays for both (it bounds each leg's M_acc r'' + S r'), so the speed limit's back-EMF must
            # leave room in it for braking
            S = capability.speed_voltage_map
            v_speed = float(np.abs(S).sum(axis=1).max()) * speed
            if v_speed >= v_acc:
                raise ConfigError(f"platform.leg_max_speed_mps: {speed} m/s costs {v_speed:.1f} V of back-EMF, not less "
                                  f"than the {v_acc:.1f} V acceleration budget (accel_voltage_fraction) that pays "
                                  f"for it ({src})")
            a_guaranteed = a_box * (v_acc - v_speed) / voltage_limit_v
    accel = cfg.leg_max_accel_mps2
    if accel is None:
        if iPB is None:
            raise ConfigError(f"platform.leg_max_accel_mps2: null needs the linear model to derive it ({src})")
        # the cheapest coordinated direction (all legs together: heave) at the full budget
        accel = v_acc / float(np.abs(iPB @ np.ones(6)).max())
    if a_guaranteed <= 0 or a_guaranteed > accel:
        a_guaranteed = accel if a_guaranteed <= 0 else min(a_guaranteed, accel)
    return Platform(cfg=cfg, joints=J, neutral_abs=neutral, neutral_lengths_m=Ln, parked_abs=parked,
                    parked_lengths_m=Lpark, base_axes=base_axes, platform_axes=platform_axes,
                    leg_max_speed_mps=float(speed), leg_max_accel_mps2=float(accel), hold_gain=G,
                    hold_voltage_limit_v=float(hold_lim), accel_voltage_map=iPB, accel_voltage_v=float(v_acc),
                    guaranteed_accel_mps2=float(a_guaranteed), source=src, speed_voltage_v=v_speed,
                    speed_voltage_map=None if capability is None else capability.speed_voltage_map)
