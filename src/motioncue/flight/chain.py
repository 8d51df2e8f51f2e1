"""The cueing chain, transport-free: washout -> effects -> IK + clamp -> safety policy -> 1 kHz loop.

:class:`CueChain` is the one chain every in-process runner steps (``fly --fast``,
evaluate, tune, OMCT, the effect responses, bench): per FDM period the washout's pose
target, plus the motion effects' offset, goes through the workspace clamp; the clamped
target's leg lengths go to the controller's :class:`~motioncue.control.safety.SafetyPolicy`
(the one the controller stage runs, here in lockstep on the loop's own simulated plant),
which steps the :class:`~motioncue.control.loop.ControlLoop` for the control periods the
FDM period covers (:func:`motioncue.control.loop.periods_through`, the schedule the
controller stage uses too). Over zenoh the stages hold the same parts.

Two ways through the same parts, with the same numbers (tests/flight/test_inprocess.py):

* :meth:`CueChain.step`, one FDM period through each part's ``step``;
* :meth:`CueChain.run`, a chunk of FDM periods in two parts: :meth:`CueChain.cue` (washout,
  effects, clamp: one compiled call, :func:`motioncue.flight._fused.cue_chunk`, where the
  washout has a kernel) and :meth:`CueChain.control` (while the policy follows the targets,
  :attr:`SafetyPolicy.following`: engaged on them, nothing pending, and the loop is compiled:
  one compiled call, :func:`motioncue.flight._fused.control_chunk`; otherwise each period
  through the policy). The cue does not depend on the platform, so a runner may cue the next
  chunk while this one is in its control periods (flight.inprocess._run_source does).

Where a compiled stretch ran, the policy is told afterwards (:meth:`SafetyPolicy.followed`)
and the stretch's measurements (one per FDM period) are checked as the policy checks each
one; a measurement it would have refused ends the compiled stretches for the rest of the
flight, so that from there on every period goes through the policy, which then sees the
fault itself (ignores the measurement, 0 V after its timeout). A compiled stretch cannot
stop inside itself: it trusts the simulated sensor for up to a chunk. Hardware never runs
this chain; the controller stage steps the policy every period.
"""

from __future__ import annotations

import time
import numpy as np

from motioncue.control.loop import ControlLoop, periods_through
from motioncue.control.safety import Action, SafetyPolicy
from motioncue.cueing.effects import EFFECT_NAMES, add_effect
from motioncue.flight.result import EffectsLog, FlightResult

#: FDM periods per compiled call of :meth:`CueChain.run` (2.1 s of flight at 120 Hz)
CHUNK = 256
#: per-stage time keys of :meth:`CueChain.step` (``timed``) and of the compiled chunks
STEP_TIME_KEYS = ("fdm", "washout", "kinematics", "controller+plant")
FUSED_TIME_KEY = "washout+kinematics+controller+plant (fused)"
#: the compiled cue chunks' share, kept apart from the control chunks' (they may run in two threads)
CUE_TIME_KEY = "cue (fused)"


class _EffectsRecorder:
    """Runs the effects for the chain and keeps their logs (one row per FDM period)."""

    def __init__(self, effects, n: int):
        self.fx = effects
        self.needs = getattr(effects, "needs_inputs", True)
        self.detail = hasattr(effects, "parts")
        self.names = tuple(getattr(effects, "names", EFFECT_NAMES))
        ne = len(self.names)
        self.offset = np.zeros((n, 6))
        self.parts = np.zeros((n, ne, 6)) if self.detail else None
        self.active = np.zeros((n, ne), bool) if self.detail else None
        self.intensity = np.zeros((n, ne)) if self.detail else None
        self.rows = np.zeros((n, 18))

    def keep_inputs(self, i: int, s) -> None:
        """Remember sample ``s``'s effect inputs as row ``i``."""
        if self.needs:
            s.effects.to_array(self.rows[i])

    def run(self, k: int, m: int) -> np.ndarray:
        """Offsets of FDM periods k .. k + m - 1 from the kept rows, logged."""
        fx = self.fx
        if hasattr(fx, "run"):
            offs, parts, act, inten = fx.run(self.rows[k:k + m])
            self.offset[k:k + m] = offs
            if self.detail:
                self.parts[k:k + m], self.active[k:k + m], self.intensity[k:k + m] = parts, act, inten
            return self.offset[k:k + m]
        from motioncue.cueing.fdm import EffectInputs

        for i in range(k, k + m):
            self.offset[i] = fx.step(EffectInputs.from_array(self.rows[i]) if self.needs else None)
            if self.detail:
                self.parts[i], self.active[i], self.intensity[i] = fx.parts, fx.active, fx.intensity
        return self.offset[k:k + m]

    def result(self, k: int) -> EffectsLog:
        """The log of the first ``k`` periods."""
        cut = (lambda a: None if a is None else a[:k])
        return EffectsLog(self.names, self.offset[:k], cut(self.parts), cut(self.active), cut(self.intensity),
                          list(getattr(self.fx, "events", [])))


class ChainLog:
    """The chain's logs, preallocated: FDM-rate rows (the sample and every stage's output) and
    control-rate rows (reference, voltages, plant and measured lengths, measurement-lost flag)."""

    FDM_COLUMNS = ("pose_cmd", "pose_req", "leg_target", "leg_meas", "leg_true", "u")

    def __init__(self, n: int, m: int, noisy: bool):
        self.n, self.m = n, m
        self.t = np.empty(n)
        self.cols = {c: np.empty((n, 6)) for c in self.FDM_COLUMNS}
        self.f = np.empty((n, 3))
        self.w = np.empty((n, 3))
        self.on_ground = np.empty(n, bool)
        self.bits = np.zeros(n, np.int64)          # the clamp's limit bits per FDM period
        self.r = np.empty((m, 6))
        self.u = np.empty((m, 6))
        self.l_true = np.empty((m, 6))
        self.l_meas = np.empty((m, 6)) if noisy else None     # noise-free: the measured lengths are the plant's
        self.lost = np.zeros(m, bool)
        self.forecasts: dict[int, np.ndarray] = {}     # row -> the source's look-ahead from it (few rows have one)

    def keep_sample(self, i: int, s) -> None:
        """Row ``i``'s sample: time, specific force, angular rate, on-ground, and its look-ahead if it has one."""
        self.t[i] = s.t_s
        self.f[i] = s.f_pilot_body_mps2
        self.w[i] = s.omega_body_rad_s
        self.on_ground[i] = s.on_ground
        fc = getattr(s, "forecast", None)
        if fc is not None:
            self.forecasts[i] = fc
        elif self.forecasts:
            self.forecasts.pop(i, None)


class CueChain:
    """The whole in-process chain behind one ``reset`` / ``step`` / ``run`` (module docstring).

    Parameters
    ----------
    washout
        Any washout with ``reset()``, ``step(f_pilot_body_mps2, omega_body_rad_s)`` and ``dt_s``
        (a compiled one also has ``kernel_io()``).
    d : Design
    pl : Platform
    n_fdm, n_ctrl : int
        Log capacity: FDM periods and control periods.
    effects : optional
        Motion effects (``reset()``, ``step(inputs)``, optionally ``run(rows)``) added to the
        washout's target before the clamp.
    physical : optional
        The physical platform of a nonlinear simulated plant.
    fused : bool
        Allow the compiled stretches (False: every period through each part's ``step``).
    """

    def __init__(self, washout, d, pl, n_fdm: int, n_ctrl: int, *, effects=None, physical=None, fused: bool = True):
        self.washout = washout
        self.pl = pl
        self.dt_s = float(washout.dt_s)
        self.loop = ControlLoop(d, pl, physical=physical)
        self.T = self.loop.T
        from motioncue.stewart.workspace import WorkspaceClamp      # numba: only where a chain is built

        self.clamp = WorkspaceClamp(pl, self.dt_s)
        self.policy = SafetyPolicy(self.loop, d.config.safety, lockstep=True, own_plant=True)
        self.effects = effects
        plant = self.loop.plant
        self.log = ChainLog(n_fdm, n_ctrl, plant.noise > 0)
        self.elog = _EffectsRecorder(effects, n_fdm) if effects is not None else None
        self.fused = bool(fused)
        self._takes_forecast = hasattr(washout, "take_forecast")
        self._req = np.zeros(6)
        self._target_dev = np.zeros(pl.neutral_lengths_m.shape[0])
        self._events: list[str] = []
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Every part at rest, the platform engaged at neutral (lockstep); logs rewound."""
        self.loop.reset(self.pl.neutral_lengths_m)
        self.clamp.reset()
        self.washout.reset()
        if self.effects is not None:
            self.effects.reset()
        self.policy.reset()
        self.k = 0                    # FDM periods done
        self.j = 0                    # control periods done
        self.bad_inputs = 0           # non-finite washout inputs counted by the compiled chunks
        self.compiled_ok = True       # no measurement the policy would refuse inside a compiled stretch
        self.limits: list[str] = []
        self.times = dict.fromkeys(STEP_TIME_KEYS[1:], 0.0)
        self.times[FUSED_TIME_KEY] = 0.0
        self.times[CUE_TIME_KEY] = 0.0
        self.kc = 0                   # FDM periods cued (washout, effects, clamp): self.k <= self.kc
        self._events = []

    @property
    def events(self) -> list[str]:
        """The policy's events so far (the log's text)."""
        return self._events

    @property
    def compiled(self) -> bool:
        """Can :meth:`run` take whole chunks as two compiled calls, :meth:`cue` and :meth:`control`
        (washout and loop compiled, fused)?"""
        return self.fused and hasattr(self.washout, "kernel_io") and self.loop.fusable

    # ------------------------------------------------------------------ control periods
    def _compilable(self, n_max: int) -> bool:
        """May the next periods skip the per-period policy? Following the targets, and no FDM period
        so long (``n_max`` control periods) that its target would go stale before the next one."""
        return (self.fused and self.compiled_ok and self.policy.following
                and (n_max - 1) * self.T <= self.policy.cfg.stale_timeout_s)

    def _control(self, k: int, legs_m: np.ndarray, pose: np.ndarray, t_s: float) -> None:
        """The control periods FDM period ``k`` (stamped ``t_s``) covers, on the clamped target."""
        lg, lp, pol = self.log, self.loop, self.policy
        n = min(max(periods_through(t_s, self.dt_s, self.T) - self.j, 0), lg.m - self.j)
        if n == 0:
            return
        j0 = self.j
        t_target = j0 * self.T
        if self._compilable(n) and lp.fusable:
            lp.run_periods(legs_m, n, lg.r, lg.u, lg.l_true, j0, lg.l_meas)
            self.j += n
            self._followed(pose, legs_m, t_target, lp.measured_lengths_m[None], k)
            return
        plant = lp.plant
        for i in range(n):
            new = i == 0
            dec = pol.step((j0 + i) * self.T, measured=True, target_pose=pose if new else None,
                           target_lengths_m=legs_m if new else None, target_time_s=t_target)
            self._events.extend(dec.events)
            if dec.action != Action.RUN:          # measurements refused too long: 0 V on the plant
                lp.u[:] = 0.0
                plant.step(lp.u)
                lg.lost[j0 + i] = True
            lg.r[j0 + i] = lp.r + lp.neutral
            lg.u[j0 + i] = lp.u
            lg.l_true[j0 + i] = plant.leg_lengths_m
            if lg.l_meas is not None:
                lg.l_meas[j0 + i] = lp.measured_lengths_m
        self.j += n

    def _followed(self, pose, legs_m, t_target: float, meas: np.ndarray, k0: int) -> None:
        """Tell the policy a compiled stretch followed the targets up to now, and check the stretch's
        measurements (``meas``: one row per FDM period from log row ``k0``, m) as the policy checks each one."""
        pol = self.policy
        pol.followed((self.j - 1) * self.T, pose, legs_m, t_target, meas[-1])
        bad = pol.refused(meas)
        if bad.any():
            self.compiled_ok = False
            t_bad = self.log.t[k0 + int(np.argmax(bad))]
            self._events.append(f"leg measurement outside the stroke or non-finite at t = {t_bad:.3f} s in a "
                                "compiled stretch: every period through the safety policy from here on")

    # ------------------------------------------------------------------ FDM periods
    def keep(self, i: int, s) -> None:
        """Copy FDM sample ``s`` into log row ``self.k + i`` (a source may reuse its sample object)."""
        self.keep_at(self.k + i, s)

    def keep_at(self, row: int, s) -> None:
        """Copy FDM sample ``s`` into log row ``row``: a row :meth:`run` has not reached yet may be
        kept while it runs in another thread (the rows it reads and writes are its own)."""
        self.log.keep_sample(row, s)
        if self.elog is not None:
            self.elog.keep_inputs(row, s)

    def step(self, s, timed: dict | None = None) -> None:
        """FDM sample ``s`` through every part (log row ``self.k``); ``timed`` (optional) receives
        each part's time of this period under :data:`STEP_TIME_KEYS` (control per period)."""
        self.keep(0, s)
        self.step_kept(timed)

    def step_kept(self, timed: dict | None = None) -> None:
        """The FDM period kept in log row ``self.k`` (:meth:`keep`) through every part (see :meth:`step`)."""
        k, t = self.k, self.times
        j0 = self.j
        w0, k0, c0 = t["washout"], t["kinematics"], t["controller+plant"]
        if self.kc == k:
            self._cue_row(k)
        self._control_row(k)
        if timed is not None:
            timed["washout"][k] = t["washout"] - w0
            timed["kinematics"][k] = t["kinematics"] - k0
            timed["control_period"][k] = (t["controller+plant"] - c0) / max(self.j - j0, 1)

    def _cue_row(self, k: int) -> None:
        """Washout, effects and clamp of log row ``k`` through each part's ``step`` (timed)."""
        lg = self.log
        clock = time.perf_counter
        c1 = clock()
        if lg.forecasts and self._takes_forecast:
            fc = lg.forecasts.get(k)
            if fc is not None:
                self.washout.take_forecast(fc)
        pose = self.washout.step(lg.f[k], lg.w[k])
        if self.elog is not None:
            pose = add_effect(pose, self.elog.run(k, 1)[0], self._req)
        c2 = clock()
        cr = self.clamp.step(pose)
        c3 = clock()
        c = lg.cols
        c["pose_req"][k] = pose
        c["pose_cmd"][k] = cr.pose_offset
        c["leg_target"][k] = cr.lengths_m
        self.limits.append("|".join(cr.limits))
        self.kc = k + 1
        self.times["washout"] += c2 - c1
        self.times["kinematics"] += c3 - c2

    def _control_row(self, k: int) -> None:
        """The control periods of the cued log row ``k`` (:meth:`_control`) and the row's logs (timed)."""
        lg, lp = self.log, self.loop
        c0 = time.perf_counter()
        c = lg.cols
        self._control(k, c["leg_target"][k], c["pose_cmd"][k], float(lg.t[k]))
        self.times["controller+plant"] += time.perf_counter() - c0
        c["leg_meas"][k] = lp.measured_lengths_m
        c["leg_true"][k] = lp.plant.leg_lengths_m
        c["u"][k] = lp.u
        self.k = k + 1

    def run(self, m: int) -> None:
        """The ``m`` FDM periods kept in log rows ``self.k`` on (:meth:`keep`): :meth:`cue`, then
        :meth:`control`."""
        self.cue(self.k + m - self.kc)
        self.control(m)

    @property
    def cue_compiled(self) -> bool:
        """Does :meth:`cue` take whole chunks as one compiled call (a compiled washout, fused)?"""
        return self.fused and hasattr(self.washout, "kernel_io")

    def cue(self, m: int) -> None:
        """The cue (washout, effects, clamp) of the ``m`` FDM periods kept from log row ``self.kc``
        on: one compiled call where the washout has a kernel, else per period. It does not depend
        on the platform, so it may run ahead of :meth:`control` (in another thread: the rows it
        writes are not the ones the control reads)."""
        if m <= 0:
            return
        if not self.cue_compiled:
            for k in range(self.kc, self.kc + m):
                self._cue_row(k)
            return
        from motioncue.flight._fused import CueLogs, cue_chunk

        lg, k = self.log, self.kc
        c0 = time.perf_counter()
        c = lg.cols
        eff = np.zeros((1, 6)) if self.elog is None else self.elog.run(k, m)
        self.bad_inputs += cue_chunk(m, k, lg.f[k:k + m], lg.w[k:k + m], self.washout.kernel_io(),
                                     self.clamp.kernel_state(), CueLogs(c["pose_req"], c["pose_cmd"], c["leg_target"],
                                                                        lg.bits), eff, self.elog is not None, self._req)
        self.clamp.count_bits(lg.bits[k:k + m])
        names = {int(b): "|".join(self.clamp.limit_names(int(b))) for b in np.unique(lg.bits[k:k + m])}
        self.limits.extend(names[b] for b in lg.bits[k:k + m].tolist())
        self.kc = k + m
        self.times[CUE_TIME_KEY] += time.perf_counter() - c0

    def control(self, m: int) -> None:
        """The control periods of the ``m`` cued FDM periods from log row ``self.k`` on: one compiled
        call while the policy follows the targets and the loop is compiled, else per period."""
        k0, end = self.k, self.k + m
        if end > self.kc:
            raise ValueError(f"control of rows {k0}..{end - 1}, but only rows up to {self.kc - 1} are cued")
        longest = self._longest_from(k0, end)
        while self.k < end and not self._compilable(int(longest[self.k - k0])):
            self._control_row(self.k)
        if self.k < end and not (self.fused and self.loop.fusable):
            while self.k < end:
                self._control_row(self.k)
        if self.k < end:
            self._control_compiled(end - self.k)

    def _longest_from(self, k: int, end: int) -> np.ndarray:
        """For each row i of k .. end - 1: the most control periods one FDM period of rows i .. end - 1 covers."""
        n = np.diff(periods_through(self.log.t[k:end], self.dt_s, self.T), prepend=self.j)
        return np.maximum.accumulate(n[::-1])[::-1]

    def _control_compiled(self, m: int) -> None:
        from motioncue.flight._fused import ControlLogs, control_chunk

        lg, k = self.log, self.k
        c0 = time.perf_counter()
        c = lg.cols
        c_end = periods_through(lg.t[k:k + m], self.dt_s, self.T)
        j0 = self.j
        self.j, sat = control_chunk(m, k, j0, lg.m, c_end, c["leg_target"], self.loop.fused_args(),
                                    ControlLogs(c["leg_meas"], c["leg_true"], c["u"], lg.r, lg.u, lg.l_true),
                                    self._target_dev)
        self.loop.after_fused(self.j - j0, sat)
        self.k = k + m
        if self.j > j0:
            self._followed(c["pose_cmd"][k + m - 1].copy(), c["leg_target"][k + m - 1].copy(),
                           (int(c_end[m - 2]) if m > 1 else j0) * self.T, c["leg_meas"][k:k + m], k)
        self.times[FUSED_TIME_KEY] += time.perf_counter() - c0

    def stage_times(self) -> dict:
        """Seconds spent in each part (per-stage runs), or in the chain as a whole (runs with
        compiled stretches: the parts cannot be told apart there)."""
        if not self.fused:
            return {k: self.times[k] for k in STEP_TIME_KEYS[1:]}
        return {FUSED_TIME_KEY: sum(self.times.values())}

    def result(self, scenario, stage_time_s: dict) -> FlightResult:
        """The logs so far as a :class:`FlightResult` (views of the chain's buffers)."""
        k, j, lg = self.k, self.j, self.log
        c = lg.cols
        return FlightResult(scenario=scenario, dt_fdm=self.dt_s, T_ctrl=self.T, t=lg.t[:k], pose_cmd=c["pose_cmd"][:k],
                            pose_req=c["pose_req"][:k], leg_target=c["leg_target"][:k], leg_meas=c["leg_meas"][:k],
                            leg_true=c["leg_true"][:k], u_fdm=c["u"][:k], f_body=lg.f[:k], w_body=lg.w[:k],
                            on_ground=lg.on_ground[:k], clamp_limits=self.limits, r_ctrl=lg.r[:j],
                            leg_true_ctrl=lg.l_true[:j], u_ctrl=lg.u[:j], clamp_counts=dict(self.clamp.counts),
                            wall_time_s=0.0, stage_time_s=stage_time_s,
                            leg_meas_ctrl=None if lg.l_meas is None else lg.l_meas[:j],
                            lost_ctrl=lg.lost[:j].copy() if lg.lost[:j].any() else None,
                            effects=None if self.elog is None else self.elog.result(k))

    def finish(self) -> None:
        """Counts the compiled chunks kept to the parts that count them (the washout's non-finite inputs)."""
        if hasattr(self.washout, "nonfinite_inputs"):
            self.washout.nonfinite_inputs += self.bad_inputs
        self.bad_inputs = 0
