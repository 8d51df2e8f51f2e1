"""Motion effects (cueing/effects.py): each effect's trigger, scaling, band, determinism, configuration."""

import math

import numpy as np
import pytest
import yaml

from motioncue.config import config_dir
from _support.reference import ReferenceEffects
from motioncue.cueing.effects import (AXES, EFFECT_NAMES, EffectsGenerator, RetunableEffects, add_effect, band_filter,
                                      load_effects_config)
from motioncue.cueing.fdm import EffectInputs
from motioncue.errors import ConfigError

DT = 1 / 120


def shipped():
    return yaml.safe_load((config_dir() / "effects.yaml").read_text())


def only(name, **changes):
    """The shipped config with only effect ``name`` (enabled), its section updated by ``changes``."""
    data = shipped()
    for n in EFFECT_NAMES:
        if n != name:
            data.pop(n, None)
    data[name]["enabled"] = True
    data[name].update(changes)
    return load_effects_config(data=data)


def inputs(**kw):
    e = EffectInputs()
    for k, v in kw.items():
        if k in ("gear_wow", "gear_compression_velocity_mps"):
            getattr(e, k)[:] = v
        else:
            setattr(e, k, v)
    return e


def offsets(gen, seq):
    """Offsets for a sequence of inputs (one compiled call)."""
    return gen.run(np.array([e.to_array() for e in seq]))[0]


def run(gen, seq):
    """Offsets and exact accelerations (m/s^2, rad/s^2) for a sequence of inputs, step by step."""
    off, acc = [], []
    for e in seq:
        off.append(gen.step(e).copy())
        acc.append(gen.acceleration())
    return np.array(off), np.array(acc)


# ---------------------------------------------------------------- configuration
def test_shipped_config_loads_with_engine_vibration_off():
    cfg = load_effects_config()
    assert cfg.engine_vibration is not None and not cfg.engine_vibration.enabled
    assert all(cfg.effect(n).enabled for n in EFFECT_NAMES if n != "engine_vibration")


@pytest.mark.parametrize("path,value,match", [
    (("runway_rumble", "gain"), 3.0, r"effects\.runway_rumble\.gain: .*less than or equal to 2"),
    (("stall_buffet", "amplitude", "z"), -1.0, r"effects\.stall_buffet\.amplitude\.z: .*greater than or equal to 0"),
    (("flap_buffet", "frequency_hz"), 45.0, r"effects\.flap_buffet\.frequency_hz: .*less than or equal to 30"),
    (("gear_kick", "bandwidth_hz"), 11.0, r"effects\.gear_kick: .*bandwidth_hz 11.0 must be <= 2 x frequency_hz"),
    (("runway", "roughness"), 1.5, r"effects\.runway\.roughness: .*less than or equal to 1"),
    (("touchdown_bump", "wobble"), 1.0, r"effects\.touchdown_bump\.wobble: unknown key"),
    (("stall_buffet", "amplitude", "heave"), 1.0, r"effects\.stall_buffet\.amplitude\.heave: unknown key"),
])
def test_bad_values_are_refused_naming_key_and_file(tmp_path, path, value, match):
    data = shipped()
    d = data
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    f = tmp_path / "effects.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=match) as ex:
        load_effects_config(f)
    assert str(f) in str(ex.value)


def test_a_frequency_above_a_quarter_of_the_fdm_rate_is_refused():
    cfg = only("engine_vibration", frequency_hz=20.0)
    EffectsGenerator(cfg, DT)                       # 120 Hz: up to 30 Hz
    with pytest.raises(ConfigError, match=r"effects\.engine_vibration\.frequency_hz: 20.0 Hz is above a quarter "
                                          r"of the FDM rate \(15 Hz\) \(my.yaml\)"):
        EffectsGenerator(cfg, 1 / 60, source="my.yaml")


def test_a_missing_file_and_a_non_mapping_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_effects_config(tmp_path / "nope.yaml")
    f = tmp_path / "list.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_effects_config(f)


# ---------------------------------------------------------------- the band filter
def test_band_filter_is_the_stated_transfer_function_with_its_stated_outputs():
    """Continuous D(s) = s^2 / (s^2 + 2 z w s + w^2)^3 at a few frequencies; c_acc is s^2 D exactly."""
    f0, bw = 8.0, 3.0
    A, B, Ad, Bd, c_disp, c_acc = band_filter(f0, bw, DT)
    w0, z = 2 * math.pi * f0, bw / (2 * f0)
    for f in (1.0, 5.0, 8.0, 13.0):
        s = 2j * math.pi * f
        H = c_disp @ np.linalg.solve(s * np.eye(6) - A, B[:, 0])
        assert H == pytest.approx(s ** 2 / (s ** 2 + 2 * z * w0 * s + w0 ** 2) ** 3, rel=1e-9)
        Ha = c_acc @ np.linalg.solve(s * np.eye(6) - A, B[:, 0])
        assert Ha == pytest.approx(s ** 2 * H, rel=1e-9)
    # relative degree 4: no feed-through into displacement, rate or acceleration
    assert abs(c_disp @ B[:, 0]) == 0 and abs(c_disp @ A @ B[:, 0]) == 0 and abs(c_acc @ B[:, 0]) == 0


def test_noise_effect_rms_acceleration_is_its_amplitude_at_intensity_one():
    """Rumble at full intensity (roughness 1, at or above the reference speed, every wheel down) for 400 s:
    the commanded acceleration of each axis has the configured RMS (one realisation over 400 s of a
    ~4 Hz wide band scatters by about 1.5 %: 5 % allowed)."""
    data = shipped()
    data["runway"]["roughness"] = 1.0
    cfg = load_effects_config(data=data)
    gen = EffectsGenerator(only_cfg(cfg, "runway_rumble"), DT)
    e = inputs(gear_wow=[True] * 3, ground_speed_mps=80.0)
    gen.run(np.array([e.to_array()] * 2400))        # settle
    acc = np.zeros((48000, 6))
    gen.run(np.array([e.to_array()] * 48000), acc_out=acc)
    amp = cfg.runway_rumble.amplitude
    for i, ax in enumerate(AXES):
        assert np.sqrt(np.mean(acc[:, i] ** 2)) == pytest.approx(getattr(amp, ax), rel=0.05, abs=1e-12), ax


def only_cfg(cfg, name):
    return cfg.model_copy(update={n: None for n in EFFECT_NAMES if n != name})


# ---------------------------------------------------------------- runway rumble
def test_rumble_is_zero_at_rest_and_in_the_air_and_grows_with_ground_speed():
    cfg = only("runway_rumble")
    n = 1200
    rest = offsets(EffectsGenerator(cfg, DT), [inputs(gear_wow=[True] * 3, ground_speed_mps=0.0)] * n)
    air = offsets(EffectsGenerator(cfg, DT), [inputs(gear_wow=[False] * 3, ground_speed_mps=70.0)] * n)
    assert not np.any(rest) and not np.any(air)
    ref = cfg.runway_rumble.reference_speed_mps
    rms = []
    base = offsets(EffectsGenerator(cfg, DT), [inputs(gear_wow=[True] * 3, ground_speed_mps=ref)] * n)
    for v in (2.0, 5.0, 10.0, 20.0, 30.0):
        off, acc = run(EffectsGenerator(cfg, DT), [inputs(gear_wow=[True] * 3, ground_speed_mps=v)] * n)
        # a linear filter on the same noise: the motion scales exactly with the intensity sqrt(v / v_ref)
        np.testing.assert_allclose(off, base * math.sqrt(v / ref), rtol=1e-9, atol=1e-15)
        rms.append(np.sqrt(np.mean(acc[:, 2] ** 2)))
    assert np.all(np.diff(rms) > 0)
    # above the reference speed it stays at full intensity; two wheels down: two thirds
    fast = offsets(EffectsGenerator(cfg, DT), [inputs(gear_wow=[True] * 3, ground_speed_mps=3 * ref)] * n)
    np.testing.assert_array_equal(fast, base)
    two = offsets(EffectsGenerator(cfg, DT), [inputs(gear_wow=[False, True, True], ground_speed_mps=ref)] * n)
    np.testing.assert_allclose(two, base * 2 / 3, rtol=1e-9, atol=1e-15)


# ---------------------------------------------------------------- touchdown bumps
def touchdown_oracle(wow: np.ndarray, min_air: int) -> list:
    """(step, gear) of every weight-on-wheels rising edge after at least min_air steps off the ground."""
    out = []
    air = np.zeros(3, int)
    for k in range(len(wow)):
        for g in range(3):
            if k and wow[k, g] and not wow[k - 1, g] and air[g] >= min_air:
                out.append((k, g))
            air[g] = 0 if wow[k, g] else air[g] + 1
    return out


def test_touchdown_bump_at_each_gears_touchdown_and_nowhere_else():
    """The shipped touchdown scenario, from JSBSim's gear data: a bump at each gear's contact after
    min_airborne_s in the air (mains, nose, the nose again after the derotation), none for the
    left main's chatter in the braking rollout, and the effect silent before, between and after."""
    from motioncue.cueing.fdm import FlightDynamics

    fdm = FlightDynamics("c172_approach_touchdown", effect_inputs=True)
    fdm.reset()
    rows = []
    try:
        while (s := fdm.step()) is not None:
            rows.append(s.effects.to_array())
    finally:
        fdm.close()
    rows = np.array(rows)
    cfg = only("touchdown_bump")
    gen = EffectsGenerator(cfg, DT)
    off, parts, active, _ = gen.run(rows)
    min_air = round(cfg.touchdown_bump.min_airborne_s / DT)
    want = touchdown_oracle(rows[:, 12:15] > 0.5, min_air)
    slots = ("nose", "left_main", "right_main")
    assert [(k, slots.index(d)) for k, e, d, _ in gen.events] == want
    assert {g for _, g in want} == {0, 1, 2} and len(want) >= 4
    # chatter (wheel off the ground for less than min_airborne_s) was there and gave no bump
    chatter = touchdown_oracle(rows[:, 12:15] > 0.5, 1)
    assert len(chatter) > len(want)
    # intensity: compression velocity at contact / reference sink rate
    for (k, e, d, inten) in gen.events:
        g = slots.index(d)
        assert inten == pytest.approx(min(max(rows[k, 15 + g], 0) / cfg.touchdown_bump.reference_sink_rate_mps, 1))
    first = want[0][0]
    assert not np.any(off[:first]) and np.any(off[first])
    # silent once rung down after the last bump, and where no bump is ringing
    ring = gen.ring_steps[EFFECT_NAMES.index("touchdown_bump")]
    quiet = np.ones(len(off), bool)
    for k, _ in want:
        quiet[k:k + ring] = False
    peak = np.max(np.abs(off))
    assert np.max(np.abs(off[quiet])) < 0.01 * peak
    assert not np.any(active[quiet, EFFECT_NAMES.index("touchdown_bump")])


@pytest.mark.parametrize("gear,signs", [(0, {"z": 1, "pitch": -1, "roll": 0}), (1, {"z": 1, "pitch": 1, "roll": 1}),
                                        (2, {"z": 1, "pitch": 1, "roll": -1})])
def test_each_gear_pushes_its_way(gear, signs):
    """First acceleration lobe: heave up for every gear; nose gear pitches nose up (platform pitch < 0),
    mains nose down; the left main rolls right (positive roll), the right main left. Peak heave =
    amplitude x sink rate / reference."""
    cfg = only("touchdown_bump")
    gen = EffectsGenerator(cfg, DT)
    v = 1.2
    air = [inputs()] * 120
    wow = [False] * 3
    wow[gear] = True
    cv = [0.0] * 3
    cv[gear] = v
    _, acc = run(gen, air + [inputs(gear_wow=wow, gear_compression_velocity_mps=cv)] + [inputs(gear_wow=wow)] * 240)
    acc = acc[120:]
    for ax, sgn in signs.items():
        a = acc[:, AXES.index(ax)]
        if sgn == 0:
            assert not np.any(a)
            continue
        lobe = a[np.flatnonzero(np.abs(a) > 0.05 * np.max(np.abs(a)))[0]]
        assert np.sign(lobe) == sgn
    want = cfg.touchdown_bump.amplitude.z * v / cfg.touchdown_bump.reference_sink_rate_mps
    assert np.max(np.abs(acc[:, 2])) == pytest.approx(want, rel=1e-9)


# ---------------------------------------------------------------- stall buffet
def test_stall_buffet_appears_only_above_its_angle_of_attack():
    cfg = only("stall_buffet")
    sb = cfg.stall_buffet
    n = 2400
    alpha = np.radians(np.linspace(0.0, 20.0, n))
    a_stall = 0.28                                    # the c172x's aero/alpha-max-rad
    gen = EffectsGenerator(cfg, DT)
    off, _, _, inten = gen.run(np.array([inputs(alpha_rad=a, alpha_stall_rad=a_stall, vc_mps=40.0).to_array()
                                         for a in alpha]))
    onset = a_stall - math.radians(sb.onset_margin_deg)
    below = alpha < onset
    assert not np.any(off[below]) and np.any(off[~below])
    want = np.clip((alpha - onset) / math.radians(sb.onset_margin_deg), 0, 1)
    np.testing.assert_allclose(inten[:, EFFECT_NAMES.index("stall_buffet")], want, atol=1e-12)
    # the buffet rises with alpha (RMS in successive windows above the onset)
    win = np.sqrt([np.mean(off[i:i + 240, 2] ** 2) for i in range(int(np.argmax(~below)) + 240, n - 240, 240)])
    assert np.all(np.diff(win[:3]) > 0)
    # below the minimum airspeed: none, whatever the angle
    slow = offsets(EffectsGenerator(cfg, DT), [inputs(alpha_rad=0.5, alpha_stall_rad=a_stall, vc_mps=5.0)] * 600)
    assert not np.any(slow)
    # an aircraft that defines no stall angle (737: 0) uses alpha_stall_default_deg
    g2 = EffectsGenerator(cfg, DT)
    e = [inputs(alpha_rad=a, alpha_stall_rad=0.0, vc_mps=80.0).to_array() for a in alpha]
    _, _, _, i2 = g2.run(np.array(e))
    onset2 = math.radians(sb.alpha_stall_default_deg - sb.onset_margin_deg)
    assert not np.any(i2[alpha < onset2, 2]) and np.all(i2[alpha > onset2 + 1e-3, 2] > 0)


# ---------------------------------------------------------------- buffets, kicks, engine
def test_surface_buffets_and_engine_scale_with_their_inputs():
    for name, lo, hi in (("flap_buffet", dict(flap_pos_norm=0.25, qbar_pa=2000.0), dict(flap_pos_norm=0.5, qbar_pa=2000.0)),
                         ("spoiler_buffet", dict(speedbrake_pos_norm=0.25, qbar_pa=1000.0),
                          dict(speedbrake_pos_norm=0.25, spoiler_pos_norm=0.25, qbar_pa=1000.0)),
                         ("engine_vibration", dict(engine_rpm=675.0), dict(engine_rpm=1350.0))):
        cfg = only(name)
        a = offsets(EffectsGenerator(cfg, DT), [inputs(**lo)] * 600)
        b = offsets(EffectsGenerator(cfg, DT), [inputs(**hi)] * 600)
        assert np.any(a)
        np.testing.assert_allclose(b, 2 * a, rtol=1e-9, atol=1e-15, err_msg=name)
        zero = offsets(EffectsGenerator(cfg, DT), [inputs()] * 600)
        assert not np.any(zero), name


def test_gear_kick_at_unlock_and_at_each_lock():
    cfg = only("gear_kick")
    pos = np.r_[np.ones(100), np.linspace(1, 0, 601), np.zeros(300), np.linspace(0, 1, 601), np.ones(300)]
    gen = EffectsGenerator(cfg, DT)
    gen.run(np.array([inputs(gear_pos_norm=p).to_array() for p in pos]))
    assert [(k, d) for k, _, d, _ in gen.events] == [(101, "unlock"), (701, "uplock"), (1002, "unlock"), (1602, "downlock")]
    fixed = offsets(EffectsGenerator(cfg, DT), [inputs(gear_pos_norm=1.0)] * 600)   # fixed gear: no kick
    assert not np.any(fixed)


# ---------------------------------------------------------------- determinism, causality, kernel
def random_inputs(n, seed=3):
    r = np.random.default_rng(seed)
    rows = np.zeros((n, 18))
    rows[:, 0] = np.abs(r.normal(30, 10, n))
    rows[:, 2] = 60.0
    rows[:, 3] = 3000.0
    rows[:, 4] = np.radians(10 + 3 * np.sin(np.arange(n) / 100))
    rows[:, 6] = 0.5
    rows[:, 8] = (np.arange(n) // 300) % 2
    rows[:, 9] = np.clip(np.sin(np.arange(n) / 200) * 2, 0, 1)
    rows[:, 10] = 2400.0
    rows[:, 12:15] = (np.arange(n)[:, None] // np.array([170, 230, 250])) % 2
    rows[:, 15:18] = np.abs(r.normal(0.5, 0.3, (n, 3)))
    return rows


def all_on(seed=0):
    data = shipped()
    data["engine_vibration"]["enabled"] = True
    data["seed"] = seed
    return load_effects_config(data=data)


def test_compiled_kernel_equals_the_numpy_step():
    rows = random_inputs(1500)
    a, b = EffectsGenerator(all_on(), DT), ReferenceEffects(all_on(), DT)
    oa, pa, aa, ia = a.run(rows)
    ob, pb, ab, ib = b.run(rows)
    assert np.max(np.abs(ob)) > 1e-4
    np.testing.assert_allclose(oa, ob, rtol=0, atol=1e-15)
    np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(aa, ab)
    np.testing.assert_array_equal(ia, ib)
    assert a.events == b.events and len(a.events) > 5


def test_step_by_step_equals_chunks_and_runs_are_reproducible():
    rows = random_inputs(1500)
    a = EffectsGenerator(all_on(), DT)
    chunked = np.vstack([a.run(rows[i:i + 256])[0] for i in range(0, len(rows), 256)])
    b = EffectsGenerator(all_on(), DT)
    stepped = np.array([b.step(EffectInputs.from_array(r)).copy() for r in rows])
    np.testing.assert_array_equal(chunked, stepped)
    b.reset()
    np.testing.assert_array_equal(b.run(rows)[0], stepped)       # reset: the same run again
    other = EffectsGenerator(all_on(seed=1), DT).run(rows)[0]
    assert not np.allclose(other, stepped)


def test_effects_are_causal():
    rows = random_inputs(1200)
    changed = rows.copy()
    changed[700:] = random_inputs(500, seed=9)
    a = EffectsGenerator(all_on(), DT).run(rows)[0]
    b = EffectsGenerator(all_on(), DT).run(changed)[0]
    np.testing.assert_array_equal(a[:700], b[:700])
    assert not np.array_equal(a[700:], b[700:])


def test_run_reports_the_exact_acceleration_of_each_step():
    rows = random_inputs(600)
    a = EffectsGenerator(all_on(), DT)
    acc = np.zeros((600, 6))
    a.run(rows, acc_out=acc)
    b = ReferenceEffects(all_on(), DT)
    want = []
    for r in rows:
        b.step(EffectInputs.from_array(r))
        want.append(b.acceleration())
    np.testing.assert_allclose(acc, want, rtol=0, atol=1e-12)
    assert np.max(np.abs(acc)) > 0.1


def test_one_effects_settings_do_not_change_anothers_motion():
    rows = random_inputs(1200)
    a = EffectsGenerator(all_on(), DT)
    a.run(rows)
    data = shipped()
    data["engine_vibration"]["enabled"] = True
    data["flap_buffet"]["frequency_hz"] = 9.0
    data["flap_buffet"]["gain"] = 0.3
    b = EffectsGenerator(load_effects_config(data=data), DT)
    _, pb, _, _ = b.run(rows)
    a.reset()
    _, pa, _, _ = a.run(rows)
    for e, name in enumerate(EFFECT_NAMES):
        if name != "flap_buffet":
            np.testing.assert_array_equal(pa[:, e], pb[:, e], err_msg=name)


def test_retune_changes_the_effects_without_a_jump():
    rows = random_inputs(2400)
    fx = RetunableEffects(all_on(), DT)
    out = []
    data = shipped()
    data["runway_rumble"].update(frequency_hz=12.0, gain=2.0)
    new = load_effects_config(data=data)
    for k, r in enumerate(rows):
        if k == 1200:
            fx.retune(new)
        out.append(fx.step(EffectInputs.from_array(r)).copy())
    out = np.array(out)
    d = np.abs(np.diff(out, axis=0))
    assert np.all(d[1198:1202] <= 1.5 * np.max(d[:1198], axis=0) + 1e-12)
    assert fx.retunes == 1 and not fx.ringing                # the old generator rang down and was dropped
    assert np.any(out[1200:] != 0)


def test_add_effect_keeps_the_washouts_pose_exactly_where_the_effect_is_zero():
    pose = np.array([-0.0, 0.1, -0.2, 0.0, -0.0, 1e-300])
    out = add_effect(pose, np.zeros(6), np.empty(6))
    assert np.array_equal(np.signbit(out), np.signbit(pose)) and np.array_equal(out, pose)
    out = add_effect(pose, np.array([0.0, 0.01, 0.0, -0.0, 0.02, 0.0]), np.empty(6))
    np.testing.assert_array_equal(out, [-0.0, 0.11, -0.2, 0.0, 0.02, 1e-300])
