"""The MPC's quadratic programme over the horizon, and its time-bounded OSQP solves.

Variables ``z = [x_1 .. x_N, u_0 .. u_{N-1}, s_1 .. s_N]``: the plan's state after each horizon
step, the accelerations, one slack per step. Rows, in order: (a) the dynamics (``x_0`` on the
right-hand side); (b) the pose and rate bounds on every ``x_{k+1}``, softened; the terminal zero
rates (hard); (c) the acceleration bounds; (d) the leg lengths and (e) speeds, linearised, softened;
(f) the tilt rates, softened; (h) the hold voltages (a platform with a linear model), softened;
(g) the slacks ``>= 0``. The matrix's sparsity is fixed: a new linearisation, or new adaptive
weights in the cost, change values only (OSQP refactors its KKT matrix).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from motioncue.cueing.washout.mpc.config import Solver, Weights
from motioncue.cueing.washout.mpc.linearise import LegLinearisation
from motioncue.cueing.washout.mpc.model import NP, NU, NV, NX, PredictionModel


class _Entries:
    """The constraint matrix's entries in insertion order (the CSC layout follows it) and the rows' bounds."""

    def __init__(self):
        self.rows, self.cols, self.vals, self.lo, self.up = [], [], [], [], []
        self.r = 0                      # the rows so far

    def add(self, rr, cc, vv) -> None:
        """Entries at rows ``rr``, columns ``cc``, values ``vv``."""
        self.rows.extend(rr)
        self.cols.extend(cc)
        self.vals.extend(vv)

    def bound(self, lo, up, r: int) -> None:
        """The bounds of the rows added since the last call; ``r`` rows in all now."""
        self.lo += lo
        self.up += up
        self.r = r


class QP:
    """The QP of one horizon (module docstring): its cost ``P``, ``q``, constraints ``A`` (values ``Ax``),
    ``l``, ``u``, and the per-solve updates of their values.

    Parameters
    ----------
    model : PredictionModel
        The plan's model over the horizon's steps.
    weights : Weights
        The cost weights.
    Wy : array
        Perceived-error weights (6 x 6, per threshold^2).
    Wt : array or None
        Tracking weights (6 x 6), or None: no tracking cost.
    p_max, v_max, a_max : array
        Per-axis excursion, rate and acceleration bounds.
    has_hold : bool
        Rows for the hold voltages (a platform with a linear model).
    """

    def __init__(self, model: PredictionModel, weights: Weights, Wy: np.ndarray, Wt: np.ndarray | None,
                 p_max: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, has_hold: bool):
        N = self.N = len(model.Ad)
        self.model, self.weights, self.Wt, self.has_hold = model, weights, Wt, has_hold
        self.nz = N * (NX + NU + 1)
        self.iu = N * NX                                        # u_k blocks start
        self.isl = N * (NX + NU)                                # slacks start
        self.Wj = np.diag(weights.acceleration_change.array())
        self.P = self.cost_matrix(Wy)
        self.q = np.zeros(self.nz)
        self.q[self.isl:] = weights.slack          # linear slack penalty (exact softening)
        e = _Entries()
        self._dynamics(e)
        self._bounds(e, a_max)
        self._linearised(e)
        # (g) slacks >= 0
        self.r_sl = r = e.r
        e.add(range(r, r + N), range(self.isl, self.isl + N), [1.0] * N)
        e.bound([0.0] * N, [np.inf] * N, r + N)
        self._assemble(e, p_max, v_max)

    @staticmethod
    def ix(k: int) -> int:
        """The first column of ``x_{k+1}``, k = 0..N-1."""
        return k * NX

    # ------------------------------------------------------------------ cost
    def cost_matrix(self, Wy: np.ndarray) -> sp.csc_matrix:
        """The QP's cost matrix (upper triangle, CSC) for perceived weights ``Wy``; the same sparsity for
        any positive scaling of them (the adaptive weights update its values only)."""
        N, w, Cy = self.N, self.weights, self.model.Cy
        Qx = Cy.T @ Wy @ Cy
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

    def cost_values(self, Wy: np.ndarray) -> np.ndarray:
        """``P``'s new values for perceived weights ``Wy`` (its sparsity unchanged, checked)."""
        P = self.cost_matrix(Wy)
        if P.nnz != self.P.nnz or not (np.array_equal(P.indices, self.P.indices)
                                       and np.array_equal(P.indptr, self.P.indptr)):
            raise RuntimeError("MPC: the adaptive weights changed the cost matrix's sparsity")
        return P.data

    def _tracking_P(self) -> sp.csc_matrix:
        """Quadratic part of the tracking cost sum_k |F_x x_k + F_u u_k - f_ac,k|^2_Wt (x_0 is known:
        step 0 weighs u_0 alone, its cross term with x_0 goes to q)."""
        Wt, Fx, Fu = self.Wt, self.model.Fx, self.model.Fu
        blocks = []
        for k in range(self.N):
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
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(self.nz, self.nz))

    def set_cost(self, Wy: np.ndarray, y_ac: np.ndarray, u_now: np.ndarray, x0: np.ndarray,
                 f_ac: np.ndarray) -> None:
        """``q`` for the aircraft's predicted perceived signals ``y_ac`` (N x 6) under weights ``Wy``, the
        acceleration applied now ``u_now`` (the smoothness term's ``u_{-1}``) and, with tracking, the
        current state ``x0`` and the aircraft's predicted force and rates ``f_ac`` (N x 6)."""
        N, q, iu = self.N, self.q, self.iu
        # -2 Cy^T Wy y_ac,k on x_{k+1}
        q[:N * NX] = (-2.0 * (y_ac @ Wy @ self.model.Cy)).ravel()
        q[iu:iu + N * NU] = 0.0
        q[iu:iu + NU] = -2.0 * (self.Wj @ u_now)
        if self.Wt is not None:
            # tracking: -2 f_ac,k^T Wt (Fx x_k + Fu u_k); step 0: + 2 (Fx x_0)^T Wt Fu u_0
            Wt, Fx, Fu = self.Wt, self.model.Fx, self.model.Fu
            gx = -2.0 * (f_ac @ Wt @ Fx)          # (N, NX) on x_k
            gu = -2.0 * (f_ac @ Wt @ Fu)          # (N, NU) on u_k
            gu[0] += 2.0 * (Fx @ x0) @ Wt @ Fu
            q[:(N - 1) * NX] += gx[1:].ravel()
            q[iu:iu + N * NU] += gu.ravel()

    # ------------------------------------------------------------------ constraints
    def _dynamics(self, e: _Entries) -> None:
        """(a) x_{k+1} - A_k x_k - B_k u_k = 0 (x_0 moves to the bound: :meth:`set_state`)."""
        N, m = self.N, self.model
        self.r_dyn = r = e.r
        for k in range(N):
            xi = self.ix(k)
            e.add(range(r, r + NX), range(xi, xi + NX), [1.0] * NX)
            Bk = sp.coo_matrix(m.Bd[k])
            e.add(r + Bk.row, self.iu + k * NU + Bk.col, -Bk.data)
            if k > 0:
                Ak = sp.coo_matrix(m.Ad[k])
                e.add(r + Ak.row, self.ix(k - 1) + Ak.col, -Ak.data)
            r += NX
        e.bound([0.0] * (N * NX), [0.0] * (N * NX), r)

    def _bounds(self, e: _Entries, a_max: np.ndarray) -> None:
        """(b) pose and rate bounds on x_{k+1}, softened: x - s <= max, x + s >= -max (their values: :meth:`_assemble`);
        the terminal zero rates (hard: the plan can always stop); (c) acceleration bounds."""
        N = self.N
        self.r_pv = r = e.r
        for k in range(N):
            for side in (-1.0, 1.0):
                e.add(range(r, r + 12), range(self.ix(k), self.ix(k) + 12), [1.0] * 12)
                e.add(range(r, r + 12), [self.isl + k] * 12, [side] * 12)
                r += 12
        e.bound([0.0] * (24 * N), [0.0] * (24 * N), r)
        self.r_term = r
        e.add(range(r, r + NV), range(self.ix(N - 1) + NP, self.ix(N - 1) + NP + NV), [1.0] * NV)
        e.bound([0.0] * NV, [0.0] * NV, r + NV)
        self.r_acc = r = e.r
        e.add(range(r, r + N * NU), range(self.iu, self.iu + N * NU), [1.0] * (N * NU))
        a = np.tile(a_max, N)
        e.bound(list(-a), list(a), r + N * NU)

    def _jacobian_block(self, e: _Entries, r: int, c0: int, k: int, side: float, positions: list) -> None:
        """Rows r..r+5: a 6 x 6 block at columns c0.. (values set by :meth:`set_legs`; its entries' insertion
        indices appended to ``positions``) and step k's slack with sign ``side``."""
        for i in range(6):
            for j in range(6):
                positions.append(len(e.vals))
                e.add([r + i], [c0 + j], [1.0])
            e.add([r + i], [self.isl + k], [side])

    def _linearised(self, e: _Entries) -> None:
        """(d) legs: J p_{k+1} -/+ s_{k+1}; (e) leg speeds: J v_{k+1} -/+ s; (f) tilt rates -/+ s;
        (h) hold voltages G J p_{k+1} -/+ s (with ``has_hold``). Side -1: upper rows (J p - s <= U),
        +1: lower rows (J p + s >= L)."""
        N = self.N
        self.r_leg = r = e.r
        self._jpos = []        # insertion indices of every J entry, in order
        for k in range(N):
            for c0 in (self.ix(k), self.ix(k) + NP):
                for side in (-1.0, 1.0):
                    self._jacobian_block(e, r, c0, k, side, self._jpos)
                    r += 6
        e.bound([0.0] * (24 * N), [0.0] * (24 * N), r)
        self.r_tilt = r
        for k in range(N):
            for ax in (3, 4):
                for side in (-1.0, 1.0):
                    e.add([r], [self.ix(k) + NP + ax], [1.0])
                    e.add([r], [self.isl + k], [side])
                    r += 1
        e.bound([0.0] * (4 * N), [0.0] * (4 * N), r)
        self.r_hold = r
        self._gjpos = []       # and of every G J entry
        if self.has_hold:
            for k in range(N):
                for side in (-1.0, 1.0):
                    self._jacobian_block(e, r, self.ix(k), k, side, self._gjpos)
                    r += 6
            e.bound([0.0] * (12 * N), [0.0] * (12 * N), r)

    def _assemble(self, e: _Entries, p_max: np.ndarray, v_max: np.ndarray) -> None:
        """The CSC matrix ``A`` of the entries, the positions of the J and G J values in it, and ``l``, ``u``."""
        r, nz = e.r, self.nz
        coo = sp.coo_matrix((np.arange(len(e.vals), dtype=float), (e.rows, e.cols)), shape=(r, nz))
        csc = coo.tocsc()
        order = csc.data.astype(np.int64)           # csc position -> insertion index (no duplicates)
        if len(order) != len(e.vals):
            raise RuntimeError("MPC: duplicate entries in the constraint matrix")
        vals = np.asarray(e.vals, float)
        inv = np.empty_like(order)
        inv[order] = np.arange(len(order))
        self._jcsc = inv[np.asarray(self._jpos)]   # csc positions of the J entries, in insertion order
        self._gjcsc = inv[np.asarray(self._gjpos, dtype=np.int64)]   # and of the G J entries
        self.A = sp.csc_matrix((vals[order], csc.indices, csc.indptr), shape=(r, nz))
        self.l = np.asarray(e.lo, float)
        self.u = np.asarray(e.up, float)
        b = np.concatenate([p_max, v_max])
        for k in range(self.N):
            r0 = self.r_pv + 24 * k
            self.l[r0:r0 + 12], self.u[r0:r0 + 12] = -np.inf, b            # x - s <= max
            self.l[r0 + 12:r0 + 24], self.u[r0 + 12:r0 + 24] = -b, np.inf  # x + s >= -max
        self.Ax = self.A.data.copy()

    def set_state(self, x0: np.ndarray) -> None:
        """The dynamics rows' right-hand sides from the current state ``x0``: ``A_0 x0`` and, with the model's
        ``gravity_exact``, the gravity residual at ``x0``'s attitude, held over the horizon."""
        m, l, u = self.model, self.l, self.u
        rhs = m.Ad[0] @ x0
        if m.gravity_exact:
            res_g = m.gravity_residual(x0[:NP])
            rhs = rhs + m.Ed[0] @ res_g
            r = self.r_dyn + NX
            for k in range(1, self.N):
                l[r:r + NX] = u[r:r + NX] = m.Ed[k] @ res_g
                r += NX
        l[self.r_dyn:self.r_dyn + NX] = rhs
        u[self.r_dyn:self.r_dyn + NX] = rhs

    def _between(self, r: int, lo, hi) -> None:
        """Rows r..r+5 (upper: ``<= hi``) and r+6..r+11 (lower: ``>= lo``) of a softened pair."""
        self.l[r:r + 6], self.u[r:r + 6] = -np.inf, hi
        self.l[r + 6:r + 12], self.u[r + 6:r + 12] = lo, np.inf

    def set_legs(self, lin: LegLinearisation) -> None:
        """The leg, leg-speed and hold-voltage rows of a new linearisation: their bounds and matrix values."""
        lo, hi = lin.stroke()
        r = self.r_leg
        for k in range(self.N):
            self._between(r, lo, hi)
            self._between(r + 12, -lin.leg_speed, lin.leg_speed)
            r += 24
        self.Ax[self._jcsc] = np.tile(lin.J.ravel(), 4 * self.N)
        if self.has_hold:
            GJ, lo, hi = lin.hold()
            self.Ax[self._gjcsc] = np.tile(GJ.ravel(), 2 * self.N)
            for k in range(self.N):
                self._between(self.r_hold + 12 * k, lo, hi)

    def set_tilt(self, w_ac: np.ndarray, tilt_rate: float) -> None:
        """The tilt-rate rows for the aircraft's predicted roll and pitch rates ``w_ac`` (N x 2 or more)."""
        # the platform's roll/pitch rate lies between rest and the aircraft's own rate, widened by tilt_rate on
        # both sides (+ slack): min(0, w_ac) - tilt <= v_rot <= max(0, w_ac) + tilt. Rotating less than the
        # aircraft (down to not at all) is a missed cue the cost weighs, never a forced one; rotating beyond
        # it, or against it, is tilt, kept below the rotation threshold.
        l, u, r = self.l, self.u, self.r_tilt
        for k in range(self.N):
            for i in range(2):
                u[r] = max(w_ac[k, i], 0.0) + tilt_rate
                l[r] = -np.inf
                l[r + 1] = min(w_ac[k, i], 0.0) - tilt_rate
                u[r + 1] = np.inf
                r += 2


#: OSQP's iterations between rho updates. OSQP's default (0) picks it from the first solve's time against its
#: setup time, which made offline results depend on the machine and its load (the paper MPC's 737 approach 0.842
#: in one run, 0.843 in another); 50 is what it picked for every shipped MPC and optimum on the 2-core VM
ADAPTIVE_RHO_INTERVAL = 50


class BoundedSolver:
    """OSQP on a :class:`QP`: warm started, the first solve of a run with ten times the iterations, in real
    time stopped at the time budget; it counts every outcome since the last :meth:`reset`.

    Parameters
    ----------
    cfg : Solver
        OSQP's settings and ``accept_feasible``.
    period_s : float
        The solve period (s; for the report).
    budget_s : float
        The time one solve may take (s).
    realtime : bool
        OSQP stops so that the whole solve ends within the budget; offline solves run to their
        end (results do not depend on the machine's load). Either way a solution is applied
        whenever it is usable (solved, or stopped with its constraints met under
        ``accept_feasible``), also one that took longer than the budget: the solve has already
        blocked the washout's step, and braking instead would throw the plan away for nothing.
        Solves longer than the budget are counted (``overruns``).
    """

    #: the part of a solve OSQP's time limit does not count (polishing, this wrapper), as a fraction of the budget at
    #: most: the rest of the budget is OSQP's limit
    TAIL_MAX_FRACTION = 0.5
    #: per solve, the tail estimate (the slowest recent tail) decays by this factor
    TAIL_DECAY = 0.99

    def __init__(self, cfg: Solver, period_s: float, budget_s: float, realtime: bool):
        self.cfg, self.period_s, self.budget_s, self.realtime = cfg, period_s, budget_s, realtime
        self.tail_s = 0.0
        self.reset()

    def reset(self) -> None:
        """Counters and solve times cleared (OSQP's warm start and the tail estimate kept)."""
        self.solves = self.failures = self.unfinished = self.timeouts = self.overruns = 0
        self.solve_times_s: list[float] = []

    def osqp_limit_s(self) -> float:
        """OSQP's time limit for the next real-time solve: the budget less the recent tail (what OSQP's limit does
        not count: polishing a solved plan, this wrapper), and never less than half the budget."""
        return self.budget_s - min(self.tail_s, self.TAIL_MAX_FRACTION * self.budget_s)

    def setup(self, qp: QP) -> None:
        """A new OSQP problem of ``qp`` as built (P, q, A, l, u): at construction, and after a new cost."""
        import osqp

        self.osqp = osqp.OSQP()
        s = self.cfg
        self.osqp.setup(qp.P, qp.q, qp.A, qp.l, qp.u, verbose=False, warm_starting=True,
                        polishing=s.polish, max_iter=s.max_iter, eps_abs=s.eps_abs, eps_rel=s.eps_rel,
                        check_termination=5, adaptive_rho=True, adaptive_rho_interval=ADAPTIVE_RHO_INTERVAL, scaling=10,
                        **({"time_limit": self.budget_s} if self.realtime else {}))   # offline: OSQP's 1e10 s

    def solve(self, qp: QP, Px: np.ndarray | None, new_A: bool) -> np.ndarray | None:
        """Solve ``qp`` with its new q, l, u (and ``Ax`` with ``new_A``, P's values ``Px`` unless None): the
        solution, or None for one not to apply (a failure)."""
        t0 = time.perf_counter()
        if Px is not None:
            self.osqp.update(q=qp.q, l=qp.l, u=qp.u, Ax=qp.Ax, Px=Px)
        elif new_A:
            self.osqp.update(q=qp.q, l=qp.l, u=qp.u, Ax=qp.Ax)
        else:
            self.osqp.update(q=qp.q, l=qp.l, u=qp.u)
        cold = self.solves == 0
        if cold:        # the first solve of a run starts from nothing: more iterations than a warm one
            self.osqp.update_settings(max_iter=10 * self.cfg.max_iter)
        limit = None                # offline: OSQP's own (no limit)
        if self.realtime:           # OSQP's limit counts the updates above and its iterations
            limit = self.osqp_limit_s()
            self.osqp.update_settings(time_limit=limit)
        res = self.osqp.solve(raise_error=False)
        if cold:
            self.osqp.update_settings(max_iter=self.cfg.max_iter)
        dt = time.perf_counter() - t0
        self.solve_times_s.append(dt)
        self.solves += 1
        i = res.info
        counted = i.update_time + i.solve_time                  # what OSQP's limit counted
        self.tail_s = max(self.TAIL_DECAY * self.tail_s, dt - counted)
        return self._outcome(res, dt, limit is not None and counted >= limit)

    def _outcome(self, res, dt: float, at_limit: bool = False) -> np.ndarray | None:
        """Count the solve's outcome; its solution if it is to be applied. ``at_limit``: OSQP ran until its time
        limit (its status may still say solved, inaccurately: the approximate check it makes there)."""
        status = res.info.status_val
        finite = res.x is not None and bool(np.all(np.isfinite(res.x)))
        ok = status in (1, 2) and finite
        timed_out = status == 8 or at_limit     # OSQP_TIME_LIMIT_REACHED (real time only)
        self.timeouts += timed_out
        if (not ok and self.cfg.accept_feasible and status in (7, 8) and finite
                and res.info.prim_res <= self.cfg.eps_abs):
            self.unfinished += 1            # stopped at max_iter or the time budget, primal feasible: applied
            ok = True
        self.overruns += dt > self.budget_s
        if not ok:
            self.failures += 1
            return None
        return res.x

    def report(self, projections: int) -> str:
        """The solves since the last reset, one line: counts of every fallback and the solve times."""
        t = np.asarray(self.solve_times_s, float) * 1e3
        times = (f"; solve p50 {np.percentile(t, 50):.1f} ms, p99 {np.percentile(t, 99):.1f} ms, max {t.max():.1f} ms "
                 f"(period {self.period_s * 1e3:.0f} ms, budget {self.budget_s * 1e3:.1f} ms)") if t.size else ""
        return (f"MPC: {self.solves} solves, {self.failures} braked for (of them {self.timeouts} stopped at the time "
                f"budget), {self.unfinished} unfinished applied, {self.overruns} over budget, "
                f"{projections} projections{times}")
