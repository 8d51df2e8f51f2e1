"""The synchronised jerk-limited shaper (issue 12.2, issue 18.1): straight, on time, inside every limit."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncue.control.loop import ControlLoop, make_shaper
from motioncue.control.shaping import stop_distance, stop_speed
from motioncue.flight.paper import EXPERIMENTS
from motioncue.stewart.workspace import WorkspaceClamp
from _support.reference import make_loop

T = 1e-3


@settings(max_examples=200, deadline=None)
@given(d=st.floats(1e-9, 0.5), a=st.floats(1e-3, 2.0))
def test_stop_speed_is_the_inverse_of_the_discrete_stop_distance(d, a):
    s = stop_speed(d, a, T)
    assert math.isclose(stop_distance(s, a, T), d, rel_tol=1e-9, abs_tol=1e-15)
    # simulate: braking by a T per period from s covers exactly d, landing on the target
    x, v = 0.0, s
    for _ in range(200000):
        x += v * T
        if x >= d * (1 - 1e-9) or v <= 0:
            break
        nxt = stop_speed(d - x, a, T)
        assert nxt >= v - a * T * (1 + 1e-6) - 1e-12      # never needs more than a to stop in time (up to rounding of x)
        v = min(nxt, v)
    assert math.isclose(x, d, rel_tol=1e-9, abs_tol=1e-15)


def _run(platform, dsg, L0, target, seconds, compiled=True):
    """Shaped references of the real loop (saturated-mode ControlLoop) at every period."""
    loop = make_loop(dsg, platform, sensor_noise_m=0.0, compiled=compiled)
    loop.reset(L0)
    n = int(seconds / dsg.T)
    R, Rd, Rdd = (np.empty((n, 6)) for _ in range(3))
    for k in range(n):
        loop.step(target)
        sh = loop.shaper
        R[k], Rd[k], Rdd[k] = loop.r + loop.neutral, sh.rd, sh.rdd
    return R, Rd, Rdd


def _check_move(platform, dsg, L0, Lt, R, Rd, Rdd):
    """Every property a move from rest must have; returns the finishing period.

    The relative tolerances have a floor at the float resolution of a leg length (`res`, a few ulp
    of ~0.9 m, 4.4e-16 m): a move of a few tenths of a micrometre cannot be resolved to 1e-9 of
    itself beside the length it is added to. The floor matters only for sub-micrometre moves.
    """
    Ln = platform.neutral_lengths_m
    move = Lt - L0
    D = float(np.abs(move).max())
    res = 4 * float(np.spacing(np.abs(Lt).max()))
    if D < 1e-12:
        assert np.abs(R - L0).max() <= 1e-12            # nothing to do: it stays put
        return 0
    # stays on the straight segment from L0 to Lt (1 % of the move is the contract; it is far better)
    s = (R - L0) @ move / (move @ move)
    off_line = np.abs(R - L0 - np.outer(s, move)).max()
    assert off_line <= 1e-9 * D + 1e-12
    assert off_line <= 0.01 * D
    # never overshoots: the progress along the line is monotone and never passes 1
    assert np.all(s <= 1.0 + 1e-12 + res / D) and np.all(np.diff(s) >= -1e-12 - res / D)
    # never exceeds the hold guard (nor the stroke)
    hold = np.abs((R - Ln) @ platform.hold_gain.T).max(axis=1)
    assert hold.max() <= platform.hold_voltage_limit_v + 1e-9
    lo, hi = platform.stroke_bounds(with_margin=True)
    assert R.min() >= lo - 1e-12 and R.max() <= hi + 1e-12
    # speed, acceleration, the acceleration's voltage, and the jerk
    assert np.abs(Rd).max() <= platform.leg_max_speed_mps * (1 + 1e-9)
    assert np.abs(Rdd).max() <= platform.leg_max_accel_mps2 * (1 + 1e-9)
    assert np.abs(Rdd @ platform.accel_voltage_map.T).max() <= platform.accel_voltage_v * (1 + 1e-9)
    N = int(round(dsg.config.reference_shaping.jerk_time_s / dsg.T))
    dV = np.abs(np.diff(Rdd, axis=0) @ platform.accel_voltage_map.T).max()
    assert dV <= 2 * platform.accel_voltage_v / N * (1 + 1e-9)
    # all legs finish together: each leg's remaining fraction falls below 1e-9 in the same period
    if D > 0:
        near = np.abs(R - Lt) <= np.maximum(1e-9 * np.abs(move), res)
        assert near[-1].all(), "a leg never reached its target"
        done = [int(np.argmax(near[:, i])) for i in range(6) if abs(move[i]) > 1e-6 * D]
        assert max(done) - min(done) <= 1, done
        assert np.abs(R[-1] - Lt).max() <= 1e-12 + 1e-12 * D
        return max(done)
    return 0


@pytest.mark.parametrize("exp,start", [(e, s) for e in EXPERIMENTS for s in ("parked", "neutral")
                                       if not (e.name == "exp1_heave" and s == "neutral")],
                         ids=lambda x: getattr(x, "name", x))
def test_paper_experiments_shaped_references(dsg, platform, exp, start):
    """Saturated mode's references: straight, no overshoot (was 9.26 mm in experiment 2), hold <= 6 V (was 6.13 V)."""
    clamp = WorkspaceClamp(platform, dsg.T)
    off, _, _ = clamp.clamp_static(np.asarray(exp.pose_abs) - platform.neutral_abs)
    Lt = platform.joints.lengths((platform.neutral_abs + off)[None])[0]
    L0 = platform.parked_lengths_m if start == "parked" else platform.neutral_lengths_m
    R, Rd, Rdd = _run(platform, dsg, L0, Lt, 6.0)
    _check_move(platform, dsg, L0, Lt, R, Rd, Rdd)


def _safe_point(platform, x):
    sh = make_shaper(platform, T, platform.neutral_lengths_m)
    return sh.project(np.asarray(x, float), np.empty(6)).copy()


def _random_move(platform, dsg, start, goal, pattern):
    g = np.array(goal)
    if pattern == "heave":
        g = np.full(6, g[0])
    elif pattern == "one_leg":
        g = np.eye(6)[int(abs(g[1]) * 59.9)] * g[0]
    elif pattern == "small":
        g = g * 1e-2
    Ln = platform.neutral_lengths_m
    p0 = _safe_point(platform, start)
    pt = _safe_point(platform, g)
    sh = make_shaper(platform, T, Ln)
    sh.reset(p0)
    e = pt - p0
    D = float(np.abs(e).max())
    a = sh.accel_along(e) if D > 0 else 1.0
    # the time it can take: at worst an accel-limited move at a plus the jerk filter
    n = int((2 * math.sqrt(D / a) + D / sh.vmax + 0.2) / T) + 2 * sh.n_jerk
    R, Rd, Rdd = (np.empty((n, 6)) for _ in range(3))
    for k in range(n):
        R[k] = sh.step(pt) + Ln
        Rd[k], Rdd[k] = sh.rd, sh.rdd
    return _check_move(platform, dsg, p0 + Ln, pt + Ln, R, Rd, Rdd)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(start=st.lists(st.floats(-0.1, 0.1), min_size=6, max_size=6),
       goal=st.lists(st.floats(-0.1, 0.1), min_size=6, max_size=6),
       pattern=st.sampled_from(["any", "heave", "one_leg", "small"]))
def test_random_moves(dsg, platform, start, goal, pattern):
    _random_move(platform, dsg, start, goal, pattern)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_move_of_a_few_ulps_finishes_every_leg_together(dsg, platform, sign):
    """Hypothesis's falsifying move (CI, d11729e): one leg 6e-8 m away, beside 0.9 m lengths."""
    start = [0.0625, 0.0, sign * 5.960464477539063e-08, 0.09375, 0.03125, 0.0]
    goal = [0.0625, 0.0, 0.0, 0.09375, 0.03125, 0.0]
    assert _random_move(platform, dsg, start, goal, "any") > 0


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(goal=st.lists(st.floats(-0.12, 0.12), min_size=6, max_size=6), scale=st.sampled_from([1e-2, 0.1, 1.0]))
def test_moves_are_near_time_optimal_against_ruckig(platform, goal, scale):
    """ruckig's time-optimal phase-synchronised move under the same per-leg limits is a lower bound
    (the shaper honours its limits), and we take at most half the jerk filter's window longer
    (the filter's cost: 25 ms with the defaults, whatever the move).

    Per leg i, the limits of the straight move e: speed vmax |e_i| / |e|_inf, acceleration
    a(e) |e_i| / |e|_inf, jerk 2 a(e) / (N T) |e_i| / |e|_inf (the jerk filter's bound).
    """
    import ruckig

    Ln = platform.neutral_lengths_m
    pt = _safe_point(platform, np.array(goal) * scale)
    sh = make_shaper(platform, T, Ln)
    sh.reset(np.zeros(6))
    D = float(np.abs(pt).max())
    if D < 1e-5:
        return
    frac = np.abs(pt) / D + 1e-12
    a = sh.accel_along(pt)
    otg = ruckig.Ruckig(6, T)
    inp, out = ruckig.InputParameter(6), ruckig.OutputParameter(6)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0] * 6, [0.0] * 6, [0.0] * 6
    inp.target_position, inp.target_velocity, inp.target_acceleration = list(pt), [0.0] * 6, [0.0] * 6
    inp.max_velocity = list(sh.vmax * frac)
    inp.max_acceleration = list(a * frac)
    inp.max_jerk = list(2 * a / (sh.n_jerk * T) * frac)
    inp.synchronization = ruckig.Synchronization.Phase
    otg.update(inp, out)
    optimal = out.trajectory.duration
    k = 0
    while k < 100000:
        k += 1
        if np.abs(sh.step(pt) - pt).max() <= 1e-9 * D:
            break
    ours = k * T
    assert ours >= optimal - 2 * T
    assert ours <= optimal + 0.5 * sh.n_jerk * T + 2 * T


def test_targets_outside_the_safe_set_never_take_the_references_out_of_it(dsg, platform):
    """Targets far outside the stroke and the hold set, switching often: the references stay inside."""
    Ln = platform.neutral_lengths_m
    sh = make_shaper(platform, T, Ln)
    sh.reset(np.zeros(6))
    rng = np.random.default_rng(7)
    lo, hi = platform.stroke_bounds(with_margin=True)
    worst_hold = 0.0
    for k in range(30000):
        if k % 700 == 0:
            tgt = rng.uniform(-0.4, 0.4, 6) * rng.choice([0.05, 1.0])
        R = sh.step(tgt) + Ln
        assert R.min() >= lo - 1e-12 and R.max() <= hi + 1e-12
        worst_hold = max(worst_hold, float(np.abs(platform.hold_gain @ (R - Ln)).max()))
    assert worst_hold <= platform.hold_voltage_limit_v + 1e-9
    assert worst_hold > 0.9 * platform.hold_voltage_limit_v     # the targets did push it to the boundary


def test_hold_guard_targets_only_keeps_targets_and_fixed_moves_inside(dsg, platform):
    """hold_guard: targets: targets are still projected, so a move from rest stays inside (convexity);
    a reference chasing targets along the edge may pass it, by less than its braking distance."""
    Ln = platform.neutral_lengths_m
    sh = make_shaper(platform, T, Ln, hold_guard="targets")
    sh.reset(np.zeros(6))
    far = np.eye(6)[0] * 0.2                         # 200 mm on leg 1: far beyond the 6 V hold limit
    for _ in range(6000):
        R = sh.step(far)
    hold = np.abs(platform.hold_gain @ R).max()
    assert hold == pytest.approx(platform.hold_voltage_limit_v, rel=1e-9)
    with pytest.raises(ValueError, match="hold_guard must be"):
        make_shaper(platform, T, Ln, hold_guard="none")


def test_interpolated_targets_ramp_between_samples(platform):
    """Samples every 8-9 periods (120 Hz against 1 kHz): the interpolated target moves every period."""
    sh = make_shaper(platform, T, platform.neutral_lengths_m)
    sh.reset(np.zeros(6))
    j, gs = 0, []
    for i in range(1, 60):
        x = np.full(6, 1e-4 * i)                    # a target moving at 12 mm/s
        n = int(round((i + 1) / 120 / T)) - j
        for _ in range(n):
            sh.step(x)
            gs.append(sh.g[0])
        j += n
    dg = np.diff(gs[200:]) / T                       # once the interval estimate has settled
    assert np.all(dg > 0)                           # never holds still (a stepped target would, 7 of 8 periods)
    assert dg.max() < 0.012 * 1.1                   # never jumps (a stepped target jumps 8x that)
    assert abs(dg.mean() - 0.012) < 0.0005          # at the samples' rate


def test_a_single_new_target_is_not_delayed(platform):
    """No sampling interval known yet (a fixed target, as in the paper): the tracker sees it at once."""
    sh = make_shaper(platform, T, platform.neutral_lengths_m)
    sh.reset(np.zeros(6))
    sh.step(np.full(6, 0.01))
    assert np.array_equal(sh.g, np.full(6, 0.01))
