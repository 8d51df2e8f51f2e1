"""Model-predictive washout: minimise the perceived-cue error within the platform's limits (OSQP).

The prediction model (continuous, ZOH-discretised per horizon step) has 27 states:

* the platform's pose offset ``p`` (x, y, z in m; roll, pitch, yaw in rad; platform frame, from
  neutral) and its rates ``v``, driven by the decision variables, the six accelerations ``u``
  (m/s^2, rad/s^2): double integrators;
* the simulator's perceived signals through the vestibular models of config/perception.yaml:
  otolith (2 states per axis) on the cabin specific-force deviation, linearised at neutral,
  ``f = [u_x + h a_pitch - g pitch, u_y - h a_roll + g roll, u_z]`` (h: the pilot's head height
  above the platform frame, gravity entering through the tilt: tilt coordination comes out of the
  optimisation), and canals (3 states per axis) on the rotation rates ``v_rot``.

The aircraft's perceived signals come from the same vestibular models run on the aircraft's
(scaled) specific force and rates. The future is unknown in a live simulator: the prediction over
the horizon holds the current aircraft motion (``predictor.kind: hold``), lets it decay to
zero with a configured time constant (``decay``), or holds its slow part (a low-pass of the past
input) and lets the rest decay (``split``), optionally compared ``lead_s`` ahead of the plan (the
platform's latency); the scenario's future is never used.

Cost per horizon step: perceived-error weights (per channel, normalised by the perception
thresholds; optionally scaled by the aircraft's past cue per channel, ``weights.adaptive``),
washout to neutral (pose and rate weights, optionally a terminal pose weight), acceleration
weights, optionally the cabin's own force and rate error (``weights.tracking``), and a slack
penalty. Constraints: per-axis excursion, velocity and acceleration; the legs' lengths and speeds
through the IK Jacobian linearised about the current pose (updated every solve: same sparsity,
new values); the static hold voltage |G (L - L_neutral)| (linear in the leg lengths, so through
the same Jacobian) where the platform has a linear model; the tilt rate (the platform's roll/pitch rate beyond the band between rest and the
aircraft's own rate) below the rotation threshold; and zero rates at the horizon's end, so the plan can always stop inside
the stroke. Leg, hold-voltage and tilt-rate rows are softened by one slack per step (never infeasible from a
state the linearisation puts just outside).

The QP is solved with OSQP every ``1 / solve_rate_hz`` (fixed P, or new P values with the
adaptive weights; q, l, u and the Jacobian values updated; warm start; the first solve of a run
gets ten times the iterations), and its first acceleration is applied until the next solve. In
real time (the zenoh stage) a solve is also bounded in time: OSQP stops at the time budget
(``solver.time_budget_s``, default half the solve period; counted in ``timeouts``), and the
stopped plan is applied only under ``solver.accept_feasible`` with its constraints met. If a
solve fails, times out unaccepted or overruns its budget, the washout brakes the platform to
neutral (a critically damped, limited fade) and counts it (``failures``, ``overruns``); the next
good solve takes over again. Outputs are always finite and inside the configured excursion (a plan
that an extreme input pushed past the softened bounds is projected back onto them, counted in
``projections``); the workspace clamp downstream still guarantees every platform limit.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from motioncue.cueing.perception import PerceptionConfig, load_perception
from motioncue.cueing.washout.mpc.config import (AXES, CHANNELS, Adaptive, Limits, MPCConfig, PerAxis,  # noqa: F401
                                                 PerAxisLimit, PerChannel, Predictor, Solver, Weights)
from motioncue.errors import ConfigError
from motioncue.lti import zoh
from motioncue.stewart.frames import body_to_platform
from motioncue.stewart.geometry import Platform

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


def platform_axis_limits(pl: Platform) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(excursion, velocity, acceleration) per pose axis the platform allows alone (m, rad based).

    Excursion: the smaller side of the static reach along each axis (the clamp's search);
    velocity and acceleration: the leg speed / acceleration limit over the largest leg rate per
    unit axis rate at neutral (the IK Jacobian); where the platform has a voltage budget for
    accelerating (its linear model's acceleration-voltage map), the acceleration that budget buys
    along the axis alone, if smaller.
    """
    from motioncue.stewart.workspace import WorkspaceClamp

    clamp = WorkspaceClamp(pl, 1.0)
    exc = np.empty(6)
    for i in range(6):
        r = []
        for sgn in (1.0, -1.0):
            req = np.zeros(6)
            req[i] = sgn * (0.5 if i < 3 else 1.0)
            off, _, _ = clamp.clamp_static(req)
            r.append(abs(off[i]))
        exc[i] = min(r)
    J = leg_jacobian(pl, np.zeros(6))
    per = np.abs(J).max(axis=0)
    acc = pl.leg_max_accel_mps2 / per
    if pl.accel_voltage_map is not None and np.isfinite(pl.accel_voltage_v):
        # what the voltage budget for accelerating buys along each axis alone (V per axis acceleration)
        volts = np.abs(pl.accel_voltage_map @ J).max(axis=0)
        acc = np.minimum(acc, pl.accel_voltage_v / volts)
    return exc, pl.leg_max_speed_mps / per, acc


def leg_jacobian(pl: Platform, pose_offset: np.ndarray) -> np.ndarray:
    """dL/dp (6 x 6): leg lengths (m) per pose-offset coordinate at ``pose_offset`` (the kinematics' analytic one)."""
    return pl.joints.jacobian(pl.neutral_abs + np.asarray(pose_offset, float))


class MPCWashout:
    """The model-predictive washout (module docstring): ``pose = step(f_pilot_body_mps2, omega_body_rad_s)``.

    Parameters
    ----------
    cfg : MPCConfig
    dt_s : float
        The FDM period (s): ``step`` is called once per period.
    platform : Platform
        Geometry and limits (excursion, leg lengths and speeds).
    perception : PerceptionConfig, optional
        Vestibular models; default: ``cfg.perception`` or config/perception.yaml.
    realtime : bool
        A solve over its time budget is discarded (fallback) only in real time (the zenoh stage);
        offline runs keep every solution, so their results do not depend on the machine's load
        (overruns are counted either way).
    """

    def __init__(self, cfg: MPCConfig, dt_s: float, platform: Platform | None = None,
                 perception: PerceptionConfig | None = None, realtime: bool = False):
        if platform is None:
            raise ConfigError("washout.algorithm: mpc needs the platform (its limits are constraints)")
        self.cfg, self.dt_s, self.pl = cfg, float(dt_s), platform
        self.realtime = bool(realtime)
        pc = perception or load_perception(cfg.perception)
        self.perception = pc
        self.g = cfg.g_mps2
        self.solve_every = max(1, int(round(1.0 / (cfg.solve_rate_hz * self.dt_s))))
        self.T_solve = self.solve_every * self.dt_s
        self.budget_s = cfg.solver.time_budget_s or 0.5 * self.T_solve
        self._relin_every = max(1, int(round(cfg.solver.relinearize_s / self.dt_s)))
        self._lp_a = 1.0 - np.exp(-self.dt_s / cfg.predictor.lowpass_time_s)
        # horizon: the first step is the solve period (its input is applied exactly), then step_s
        n_rest = max(1, int(round((cfg.horizon_s - self.T_solve) / cfg.step_s)))
        self.dts = np.array([self.T_solve] + [cfg.step_s] * n_rest)
        self.N = len(self.dts)
        # ---------------------------------------------------------------- limits
        exc_pl, vel_pl, acc_pl = platform_axis_limits(platform)
        lim = cfg.limits
        pick = lambda given, own: np.array([own[i] if getattr(given, a) is None else getattr(given, a)  # noqa: E731
                                            for i, a in enumerate(AXES)])
        self.p_max = pick(lim.excursion, exc_pl * lim.excursion_fraction)
        self.a_max = pick(lim.acceleration, acc_pl)
        # stoppable: from any rate inside the bound the plan can brake to rest within half the horizon
        # and within the excursion (so the terminal zero-rate row is always feasible)
        self.v_max = np.minimum(pick(lim.velocity, vel_pl),
                                np.minimum(0.5 * self.a_max * cfg.horizon_s, np.sqrt(self.a_max * self.p_max)))
        self.tilt_rate = np.deg2rad(lim.tilt_rate_deg_s)
        from motioncue.stewart.workspace import WorkspaceClamp

        self._clamp = WorkspaceClamp(platform, self.dt_s)
        lo, hi = platform.stroke_bounds(with_margin=True)
        self.L_lo, self.L_hi = lo, hi
        self.leg_speed = platform.leg_max_speed_mps
        # ---------------------------------------------------------------- models
        Av, Bv, Cv = _vestibular(pc)
        h = float(pc.head_position_m[2])
        g = self.g
        # cabin specific-force deviation and rates as linear maps of (state, input)
        Fx = np.zeros((6, NX))
        Fu = np.zeros((6, NU))
        Fx[0, 4], Fu[0, 0], Fu[0, 4] = -g, 1.0, h          # f_x = a_x + h a_pitch - g pitch
        Fx[1, 3], Fu[1, 1], Fu[1, 3] = g, 1.0, -h          # f_y = a_y - h a_roll + g roll
        Fu[2, 2] = 1.0                                      # f_z = a_z
        Fx[3:, NP + 3:NP + 6] = np.eye(3)                   # canal inputs: roll, pitch, yaw rates
        self.Fx, self.Fu = Fx, Fu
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
        self.Ad_fdm, self.Bd_fdm = zoh(A, B, self.dt_s)
        # the gravity residual (gravity_exact) enters the otolith inputs like a specific force
        E = np.zeros((NX, 3))
        E[vs] = Bv[:, :3]
        self.Ed_fdm = zoh(A, E, self.dt_s)[1]
        e_steps = {dt: zoh(A, E, dt)[1] for dt in set(self.dts.tolist())}
        self.Ed = [e_steps[dt] for dt in self.dts]
        steps = {}
        self.Ad, self.Bd = [], []
        for dt in self.dts:
            if dt not in steps:
                steps[dt] = zoh(A, B, dt)
            self.Ad.append(steps[dt][0])
            self.Bd.append(steps[dt][1])
        # the aircraft's vestibular model: online at the FDM rate, and over the horizon
        self.Aac_fdm, self.Bac_fdm = zoh(Av, Bv, self.dt_s)
        ac_steps = {dt: zoh(Av, Bv, dt) for dt in set(self.dts.tolist())}
        self.Aac = [ac_steps[dt][0] for dt in self.dts]
        self.Bac = [ac_steps[dt][1] for dt in self.dts]
        self.Cac = Cv
        self._lead = zoh(Av, Bv, cfg.predictor.lead_s) if cfg.predictor.lead_s > 0 else None
        thr = np.array([pc.threshold_specific_force_mps2.x, pc.threshold_specific_force_mps2.y,
                        pc.threshold_specific_force_mps2.z] + list(np.deg2rad(
                            [pc.threshold_rate_deg_s.roll, pc.threshold_rate_deg_s.pitch, pc.threshold_rate_deg_s.yaw])))
        self.thr = thr
        self.Wy0 = np.diag(cfg.weights.perceived.array() / thr ** 2)
        self.Wy = self.Wy0.copy()
        self._ms_a = 1.0 - np.exp(-self.dt_s / cfg.weights.adaptive.time_constant_s)
        tw = cfg.weights.tracking
        self.Wt = np.diag(tw.array() / thr ** 2) if tw is not None else None
        # ---------------------------------------------------------------- the QP
        self._build_qp()
        self._setup_solver()
        self.solve_times_s: list[float] = []
        self.reset()

    def _setup_solver(self) -> None:
        """A new OSQP problem of the QP as built (P, q, A, l, u): at construction, and after a new cost."""
        import osqp

        self.solver = osqp.OSQP()
        s = self.cfg.solver
        self.solver.setup(self.P, self.q, self.Aqp, self.l, self.u, verbose=False, warm_starting=True,
                          polishing=s.polish, max_iter=s.max_iter, eps_abs=s.eps_abs, eps_rel=s.eps_rel,
                          check_termination=5, adaptive_rho=True, scaling=10,
                          **({"time_limit": self.budget_s} if self.realtime else {}))   # offline: OSQP's 1e10 s

    # ------------------------------------------------------------------ QP structure
    def _P_matrix(self, Wy: np.ndarray) -> sp.csc_matrix:
        """The QP's cost matrix (upper triangle, CSC) for perceived weights ``Wy``; the same sparsity for
        any positive scaling of them (the adaptive weights update its values only)."""
        N, w = self.N, self.cfg.weights
        Qx = self.Cy.T @ Wy @ self.Cy
        Qx[:NP, :NP] += np.diag(w.position.array())
        Qx[NP:NP + NV, NP:NP + NV] += np.diag(w.velocity.array())
        R = np.diag(w.acceleration.array())
        # sum_k |u_k - u_{k-1}|^2_Wj with u_{-1} the acceleration applied now (its cross term goes to q)
        D = sp.eye(N) * 2.0 - sp.eye(N, k=1) - sp.eye(N, k=-1)
        D = D.tolil()
        D[N - 1, N - 1] = 1.0
        Ru = sp.kron(sp.eye(N), sp.csc_matrix(R)) + sp.kron(D.tocsc(), sp.csc_matrix(self.Wj))
        QN = Qx.copy()
        if w.terminal_position is not None:
            QN[:NP, :NP] += np.diag(w.terminal_position.array())
        Qs = sp.block_diag([sp.kron(sp.eye(N - 1), sp.csc_matrix(Qx)), sp.csc_matrix(QN)])
        P = sp.block_diag([Qs, Ru, sp.eye(N) * w.slack], format="csc")
        if w.tracking is not None:
            P = P + self._tracking_P()
        P = sp.triu(2.0 * P, format="csc")
        P.sort_indices()
        return P

    def _tracking_P(self) -> sp.csc_matrix:
        """Quadratic part of the tracking cost sum_k |F_x x_k + F_u u_k - f_ac,k|^2_Wt (x_0 is known:
        step 0 weighs u_0 alone, its cross term with x_0 goes to q)."""
        N = self.N
        nz = N * (NX + NU + 1)
        Wt = self.Wt
        Fx, Fu = self.Fx, self.Fu
        blocks = []
        for k in range(N):
            iu = self.iu + k * NU
            blocks.append((iu, iu, Fu.T @ Wt @ Fu))
            if k > 0:
                ix = self.ix(k - 1)
                blocks.append((ix, ix, Fx.T @ Wt @ Fx))
                blocks.append((ix, iu, Fx.T @ Wt @ Fu))
                blocks.append((iu, ix, Fu.T @ Wt @ Fx))
        rows, cols, vals = [], [], []
        for r0, c0, M in blocks:
            i, j = np.nonzero(M)
            rows.append(r0 + i)
            cols.append(c0 + j)
            vals.append(M[i, j])
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nz, nz))

    def _adapt_weights(self) -> np.ndarray | None:
        """New P values for the adaptive perceived weights (Adaptive), or None when they are off."""
        ad = self.cfg.weights.adaptive
        if not ad.enabled:
            return None
        m = np.maximum(np.sqrt(self._ms) / self.thr, ad.floor) ** ad.exponent
        self.weight_factors = m.mean() / m
        self.Wy = self.Wy0 * self.weight_factors[:, None]
        P = self._P_matrix(self.Wy)
        if P.nnz != self.P.nnz or not (np.array_equal(P.indices, self.P.indices)
                                       and np.array_equal(P.indptr, self.P.indptr)):
            raise RuntimeError("MPC: the adaptive weights changed the cost matrix's sparsity")
        return P.data

    def _build_qp(self) -> None:
        N, cfg = self.N, self.cfg
        nz = N * (NX + NU + 1)
        self.ix = lambda k: k * NX                              # x_{k+1}, k = 0..N-1   # noqa: E731
        self.iu = N * NX                                        # u_k blocks start
        self.isl = N * (NX + NU)                                # slacks start
        w = cfg.weights
        self.Wj = np.diag(w.acceleration_change.array())
        self.P = self._P_matrix(self.Wy)
        self.q = np.zeros(nz)
        self.q[self.isl:] = w.slack          # linear slack penalty (exact softening)
        rows, cols, vals = [], [], []
        lo, up = [], []
        r = 0

        def add(rr, cc, vv):
            rows.extend(rr)
            cols.extend(cc)
            vals.extend(vv)

        # (a) dynamics: x_{k+1} - A_k x_k - B_k u_k = 0 (x_0 moves to the bound)
        self.r_dyn = r
        for k in range(N):
            xi = self.ix(k)
            add(range(r, r + NX), range(xi, xi + NX), [1.0] * NX)
            Bk = sp.coo_matrix(self.Bd[k])
            add(r + Bk.row, self.iu + k * NU + Bk.col, -Bk.data)
            if k > 0:
                Ak = sp.coo_matrix(self.Ad[k])
                add(r + Ak.row, self.ix(k - 1) + Ak.col, -Ak.data)
            r += NX
        lo += [0.0] * (N * NX)
        up += [0.0] * (N * NX)
        # (b) pose and rate bounds on x_{k+1}, softened: x - s <= max, x + s >= -max; (c) acceleration bounds
        self.r_pv = r
        for k in range(N):
            for side in (-1.0, 1.0):
                add(range(r, r + 12), range(self.ix(k), self.ix(k) + 12), [1.0] * 12)
                add(range(r, r + 12), [self.isl + k] * 12, [side] * 12)
                r += 12
        lo += [0.0] * (24 * N)
        up += [0.0] * (24 * N)
        # terminal: zero rates at the horizon's end (hard: the plan can always stop)
        self.r_term = r
        add(range(r, r + NV), range(self.ix(N - 1) + NP, self.ix(N - 1) + NP + NV), [1.0] * NV)
        r += NV
        lo += [0.0] * NV
        up += [0.0] * NV
        self.r_acc = r
        add(range(r, r + N * NU), range(self.iu, self.iu + N * NU), [1.0] * (N * NU))
        r += N * NU
        a = np.tile(self.a_max, N)
        lo += list(-a)
        up += list(a)
        # (d) legs: J p_{k+1} -/+ s_{k+1}; (e) leg speeds: J v_{k+1} -/+ s; (f) tilt rates -/+ s
        self.r_leg = r
        self._jpos = []        # (row block, col block) of every J entry, in order
        for k in range(N):
            for part, c0 in ((0, self.ix(k)), (1, self.ix(k) + NP)):
                for side in (-1.0, 1.0):          # -1: upper rows (J p - s <= U), +1: lower rows (J p + s >= L)
                    for i in range(6):
                        for j in range(6):
                            self._jpos.append(len(vals))
                            add([r + i], [c0 + j], [1.0])
                        add([r + i], [self.isl + k], [side])
                    r += 6
        lo += [0.0] * (24 * N)
        up += [0.0] * (24 * N)
        self.r_tilt = r
        for k in range(N):
            for i, ax in enumerate((3, 4)):
                for side in (-1.0, 1.0):
                    add([r], [self.ix(k) + NP + ax], [1.0])
                    add([r], [self.isl + k], [side])
                    r += 1
        lo += [0.0] * (4 * N)
        up += [0.0] * (4 * N)
        # (h) hold voltage, linear in the leg lengths: |G (L0 + J (p - p0) - L_neutral)| <= budget (-/+ s)
        self.r_hold = r
        self._gjpos = []
        self._has_hold = self.pl.hold_gain is not None
        if self._has_hold:
            for k in range(N):
                for side in (-1.0, 1.0):
                    for i in range(6):
                        for j in range(6):
                            self._gjpos.append(len(vals))
                            add([r + i], [self.ix(k) + j], [1.0])
                        add([r + i], [self.isl + k], [side])
                    r += 6
            lo += [0.0] * (12 * N)
            up += [0.0] * (12 * N)
        # (g) slacks >= 0
        self.r_sl = r
        add(range(r, r + N), range(self.isl, self.isl + N), [1.0] * N)
        r += N
        lo += [0.0] * N
        up += [np.inf] * N
        coo = sp.coo_matrix((np.arange(len(vals), dtype=float), (rows, cols)), shape=(r, nz))
        csc = coo.tocsc()
        order = csc.data.astype(np.int64)           # csc position -> insertion index (no duplicates)
        if len(order) != len(vals):
            raise RuntimeError("MPC: duplicate entries in the constraint matrix")
        self._vals = np.asarray(vals, float)
        self._order = order
        inv = np.empty_like(order)
        inv[order] = np.arange(len(order))
        self._jcsc = inv[np.asarray(self._jpos)]   # csc positions of the J entries, in insertion order
        self._gjcsc = inv[np.asarray(self._gjpos, dtype=np.int64)]   # and of the G J entries
        self.Aqp = sp.csc_matrix((self._vals[order], csc.indices, csc.indptr), shape=(r, nz))
        self.l = np.asarray(lo, float)
        self.u = np.asarray(up, float)
        b = np.concatenate([self.p_max, self.v_max])
        for k in range(N):
            r0 = self.r_pv + 24 * k
            self.l[r0:r0 + 12], self.u[r0:r0 + 12] = -np.inf, b            # x - s <= max
            self.l[r0 + 12:r0 + 24], self.u[r0 + 12:r0 + 24] = -b, np.inf  # x + s >= -max
        self._Ax = self.Aqp.data.copy()

    # ------------------------------------------------------------------ run
    def reset(self) -> None:
        """At rest at neutral; the aircraft at rest (1 g); plans and counters cleared."""
        self.x = np.zeros(NX)
        self.x_ac = np.zeros(self.Aac_fdm.shape[0])
        self.u_now = np.zeros(NU)
        self.pose = np.zeros(6)
        self.k = 0
        self.failures = 0
        self.unfinished = 0
        self.timeouts = 0
        self.overruns = 0
        self.projections = 0
        self.solves = 0
        self.nonfinite_inputs = 0
        self.fallback = False
        self._last_f = np.array([0.0, 0.0, -self.g])
        self._last_w = np.zeros(3)
        self._df = np.zeros(3)
        self._in = np.zeros(6)
        self._u_lp = np.zeros(6)
        self._ms = np.zeros(6)
        self._raw_targets = np.zeros((self.N, 6))
        self.weight_factors = np.ones(6)
        self.Wy = self.Wy0.copy()
        self.solve_times_s = []
        self._J = None
        self._k_lin = 0

    def _inputs(self, f_body, w_body) -> np.ndarray:
        if np.isfinite(f_body).all():
            self._last_f[:] = f_body
        else:
            self.nonfinite_inputs += 1
        if np.isfinite(w_body).all():
            self._last_w[:] = w_body
        else:
            self.nonfinite_inputs += 1
        f = body_to_platform(self._last_f)
        w = body_to_platform(self._last_w)
        self._in[:3] = (f - np.array([0.0, 0.0, self.g])) * self.cfg.specific_force_scale
        self._in[3:] = w * self.cfg.rate_scale
        return self._in

    def _predict_aircraft(self, u_ac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Perceived aircraft signals (N, 6) and rates (N, 3) at the horizon's steps, per the predictor."""
        N = self.N
        y = np.empty((N, 6))
        rates = np.empty((N, 3))
        x = self.x_ac.copy()
        t = 0.0
        pr = self.cfg.predictor
        # held part and decaying part of the input: hold (all held), decay (none), split (the low-pass held)
        held = u_ac if pr.kind == "hold" else (self._u_lp if pr.kind == "split" else np.zeros_like(u_ac))
        fast = u_ac - held
        if self._lead is not None:          # the aircraft lead_s ahead, by the predictor
            Al, Bl = self._lead
            t = pr.lead_s
            x = Al @ x + Bl @ (held + fast * np.exp(-0.5 * t / pr.decay_time_s))
        raw = self._raw_targets
        for k in range(N):
            tm = t + 0.5 * self.dts[k]
            uk = held + fast * np.exp(-tm / pr.decay_time_s)
            raw[k] = uk
            x = self.Aac[k] @ x + self.Bac[k] @ uk
            t += self.dts[k]
            y[k] = self.Cac @ x
            rates[k] = (held + fast * np.exp(-t / pr.decay_time_s))[3:]
        return y, rates

    def _solve(self, u_ac: np.ndarray) -> bool:
        N = self.N
        relin = self._J is None or self.k - self._k_lin >= self._relin_every
        Px = self._adapt_weights() if relin else None      # before q: q uses the weights too
        y_ac, w_ac = self._predict_aircraft(u_ac)
        # cost: -2 Cy^T Wy y_ac,k on x_{k+1}
        q = self.q
        q[:N * NX] = (-2.0 * (y_ac @ self.Wy @ self.Cy)).ravel()
        q[self.iu:self.iu + N * NU] = 0.0
        q[self.iu:self.iu + NU] = -2.0 * (self.Wj @ self.u_now)
        if self.Wt is not None:
            # tracking: -2 f_ac,k^T Wt (Fx x_k + Fu u_k); step 0: + 2 (Fx x_0)^T Wt Fu u_0
            f_ac = self._raw_targets
            gx = -2.0 * (f_ac @ self.Wt @ self.Fx)          # (N, NX) on x_k
            gu = -2.0 * (f_ac @ self.Wt @ self.Fu)          # (N, NU) on u_k
            gu[0] += 2.0 * (self.Fx @ self.x) @ self.Wt @ self.Fu
            q[:(N - 1) * NX] += gx[1:].ravel()
            q[self.iu:self.iu + N * NU] += gu.ravel()
        l, u = self.l, self.u
        x0 = self.x
        # dynamics: first block's rhs A_0 x0
        rhs = self.Ad[0] @ x0
        if self.cfg.gravity_exact:
            res_g = self._gravity_residual(x0[:NP])
            rhs = rhs + self.Ed[0] @ res_g
            r = self.r_dyn + NX
            for k in range(1, N):
                l[r:r + NX] = u[r:r + NX] = self.Ed[k] @ res_g
                r += NX
        l[self.r_dyn:self.r_dyn + NX] = rhs
        u[self.r_dyn:self.r_dyn + NX] = rhs
        # pose/rate bounds are fixed (set once, softened); terminal zero rates fixed too
        # legs, linearised about the current pose: L0 + J (p - p0) within the stroke; |J v| <= leg speed
        p0 = x0[:NP]
        if relin:
            self._J = leg_jacobian(self.pl, p0)
            self._p_lin = p0.copy()
            self._L_lin = self.pl.joints.lengths((self.pl.neutral_abs + p0)[None])[0]
            self._k_lin = self.k
        J = self._J
        off = self._L_lin - J @ self._p_lin
        r = self.r_leg
        inf = np.inf
        for k in range(N):
            # position rows: upper (J p - s <= hi - off), lower (J p + s >= lo - off)
            l[r:r + 6], u[r:r + 6] = -inf, self.L_hi - off
            l[r + 6:r + 12], u[r + 6:r + 12] = self.L_lo - off, inf
            l[r + 12:r + 18], u[r + 12:r + 18] = -inf, self.leg_speed
            l[r + 18:r + 24], u[r + 18:r + 24] = -self.leg_speed, inf
            r += 24
        if relin:
            self._Ax[self._jcsc] = np.tile(J.ravel(), 4 * N)
            if self._has_hold:
                G = self.pl.hold_gain
                self._Ax[self._gjcsc] = np.tile((G @ J).ravel(), 2 * N)
                c = G @ (off - self.pl.neutral_lengths_m)
                lim = self.cfg.limits.hold_voltage_fraction * self.pl.hold_voltage_limit_v
                r = self.r_hold
                for k in range(N):
                    l[r:r + 6], u[r:r + 6] = -inf, lim - c
                    l[r + 6:r + 12], u[r + 6:r + 12] = -lim - c, inf
                    r += 12
        # tilt rates: the platform's roll/pitch rate lies between rest and the aircraft's own rate, widened
        # by tilt_rate on both sides (+ slack): min(0, w_ac) - tilt <= v_rot <= max(0, w_ac) + tilt. Rotating
        # less than the aircraft (down to not at all) is a missed cue the cost weighs, never a forced one;
        # rotating beyond it, or against it, is tilt, kept below the rotation threshold.
        r = self.r_tilt
        for k in range(N):
            for i in range(2):
                u[r] = max(w_ac[k, i], 0.0) + self.tilt_rate
                l[r] = -inf
                l[r + 1] = min(w_ac[k, i], 0.0) - self.tilt_rate
                u[r + 1] = inf
                r += 2
        t0 = time.perf_counter()
        if Px is not None:
            self.solver.update(q=q, l=l, u=u, Ax=self._Ax, Px=Px)
        elif relin:
            self.solver.update(q=q, l=l, u=u, Ax=self._Ax)
        else:
            self.solver.update(q=q, l=l, u=u)
        cold = self.solves == 0
        if cold:        # the first solve of a run starts from nothing: more iterations than a warm one
            self.solver.update_settings(max_iter=10 * self.cfg.solver.max_iter)
        res = self.solver.solve(raise_error=False)
        if cold:
            self.solver.update_settings(max_iter=self.cfg.solver.max_iter)
        dt = time.perf_counter() - t0
        self.solve_times_s.append(dt)
        self.solves += 1
        status = res.info.status_val
        finite = res.x is not None and bool(np.all(np.isfinite(res.x)))
        ok = status in (1, 2) and finite
        timed_out = status == 8                 # OSQP_TIME_LIMIT_REACHED (real time only)
        self.timeouts += timed_out
        if (not ok and self.cfg.solver.accept_feasible and status in (7, 8) and finite
                and res.info.prim_res <= self.cfg.solver.eps_abs):
            self.unfinished += 1            # stopped at max_iter or the time budget, primal feasible: applied
            ok = True
        if not ok:
            self.failures += 1
            return False
        if dt > self.budget_s:
            self.overruns += 1
            if self.realtime and not timed_out:     # a timed-out solve stopped at the budget by design
                return False
        self.u_now[:] = np.clip(res.x[self.iu:self.iu + NU], -self.a_max, self.a_max)
        return True

    def solver_report(self) -> str:
        """The solves since the last reset, one line: counts of every fallback and the solve times."""
        t = np.asarray(self.solve_times_s, float) * 1e3
        times = (f"; solve p50 {np.percentile(t, 50):.1f} ms, p99 {np.percentile(t, 99):.1f} ms, max {t.max():.1f} ms "
                 f"(period {self.T_solve * 1e3:.0f} ms, budget {self.budget_s * 1e3:.1f} ms)") if t.size else ""
        return (f"MPC: {self.solves} solves, {self.failures} braked for (of them {self.timeouts} stopped at the time "
                f"budget), {self.unfinished} unfinished applied, {self.overruns} over budget, "
                f"{self.projections} projections{times}")

    def _gravity_residual(self, p: np.ndarray) -> np.ndarray:
        """Cabin gravity deviation at attitude ``p`` (exact) minus the linear model's [-g pitch, g roll, 0]."""
        from motioncue.stewart.kinematics import R_platform2base

        R = R_platform2base(p[3], p[4], p[5])
        exact = self.g * R[2] - np.array([0.0, 0.0, self.g])        # R^T g e_z - g e_z
        return exact - np.array([-self.g * p[4], self.g * p[3], 0.0])

    def _brake(self) -> None:
        """Critically damped, limited fade of the plan to neutral (the safe path)."""
        wn = self.cfg.fallback_bandwidth_rad_s
        p, v = self.x[:NP], self.x[NP:NP + NV]
        self.u_now[:] = np.clip(-wn * wn * p - 2.0 * wn * v, -self.a_max, self.a_max)

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        """One FDM period; returns the pose offset [x, y, z, roll, pitch, yaw] (a view, reused)."""
        u_ac = self._inputs(np.asarray(f_pilot_body_mps2, float), np.asarray(omega_body_rad_s, float))
        self.x_ac = self.Aac_fdm @ self.x_ac + self.Bac_fdm @ u_ac
        self._u_lp += self._lp_a * (u_ac - self._u_lp)      # the split predictor's slow part (causal)
        self._ms += self._ms_a * ((self.Cac @ self.x_ac) ** 2 - self._ms)   # the adaptive weights' mean square
        if self.k % self.solve_every == 0:
            ok = self._solve(u_ac)
            self.fallback = not ok
            if not ok:
                self._brake()
        elif self.fallback:
            self._brake()
        if self.cfg.gravity_exact:
            self.x = self.Ad_fdm @ self.x + self.Bd_fdm @ self.u_now + self.Ed_fdm @ self._gravity_residual(self.x[:NP])
        else:
            self.x = self.Ad_fdm @ self.x + self.Bd_fdm @ self.u_now
        self.k += 1
        # the last safety net: the excursion and rate bounds are soft in the QP (never infeasible); a plan
        # that an extreme input pushed past them is projected back (outward rate zeroed), and counted
        p, v = self.x[:NP], self.x[NP:NP + NV]
        out = np.abs(p) > self.p_max
        if out.any():
            self.projections += 1
            v[out & (np.sign(v) == np.sign(p))] = 0.0
            np.clip(p, -self.p_max, self.p_max, out=p)
        np.clip(v, -self.v_max, self.v_max, out=v)
        # and the legs: the QP's leg rows are linearised and softened; a plan pose the platform cannot
        # hold statically is pulled back along its ray to the feasible boundary (the clamp's own search)
        if not self.pl.feasible((self.pl.neutral_abs + p)[None])[0]:
            self.projections += 1
            q, _, _ = self._clamp.clamp_static(p.copy())
            p[:] = q
            v[:] = 0.0
        self.pose[:] = p
        return self.pose
