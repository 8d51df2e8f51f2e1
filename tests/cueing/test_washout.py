"""Physics sign checks of the classical washout (platform frame: x fwd, y left, z up).

Every check runs on the numpy reference (tests/_support/reference.py, the specification) and on the
compiled kernel: the physics is asserted of each directly, not only through their equality.
"""

import numpy as np
import pytest

from motioncue.errors import ConfigError
from motioncue.stewart.frames import body_to_platform
from motioncue.stewart.kinematics import R_platform2base
from motioncue.cueing.washout import load_washout_config, make_washout  # noqa: F401
from motioncue.cueing.washout.classical import ClassicalWashout
from _support.reference import ReferenceWashout

G = 9.80665
DT = 1.0 / 120.0


#: every channel on, as the light-aircraft washout shipped before the paper-rig retune (issue 15): the
#: mechanics below are tested on it (the shipped config/washout/classical.yaml turns sway, roll and yaw
#: off and keeps the tilt small for the paper's rig, docs/cueing.md)
ALL_ON = ("sway.gain=0.3", "roll.gain=0.5", "yaw.gain=0.3", "pitch.hp_omega_rad_s=1.0", "tilt.lp_omega_rad_s=2.0",
          "tilt.rate_limit_deg_s=3.0", "tilt.limit_deg=12.0")


def mech_cfg():
    """The classical washout with every channel on (ALL_ON over the shipped file)."""
    return load_washout_config(overrides=ALL_ON)


@pytest.fixture(params=[False, True], ids=["numpy", "compiled"])
def wo(request):
    return (ClassicalWashout if request.param else ReferenceWashout)(mech_cfg(), DT)


def run(wo, f_body, w_body, seconds):
    wo.reset()
    n = int(seconds / DT)
    out = np.empty((n, 6))
    for k in range(n):
        fb = f_body(k * DT) if callable(f_body) else f_body
        wb = w_body(k * DT) if callable(w_body) else w_body
        out[k] = wo.step(np.asarray(fb, float), np.asarray(wb, float))
    return out


def test_frame_conversion_signs():
    # body x fwd, y right, z down -> platform x fwd, y left, z up
    assert np.allclose(body_to_platform(np.array([1.0, 2.0, 3.0])), [1.0, -2.0, -3.0])
    # an aircraft at rest reads f_z = -g in body axes: +g (up) in platform axes
    assert body_to_platform(np.array([0, 0, -G]))[2] == pytest.approx(G)


def test_aircraft_at_rest_leaves_platform_at_rest(wo):
    P = run(wo, [0, 0, -G], [0, 0, 0], 20)
    assert np.max(np.abs(P)) < 1e-12


def test_sustained_forward_force_tilts_nose_up_within_rate_limit_and_surge_washes_out(wo):
    fx = 2.0
    P = run(wo, [fx, 0, -G], [0, 0, 0], 40)
    cfg = mech_cfg()
    # nose-up in the y-left platform frame is a NEGATIVE pitch angle
    pitch = P[:, 4]
    assert pitch[-1] < 0
    R = R_platform2base(P[-1, 3], P[-1, 4], P[-1, 5])
    felt = R.T @ np.array([0, 0, G])           # gravity-supplied specific force in the cabin
    assert felt[0] > 0                         # points forward, like the aircraft's
    assert felt[0] == pytest.approx(cfg.surge.gain * fx, rel=1e-3)
    rate = np.abs(np.diff(pitch)) / DT
    assert np.max(rate) <= np.deg2rad(cfg.tilt.rate_limit_deg_s) * (1 + 1e-9)
    # surge: an onset cue in the right direction, then back to neutral
    assert np.max(P[:, 0]) > 1e-3
    assert abs(P[-1, 0]) < 1e-4


def test_tilt_rate_never_exceeds_limit_for_a_step(wo):
    cfg = mech_cfg()
    P = run(wo, [5.0, -3.0, -G], [0, 0, 0], 30)
    # pure tilt (no rotational input): pitch and roll rates bounded by the tilt-rate limit
    lim = np.deg2rad(cfg.tilt.rate_limit_deg_s)
    assert np.max(np.abs(np.diff(P[:, 4])) / DT) <= lim * (1 + 1e-9)
    assert np.max(np.abs(np.diff(P[:, 3])) / DT) <= lim * (1 + 1e-9)
    assert np.max(np.abs(P[:, 3:5])) <= np.deg2rad(cfg.tilt.limit_deg) + 1e-12


def test_sustained_yaw_rate_washes_out(wo):
    P = run(wo, [0, 0, -G], [0, 0, 0.2], 40)
    # body r > 0 (nose right) -> platform yaw (about z up) turns negative first
    assert np.min(P[:, 5]) < -1e-3
    assert abs(P[-1, 5]) < 1e-4


def test_roll_onset_sign_and_washout(wo):
    P = run(wo, [0, 0, -G], lambda t: [0.3 if t < 1.0 else 0.0, 0, 0], 30)
    # body p > 0 is right wing down; platform roll about x (fwd) with y left: same sign
    assert np.max(P[:, 3]) > 1e-3
    assert abs(P[-1, 3]) < 1e-3


def test_coordinated_turn_gives_little_lateral_cue(wo):
    """Roll into a 30 deg coordinated turn: f_y = 0 in body axes, sustained yaw rate."""
    V, phi_max, roll_time = 60.0, np.deg2rad(30), 3.0

    def phi(t):
        return phi_max * min(t / roll_time, 1.0)

    def f(t):
        return [0.0, 0.0, -G / np.cos(phi(t))]

    def w(t):
        p = phi_max / roll_time if t < roll_time else 0.0
        ph = phi(t)
        psidot = G * np.tan(ph) / V
        return [p, psidot * np.sin(ph), psidot * np.cos(ph)]

    P = run(wo, f, w, 40)
    felt_y = np.array([(R_platform2base(*p[3:]).T @ [0, 0, G])[1] for p in P])
    sway_acc = np.gradient(np.gradient(P[:, 1], DT), DT)
    lateral = felt_y + sway_acc
    assert np.max(np.abs(lateral)) < 0.6          # below ~0.06 g at the worst instant
    assert np.sqrt(np.mean(lateral[-1200:] ** 2)) < 0.05  # and gone once the turn is steady


def test_config_errors_name_key_and_file(tmp_path):
    text = open(load_washout_config.__globals__["default_washout_path"]()).read()
    p = tmp_path / "w.yaml"
    p.write_text(text.replace("hp_omega_rad_s: 4.0", "hp_omega_rad_s: -1.0", 1))
    with pytest.raises(ConfigError, match=r"washout\.surge\.hp_omega_rad_s: Input should be greater than 0, got -1\.0 \(.*w\.yaml\)"):
        load_washout_config(p)
    p.write_text(text + "bogus_key: 3\n")
    with pytest.raises(ConfigError, match=r"washout\.bogus_key: unknown key"):
        load_washout_config(p)
    p.write_text(text.replace("gain: 0.3,", "gain: lots,", 1))
    with pytest.raises(ConfigError, match=r"washout\.surge\.gain: .*'lots'"):
        load_washout_config(p)
    p.write_text("surge: [1, 2\n")
    with pytest.raises(ConfigError, match=r"malformed YAML in .*w\.yaml"):
        load_washout_config(p)
    p.write_text(text.replace("algorithm: classical", "algorithm: magic"))
    with pytest.raises(ConfigError, match=r"washout\.algorithm: unknown algorithm 'magic'"):
        load_washout_config(p)


def test_transport_config_loads_and_differs():
    from motioncue.config import config_dir

    a = load_washout_config()
    b = load_washout_config(config_dir() / "washout" / "transport.yaml")
    assert a != b and b.algorithm == "classical"


def test_live_retune_cross_fades_without_a_jump():
    from motioncue.config import config_dir
    from motioncue.cueing.washout import RetunableWashout

    a = mech_cfg()
    b = load_washout_config(config_dir() / "washout" / "transport.yaml")
    wo = RetunableWashout(a, DT, blend_time_s=2.0)
    poses = []
    for k in range(int(20 / DT)):
        if k == int(8 / DT):
            wo.retune(b)
        if k == int(9 / DT):
            wo.retune(a)                      # a second retune in the middle of a blend
        fx = 2.0 if k * DT > 1.0 else 0.0
        poses.append(wo.step(np.array([fx, 0.5 * np.sin(k * DT), -G]), np.array([0.0, 0.0, 0.05])).copy())
    P = np.array(poses)
    steps = np.abs(np.diff(P, axis=0))
    around = steps[int(7.9 / DT):int(11.5 / DT)].max(axis=0)
    normal = steps[int(2 / DT):int(7.5 / DT)].max(axis=0)
    assert np.all(around <= 3 * normal + 1e-9)   # no step out of the ordinary at the switches
    assert wo.retunes == 2 and wo.old is None    # blends finished, old filters dropped


def test_sustained_lateral_force_rolls_the_cabin_so_gravity_points_the_same_way(wo):
    """Body f_y > 0 (specific force to the right); the platform's y points left, so tilt coordination
    must make gravity in the cabin supply -gain * f_y along platform y."""
    fy = 1.5
    P = run(wo, [0, fy, -G], [0, 0, 0], 40)
    R = R_platform2base(P[-1, 3], P[-1, 4], P[-1, 5])
    felt = R.T @ np.array([0, 0, G])
    cfg = mech_cfg()
    assert felt[1] == pytest.approx(-cfg.sway.gain * fy, rel=1e-3)      # platform y is left: -f_y of the body
    assert np.min(P[:, 1]) < -1e-4                                      # the sway onset moves the cabin right (-y)
    assert abs(P[-1, 1]) < 1e-4


def test_heave_onset_follows_the_load_factor_and_washes_out(wo):
    """A pull-up (|f_z| > g in body axes, i.e. more than 1 g) lifts the platform first, then returns it."""
    P = run(wo, lambda t: [0, 0, -G * (1.3 if t > 1.0 else 1.0)], [0, 0, 0], 30)
    assert np.max(P[:, 2]) > 1e-3 and P[:, 2].min() > -0.5 * np.max(P[:, 2])
    assert abs(P[-1, 2]) < 1e-4
    assert np.max(np.abs(P[:, 3:])) < 1e-12                             # no rotation for a pure vertical cue


def test_pitch_rate_onset_sign(wo):
    """Body q > 0 is nose up; about the platform's y (left) axis nose up is a negative pitch."""
    P = run(wo, [0, 0, -G], lambda t: [0, 0.3 if t < 1.0 else 0.0, 0], 30)
    assert np.min(P[:, 4]) < -1e-3 and np.max(P[:, 4]) < 0.5 * -np.min(P[:, 4])
    assert abs(P[-1, 4]) < 1e-3


def test_limits_of_the_input_scaling_hold(wo):
    """Inputs far beyond the limits saturate: the onset is the same for 5 and 50 m/s^2 of surge force."""
    cfg = mech_cfg()
    a = run(wo, [cfg.surge.limit_mps2 / cfg.surge.gain * 1.01, 0, -G], [0, 0, 0], 3)
    b = run(wo, [50.0, 0, -G], [0, 0, 0], 3)
    assert np.allclose(a, b, atol=1e-12)
    c = run(wo, [0, 0, -G], [0, 0, np.deg2rad(cfg.yaw.limit_deg_s) / cfg.yaw.gain * 1.01], 3)
    d = run(wo, [0, 0, -G], [0, 0, 20.0], 3)
    assert np.allclose(c, d, atol=1e-12)


def test_nonfinite_inputs_hold_the_last_sample(wo):
    ref = run(wo, [1.0, 0, -G], [0, 0, 0.1], 2)
    wo.reset()
    out = []
    for k in range(int(2 / DT)):
        f = np.array([1.0, 0, -G]) if k % 5 else np.array([np.nan, 0, -G])
        w = np.array([0, 0, 0.1]) if k % 7 else np.array([0, np.inf, 0.1])
        if k == 0:
            f, w = np.array([1.0, 0, -G]), np.array([0, 0, 0.1])
        out.append(wo.step(f, w).copy())
    assert np.allclose(np.array(out), ref, atol=1e-12)
    assert wo.nonfinite_inputs == len([k for k in range(1, int(2 / DT)) if k % 5 == 0]) + \
        len([k for k in range(1, int(2 / DT)) if k % 7 == 0])
