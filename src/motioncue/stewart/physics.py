"""Physics of a 6-6 electric Stewart platform: description, linear model at neutral, nonlinear dynamics.

The platform (frames and poses: docs/conventions.md) is a rigid payload on six
ball-screw legs. Modelling choices (docs/platforms.md says where every number comes from):

- **Payload**: one rigid body, mass ``m``, centre of gravity ``c`` and inertia about it
  (both fixed in the platform frame M). Each leg's moving part (rod, nut) is lumped as a
  point mass at its platform joint and merged into this body (the *composite* body).
- **Legs**: force ``f_i`` along the unit vector ``n_i`` from base joint ``F_i`` to
  platform joint ``M_i``; twist Jacobian rows ``J_i = [n_i, r_i x n_i]`` with
  ``r_i = R M_i`` (``l' = J xi``, ``xi = [v_O; omega]`` in F).
- **Ball-screw drive**: ``k_s = 2 pi N / lead`` motor radians per metre of leg.
  Motor ``tau_m = Kt i``, ``i = (V - Ke omega_m) / R`` (electrical time constant
  neglected), ``omega_m = k_s l'``. Leg force
  ``f = eta k_s Kt (V - Ke k_s l') / R - k_s^2 b l' - k_s^2 J_rotor l''``: the
  efficiency ``eta`` acts on the electromagnetic torque; viscous friction ``b`` and the
  rotor inertia are referred through the ideal ratio. Hence per leg a force gain
  ``k_u = eta k_s Kt / R`` (N/V), a damping ``c_d = eta k_s^2 Kt Ke / R + k_s^2 b``
  (N s/m) and a reflected mass ``m_r = k_s^2 J_rotor`` (kg).
- **End stops** at the physical stroke ends: a one-sided spring-damper that only pushes.
- **Dynamics** (Newton-Euler about M's origin O, everything in F):
  ``(M_s + m_r J^T J) xi' = J^T (k_u u - c_d l' + f_stop - m_r h) - b(omega) + G``
  with the spatial inertia ``M_s``, the velocity-product terms ``b``, gravity ``G`` and
  ``h_i = (|v_i|^2 - l_i'^2) / l_i + n_i . (omega x (omega x r_i))`` (``l'' = J xi' + h``).
- **Linear model** at the neutral pose, at rest, holding it with ``u0``: in leg
  coordinates ``q = l - l_neutral`` (so ``P = I``) and states ``[v1, q1, ..., v6, q6]``
  (docs/conventions.md), ``q'' = A_q q + A_v q' + B (u - u0)`` with
  ``A_q = J M0^-1 K_g J^-1`` (``K_g``: the geometric stiffness of the static leg forces
  and the weight changing direction; zero when g = 0), ``A_v = -c_d J M0^-1 J^T`` and
  ``B = k_u J M0^-1 J^T``.

Everything is SI: metres, radians, seconds, kilograms, newtons, volts. This module uses
only numpy and the lower-level motioncue modules; the compiled (numba) twin of
:class:`NonlinearReference` is :mod:`motioncue.stewart._plant_kernels` (tested equal).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from ..config import Strict, load
from ..errors import ConfigError
from .kinematics import R_platform2base

#: singular-geometry refusal: cond of the twist Jacobian (rotations scaled by the platform radius)
MAX_JACOBIAN_COND = 1.0e6

#: scal[] layout of the compiled plant's parameter vector
(S_MASS, S_G, S_KU, S_CD, S_MR, S_LLO, S_LHI, S_KSTOP, S_CSTOP, S_VMAX) = range(10)
N_SCAL = 10
#: physical state layout: p (3), quaternion w, x, y, z (4), v_O (3), omega (3), all in F
NX = 13


# ----------------------------------------------------------------------------- description
class PayloadCfg(Strict):
    """The rigid payload (cabin, seats, pilot, the moving frame): mass, CG and inertia in frame M."""

    mass_kg: float = Field(gt=0)
    cg_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float]
    products_kg_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _physical(self):
        I = inertia_matrix(self.inertia_kg_m2, self.products_kg_m2)
        w = np.linalg.eigvalsh(I)
        if not np.all(np.isfinite(I)) or w[0] <= 0:
            raise ValueError(f"inertia_kg_m2 with products_kg_m2 must be positive definite, eigenvalues {w.tolist()}")
        a, b, c = w
        if a + b < c * (1 - 1e-9):
            raise ValueError(f"principal moments {w.tolist()} violate the triangle inequality (no real body has them)")
        return self


class LegsCfg(Strict):
    """Each leg's moving part (rod, nut), lumped at its platform joint."""

    moving_mass_kg: float = Field(ge=0)


class ActuatorCfg(Strict):
    """One electric ball-screw actuator (all six alike)."""

    torque_constant_nm_per_a: float = Field(gt=0)
    back_emf_v_s_per_rad: float = Field(gt=0)
    winding_resistance_ohm: float = Field(gt=0)
    rotor_inertia_kg_m2: float = Field(ge=0)
    gear_ratio: float = Field(gt=0)            # motor revolutions per screw revolution
    screw_lead_m: float = Field(gt=0)          # leg travel per screw revolution
    efficiency: float = Field(gt=0, le=1)
    viscous_friction_nm_s_per_rad: float = Field(ge=0)   # at the motor shaft
    voltage_limit_v: float = Field(gt=0)


class EndStopCfg(Strict):
    """One-sided spring-damper at each physical stroke end (leg_min/max_length_m of the geometry)."""

    stiffness_n_per_m: float = Field(gt=0)
    damping_n_s_per_m: float = Field(ge=0)


class PhysicsConfig(Strict):
    """The physical description file (e.g. ``config/platforms/full-size/physics.yaml``)."""

    gravity_mps2: float = Field(9.80665, ge=0)
    payload: PayloadCfg
    legs: LegsCfg
    actuator: ActuatorCfg
    end_stops: EndStopCfg
    substeps: int = Field(2, ge=1, le=1000)     # RK4 steps per control period in the nonlinear plant


def inertia_matrix(principal: tuple[float, float, float], products: tuple[float, float, float]) -> np.ndarray:
    """3x3 inertia tensor from (Ixx, Iyy, Izz) and products (Ixy, Ixz, Iyz), kg m^2."""
    Ixx, Iyy, Izz = principal
    Ixy, Ixz, Iyz = products
    return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]], float)


def load_physics(path: str | Path) -> PhysicsConfig:
    """Load and validate a physical description; errors name key, value and file."""
    return load(PhysicsConfig, path, prefix="physics")


def skew(a: np.ndarray) -> np.ndarray:
    """[a]x, the cross-product matrix: skew(a) @ b == cross(a, b)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class PhysicalPlatform:
    """A validated physical platform: geometry, composite rigid body and drive, in SI.

    Attributes
    ----------
    base_joints_m, platform_joints_m : (6, 3) joint positions in F and in M (m).
    neutral_abs : (6,) neutral pose of M in F [x, y, z, roll, pitch, yaw] (m, rad).
    neutral_lengths_m : (6,) leg lengths at neutral (m).
    stroke_m : (2,) physical end-stop lengths [min, max] (m).
    mass_kg : composite moving mass (payload + six leg masses), kg.
    cg_M_m : (3,) composite CG in M (m).
    inertia_cg_M : (3, 3) composite inertia about its CG, M axes (kg m^2).
    ku_n_per_v, damping_n_s_per_m, reflected_mass_kg : the drive per leg (N/V, N s/m, kg).
    screw_rad_per_m : k_s, motor radians per metre of leg.
    gravity_mps2, voltage_limit_v, substeps : from the description.
    source : the files it came from.
    """

    cfg: PhysicsConfig
    base_joints_m: np.ndarray
    platform_joints_m: np.ndarray
    neutral_abs: np.ndarray
    neutral_lengths_m: np.ndarray
    stroke_m: np.ndarray
    mass_kg: float
    cg_M_m: np.ndarray
    inertia_cg_M: np.ndarray
    ku_n_per_v: float
    damping_n_s_per_m: float
    reflected_mass_kg: float
    screw_rad_per_m: float
    gravity_mps2: float
    voltage_limit_v: float
    substeps: int
    source: str = ""
    platform_radius_m: float = field(default=1.0)

    def with_gravity(self, g_mps2: float) -> "PhysicalPlatform":
        """The same platform under another gravity (tests: g = 0 removes the stiffness)."""
        from dataclasses import replace

        return replace(self, gravity_mps2=float(g_mps2))

    def scalars(self, *, damping: bool = True, drive: bool = True) -> np.ndarray:
        """The compiled plant's scalar parameters (layout S_*); ``damping=False`` and ``drive=False``
        give the frictionless, open-circuit body (energy test)."""
        s = np.zeros(N_SCAL)
        s[S_MASS] = self.mass_kg
        s[S_G] = self.gravity_mps2
        s[S_KU] = self.ku_n_per_v if drive else 0.0
        s[S_CD] = self.damping_n_s_per_m if damping else 0.0
        s[S_MR] = self.reflected_mass_kg
        s[S_LLO], s[S_LHI] = self.stroke_m
        s[S_KSTOP] = self.cfg.end_stops.stiffness_n_per_m
        s[S_CSTOP] = self.cfg.end_stops.damping_n_s_per_m if damping else 0.0
        s[S_VMAX] = self.voltage_limit_v
        return s

    def kernel_params(self, *, damping: bool = True, drive: bool = True) -> tuple:
        """(F, Mj, cM, IM, scal, Ln): the argument bundle of the compiled plant."""
        c = np.ascontiguousarray
        return (c(self.base_joints_m, float), c(self.platform_joints_m, float), c(self.cg_M_m, float),
                c(self.inertia_cg_M, float), self.scalars(damping=damping, drive=drive),
                c(self.neutral_lengths_m, float))


def describe(cfg: PhysicsConfig, base_joints_m: np.ndarray, platform_joints_m: np.ndarray, neutral_pose: np.ndarray,
             leg_min_length_m: float, leg_max_length_m: float, *, physics_src: str = "", geometry_src: str = "",
             platform_radius_m: float | None = None) -> PhysicalPlatform:
    """Validate a physical description against its geometry and build the :class:`PhysicalPlatform`.

    Parameters
    ----------
    cfg : the validated physics file.
    base_joints_m, platform_joints_m : (6, 3) joints in F and in M (m).
    neutral_pose : (6,) absolute neutral pose of M in F (m, rad): the operating point.
    leg_min_length_m, leg_max_length_m : physical stroke (end stops), joint to joint (m).
    physics_src, geometry_src : file names for error messages.
    platform_radius_m : length that scales rotations in the conditioning test (default: mean |M_i|).

    Raises
    ------
    ConfigError
        naming key and file: a leg that cannot reach the neutral pose, geometry that is
        singular (or nearly, cond > 1e6) at neutral.
    """
    F = np.asarray(base_joints_m, float).reshape(6, 3)
    Mj = np.asarray(platform_joints_m, float).reshape(6, 3)
    x0 = np.asarray(neutral_pose, float).reshape(6)
    lo, hi = float(leg_min_length_m), float(leg_max_length_m)
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(Mj)) and np.all(np.isfinite(x0))):
        raise ConfigError(f"platform: joint positions and neutral_pose must be finite ({geometry_src})")
    R0 = R_platform2base(*x0[3:])
    d = x0[:3] + Mj @ R0.T - F
    L0 = np.linalg.norm(d, axis=1)
    bad = np.flatnonzero((L0 < lo) | (L0 > hi))
    if bad.size:
        i = int(bad[0])
        raise ConfigError(f"platform.neutral_pose: leg {i + 1} needs {L0[i]:.4f} m to reach the neutral pose "
                          f"{x0.tolist()}, outside its stroke [{lo}, {hi}] m (leg_min_length_m, leg_max_length_m) "
                          f"({geometry_src})")
    rm = float(platform_radius_m) if platform_radius_m else float(np.mean(np.linalg.norm(Mj[:, :2], axis=1)))
    J = twist_jacobian(F, Mj, x0)
    Js = J.copy()
    Js[:, 3:] /= max(rm, 1e-9)
    sv = np.linalg.svd(Js, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if not cond <= MAX_JACOBIAN_COND:
        raise ConfigError(f"platform.neutral_pose: the legs are singular at the neutral pose {x0.tolist()} "
                          f"(cond of the twist Jacobian {cond:.3g} > {MAX_JACOBIAN_COND:g}; check base_radius_m, "
                          f"platform_radius_m, lambda_f_deg, lambda_m_deg and the neutral height) ({geometry_src})")
    p = cfg.payload
    ml = cfg.legs.moving_mass_kg
    m = p.mass_kg + 6 * ml
    c_pay = np.asarray(p.cg_m, float)
    cg = (p.mass_kg * c_pay + ml * Mj.sum(axis=0)) / m
    I = inertia_matrix(p.inertia_kg_m2, p.products_kg_m2)
    dc = c_pay - cg
    I = I + p.mass_kg * (dc @ dc * np.eye(3) - np.outer(dc, dc))
    for k in range(6):
        dk = Mj[k] - cg
        I = I + ml * (dk @ dk * np.eye(3) - np.outer(dk, dk))
    a = cfg.actuator
    ks = 2.0 * np.pi * a.gear_ratio / a.screw_lead_m
    ku = a.efficiency * ks * a.torque_constant_nm_per_a / a.winding_resistance_ohm
    cd = (a.efficiency * ks * ks * a.torque_constant_nm_per_a * a.back_emf_v_s_per_rad / a.winding_resistance_ohm
          + ks * ks * a.viscous_friction_nm_s_per_rad)
    mr = ks * ks * a.rotor_inertia_kg_m2
    src = "; ".join(s for s in (physics_src, geometry_src) if s)
    return PhysicalPlatform(cfg=cfg, base_joints_m=F, platform_joints_m=Mj, neutral_abs=x0, neutral_lengths_m=L0,
                            stroke_m=np.array([lo, hi]), mass_kg=float(m), cg_M_m=cg, inertia_cg_M=I,
                            ku_n_per_v=float(ku), damping_n_s_per_m=float(cd), reflected_mass_kg=float(mr),
                            screw_rad_per_m=float(ks), gravity_mps2=float(cfg.gravity_mps2),
                            voltage_limit_v=float(a.voltage_limit_v), substeps=int(cfg.substeps), source=src,
                            platform_radius_m=rm)


# ----------------------------------------------------------------------------- kinematics helpers
def twist_jacobian(F: np.ndarray, Mj: np.ndarray, pose_abs: np.ndarray) -> np.ndarray:
    """Leg rates per twist [v_O (m/s), omega (rad/s)] in F: rows [n_i, r_i x n_i] (6 x 6)."""
    x = np.asarray(pose_abs, float)
    R = R_platform2base(*x[3:])
    r = Mj @ R.T
    d = x[:3] + r - F
    n = d / np.linalg.norm(d, axis=1)[:, None]
    return np.hstack([n, np.cross(r, n)])


def _legs(pp: PhysicalPlatform, p: np.ndarray, R: np.ndarray):
    r = pp.platform_joints_m @ R.T
    d = p + r - pp.base_joints_m
    L = np.linalg.norm(d, axis=1)
    return r, d / L[:, None], L


def gravity_wrench(pp: PhysicalPlatform, R: np.ndarray) -> np.ndarray:
    """Weight of the composite body as a wrench about O in F: [m g; c x m g] (N, N m)."""
    gvec = np.array([0.0, 0.0, -pp.gravity_mps2]) * pp.mass_kg
    c = R @ pp.cg_M_m
    return np.concatenate([gvec, np.cross(c, gvec)])


def static_leg_forces(pp: PhysicalPlatform, pose_abs: np.ndarray) -> np.ndarray:
    """Leg forces (N, positive pushes the legs apart) that hold ``pose_abs`` at rest: J^T f = -G."""
    x = np.asarray(pose_abs, float)
    J = twist_jacobian(pp.base_joints_m, pp.platform_joints_m, x)
    return np.linalg.solve(J.T, -gravity_wrench(pp, R_platform2base(*x[3:])))


def hold_voltages(pp: PhysicalPlatform, pose_abs: np.ndarray) -> np.ndarray:
    """Motor voltages (V) that hold ``pose_abs`` at rest (exact, nonlinear statics)."""
    return static_leg_forces(pp, pose_abs) / pp.ku_n_per_v


def spatial_inertia(pp: PhysicalPlatform, R: np.ndarray) -> np.ndarray:
    """6x6 spatial inertia of the composite body about O, F axes: [[m I, -m[c]x], [m[c]x, I_O]]."""
    m = pp.mass_kg
    c = R @ pp.cg_M_m
    Icg = R @ pp.inertia_cg_M @ R.T
    Io = Icg + m * (c @ c * np.eye(3) - np.outer(c, c))
    Ms = np.zeros((6, 6))
    Ms[:3, :3] = m * np.eye(3)
    Ms[:3, 3:] = -m * skew(c)
    Ms[3:, :3] = m * skew(c)
    Ms[3:, 3:] = Io
    return Ms


def geometric_stiffness(pp: PhysicalPlatform, pose_abs: np.ndarray, leg_forces_n: np.ndarray) -> np.ndarray:
    """K_g = d(J^T f + G)/d[dp, dtheta] at ``pose_abs`` with the leg forces held fixed (N/m, N, N m).

    ``dtheta`` is a small rotation in F (R -> exp([dtheta]x) R). Leg i with force f along n from
    F_i to O + r: d(f n) = Q (dp - [r]x dtheta), Q = f (I - n n^T) / l; d(r x f n) = [r]x d(f n)
    + [f n]x [r]x dtheta. The weight: d(c x m g) = [m g]x [c]x dtheta.
    """
    x = np.asarray(pose_abs, float)
    R = R_platform2base(*x[3:])
    r, n, L = _legs(pp, x[:3], R)
    K = np.zeros((6, 6))
    for i in range(6):
        f = float(leg_forces_n[i])
        Q = f * (np.eye(3) - np.outer(n[i], n[i])) / L[i]
        Sr = skew(r[i])
        K[:3, :3] += Q
        K[:3, 3:] += -Q @ Sr
        K[3:, :3] += Sr @ Q
        K[3:, 3:] += -Sr @ Q @ Sr + skew(f * n[i]) @ Sr
    mg = np.array([0.0, 0.0, -pp.gravity_mps2]) * pp.mass_kg
    K[3:, 3:] += skew(mg) @ skew(R @ pp.cg_M_m)
    return K


# ----------------------------------------------------------------------------- linear model
@dataclass(frozen=True)
class Linearisation:
    """The linear model at neutral, in leg coordinates and in pose coordinates (SI).

    Attributes
    ----------
    A, B, C, D : the state-space model, states [v1, q1, ..., v6, q6] (q: leg-length deviation, m;
        v: leg rate, m/s), input motor voltages minus ``u0_v``; outputs 1-6 q, 7-12 v.
    u0_v : (6,) hold voltages at neutral (the operating point's input).
    f0_n : (6,) static leg forces at neutral (N).
    J : (6, 6) twist Jacobian at neutral.
    M0 : (6, 6) spatial inertia plus reflected actuator inertia, J^T m_r J.
    Kg : (6, 6) geometric (gravity) stiffness, pose coordinates [dp, dtheta].
    Dpose : (6, 6) damping in pose coordinates, c_d J^T J.
    Bpose : (6, 6) generalised force per volt, k_u J^T.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    u0_v: np.ndarray
    f0_n: np.ndarray
    J: np.ndarray
    M0: np.ndarray
    Kg: np.ndarray
    Dpose: np.ndarray
    Bpose: np.ndarray

    def pose_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) in pose coordinates, states [dp, dtheta, v_O, omega] (12), input u - u0."""
        iM = np.linalg.inv(self.M0)
        A = np.zeros((12, 12))
        A[:6, 6:] = np.eye(6)
        A[6:, :6] = iM @ self.Kg
        A[6:, 6:] = -iM @ self.Dpose
        B = np.zeros((12, 6))
        B[6:] = iM @ self.Bpose
        return A, B


STATE_ORDER = tuple(s for i in range(1, 7) for s in (f"v{i}", f"q{i}"))


def linearise(pp: PhysicalPlatform) -> Linearisation:
    """Linearise the nonlinear dynamics at the neutral pose, at rest, holding it (see module docstring)."""
    x0 = pp.neutral_abs
    J = twist_jacobian(pp.base_joints_m, pp.platform_joints_m, x0)
    f0 = static_leg_forces(pp, x0)
    R0 = R_platform2base(*x0[3:])
    M0 = spatial_inertia(pp, R0) + pp.reflected_mass_kg * (J.T @ J)
    Kg = geometric_stiffness(pp, x0, f0)
    Dpose = pp.damping_n_s_per_m * (J.T @ J)
    Bpose = pp.ku_n_per_v * J.T
    iM = np.linalg.inv(M0)
    iJ = np.linalg.inv(J)
    Aq = J @ iM @ Kg @ iJ
    Av = -J @ iM @ Dpose @ iJ
    Bl = J @ iM @ Bpose
    A = np.zeros((12, 12))
    A[0::2, 1::2] = Aq
    A[0::2, 0::2] = Av
    A[1::2, 0::2] = np.eye(6)
    B = np.zeros((12, 6))
    B[0::2] = Bl
    C = np.zeros((12, 12))
    C[:6, 1::2] = np.eye(6)
    C[6:, 0::2] = np.eye(6)
    return Linearisation(A=A, B=B, C=C, D=np.zeros((12, 6)), u0_v=f0 / pp.ku_n_per_v, f0_n=f0, J=J, M0=M0, Kg=Kg,
                         Dpose=Dpose, Bpose=Bpose)


def model_file_data(lin: Linearisation, header: str = "") -> dict:
    """The linear model as a model-file mapping (the format of config/platform_model.yaml, lengths in m)."""
    def rows(M):
        return [[float(v) for v in r] for r in M]

    return {
        "units": {"length": "m", "input": "V", "time": "s"},
        "state_order": list(STATE_ORDER),
        "A": rows(lin.A), "B": rows(lin.B), "C": rows(lin.C), "D": rows(lin.D),
        "tracked_outputs": [0, 1, 2, 3, 4, 5],
        "measured_outputs": [0, 1, 2, 3, 4, 5],
        "operating_point_voltage_v": [float(v) for v in lin.u0_v],
    }


# ----------------------------------------------------------------------------- nonlinear dynamics
def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of R_platform2base(roll, pitch, yaw) = Rz Ry Rx."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr])


def quat_to_R(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a (not necessarily unit) quaternion [w, x, y, z]."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def state_from_pose(pose_abs: np.ndarray, twist: np.ndarray | None = None) -> np.ndarray:
    """Physical state [p, quaternion, v_O, omega] (13,) of a pose (m, rad) and twist [v_O, omega] in F."""
    x = np.asarray(pose_abs, float)
    s = np.zeros(NX)
    s[:3] = x[:3]
    s[3:7] = quat_from_euler(*x[3:])
    if twist is not None:
        s[7:13] = twist
    return s


class NonlinearReference:
    """The nonlinear plant in readable numpy: the specification and the oracle of the compiled plant.

    Parameters
    ----------
    pp : the physical platform.
    damping : include back-EMF, viscous friction and end-stop damping (False: frictionless).
    drive : the motors produce force from voltage (False: open windings, no force).
    """

    def __init__(self, pp: PhysicalPlatform, *, damping: bool = True, drive: bool = True):
        self.pp = pp
        self.ku = pp.ku_n_per_v if drive else 0.0
        self.cd = pp.damping_n_s_per_m if damping else 0.0
        self.cstop = pp.cfg.end_stops.damping_n_s_per_m if damping else 0.0
        self.kstop = pp.cfg.end_stops.stiffness_n_per_m
        self.mr = pp.reflected_mass_kg
        self.vmax = pp.voltage_limit_v

    def legs(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(leg lengths (6,) m, leg rates (6,) m/s) of a physical state."""
        R = quat_to_R(s[3:7])
        r, n, L = _legs(self.pp, s[:3], R)
        vj = s[7:10] + np.cross(s[10:13], r)
        return L, np.sum(n * vj, axis=1)

    def stop_forces(self, L: np.ndarray, Ld: np.ndarray) -> np.ndarray:
        """End-stop forces along the legs (N): a stiff, damped, push-only spring beyond either end of the
        stroke, for leg lengths ``L`` (m) and rates ``Ld`` (m/s)."""
        lo, hi = self.pp.stroke_m
        f = np.where(L > hi, -self.kstop * (L - hi) - self.cstop * Ld, 0.0)
        f = np.where(L > hi, np.minimum(f, 0.0), f)
        g = np.where(L < lo, self.kstop * (lo - L) - self.cstop * Ld, 0.0)
        return f + np.where(L < lo, np.maximum(g, 0.0), 0.0)

    def derivative(self, s: np.ndarray, u_v: np.ndarray) -> np.ndarray:
        """ds/dt for voltages ``u_v`` (saturated at the voltage limit here)."""
        pp = self.pp
        u = np.clip(np.asarray(u_v, float), -self.vmax, self.vmax)
        q = s[3:7] / np.linalg.norm(s[3:7])
        R = quat_to_R(q)
        v, w = s[7:10], s[10:13]
        r, n, L = _legs(pp, s[:3], R)
        J = np.hstack([n, np.cross(r, n)])
        vj = v + np.cross(w, r)
        Ld = np.sum(n * vj, axis=1)
        h = (np.sum(vj * vj, axis=1) - Ld * Ld) / L + np.sum(n * np.cross(w, np.cross(w, r)), axis=1)
        m = pp.mass_kg
        c = R @ pp.cg_M_m
        Icg = R @ pp.inertia_cg_M @ R.T
        bias = np.concatenate([m * np.cross(w, np.cross(w, c)),
                               np.cross(w, Icg @ w) + m * np.cross(c, np.cross(w, np.cross(w, c)))])
        f = self.ku * u - self.cd * Ld + self.stop_forces(L, Ld) - self.mr * h
        Mt = spatial_inertia(pp, R) + self.mr * (J.T @ J)
        acc = np.linalg.solve(Mt, J.T @ f - bias + gravity_wrench(pp, R))
        ds = np.empty(NX)
        ds[:3] = v
        ds[3] = -0.5 * (w @ q[1:])
        ds[4:7] = 0.5 * (q[0] * w + np.cross(w, q[1:]))
        ds[7:] = acc
        return ds

    def step(self, s: np.ndarray, u_v: np.ndarray, dt_s: float, substeps: int = 1) -> np.ndarray:
        """RK4 over ``dt_s`` in ``substeps`` steps with ``u_v`` held; the quaternion renormalised per step."""
        h = dt_s / substeps
        x = np.asarray(s, float).copy()
        for _ in range(substeps):
            k1 = self.derivative(x, u_v)
            k2 = self.derivative(x + 0.5 * h * k1, u_v)
            k3 = self.derivative(x + 0.5 * h * k2, u_v)
            k4 = self.derivative(x + h * k3, u_v)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            x[3:7] /= np.linalg.norm(x[3:7])
        return x

    def energy(self, s: np.ndarray) -> float:
        """Kinetic energy of the body and the rotors plus potential energy of the weight (J)."""
        pp = self.pp
        R = quat_to_R(s[3:7])
        xi = s[7:13]
        _, Ld = self.legs(s)
        T = 0.5 * xi @ spatial_inertia(pp, R) @ xi + 0.5 * self.mr * (Ld @ Ld)
        z_cg = s[2] + (R @ pp.cg_M_m)[2]
        return float(T + pp.mass_kg * pp.gravity_mps2 * z_cg)


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] (rad) of a quaternion (inverse of :func:`quat_from_euler`, |pitch| < 90 deg)."""
    R = quat_to_R(q)
    return np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(np.clip(R[2, 0], -1, 1)), np.arctan2(R[1, 0], R[0, 0])])
