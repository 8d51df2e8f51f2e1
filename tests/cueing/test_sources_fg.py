"""FlightGear's native FDM packet: the decoder against JSBSim's own encoder and an independent
decoder (flightgear-python), the physics of a turn, level flight and a climb, and every refusal."""

import math
import socket
from pathlib import Path

import numpy as np
import pytest

from _support.packets import G, coordinated_turn, fg_packet, steady_climb
from motioncue.cueing.fdm import FlightDynamics
from motioncue.cueing.sources import fgnetfdm
from motioncue.cueing.sources.packet import EULER, F, GROUND, SAMPLE_SIZE, W, PacketError

FT = 0.3048
PROPS = ["accelerations/a-pilot-x-ft_sec2", "accelerations/a-pilot-y-ft_sec2", "accelerations/a-pilot-z-ft_sec2",
         "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
         "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad"]


def _jsbsim_packets(tmp_path: Path, scenario: str, steps: int):
    """(packets, the JSBSim properties after the step that sent each) of a flight with a FLIGHTGEAR output."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    out = tmp_path / "fg.xml"
    out.write_text(f'<?xml version="1.0"?>\n<output name="127.0.0.1" type="FLIGHTGEAR" protocol="UDP" '
                   f'port="{rx.getsockname()[1]}" rate="120"/>\n')
    fdm = FlightDynamics(scenario, output_directive=str(out))
    packets, props = [], []
    try:
        fdm.reset()
        for k in range(steps):
            if fdm.step() is None:
                break
            got = []
            try:
                while True:
                    got.append(rx.recv(2048))
            except BlockingIOError:
                pass
            if k > 0 and got:       # the first step also drains run_ic's and the settle's packets
                packets.append(got[-1])
                props.append([fdm.fdm[p] for p in PROPS])
    finally:
        fdm.close()
        rx.close()
    return packets, np.array(props)


@pytest.fixture(scope="module")
def turn_packets(tmp_path_factory):
    return _jsbsim_packets(tmp_path_factory.mktemp("fg"), "b737_turn_turbulence", 1200)


def test_decoder_equals_jsbsim_on_every_axis(turn_packets):
    packets, props = turn_packets
    assert len(packets) > 1000 and all(len(b) == 408 for b in packets)
    out = np.zeros(SAMPLE_SIZE)
    got = []
    for b in packets:
        fgnetfdm.decode_into(b, out)
        got.append(out[0:9].copy())
    got = np.array(got)
    want = props.copy()
    want[:, 0:3] *= FT                 # every axis of the specific force, ft/s^2 -> m/s^2
    # float32 on the wire: forces to 1e-5 m/s^2, rates (from Euler rates) and angles to 1e-6
    np.testing.assert_allclose(got[:, 0:3], want[:, 0:3], atol=1e-5)
    np.testing.assert_allclose(got[:, 3:9], want[:, 3:9], atol=1e-6)
    # the packet's rate fields are Euler angle rates: taken as p, q, r they would be wrong in a bank
    assert np.max(np.abs(got[:, 3:6] - want[:, 3:6])) < 1e-6
    assert np.mean(got[:, 6]) > 0.4 and np.std(got[:, 1]) > 0.01    # banked, with a real lateral force


def test_decoder_agrees_with_flightgear_python(turn_packets):
    fdm_v24 = pytest.importorskip("flightgear_python.fdm_v24")
    packets, _ = turn_packets
    out = np.zeros(SAMPLE_SIZE)
    for b in packets[::50]:
        c = fdm_v24.fdm_struct.parse(b)
        fgnetfdm.decode_into(b, out)
        assert out[EULER] == pytest.approx([c.phi_rad, c.theta_rad, c.psi_rad], abs=1e-7)
        assert out[F] == pytest.approx([c.A_X_pilot_ft_per_s_per_s * FT, c.A_Y_pilot_ft_per_s_per_s * FT,
                                        c.A_Z_pilot_ft_per_s_per_s * FT], abs=1e-6)
        ph, th = c.phi_rad, c.theta_rad
        p = c.phidot_rad_per_s - c.psidot_rad_per_s * math.sin(th)
        assert out[W.start] == pytest.approx(p, abs=1e-7)
        assert out[GROUND] == float(any(c.wow[:min(c.num_wheels, 3)]))


@pytest.mark.parametrize("case", [coordinated_turn(math.radians(30), 60.0), coordinated_turn(math.radians(-30), 60.0),
                                  steady_climb(math.radians(8)), {"f_mps2": (0.0, 0.0, -G), "expect_pqr": (0, 0, 0)}],
                         ids=["turn-right", "turn-left", "climb", "level-1g"])
def test_physics_signs_and_magnitudes(case):
    expect = case.pop("expect_pqr")
    out = np.zeros(SAMPLE_SIZE)
    fgnetfdm.decode_into(fg_packet(**case), out)
    assert out[W] == pytest.approx(expect, abs=1e-6)
    assert out[F] == pytest.approx(case["f_mps2"], rel=1e-6, abs=1e-5)
    if "psidot" in case:            # right bank: yawing right and pitching up, load factor 1.155
        assert np.sign(out[5]) == np.sign(case["phi"]) and out[4] > 0
        assert out[2] == pytest.approx(-G / math.cos(math.radians(30)), rel=1e-6)
    if case.get("theta", 0) > 0:    # nose up, unaccelerated: pressed back into the seat
        assert out[0] == pytest.approx(G * math.sin(math.radians(8)), rel=1e-6)


def test_on_ground_from_weight_on_wheels():
    out = np.zeros(SAMPLE_SIZE)
    fgnetfdm.decode_into(fg_packet(wow=(0, 1, 0)), out)
    assert out[GROUND] == 1.0
    fgnetfdm.decode_into(fg_packet(wow=(0, 0, 0)), out)
    assert out[GROUND] == 0.0


@pytest.mark.parametrize("buf, reason, match", [
    (fg_packet()[:100], "short", r"100 bytes: expected 408"),
    (fg_packet() + b"\0" * 4, "long", r"412 bytes: expected 408"),
    (b"\0\0", "short", r"too short for a header"),
    (fg_packet(version=25) + b"\0" * 144, "version", r"version 25 \(v25 was never in a FlightGear release\)"),
    (fg_packet(endian="<"), "byte_order", r"0x18000000: the packet is little-endian"),
    (fg_packet(phi=math.nan), "nonfinite", r"field phi is not finite"),
    (fg_packet(f_mps2=(0.0, math.inf, -G)), "nonfinite", r"A_Y_pilot is not finite"),
])
def test_refusals_name_the_cause(buf, reason, match):
    with pytest.raises(PacketError, match=match) as e:
        fgnetfdm.decode_into(buf, np.zeros(SAMPLE_SIZE))
    assert e.value.reason == reason


def test_struct_is_the_v24_size():
    assert fgnetfdm.SIZE == 408 and fgnetfdm.SWAPPED_VERSION == 0x18000000
