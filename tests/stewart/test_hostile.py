"""Hostile aircraft motion through the whole in-process chain never drives a leg outside a limit.

Judged by the independent oracle (tests/_support/oracle.py), not by the clamp's kernel: every clamped
pose inside every static limit (hold voltage included), and the legs' commanded references and
true lengths inside the stroke, speed and acceleration limits, the voltages inside 12 V.
"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncue.control.loop import ControlLoop
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.stewart.workspace import WorkspaceClamp

G = 9.80665
FDM_DT = 1.0 / 120.0

value = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.floats(-1000.0, 1000.0),
                  st.floats(-20.0, 20.0))
segment = st.tuples(st.lists(value, min_size=6, max_size=6), st.integers(1, 60))   # (f, omega) held for n steps


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(segment, min_size=1, max_size=6))
def test_arbitrary_aircraft_motion_keeps_every_leg_inside_its_limits(dsg, platform, oracle, segments):
    wo = make_washout(load_washout_config(), FDM_DT)
    clamp = WorkspaceClamp(platform, FDM_DT)
    clamp.reset()
    loop = ControlLoop(dsg, platform)
    loop.reset(platform.neutral_lengths_m)
    lo, hi = platform.stroke_bounds(with_margin=False)
    T = loop.T
    prev_r = loop.r + loop.neutral
    prev_v = np.zeros(6)
    for vals, n in segments:
        f = np.array(vals[:3])
        w = np.array(vals[3:])
        for _ in range(n):
            pose = wo.step(f, w)
            res = clamp.step(pose)
            s = oracle.slacks(platform.neutral_abs + res.pose_offset, with_margin=True)
            assert all(v[0] >= -1e-12 for v in s.values()), s
            for _ in range(8):
                u = loop.step(res.lengths_m)
                r = loop.r + loop.neutral
                assert np.all(np.isfinite(u)) and np.max(np.abs(u)) <= 12.0
                assert np.all(r >= lo) and np.all(r <= hi)
                v = (r - prev_r) / T
                assert np.max(np.abs(v)) <= platform.leg_max_speed_mps * (1 + 1e-6)
                assert np.max(np.abs(v - prev_v)) / T <= platform.leg_max_accel_mps2 * (1 + 1e-6)
                prev_r, prev_v = r, v
            L = loop.plant.leg_lengths_m
            assert np.all(np.isfinite(L)) and np.all(L >= lo) and np.all(L <= hi)
