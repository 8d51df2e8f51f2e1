"""The MPC washout (:class:`MPCWashout`): the prediction model, the leg rows' linearisation and the QP,
tied per FDM period: the aircraft's inputs, the solves every ``1 / solve_rate_hz``, the fallback brake,
the last safety net on the plan's pose (the package's docstring)."""

from __future__ import annotations

import numpy as np

from motioncue.cueing.perception import PerceptionConfig, load_perception
from motioncue.cueing.washout.mpc.config import MPCConfig
from motioncue.cueing.washout.mpc.linearise import LegLinearisation, axis_limits
from motioncue.cueing.washout.mpc.model import NP, NU, NV, NX, PredictionModel, horizon, thresholds
from motioncue.cueing.washout.mpc.qp import QP, BoundedSolver
from motioncue.errors import ConfigError
from motioncue.stewart.frames import body_to_platform
from motioncue.stewart.geometry import Platform

#: a real-time solve's default time budget, as a fraction of the solve period (``solver.time_budget_s: null``): a
#: quarter leaves the stage's other work three quarters. Flown time-bounded at this budget the four tuned flights
#: scored within 0.005 of their unbounded (offline) mean NRMSE on both rigs (docs/performance.md, "MPC").
BUDGET_FRACTION = 0.25


class MPCWashout:
    """The model-predictive washout (the package's docstring): ``pose = step(f_pilot_body_mps2, omega_body_rad_s)``.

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
        Solves stop at their time budget (the zenoh stage); offline they run to their end, so that
        results do not depend on the machine's load (solves over the budget are counted either way).

    Its parts: ``model`` (:class:`~.model.PredictionModel`), ``legs``
    (:class:`~.linearise.LegLinearisation`), ``qp`` (:class:`~.qp.QP`) and ``solver``
    (:class:`~.qp.BoundedSolver`, whose counts since the last reset it shows as ``solves``,
    ``failures``, ``unfinished``, ``timeouts``, ``overruns`` and ``solve_times_s``).
    """

    solves = property(lambda self: self.solver.solves, doc="QP solves since the last reset.")
    failures = property(lambda self: self.solver.failures, doc="Solves braked for (failed, or late in real time).")
    unfinished = property(lambda self: self.solver.unfinished, doc="Solves stopped early, feasible, applied.")
    timeouts = property(lambda self: self.solver.timeouts, doc="Solves OSQP stopped at the time budget.")
    overruns = property(lambda self: self.solver.overruns, doc="Solves longer than the time budget (applied if usable).")
    solve_times_s = property(lambda self: self.solver.solve_times_s, doc="Every solve's time (s).")

    def __init__(self, cfg: MPCConfig, dt_s: float, platform: Platform | None = None,
                 perception: PerceptionConfig | None = None, realtime: bool = False):
        if platform is None:
            raise ConfigError("washout.algorithm: mpc needs the platform (its limits are constraints)")
        self.cfg, self.dt_s, self.pl = cfg, float(dt_s), platform
        self.realtime = bool(realtime)
        pc = perception or load_perception(cfg.perception)
        self.perception = pc
        self.g = cfg.g_mps2
        self.solve_every, self.T_solve, self.dts = horizon(cfg.solve_rate_hz, cfg.horizon_s, cfg.step_s, self.dt_s)
        self.N = len(self.dts)
        self.budget_s = cfg.solver.time_budget_s or BUDGET_FRACTION * self.T_solve
        self._relin_every = max(1, int(round(cfg.solver.relinearize_s / self.dt_s)))
        self._lp_a = 1.0 - np.exp(-self.dt_s / cfg.predictor.lowpass_time_s)
        self._ms_a = 1.0 - np.exp(-self.dt_s / cfg.weights.adaptive.time_constant_s)
        self.p_max, self.v_max, self.a_max = axis_limits(cfg.limits, platform, cfg.horizon_s)
        self.tilt_rate = np.deg2rad(cfg.limits.tilt_rate_deg_s)
        from motioncue.stewart.workspace import WorkspaceClamp

        self._clamp = WorkspaceClamp(platform, self.dt_s)
        self.legs = LegLinearisation(platform, cfg.limits.hold_voltage_fraction)
        self.model = PredictionModel(pc, self.g, self.dt_s, self.dts, cfg.predictor.lead_s, cfg.gravity_exact)
        self._trust = self._trust_weights(cfg.predictor)
        self._reach_s = float(sum(self.dts)) + cfg.predictor.lead_s     # how far a solve reads the aircraft ahead
        self.thr = thresholds(pc)
        self.Wy0 = np.diag(cfg.weights.perceived.array() / self.thr ** 2)
        self.Wy = self.Wy0.copy()
        tw = cfg.weights.tracking
        Wt = np.diag(tw.array() / self.thr ** 2) if tw is not None else None
        self.qp = QP(self.model, cfg.weights, self.Wy, Wt, self.p_max, self.v_max, self.a_max, self.legs.has_hold)
        self.solver = BoundedSolver(cfg.solver, self.T_solve, self.budget_s, self.realtime)
        self.solver.setup(self.qp)
        self.reset()

    def reset(self) -> None:
        """At rest at neutral; the aircraft at rest (1 g); plans and counters cleared."""
        self.x = np.zeros(NX)
        self.x_ac = np.zeros(self.model.Aac_fdm.shape[0])
        self.u_now = np.zeros(NU)
        self.pose = np.zeros(6)
        self.k = 0
        self.solver.reset()
        self.projections = 0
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
        self.legs.J = None
        self._k_lin = 0
        self._fc: np.ndarray | None = None       # the source's latest look-ahead (predictor.kind: lookahead)
        self._fc_first = 0
        self.forecasts_used = 0
        self.forecast_misses = 0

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

    def _trust_weights(self, pr) -> tuple[np.ndarray, np.ndarray, float] | None:
        """The forecast's weights per horizon step (inputs at the steps' middles, rates at their ends) and
        the lead's, ``exp(-t / lookahead_trust_s)`` from the plan's start; None: the forecast alone."""
        tau = pr.lookahead_trust_s
        if tau is None:
            return None
        ends = pr.lead_s + np.cumsum(self.dts)
        mids = ends - 0.5 * self.dts
        return np.exp(-mids / tau)[:, None], np.exp(-ends / tau)[:, None], float(np.exp(-0.5 * pr.lead_s / tau))

    def lookahead_spec(self) -> tuple[float, int] | None:
        """What a source must forecast for this washout (:meth:`MPCConfig.lookahead_spec`), or None."""
        return self.cfg.lookahead_spec(self.dt_s)

    def take_forecast(self, forecast: np.ndarray) -> None:
        """The source's look-ahead from the sample the next :meth:`step` gets (rows of the following
        samples' ``f_pilot_body_mps2`` and ``omega_body_rad_s``: :mod:`motioncue.cueing.lookahead`), kept
        as this washout's inputs; used by the solves until a newer one comes or it no longer covers the
        horizon. Ignored unless ``predictor.kind`` is lookahead."""
        if self.cfg.predictor.kind != "lookahead":
            return
        fc = np.asarray(forecast, float)
        if fc.ndim != 2 or fc.shape[1] != 6 or not np.isfinite(fc).all():
            self.forecast_misses += 1
            return
        self._fc = self._inputs_of(fc[:, :3], fc[:, 3:])
        self._fc_first = self.k + 1              # its row 0 is the sample after the next step's

    def _inputs_of(self, f_body: np.ndarray, w_body: np.ndarray) -> np.ndarray:
        """The prediction model's inputs (rows) for body-axis specific forces and rates (rows)."""
        u = np.empty((len(f_body), 6))
        u[:, :3] = (body_to_platform(f_body) - np.array([0.0, 0.0, self.g])) * self.cfg.specific_force_scale
        u[:, 3:] = body_to_platform(w_body) * self.cfg.rate_scale
        return u

    def _mean_input(self, U: np.ndarray, first: int, t0: float, t1: float) -> np.ndarray:
        """Mean of the known inputs ``U`` (row 0: sample ``first``) over the samples in [t0, t1) (s from
        sample 0; rounded outwards to whole samples, clipped to the rows there are)."""
        n, dt = len(U), self.dt_s
        a = min(max(int(np.floor(t0 / dt + 1e-9)) - first, 0), n - 1)
        b = min(max(int(np.ceil(t1 / dt - 1e-9)) - first, a + 1), n)
        return U[a:b].mean(axis=0)

    def _known_inputs(self, U: np.ndarray, first: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The inputs per horizon step (N, 6), the rates at the steps' ends (N, 3) and the lead's input from
        known future inputs ``U`` (row 0: sample ``first``): per step the mean input over that step, exactly
        as the plan's zero-order hold sees it."""
        raw, rates = np.empty((self.N, 6)), np.empty((self.N, 3))
        t = (self.k + 1) * self.dt_s             # the samples after the one just read (index k)
        lead = None
        if self.model.lead is not None:
            lead = self._mean_input(U, first, t, t + self.cfg.predictor.lead_s)
            t += self.cfg.predictor.lead_s
        for k in range(self.N):
            raw[k] = self._mean_input(U, first, t, t + self.dts[k])
            t += self.dts[k]
            rates[k] = self._mean_input(U, first, t - self.dt_s, t)[3:]
        return raw, rates, lead

    def _known_ahead(self, U: np.ndarray, first: int) -> tuple[np.ndarray, np.ndarray]:
        """Perceived aircraft signals (N, 6) and rates (N, 3) over the horizon from known future inputs ``U``
        (row 0: sample ``first``, :meth:`_known_inputs`); the inputs per step in ``_raw_targets``."""
        raw, rates, lead = self._known_inputs(U, first)
        self._raw_targets[:] = raw
        return self.model.aircraft_ahead(self.x_ac, self._raw_targets, lead), rates

    def _forecast_covers(self) -> bool:
        """Does the kept forecast reach over this solve's horizon (and lead)?"""
        if self._fc is None:
            return False
        end = self.k + 1 + self._reach_s / self.dt_s
        return self._fc_first <= self.k + 1 and end <= self._fc_first + len(self._fc) + 1e-6

    def _extrapolated(self, u_ac: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The inputs per horizon step, the rates at the steps' ends and the lead's input extrapolated from the
        past (hold, decay, split; lookahead without a forecast: split)."""
        pr = self.cfg.predictor
        # held part and decaying part of the input: hold (all held), decay (none), split (the low-pass held)
        held = u_ac if pr.kind == "hold" else (self._u_lp if pr.kind in ("split", "lookahead") else np.zeros_like(u_ac))
        fast = u_ac - held
        lead = None
        t = 0.0
        if self.model.lead is not None:          # the aircraft lead_s ahead, by the predictor
            t = pr.lead_s
            lead = held + fast * np.exp(-0.5 * t / pr.decay_time_s)
        raw, rates = np.empty((self.N, 6)), np.empty((self.N, 3))
        for k in range(self.N):
            tm = t + 0.5 * self.dts[k]
            raw[k] = held + fast * np.exp(-tm / pr.decay_time_s)
            t += self.dts[k]
            rates[k] = (held + fast * np.exp(-t / pr.decay_time_s))[3:]
        return raw, rates, lead

    def _predict_aircraft(self, u_ac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Perceived aircraft signals (N, 6) and rates (N, 3) at the horizon's steps, per the predictor;
        the inputs per step in ``_raw_targets``. With a forecast (lookahead), the forecast is trusted
        with weight ``exp(-t / lookahead_trust_s)`` at a step's middle ``t``, the split extrapolation
        with the rest."""
        pr = self.cfg.predictor
        raw, rates, lead = self._extrapolated(u_ac)
        if pr.kind == "lookahead":
            if self._forecast_covers():
                self.forecasts_used += 1
                fraw, frates, flead = self._known_inputs(self._fc, self._fc_first)
                if self._trust is None:              # the forecast alone
                    raw, rates, lead = fraw, frates, flead
                else:
                    wr, wt, wl = self._trust
                    raw += wr * (fraw - raw)
                    rates += wt * (frates - rates)
                    if lead is not None:
                        lead += wl * (flead - lead)
            else:
                self.forecast_misses += 1
        self._raw_targets[:] = raw
        return self.model.aircraft_ahead(self.x_ac, self._raw_targets, lead), rates

    def _adapt_weights(self) -> np.ndarray | None:
        """New P values for the adaptive perceived weights (Adaptive), or None when they are off."""
        ad = self.cfg.weights.adaptive
        if not ad.enabled:
            return None
        m = np.maximum(np.sqrt(self._ms) / self.thr, ad.floor) ** ad.exponent
        self.weight_factors = m.mean() / m
        self.Wy = self.Wy0 * self.weight_factors[:, None]
        return self.qp.cost_values(self.Wy)

    def _solve(self, u_ac: np.ndarray) -> bool:
        """One QP solve from the current state; its first acceleration into ``u_now`` (False: not applied)."""
        relin = self.legs.J is None or self.k - self._k_lin >= self._relin_every
        Px = self._adapt_weights() if relin else None      # before q: q uses the weights too
        y_ac, w_ac = self._predict_aircraft(u_ac)
        qp = self.qp
        qp.set_cost(self.Wy, y_ac, self.u_now, self.x, self._raw_targets)
        qp.set_state(self.x)
        if relin:       # the leg rows linearised about the current pose again: new values refactor OSQP's KKT
            self.legs.update(self.x[:NP])
            self._k_lin = self.k
            qp.set_legs(self.legs)
        qp.set_tilt(w_ac, self.tilt_rate)
        z = self.solver.solve(qp, Px, relin)
        if z is None:
            return False
        self.u_now[:] = np.clip(z[qp.iu:qp.iu + NU], -self.a_max, self.a_max)
        return True

    def solver_report(self) -> str:
        """The solves since the last reset, one line: counts of every fallback and the solve times (and, looking
        ahead, how many solves had the source's forecast)."""
        line = self.solver.report(self.projections)
        if self.cfg.predictor.kind == "lookahead":
            line += f"; forecasts used {self.forecasts_used}, solves without one {self.forecast_misses}"
        return line

    def _brake(self) -> None:
        """Critically damped, limited fade of the plan to neutral (the safe path)."""
        wn = self.cfg.fallback_bandwidth_rad_s
        p, v = self.x[:NP], self.x[NP:NP + NV]
        self.u_now[:] = np.clip(-wn * wn * p - 2.0 * wn * v, -self.a_max, self.a_max)

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        """One FDM period; returns the pose offset [x, y, z, roll, pitch, yaw] (a view, reused)."""
        u_ac = self._inputs(np.asarray(f_pilot_body_mps2, float), np.asarray(omega_body_rad_s, float))
        m = self.model
        self.x_ac = m.Aac_fdm @ self.x_ac + m.Bac_fdm @ u_ac
        self._u_lp += self._lp_a * (u_ac - self._u_lp)      # the split predictor's slow part (causal)
        self._ms += self._ms_a * ((m.Cac @ self.x_ac) ** 2 - self._ms)   # the adaptive weights' mean square
        if self.k % self.solve_every == 0:
            ok = self._solve(u_ac)
            self.fallback = not ok
            if not ok:
                self._brake()
        elif self.fallback:
            self._brake()
        self.x = m.step(self.x, self.u_now)
        self.k += 1
        self._safety_net()
        self.pose[:] = self.x[:NP]
        return self.pose

    def _safety_net(self) -> None:
        """Project the plan back inside its bounds, counted in ``projections``."""
        # the excursion and rate bounds are soft in the QP (never infeasible); a plan that an extreme input
        # pushed past them is projected back (outward rate zeroed), and counted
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
