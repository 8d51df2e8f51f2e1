"""The MPC's prediction model: the platform's pose and rates with the pilot's vestibular organs on top.

27 states (continuous, ZOH-discretised per horizon step): the pose offset ``p`` (x, y, z in m;
roll, pitch, yaw in rad; platform frame, from neutral) and its rates ``v``, driven by the six
accelerations ``u`` (double integrators); the otolith (2 states per axis) on the cabin
specific-force deviation, linearised at neutral (``f = [u_x + h a_pitch - g pitch, u_y - h a_roll
+ g roll, u_z]``), and the canals (3 states per axis) on the rotation rates. The aircraft's
perceived signals come from the same vestibular models run on its (scaled) motion.
"""

from __future__ import annotations

import numpy as np

from motioncue.cueing.perception import PerceptionConfig
from motioncue.errors import ConfigError
from motioncue.lti import zoh
from motioncue.stewart.kinematics import R_platform2base

NP, NV, NO, NC = 6, 6, 6, 9          # pose, rates, otolith states, canal states
NX = NP + NV + NO + NC                # 27
NU = 6


def _first_order_chain(sections):
    """State space of SISO first-order sections in series, each ('lp', tau) = 1/(tau s + 1),
    ('hp', tau) = tau s/(tau s + 1) or ('ll', tau_num, tau_den) = (tau_num s + 1)/(tau_den s + 1),
    times a gain ('k', K) (no state). One state per section; well conditioned (no polynomial
    coefficients), so the QP converges quickly. Returns (A, B, C, D)."""
    n = sum(1 for sec in sections if sec[0] != "k")
    A, B = np.zeros((n, n)), np.zeros(n)
    # input to the current section as a linear map of (states, u): (row vector over states, scalar)
    cx, cu = np.zeros(n), 1.0
    i = 0
    for sec in sections:
        if sec[0] == "k":
            cx, cu = cx * sec[1], cu * sec[1]
            continue
        tau = sec[1] if sec[0] != "ll" else sec[2]
        A[i] += cx / tau          # x_i' = (in - x_i) / tau
        A[i, i] -= 1.0 / tau
        B[i] = cu / tau
        if sec[0] == "lp":        # out = x_i
            cx, cu = np.eye(n)[i], 0.0
        elif sec[0] == "hp":      # out = in - x_i
            cx = cx - np.eye(n)[i]
        else:                     # lead-lag: out = (tn/td) in + (1 - tn/td) x_i
            r = sec[1] / sec[2]
            cx, cu = r * cx + (1.0 - r) * np.eye(n)[i], r * cu
        i += 1
    return A, B[:, None], cx[None], np.array([[cu]])


def _vestibular(pc: PerceptionConfig):
    """Continuous state space of the otolith (3 axes) and canal (roll, pitch, yaw) banks: (A, B, C), inputs [f(3), w(3)].

    The transfer functions of config/perception.yaml (perception.otolith_tf, canal_tf), realised as
    first-order sections in series: otolith K/(tau_S s + 1) (tau_a s + 1)/(tau_L s + 1); canal
    1/(tau_S s + 1) tau_L s/(tau_L s + 1) tau_a s/(tau_a s + 1).
    """
    o, c = pc.otolith, pc.canal
    blocks = [_first_order_chain([("k", o.K), ("lp", o.tau_S_s), ("ll", o.tau_a_s, o.tau_L_s)]) for _ in range(3)]
    blocks += [_first_order_chain([("lp", c.tau_S_s), ("hp", getattr(c.tau_L_s, ax)), ("hp", c.tau_a_s)])
               for ax in ("roll", "pitch", "yaw")]
    n = sum(b[0].shape[0] for b in blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, 6)), np.zeros((6, n))
    i = 0
    for k, (a, b, cc, d) in enumerate(blocks):
        m = a.shape[0]
        if np.any(d != 0):
            raise ConfigError("perception: the vestibular models must be strictly proper")
        A[i:i + m, i:i + m], B[i:i + m, k], C[k, i:i + m] = a, b[:, 0], cc[0]
        i += m
    return A, B, C




def thresholds(pc: PerceptionConfig) -> np.ndarray:
    """The six perception thresholds in the channels' order (m/s^2 for the forces, rad/s for the rates)."""
    return np.array([pc.threshold_specific_force_mps2.x, pc.threshold_specific_force_mps2.y,
                     pc.threshold_specific_force_mps2.z] + list(np.deg2rad(
                         [pc.threshold_rate_deg_s.roll, pc.threshold_rate_deg_s.pitch, pc.threshold_rate_deg_s.yaw])))


def horizon(solve_rate_hz: float, horizon_s: float, step_s: float, dt_s: float) -> tuple[int, float, np.ndarray]:
    """(FDM periods per solve, the solve period in s, the horizon's step lengths in s): the first step
    is the solve period (its input is applied exactly), the rest ``step_s`` long."""
    solve_every = max(1, int(round(1.0 / (solve_rate_hz * dt_s))))
    T_solve = solve_every * dt_s
    n_rest = max(1, int(round((horizon_s - T_solve) / step_s)))
    return solve_every, T_solve, np.array([T_solve] + [step_s] * n_rest)


def _cabin_maps(g: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The cabin's specific-force deviation and rates as linear maps (Fx, Fu) of (state, input)."""
    Fx = np.zeros((6, NX))
    Fu = np.zeros((6, NU))
    Fx[0, 4], Fu[0, 0], Fu[0, 4] = -g, 1.0, h          # f_x = a_x + h a_pitch - g pitch
    Fx[1, 3], Fu[1, 1], Fu[1, 3] = g, 1.0, -h          # f_y = a_y - h a_roll + g roll
    Fu[2, 2] = 1.0                                      # f_z = a_z
    Fx[3:, NP + 3:NP + 6] = np.eye(3)                   # canal inputs: roll, pitch, yaw rates
    return Fx, Fu


def _per_step(A: np.ndarray, B: np.ndarray, dts: np.ndarray) -> tuple[list, list]:
    """``zoh(A, B, dt)`` for every horizon step (one discretisation per distinct length): (Phi's, Gamma's)."""
    steps = {}
    for dt in dts:
        if dt not in steps:
            steps[dt] = zoh(A, B, dt)
    return [steps[dt][0] for dt in dts], [steps[dt][1] for dt in dts]


class PredictionModel:
    """The plan's model and the aircraft's vestibular model, over one FDM period and each horizon step.

    Parameters
    ----------
    pc : PerceptionConfig
        The vestibular models and the pilot's head position (its height is the lever arm ``h``).
    g_mps2 : float
        Gravity in the specific-force model.
    dt_s : float
        The FDM period (s).
    dts : array
        The horizon's step lengths (s).
    lead_s : float
        The aircraft's prediction is compared this far ahead of the plan (0: none).
    gravity_exact : bool
        Add the rest of the cabin's gravity at the current attitude (:meth:`gravity_residual`) to the
        linear specific-force model when the plan is stepped.

    Attributes: the plan's ``Ad_fdm, Bd_fdm, Ed_fdm`` (one FDM period) and ``Ad, Bd, Ed`` (lists,
    one per horizon step; ``E``: a specific-force input, the gravity residual's), its perceived
    output ``Cy`` and the cabin's own force and rates ``Fx x + Fu u``; the aircraft's vestibular
    model ``Aac_fdm, Bac_fdm``, ``Aac, Bac`` (per step), ``Cac``, and ``lead`` (its discretisation
    over ``lead_s``, or None).
    """

    def __init__(self, pc: PerceptionConfig, g_mps2: float, dt_s: float, dts: np.ndarray, lead_s: float = 0.0,
                 gravity_exact: bool = False):
        self.g, self.gravity_exact = g_mps2, gravity_exact
        Av, Bv, Cv = _vestibular(pc)
        self.Fx, self.Fu = Fx, Fu = _cabin_maps(g_mps2, float(pc.head_position_m[2]))
        A = np.zeros((NX, NX))
        B = np.zeros((NX, NU))
        A[:NP, NP:NP + NV] = np.eye(6)
        B[NP:NP + NV] = np.eye(6)
        vs = slice(NP + NV, NX)
        A[vs, :] += Bv @ Fx
        A[vs, vs] += Av
        B[vs] = Bv @ Fu
        self.Cy = np.zeros((6, NX))
        self.Cy[:, vs] = Cv
        self.Ad_fdm, self.Bd_fdm = zoh(A, B, dt_s)
        # the gravity residual (gravity_exact) enters the otolith inputs like a specific force
        E = np.zeros((NX, 3))
        E[vs] = Bv[:, :3]
        self.Ed_fdm = zoh(A, E, dt_s)[1]
        self.Ed = _per_step(A, E, dts)[1]
        self.Ad, self.Bd = _per_step(A, B, dts)
        # the aircraft's vestibular model: online at the FDM rate, and over the horizon
        self.Aac_fdm, self.Bac_fdm = zoh(Av, Bv, dt_s)
        self.Aac, self.Bac = _per_step(Av, Bv, dts)
        self.Cac = Cv
        self.lead = zoh(Av, Bv, lead_s) if lead_s > 0 else None

    def gravity_residual(self, p: np.ndarray) -> np.ndarray:
        """Cabin gravity deviation at attitude ``p`` (exact) minus the linear model's [-g pitch, g roll, 0]."""
        R = R_platform2base(p[3], p[4], p[5])
        exact = self.g * R[2] - np.array([0.0, 0.0, self.g])        # R^T g e_z - g e_z
        return exact - np.array([-self.g * p[4], self.g * p[3], 0.0])

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The plan's state one FDM period after ``x`` under the acceleration ``u``."""
        if self.gravity_exact:
            return self.Ad_fdm @ x + self.Bd_fdm @ u + self.Ed_fdm @ self.gravity_residual(x[:NP])
        return self.Ad_fdm @ x + self.Bd_fdm @ u

    def aircraft_ahead(self, x: np.ndarray, inputs: np.ndarray, lead_input: np.ndarray | None = None) -> np.ndarray:
        """The aircraft's perceived signals (N, 6) at the horizon's steps: its vestibular state ``x`` driven by
        ``lead_input`` over the lead (with a lead), then by one input per step (``inputs``, N x 6)."""
        if self.lead is not None:
            Al, Bl = self.lead
            x = Al @ x + Bl @ lead_input
        y = np.empty((len(inputs), 6))
        for k, uk in enumerate(inputs):
            x = self.Aac[k] @ x + self.Bac[k] @ uk
            y[k] = self.Cac @ x
        return y
