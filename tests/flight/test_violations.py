"""``count_limit_violations`` counts every limit the clamp and the controller enforce, checked by
independent code (the oracle of tests/_support/oracle.py) on runs made to violate each one."""

import types

import numpy as np
import pytest

from motioncue.flight.inprocess import count_limit_violations

T_CTRL = 1e-3
DT = 1 / 120


def _run(platform, n=50, pose=None):
    """A flight result that violates nothing: at neutral, legs at rest, 0 V."""
    m = 8 * n
    return types.SimpleNamespace(
        T_ctrl=T_CTRL, t=np.arange(n) * DT,
        r_ctrl=np.tile(platform.neutral_lengths_m, (m, 1)), u_ctrl=np.zeros((m, 6)),
        leg_true=np.tile(platform.neutral_lengths_m, (n, 1)),
        pose_cmd=np.zeros((n, 6)) if pose is None else pose)


def test_a_clean_run_counts_nothing(platform):
    v = count_limit_violations(_run(platform), platform, 12.0)
    assert v["total"] == 0 and all(x == 0 for x in v.values())


def _edge(oracle, platform, d, limit):
    lo, hi = 0.0, 8.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        s = oracle.slacks(platform.neutral_abs + mid * d, with_margin=False, only=limit)[limit][0]
        lo, hi = (mid, hi) if s >= 0 else (lo, mid)
    return hi


@pytest.mark.parametrize("limit,axis", [("hold_voltage", 5), ("stroke", 2), ("hold_voltage", 0)])
def test_each_static_limit_of_the_clamped_pose_is_counted(platform, oracle, limit, axis):
    """Poses held just past a TRUE limit (no margin), found by the oracle, are counted as that limit."""
    d = np.eye(6)[axis] * 0.1
    t = _edge(oracle, platform, d, limit)
    n = 40
    pose = np.zeros((n, 6))
    k = np.arange(n)
    pose[:] = (np.minimum(k, 20) / 20 * t * (1 + 1e-6))[:, None] * d      # slow ramp, then held
    s = oracle.slacks(platform.neutral_abs + pose, with_margin=False)
    expect = int(np.sum(s[limit] < 0))
    assert expect == 20                                                    # the oracle's count: held samples
    v = count_limit_violations(_run(platform, n, pose), platform, 12.0)
    assert v[f"pose_{limit}"] == expect and v["total"] >= expect


def test_hold_voltage_within_the_full_voltage_but_past_the_budget_is_not_a_violation(platform, oracle):
    """The clamp keeps the hold voltage within its budget (half the limit); the TRUE limit is the full 12 V."""
    d = np.eye(6)[5] * 0.1
    t_budget = _edge(oracle, platform, d, "hold_voltage") * 0.5 ** 0.5     # well inside the true limit
    pose = np.tile(t_budget * d, (10, 1))
    hv = oracle.hold_voltage(platform.neutral_abs + pose)
    assert np.all((hv > 6.0) & (hv < 12.0))
    assert count_limit_violations(_run(platform, 10, pose), platform, 12.0)["pose_hold_voltage"] == 0


def test_leg_target_speed_is_counted_from_the_poses(platform, oracle):
    n = 30
    pose = np.zeros((n, 6))
    vmax = platform.leg_max_speed_mps
    # heave just under the speed limit, then one jump of 2.5 times it
    step = vmax * DT / np.max(np.abs(oracle.lengths(platform.neutral_abs + [0, 0, 1e-3, 0, 0, 0]) - oracle.L_neutral)) * 1e-3
    pose[:, 2] = np.arange(n) * step * 0.95
    pose[20:, 2] += step * 1.5
    L = oracle.lengths(platform.neutral_abs + pose)
    expect = int(np.sum(np.any(np.abs(np.diff(L, axis=0)) / DT > vmax * (1 + 1e-6), axis=1)))
    assert expect == 1
    v = count_limit_violations(_run(platform, n, pose), platform, 12.0)
    assert v["target_leg_speed"] == expect


def test_reference_speed_acceleration_stroke_voltage_and_nonfinite_are_counted(platform):
    res = _run(platform)
    lo, hi = platform.stroke_bounds(with_margin=False)
    res.r_ctrl = res.r_ctrl.copy()
    res.r_ctrl[100, 0] = hi + 1e-4                    # one period past the top of the stroke (also a speed jump)
    res.u_ctrl = res.u_ctrl.copy()
    res.u_ctrl[5, 3] = 12.0 + 1e-9
    res.u_ctrl[6, 2] = np.nan
    res.leg_true = res.leg_true.copy()
    res.leg_true[3, 1] = lo - 1e-6
    v = count_limit_violations(res, platform, 12.0)
    assert v["stroke_commanded"] == 1 and v["stroke_measured"] == 1
    assert v["voltage"] == 1 and v["nonfinite"] == 1
    assert v["leg_speed"] == 2 and v["leg_accel"] == 3         # up, down; and the three second differences
    assert v["total"] == sum(x for k, x in v.items() if k != "total")


def test_a_restart_of_the_loop_is_not_a_move_but_a_jump_elsewhere_is(platform):
    """After a measurement loss the loop restarts from the measured legs: the reference's step there is a
    re-initialisation (no leg was asked to jump), not a speed; the same step one period later is one."""
    res = _run(platform)
    res.r_ctrl = res.r_ctrl.copy()
    res.r_ctrl[200:, 0] -= 0.02                       # the legs sank 2 cm at 0 V; the loop restarts there
    res.restart_ctrl = np.zeros(len(res.r_ctrl), bool)
    res.restart_ctrl[200] = True
    v = count_limit_violations(res, platform, 12.0)
    assert v["leg_speed"] == 0 and v["leg_accel"] == 0 and v["total"] == 0
    res.restart_ctrl[200], res.restart_ctrl[201] = False, True     # flagged at the wrong period
    v = count_limit_violations(res, platform, 12.0)
    assert v["leg_speed"] == 1 and v["leg_accel"] == 1         # the step itself; one of its two second differences


def test_a_restart_from_legs_on_an_end_stop_returns_into_the_stroke_without_counting(platform):
    """Legs that sank onto the lower stop at 0 V rest just below the stroke; the restarted reference starts
    there and rises: not a command to be outside. Moving further out after the restart, or starting outside
    without a restart, still counts (judged by the stroke bounds themselves)."""
    lo, hi = platform.stroke_bounds(with_margin=False)
    res = _run(platform)
    m = len(res.r_ctrl)
    r = res.r_ctrl.copy()
    k = 200
    rise = lo - 0.001 + 1e-5 * np.arange(m - k)          # 1 mm below, rising 10 um per period
    r[k:] = np.minimum(rise, platform.neutral_lengths_m[0])[:, None]
    res.r_ctrl = r
    res.restart_ctrl = np.zeros(m, bool)
    res.restart_ctrl[k] = True
    res.leg_true = res.leg_true.copy()
    v = count_limit_violations(res, platform, 12.0)
    assert v["stroke_commanded"] == 0 and v["total"] == 0
    r2 = r.copy()
    r2[k + 50, 3] = lo - 0.002                             # further out than the period before, during the return
    res.r_ctrl = r2
    v = count_limit_violations(res, platform, 12.0)
    assert v["stroke_commanded"] >= 1
    res.r_ctrl = r
    res.restart_ctrl = None                                # the same reference without a restart
    v = count_limit_violations(res, platform, 12.0)
    assert v["stroke_commanded"] == 100                    # the 100 periods below lo


def test_the_reference_standing_still_in_a_measurement_loss_is_not_a_deceleration(platform):
    """At a measurement loss the loop is open (0 V) and the published reference stops where it was: a
    leg moving at 0.04 m/s 'stops' in one period. Not a commanded deceleration; the same stop without the
    loss is one (judged by the acceleration limit itself)."""
    res = _run(platform)
    m = len(res.r_ctrl)
    res.r_ctrl = res.r_ctrl.copy()
    k = 200
    res.r_ctrl[:k, 0] += 0.04 * T_CTRL * (np.arange(k) - k)      # 0.04 m/s up to period k, then still
    res.lost_ctrl = np.zeros(m, bool)
    res.lost_ctrl[k:k + 100] = True
    res.restart_ctrl = np.zeros(m, bool)
    v = count_limit_violations(res, platform, 12.0)
    assert v["leg_accel"] == 0 and v["total"] == 0
    res.lost_ctrl[:] = False
    v = count_limit_violations(res, platform, 12.0)
    assert v["leg_accel"] >= 1
