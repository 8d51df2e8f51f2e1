"""Physics checks of the platform model builder and the nonlinear plant (stewart/physics.py)."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from motioncue.errors import ConfigError
from motioncue.stewart import _plant_kernels as pk
from motioncue.stewart import physics as ph

from _support.physics_rig import NEUTRAL, build, physics_dict

G = 9.80665
AXES = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def state_at(dx, twist=None, neutral=NEUTRAL):
    """Physical state at the pose neutral + [dp, dtheta] (dtheta: rotation vector in F)."""
    s = np.zeros(ph.NX)
    s[:3] = neutral[:3] + dx[:3]
    R = Rotation.from_rotvec(dx[3:]).as_matrix() @ ph.R_platform2base(*neutral[3:])
    q = Rotation.from_matrix(R).as_quat()        # x, y, z, w
    s[3], s[4:7] = q[3], q[:3]
    if twist is not None:
        s[7:] = twist
    return s


def pose_dev(s, neutral=NEUTRAL):
    """[dp, dtheta] of a physical state relative to neutral (inverse of state_at)."""
    R = ph.quat_to_R(s[3:7]) @ ph.R_platform2base(*neutral[3:]).T
    return np.concatenate([s[:3] - neutral[:3], Rotation.from_matrix(R).as_rotvec()])


# ----------------------------------------------------------------------------- closed forms
def test_drive_constants_closed_form(rig):
    a = rig.cfg.actuator
    ks = 2 * np.pi * a.gear_ratio / a.screw_lead_m
    assert rig.screw_rad_per_m == pytest.approx(ks, rel=1e-15)
    assert rig.reflected_mass_kg == pytest.approx(a.rotor_inertia_kg_m2 * ks ** 2, rel=1e-14)
    assert rig.ku_n_per_v == pytest.approx(a.efficiency * ks * a.torque_constant_nm_per_a / a.winding_resistance_ohm)
    back_emf = a.efficiency * ks ** 2 * a.torque_constant_nm_per_a * a.back_emf_v_s_per_rad / a.winding_resistance_ohm
    assert rig.damping_n_s_per_m == pytest.approx(back_emf + ks ** 2 * a.viscous_friction_nm_s_per_rad, rel=1e-14)
    assert rig.mass_kg == pytest.approx(1000.0 + 6 * 15.0)


def test_composite_body_parallel_axis():
    # point-mass legs at the platform joints move the CG down and add their parallel-axis terms
    pp = build(physics_dict(payload={"mass_kg": 100.0, "cg_m": [0, 0, 0.5], "inertia_kg_m2": [10, 10, 10]},
                            legs={"moving_mass_kg": 10.0}))
    cg = (100 * np.array([0, 0, 0.5]) + 10 * pp.platform_joints_m.sum(0)) / 160
    assert np.allclose(pp.cg_M_m, cg, atol=1e-15)
    # Izz about the CG (on the axis): 10 + 6 * 10 * rm^2
    rm2 = np.sum(pp.platform_joints_m[:, :2] ** 2, axis=1)
    assert pp.inertia_cg_M[2, 2] == pytest.approx(10 + 10 * rm2.sum(), rel=1e-12)


# ----------------------------------------------------------------------------- compiled == numpy
def test_compiled_plant_equals_numpy_reference(rig):
    ref = ph.NonlinearReference(rig)
    prm = rig.kernel_params()
    work = pk.make_work()
    rng = np.random.default_rng(7)
    for _ in range(20):
        s = state_at(rng.normal(0, [0.04, 0.04, 0.04, 0.08, 0.08, 0.08]), rng.normal(0, 0.3, 6))
        u = rng.normal(0, 200, 6)
        d_ref = ref.derivative(s, u)
        d_nb = np.zeros(ph.NX)
        pk.nl_derivative(s, np.clip(u, -rig.voltage_limit_v, rig.voltage_limit_v), *prm[:5], d_nb, work)
        assert np.max(np.abs(d_nb - d_ref)) <= 1e-12 * (1 + np.max(np.abs(d_ref)))
        s_ref = ref.step(s, u, 1e-3, 3)
        s_nb = s.copy()
        pk.nl_rk4(s_nb, np.clip(u, -rig.voltage_limit_v, rig.voltage_limit_v), 1e-3, 3, *prm[:5], work)
        assert np.max(np.abs(s_nb - s_ref)) <= 1e-13
    # the plant step: saturation, linear-model coordinates and measurement
    s = state_at(np.array([0.01, -0.02, 0.03, 0.02, -0.01, 0.05]), np.full(6, 0.05))
    xlin, y = np.zeros(12), np.zeros(6)
    H = np.zeros((6, 12))
    H[:, 1::2] = np.eye(6)
    s_nb = s.copy()
    pk.nl_plant_step(s_nb, xlin, y, H, np.full(6, 1e4), 1e-3, 2, *prm, work)
    s_ref = ref.step(s, np.full(6, rig.voltage_limit_v), 1e-3, 2)
    assert np.max(np.abs(s_nb - s_ref)) <= 1e-13
    L, Ld = ref.legs(s_ref)
    assert np.allclose(xlin[1::2], L - rig.neutral_lengths_m, atol=1e-14)
    assert np.allclose(xlin[0::2], Ld, atol=1e-13)
    assert np.array_equal(y, xlin[1::2])


def test_quaternion_matches_euler_convention():
    rng = np.random.default_rng(3)
    for _ in range(10):
        e = rng.uniform(-0.6, 0.6, 3)
        assert np.allclose(ph.quat_to_R(ph.quat_from_euler(*e)), ph.R_platform2base(*e), atol=1e-15)
        assert np.allclose(ph.euler_from_quat(ph.quat_from_euler(*e)), e, atol=1e-13)


# ----------------------------------------------------------------------------- statics
def test_static_leg_forces_balance_the_weight(rig):
    f = ph.static_leg_forces(rig, NEUTRAL)
    J = ph.twist_jacobian(rig.base_joints_m, rig.platform_joints_m, NEUTRAL)
    n = J[:, :3]
    # force balance: the legs carry the weight; moment balance about the CG (on the axis here)
    assert np.allclose(n.T @ f, [0, 0, rig.mass_kg * G], atol=1e-9)
    r = J[:, 3:]
    assert np.allclose(r.T @ f, 0.0, atol=1e-9)          # CG on the z axis: no moment about O
    # symmetric rig: every leg carries m g / (6 n_z) (independent closed form)
    assert np.allclose(f, rig.mass_kg * G / (6 * n[:, 2]), rtol=1e-12)
    assert np.all(f > 0)                                   # legs push


def test_hold_voltages_hold_the_nonlinear_plant(rig):
    lin = ph.linearise(rig)
    ref = ph.NonlinearReference(rig)
    assert np.allclose(lin.u0_v, ph.static_leg_forces(rig, NEUTRAL) / rig.ku_n_per_v, rtol=1e-14)
    s0 = ph.state_from_pose(NEUTRAL)
    assert np.max(np.abs(ref.derivative(s0, lin.u0_v)[7:])) < 1e-11
    # stays put for a second at the hold voltages (apart from the slow unstable tilt modes, seeded by rounding)
    prm = rig.kernel_params()
    work = pk.make_work()
    s = s0.copy()
    for _ in range(1000):
        pk.nl_rk4(s, lin.u0_v, 1e-3, 1, *prm[:5], work)
    assert np.max(np.abs(pose_dev(s))) < 1e-9
    # 1 % more voltage on every leg lifts the platform; 1 % less lowers it
    up = ref.derivative(s0, 1.01 * lin.u0_v)[9]
    down = ref.derivative(s0, 0.99 * lin.u0_v)[9]
    assert up > 0 > down
    # off neutral: the exact statics agree with the linear hold u0 + G dl for a small offset
    for k in range(6):
        dx = np.zeros(6)
        dx[k] = 1e-3
        s_off = state_at(dx)
        u_exact = np.linalg.solve(ph.twist_jacobian(rig.base_joints_m, rig.platform_joints_m, pose_abs_of(s_off)).T,
                                  -ph.gravity_wrench(rig, ph.quat_to_R(s_off[3:7]))) / rig.ku_n_per_v
        Aq, B6 = lin.A[0::2, 1::2], lin.B[0::2]
        du_lin = -np.linalg.solve(B6, Aq @ (lin.J @ dx))
        assert np.max(np.abs(u_exact - lin.u0_v - du_lin)) <= 0.01 * np.max(np.abs(du_lin)) + 1e-9


def pose_abs_of(s):
    return np.concatenate([s[:3], ph.euler_from_quat(s[3:7])])


def test_no_gravity_no_stiffness_no_hold(rig):
    g0 = rig.with_gravity(0.0)
    lin = ph.linearise(g0)
    assert np.max(np.abs(lin.Kg)) == 0.0
    assert np.max(np.abs(lin.u0_v)) == 0.0
    assert np.max(np.abs(lin.A[0::2, 1::2])) == 0.0
    # and with gravity the stiffness is there, negative (unstable) in some directions
    lin_g = ph.linearise(rig)
    assert np.max(np.abs(lin_g.Kg)) > 100.0
    assert np.max(np.linalg.eigvals(lin_g.A).real) > 0.1


def test_linear_model_equals_finite_differences_of_the_nonlinear_plant(rig):
    lin = ph.linearise(rig)
    A_pose, B_pose = lin.pose_matrices()
    ref = ph.NonlinearReference(rig)
    h = 1e-6
    A_fd = np.zeros((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = h
        plus = ref.derivative(state_at(e[:6], e[6:]), lin.u0_v)
        minus = ref.derivative(state_at(-e[:6], -e[6:]), lin.u0_v)
        A_fd[6:, j] = (plus[7:] - minus[7:]) / (2 * h)
    A_fd[:6, 6:] = np.eye(6)
    assert np.max(np.abs(A_fd - A_pose)) <= 1e-6 * np.max(np.abs(A_pose))
    B_fd = np.zeros((6, 6))
    s0 = ph.state_from_pose(NEUTRAL)
    for j in range(6):
        du = np.zeros(6)
        du[j] = 1.0
        B_fd[:, j] = (ref.derivative(s0, lin.u0_v + du)[7:] - ref.derivative(s0, lin.u0_v - du)[7:]) / 2
    assert np.allclose(B_fd, B_pose[6:], rtol=1e-9, atol=1e-12)
    # leg coordinates are the same model: A_leg = T A_pose T^-1 with T = blkdiag(J, J)
    T = np.zeros((12, 12))
    T[1::2, :6] = lin.J        # q = J dx
    T[0::2, 6:] = lin.J        # v = J xi
    assert np.allclose(lin.A, T @ A_pose @ np.linalg.inv(T), atol=1e-9 * np.max(np.abs(lin.A)))
    assert np.allclose(lin.B, T @ B_pose, atol=1e-12)


# ----------------------------------------------------------------------------- dynamics
@pytest.mark.parametrize("k", range(6))
def test_small_amplitude_response_equals_linear_model(rig, k):
    """An input that accelerates one axis alone (about 0.01 m/s^2 or rad/s^2), open loop, 0.5 s."""
    lin = ph.linearise(rig)
    A_pose, B_pose = lin.pose_matrices()
    B6 = lin.B[0::2]
    du = np.linalg.solve(B6, lin.J[:, k] * 0.01)
    dt, n = 1e-3, 500
    Ad = expm(np.block([[A_pose, B_pose], [np.zeros((6, 18))]]) * dt)
    Phi, Gam = Ad[:12, :12], Ad[:12, 12:]
    x_lin = np.zeros(12)
    s = ph.state_from_pose(NEUTRAL)
    prm = rig.kernel_params()
    work = pk.make_work()
    u = lin.u0_v + du
    lin_tr, nl_tr = np.zeros((n, 6)), np.zeros((n, 6))
    for i in range(n):
        x_lin = Phi @ x_lin + Gam @ du
        pk.nl_rk4(s, u, dt, 2, *prm[:5], work)
        lin_tr[i] = x_lin[:6]
        nl_tr[i] = pose_dev(s)
    peak = np.max(np.abs(lin_tr[:, k]))
    assert peak > 2e-4          # the axis moved (about 0.4 mm or 0.4 mrad: back-EMF damping limits it)
    # the excited axis within 1 % of its response; every other axis within 1 % of that response too
    # (the nonlinear plant couples axes at second order: surge lengthens legs quadratically -> heave)
    for j in range(6):
        scale = max(np.max(np.abs(lin_tr[:, j])), peak)
        assert np.max(np.abs(nl_tr[:, j] - lin_tr[:, j])) <= 0.01 * scale, (AXES[k], AXES[j])


def test_frictionless_unforced_conserves_energy(rig):
    """No gravity, no damping, open windings: kinetic energy (body + rotors) is conserved over 10 s."""
    g0 = rig.with_gravity(0.0)
    prm = g0.kernel_params(damping=False, drive=False)
    work = pk.make_work()
    ref = ph.NonlinearReference(g0, damping=False, drive=False)
    s = state_at(np.zeros(6), np.array([0.004, -0.003, 0.002, 0.006, -0.008, 0.01]))
    E0 = ref.energy(s)
    worst = 0.0
    Lmin, Lmax = np.inf, -np.inf
    for i in range(10000):
        pk.nl_rk4(s, np.zeros(6), 1e-3, 1, *prm[:5], work)
        if i % 100 == 99:
            worst = max(worst, abs(ref.energy(s) - E0) / E0)
            L, _ = ref.legs(s)
            Lmin, Lmax = min(Lmin, L.min()), max(Lmax, L.max())
    assert worst <= 1e-6
    assert g0.stroke_m[0] < Lmin and Lmax < g0.stroke_m[1]       # never touched an end stop
    assert np.max(np.abs(pose_dev(s)[:3])) > 0.01                   # it did move
    # with damping (back-EMF, shorted windings) the same motion loses energy
    ref_d = ph.NonlinearReference(g0)
    s2 = state_at(np.zeros(6), np.array([0.004, -0.003, 0.002, 0.006, -0.008, 0.01]))
    s2 = ref_d.step(s2, np.zeros(6), 0.1, 100)
    assert ref_d.energy(s2) < 0.5 * E0


def test_free_fall_converts_potential_to_kinetic_energy(rig):
    ref = ph.NonlinearReference(rig, damping=False, drive=False)
    s = ph.state_from_pose(NEUTRAL)
    E0 = ref.energy(s)
    s1 = ref.step(s, np.zeros(6), 0.15, 150)
    # it falls (slower than g t^2 / 2: the rotors spin up as the legs shorten) and the energy is kept
    assert s1[2] < s[2] - 0.01
    assert abs(ref.energy(s1) - E0) <= 1e-9 * rig.mass_kg * G * NEUTRAL[2]


def test_end_stop_holds_a_leg_driven_into_it(rig):
    ref = ph.NonlinearReference(rig)
    prm = rig.kernel_params()
    work = pk.make_work()
    s = ph.state_from_pose(NEUTRAL)
    # full voltage up on every leg for 1.5 s: the platform rises into the upper stops and stays there
    for _ in range(1500):
        pk.nl_rk4(s, np.full(6, rig.voltage_limit_v), 1e-3, 2, *prm[:5], work)
    L, Ld = ref.legs(s)
    hi = rig.stroke_m[1]
    assert np.all(L > hi - 1e-3) and np.all(L < hi + 0.01)
    assert np.max(np.abs(Ld)) < 1e-3
    # the stop only pushes: a leg inside the stroke feels no stop force, one outside is pushed back
    f = ref.stop_forces(np.array([hi - 0.01, hi + 0.01, rig.stroke_m[0] - 0.01, 0.9, 0.9, 0.9]),
                        np.array([0.0, -10.0, 0.0, 0, 0, 0]))
    assert f[0] == 0.0 and f[1] <= 0.0 and f[2] > 0.0 and np.all(f[3:] == 0.0)


def test_voltage_saturation(rig):
    prm = rig.kernel_params()
    work = pk.make_work()
    s1, s2 = ph.state_from_pose(NEUTRAL), ph.state_from_pose(NEUTRAL)
    x, y = np.zeros(12), np.zeros(6)
    H = np.zeros((6, 12))
    H[:, 1::2] = np.eye(6)
    u = np.array([1e3, -1e3, 400, -400, 10, 0])
    pk.nl_plant_step(s1, x, y, H, u, 1e-3, 2, *prm, work)
    pk.nl_plant_step(s2, x, y, H, np.clip(u, -320, 320), 1e-3, 2, *prm, work)
    assert np.array_equal(s1, s2)


# ----------------------------------------------------------------------------- symmetry
def test_symmetric_rig_heave_and_yaw_modes_decouple(rig):
    A_pose, B_pose = ph.linearise(rig).pose_matrices()
    heave, yaw = [2, 8], [5, 11]
    rest = [0, 1, 3, 4, 6, 7, 9, 10]
    tol = 1e-9 * np.max(np.abs(A_pose))
    for grp in (heave, yaw):
        others = [i for i in range(12) if i not in grp]
        assert np.max(np.abs(A_pose[np.ix_(grp, others)])) <= tol
        assert np.max(np.abs(A_pose[np.ix_(others, grp)])) <= tol
    # each is a mode pair of A: its 2x2 block's eigenvalues are eigenvalues of the whole model
    eig_all = np.linalg.eigvals(A_pose)
    for grp in (heave, yaw):
        for lam in np.linalg.eigvals(A_pose[np.ix_(grp, grp)]):
            assert np.min(np.abs(eig_all - lam)) < 1e-8 * max(1, abs(lam))
    # in leg coordinates heave is "all legs alike": an eigenvector of the stiffness, damping and input blocks
    lin = ph.linearise(rig)
    one = np.ones(6)
    for M in (lin.A[0::2, 1::2], lin.A[0::2, 0::2], lin.B[0::2]):
        w = M @ one
        assert np.allclose(w, w[0] * one, rtol=1e-9, atol=1e-12)
    # an off-axis CG couples heave with pitch (so the check above can fail)
    off = build(physics_dict(payload={"mass_kg": 1000.0, "cg_m": [0.2, 0.0, 0.4], "inertia_kg_m2": [600, 600, 800]}))
    A_off, _ = ph.linearise(off).pose_matrices()
    assert np.max(np.abs(A_off[np.ix_(heave, rest)])) > 1e-3 * np.max(np.abs(A_off))


# ----------------------------------------------------------------------------- refusals
def _write(tmp_path, data):
    import yaml

    p = tmp_path / "physics.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_negative_mass_refused_naming_key_and_file(tmp_path):
    p = _write(tmp_path, physics_dict(payload={"mass_kg": -5.0, "cg_m": [0, 0, 0.4], "inertia_kg_m2": [1, 1, 1]}))
    with pytest.raises(ConfigError, match=r"physics\.payload\.mass_kg: .*greater than 0.*physics\.yaml"):
        ph.load_physics(p)
    d = physics_dict(legs={"moving_mass_kg": -1.0})
    with pytest.raises(ConfigError, match=r"physics\.legs\.moving_mass_kg: .*physics\.yaml"):
        ph.load_physics(_write(tmp_path, d))


@pytest.mark.parametrize("key, value, match", [
    ("inertia_kg_m2", [100.0, 100.0, 500.0], "triangle inequality"),
    ("inertia_kg_m2", [100.0, -1.0, 100.0], "positive definite"),
])
def test_unphysical_inertia_refused(tmp_path, key, value, match):
    pay = {"mass_kg": 100.0, "cg_m": [0, 0, 0.4], "inertia_kg_m2": [100.0, 100.0, 100.0]}
    pay[key] = value
    with pytest.raises(ConfigError, match=rf"physics\.payload: .*{match}.*physics\.yaml"):
        ph.load_physics(_write(tmp_path, physics_dict(payload=pay)))


@pytest.mark.parametrize("key, value", [("efficiency", 1.2), ("winding_resistance_ohm", 0.0),
                                        ("screw_lead_m", -0.01), ("voltage_limit_v", 0.0)])
def test_unphysical_actuator_refused(tmp_path, key, value):
    d = physics_dict()
    d["actuator"] = dict(d["actuator"], **{key: value})
    with pytest.raises(ConfigError, match=rf"physics\.actuator\.{key}: .*physics\.yaml"):
        ph.load_physics(_write(tmp_path, d))


def test_leg_that_cannot_reach_neutral_refused():
    high = NEUTRAL.copy()
    high[2] = 1.2
    with pytest.raises(ConfigError, match=r"platform\.neutral_pose: leg 1 needs 1\.3\d+ m .*outside its stroke.*test-geometry"):
        build(neutral=high)


def test_singular_geometry_at_neutral_refused():
    # platform in the base plane: every leg horizontal, heave has no authority
    flat = NEUTRAL.copy()
    flat[2] = 0.0
    with pytest.raises(ConfigError, match=r"platform\.neutral_pose: the legs are singular at the neutral pose.*test-geometry"):
        build(neutral=flat, stroke=(0.1, 1.5))
