import numpy as np
import pytest

from motioncue.errors import ScenarioError
from motioncue.cueing.fdm import FlightDynamics, list_scenarios, resolve_scenario


def test_shipped_scenarios_are_listed_with_descriptions():
    names = {s.name: s for s in list_scenarios(include_jsbsim=False)}
    assert {"c172_takeoff", "b737_turn_turbulence", "c172_approach_touchdown"} <= set(names)
    assert all(s.description for s in names.values())
    assert resolve_scenario("c1723").source == "jsbsim"   # JSBSim's shipped scripts by name


def test_fdm_emits_si_time_aligned_samples_silently(capfd):
    f = FlightDynamics("c172_takeoff")
    f.reset()
    ts, fz = [], []
    for _ in range(240):
        s = f.step()
        ts.append(s.t_s)
        fz.append(s.f_pilot_body_mps2[2])
    f.close()
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert np.allclose(np.diff(ts), 1 / 120, atol=1e-9)
    # at rest on the runway: about -1 g in body z (specific force, gravity included)
    assert np.median(fz[:120]) == pytest.approx(-9.8, abs=0.1)


def test_takeoff_roll_gives_forward_specific_force():
    f = FlightDynamics("c172_takeoff")
    f.reset()
    fx = []
    while (s := f.step()) is not None and s.t_s < 15:
        fx.append((s.t_s, s.f_pilot_body_mps2[0], s.on_ground))
    f.close()
    roll = [x for t, x, g in fx if 6 < t < 15]
    assert np.mean(roll) > 1.0 and all(g for _, _, g in fx)


def test_every_axis_is_jsbsims_property_in_si_at_the_samples_instant():
    """Each field of a sample is JSBSim's own property, read here by name from the source's JSBSim
    after the step: the specific force (all three axes) in ft/s^2 x 0.3048 from this step, the
    inertial rates, angular accelerations and attitude (rad) and the time from the step before
    (the a-pilot lag, module docstring). The 737's banked turn in turbulence has a real lateral force
    (|f_y| up to 1.6 m/s^2 in the first 14 s): issue 24's seeded f_y left in ft/s^2 passed
    test_fdm, which looked at f_x and f_z only."""
    ft = 0.3048
    force = [f"accelerations/a-pilot-{a}-ft_sec2" for a in "xyz"]
    slow = ([f"velocities/{a}i-rad_sec" for a in "pqr"] + [f"accelerations/{a}dot-rad_sec2" for a in "pqr"]
            + [f"attitude/{a}-rad" for a in ("phi", "theta", "psi")] + ["simulation/sim-time-sec"])
    f = FlightDynamics("b737_turn_turbulence")
    f.reset()
    try:
        before = np.array([f.fdm[p] for p in slow])          # the settle's last step
        got, want = [], []
        for _ in range(14 * 120):
            s = f.step()
            assert s is not None
            got.append(np.r_[s.f_pilot_body_mps2, s.omega_body_rad_s, s.omega_dot_body_rad_s2, s.euler_rad,
                             s.t_s + f.settle_s])
            want.append(np.r_[[f.fdm[p] * ft for p in force], before])
            before = np.array([f.fdm[p] for p in slow])
    finally:
        f.close()
    got, want = np.array(got), np.array(want)
    names = ["f_x", "f_y", "f_z", "p", "q", "r", "p_dot", "q_dot", "r_dot", "phi", "theta", "psi", "t"]
    for j, name in enumerate(names):
        np.testing.assert_allclose(got[:, j], want[:, j], rtol=1e-12, atol=1e-12, err_msg=name)
    assert np.max(np.abs(got[:, 1])) > 1.0                    # a lateral force worth the name (m/s^2)
    assert np.median(got[:, 9]) == pytest.approx(np.deg2rad(30.0), abs=np.deg2rad(2.0))   # the banked turn


def test_scenario_errors_are_clear(tmp_path):
    with pytest.raises(ScenarioError, match=r"unknown scenario 'nope': motioncue scenarios are .*c172_takeoff"):
        resolve_scenario("nope")
    with pytest.raises(ScenarioError, match="scenario script not found"):
        resolve_scenario(str(tmp_path / "missing.xml"))
    bad = tmp_path / "bad.xml"
    bad.write_text("<runscript><use aircraft='c172x'")
    with pytest.raises(ScenarioError, match=r"malformed scenario script .*bad\.xml"):
        FlightDynamics(str(bad)).reset()
    noac = tmp_path / "noac.xml"
    noac.write_text('<runscript name="x"><use aircraft="no_such_plane" initialize="reset00"/>'
                    '<run start="0" end="1" dt="0.01"/></runscript>')
    with pytest.raises(ScenarioError, match=r"unknown aircraft 'no_such_plane'"):
        FlightDynamics(str(noac)).reset()


def test_unknown_property_is_refused_not_zero():
    f = FlightDynamics("c172_takeoff")
    f.reset()
    with pytest.raises(ScenarioError, match=r"JSBSim property 'no/such-prop' does not exist"):
        f._node("no/such-prop")
    f.close()


def test_overlay_initialisation_file_is_used():
    f = FlightDynamics("c172_approach_touchdown")
    f.reset()
    s = f.step()
    assert 25 < s.h_agl_m < 35 and not s.on_ground   # 100 ft on short final
    f.close()


@pytest.mark.parametrize("aircraft", ["c172x", "737"])
def test_every_effect_input_property_exists_on_the_shipped_aircraft(aircraft):
    """hasNode for each JSBSim property the motion effects read (not a silent 0.0), and the gear slots."""
    import jsbsim

    from motioncue.cueing.fdm import EFFECT_PROPS, ENGINE_PROPS, GEAR_PROPS

    f = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    f.set_debug_level(0)
    assert f.load_model(aircraft)
    pm = f.get_property_manager()
    missing = [p for p in EFFECT_PROPS.values() if not pm.hasNode(p)]
    assert not missing
    assert any(pm.hasNode(p) for p in ENGINE_PROPS.values())
    for i in range(3):                       # nose, left main, right main on both
        assert all(pm.hasNode(p.format(i=i)) for p in GEAR_PROPS.values())


def test_effect_inputs_are_si_and_time_aligned_through_a_touchdown():
    from motioncue.cueing.fdm import FlightDynamics

    fdm = FlightDynamics("c172_approach_touchdown", effect_inputs=True)
    fdm.reset()
    rows, vc = [], []
    try:
        while (s := fdm.step()) is not None and s.t_s < 21.0:
            rows.append(s.effects.to_array())
            vc.append(s.vc_mps)
    finally:
        fdm.close()
    rows = np.array(rows)
    np.testing.assert_allclose(rows[:, 2], vc, rtol=1e-12)          # the same instant as the state's vc
    assert 30 < rows[0, 0] < 36                                    # ~65 kt ground speed on final
    assert 1.0 < rows[0, 1] < 2.5                                  # 3 deg glide path: ~1.7 m/s sink
    assert rows[0, 5] == pytest.approx(0.28)                       # c172x alphalimits max
    assert rows[0, 6] == pytest.approx(0.66, abs=0.01) and rows[0, 9] == 1.0    # flaps set, fixed gear
    assert 1000 < rows[0, 10] < 2700 and rows[0, 11] == 0.0        # piston engine rpm, no N2
    wow = rows[:, 12:15] > 0.5
    assert not wow[0].any() and wow[-1].all()
    k = int(np.argmax(wow[:, 1]))                                   # left main contact
    assert rows[k, 16] > 0.1                                        # compressing at contact (m/s)
    assert 500 < rows[0, 3] < 900                                   # qbar at 65 kt (Pa)


def _listening_ports(ports) -> set[int]:
    """Those of ``ports`` this process listens on (TCP)."""
    import os

    from _support.net import owns_listening_port

    return {p for p in ports if owns_listening_port(os.getpid(), p)}


@pytest.mark.parametrize("scenario,ports", [("c172_takeoff", {1137}), ("b737_turn_turbulence", {5137, 5139})])
def test_the_aircraft_opens_no_socket(scenario, ports, capfd):
    """JSBSim's c172x and 737 definitions listen on these ports (on every interface); motioncue's
    copy of the definition has no <input>/<output> of its own, so nothing listens while it flies.
    (Were the port taken by another process, JSBSim would print "Could not bind" instead.)"""
    import jsbsim
    from pathlib import Path

    aircraft = {"c172_takeoff": "c172x", "b737_turn_turbulence": "737"}[scenario]
    text = (Path(jsbsim.get_default_root_dir()) / "aircraft" / aircraft / f"{aircraft}.xml").read_text()
    assert all(f'port="{p}"' in text for p in ports)          # what the shipped definition asks for
    fdm = FlightDynamics(scenario)
    try:
        fdm.reset()
        assert fdm.step() is not None
        assert not _listening_ports(ports)
        out = capfd.readouterr()
        assert "bind" not in out.out + out.err, out
    finally:
        fdm.close()


def test_a_complete_flight_ends_within_the_orchestrators_shortfall():
    """`motioncue fly` calls an fdm stage that exits 0 with its last sample more than
    FDM_END_SHORTFALL_FRAMES short of the script's end an early stop (exit 1); the FDM's own last
    sample of the default scenario must lie inside that (it was flagged on every real-time flight)."""
    from motioncue.flight.zenoh_runner import FDM_END_SHORTFALL_FRAMES

    f = FlightDynamics()
    f.reset()
    last = None
    for _ in range(100000):
        s = f.step()
        if s is None:
            break
        last = s.t_s
    f.close()
    short = (f.end_time_s - last) / f.dt_s
    assert 1.0 <= short <= FDM_END_SHORTFALL_FRAMES - 1.0, short


# ---------------------------------------------------------------- every JSBSim script flies or is refused (issue 29)
def test_c1723_flies_past_its_set_of_the_removed_output_rate():
    """c1723 sets simulation/output/log_rate_hz at ~21.8 s, a property of the c172x <output> the
    overlay removes: JSBSim raised there. The loaded copy drops that <set> (and the state-file
    write at 1000 ft), says so in ``ignored``, and flies on."""
    f = FlightDynamics("c1723")
    try:
        f.reset()
        t = 0.0
        for _ in range(40 * 120):
            s = f.step()
            assert s is not None
            t = s.t_s
            if t > 30.0:
                break
        assert t > 30.0
    finally:
        f.close()
    assert any("simulation/output/log_rate_hz" in x and "Set autopilot for 6000 ft." in x for x in f.ignored)
    assert any("simulation/write-state-file" in x for x in f.ignored)


def test_simplex_trim_script_is_refused_when_named():
    """737_cruise_steady_turn_simplex sets simulation/do_simplex_trim, which the jsbsim package lacks
    (JSBSim raised at 0.1 s): refused by name, before any JSBSim is loaded."""
    with pytest.raises(ScenarioError, match=r"scenario '737_cruise_steady_turn_simplex' \(.*737_cruise_steady_turn_"
                                            r"simplex\.xml\) cannot fly: event 'Trim' sets simulation/do_simplex_trim, "
                                            r"which this JSBSim does not have"):
        resolve_scenario("737_cruise_steady_turn_simplex")


def test_unsupported_properties_are_absent_from_this_jsbsim():
    """The known-bad list is true of the installed JSBSim (a new JSBSim with the simplex trim fails this)."""
    import jsbsim

    from motioncue.cueing.fdm import UNSUPPORTED_PROPERTIES

    f = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    f.set_debug_level(0)
    assert f.load_model("737")
    pm = f.get_property_manager()
    assert pm.hasNode("simulation/do_simple_trim")          # the check itself sees what exists
    assert [p for p in UNSUPPORTED_PROPERTIES if pm.hasNode(p)] == []


@pytest.mark.parametrize("name,root", [("kml_output", "output"), ("plotfile", "plotset"), ("unitconversions", "output")])
def test_non_flight_scripts_are_refused_when_named(name, root):
    with pytest.raises(ScenarioError, match=rf"scenario '{name}' \(.*{name}\.xml\) cannot fly: not a flight script: "
                                            rf"its root element is <{root}>"):
        resolve_scenario(name)


def _script(tmp_path, events, init="reset00"):
    p = tmp_path / "s.xml"
    p.write_text(f'<runscript name="s"><use aircraft="c172x" initialize="{init}"/>'
                 f'<run start="0" end="2" dt="0.0083333333">{events}</run></runscript>')
    return p


def test_a_script_using_a_property_jsbsim_lacks_is_refused_at_load(tmp_path):
    """Checked with hasNode on load, before run_ic: JSBSim itself raises only when the event fires."""
    p = _script(tmp_path, '<event name="Flaps"><condition>simulation/sim-time-sec ge 1</condition>'
                          '<set name="fcs/no-such-cmd" value="1"/></event>')
    with pytest.raises(ScenarioError, match=r"scenario 's' \(.*s\.xml\) cannot fly: event 'Flaps' sets "
                                            r"'fcs/no-such-cmd', a property JSBSim does not have for aircraft 'c172x'"):
        FlightDynamics(str(p)).reset()
    p = _script(tmp_path, '<event name="Gate"><condition>velocities/no-such-kts ge 1</condition>'
                          '<set name="fcs/flap-cmd-norm" value="1"/></event>')
    with pytest.raises(ScenarioError, match=r"event 'Gate' reads 'velocities/no-such-kts'"):
        FlightDynamics(str(p)).reset()


def test_a_missing_initialisation_file_is_refused_when_named(tmp_path):
    p = _script(tmp_path, "", init="no_such_init")
    with pytest.raises(ScenarioError, match=r"cannot fly: initialisation file aircraft/c172x/no_such_init\.xml not found"):
        resolve_scenario(str(p))


def test_a_jsbsim_error_mid_flight_names_the_scenario_and_time(tmp_path):
    p = _script(tmp_path, '<event name="Trim"><condition>simulation/sim-time-sec ge 0.5</condition>'
                          '<set name="simulation/do_simple_trim" value="99"/></event>')
    f = FlightDynamics(str(p))
    try:
        f.reset()
        with pytest.raises(ScenarioError, match=r"JSBSim failed in scenario 's' \(.*s\.xml\) at t = 0\.5\d s: "
                                                r"Illegal trimming mode"):
            for _ in range(240):
                f.step()
    finally:
        f.close()


def test_every_listed_script_loads_and_has_every_property_it_uses():
    """What `motioncue scenarios --all` lists (a cheap XML check) passes the full load check too,
    on every JSBSim script of the installed package; the left-out ones are the four known."""
    from motioncue.cueing.fdm import check_scenario, refused_scenarios

    listed = list_scenarios()
    assert len(listed) > 50 and {"c1723", "737_cruise_steady_turn"} <= {s.name for s in listed}
    for s in listed:
        check_scenario(s)
    assert sorted(s.name for s, _ in refused_scenarios()) == [
        "737_cruise_steady_turn_simplex", "kml_output", "plotfile", "unitconversions"]


def test_a_scripts_own_output_file_is_not_written():
    """c172_cross_wind's <output name="cross_wind.csv"> wrote 1 MB into JSBSim's package folder
    per flight; the loaded copy has no <output>."""
    import jsbsim
    from pathlib import Path

    csv = Path(jsbsim.get_default_root_dir()) / "cross_wind.csv"
    before = csv.stat().st_mtime_ns if csv.exists() else None
    f = FlightDynamics("c172_cross_wind")
    try:
        f.reset()
        for _ in range(120):
            assert f.step() is not None
    finally:
        f.close()
    after = csv.stat().st_mtime_ns if csv.exists() else None
    if before is None and after is not None:
        csv.unlink()                                       # what the old code left behind
    assert after == before
    assert f.ignored == ["<output name='cross_wind.csv'>"]
