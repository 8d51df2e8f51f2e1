"""Integral action on the measured leg lengths (issue 12.1): eigenvalues kept, zero steady error on a wrong plant."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from motioncue.cli import main
from motioncue.control import analysis as an
from motioncue.control.loop import ControlLoop
from motioncue.control.model import RATE_STATES
from motioncue.control.plant import PlantError, SimulatedPlant
from motioncue.errors import MotioncueError
from motioncue.flight.paper import EXPERIMENTS, run_experiment
from motioncue.lti import zoh
from _support.reference import make_loop


@pytest.fixture(scope="module")
def L(dsg):
    return an.observer_gain(dsg)


def _match(got, want):
    C = np.abs(np.asarray(got)[:, None] - np.asarray(want)[None, :])
    i, j = linear_sum_assignment(C)
    return float(C[i, j].max())


def test_running_loop_eigenvalues_are_the_placed_ones_plus_the_observers(dsg, L):
    """Nominal plant: eig(loop) = exp(lambda_requested T) u eig((I - L H) Phi), for the loop WITH the observer."""
    M, _ = an.loop_map(dsg, L)
    assert M.shape == (30, 30)
    placed = np.exp(dsg.eig_requested * dsg.T)
    obs = np.linalg.eigvals((np.eye(12) - L @ dsg.model.H) @ dsg.Phi)
    assert _match(np.linalg.eigvals(M), np.concatenate([placed, obs])) < 1e-9
    # the same for the paper's full-state loop, and the old integral (on E x_hat) had them too
    assert _match(np.linalg.eigvals(an.loop_map(dsg, None)[0]), placed) < 1e-9
    Mold, _ = an.loop_map(dsg, L, integral="estimate")
    assert _match(np.linalg.eigvals(Mold), np.concatenate([placed, obs])) < 1e-9
    # and in continuous terms they are the requested -4, -6, -8 rad/s, six times each
    lam = np.log(np.linalg.eigvals(an.loop_map(dsg, None)[0]).astype(complex)) / dsg.T
    assert _match(lam, dsg.eig_requested) < 1e-6


def test_decoupling_unchanged_with_the_observer(dsg):
    """A reference step on one leg moves only that leg (observer, nominal plant, no shaping)."""
    loop = ControlLoop(dsg, pl := _platform(dsg), shaping=False)
    loop.reset(pl.neutral_lengths_m)
    target = pl.neutral_lengths_m.copy()
    target[2] += 1e-3
    worst = 0.0
    for _ in range(8000):
        loop.step(target)
        dev = loop.plant.leg_lengths_m - pl.neutral_lengths_m
        worst = max(worst, float(np.max(np.abs(np.delete(dev, 2)))))
    assert abs(loop.plant.leg_lengths_m[2] - target[2]) < 1e-9
    assert worst < 1e-9


def _platform(d):
    from motioncue.rig import platform_for

    return platform_for(d)


def _state_after_step(loop):
    """The analysis state [x_k, x_hat_k, z_k] once a step has applied u_{k-1}: x_hat_k is the update
    the next period will make from (y_k, u_{k-1}) (noise-free y_k = H x_k)."""
    o = loop.observer
    xp = o.Phi @ o.x + o.Gam @ loop.u
    return np.concatenate([loop.plant.x, xp + o.L @ (loop.plant.y - o.H @ xp), loop.ctrl.z])


@pytest.mark.parametrize("err", [PlantError(), PlantError(0.85, 1.15, (0.3, -0.2, 0.0, 0.5, 0.0, 0.1))])
@pytest.mark.parametrize("compiled", [False, True])
def test_the_analysed_map_is_what_the_loop_runs(dsg, platform, L, err, compiled):
    """Consecutive periods of ControlLoop (no shaping, unsaturated) satisfy s+ = M s + b exactly."""
    r = np.array([2e-3, -1e-3, 0.5e-3, 0.0, 1e-3, -2e-3])
    Phi_p, Gam_p = an.plant_matrices(dsg, err.b_scale, err.stiffness_scale)
    M, b = an.loop_map(dsg, L, Phi_p, Gam_p, r, np.array(err.bias_v), feedforward=False)
    loop = make_loop(dsg, platform, shaping=False, compiled=compiled, plant_error=err)
    loop.reset(platform.neutral_lengths_m)
    loop.plant.x[:] = np.random.default_rng(1).normal(0, 1e-4, 12)
    loop.plant.measure()
    target = platform.neutral_lengths_m + r
    loop.step(target)
    s = _state_after_step(loop)
    for _ in range(50):
        loop.step(target)
        s_next = _state_after_step(loop)
        assert np.max(np.abs(loop.u)) < 12.0
        assert np.allclose(s_next, M @ s + b, rtol=0, atol=1e-12 * max(1.0, np.abs(s).max()))
        s = s_next


def _steady_error(d, L, Phi_p, Gam_p, r, bias, integral="measured"):
    M, b = an.loop_map(d, L, Phi_p, Gam_p, r, bias, integral=integral)
    if an.spectral_radius(M) >= 1.0:
        return None
    s = an.steady_state(M, b)
    return float(np.max(np.abs(r - d.model.E @ s[:12])))


def test_the_issue_mismatches_leave_no_steady_error_but_did_with_the_estimate(dsg, L):
    """Issue 12's table: bias 0.5 V on leg 1, B x 0.9, stiffness x 1.1 (steady state of the linear loop)."""
    r = np.array([3e-3, -2e-3, 1e-3, 2e-3, -1e-3, 0.0])
    cases = {"bias": (1.0, 1.0, [0.5, 0, 0, 0, 0, 0]), "b": (0.9, 1.0, [0] * 6), "stiffness": (1.0, 1.1, [0] * 6),
             "all": (0.9, 1.1, [0.5, 0, 0, 0, 0, 0])}
    for name, (bs, ks, bias) in cases.items():
        Phi_p, Gam_p = an.plant_matrices(dsg, bs, ks)
        new = _steady_error(dsg, L, Phi_p, Gam_p, r, np.array(bias, float))
        old = _steady_error(dsg, L, Phi_p, Gam_p, r, np.array(bias, float), integral="estimate")
        assert new is not None and new < 1e-9, name
        assert old is not None and old > 1e-5, name      # the former structure: tens of micrometres or more
    Phi_p, Gam_p = an.plant_matrices(dsg, 1.0, 1.0)
    old_bias = _steady_error(dsg, L, Phi_p, Gam_p, r, np.array([0.5, 0, 0, 0, 0, 0]), integral="estimate")
    assert 1e-4 < old_bias < 1e-3      # the issue measured 0.255 mm


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(b_rows=st.lists(st.floats(0.8, 1.2), min_size=6, max_size=6),
       k_rows=st.lists(st.floats(0.8, 1.2), min_size=6, max_size=6),
       r_mm=st.lists(st.floats(-5.0, 5.0), min_size=6, max_size=6))
def test_random_20_percent_plants_have_no_steady_error_wherever_stable(dsg, platform, L, b_rows, k_rows, r_mm):
    """B's acceleration rows and A's acceleration rows each scaled by its own factor in [0.8, 1.2]."""
    A = dsg.model.A.copy()
    A[RATE_STATES] *= np.array(k_rows)[:, None]
    B = dsg.model.B.copy()
    B[RATE_STATES] *= np.array(b_rows)[:, None]
    Phi_p, Gam_p = zoh(A, B, dsg.T)
    r = np.array(r_mm) * 1e-3
    M, b = an.loop_map(dsg, L, Phi_p, Gam_p, r)
    rho = an.spectral_radius(M)
    if rho >= 1.0:
        return
    s = an.steady_state(M, b)
    assert np.max(np.abs(r - dsg.model.E @ s[:12])) < 1e-6
    # the running loop (compiled, shaped references, feedforward) gets there too
    if rho ** 15000 < 1e-9:
        loop = ControlLoop(dsg, platform)
        loop.plant = SimulatedPlant(Phi_p, Gam_p, dsg.model.H, dsg.model.E, platform.neutral_lengths_m)
        loop.reset(platform.neutral_lengths_m)
        logs = [np.zeros((15000, 6)) for _ in range(3)]
        loop.run_periods(platform.neutral_lengths_m + r, 15000, *logs, 0)
        assert np.max(np.abs(loop.plant.leg_lengths_m - platform.neutral_lengths_m - r)) < 1e-6


def _all_final_errors(runs):
    return {(r["name"], r["mode"]): r["max_abs_final_error_vs_commanded_m"] for r in runs}


@pytest.mark.parametrize("err", [PlantError(bias_v=(0.5, 0, 0, 0, 0, 0)), PlantError(b_scale=0.9),
                                 PlantError(stiffness_scale=1.1)], ids=["bias", "b_scale", "stiffness"])
def test_paper_experiments_on_each_mismatch_end_on_the_commanded_target(dsg, platform, err):
    errs = _all_final_errors(run_experiment(e, m, dsg, platform, plant_error=err)
                             for e in EXPERIMENTS for m in ("paper", "saturated"))
    assert max(errs.values()) < 1e-6, errs


def test_paper_command_with_all_three_mismatches(tmp_path, capsys):
    with pytest.raises(SystemExit) as ex:
        main(["paper", "--out", str(tmp_path), "--json", "--plant-error", "bias_v_leg1=0.5",
              "--plant-error", "b_scale=0.9", "--plant-error", "stiffness_scale=1.1"])
    assert ex.value.code in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert len(out["experiments"]) == 6
    for r in out["experiments"]:
        assert r["plant_error"] == {"b_scale": 0.9, "stiffness_scale": 1.1, "bias_v": [0.5, 0, 0, 0, 0, 0]}
        assert r["max_abs_final_error_vs_commanded_m"] < 1e-6, (r["name"], r["mode"])
    assert json.loads((tmp_path / "paper.json").read_text())["experiments"] == out["experiments"]


def test_plant_error_parsing_and_refusals(capsys):
    e = PlantError.parse(["bias_v=0.25", "bias_v_leg3=-1", "b_scale=1.05"])
    assert e.bias_v == (0.25, 0.25, -0.75, 0.25, 0.25, 0.25) and e.b_scale == 1.05 and e.stiffness_scale == 1.0
    with pytest.raises(MotioncueError, match="unknown key 'gain'"):
        PlantError.parse(["gain=2"])
    with pytest.raises(MotioncueError, match="b_scale: not a number: 'x'"):
        PlantError.parse(["b_scale=x"])
    with pytest.raises(MotioncueError, match="expected KEY=VALUE"):
        PlantError.parse(["b_scale"])
    with pytest.raises(MotioncueError, match="stiffness_scale: must be > 0"):
        PlantError.parse(["stiffness_scale=0"])
    with pytest.raises(MotioncueError, match="bias_v_leg2: must be finite"):
        PlantError.parse(["bias_v_leg2=nan"])
    with pytest.raises(SystemExit) as ex:
        main(["paper", "--plant-error", "bias_v_leg7=1"])
    assert ex.value.code == 2
    assert "unknown key 'bias_v_leg7'" in capsys.readouterr().err


def test_bias_enters_the_plant_as_a_voltage(dsg, platform):
    """Open loop, 1 V of bias on leg 1 moves the plant exactly as 1 V commanded would."""
    a = SimulatedPlant.for_model(dsg.model, dsg.T, platform.neutral_lengths_m, PlantError(bias_v=(1, 0, 0, 0, 0, 0)))
    b = SimulatedPlant.for_model(dsg.model, dsg.T, platform.neutral_lengths_m)
    for _ in range(200):
        a.step(np.zeros(6))
        b.step(np.array([1.0, 0, 0, 0, 0, 0]))
    assert np.allclose(a.x, b.x, rtol=1e-12, atol=1e-15) and np.max(np.abs(a.x)) > 1e-6


def test_design_report_robustness(dsg, L):
    rb = dsg.report()["robustness"]
    lo, hi = rb["b_scale"]
    assert lo < 0.8 and hi > 1.2
    klo, khi = rb["stiffness_scale"]
    assert klo <= 0.8 and khi > 1.2
    # the edges are edges: stable just inside, unstable just outside (unless at the search limit)
    for key, (a, b_), limits in (("b", (lo, hi), an.B_SCALE_SEARCH), ("k", (klo, khi), an.STIFFNESS_SCALE_SEARCH)):
        for edge, out in ((a, -1), (b_, +1)):
            inside = edge - out * 1e-3
            args = (inside, 1.0) if key == "b" else (1.0, inside)
            assert an.spectral_radius(an.loop_map(dsg, L, *an.plant_matrices(dsg, *args))[0]) < 1.0
            if edge not in limits:
                outside = edge + out * 1e-3
                args = (outside, 1.0) if key == "b" else (1.0, outside)
                assert an.spectral_radius(an.loop_map(dsg, L, *an.plant_matrices(dsg, *args))[0]) > 1.0
