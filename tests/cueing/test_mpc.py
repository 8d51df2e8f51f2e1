"""The model-predictive washout (cueing/washout/mpc/): signs, limits, causality, fallback, config errors."""

import numpy as np
import pytest
import scipy.sparse as sp

from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.cueing.washout.mpc import NP, leg_jacobian
from motioncue.errors import ConfigError

from _support.mpc import DT, FREE, G, MPC_YAML, cfg


@pytest.fixture(scope="module")
def mpc_cfg():
    return cfg(**FREE)


def run(wo, f_body, w_body):
    out = np.empty((len(f_body), 6))
    for k in range(len(f_body)):
        out[k] = wo.step(f_body[k], w_body[k])
    return out


def at_rest(n):
    f = np.tile([0.0, 0.0, -G], (n, 1))
    return f, np.zeros((n, 3))


class _Info:
    """What the washout reads of an OSQP result's ``info`` (times in s)."""

    def __init__(self, status, prim_res=1e-5, update_s=0.0, solve_s=0.001, polish_s=0.0):
        self.status_val, self.prim_res = status, prim_res
        self.update_time, self.solve_time, self.polish_time = update_s, solve_s, polish_s


class _Result:
    def __init__(self, x, info):
        self.x, self.info = x, info


def test_at_rest_the_platform_stays_at_neutral(platform, mpc_cfg):
    wo = make_washout(mpc_cfg, DT, platform)
    out = run(wo, *at_rest(240))
    assert np.max(np.abs(out)) < 1e-6
    assert wo.failures == 0


def cabin_specific_force(platform, poses):
    """Independent oracle: the cabin's specific-force deviation at the pilot's head from the pose samples."""
    from motioncue.cueing.perception import load_perception, simulator_motion

    pc = load_perception()
    df, w = simulator_motion(platform.neutral_abs + poses, DT, np.asarray(pc.head_position_m), G)
    return df, w


def test_forward_acceleration_is_felt_forward_through_tilt_coordination(platform, mpc_cfg):
    """A sustained forward specific force (aircraft accelerating) is cued with its sign: the cabin's
    specific force at the head is forward, supplied by a nose-up tilt (negative pitch in the platform
    frame: f_x = -g sin(pitch)) at a rate below the rotation threshold."""
    # a sustained force is what the hold predictor models (the shipped decay predictor expects it to
    # fade within a second and invests less in it)
    wo = make_washout(load_washout_config(MPC_YAML, overrides=["predictor.kind=hold"]), DT, platform)
    n = 600
    f, w = at_rest(n)
    f[:, 0] = 1.5                       # body x forward, m/s^2
    out = run(wo, f, w)
    from motioncue.cueing.perception import load_perception, perceive

    pc = load_perception()
    df, wc = cabin_specific_force(platform, out)
    df[[0, -1]] = df[[1, -2]]                           # the end samples of the central differences
    wc[[0, -1]] = wc[[1, -2]]
    pf_sim, pw_sim = perceive(pc, df, wc, DT)
    pf_ac, _ = perceive(pc, np.tile([1.5, 0.0, 0.0], (n, 1)), np.zeros((n, 3)), DT)
    thr = pc.threshold_specific_force_mps2.x
    assert np.mean(pf_sim[-120:, 0]) > 0.4 * np.mean(pf_ac[-120:, 0])   # felt forward, a good part of it
    assert np.min(pf_sim[:, 0]) > -thr                  # never a perceived false cue backwards
    assert out[-1, 4] < -np.deg2rad(2.0)                # tilted nose-up
    # the tilt's rotation stays (nearly) below the pitch-rate threshold, as perceived
    assert np.max(np.abs(pw_sim[:, 1])) < 1.5 * np.deg2rad(pc.threshold_rate_deg_s.pitch)


def test_roll_rate_is_cued_with_its_sign_and_lateral_force_by_roll_tilt(platform, mpc_cfg):
    wo = make_washout(mpc_cfg, DT, platform)
    n = 240
    f, w = at_rest(n)
    w[:, 0] = np.deg2rad(10.0)           # body roll rate (right wing down): platform roll rate +10 deg/s
    out = run(wo, f, w)
    assert np.max(np.diff(out[:60, 3])) > 0.0       # roll angle grows positively at onset
    wo.reset()
    f, w = at_rest(600)
    f[:, 1] = 1.0                        # body y right: platform y left is -1 m/s^2
    out = run(wo, f, w)
    assert out[-1, 3] < 0.0              # f_y = g sin(roll) < 0 needs negative roll


def test_the_output_up_to_t_does_not_depend_on_the_input_after_t(platform, mpc_cfg):
    rng = np.random.default_rng(3)
    n = 300
    f = np.column_stack([rng.normal(0, 1, n), rng.normal(0, 1, n), -G + rng.normal(0, 1, n)])
    w = rng.normal(0, 0.1, (n, 3))
    a = run(make_washout(mpc_cfg, DT, platform), f, w)
    b = run(make_washout(mpc_cfg, DT, platform), f[:200], w[:200])
    f2, w2 = f.copy(), w.copy()
    f2[200:] = -f2[200:]
    c = run(make_washout(mpc_cfg, DT, platform), f2, w2)
    np.testing.assert_array_equal(a[:200], b)
    np.testing.assert_array_equal(a[:200], c[:200])


def test_hostile_input_stays_inside_the_excursion_and_the_platforms_limits(platform, mpc_cfg):
    wo = make_washout(mpc_cfg, DT, platform)
    n = 900
    t = np.arange(n) * DT
    f = np.column_stack([20 * np.sign(np.sin(0.7 * t)), 15 * np.sin(2.1 * t), -G + 30 * np.sin(1.3 * t)])
    w = np.column_stack([2.0 * np.sign(np.sin(0.5 * t)), 1.5 * np.sin(1.7 * t), 1.0 * np.sin(0.9 * t)])
    f[100] = np.nan
    out = run(wo, f, w)
    assert np.all(np.isfinite(out)) and wo.nonfinite_inputs == 1
    assert np.all(np.abs(out) <= wo.p_max * (1 + 1e-3) + 1e-6)
    # legs: the numpy oracle of the platform's static limits (the clamp downstream guarantees them
    # anyway; the MPC's own plan keeps the stroke with at most the solver's tolerance)
    checks = platform.check(platform.neutral_abs + out, with_margin=False)
    assert not checks["stroke"].any()


def test_a_failed_solve_brakes_to_neutral_and_is_counted(platform, mpc_cfg, monkeypatch):
    wo = make_washout(mpc_cfg, DT, platform)
    n = 600
    f, w = at_rest(n)
    f[:, 0] = 2.0
    run(wo, f[:120], w[:120])
    displaced = np.abs(wo.pose).max()
    f0 = wo.failures                     # an unfinished solve now and then is allowed (and braked)
    p0 = wo.projections
    assert displaced > 1e-4 and f0 <= 1

    failed = _Result(None, _Info(-2))      # an unknown status, no solution
    monkeypatch.setattr(wo.solver.osqp, "solve", lambda raise_error=False: failed)
    out = run(wo, f[120:], w[120:])
    assert wo.failures - f0 == 480 // wo.solve_every and wo.fallback
    assert np.all(np.isfinite(out))
    assert np.abs(out[-1]).max() < 0.1 * displaced        # faded to neutral (bandwidth 1.5 rad/s, 4 s)
    # within the acceleration limits, bar the samples where the excursion projection acted (the brake
    # itself does not know the excursion bound: a projected sample and its neighbour)
    over = np.abs(np.diff(out[:, :NP], n=2, axis=0)) > wo.a_max * DT ** 2 * 1.0001 + 1e-12
    assert over.any(axis=1).sum() <= 2 * (wo.projections - p0)


def test_in_real_time_a_solve_stops_at_its_budget_and_falls_back_counted(platform):
    c = cfg(**{"solver.time_budget_s": 1e-9})
    wo = make_washout(c, DT, platform, realtime=True)
    assert wo.solver.osqp.settings.time_limit == 1e-9     # OSQP itself stops there
    f, w = at_rest(60)
    f[:, 0] = 1.0
    out = run(wo, f, w)
    # every solve is stopped at the budget before its constraints hold: braked, counted both ways
    assert wo.timeouts == wo.failures == wo.solves > 0 and wo.unfinished == 0
    assert np.max(np.abs(out)) == 0.0      # never left neutral: no plan was ever finished in time
    assert wo.solver_report().startswith(f"MPC: {wo.solves} solves, {wo.solves} braked for (of them {wo.solves} "
                                         f"stopped at the time budget), 0 unfinished applied")   # the stage logs it
    # offline the solves run to their end and late solutions are kept (deterministic results), and counted
    wo = make_washout(c, DT, platform)
    assert wo.solver.osqp.settings.time_limit >= 1e9       # OSQP's own default: no limit
    out = run(wo, f, w)
    assert wo.timeouts == 0 and wo.overruns == wo.solves > wo.failures and np.max(np.abs(out)) > 0.0


def test_the_default_budget_is_a_quarter_of_the_solve_period(platform, mpc_cfg):
    wo = make_washout(mpc_cfg, DT, platform, realtime=True)
    assert wo.T_solve == pytest.approx(1.0 / 40.0) and wo.budget_s == pytest.approx(0.25 / 40.0)
    c = cfg(**{**FREE, "solver.time_budget_s": 0.004})
    assert make_washout(c, DT, platform, realtime=True).budget_s == 0.004


def _fake_solve(monkeypatch, wo, info, extra_s: float, x):
    """OSQP's solve replaced: returns ``info`` after a wall time of OSQP's counted time plus ``extra_s``."""
    import time as _time

    def solve(raise_error=False):
        t_end = _time.perf_counter() + info.update_time + info.solve_time + extra_s
        while _time.perf_counter() < t_end:        # bounded: a few milliseconds
            pass
        return _Result(x, info)

    monkeypatch.setattr(wo.solver.osqp, "solve", solve)


def test_a_usable_solution_later_than_the_budget_is_applied_and_counted(platform, monkeypatch):
    """The solve has blocked the step already: braking would only discard the plan. A solved plan that came 3 ms
    after a 2 ms budget (its polishing, say, outside OSQP's limit) is applied, counted in ``overruns``, not
    ``failures``; the next solve's OSQP limit leaves room for that tail."""
    c = cfg(**{**FREE, "solver.time_budget_s": 0.002})
    wo = make_washout(c, DT, platform, realtime=True)
    f, w = at_rest(30)
    f[:, 0] = 1.0
    run(wo, f, w)
    f0, o0, t0 = wo.failures, wo.overruns, wo.timeouts
    x = np.zeros(wo.qp.P.shape[0])
    x[wo.qp.iu:wo.qp.iu + 6] = 0.01
    _fake_solve(monkeypatch, wo, _Info(1, solve_s=0.0005), 0.003, x)
    wo.solver.tail_s = 0.0
    assert wo._solve(wo._in.copy()) is True
    np.testing.assert_allclose(wo.u_now, 0.01)
    assert (wo.failures, wo.overruns, wo.timeouts) == (f0, o0 + 1, t0)
    # the tail (wall time beyond what OSQP's limit counts) is remembered, up to half the budget
    assert wo.solver.tail_s >= 0.003
    assert wo.solver.osqp_limit_s() == pytest.approx(0.001)
    wo.solver.tail_s = 0.0004
    assert wo.solver.osqp_limit_s() == pytest.approx(0.0016)
    wo.solver.solve(wo.qp, None, False)
    assert wo.solver.osqp.settings.time_limit == pytest.approx(0.0016)   # handed to OSQP before the solve


def test_a_plan_osqp_calls_solved_at_its_time_limit_counts_as_a_timeout(platform, monkeypatch):
    """At its time limit OSQP makes an approximate check and may report "solved inaccurate" (status 2): the
    solve was still stopped by the limit, so it is counted in ``timeouts`` (and applied: its status is usable)."""
    c = cfg(**{**FREE, "solver.time_budget_s": 0.002})
    wo = make_washout(c, DT, platform, realtime=True)
    f, w = at_rest(30)
    f[:, 0] = 1.0
    run(wo, f, w)
    wo.solver.tail_s = 0.0
    f0, t0 = wo.failures, wo.timeouts
    x = np.zeros(wo.qp.P.shape[0])
    _fake_solve(monkeypatch, wo, _Info(2, update_s=0.0005, solve_s=0.0016), 0.0, x)   # OSQP counted 2.1 ms
    assert wo._solve(wo._in.copy()) is True
    assert (wo.failures, wo.timeouts) == (f0, t0 + 1)
    _fake_solve(monkeypatch, wo, _Info(2, update_s=0.0002, solve_s=0.0005), 0.0, x)   # well inside: not a timeout
    assert wo._solve(wo._in.copy()) is True
    assert wo.timeouts == t0 + 1


def test_leg_jacobian_matches_an_independent_finite_difference(platform):
    p = np.array([0.005, -0.003, 0.02, 0.05, -0.04, 0.03])
    J = leg_jacobian(platform, p)
    h = 1e-5
    for j in range(6):
        d = np.zeros(6)
        d[j] = h
        Lp = platform.joints.lengths((platform.neutral_abs + p + d)[None])[0]
        Lm = platform.joints.lengths((platform.neutral_abs + p - d)[None])[0]
        np.testing.assert_allclose(J[:, j], (Lp - Lm) / (2 * h), rtol=1e-5, atol=1e-9)
    # heave lengthens every leg (legs point upwards from the base)
    assert np.all(J[:, 2] > 0)


def test_the_vestibular_realisation_equals_the_perception_transfer_functions():
    from scipy import signal

    from motioncue.cueing.perception import canal_tf, load_perception, otolith_tf
    from motioncue.cueing.washout.mpc import _vestibular

    pc = load_perception()
    A, B, C = _vestibular(pc)
    w = np.logspace(-2, 2, 40)
    tfs = [otolith_tf(pc.otolith)] * 3 + [canal_tf(pc.canal, a) for a in ("roll", "pitch", "yaw")]
    for k, tf in enumerate(tfs):
        _, h = signal.freqs(*tf, worN=w)
        got = np.array([C[k] @ np.linalg.solve(1j * wi * np.eye(A.shape[0]) - A, B[:, k]) for wi in w])
        np.testing.assert_allclose(got, h, rtol=1e-9)


@pytest.mark.parametrize("key, value, match", [
    ("horizon_s", -1.0, r"washout\.horizon_s: .*-1.*mpc\.yaml"),
    ("weights.perceived.rate_roll", -2.0, r"washout\.weights\.perceived\.rate_roll: .*mpc\.yaml"),
    ("predictor.kind", "oracle", r"washout\.predictor\.kind: .*oracle.*mpc\.yaml"),
    ("step_s", 5.0, r"step_s must be < horizon_s"),
])
def test_a_bad_mpc_yaml_names_the_key_and_file(key, value, match):
    with pytest.raises(ConfigError, match=match):
        cfg(**{key: value})


def test_mpc_without_a_platform_is_refused(mpc_cfg):
    with pytest.raises(ConfigError, match="mpc needs the platform"):
        make_washout(mpc_cfg, DT)


def test_a_sustained_roll_is_not_followed_into_a_false_lateral_force(platform, mpc_cfg):
    """The tilt-rate rows bound the platform's rate to the band between rest and the aircraft's own
    rate (widened by the tilt rate), not to the aircraft's rate itself: rolling into a 20 deg bank
    (10 deg/s for 2 s, coordinated: no lateral force) is cued at the onset, and the platform does not
    follow it to a bank whose gravity component would be a false sway cue."""
    wo = make_washout(mpc_cfg, DT, platform)
    f, w = at_rest(480)
    w[:240, 0] = np.deg2rad(10.0)
    out = run(wo, f, w)
    assert np.max(np.diff(out[:60, 3])) > 0.0                  # the onset is cued with its sign
    assert np.max(np.abs(out[:, 3])) < np.deg2rad(10.0)        # well short of the aircraft's 20 deg


@pytest.mark.parametrize("axis, tilt", [(0, 4), (1, 3)], ids=["surge-pitch", "sway-roll"])
def test_a_sustained_force_tilts_no_faster_than_the_tilt_rate_limit(platform, mpc_cfg, axis, tilt):
    """A sustained 3 m/s^2 surge (sway) is cued by a pitch (roll) tilt at ``limits.tilt_rate_deg_s``:
    the tilt-rate rows hold roll and pitch (issue 24: rows seeded on roll and yaw let a surge pitch the
    paper rig at 3.3 deg/s within 2.2 s against its 1 deg/s limit, and no test looked).

    The oracle is the plan itself: finite differences of the output angles (deg/s). The aircraft does not
    rotate, so the band is [-limit, +limit] on both tilt axes. The QP meets its rows to OSQP's tolerance
    (shipped eps 1e-3, 200 iterations): peaks of 1.30 (surge) and 1.22 (sway) deg/s, 1.0001 with eps
    1e-6 (too slow for the suite); the tilting rides the limit (median 1.00 deg/s)."""
    wo = make_washout(mpc_cfg, DT, platform)
    f, w = at_rest(270)
    f[60:, axis] = 3.0                                  # body x forward / y right, m/s^2
    out = run(wo, f, w)
    assert wo.projections == 0                          # the rows alone, not the excursion safety net
    limit = mpc_cfg.limits.tilt_rate_deg_s
    rate = np.rad2deg(np.abs(np.diff(out[:, 3:5], axis=0)) / DT)     # roll, pitch rate (deg/s)
    peak, median = rate.max(axis=0), np.median(rate[-120:], axis=0)      # median: the last second
    for i, name in enumerate(("roll", "pitch")):
        assert peak[i] < 1.5 * limit, f"{name} tilts at {peak[i]:.2f} deg/s, limit {limit}"
        assert median[i] < 1.05 * limit, f"{name} tilts at a median {median[i]:.2f} deg/s, limit {limit}"
    assert median[tilt - 3] > 0.9 * limit               # it does tilt, at the limit
    assert out[-1, tilt] < -np.deg2rad(1.5)             # nose-up (pitch < 0) / roll < 0 (platform y left)


TRACK = {"specific_force_x": 0.5, "specific_force_y": 3.0, "specific_force_z": 0.2, "rate_roll": 1.0,
         "rate_pitch": 0.7, "rate_yaw": 3.0}


@pytest.mark.parametrize("overrides", [
    {"predictor.kind": "split"},
    {"predictor.kind": "split", "weights.adaptive.enabled": True},
    {"predictor.kind": "split", "predictor.lead_s": 0.03, "weights.tracking": TRACK},
])
def test_split_predictor_and_adaptive_weights_stay_causal(platform, overrides):
    rng = np.random.default_rng(5)
    n = 300
    f = np.column_stack([rng.normal(0, 1, n), rng.normal(0, 1, n), -G + rng.normal(0, 1, n)])
    w = rng.normal(0, 0.1, (n, 3))
    c = cfg(**{**overrides, "solver.relinearize_s": 0.05})      # several weight updates within the test
    a = run(make_washout(c, DT, platform), f, w)
    f2, w2 = f.copy(), w.copy()
    f2[200:] = -f2[200:]
    w2[200:] = 0.0
    b = run(make_washout(c, DT, platform), f2, w2)
    np.testing.assert_array_equal(a[:200], b[:200])


def test_the_split_predictor_holds_a_sustained_input_and_lets_a_new_one_decay(platform):
    """Closed form: after a constant input much longer than the low-pass, the held part is the input
    (the hold predictor's forecast); right after a step, the held part is near zero (decay's)."""
    c = cfg(**{"predictor.kind": "split", "predictor.lowpass_time_s": 0.5, "predictor.decay_time_s": 0.3,
               "predictor.lead_s": 0.0})
    wo = make_washout(c, DT, platform)
    f, w = at_rest(1)
    f[0, 0] = 1.0
    wo.step(f[0], w[0])
    lp = 1.0 - np.exp(-DT / 0.5)
    np.testing.assert_allclose(wo._u_lp[0], lp, rtol=1e-12)          # one FDM period of the low-pass
    for _ in range(int(10 / DT)):
        wo.step(f[0], w[0])
    np.testing.assert_allclose(wo._u_lp[0], 1.0, atol=1e-6)            # 20 time constants: all of it held
    wo._u_lp[3] = 0.0                                                   # the rate's slow part: none yet
    _, rates = wo._predict_aircraft(np.array([1.0, 0, 0, 0.2, 0, 0]))
    t_end = np.cumsum(wo.dts)
    np.testing.assert_allclose(rates[:, 0], 0.2 * np.exp(-t_end / 0.3), rtol=1e-12)


def test_adaptive_weights_follow_the_aircrafts_past_cue_per_channel(platform):
    """At rest every factor is 1 (the configured weights); after a sustained surge cue the surge
    weight falls and the quiet channels' rise (mean_c(m) / m_c with m_c = max(r_c, floor)^2), and the
    QP's cost matrix keeps its sparsity (OSQP's P updated in place)."""
    # (factors up to 179 here: OSQP needs more than the shipped 200 iterations after such a jump)
    c = cfg(**{"weights.adaptive.enabled": True, "weights.adaptive.time_constant_s": 2.0, "solver.max_iter": 1000})
    wo = make_washout(c, DT, platform)
    run(wo, *at_rest(60))
    np.testing.assert_allclose(wo.weight_factors, 1.0)
    f, w = at_rest(600)
    f[:, 0] = 2.0
    run(wo, f, w)
    r = np.maximum(np.sqrt(wo._ms) / wo.thr, c.weights.adaptive.floor) ** 2
    assert r[0] > r[1:].max()
    assert wo.weight_factors[0] < 1.0 < wo.weight_factors[1]
    np.testing.assert_allclose(np.diag(wo.Wy), np.diag(wo.Wy0) * wo.weight_factors)   # the factors in use
    assert wo.failures <= 0.02 * wo.solves


def test_the_terminal_position_weight_enters_the_last_horizon_step_only(platform):
    c = cfg(**{"weights.terminal_position": {"x": 500.0, "y": 0.0, "z": 0.0, "roll": 0.0, "pitch": 0.0,
                                             "yaw": 0.0}})
    wo = make_washout(c, DT, platform)
    base = make_washout(cfg(), DT, platform)
    d = (wo.qp.P - base.qp.P).tocoo()
    nz = np.abs(d.data) > 0
    assert set(zip(d.row[nz], d.col[nz])) == {(wo.qp.ix(wo.N - 1), wo.qp.ix(wo.N - 1))}
    np.testing.assert_allclose(d.data[nz], 2 * 500.0)


def test_a_bad_adaptive_weight_key_names_the_key_and_file():
    with pytest.raises(ConfigError, match=r"washout\.weights\.adaptive\.floor: .*mpc\.yaml"):
        cfg(**{"weights.adaptive.floor": 0.0})


def test_the_plan_keeps_the_hold_voltage_budget_without_projections(platform):
    """The hold-voltage limit (|G (L - L_neutral)| per motor, linear in the leg lengths) is a QP row:
    a sustained push the excursion alone would allow past that budget is planned inside it, instead of
    being projected back with every rate zeroed (what the plan did before the rows existed)."""
    c = cfg(**{**FREE, "limits.hold_voltage_fraction": 0.9})
    wo = make_washout(c, DT, platform)
    n = 720
    f, w = at_rest(n)
    f[:, 0] = 4.0
    f[:, 1] = -3.0
    w[:, 2] = np.deg2rad(20.0)
    out = run(wo, f, w)
    hv = platform.hold_voltages(platform.neutral_abs + out)
    # the linearisation about a pose up to 0.25 s old: within the budget, bar the linearisation error
    assert hv.max() <= 0.9 * platform.hold_voltage_limit_v * 1.05
    assert hv.max() > 0.5 * platform.hold_voltage_limit_v     # and the budget was worth using
    assert wo.projections <= 0.01 * n and wo.failures <= 0.02 * wo.solves


def test_the_tracking_cost_is_the_cabins_own_force_and_rate_error(platform):
    """Independent assembly: the QP objective's tracking part (with tracking minus without, the same
    targets) equals sum_k |F_x x_k + F_u u_k - f_ac,k|^2_Wt minus its constant, for any plan z."""
    from motioncue.cueing.washout.mpc import NU, NX

    c_on = cfg(**{"weights.tracking": TRACK})
    on, off = make_washout(c_on, DT, platform), make_washout(cfg(), DT, platform)
    rng = np.random.default_rng(2)
    f = np.array([1.0, -0.5, -G + 0.8])
    wb = np.array([0.05, -0.02, 0.1])
    x0 = rng.normal(0, 0.01, NX)               # any current state (x_0 enters the step-0 cross term)
    for wo in (on, off):
        for _ in range(5):
            wo.step(f, wb)
        wo.x[:] = x0
        wo.u_now[:] = 0.0                          # the smoothness term's previous input, the same too
        captured = {}

        def grab(raise_error=False, wo=wo, captured=captured):
            captured["q"] = wo.qp.q.copy()
            return _Result(None, _Info(-2))
        wo.solver.osqp.solve = grab
        wo._solve(wo._in.copy())
        wo.captured = captured
    z = rng.normal(0, 0.1, on.qp.P.shape[0])
    def obj(wo):
        P = wo.qp.P + sp.triu(wo.qp.P, 1).T                 # the full symmetric matrix
        return 0.5 * z @ P @ z + wo.captured["q"] @ z
    np.testing.assert_allclose(on.x, off.x)
    N = on.N
    Wt = on.qp.Wt
    tgt = on._raw_targets
    total = 0.0
    const = 0.0
    for k in range(N):
        xk = on.x if k == 0 else z[on.qp.ix(k - 1):on.qp.ix(k - 1) + NX]
        uk = z[on.qp.iu + k * NU:on.qp.iu + (k + 1) * NU]
        e = on.model.Fx @ xk + on.model.Fu @ uk - tgt[k]
        total += e @ Wt @ e
        e0 = (on.model.Fx @ on.x - tgt[0]) if k == 0 else -tgt[k]
        const += e0 @ Wt @ e0
    np.testing.assert_allclose(obj(on) - obj(off), total - const, rtol=1e-9, atol=1e-9)


def test_the_gravity_residual_is_what_the_linear_model_leaves_out(platform):
    """Closed form at a nose-up tilt theta (pitch -theta): the cabin's gravity deviation is
    [g sin theta, 0, -g (1 - cos theta)], the linear model's [g theta, 0, 0]; the plan stays causal."""
    wo = make_washout(cfg(gravity_exact=True), DT, platform)
    np.testing.assert_allclose(wo.model.gravity_residual(np.zeros(6)), 0.0, atol=1e-12)
    th = np.deg2rad(10.0)
    r = wo.model.gravity_residual(np.array([0.0, 0.0, 0.0, 0.0, -th, np.deg2rad(30.0)]))
    np.testing.assert_allclose(r, [G * np.sin(th) - G * th, 0.0, -G * (1 - np.cos(th))], atol=1e-12)
    f, w = at_rest(360)
    f[:, 0] = 1.5
    out = run(wo, f, w)
    assert out[-1, 4] < 0 and wo.failures == 0          # still tilts nose-up for a forward force


@pytest.mark.parametrize("status, prim_res, applied", [(7, 1e-5, True), (7, 0.5, False), (8, 1e-5, True),
                                                       (8, 0.5, False)])
def test_an_unfinished_but_feasible_solve_is_applied_and_counted(platform, monkeypatch, status, prim_res, applied):
    """accept_feasible: a solve stopped at max_iter (OSQP status 7) or, in real time, at its time budget
    (status 8: also over the budget, by design, and still applied) whose constraints hold (primal
    residual within eps_abs) is applied and counted in ``unfinished``; one that violates them is a
    failure (the brake)."""
    c = cfg(**{**FREE, "solver.accept_feasible": True, **({"solver.time_budget_s": 1e-9} if status == 8 else {})})
    wo = make_washout(c, DT, platform, realtime=status == 8)
    f, w = at_rest(30)
    f[:, 0] = 1.0
    run(wo, f, w)
    f0, u0 = wo.failures, wo.unfinished
    x = np.zeros(wo.qp.P.shape[0])
    x[wo.qp.iu:wo.qp.iu + 6] = 0.01               # a recognisable first input

    t0 = wo.timeouts
    stopped = _Result(x, _Info(status, prim_res))   # OSQP_MAX_ITER_REACHED / OSQP_TIME_LIMIT_REACHED
    monkeypatch.setattr(wo.solver.osqp, "solve", lambda raise_error=False: stopped)
    assert wo._solve(wo._in.copy()) is applied
    assert wo.timeouts == t0 + (status == 8)
    if applied:
        assert wo.unfinished == u0 + 1 and wo.failures == f0
        np.testing.assert_allclose(wo.u_now, 0.01)
    else:
        assert wo.failures == f0 + 1 and wo.unfinished == u0
