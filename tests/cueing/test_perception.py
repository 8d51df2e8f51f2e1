"""Cue scoring's thresholds (cueing/perception.cue_quality): configured in deg/s, compared in rad/s.

Issue 24: a seeded bug that compared the canal thresholds' deg/s figures with rates in rad/s (a 3 deg/s
threshold taken as 3 rad/s, 57x too high) passed every perception test and was caught only by the
golden flight. The oracles here are the configured figures converted by hand (pi/180) and rate
pulses just under and over them, which the canals perceive at nearly their own size (the canal
model's gain is ~1 between 1/tau_L and 1/tau_S: a 2 s pulse peaks at 0.92 to 0.94 of its rate).
"""

import math

import numpy as np
import pytest

from motioncue.cueing.perception import W_AXES, cue_quality, load_perception

DT = 1.0 / 120.0
G = 9.80665


def _pulse_scores(pc, axis: int, rate_rad_s: float) -> tuple[dict, np.ndarray]:
    """cue_quality's scores of ``axis`` and its perceived aircraft rate (rad/s), for an aircraft rotating
    at ``rate_rad_s`` about ``axis`` for 2 s of 5 s, the simulator still."""
    n = 600
    t = np.arange(n) * DT
    ac_w = np.zeros((n, 3))
    ac_w[(t >= 1.0) & (t < 3.0), axis] = rate_rad_s
    still = np.tile([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (n, 1))
    scores, series = cue_quality(pc, t, np.zeros((n, 3)), ac_w, still, G)
    return scores[f"rate_{W_AXES[axis]}"], series["perc_ac_w"][:, axis]


@pytest.mark.parametrize("axis", range(3), ids=W_AXES)
def test_the_rate_thresholds_are_the_configured_deg_s_in_rad_s(axis):
    pc = load_perception()
    deg_s = getattr(pc.threshold_rate_deg_s, W_AXES[axis])
    thr = deg_s * math.pi / 180.0
    m, _ = _pulse_scores(pc, axis, 0.0)
    assert m["unit"] == "rad/s" and m["threshold"] == pytest.approx(thr, rel=1e-12)
    # just over the threshold: perceived above it (a missed cue, the simulator being still); just under: not
    over, perceived = _pulse_scores(pc, axis, 1.2 * thr)
    assert thr < np.max(perceived) < 1.2 * thr                        # the canal's peak gain: 0.92 to 0.94
    assert over["missed_cue_fraction"] > 0.1, over                    # 0.14 to 0.26
    under, perceived = _pulse_scores(pc, axis, 0.8 * thr)
    assert np.max(perceived) < thr and under["missed_cue_fraction"] == 0.0
    assert under["false_cue_fraction"] == over["false_cue_fraction"] == 0.0
