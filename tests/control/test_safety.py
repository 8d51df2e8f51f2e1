"""The controller's per-period safety policy, transport-free (control/safety.py)."""

import numpy as np
import pytest

from motioncue.control.loop import ControlLoop
from motioncue.control.plant import SimulatedPlant
from motioncue.control.safety import Action, SafetyPolicy
from motioncue.control.sequencer import FLAG_MEASUREMENT_LOST, Mode, SafetyConfig

T = 1e-3
UP = {"fdm", "washout", "kinematics"}


@pytest.fixture
def parts(dsg, platform):
    loop = ControlLoop(dsg, platform, simulate_plant=False)
    plant = SimulatedPlant(dsg.Phi, dsg.Gam, dsg.model.H, dsg.model.E, platform.neutral_lengths_m)
    plant.reset(plant.state_for_lengths(platform.parked_lengths_m))
    return loop, plant


def run(policy, plant, n, t0=0.0, *, target=None, measured=lambda k: True, **kw):
    """n periods; ``target`` = (pose, lengths) sent every 8th period; returns the decisions."""
    out = []
    for k in range(n):
        now = t0 + k * T
        fresh = target is not None and k % 8 == 0
        dec = policy.step(now, measured=measured(k), target_pose=target[0] if fresh else None,
                          target_lengths_m=target[1] if fresh else None,
                          target_time_s=now if fresh else policy.seq._last_target_t,
                          legs_now_m=plant.leg_lengths_m.copy(), **kw)
        if dec.u_v is not None:
            plant.step(dec.u_v.copy())
        out.append(dec)
    return out


def test_silent_until_the_first_measurement_and_a_stop_then_ends_at_once(parts):
    loop, plant = parts
    pol = SafetyPolicy(loop)
    d = pol.step(0.0, measured=False)
    assert d.action == Action.SILENT and d.u_v is None and not d.final
    d = pol.step(T, measured=False, stop_requested=True)
    assert d.action == Action.SILENT and d.final and any("stop requested" in e for e in d.events)


def test_raise_engage_on_the_published_lengths_and_park(parts, platform):
    loop, plant = parts
    pol = SafetyPolicy(loop)
    decs = run(pol, plant, 8000, alive=UP)
    assert decs[0].mode == Mode.RAISING and decs[-1].mode == Mode.READY
    np.testing.assert_allclose(plant.leg_lengths_m, platform.neutral_lengths_m, atol=1e-3)
    pose = np.array([0.003, 0.0, 0.01, 0.0, -0.04, 0.0])
    lengths = platform.joints.lengths((platform.neutral_abs + pose)[None])[0] + 1e-9   # marked: not IK's own
    decs = run(pol, plant, 4000, 8.0, target=(pose, lengths), alive=UP)
    assert decs[-1].mode == Mode.ENGAGED
    # after the re-engagement blend the goal IS the published lengths, not a recomputed IK
    assert np.array_equal(decs[-1].goal_m, lengths)
    # during the blend the goal is IK of a blended pose, strictly between neutral and the target
    mid = decs[200].goal_m
    assert np.all(np.minimum(platform.neutral_lengths_m, lengths) - 1e-12 <= mid)
    assert np.all(mid <= np.maximum(platform.neutral_lengths_m, lengths) + 1e-12)
    assert not np.array_equal(mid, lengths)
    decs = run(pol, plant, 9000, 12.0, target=(pose, lengths), alive=UP, stop_requested=True)
    modes = [d.mode for d in decs]
    assert Mode.PARKING in modes
    last = next(i for i, d in enumerate(decs) if d.final)
    assert decs[last].mode == Mode.PARKED
    np.testing.assert_allclose(plant.leg_lengths_m, platform.parked_lengths_m, atol=1e-3)


def test_upstream_loss_fades_and_estop_descends_without_the_measurement_flag(parts, platform):
    loop, plant = parts
    pol = SafetyPolicy(loop)
    run(pol, plant, 8000, alive=UP)
    pose = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    lengths = platform.joints.lengths((platform.neutral_abs + pose)[None])[0]
    run(pol, plant, 3000, 8.0, target=(pose, lengths), alive=UP)
    decs = run(pol, plant, 100, 11.0, target=(pose, lengths), alive={"fdm", "washout"})    # kinematics gone
    assert decs[-1].mode == Mode.FADING
    d = pol.step(11.1, measured=True, estop=True, legs_now_m=plant.leg_lengths_m, alive=UP)
    assert d.mode == Mode.ESTOP and d.flags & FLAG_MEASUREMENT_LOST == 0 and d.action == Action.RUN
    assert np.array_equal(d.goal_m, platform.parked_lengths_m)
    assert any("E-STOP" in e for e in d.events)


def test_the_estop_stays_latched_until_an_explicit_release(parts, platform):
    """One e-stop message (estop=True) engages it; periods with no new message (estop=None) keep it:
    mode ESTOP, the goal the parked lengths, the platform descending to them, however fresh the cue
    targets and however alive the upstream stages. Only estop=False releases it (RAISING again).
    Issue 24: a policy that released it after one period passed every test; the oracle here is the
    platform's own parked lengths and the plant the commands drive."""
    loop, plant = parts
    pol = SafetyPolicy(loop)
    run(pol, plant, 8000, alive=UP)
    pose = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    lengths = platform.joints.lengths((platform.neutral_abs + pose)[None])[0]
    decs = run(pol, plant, 1000, 8.0, target=(pose, lengths), alive=UP)
    assert decs[-1].mode == Mode.ENGAGED
    first = run(pol, plant, 1, 9.0, target=(pose, lengths), alive=UP, estop=True)[0]
    assert first.mode == Mode.ESTOP and any("E-STOP engaged" in e for e in first.events)
    latched = run(pol, plant, 3000, 9.0 + T, target=(pose, lengths), alive=UP, estop=None)
    modes = {d.mode for d in latched}
    assert modes == {Mode.ESTOP}, f"the e-stop released itself: modes {sorted(m.name for m in modes)}"
    assert all(d.action == Action.RUN and d.flags == 0 for d in latched)
    assert all(np.array_equal(d.goal_m, platform.parked_lengths_m) for d in latched)
    assert not any(e for d in latched for e in d.events)
    np.testing.assert_allclose(plant.leg_lengths_m, platform.parked_lengths_m, atol=1e-3)   # descended
    released = run(pol, plant, 1, 12.0 + T, target=(pose, lengths), alive=UP, estop=False)[0]
    assert released.mode == Mode.RAISING and any("e-stop released" in e for e in released.events)


def test_lost_measurements_command_zero_volts_flagged_and_recover(parts, platform):
    loop, plant = parts
    cfg = SafetyConfig(measurement_timeout_s=0.05)
    pol = SafetyPolicy(loop, cfg)
    run(pol, plant, 100, alive=UP)
    decs = run(pol, plant, 100, 0.1, measured=lambda k: False, alive=UP)
    first_zero = next(i for i, d in enumerate(decs) if d.action == Action.ZERO)
    # 0 V once the newest measurement is older than the timeout, not before
    assert 0.1 + first_zero * T - 0.099 > 0.05 - 1e-9 and 0.1 + (first_zero - 1) * T - 0.099 <= 0.05 + 1e-9
    z = decs[first_zero]
    assert z.mode == Mode.ESTOP and z.flags == FLAG_MEASUREMENT_LOST and np.array_equal(z.u_v, np.zeros(6))
    assert any("lost" in e for e in z.events)
    # measurements return: the loop restarts from them (RAISING again, no jump in voltage)
    d = run(pol, plant, 5, 0.3, alive=UP)
    assert d[0].action == Action.RUN and d[0].mode == Mode.RAISING
    assert np.max(np.abs(d[0].u_v)) < 6.0


def test_lockstep_follows_the_published_lengths_from_the_first_period(parts, platform):
    loop, plant = parts
    plant.reset(plant.state_for_lengths(platform.neutral_lengths_m))
    pol = SafetyPolicy(loop, lockstep=True)
    pose = np.array([0.001, 0.0, 0.0, 0.0, 0.0, 0.0])
    lengths = platform.joints.lengths((platform.neutral_abs + pose)[None])[0]
    d = pol.step(0.0, measured=True, target_pose=pose, target_lengths_m=lengths, target_time_s=0.0,
                 legs_now_m=plant.leg_lengths_m)
    assert d.mode == Mode.ENGAGED and np.array_equal(d.goal_m, lengths)
    # the same commands as the loop alone driven by the lengths (the in-process path)
    ref = ControlLoop(loop.d, platform, simulate_plant=False)
    ref.reset(platform.neutral_lengths_m)
    u_ref = ref.step(lengths, platform.neutral_lengths_m)
    np.testing.assert_array_equal(d.u_v, u_ref)


def test_the_safety_section_is_validated_with_key_and_file(tmp_path):
    from motioncue.config import config_dir
    from motioncue.errors import ConfigError
    from motioncue.rig import load_design

    text = (config_dir() / "controller.yaml").read_text().replace("measurement_timeout_s: 0.25",
                                                                   "measurement_timeout_s: -1")
    text = text.replace("model: platform_model.yaml", f"model: {config_dir() / 'platform_model.yaml'}")
    p = tmp_path / "controller.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=r"controller\.safety\.measurement_timeout_s: .*-1.*controller\.yaml"):
        load_design(p)


@pytest.mark.parametrize("bad", [np.full(6, 3.7), np.full(6, np.nan), np.r_[np.full(5, 0.45), -1.0]])
def test_a_measurement_outside_the_stroke_is_a_sensor_fault_never_a_restart(parts, platform, bad):
    """Found by the two-host test under load: a plant that drifted to 3.7 m was taken as the legs' position
    and the loop restarted from it, commanding lengths far outside the stroke. Judged by the stroke itself."""
    loop, plant = parts
    pol = SafetyPolicy(loop, SafetyConfig(measurement_timeout_s=0.05))
    lo, hi = platform.stroke_bounds(with_margin=False)
    d = pol.step(0.0, measured=True, legs_now_m=bad, alive=UP)
    assert d.action == Action.SILENT and pol.bad_measurements == 1
    assert any("outside the stroke" in e for e in d.events)
    # after good measurements, a bad one is ignored; the loop goes to 0 V once the good one is stale
    run(pol, plant, 50, 0.1, alive=UP)
    decs = [pol.step(0.15 + k * T, measured=True, legs_now_m=bad, alive=UP) for k in range(100)]
    for dec in decs:
        if dec.action == Action.RUN:
            ref = loop.r + loop.neutral
            assert np.all(ref >= lo - 1e-9) and np.all(ref <= hi + 1e-9)
    assert decs[-1].action == Action.ZERO and decs[-1].flags == FLAG_MEASUREMENT_LOST


def test_the_plant_stage_legs_stop_at_their_ends_at_0_v():
    """The paper's model is open-loop unstable: at 0 V (a measurement loss) the linear plant's legs
    leave the stroke within seconds and every later measurement is implausible. The plant stage's
    plant (rig.make_plant: it stands in for hardware) has end stops; the oracle is the stroke itself
    and the free model's own divergence."""
    from motioncue.control.plant import SimulatedPlant
    from motioncue.rig import load_rig

    r = load_rig(platform="paper")
    pl, T = r.platform, r.design.T
    lo, hi = pl.stroke_bounds(with_margin=False)
    stage, free = r.make_plant(0.0, 0), SimulatedPlant.for_model(r.design.model, T, pl.neutral_lengths_m)
    start = stage.state_for_lengths(pl.neutral_lengths_m + 1e-4 * np.array([1, -1, 1, -1, 1, -1]))
    stage.reset(start)
    free.reset(start)
    Ls, Lf = [], []
    for _ in range(round(8.0 / T)):
        stage.step(np.zeros(6))
        free.step(np.zeros(6))
        Ls.append(stage.leg_lengths_m.copy())
        Lf.append(free.leg_lengths_m.copy())
    Ls, Lf = np.array(Ls), np.array(Lf)
    assert Lf.min() < lo - 0.01 or Lf.max() > hi + 0.01              # without stops: out of the stroke
    assert Ls.min() >= lo - 1e-12 and Ls.max() <= hi + 1e-12           # with them: never
    on_stop = (np.abs(Ls[-1] - lo) < 1e-9) | (np.abs(Ls[-1] - hi) < 1e-9)
    assert on_stop.any()                                               # and resting on one
    v = stage.leg_rates_mps
    assert np.all(v[np.abs(Ls[-1] - lo) < 1e-9] >= -1e-12) and np.all(v[np.abs(Ls[-1] - hi) < 1e-9] <= 1e-12)
    # inside the stroke the stops change nothing: the same steps as the free model
    stage.reset(start)
    free.reset(start)
    for _ in range(50):
        assert np.array_equal(stage.step(np.full(6, 0.5)), free.step(np.full(6, 0.5)))
