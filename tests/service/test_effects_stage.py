"""The washout stage with motion effects over zenoh (loopback, a free port, scouting off): pairing of
aircraft/state with aircraft/effect_inputs by seq in either arrival order, the same pose targets as
in-process, and live retuning on config/effects. Every wait is bounded; the stage and the router
started here are stopped here."""

import json

import numpy as np
import pytest

from motioncue.config import config_dir
from motioncue.cueing.effects import EffectsGenerator, add_effect, load_effects_config
from motioncue.cueing.fdm import EffectInputs
from motioncue.cueing.washout import load_washout_config, make_washout
from motioncue.service import wire
from motioncue.service.supervisor import Supervisor
from motioncue.service.transport import Fifo, Keys, free_port, open_session

from _support.net import wait_for

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

KEYS = Keys("sim")
DT = 1 / 120


def _wait(pred, timeout_s, step=0.02):
    return wait_for(pred, timeout_s, step)


def _samples(n):
    """n FDM samples: a touchdown at sample 60 (weight on wheels, compression velocity) and a rollout."""
    out = []
    for k in range(n):
        e = EffectInputs()
        on = k >= 60
        e.gear_wow[:] = on
        e.gear_compression_velocity_mps[:] = 1.0 if k == 60 else 0.0
        e.ground_speed_mps = 30.0 if on else 0.0
        e.flap_pos_norm, e.qbar_pa, e.vc_mps = 0.5, 2000.0, 30.0
        f = np.array([0.3 * np.sin(k / 20), 0.0, -9.80665 - (2.0 if k == 60 else 0.0)])
        w = np.array([0.0, 0.02 * np.sin(k / 30), 0.0])
        out.append((f, w, e))
    return out


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("logs")
    sup = Supervisor(ep, "sim", log_dir=logs)
    session = None
    try:
        sup.start_router()
        session = open_session("client", [ep])
        # the stage announces itself once its pose targets have a subscriber (node.wait_matching: 20 s,
        # which this fixture waited out before)
        downstream = session.declare_subscriber(KEYS.pose_target, Fifo())
        sup.start_stage("washout", ["--lockstep", "--effects", str(config_dir() / "effects.yaml")])
        ok = _wait(lambda: any(True for r in session.liveliness().get(KEYS.health("washout"), timeout=0.5)), 60.0,
                   step=0.2)
        assert ok, (logs / "washout.log").read_text()
        yield {"session": session, "sup": sup, "logs": logs}
        downstream.undeclare()
    finally:
        if session is not None:
            session.close()
        sup.close()


def test_states_and_effect_inputs_pair_by_seq_in_either_order(stage):
    s = stage["session"]
    poses = Fifo()
    sub = s.declare_subscriber(KEYS.pose_target, poses)
    p_state = s.declare_publisher(KEYS.aircraft_state)
    p_fx = s.declare_publisher(KEYS.aircraft_effect_inputs)
    assert _wait(lambda: p_state.matching_status.matching and p_fx.matching_status.matching, 20.0)
    data = _samples(240)
    got = []
    try:
        for k, (f, w, e) in enumerate(data, start=1):
            state = wire.encode(wire.AircraftState(f, w, np.zeros(3), np.zeros(3), 0.0, 30.0, k > 60), k, k * DT)
            fx = wire.encode(wire.EffectInputs.from_inputs(e), k, k * DT)
            first, second = ((p_fx, fx), (p_state, state)) if k % 2 else ((p_state, state), (p_fx, fx))
            first[0].put(first[1])
            second[0].put(second[1])
            b = _wait(lambda: poses.get(0.05), 10.0)           # one FDM period at a time (lockstep)
            assert b is not None, f"no pose target for seq {k}"
            got.append(wire.decode(b, wire.MsgType.POSE_TARGET))
    finally:
        sub.undeclare()
        p_state.undeclare()
        p_fx.undeclare()
    assert [h.seq for h, _ in got] == list(range(1, len(data) + 1))
    wo = make_washout(load_washout_config(), DT)
    gen = EffectsGenerator(load_effects_config(), DT)
    want = [add_effect(wo.step(f, w).copy(), gen.step(e), np.empty(6)) for f, w, e in data]
    np.testing.assert_array_equal(np.array([p.pose_offset for _, p in got]), np.array(want))
    assert gen.events and np.any(np.array(want) != 0)


def test_live_effects_tuning_accepts_valid_and_refuses_invalid(stage):
    s = stage["session"]
    status = Fifo()
    sub = s.declare_subscriber(KEYS.config_effects_status, status)
    pub = s.declare_publisher(KEYS.config_effects)
    try:
        assert _wait(lambda: pub.matching_status.matching, 10.0)
        good = (config_dir() / "effects.yaml").read_text()
        pub.put(good.replace("roughness: 0.5", "roughness: 1.0"))
        ok = json.loads(_wait(lambda: status.get(0.1), 10.0))
        assert ok["ok"] is True and ok["retunes"] == 1
        pub.put(good.replace("gain: 1.0", "gain: 7.0", 1))
        bad = json.loads(_wait(lambda: status.get(0.1), 10.0))
        assert bad["ok"] is False and "effects.runway_rumble.gain" in bad["error"]
        pub.put("runway: [1, 2")
        bad = json.loads(_wait(lambda: status.get(0.1), 10.0))
        assert bad["ok"] is False and "malformed YAML" in bad["error"]
    finally:
        sub.undeclare()
        pub.undeclare()
    assert stage["sup"].alive("washout")


def test_lockstep_over_zenoh_with_effects_equals_in_process(dsg, platform):
    """fly --fast --transport zenoh --effects: the fdm stage publishes the effect inputs, the washout
    stage adds the effects; the leg commands equal the in-process flight's (through the touchdown)."""
    from motioncue.cueing.fdm import resolve_scenario
    from motioncue.flight.inprocess import fly
    from motioncue.flight.zenoh_runner import fly_zenoh

    sc = resolve_scenario("c172_approach_touchdown")
    path = config_dir() / "effects.yaml"
    a = fly(sc, make_washout(load_washout_config(), DT), dsg, platform, max_duration_s=20.0,
            effects=EffectsGenerator(load_effects_config(path), DT))
    b = fly_zenoh(sc, None, dsg, platform, lockstep=True, endpoint=f"tcp/127.0.0.1:{free_port()}", duration_s=20.0,
                  effects_yaml=str(path))
    assert len(a.t) == len(b.t) and a.r_ctrl.shape == b.r_ctrl.shape
    np.testing.assert_array_equal(a.pose_req, b.pose_req)
    assert np.max(np.abs(a.r_ctrl - b.r_ctrl)) <= 1e-9 and np.max(np.abs(a.u_ctrl - b.u_ctrl)) <= 1e-9
    np.testing.assert_array_equal(a.effects.offset, b.effects.offset)     # the recording's recomputed log
    assert [e[1:] for e in a.effects.events] == [e[1:] for e in b.effects.events] and a.effects.events
