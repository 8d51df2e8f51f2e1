import numpy as np
import pytest

from motioncue.control.loop import ControlLoop
from motioncue.control.sequencer import SafetyConfig, Sequencer
from motioncue.service.wire import Mode

T = 1e-3


def run(seq, loop, n, pose_fn, *, estop_fn=lambda t: False, ok_fn=lambda t: True, t0=0.0, fresh_every=8):
    out, modes = [], []
    for k in range(n):
        t = t0 + k * T
        pose = pose_fn(t)
        fresh = pose is not None and k % fresh_every == 0
        goal, mode = seq.step(t, pose if fresh else None, t if fresh else seq._last_target_t,
                              estop=estop_fn(t), upstream_ok=ok_fn(t), legs_now=loop.plant.leg_lengths_m,
                              legs_speed=loop.plant.leg_rates_mps)
        loop.step(goal)
        out.append(loop.r + loop.neutral)
        modes.append(mode)
    return np.array(out), modes


@pytest.fixture
def rig(dsg, platform):
    loop = ControlLoop(dsg, platform)
    loop.reset(platform.parked_lengths_m)
    seq = Sequencer(platform, SafetyConfig())
    seq.reset(Mode.PARKED)
    return loop, seq


def _smooth_ok(platform, r):
    v = np.diff(r, axis=0) / T
    a = np.diff(v, axis=0) / T
    return np.max(np.abs(v)) <= platform.leg_max_speed_mps * (1 + 1e-6) and \
        np.max(np.abs(a)) <= platform.leg_max_accel_mps2 * (1 + 1e-6)


def test_soft_start_fade_reengage_estop_park(rig, platform):
    loop, seq = rig
    seq.start()
    cue = np.array([0.004, 0.0, 0.01, 0.0, -0.05, 0.0])
    # soft start: parked -> neutral, then READY
    r1, m1 = run(seq, loop, 8000, lambda t: None)
    assert m1[0] == Mode.RAISING and m1[-1] == Mode.READY
    assert np.max(np.abs(loop.plant.leg_lengths_m - platform.neutral_lengths_m)) < 1e-3
    # cue targets arrive: ENGAGED, reaching the cue pose
    r2, m2 = run(seq, loop, 6000, lambda t: cue, t0=8.0)
    assert Mode.ENGAGED in m2 and m2[-1] == Mode.ENGAGED
    L_cue = platform.joints.lengths((platform.neutral_abs + cue)[None])[0]
    assert np.max(np.abs(loop.plant.leg_lengths_m - L_cue)) < 1e-3
    # inputs stop: FADING to neutral within the fade time (plus shaping), then READY
    r3, m3 = run(seq, loop, 6000, lambda t: None, t0=14.0)
    assert m3[0] == Mode.ENGAGED and Mode.FADING in m3 and m3[-1] == Mode.READY
    assert np.max(np.abs(loop.plant.leg_lengths_m - platform.neutral_lengths_m)) < 1e-3
    # inputs return: ENGAGED again without a jump
    r4, m4 = run(seq, loop, 5000, lambda t: cue, t0=20.0)
    assert m4[-1] == Mode.ENGAGED
    # e-stop: controlled descent to parked
    r5, m5 = run(seq, loop, 12000, lambda t: cue, estop_fn=lambda t: True, t0=25.0)
    assert m5[-1] == Mode.ESTOP
    assert np.max(np.abs(loop.plant.leg_lengths_m - platform.parked_lengths_m)) < 1e-3
    # released: raises again, then re-engages
    r6, m6 = run(seq, loop, 12000, lambda t: cue, t0=37.0)
    assert m6[0] == Mode.RAISING and m6[-1] == Mode.ENGAGED
    # park at the end
    seq.request_park()
    r7, m7 = run(seq, loop, 12000, lambda t: cue, t0=49.0)
    assert m7[-1] == Mode.PARKED
    r = np.vstack([r1, r2, r3, r4, r5, r6, r7])
    assert _smooth_ok(platform, r)            # no jump anywhere, every transition shaped
    assert np.max(np.abs(loop.ctrl.u)) <= 12.0


def test_upstream_death_fades_even_with_fresh_looking_targets(rig):
    loop, seq = rig
    seq.reset(Mode.READY)
    loop.reset(loop.pl.neutral_lengths_m)
    cue = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    _, m = run(seq, loop, 3000, lambda t: cue)
    assert m[-1] == Mode.ENGAGED
    _, m = run(seq, loop, 3000, lambda t: cue, ok_fn=lambda t: False, t0=3.0)
    assert Mode.FADING in m and m[-1] == Mode.READY


def test_a_stop_during_an_estop_ends_once_parked_not_at_the_park_timeout(rig, platform):
    """An e-stop's descent with a stop asked for ends PARKED when the legs are parked and still (it waited
    out the 30 s park timeout in ESTOP before); without a stop the e-stop holds, parked or not."""
    loop, seq = rig
    seq.start()
    run(seq, loop, 8000, lambda t: None)                                   # raised: READY at neutral
    _, held = run(seq, loop, 8000, lambda t: None, estop_fn=lambda t: True, t0=8.0)
    assert set(held[1:]) == {Mode.ESTOP}                                   # parked, still ESTOP: no stop asked
    assert np.max(np.abs(loop.plant.leg_lengths_m - platform.parked_lengths_m)) < 1e-3
    seq.request_park()
    _, stopping = run(seq, loop, 10, lambda t: None, estop_fn=lambda t: True, t0=16.0)
    assert stopping[-1] == Mode.PARKED
    # mid-descent, a stop does not cut the descent short: ESTOP until the legs arrive
    loop2 = ControlLoop(loop.d, platform)
    loop2.reset(platform.neutral_lengths_m)
    seq2 = Sequencer(platform, SafetyConfig())
    seq2.reset(Mode.PARKED)
    seq2.start()
    run(seq2, loop2, 100, lambda t: None)
    seq2.request_park()
    _, m = run(seq2, loop2, 8000, lambda t: None, estop_fn=lambda t: True, t0=0.1)
    first_parked = m.index(Mode.PARKED)
    assert set(m[:first_parked]) == {Mode.ESTOP} and first_parked > 100
    assert np.max(np.abs(loop2.plant.leg_lengths_m - platform.parked_lengths_m)) < 1e-3
