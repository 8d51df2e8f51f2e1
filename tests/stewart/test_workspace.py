import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncue.control.loop import make_shaper
from motioncue.stewart.workspace import WorkspaceClamp

FDM_DT = 1.0 / 120.0
CTRL_DT = 1e-3

wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(-2.0, 2.0),
    st.floats(-0.2, 0.2),
)
pose = st.lists(wild, min_size=6, max_size=6)
sequence = st.lists(st.tuples(pose, st.integers(1, 12)), min_size=1, max_size=12)


def _inside(oracle, P_abs, with_margin):
    """The independent oracle's verdict (never the clamp's own kernel): every slack >= 0."""
    s = oracle.slacks(np.atleast_2d(P_abs), with_margin)
    return np.all([v >= (-1e-12 if with_margin else 0.0) for v in s.values()], axis=0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=sequence)
def test_clamp_output_never_violates_a_limit(platform, oracle, seq):
    clamp = WorkspaceClamp(platform, FDM_DT)
    clamp.reset()
    prev_L = platform.neutral_lengths_m.copy()
    vstep = platform.leg_max_speed_mps * FDM_DT
    poses, lengths = [], []
    for req, n in seq:
        for _ in range(n):
            res = clamp.step(np.array(req))
            poses.append(res.pose_offset.copy())
            lengths.append(res.lengths_m.copy())
    P = platform.neutral_abs + np.array(poses)
    L = np.array(lengths)
    assert np.all(np.isfinite(P)) and np.all(np.isfinite(L))
    assert _inside(oracle, P, with_margin=True).all()             # inside the margins, so inside the limits
    Lo = oracle.lengths(P)
    assert np.max(np.abs(Lo - L)) < 1e-12
    assert np.max(np.abs(np.diff(np.vstack([prev_L, Lo]), axis=0))) <= vstep + 1e-12


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=sequence)
def test_clamp_plus_shaper_legs_stay_inside_every_limit(platform, oracle, seq):
    """The chain the legs are really commanded with: clamp at 120 Hz, shaper at 1 kHz."""
    clamp = WorkspaceClamp(platform, FDM_DT)
    clamp.reset()
    Ln = platform.neutral_lengths_m
    sh = make_shaper(platform, CTRL_DT, Ln)      # deviation coordinates, as the control loop uses
    sh.reset(np.zeros(6))
    lo, hi = platform.stroke_bounds(with_margin=False)
    budget = platform.accel_voltage_v
    prev, prev_v = sh.r + Ln, np.zeros(6)
    guess = platform.neutral_abs.copy()
    for req, n in seq:
        for _ in range(n):
            target = clamp.step(np.array(req)).lengths_m - Ln
            for _ in range(8):
                r = sh.step(target) + Ln
                v = (r - prev) / CTRL_DT
                assert np.all(r >= lo) and np.all(r <= hi)
                assert np.max(np.abs(v)) <= platform.leg_max_speed_mps * (1 + 1e-6)
                acc = (v - prev_v) / CTRL_DT
                assert np.max(np.abs(acc)) <= platform.leg_max_accel_mps2 * (1 + 1e-6)
                # the voltage it takes to accelerate the legs this way stays within the budget
                assert np.max(np.abs(platform.accel_voltage_map @ acc)) <= budget * (1 + 1e-6)
                prev, prev_v = r, v
            guess, res = platform.joints.forward_batch(r[None], guess)
            guess = guess[0]
            assert res[0] < 1e-9
            assert _inside(oracle, guess, with_margin=False)[0]


def test_request_inside_passes_unchanged(platform):
    clamp = WorkspaceClamp(platform, FDM_DT)
    clamp.reset()
    small = np.array([0.0005, 0, 0, 0, 0, 0])
    res = clamp.step(small)
    assert res.limits == () and np.allclose(res.pose_offset, small)


def test_clamp_keeps_the_cue_direction_and_reports_the_limit(platform, oracle):
    clamp = WorkspaceClamp(platform, FDM_DT)
    req = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    off, limits, scale = clamp.clamp_static(req)
    # it reports exactly the limits the request violates (oracle) ...
    s = oracle.slacks(platform.neutral_abs + req, True)
    assert set(limits) == {k for k, v in s.items() if v[0] < 0} and "hold_voltage" in limits
    # ... and keeps the largest feasible fraction of it, to within the search's 3 refinements of 17
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _inside(oracle, platform.neutral_abs + mid * req, True)[0] else (lo, mid)
    assert 0 < scale <= lo and lo - scale < 1.0 / 17 ** 3
    assert np.allclose(off, scale * req) and np.allclose(off / np.linalg.norm(off), [0, 0, 0, 0, 1, 0])
    res = clamp.step(np.array([np.nan] * 6))
    assert "nonfinite" in res.limits and np.all(np.isfinite(res.pose_offset))
    assert clamp.counts["nonfinite"] == 1


def test_hold_voltage_limit_acts_on_stiff_directions(platform, oracle):
    clamp = WorkspaceClamp(platform, FDM_DT)
    off, limits, scale = clamp.clamp_static(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5]))
    assert limits == ["hold_voltage"] and scale < 0.5
    hv = oracle.hold_voltage(platform.neutral_abs + off)[0]
    assert 0.99 * platform.hold_voltage_limit_v < hv <= platform.hold_voltage_limit_v   # up to the budget, not past it
