"""The clamp and its limit checks on small inputs, judged by the independent oracle.

Fast enough to run with the kernels as plain Python: tools/mutation.py mutates
stewart/_kernels.py with its ``@njit`` removed and runs this file under ``NUMBA_DISABLE_JIT=1``
(docs/testing.md), where the other clamp tests (thousands of poses and steps) take minutes per
mutant. Every verdict is the oracle's (tests/_support/oracle.py: written from the YAML and the
linear model, sharing no code with motioncue) or a closed form, never the clamp's own kernel.

Three rigs, so that every static limit and both hold-voltage cases are reached: the shipped
platform (hold voltage first almost everywhere, stroke in heave), the same geometry without a
linear model (no hold-voltage limit: joint cones, stroke) and a variant with wide joint cones and
thick legs (leg clearance in yaw, with a 2 rad pose box).
"""

import math

import numpy as np
import pytest

from motioncue._jit import clip, clip_sym, rot_zyx
from motioncue.stewart import _kernels as K
from motioncue.stewart import limits as LM
from motioncue.stewart.geometry import _segment_distances
from motioncue.stewart.workspace import WorkspaceClamp
from _support.reference import make_clamp

from _support.rigs import clamp_rig
from _support.oracle import rot, segment_distance

FDM_DT = 1.0 / 120.0
SCALE = np.array([0.06, 0.06, 0.1, 0.35, 0.35, 0.8])
NAMES = ("stroke", "joint_angle", "leg_clearance", "hold_voltage")
BITS = {"stroke": 1, "joint_angle": 2, "leg_clearance": 4, "hold_voltage": 8}     # documented in Platform.limit_mask


def _rig(name, platform, oracle):
    """(platform, oracle, pose box in rad) of one of the three rigs (tests/_support/rigs.py)."""
    return clamp_rig(name, platform, oracle)


def _edges(oracle, neutral, D, with_margin, only=None):
    """Per ray d (rows of D): the t where the oracle's first crossing (of limit ``only``, or of any) lies,
    by bisection on [0, 4]; NaN where there is none."""
    lo = np.zeros(len(D))
    hi = np.full(len(D), 4.0)

    def inside(t):
        s = oracle.slacks(neutral + t[:, None] * D, with_margin, only=only)
        return np.all([v >= 0 for v in s.values()], axis=0)

    has = ~inside(hi)
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        ok = inside(mid)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(has, lo, np.nan)


def _poses(platform, oracle, with_margin, seed, n_dir=10):
    """Poses just inside and just outside each limit's boundary along random rays (and their opposites),
    random poses near and far from neutral, and rows with a NaN or an infinity."""
    rng = np.random.default_rng(seed)
    D = rng.normal(size=(n_dir, 6)) * SCALE
    D[: n_dir // 3] *= rng.random((n_dir // 3, 6)) < 0.4
    D[np.all(D == 0, axis=1), 5] = SCALE[5]
    D = np.vstack([D, -D])
    P = [platform.neutral_abs + rng.uniform(-1, 1, (30, 6)) * SCALE,
         platform.neutral_abs + rng.uniform(-1, 1, (30, 6)) * [0.3, 0.3, 0.3, 1.2, 1.2, 2.5]]
    for k in NAMES:
        if k == "hold_voltage" and oracle.G is None:
            continue
        t = _edges(oracle, platform.neutral_abs, D, with_margin, only=k)
        m = np.isfinite(t)
        for f in (1 - 1e-7, 1 + 1e-7):
            P.append(platform.neutral_abs + (f * t[m])[:, None] * D[m])
    P = np.concatenate(P)
    bad = np.zeros(len(P), bool)
    bad[::17] = True
    P[bad, np.arange(bad.sum()) % 6] = np.array([np.nan, np.inf, -np.inf])[np.arange(bad.sum()) % 3]
    return np.ascontiguousarray(P), bad


@pytest.mark.parametrize("which", ["shipped", "no_hold", "wide_cones"])
@pytest.mark.parametrize("with_margin", [True, False])
def test_kernel_and_numpy_checks_equal_the_oracle_at_every_boundary(platform, oracle, which, with_margin):
    platform, oracle, _ = _rig(which, platform, oracle)
    P, bad = _poses(platform, oracle, with_margin, seed=11 if with_margin else 12)
    s = oracle.slacks(np.where(bad[:, None], platform.neutral_abs, P), with_margin)
    L = np.empty((len(P), 6))
    mask = platform.limit_mask(P, with_margin, lengths_out=L)
    ref = platform.check(P, with_margin)
    seen = set()
    for k, bit in BITS.items():
        if k not in s:                                    # no linear model: no hold-voltage limit at all
            assert not np.any(mask & bit) and not ref[k].any()
            continue
        decided = (np.abs(s[k]) > 1e-12) & ~bad
        viol = (s[k] < 0)[decided]
        assert np.array_equal((mask & bit > 0)[decided], viol), k
        assert np.array_equal(ref[k][decided], viol), k
        if viol.sum() >= 2 and (~viol).sum() >= 2:
            seen.add(k)
    # the set really reaches both sides of the limits it is meant to
    assert {"stroke", "joint_angle"} <= seen and ("hold_voltage" in seen) == (oracle.G is not None)
    if which == "wide_cones":
        assert "leg_clearance" in seen
    assert np.array_equal(mask[bad], np.full(bad.sum(), 16)) and np.all(np.isnan(L[bad]))
    assert ref["nonfinite"].tolist() == bad.tolist()
    assert not any(ref[k][bad].any() for k in BITS)    # a non-finite pose is judged as neutral by numpy
    assert np.max(np.abs(L[~bad] - oracle.lengths(P[~bad]))) < 1e-12
    assert np.array_equal(platform.feasible(P, with_margin), mask == 0)


def test_hold_voltages_and_stroke_bounds_equal_closed_forms(platform, oracle):
    P, bad = _poses(platform, oracle, True, seed=5, n_dir=4)
    hv = platform.hold_voltages(P)
    assert np.allclose(hv[~bad], oracle.hold_voltage(P[~bad]), rtol=1e-9, atol=1e-12)
    assert np.all(hv[bad] == 0.0)                         # non-finite poses are held as neutral
    c = platform.cfg
    assert platform.stroke_bounds(True) == (c.leg_min_length_m + c.stroke_margin_m, c.leg_max_length_m - c.stroke_margin_m)
    assert platform.stroke_bounds(False) == (c.leg_min_length_m, c.leg_max_length_m)
    nh, _, _ = _rig("no_hold", platform, oracle)
    assert np.all(nh.hold_voltages(P) == 0.0)
    # the hold-voltage limit without margin is the whole voltage limit (hold_voltage_fraction of it with)
    k0, k1 = platform.kernel_args(True), platform.kernel_args(False)
    assert k0.hold_lim == pytest.approx(oracle.voltage_limit_v * oracle.hold_fraction, rel=1e-12)
    assert k1.hold_lim == pytest.approx(oracle.voltage_limit_v, rel=1e-12)
    assert k0.use_hold and not nh.kernel_args(True).use_hold
    assert platform.kernel_args() is k0                   # with the margins by default, built once
    # without a linear model the kernel still gets a (6, 6) array: zeros (numba needs an array there)
    assert nh.kernel_args(True).G.shape == (6, 6) and not nh.kernel_args(True).G.any()
    assert np.array_equal(k0.G, platform.hold_gain)


def test_segment_distance_kernel_and_numpy_equal_the_oracle():
    rng = np.random.default_rng(8)
    n = 250
    p0, p1, q0, q1 = (rng.normal(size=(n, 3)) for _ in range(4))
    k = n // 5
    q1[:k] = q0[:k] + (p1[:k] - p0[:k]) * rng.uniform(0.2, 2.0, (k, 1))                     # parallel
    q0[k:2 * k] = p0[k:2 * k] + (p1[k:2 * k] - p0[k:2 * k]) * rng.uniform(-1, 2, (k, 1))     # collinear
    q1[k:2 * k] = p0[k:2 * k] + (p1[k:2 * k] - p0[k:2 * k]) * rng.uniform(-1, 2, (k, 1))
    q0[2 * k:3 * k] = p0[2 * k:3 * k] + 0.5 * (p1[2 * k:3 * k] - p0[2 * k:3 * k])            # touching
    ref = segment_distance(p0, p1, q0, q1)
    ker = np.array([K._seg_dist(*a, *b, *c, *d) for a, b, c, d in zip(p0, p1, q0, q1)])
    assert np.max(np.abs(ker - ref)) < 1e-9
    assert np.max(np.abs(_segment_distances(p0, p1, q0, q1) - ref)) < 1e-9
    # closed forms: crossing skew segments (common perpendicular), end to end, end to side
    cases = [((0, 0, 0), (2, 0, 0), (1, -1, 0.3), (1, 1, 0.3), 0.3),
             ((0, 0, 0), (1, 0, 0), (3, 0, 0), (4, 0, 0), 2.0),
             ((0, 0, 0), (1, 0, 0), (-2, 0, 0), (-1, 0, 0), 1.0),
             ((0, 0, 0), (1, 0, 0), (0.5, 2, 0), (0.5, 5, 0), 2.0),
             ((0, 0, 0), (1, 0, 0), (3, 1, 0), (3, 5, 0), math.hypot(2, 1)),
             ((0, 0, 0), (1, 0, 0), (-3, 4, 0), (-3, 9, 0), 5.0),
             ((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), 1.0),
             ((0, 0, 0), (1, 0, 0), (2, 1, 0), (3, 1, 0), math.hypot(1, 1))]
    for a, b, c, d, want in cases:
        a, b, c, d = (np.array(v, float) for v in (a, b, c, d))
        for args in ((a, b, c, d), (c, d, a, b), (b, a, d, c)):
            assert K._seg_dist(*np.concatenate(args)) == pytest.approx(want, abs=1e-12), (args, want)
            assert float(_segment_distances(*args)) == pytest.approx(want, abs=1e-12), (args, want)


def test_jit_helpers_equal_closed_forms():
    rng = np.random.default_rng(3)
    A = rng.uniform(-3, 3, (20, 3))
    for r, p, w in A:
        assert np.allclose(np.array(rot_zyx(r, p, w)).reshape(3, 3), rot(r, p, w)[0], atol=1e-15, rtol=0)
    assert clip(2.0, -1.0, 1.5) == 1.5 and clip(-2.0, -1.0, 1.5) == -1.0 and clip(0.25, -1.0, 1.5) == 0.25
    assert clip(1.5, -1.0, 1.5) == 1.5 and clip(-1.0, -1.0, 1.5) == -1.0
    assert clip_sym(2.0, 1.5) == 1.5 and clip_sym(-2.0, 1.5) == -1.5 and clip_sym(-0.5, 1.5) == -0.5
    assert math.isnan(clip(math.nan, 0.0, 1.0)) and math.isnan(clip_sym(math.nan, 1.0))


def test_kernel_lengths_equal_the_oracle(platform, oracle):
    rng = np.random.default_rng(9)
    P = platform.neutral_abs + rng.uniform(-1, 1, (40, 6)) * [0.3, 0.3, 0.3, 1.2, 1.2, 2.5]
    assert np.max(np.abs(platform.joints.lengths(P) - oracle.lengths(P))) < 1e-12
    assert np.max(np.abs(platform.neutral_lengths_m - oracle.L_neutral)) < 1e-12


def test_limit_words_are_the_wire_contract():
    """docs/wire-format.md: bit 0 nonfinite, 1 box, 2 stroke, 3 joint_angle, 4 leg_clearance, 5 hold_voltage, 6 leg_speed."""
    order = ["nonfinite", "box", "stroke", "joint_angle", "leg_clearance", "hold_voltage", "leg_speed"]
    assert list(LM.CLAMP_LIMITS) == order
    assert (LM.LIM_STROKE, LM.LIM_JOINT, LM.LIM_CLEARANCE, LM.LIM_HOLD, LM.LIM_NONFINITE) == (1, 2, 4, 8, 16)
    assert LM.CHECK_BITS == ((1, "stroke"), (2, "joint_angle"), (4, "leg_clearance"), (8, "hold_voltage"))
    assert (LM.CLAMP_NONFINITE, LM.CLAMP_BOX, LM.CLAMP_SPEED, LM.CLAMP_STATIC_SHIFT, LM.CLAMP_STATIC_MASK) == (1, 2, 64, 2, 15)
    for m in range(128):
        names = [order[i] for i in range(7) if m >> i & 1]
        assert LM.mask_to_limits(m) == names
        assert LM.limits_to_mask(names + ["no_such_limit"]) == m
    assert LM.limits_to_mask([]) == 0 and LM.limits_to_mask(["box", "box"]) == 2
    assert set(LM.MESSAGES) == set(order) | {"leg_accel"}
    assert set(LM.LIMITS) == {"nonfinite", "stroke", "joint_angle", "leg_clearance", "hold_voltage", "leg_speed", "leg_accel"}
    assert LM.KINEMATIC_LIMITS == ("nonfinite", "stroke", "joint_angle", "leg_clearance")


def _requests(platform, oracle, box, rng, n_dir):
    """A sequence that meets every limit: inside steps, jumps past the first limit along random rays,
    short slow ramps across it, holds, non-finite values, requests outside the box, big jumps back."""
    D = rng.normal(size=(n_dir, 6)) * SCALE
    D[0] = SCALE * np.eye(6)[2]
    D[1] = -SCALE * np.eye(6)[2]
    t = _edges(oracle, platform.neutral_abs, D, True)
    reqs = [np.array([0.0005, 0, 0, 0, 0, 0])]
    for d, te in zip(D, t):
        if not np.isfinite(te):
            continue
        reqs += [0.5 * te * d, 1.3 * te * d]                          # a jump inside, then past the edge
        reqs += [f * te * d for f in (0.995, 1.002, 1.01, 1.01)]      # slow across the edge, held
        reqs += [np.zeros(6)]                                         # a big jump back: the speed limit
    reqs += [np.array([np.nan, 0, 0, 0, 0, 0]), np.array([0, 0, 0, 0, np.inf, 0]),
             np.array([0.0, 0, 0, 0, 0, -np.inf])]
    reqs += [np.array([0, 0, 0, 0, 0, 3.0 * box]), np.array([0.9, 0, 0, 0, 0, 0]), np.zeros(6),
             np.array([0, 0, 0, -3.0 * box, 0, 0]), np.array([0, -0.9, 0, 0, 0, 0]), np.zeros(6)]
    return reqs


def _judge_step(platform, oracle, box, req, prev, prev_L, res):
    """Every claim of one clamp step, judged by the oracle. Returns the output pose and its lengths."""
    vstep = platform.leg_max_speed_mps * FDM_DT
    neutral = platform.neutral_abs
    out = res.pose_offset
    P = neutral + out
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(res.lengths_m))
    s = oracle.slacks(P, True)
    assert all(v[0] >= -1e-12 for v in s.values()), s
    Lo = oracle.lengths(P)[0]
    assert np.max(np.abs(Lo - res.lengths_m)) < 1e-12                 # the leg targets are the IK of the pose
    assert np.max(np.abs(Lo - prev_L)) <= vstep + 1e-12               # no leg faster than its limit
    finite = bool(np.all(np.isfinite(req)))
    assert ("nonfinite" in res.limits) == (not finite)
    q = req if finite else prev
    boxv = np.array([0.5] * 3 + [box] * 3)
    clipped = np.clip(q, -boxv, boxv)
    assert ("box" in res.limits) == bool(np.any(clipped != q))
    sq = oracle.slacks(neutral + clipped, True)
    if all(abs(v[0]) > 1e-9 for v in sq.values()):                    # decided: not on a boundary
        assert {k for k in NAMES if k in res.limits} == {k for k, v in sq.items() if v[0] < 0}
    static = [k for k in NAMES if k in res.limits]
    if static:
        # the largest feasible fraction of the request, to within the search's 3 refinements of a 17-point grid (16^-3)
        edge = _edges(oracle, neutral, clipped[None], True)[0]
        assert 0 < res.scale <= edge + 1e-12 and edge - res.scale < 1.0 / 16 ** 3, (res.scale, edge)
        target = res.scale * clipped
    else:
        assert res.scale == 1.0
        target = clipped
    Lt = oracle.lengths(neutral + target)[0]
    gap = np.max(np.abs(Lt - prev_L))
    if abs(gap - vstep) > 1e-9:
        assert ("leg_speed" in res.limits) == (gap > vstep), (gap, vstep)
    if "leg_speed" in res.limits:
        # on the segment from the previous pose to the static target, as far along as the speed limit allows
        d = target - prev
        tt = float(np.dot(out - prev, d) / np.dot(d, d))
        assert 0.0 <= tt < 1.0 and np.max(np.abs(prev + tt * d - out)) < 1e-12
        further = oracle.lengths(neutral + prev + min(1.0, tt + 1.5 / 16 ** 3) * d)[0]
        assert np.max(np.abs(further - prev_L)) > vstep
    else:
        assert np.max(np.abs(out - target)) < 1e-15
    if not res.limits:
        assert np.array_equal(out, req)
    return out, Lo


@pytest.mark.parametrize("which", ["shipped", "no_hold", "wide_cones"])
def test_clamp_steps_judged_by_the_oracle_and_both_paths_equal(platform, oracle, which):
    platform, oracle, box = _rig(which, platform, oracle)
    reqs = _requests(platform, oracle, box, np.random.default_rng({"shipped": 1, "no_hold": 2, "wide_cones": 3}[which]), 4)
    for compiled in (True, False):
        clamp = make_clamp(platform, FDM_DT, box_rad=box, compiled=compiled)
        clamp.reset()
        prev, prev_L = np.zeros(6), oracle.L_neutral.copy()
        hist, counts = [], {k: 0 for k in LM.CLAMP_LIMITS}
        for q in reqs:
            res = clamp.step(q)
            prev, prev_L = _judge_step(platform, oracle, box, q, prev, prev_L, res)
            hist.append((res.pose_offset.copy(), res.lengths_m.copy(), res.limits, res.scale))
            for k in res.limits:
                counts[k] += 1
        assert clamp.counts == counts
        acted = {k for _, _, lim, _ in hist for k in lim}
        assert {"nonfinite", "box", "leg_speed"} <= acted and acted & set(NAMES)
        if compiled:
            first = hist
        else:                       # the numpy path is the same algorithm: the same outputs, bit for bit
            for a, b in zip(first, hist):
                assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2] and a[3] == b[3]


def test_reset_count_bits_and_limit_names(platform, oracle):
    clamp = WorkspaceClamp(platform, FDM_DT)
    pose = np.array([0.002, -0.001, 0.005, 0.005, -0.004, 0.01])      # inside every limit
    clamp.reset(pose)
    assert np.array_equal(clamp.prev, pose)
    assert np.max(np.abs(clamp.prev_L - oracle.lengths(platform.neutral_abs + pose)[0])) < 1e-12
    clamp.reset()
    assert np.array_equal(clamp.prev, np.zeros(6)) and np.max(np.abs(clamp.prev_L - oracle.L_neutral)) < 1e-12
    bits = np.array([0, 1, 2, 3, 64, 127, 36, 36], np.int64)
    clamp.count_bits(bits)
    want = {"nonfinite": 3, "box": 3, "stroke": 3, "joint_angle": 1, "leg_clearance": 1, "hold_voltage": 3, "leg_speed": 2}
    assert clamp.counts == want
    for m in (0, 1, 36, 127):
        assert clamp.limit_names(m) == tuple(LM.mask_to_limits(m)) == clamp.limit_names(m)
    (state, args, work) = clamp.kernel_state()
    assert state[0] is clamp.prev and state[1] is clamp.prev_L
    assert np.array_equal(args[0], [0.5] * 3 + [1.0] * 3) and args[2] == pytest.approx(platform.leg_max_speed_mps * FDM_DT)
    assert len(work) == 9 and all(w.shape in ((6,), (1, 6), (6, 3)) for w in work)


@pytest.mark.parametrize("which", ["shipped", "no_hold", "wide_cones"])
def test_static_clamp_keeps_the_largest_feasible_fraction(platform, oracle, which):
    """clamp_static alone (both paths): the limits it reports are the ones the oracle sees, and it keeps
    the largest fraction of the request the oracle finds feasible, to within 16^-3."""
    platform, oracle, box = _rig(which, platform, oracle)
    rng = np.random.default_rng(21)
    D = rng.normal(size=(4, 6)) * SCALE
    t = _edges(oracle, platform.neutral_abs, D, True)
    reqs = [f * te * d for d, te in zip(D, t) if np.isfinite(te) for f in (0.5, 1.4)]
    assert len(reqs) >= 4
    for q in reqs:
        got = []
        for compiled in (True, False):
            clamp = make_clamp(platform, FDM_DT, box_rad=box, compiled=compiled)
            off, limits, scale = clamp.clamp_static(q)
            s = oracle.slacks(platform.neutral_abs + q, True)
            assert set(limits) == {k for k, v in s.items() if v[0] < 0}
            if limits:
                edge = _edges(oracle, platform.neutral_abs, q[None], True)[0]
                assert 0 < scale <= edge + 1e-12 and edge - scale < 1.0 / 16 ** 3
                assert np.max(np.abs(off - scale * q)) < 1e-15
            else:
                assert scale == 1.0 and np.array_equal(off, q)
            got.append((off, limits, scale))
        assert np.array_equal(got[0][0], got[1][0]) and got[0][1:] == got[1][1:]


def test_the_fused_chains_kernel_state_clamps_like_step(platform, oracle):
    """kernel_state() is what flight._fused.cue_chunk runs clamp_step on, updating the state in place:
    the same outputs as step() on a fresh clamp, every one inside the oracle's limits."""
    reqs = _requests(platform, oracle, 1.0, np.random.default_rng(31), 2)
    ref = WorkspaceClamp(platform, FDM_DT)
    fused = WorkspaceClamp(platform, FDM_DT)
    start = np.array([0.004, 0.0, -0.01, 0.0, 0.02, 0.0])
    ref.reset(start)
    fused.reset(start)
    (prev, prev_L), (box, neutral_abs, vstep, grid, chk), work = fused.kernel_state()
    assert prev.dtype == float and np.array_equal(prev, start)
    assert np.max(np.abs(prev_L - oracle.lengths(platform.neutral_abs + start)[0])) < 1e-12
    assert (chk.lo, chk.hi) == platform.stroke_bounds(True) and chk.hold_lim == platform.hold_voltage_limit_v
    out_pose, out_L, P, L_row, req, res, zeros6, Pabs, top = work
    last_L = prev_L.copy()
    for q in reqs:
        q_in = np.ascontiguousarray(q, float)
        bits, scale = K.clamp_step(q_in, prev, prev_L, box, neutral_abs, vstep, grid, chk, out_pose, out_L, P, L_row, req,
                                   res, zeros6, Pabs, top)
        r = ref.step(q)
        assert LM.mask_to_limits(int(bits)) == list(r.limits) and scale == r.scale
        assert np.array_equal(out_pose, r.pose_offset) and np.array_equal(out_L, r.lengths_m)
        s = oracle.slacks(platform.neutral_abs + out_pose, True)
        assert all(v[0] >= -1e-12 for v in s.values())
        assert np.max(np.abs(out_L - last_L)) <= vstep + 1e-12
        prev[:] = out_pose
        prev_L[:] = out_L
        last_L = out_L.copy()
    assert np.array_equal(fused.prev, ref.prev) and np.array_equal(fused.prev_L, ref.prev_L)   # state updated in place


def test_counts_add_up_and_odd_inputs(platform, oracle):
    clamp = WorkspaceClamp(platform, FDM_DT)
    clamp.count_bits(np.array([4, 4, 64], np.int64))
    clamp.count_bits(np.array([4, 1], np.int64))
    assert clamp.counts["stroke"] == 3 and clamp.counts["leg_speed"] == 1 and clamp.counts["nonfinite"] == 1
    # restarted outside the pose box (reset takes any pose): a NaN request holds it, and both limits are named
    for compiled in (True, False):
        c = make_clamp(platform, FDM_DT, box_m=0.001, compiled=compiled)
        c.reset(np.array([0.002, 0, 0, 0, 0, 0]))
        res = c.step(np.array([np.nan, 0, 0, 0, 0, 0]))
        assert res.limits[:2] == ("nonfinite", "box") and 0.001 <= res.pose_offset[0] < 0.002
    # a request given as a (1, 6) list is the same request on both paths
    q = [[1e-5, 0.0, 2e-5, 0.0, 1e-4, 0.0]]
    a, b = WorkspaceClamp(platform, FDM_DT), make_clamp(platform, FDM_DT, compiled=False)
    ra, rb = a.step(q), b.step(q)
    assert np.array_equal(ra.pose_offset, np.array(q[0])) and np.array_equal(rb.pose_offset, ra.pose_offset)
    # the numpy check's result: exactly its five limits, boolean, with the margins by default
    # yaw just past the hold-voltage limit with its margin (6 V), well inside the one without (12 V)
    yaw = 1.05 * _edges(oracle, platform.neutral_abs, np.eye(6)[5:6], True, only="hold_voltage")[0]
    assert 6.0 < oracle.hold_voltage(platform.neutral_abs + yaw * np.eye(6)[5])[0] < 12.0
    P = platform.neutral_abs + np.array([[0, 0, 0, 0, 0, yaw], [0, 0, 0, 0, 0, 0]])
    for pl in (platform, _rig("no_hold", platform, oracle)[0]):
        got = pl.check(P)
        assert set(got) == {"nonfinite", "stroke", "joint_angle", "leg_clearance", "hold_voltage"}
        assert all(v.dtype == bool and v.shape == (2,) for v in got.values())
        assert all(np.array_equal(got[k], pl.check(P, True)[k]) for k in got)
    assert platform.check(P)["hold_voltage"].tolist() == [True, False]
    assert platform.check(P, False)["hold_voltage"].tolist() == [False, False]
    assert platform.stroke_bounds() == platform.stroke_bounds(True)


def test_an_infeasible_start_is_where_both_searches_stop(platform, oracle):
    """The lazy compiled search checks the segment's start too: on a segment from above the stroke to
    below it (feasible in between, infeasible at both ends) both searches give t = 0, the start (the
    numpy reference's contract), not a feasible point further on."""
    start = np.array([0.0, 0.0, 0.265, 0.0, 0.0, 0.0])               # just above the stroke's top
    end = np.array([0.0, 0.0, -0.2, 0.0, 0.0, 0.0])                  # below its bottom
    feasible = platform.feasible(platform.neutral_abs + np.linspace(start, end, 17))
    assert not feasible[0] and feasible[1] and not feasible[-1]      # the segment as the test needs it
    clamp = make_clamp(platform, FDM_DT, compiled=False)
    t_ref, r_ref = clamp._largest_feasible(start, end, lambda P: platform.feasible(platform.neutral_abs + P))
    assert t_ref == 0.0 and np.array_equal(r_ref, start)
    res = np.empty(6)
    t = K._largest(start, end, platform.neutral_abs, np.linspace(0.0, 1.0, 17), platform.kernel_args(True),
                   platform.neutral_lengths_m, 1.0, False, res, np.empty((1, 6)), np.empty((1, 6)), np.empty((6, 3)))
    assert t == 0.0 and np.array_equal(res, start)


def test_a_feasible_end_is_returned_whole_by_both_searches(platform, oracle):
    """The search's contract where nothing needs cutting: the largest t with ok(start + t (end - start)) is 1."""
    start = np.array([0.002, 0.0, 0.0, 0.0, 0.0, 0.01])
    end = np.array([0.0, 0.003, -0.004, 0.02, 0.0, -0.01])
    assert all(v[0] > 0 for v in oracle.slacks(platform.neutral_abs + np.vstack([start, end]), True).values())
    res = np.empty(6)
    t = K._largest(start, end, platform.neutral_abs, np.linspace(0.0, 1.0, 17), platform.kernel_args(True),
                   oracle.lengths(platform.neutral_abs + start)[0], 1.0, True, res, np.empty((1, 6)), np.empty((1, 6)),
                   np.empty((6, 3)))
    assert t == 1.0 and np.max(np.abs(res - end)) < 1e-15
    clamp = make_clamp(platform, FDM_DT, compiled=False)
    t2, r2 = clamp._largest_feasible(start, end, lambda P: np.ones(len(P), bool))
    assert t2 == 1.0 and np.max(np.abs(r2 - end)) < 1e-15


@pytest.mark.parametrize("compiled", [True, False])
def test_a_fresh_clamp_starts_at_neutral(platform, oracle, compiled):
    """Without reset(): the previous pose is neutral (a NaN request holds it)."""
    clamp = make_clamp(platform, FDM_DT, compiled=compiled)
    res = clamp.step(np.array([np.nan] * 6))
    assert res.limits == ("nonfinite",) and np.array_equal(res.pose_offset, np.zeros(6))
    assert np.max(np.abs(res.lengths_m - oracle.L_neutral)) < 1e-12
    small = np.array([0.0, 0.0, 0.0001, 0.0, 0.0, 0.0])
    res = make_clamp(platform, FDM_DT, compiled=compiled).step(small)
    assert res.limits == () and np.array_equal(res.pose_offset, small)


def test_reset_refuses_a_start_outside_the_limits(platform, oracle):
    """A clamp started at an infeasible pose held it for ever (asked for neutral 200 times from yaw
    0.6 rad it stayed there, both paths): reset refuses such a start and keeps its state."""
    yaw = np.array([0, 0, 0, 0, 0, 0.6])
    assert not all(v[0] >= 0 for v in oracle.slacks((platform.neutral_abs + yaw)[None], True).values())
    for compiled in (True, False):
        c = make_clamp(platform, FDM_DT, compiled=compiled)
        inside = np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.02])
        c.reset(inside)
        with pytest.raises(ValueError, match=r"outside the platform's limits \(.*hold_voltage.*\)"):
            c.reset(yaw)
        with pytest.raises(ValueError, match="is not finite"):
            c.reset(np.array([np.nan, 0, 0, 0, 0, 0]))
        assert np.array_equal(c.prev, inside)                        # the state is the last good start
        assert np.max(np.abs(c.step(np.zeros(6)).pose_offset - np.zeros(6))) < np.max(np.abs(inside)) + 1e-12
