"""The clamp judged by the independent oracle on requests that approach the limits the way a washout does.

Strategies: slow ramps into each limit along single axes, pairs of axes and random directions
(reaching the boundary in 0.3-10 s at 120 Hz, so the speed limit is not what stops them),
ramps that start just inside or just outside a limit with the clamp already there, sums of two
ramps that meet two limits at once, and slow oscillations about a boundary. Every output is
checked by the oracle (tests/_support/oracle.py), never by the clamp's own kernel: inside
every static limit with its margin, leg steps within the speed limit, the leg targets equal to
the IK of the output pose.

Three rigs, so that every static limit is the first one met in some direction: the shipped
platform with its hold-voltage limit (met first almost everywhere, stroke in heave), the same
geometry without a linear model (joint cones and stroke), and a variant with wide joint cones,
thicker legs and a 2 rad pose box (leg clearance in yaw).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncue.stewart.workspace import WorkspaceClamp
from _support.reference import make_clamp

from _support.rigs import RIGS, clamp_rig

FDM_DT = 1.0 / 120.0
AXES = np.eye(6)
SCALE = np.array([0.06, 0.06, 0.1, 0.35, 0.35, 0.8])

unit = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).filter(lambda v: np.linalg.norm(v) > 0.2)
direction = st.one_of(
    st.tuples(st.integers(0, 5), st.sampled_from([-1.0, 1.0])).map(lambda a: AXES[a[0]] * a[1]),
    st.tuples(st.integers(0, 5), st.integers(0, 5), st.floats(-1, 1), st.floats(-1, 1)).map(
        lambda a: AXES[a[0]] * a[2] + AXES[a[1]] * a[3]).filter(lambda v: np.linalg.norm(v) > 0.2),
    unit.map(np.array),
).map(lambda v: v * SCALE / np.linalg.norm(v * SCALE) * np.linalg.norm(SCALE))





def _make_rig(name, platform, oracle):
    """(platform, oracle, pose box in rad) of one of the three rigs (tests/_support/rigs.py)."""
    return clamp_rig(name, platform, oracle)


@pytest.fixture(params=RIGS)
def rig(request, platform, oracle):
    return _make_rig(request.param, platform, oracle)


ramp = st.fixed_dictionaries({
    "dir": direction,
    "start": st.floats(0.0, 1.1),          # fraction of the boundary distance the request starts at
    "seconds_to_edge": st.floats(0.3, 10.0),
    "overshoot": st.floats(1.0, 1.6),      # how far past the boundary the ramp goes
    "hold": st.integers(0, 60),
    "back": st.booleans(),
})


def _edge(platform, oracle, d, with_margin=True):
    """Distance t along d from neutral to the first pose outside a static limit (oracle bisection)."""
    lo, hi = 0.0, 1.0
    while all(v[0] >= 0 for v in oracle.slacks((platform.neutral_abs + hi * d)[None], with_margin).values()):
        hi *= 2
        if hi > 64:
            return None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = all(v[0] >= 0 for v in oracle.slacks((platform.neutral_abs + mid * d)[None], with_margin).values())
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def _requests(platform, oracle, r):
    t_edge = _edge(platform, oracle, r["dir"])
    if t_edge is None:
        return None, None
    n = max(2, int(r["seconds_to_edge"] / FDM_DT * (r["overshoot"] - r["start"]) + 1)) if r["overshoot"] > r["start"] else 2
    n = min(n, 900)
    s = np.linspace(r["start"], max(r["overshoot"], r["start"]), n)
    if r["hold"]:
        s = np.concatenate([s, np.full(r["hold"], s[-1])])
    if r["back"]:
        s = np.concatenate([s, s[::-1]])
    return s[:, None] * t_edge * r["dir"][None], t_edge


def _judge(platform, oracle, clamp, reqs, start=None):
    """Run the clamp and judge every output with the oracle; returns the outputs."""
    prev_L = oracle.lengths((platform.neutral_abs + (np.zeros(6) if start is None else start))[None])[0]
    vstep = platform.leg_max_speed_mps * FDM_DT
    out, L, acted = [], [], []
    for q in reqs:
        res = clamp.step(q)
        out.append(res.pose_offset.copy())
        L.append(res.lengths_m.copy())
        acted.append(res.limits)
    out, L = np.array(out), np.array(L)
    P = platform.neutral_abs + out
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(L))
    for k, v in oracle.slacks(P, with_margin=True).items():
        worst = int(np.argmin(v))
        assert v[worst] >= -1e-12, f"{k} violated by {-v[worst]:.3g} at step {worst} (request {reqs[worst]})"
    Lo = oracle.lengths(P)
    assert np.max(np.abs(Lo - L)) < 1e-12                         # the leg targets are the IK of the pose
    steps = np.abs(np.diff(np.vstack([prev_L, Lo]), axis=0))
    assert steps.max() <= vstep + 1e-12, f"leg step {steps.max():.6g} m > {vstep:.6g} m"
    return out, acted


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(r=ramp)
def test_slow_ramps_into_a_limit_never_leave_it(rig, r):
    _ramp_case(rig, r, compiled=True)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(r=ramp)
def test_slow_ramps_through_the_numpy_clamp_path(rig, r):
    _ramp_case(rig, r, compiled=False)


def _ramp_case(rig, r, compiled):
    platform, oracle, box = rig
    reqs, t_edge = _requests(platform, oracle, r)
    if reqs is None:
        return
    clamp = make_clamp(platform, FDM_DT, box_rad=box, compiled=compiled)
    start = None
    # start where the request starts (the clamp already there), if the oracle finds it feasible
    # (reset refuses an infeasible start; with a ray that leaves and re-enters the feasible set the
    # bisected edge may lie beyond a first exit)
    if r["start"] < 0.98 and _feasible(platform, oracle, reqs[0]):
        start = reqs[0]
        clamp.reset(start)
    out, acted = _judge(platform, oracle, clamp, reqs, start)
    # once the request is well past the edge and held, the clamp holds the pose near the edge
    # (not where the leg-speed limit or the per-axis box acted: the one scales each leg's step, the
    # other clips one axis of the request, and either takes the pose off the ray, so the clamp may
    # stop at a feasible pose past the ray's exit: hypothesis found one 0.9 % past it, both paths
    # alike, feasible by the oracle)
    off_ray = any("leg_speed" in a or "box" in a for a in acted)
    if r["overshoot"] > 1.05 and r["hold"] >= 30 and not off_ray and not _reenters(platform, oracle, r, t_edge):
        k = int(np.argmax(np.linalg.norm(reqs, axis=1)))
        frac = np.linalg.norm(out[k]) / (t_edge * np.linalg.norm(r["dir"]))
        assert frac <= 1.0 + 1e-9


def _feasible(platform, oracle, pose_offset) -> bool:
    """Inside every static limit with the margins, by the oracle."""
    return all(v[0] >= 0 for v in oracle.slacks((platform.neutral_abs + pose_offset)[None], True).values())


def _reenters(platform, oracle, r, t_edge) -> bool:
    """Whether the ray is feasible again somewhere between its first exit and the overshoot: then
    the clamp, which searches from its last output towards the request, may rightly stop at a
    feasible pose past the first exit."""
    t = np.linspace(1.0 + 1e-6, r["overshoot"], 400) * t_edge
    P = platform.neutral_abs + t[:, None] * r["dir"][None]
    ok = np.all(np.array([v >= 0 for v in oracle.slacks(P, with_margin=True).values()]), axis=0)
    return bool(np.any(ok))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(a=ramp, b=ramp)
def test_two_ramps_at_once_meet_two_limits_and_stay_inside_both(rig, a, b):
    platform, oracle, box = rig
    ra, _ = _requests(platform, oracle, a)
    rb, _ = _requests(platform, oracle, b)
    if ra is None or rb is None:
        return
    n = max(len(ra), len(rb))
    pad = lambda r: np.vstack([r, np.repeat(r[-1:], n - len(r), axis=0)])  # noqa: E731
    reqs = pad(ra) + pad(rb)
    _judge(platform, oracle, WorkspaceClamp(platform, FDM_DT, box_rad=box), reqs)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(d=direction, amp=st.floats(0.01, 0.3), period_s=st.floats(0.5, 6.0), centre=st.floats(0.85, 1.15))
def test_slow_oscillation_about_a_boundary(rig, d, amp, period_s, centre):
    platform, oracle, box = rig
    t_edge = _edge(platform, oracle, d)
    if t_edge is None:
        return
    t = np.arange(int(2 * period_s / FDM_DT)) * FDM_DT
    s = centre + amp * np.sin(2 * np.pi * t / period_s)
    reqs = s[:, None] * t_edge * d[None]
    clamp = WorkspaceClamp(platform, FDM_DT, box_rad=box)
    start = reqs[0] if s[0] < 0.99 and _feasible(platform, oracle, reqs[0]) else None
    if start is not None:
        clamp.reset(start)
    _judge(platform, oracle, clamp, reqs, start)


@pytest.mark.parametrize("which,axis,sign,limit", [
    ("shipped", 0, 1, "hold_voltage"), ("shipped", 5, -1, "hold_voltage"), ("shipped", 2, 1, "stroke"),
    ("shipped", 2, -1, "stroke"), ("no_hold", 3, 1, "joint_angle"), ("no_hold", 0, -1, "joint_angle"),
    ("wide_cones", 5, 1, "leg_clearance"), ("wide_cones", 4, -1, "joint_angle")])
def test_a_20_s_ramp_along_one_axis_is_stopped_by_its_limit(platform, oracle, which, axis, sign, limit):
    """The washout's way into a limit: a slow ramp over 20 s. The limit that stops it is the one the
    oracle says lies first along that axis, the clamp reports it, and the pose ends at the edge."""
    platform, oracle, box = _make_rig(which, platform, oracle)
    d = AXES[axis] * SCALE[axis] * sign
    t_edge = _edge(platform, oracle, d)
    s = oracle.slacks((platform.neutral_abs + 1.0001 * t_edge * d)[None], True)
    first = min(s, key=lambda k: s[k][0])
    assert first == limit, s
    reqs = np.linspace(0, 2.0, 2400)[:, None] * t_edge * d[None]
    clamp = WorkspaceClamp(platform, FDM_DT, box_rad=box)
    out, acted = _judge(platform, oracle, clamp, reqs)
    assert any(limit in a for a in acted)
    assert "leg_speed" not in {x for a in acted for x in a}               # slow enough: only the static limit acted
    # it got to the edge and stopped there (within the clamp's 3 grid refinements: 1/17^3 of the request)
    frac = np.linalg.norm(out[-1]) / np.linalg.norm(t_edge * d)
    assert 1.0 - 2.0 / 17 ** 3 <= frac <= 1.0 + 1e-9
    if oracle.G is not None:
        hv = oracle.hold_voltage(platform.neutral_abs + out)
        assert hv.max() <= platform.hold_voltage_limit_v * (1 + 1e-12)
