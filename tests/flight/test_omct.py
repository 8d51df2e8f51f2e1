"""OMCT: the harmonic fit, the input signals, the chain against the washout's transfer function
evaluated analytically (an independent oracle built from the YAML parameters with scipy's
ZOH discretisation), the platform's extra lag, limit flags and bad input."""

import math

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import signal

from motioncue.errors import ConfigError
from motioncue.flight import omct
from motioncue.flight.omct import TESTS, fundamental, input_signals, run_omct

LINEAR_WASHOUT = """\
algorithm: classical
g_mps2: 9.80665
surge: {gain: 0.5, limit_mps2: 20.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
sway:  {gain: 0.5, limit_mps2: 20.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
heave: {gain: 0.5, limit_mps2: 20.0, hp_omega_rad_s: 3.0, hp_zeta: 0.9, hp_break_rad_s: 0.4}
tilt: {enabled: true, lp_omega_rad_s: 2.0, lp_zeta: 1.0, rate_limit_deg_s: 1000.0, limit_deg: 40.0}
roll:  {gain: 0.5, limit_deg_s: 200.0, hp_omega_rad_s: 1.0, hp_zeta: 1.0, hp_break_rad_s: 0.0}
pitch: {gain: 0.6, limit_deg_s: 200.0, hp_omega_rad_s: 1.0, hp_zeta: 1.0, hp_break_rad_s: 0.0}
yaw:   {gain: 0.5, limit_deg_s: 200.0, hp_omega_rad_s: 1.5, hp_zeta: 0.8, hp_break_rad_s: 0.2}
"""
G = 9.80665
H_HEAD = 0.8
DT = omct.DT_FDM_S


def test_frequencies_are_the_standard_twelve():
    w = np.array(omct.FREQUENCIES_RAD_S)
    assert len(w) == 12
    assert w[0] == pytest.approx(0.1) and w[-1] == pytest.approx(15.849, rel=1e-4)
    assert np.allclose(np.diff(np.log10(w)), 0.2)
    assert [t.name for t in TESTS] == ["pitch", "roll", "yaw", "surge", "sway", "heave", "pitch_to_surge",
                                       "roll_to_sway", "surge_to_pitch", "sway_to_roll"]


def test_fundamental_recovers_amplitude_and_phase_despite_dc_and_harmonics():
    w = 1.7
    t = 3.3 + np.arange(0, 4 * 2 * np.pi / w, 1e-3)
    y = 0.4 + 2.0 * np.sin(w * t + 0.3) + 0.5 * np.sin(2 * w * t - 1.0)
    Y, resid = fundamental(t, y, w)
    # 2 sin(wt + 0.3) = Re(2 e^{j(0.3 - pi/2)} e^{jwt})
    assert abs(Y) == pytest.approx(2.0, rel=1e-4)
    assert np.angle(Y) == pytest.approx(0.3 - np.pi / 2, abs=1e-4)
    assert resid == pytest.approx(0.5 / np.sqrt(2), rel=1e-3)


def test_fit_uncertainty_flags_noise_and_an_unsettled_transient():
    rng = np.random.default_rng(7)
    w, n = 2.0, 4000
    t = np.arange(n) * (4 * 2 * np.pi / w) / n                      # four periods
    clean = 0.1 * np.sin(w * t + 0.4) + 0.02
    assert omct.relative_uncertainty(t, clean, w) < 1e-9
    est, gains = [], []
    for _ in range(300):
        y = clean + rng.normal(0.0, 0.5, n)
        gains.append(abs(fundamental(t, y, w)[0]))
        est.append(omct.relative_uncertainty(t, y, w))
    # the radial scatter of the fitted gain against the Rayleigh mean of the half-window difference
    assert 1.2533 * np.std(np.array(gains) / 0.1) == pytest.approx(np.mean(est), rel=0.2)
    decaying = 0.1 * np.sin(w * t) * (1 + 2 * np.exp(-t / 2.0))
    assert omct.relative_uncertainty(t, decaying, w) > 0.05
    assert omct.relative_uncertainty(t, np.zeros(n), w) is None


def test_rotation_input_rate_integrates_to_the_angle_sinusoid():
    test = TESTS[0]
    w, amp = 2.0, 0.05
    t, f, om, u = input_signals(test, w, amp, 20000, 1e-3, 5.0, G)
    assert np.allclose(f, [0.0, 0.0, -G])                 # specific force held at the trimmed 1 g
    assert np.all(om[:, [0, 2]] == 0) and np.array_equal(om[:, 1], u)
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * 1e-3)])
    late = t > 6.0
    assert np.allclose(angle[late], amp / w * np.sin(w * t[late]), atol=1e-7)


def _zoh(num, den, w):
    b, a, _ = signal.cont2discrete((num, den), DT, method="zoh")
    z = np.exp(1j * w * DT)
    return np.polyval(np.squeeze(b), z) / np.polyval(a, z)


def _hp2(omega, zeta):
    return [1.0, 2 * zeta * omega, omega ** 2]


def analytic(name: str, w: float, achieved: bool) -> complex:
    """The washout's transfer function for one test, evaluated from LINEAR_WASHOUT's numbers.

    The washout runs ZOH-discretised at the FDM rate (so its filters are evaluated at
    z = e^{jwT}); the translational channel sees the tilt of the previous sample (z^-1).
    Specific force at the head 0.8 m above the platform: f_x = (x + h theta)'' - g theta
    (cabin axes, small angles). ``achieved``: continuous derivatives (the plant's motion at
    1 kHz); else the central differences that score the FDM-rate commanded poses.
    """
    z = np.exp(1j * w * DT)
    D1 = 1j * w if achieved else (z - 1 / z) / (2 * DT)
    D2 = -w ** 2 if achieved else (z - 2 + 1 / z) / DT ** 2
    HP3 = _zoh([1.0, 0.0], np.polymul(_hp2(4.0, 1.0), [1.0, 0.5]), w)
    LP = _zoh([4.0], [1.0, 4.0, 4.0], w)
    ROT = _zoh([1.0, 0.0], _hp2(1.0, 1.0), w)
    if name == "pitch":
        return 0.6 * D1 * ROT
    if name == "yaw":
        return 0.5 * D1 * _zoh([1.0, 0.0, 0.0], np.polymul(_hp2(1.5, 0.8), [1.0, 0.2]), w)
    if name == "surge":
        return 0.5 * (D2 * HP3 * (1 - LP / z) + LP * (1 - H_HEAD * D2 / G))
    if name == "heave":
        return 0.5 * D2 * _zoh([1.0, 0.0], np.polymul(_hp2(3.0, 0.9), [1.0, 0.4]), w)
    if name == "surge_to_pitch":
        return D1 / (1j * w) * (0.5 / G) * LP
    if name == "pitch_to_surge":
        return 1j * w * (-0.6 * ROT) * (G * D2 * HP3 / z + H_HEAD * D2 - G)
    raise KeyError(name)


ORACLE_TESTS = ["pitch", "yaw", "surge", "heave", "surge_to_pitch", "pitch_to_surge"]


@pytest.fixture(scope="module")
def linear_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("omct")
    wyaml = d / "linear.yaml"
    wyaml.write_text(LINEAR_WASHOUT)
    # up to the controller's bandwidth (4 rad/s) and one frequency a decade below it
    freqs = [0.251, 0.631, 1.585, 3.981]
    rep = run_omct(None, wyaml, d / "out", tests=ORACLE_TESTS, frequencies=freqs, workers=2, plots=True,
                   settle_min_s=20.0, amplitude_scale=0.1)
    return rep, d / "out"


def _gain_phase_errors(H, ref):
    return abs(abs(H) / abs(ref) - 1), abs(math.degrees(np.angle(H / ref)))


def test_no_limit_acts_in_the_linear_run(linear_run):
    rep, _ = linear_run
    for t in rep["tests"]:
        assert not any(t["limits_hit"]), (t["name"], t["limits"])
        assert t["limit_violations"] == [0] * len(t["gain"])


@pytest.mark.parametrize("name", ORACLE_TESTS)
def test_commanded_response_equals_the_washout_transfer_function(linear_run, name):
    """Washout + clamp (no limit active) against the analytic TF: within 1 % and 1 deg up to the bandwidth."""
    rep, _ = linear_run
    t = next(x for x in rep["tests"] if x["name"] == name)
    assert max(t["frequencies_rad_s"]) <= rep["controller_bandwidth_rad_s"] * 1.0001
    for w, g, p in zip(t["frequencies_rad_s"], t["commanded_gain"], t["commanded_phase_deg"]):
        H = g * np.exp(1j * np.radians(p))
        eg, ep = _gain_phase_errors(H, analytic(name, w, achieved=False))
        assert eg < 0.01 and ep < 1.0, (name, w, eg, ep)


@pytest.mark.parametrize("name", ["pitch", "yaw", "surge", "surge_to_pitch", "pitch_to_surge"])
def test_achieved_response_equals_the_washout_transfer_function_well_below_the_bandwidth(linear_run, name):
    """The whole chain (IK, shaper, controller, plant, FK) adds < 1 % / 1 deg at bandwidth / 16."""
    rep, _ = linear_run
    t = next(x for x in rep["tests"] if x["name"] == name)
    w, g, p = t["frequencies_rad_s"][0], t["gain"][0], t["phase_deg"][0]
    H = g * np.exp(1j * np.radians(p))
    eg, ep = _gain_phase_errors(H, analytic(name, w, achieved=True))
    assert eg < 0.01 and ep < 1.0, (name, w, eg, ep)


def test_platform_adds_lag_that_grows_with_frequency(linear_run):
    """A causal tracking loop lags: IK + controller + plant add phase lag, more at higher frequency."""
    rep, _ = linear_run
    for name in ("pitch", "yaw", "surge"):
        lag = next(x for x in rep["tests"] if x["name"] == name)["extra_phase_lag_deg"]
        assert lag[-1] > 1.0 and lag[-1] > lag[0], (name, lag)
        assert all(x > -0.5 for x in lag), (name, lag)


def test_outputs_and_json_contract(linear_run):
    rep, out = linear_run
    assert (out / "omct.json").is_file() and (out / "omct_overview.png").is_file()
    for t in rep["tests"]:
        for key in ("name", "input", "output", "frequencies_rad_s", "gain", "phase_deg", "limits_hit"):
            assert key in t
        n = len(t["frequencies_rad_s"])
        assert len(t["gain"]) == len(t["phase_deg"]) == len(t["limits_hit"]) == len(t["extra_phase_lag_deg"]) == n
        assert (out / f"omct_{t['name']}.png").is_file()
    assert next(t for t in rep["tests"] if t["name"] == "surge_to_pitch")["gain_unit"] == "rad/(m/s^2)"


def test_acceleration_demand_beyond_the_shaper_is_flagged_and_is_where_the_chain_turns_nonlinear():
    """Paper rig, default amplitude: surge at 2.5 rad/s asks more leg acceleration than the
    voltage budget gives (17 mm/s^2 for any leg combination); 0.25 rad/s does not."""
    rep = run_omct(None, None, "/nonexistent/never-written", tests=["surge"], frequencies=[0.251, 2.512], workers=2,
                   plots=False, settle_min_s=10.0)
    t = rep["tests"][0]
    assert t["limits_hit"] == [False, True] and "shaper_accel" in t["limits"][1]
    assert abs(t["platform_gain"][0] - 1) < 0.02          # linear where nothing binds
    assert t["platform_gain"][1] > 2.0                    # the overshooting, accel-limited reference


def test_bad_input_is_refused_before_anything_runs(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(ConfigError, match="unknown OMCT test 'bogus'"):
        run_omct(None, None, out, tests=["bogus"])
    with pytest.raises(ConfigError, match="empty selection"):
        run_omct(None, None, out, tests=[])
    with pytest.raises(ConfigError, match="unknown platform 'nosuch'"):
        run_omct("nosuch", None, out)
    with pytest.raises(ConfigError, match="washout file not found: .*missing.yaml"):
        run_omct(None, tmp_path / "missing.yaml", out)
    bad = tmp_path / "bad.yaml"
    bad.write_text(LINEAR_WASHOUT.replace("gain: 0.6", "gian: 0.6"))
    with pytest.raises(ConfigError, match=r"washout\.pitch\.gian: unknown key .*bad.yaml"):
        run_omct(None, bad, out)
    assert not out.exists()


def test_cli_names_the_culprit(tmp_path):
    from motioncue.cli import main

    r = CliRunner().invoke(main, ["omct", "--test", "bogus", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "unknown OMCT test 'bogus'" in r.output


def test_cli_json(tmp_path):
    import json

    from motioncue.cli import main

    r = CliRunner().invoke(main, ["omct", "--test", "heave", "--frequency", "3.981", "--json", "--no-plots",
                                  "--workers", "1", "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    t = rep["tests"][0]
    assert t["name"] == "heave" and t["frequencies_rad_s"] == [3.981] and t["limits_hit"] == [False]
    assert rep == json.loads((tmp_path / "o" / "omct.json").read_text())
