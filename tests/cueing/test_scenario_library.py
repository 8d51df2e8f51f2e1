"""The scenario library (issue 29): each training manoeuvre's event happens in JSBSim's output.

Every shipped scenario is flown once in JSBSim (module fixture, with the motion effects' inputs:
ground speed, sink rate, angle of attack, engine speed) and the physics of its event is checked on
the samples the chain receives (SI, body axes x fwd, y right, z down, specific force at the pilot
with gravity: f_z = -9.81 at rest): a yaw kick of the right sign after an engine failure, the
deceleration of a rejected takeoff, the sink rate and vertical jolt of a hard landing, the angle of
attack at the lift peak and the recovery of a stall, the rms growth of turbulence by severity, ...
The thresholds sit well inside the measured values (in each test's docstring) and well outside
what the same flight without its event gives, so a script whose event no longer fires fails.

Then every shipped scenario flies on both rigs (paper and full-size profiles) through the fused
in-process chain (``motioncue fly --fast``), replaying the recorded aircraft motion (bit-identical
to flying JSBSim again: tests/cueing/test_fdm_recording.py), with 0 limit violations.
"""

from __future__ import annotations

import numpy as np
import pytest

from motioncue.cueing.fdm import RecordedFlight, list_scenarios

G = 9.80665
SHIPPED = [s.name for s in list_scenarios(include_jsbsim=False)]

#: the library: manoeuvre -> its c172x and 737 scenario (issue 29); the 737's stall is the
#: approach-to-stall flight shipped before the library
LIBRARY = {
    "engine failure": ("c172_engine_failure", "b737_engine_failure_v1"),
    "rejected takeoff": ("c172_rejected_takeoff", "b737_rejected_takeoff"),
    "crosswind landing": ("c172_crosswind_landing", "b737_crosswind_landing"),
    "stall": ("c172_stall", "b737_approach_stall_config"),
    "go-around": ("c172_go_around", "b737_go_around"),
    "taxi over rough ground": ("c172_taxi_rough", "b737_taxi_rough"),
    "turbulence light": ("c172_turbulence_light", "b737_turbulence_light"),
    "turbulence moderate": ("c172_turbulence_moderate", "b737_turbulence_moderate"),
    "turbulence severe": ("c172_turbulence_severe", "b737_turbulence_severe"),
    "hard landing": ("c172_hard_landing", "b737_hard_landing"),
}


class Flight:
    """A recorded scenario as arrays (SI): t, f (n,3), w (n,3), euler (n,3), ground, h, vc, and the
    effect inputs vg, sink, alpha, alpha_stall, rpm (piston) / n2 (turbine)."""

    def __init__(self, rec: RecordedFlight):
        st = rec.states
        self.rec = rec
        self.t = np.array([s.t_s for s in st])
        self.f = np.array([s.f_pilot_body_mps2 for s in st])
        self.w = np.array([s.omega_body_rad_s for s in st])
        self.euler = np.array([s.euler_rad for s in st])
        self.ground = np.array([s.on_ground for s in st])
        self.h = np.array([s.h_agl_m for s in st])
        self.vc = np.array([s.vc_mps for s in st])
        e = [s.effects for s in st]
        self.vg = np.array([x.ground_speed_mps for x in e])
        self.sink = np.array([x.sink_rate_mps for x in e])
        self.alpha = np.array([x.alpha_rad for x in e])
        self.alpha_stall = np.array([x.alpha_stall_rad for x in e])
        self.rpm = np.array([x.engine_rpm for x in e])
        self.n2 = np.array([x.engine_n2_pct for x in e])

    def between(self, t0: float, t1: float) -> np.ndarray:
        return (self.t >= t0) & (self.t < t1)

    @property
    def heading_deg(self) -> np.ndarray:
        """Heading unwrapped (deg)."""
        return np.degrees(np.unwrap(self.euler[:, 2]))


@pytest.fixture(scope="module")
def flights():
    cache: dict[str, Flight] = {}

    def get(name: str) -> Flight:
        if name not in cache:
            cache[name] = Flight(RecordedFlight.record(name, effect_inputs=True))
        return cache[name]

    return get


def _first(mask: np.ndarray) -> int:
    assert mask.any(), "the event never happened"
    return int(np.argmax(mask))


def test_the_library_is_shipped_listed_and_short():
    by = {s.name: s for s in list_scenarios(include_jsbsim=False)}
    for task, names in LIBRARY.items():
        for n in names:
            if n is None:
                continue
            assert n in by, (task, n)
            sc = by[n]
            assert sc.aircraft == ("c172x" if n.startswith("c172_") else "737"), n
            assert 10.0 <= sc.duration_s <= 90.0, (n, sc.duration_s)
            assert sc.description and len(sc.description) <= 110, (n, sc.description)
            assert f"({sc.duration_s:.0f} s)" in sc.description, (n, sc.description)   # the one-line says how long


def test_c172_engine_failure_thrust_loss_yaw_kick_and_glide(flights):
    """Measured: magnetos off at 300 ft (13.5 s): f_x 1.53 -> -0.4 m/s^2, rpm 2690 -> 0, yaw left
    (r -0.026 rad/s: the loss of the propeller's torque and slipstream, the nose-down pitch's
    gyroscopic yaw), pitch 8.9 -> -3.4 deg, climb +12 -> -11 ft/s."""
    f = flights("c172_engine_failure")
    i = _first(f.h >= 300 * 0.3048)
    t0 = f.t[i]
    before, after = f.between(t0 - 3, t0), f.between(t0 + 1, t0 + 4)
    assert f.f[before, 0].mean() - f.f[after, 0].mean() > 1.3             # surge: the thrust is gone
    assert f.rpm[f.between(t0 + 8, t0 + 12)].max() < 0.2 * f.rpm[before].mean()
    kick = f.between(t0, t0 + 3)
    assert f.w[kick, 2].min() < -0.015                                     # yaw left
    assert abs(f.w[kick, 2]).max() > 10 * abs(f.w[before, 2]).max()
    assert np.degrees(f.euler[before, 1]).mean() > 7.0                     # climbing attitude
    assert np.degrees(f.euler[f.t > t0 + 10, 1]).max() < -2.0              # glide attitude
    assert f.sink[f.t > t0 + 10].min() > 2.0                               # descending


def test_b737_engine_failure_at_v1_yaws_toward_the_dead_engine_and_the_rudder_stops_it(flights):
    """Measured: engine 0 (left) fails at 130 KCAS (5.4 s): r -0.047 rad/s (yaw left, toward the
    dead engine), f_y -1.9 m/s^2 (the sideways kick), heading 90 -> 84.7 deg; 1 s later the rudder
    stops the yaw (|r| under 0.011 rad/s 4 s on, a quarter of the kick); lift-off and a one-engine climb."""
    f = flights("b737_engine_failure_v1")
    i = _first(f.vc >= 130 * 0.514444)
    t0 = f.t[i]
    kick = f.between(t0, t0 + 2)
    assert f.w[kick, 2].min() < -0.03                                      # yaw toward the left (dead) engine
    assert f.f[kick, 1].min() < -1.0                                       # lateral kick
    assert f.f[f.between(t0 - 2, t0), 0].mean() - f.f[f.between(t0 + 1, t0 + 3), 0].mean() > 1.2
    assert abs(f.w[f.between(t0 + 4, t0 + 8), 2]).max() < 0.3 * -f.w[kick, 2].min()   # the rudder stopped it
    hdg = f.heading_deg
    assert 80.0 < hdg[f.t > t0].min() < 88.0                               # yawed, then held
    assert not f.ground[-1] and f.sink[-120:].mean() < -1.0                # airborne, climbing on one engine


@pytest.mark.parametrize("name,min_decel", [("c172_rejected_takeoff", 3.0), ("b737_rejected_takeoff", 5.0)])
def test_rejected_takeoff_brakes_hard_to_a_stop(flights, name, min_decel):
    """Measured: c172x from 23 m/s to rest in 6 s (3.8 m/s^2, f_x down to -6.3); 737 from 62 m/s to
    rest in 10 s (6.5 m/s^2, 0.66 g). The deceleration is the ground speed's slope over 1 s."""
    f = flights(name)
    assert f.ground.all()                                                  # never left the runway
    k = 120
    decel = -(f.vg[k:] - f.vg[:-k]) / (f.t[k:] - f.t[:-k])
    assert decel.max() > min_decel, decel.max()
    i = int(np.argmax(f.vg))
    assert f.vg[i] > 20.0 and f.vg[-1] < 0.5                               # fast, then stopped
    assert f.f[i:, 0].min() < -min_decel                                   # the braking's surge cue


@pytest.mark.parametrize("name,min_g", [("c172_hard_landing", 2.5), ("b737_hard_landing", 2.5)])
def test_hard_landing_sinks_fast_and_jolts_vertically(flights, name, min_g):
    """Measured: c172x touches down sinking 3.5 m/s, f_z -34.6 m/s^2 (3.5 g); 737 3.8 m/s, -30.5
    (3.1 g). A normal touchdown (c172_approach_touchdown) reads about 1.3 g."""
    f = flights(name)
    i = _first(f.ground)
    assert f.sink[max(0, i - 30):i].max() > 3.0                            # past a hard-landing inspection's 3 m/s
    jolt = f.between(f.t[i] - 0.05, f.t[i] + 0.5)
    assert -f.f[jolt, 2].max() < 1.2 * G                                   # ... and what it rebounds to
    assert -f.f[jolt, 2].min() > min_g * G, f.f[jolt, 2].min() / G
    normal = flights("c172_approach_touchdown")
    j = _first(normal.ground)
    assert -normal.f[normal.between(normal.t[j] - 0.05, normal.t[j] + 0.5), 2].min() < 2.0 * G


def test_c172_stall_reaches_the_lift_peak_drops_the_nose_and_recovers(flights):
    """Measured: alpha 15.8 deg against the c172x's alpha-max 16.0 deg at full aft elevator; the
    recovery pushes (f_z -3.2 m/s^2, pitch 19 -> -20 deg), then level at 45 m/s."""
    f = flights("c172_stall")
    a_max = f.alpha_stall[0]
    assert a_max == pytest.approx(np.radians(16.0), abs=0.01)
    i = int(np.argmax(f.alpha))
    assert f.alpha[i] > 0.96 * a_max, (np.degrees(f.alpha[i]), np.degrees(a_max))
    assert f.vc[i] < 0.5 * f.vc[0]                                          # slow: 40 % of the cruise speed
    after = f.t > f.t[i]
    assert np.degrees(f.euler[after, 1]).min() < np.degrees(f.euler[i, 1]) - 20      # the nose drops
    assert f.f[f.between(f.t[i], f.t[i] + 3), 2].max() > -0.5 * G                   # the unloading push
    end = f.t > f.t[-1] - 5
    assert np.degrees(f.alpha[end]).max() < 4.0 and f.vc[end].min() > 0.85 * f.vc[0]  # recovered
    assert abs(np.degrees(f.euler[end, 0])).max() < 3.0                              # wings level


def test_b737_approach_stall_passes_the_lift_peak_and_recovers(flights):
    """The 737 defines no <alphalimits> (alpha_stall reads 0); its lift peaks at 13.2 deg
    (the script's description): alpha passes it (15 deg), then the recovery brings it back under
    the peak (9.6 deg at the end, 50 s)."""
    f = flights("b737_approach_stall_config")
    assert f.alpha_stall.max() == 0.0
    i = int(np.argmax(f.alpha))
    assert np.degrees(f.alpha[i]) > 13.2 + 1.0
    assert np.degrees(f.alpha[f.t > f.t[-1] - 3]).max() < min(13.2, np.degrees(f.alpha[i]) - 4.0)


@pytest.mark.parametrize("name,pitch_deg", [("c172_go_around", 8.0), ("b737_go_around", 13.0)])
def test_go_around_pitches_up_and_climbs(flights, name, pitch_deg):
    """Measured: c172x at 50 ft: pitch -0.4 -> 10 deg, +11 ft/s, f_z -14.2 at the pull; 737: pitch
    2.7 -> 15 deg, +59 ft/s, f_x +3.4 m/s^2 at TOGA."""
    f = flights(name)
    i = _first(f.h <= 50 * 0.3048)
    t0 = f.t[i]
    assert f.sink[i - 10:i].min() > 0.5                                    # descending on the glide path
    after = f.t > t0
    assert np.degrees(f.euler[after, 1]).max() > pitch_deg
    assert f.w[f.between(t0, t0 + 3), 1].max() > 0.05                      # pitch-up rate onset
    assert f.sink[f.t > t0 + 8].max() < -2.0                               # climbing
    assert -f.f[f.between(t0, t0 + 4), 2].min() > 1.1 * G                  # the pull-up's load
    assert f.f[f.t > t0 + 6, 0].mean() > f.f[f.between(t0 - 3, t0), 0].mean() + 1.0   # thrust
    assert not f.ground.any()


def _wind_track_crab_at_2s(name: str) -> tuple[float, float, float, float, float]:
    """JSBSim's own wind, ground track, heading and sideslip 2 s into a scenario: (wind north kt, wind
    east kt, track deg, heading deg, beta deg); a wind lost to the trim reads 0 here."""
    from motioncue.cueing.fdm import FlightDynamics

    fd = FlightDynamics(name)
    fd.reset()
    while fd.step().t_s < 2.0:
        pass
    wind = [fd.fdm[f"atmosphere/wind-{d}-fps"] * 0.3048 / 0.514444 for d in ("north", "east")]
    track, psi, beta = (np.degrees(fd.fdm[p]) for p in ("flight-path/psi-gt-rad", "attitude/psi-rad", "aero/beta-rad"))
    fd.close()
    return wind[0], wind[1], (track + 180) % 360 - 180, (psi + 180) % 360 - 180, beta


def test_c172_crosswind_landing_crabs_decrabs_touches_down_and_brakes_on_the_runway_heading(flights):
    """Measured: a 9 kt wind from the right (east) of the north-facing runway (JSBSim at 2 s: wind-east
    -9.0 kt, in the initialisation file: a wind the script sets is cleared by the trim), the ground
    track on the runway (0.03 deg) and the nose 7.85 deg right of it with beta 0.15 deg: a crab, not a
    sideslip; the crab held (7.8 deg) to the flare; at 8 ft the rudder yaws it left: r from under 0.0034
    to -0.122 rad/s (-7.0 deg/s) from 19.75 s, 2.1 s before the upwind (right) main wheel touches
    (21.88 s; the left 0.22 s and the nose 0.39 s later), heading 7.8 -> 0.04 deg off the runway there;
    the right wing 2.05 deg low (into the wind) at touchdown, 2.4 deg at most; sink 0.53 m/s, f_z 1.23 g;
    no bounce; on the runway heading within 0.60 deg from 2 s after; braking (and differential braking
    on the heading) 2.49 m/s^2 peak, 28.5 -> 2.1 m/s by 35 s. The script before this one flew in still
    air (wind 0, track = heading 008) and fails the first assertion; without its decrab the heading at
    touchdown stays 7.9 deg off."""
    wind_n, wind_e, track, psi, beta = _wind_track_crab_at_2s("c172_crosswind_landing")
    assert wind_e == pytest.approx(-9.0, abs=0.5) and abs(wind_n) < 0.5   # from the east: the right of runway 36
    assert abs(track) < 0.5                                                # the track on the runway ...
    assert 7.0 < psi - track < 9.0 and abs(beta) < 1.0                     # ... the nose 7.85 deg right: a crab
    f = flights("c172_crosswind_landing")
    hdg = f.heading_deg
    hdg -= 360 * np.round(hdg[0] / 360)                                    # off the runway heading (000), + right
    assert hdg[0] == pytest.approx(8.0, abs=0.5)
    i, t0 = _crab_then_decrab(f, hdg, crab_deg=7.9, aligned_deg=1.0)     # -0.122 rad/s; 7.8 -> 0.04 deg
    roll = np.degrees(f.euler[:, 0])
    assert 0.5 < roll[i] < 4.0                                             # the upwind (right) wing low
    assert abs(roll[f.between(t0 - 4, t0 + 2)]).max() < 3.5                # 2.4 deg at most: no roll-off
    wow = np.array([s.effects.gear_wow for s in f.rec.states])             # nose, left main, right main
    right, left, nose = (f.t[_first(wow[:, j])] for j in (2, 1, 0))
    assert right == t0 and left > right and nose > left + 0.1              # upwind main first, then the nose
    assert 0.3 < f.sink[max(0, i - 30):i + 1].max() < 1.5                  # a normal, not a hard, landing
    assert f.ground[f.t > t0 + 0.5].all()                                  # no bounce
    assert abs(hdg[f.t > t0 + 2]).max() < 1.0                              # on the runway heading after
    _brakes_to_a_stop(f, i, t0, decel_min=2.0, v_touch_min=25.0, v_end_fraction=0.2)   # 2.49 m/s^2 measured


def _brakes_to_a_stop(f, i: int, t0: float, decel_min: float, v_touch_min: float, v_end_fraction: float) -> None:
    """The rollout's braking after the touchdown at ``t0`` (index ``i``): a deceleration peak (ground speed
    over 1 s) above ``decel_min``, felt as a sustained surge cue over the last 10 s, the speed falling to
    ``v_end_fraction`` of the touchdown's."""
    k = 120
    decel = -(f.vg[k:] - f.vg[:-k]) / (f.t[k:] - f.t[:-k])
    assert decel[f.t[:-k] > t0].max() > decel_min, decel.max()
    assert f.f[f.t > f.t[-1] - 10, 0].mean() < -decel_min                 # the sustained surge cue of it
    assert f.vg[i] > v_touch_min and f.vg[-1] < v_end_fraction * f.vg[i]


def _crab_then_decrab(f, hdg, crab_deg: float, aligned_deg: float) -> tuple[int, float]:
    """A crosswind landing's decrab: the crab held to the flare (``hdg`` off the runway heading, + right),
    a left yaw onset toward the runway in the 3 s before the mains touch and none before it, and the
    nose aligned within ``aligned_deg`` at touchdown. Returns the touchdown's index and time."""
    i = _first(f.ground)
    t0 = f.t[i]
    assert abs(hdg[f.between(t0 - 6, t0 - 3)] - crab_deg).max() < 0.5      # held in the crab to the flare
    decrab = f.between(t0 - 3, t0)
    onset = _first(f.w[:, 2] < -0.02)                                      # the yaw onset: left
    assert t0 - 3.0 < f.t[onset] < t0, (f.t[onset], t0)                    # in the 3 s before the mains touch
    assert abs(f.w[f.t < f.t[onset] - 0.2, 2]).max() < 0.005               # no yaw before it
    assert f.w[decrab, 2].min() < -0.08
    assert hdg[decrab].max() - hdg[i] > 5.0
    assert abs(hdg[i]) < aligned_deg                                       # aligned at touchdown
    return i, t0


def test_b737_crosswind_landing_crabs_decrabs_touches_down_and_brakes_on_the_runway_heading(flights):
    """Measured: an 18 kt wind from the right (south) of runway 09 (wind-north +30.4 ft/s, in the
    initialisation file: a wind the script sets is cleared by the trim); crab 7.1 deg right (heading
    97.1, beta 0, the track on 090); at 15 ft (11.1 s) the rudder yaws it left: r from 0.0004 to
    -0.113 rad/s (-6.5 deg/s) at 11.75 s, heading 7.2 -> 0.4 deg off the runway at the main-gear
    touchdown (12.6 s, sink 1.3 m/s, f_z 1.35 g); on the runway heading within 0.72 deg from 3 s
    after it; braking: 3.4 m/s^2 peak (ground speed over 1 s), 72 -> 2.5 m/s by 35 s. At 2 s JSBSim
    reads the wind 18.0 kt north-going and the ground track 090.0 (a wind a script sets at t = 0 reads 0
    there: docs/scenarios.md)."""
    wind_n, wind_e, track, _, _ = _wind_track_crab_at_2s("b737_crosswind_landing")   # from JSBSim
    assert wind_n == pytest.approx(18.0, abs=0.5) and abs(wind_e) < 0.5    # from the south: the right
    assert track == pytest.approx(90.0, abs=0.5)                           # the track on the runway ...
    f = flights("b737_crosswind_landing")
    hdg = f.heading_deg - 90.0                                             # off the runway heading, + right
    assert hdg[0] == pytest.approx(7.1, abs=0.5)                           # ... the nose 7.1 deg right: crabbed
    i, t0 = _crab_then_decrab(f, hdg, crab_deg=7.1, aligned_deg=2.0)     # -0.113 rad/s; 7.2 -> 0.4 deg
    assert 0.3 < f.sink[max(0, i - 30):i + 1].max() < 2.5                  # a firm, not a hard, landing
    assert f.ground[f.t > t0 + 1].all()                                    # no bounce
    assert abs(hdg[f.t > t0 + 3]).max() < 1.5                              # on the runway heading after
    _brakes_to_a_stop(f, i, t0, decel_min=2.5, v_touch_min=60.0, v_end_fraction=0.3)   # 3.4 m/s^2 measured


@pytest.mark.parametrize("name", ["c172_taxi_rough", "b737_taxi_rough"])
def test_taxi_turns_both_ways_over_rough_ground(flights, name):
    """Measured: c172x r -0.14 / +0.23 rad/s, f_z rms 1.9 m/s^2 at taxi speed; 737 r -0.11 / +0.12,
    f_z -5.7 to -14.1 m/s^2. Standing still before the brakes release it is smooth."""
    f = flights(name)
    assert f.ground.all()
    moving = f.vg > 2.0
    assert f.w[moving, 2].min() < -0.08 and f.w[moving, 2].max() > 0.08      # turns both ways
    assert np.std(f.f[moving, 2]) > 0.5                                     # the bumps
    assert np.ptp(f.f[moving, 2]) > 0.4 * G
    still = (f.vg < 0.05) & (f.t > 1.5)                                    # after the ground settle of run_ic
    if still.sum() > 30:
        assert np.std(f.f[still, 2]) < 0.2
    assert 4.0 < f.vg.max() < 12.0                                           # taxi speed, 8 to 23 kt


@pytest.mark.parametrize("aircraft", ["c172", "b737"])
def test_turbulence_grows_light_moderate_severe(flights, aircraft):
    """Measured rms of body f_z after the onset: c172x 1.51 / 2.13 / 4.41 m/s^2, 737 at FL300
    0.18 / 0.66 / 2.04; from the trim to the onset (0.5 to 1.9 s) a trimmed flight's 0.01."""
    rms = {}
    for level in ("light", "moderate", "severe"):
        f = flights(f"{aircraft}_turbulence_{level}")
        assert np.std(f.f[f.between(0.5, 1.9), 2]) < 0.05                  # calm from the trim to the onset at 2 s
        rms[level] = float(np.std(f.f[f.t > 5, 2]))
        lat = float(np.std(f.f[f.t > 5, 1]))
        assert lat > 0.05, (level, lat)                                   # lateral jolts too
        assert not f.ground.any()
    assert rms["light"] > 0.1
    assert rms["light"] * 1.3 < rms["moderate"] and rms["moderate"] * 1.8 < rms["severe"], rms


@pytest.fixture(scope="module")
def rigs():
    from motioncue.cueing.washout import load_washout_config
    from motioncue.flight.selection import profile_washout_path, select_platform

    return {p: (select_platform(p), load_washout_config(profile_washout_path(p))) for p in ("paper", "full-size")}


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_flies_on_both_rigs_within_limits(flights, rigs, name):
    """The fused chain of ``fly --fast`` on the paper rig and the full-size profile (its nonlinear
    plant, its washout), replaying the one JSBSim flight: 0 limit violations, the platform moves."""
    from motioncue.cueing.washout import make_washout
    from motioncue.flight.inprocess import count_limit_violations, fly

    rec = flights(name).rec
    for platform, (rig, wcfg) in rigs.items():
        rec.reset()
        res = fly(rec, make_washout(wcfg, rec.dt_s), rig.design, rig.platform, **rig.fly_kwargs())
        v = count_limit_violations(res, rig.platform, rig.design.config.voltage_limit_v)
        assert v["total"] == 0, (platform, {k: n for k, n in v.items() if n})
        assert res.t[-1] > rec.end_time_s - 0.5, (platform, res.t[-1])
        assert np.ptp(res.pose_cmd, axis=0).max() > 1e-4, platform          # the washout commanded motion
