import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motioncue.service import wire

rng = np.random.default_rng(0)


def _samples():
    a = lambda n: rng.normal(size=n)  # noqa: E731
    return [
        wire.AircraftState(a(3), a(3), a(3), a(3), 12.5, 40.0, True),
        wire.PoseTarget(a(6)),
        wire.LegsTarget(a(6), a(6), 17, wire.limits_to_mask(["stroke", "hold_voltage"]), 0),
        wire.LegsCommand(a(6), a(6), 99, wire.Mode.FADING, wire.FLAG_END_OF_PERIOD),
        wire.LegsMeasured(a(6), 123456789),
        wire.Estop(True, 3),
        wire.EffectInputs(*a(12), np.array([True, False, True]), a(3)),
    ]


@pytest.mark.parametrize("msg", _samples(), ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    b = wire.encode(msg, 42, 1.25, wall_time_s=1e9)
    h, p = wire.decode(b)
    assert (h.seq, h.t_s, h.wall_time_s) == (42, 1.25, 1e9)
    assert type(p) is type(msg)
    for k, v in vars(msg).items():
        got = getattr(p, k)
        if isinstance(v, np.ndarray):
            assert np.array_equal(got, v)
        else:
            assert got == v


def test_documented_layout_of_legs_command():
    """Byte offsets as docs/wire-format.md states them (what a C/Rust/JS decoder relies on)."""
    L = np.arange(6) * 0.1 + 0.3
    U = np.arange(6) - 2.5
    b = wire.encode(wire.LegsCommand(L, U, 7, wire.Mode.ENGAGED, 1), 5, 2.0, wall_time_s=3.0)
    assert len(b) == 32 + 112
    assert b[0:2] == b"MC" and b[2] == 1 and b[3] == 4
    assert struct.unpack_from("<I", b, 4)[0] == 112
    assert struct.unpack_from("<Qdd", b, 8) == (5, 2.0, 3.0)
    assert struct.unpack_from("<6d", b, 32) == tuple(L)
    assert struct.unpack_from("<6d", b, 80) == tuple(U)
    assert struct.unpack_from("<QII", b, 128) == (7, 3, 1)


def test_documented_layout_of_effect_inputs_and_the_fdm_state_it_carries():
    """EFFECT_INPUTS (type 7) byte offsets as docs/wire-format.md states them; to/from cueing.fdm.EffectInputs."""
    from motioncue.cueing.fdm import EffectInputs

    e = EffectInputs()
    for i, k in enumerate(EffectInputs.SCALARS):
        setattr(e, k, 0.5 + i)
    e.gear_wow[:] = (True, False, True)
    e.gear_compression_velocity_mps[:] = (0.1, 0.2, 0.3)
    b = wire.encode(wire.EffectInputs.from_inputs(e), 9, 4.0, wall_time_s=1.0)
    assert len(b) == 32 + 144 and b[3] == 7 and struct.unpack_from("<I", b, 4)[0] == 144
    assert struct.unpack_from("<d", b, 32)[0] == 0.5                 # ground_speed_mps
    assert struct.unpack_from("<d", b, 72)[0] == 5.5                 # alpha_stall_rad
    assert struct.unpack_from("<d", b, 120)[0] == 11.5               # engine_n2_pct
    assert struct.unpack_from("<3d", b, 128) == (1.0, 0.0, 1.0)      # gear_wow
    assert struct.unpack_from("<3d", b, 152) == (0.1, 0.2, 0.3)
    h, m = wire.decode(b, wire.MsgType.EFFECT_INPUTS)
    back = m.to_inputs()
    np.testing.assert_array_equal(back.to_array(), e.to_array())
    assert wire.to_json("k", h, m)["gear_wow"] == [True, False, True]


def test_a_decoder_that_knows_only_the_old_types_drops_effect_inputs_cleanly():
    """The example subscriber (a decoder outside motioncue) refuses the new type with its own error."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "sub", Path(__file__).resolve().parents[2] / "examples" / "leg_command_subscriber.py")
    sub = importlib.util.module_from_spec(spec)       # zenoh is a dependency: an import error fails here
    spec.loader.exec_module(sub)
    b = wire.encode(wire.EffectInputs(*np.zeros(12), np.zeros(3, bool), np.zeros(3)), 1, 0.0)
    with pytest.raises(ValueError, match=r"^wrong size 176$"):
        sub.decode(b)


def test_rejections_name_the_problem():
    good = wire.encode(wire.PoseTarget(np.zeros(6)), 1, 0.0)
    with pytest.raises(wire.WireError, match="too short"):
        wire.decode(good[:10])
    with pytest.raises(wire.WireError, match="bad magic"):
        wire.decode(b"XX" + good[2:])
    with pytest.raises(wire.WireError, match="unsupported wire version 9"):
        wire.decode(good[:2] + bytes([9]) + good[3:])
    with pytest.raises(wire.WireError, match="unknown message type 200"):
        wire.decode(good[:3] + bytes([200]) + good[4:])
    with pytest.raises(wire.WireError, match=r"POSE_TARGET: payload is 40 bytes .* expected 48"):
        wire.decode(good[:-8])
    with pytest.raises(wire.WireError, match="expected a LEGS_COMMAND message, got POSE_TARGET"):
        wire.decode(good, wire.MsgType.LEGS_COMMAND)
    nan = wire.encode(wire.PoseTarget(np.array([0, 0, np.nan, 0, 0, 0.0])), 1, 0.0)
    with pytest.raises(wire.WireError, match="non-finite value"):
        wire.decode(nan)
    with pytest.raises(wire.WireError, match="must be bytes"):
        wire.decode("text")  # type: ignore[arg-type]



@pytest.mark.parametrize("slot", range(12))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_double_in_any_slot_is_refused(slot, bad):
    """Every double of a leg command is checked (the decoder's finite-sum shortcut must not hide one)."""
    v = np.full(12, 0.25)
    v[slot] = bad
    buf = wire.encode(wire.LegsCommand(v[:6], v[6:], 3, wire.Mode.ENGAGED), 1, 0.0)
    with pytest.raises(wire.WireError, match="LEGS_COMMAND: non-finite value in payload"):
        wire.decode(buf)


def test_finite_doubles_whose_sum_overflows_are_not_refused():
    """1e308 + 1e308 overflows to inf, yet both are finite numbers: decoded as they are (range checks
    are the stages' business, not the wire's)."""
    v = np.array([1e308, 1e308, -1e308, 1e308, 0.0, 0.0])
    _, p = wire.decode(wire.encode(wire.PoseTarget(v), 1, 0.0))
    assert np.array_equal(p.pose_offset, v)

@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_decoder_never_raises_anything_but_wire_error(buf):
    """Random bytes: a WireError, or (rarely) a message that is whole: its type known, its arrays finite."""
    try:
        h, p = wire.decode(buf)
    except wire.WireError:
        return
    _assert_whole(h, p)


def _assert_whole(h, p) -> None:
    assert isinstance(h.type, wire.MsgType)
    for v in vars(p).values():
        if isinstance(v, np.ndarray):
            assert np.all(np.isfinite(v))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, len(_samples()) - 1), st.data())
def test_fuzz_mutated_valid_messages(i, data):
    b = bytearray(wire.encode(_samples()[i], 1, 0.0))
    for _ in range(data.draw(st.integers(1, 4))):
        pos = data.draw(st.integers(0, len(b) - 1))
        b[pos] = data.draw(st.integers(0, 255))
    try:
        h, p = wire.decode(bytes(b))
    except wire.WireError:
        return
    _assert_whole(h, p)
