"""The MCAP writer (flight/recording.py) and the wire -> message conversion (flight/recorder.py), without zenoh:
every message kind valid against its JSON schema, floats bit for bit, the file atomic."""

import json
import time

import numpy as np
import pytest

from motioncue.flight.recording import (KINDS, MESSAGE_ENCODING, SCHEMA_ENCODING, McapRecordingWriter,
                                        RecordingPathError, check_record_path, schema_of)
from motioncue.service import wire
from motioncue.flight.recorder import WIRE_KINDS, sample_message

jsonschema = pytest.importorskip("jsonschema")
mcap_reader = pytest.importorskip("mcap.reader")

RNG = np.random.default_rng(7)
V = lambda n: RNG.normal(size=n) / 3.0          # noqa: E731 - floats that need all 17 digits

SAMPLES = {
    "aircraft/state": wire.AircraftState(V(3), V(3), V(3), V(3), 12.5, 33.1, False),
    "platform/pose_target": wire.PoseTarget(V(6)),
    "legs/target": wire.LegsTarget(V(6), V(6), 41, 0b110, 0),
    "legs/command": wire.LegsCommand(V(6), V(6), 41, wire.Mode.FADING, wire.FLAG_END_OF_PERIOD),
    "legs/measured": wire.LegsMeasured(V(6), 400),
    "estop": wire.Estop(True, 3),
    "aircraft/effect_inputs": wire.EffectInputs(*V(12), np.array([True, False, True]), V(3)),
    "aircraft/forecast": wire.AircraftForecast(V(12).reshape(2, 6)),
}


def _records(path):
    with open(path, "rb") as f:
        r = mcap_reader.make_reader(f)
        return [(s, c, m, json.loads(m.data)) for s, c, m in r.iter_messages()]


def test_every_kind_has_a_valid_json_schema_with_units_in_the_field_names():
    for k in KINDS:
        name, schema = schema_of(k)
        jsonschema.Draft202012Validator.check_schema(schema)
        assert name.startswith("motioncue.") and schema["type"] == "object"
    props = schema_of("aircraft_state")[1]["properties"]
    assert {"seq", "t_s", "wall_time_s", "f_pilot_body_mps2", "omega_body_rad_s", "h_agl_m"} <= set(props)
    assert {"lengths_m", "voltages_v", "mode", "mode_name"} <= set(schema_of("legs_command")[1]["properties"])
    with pytest.raises(ValueError, match="unknown message kind 'nope'"):
        schema_of("nope")


def test_wire_samples_round_trip_through_mcap_bit_for_bit(tmp_path):
    path = tmp_path / "r.mcap"
    sent = {}
    with McapRecordingWriter(path, {"rig": "sim"}) as w:
        for i, (suffix, msg) in enumerate(SAMPLES.items()):
            key = f"motioncue/sim/{suffix}"
            b = wire.encode(msg, seq=100 + i, t_s=1 / 3 + i, wall_time_s=1.7e9 + 1 / 7)
            kind, d, pub, seq = sample_message(key, b)
            assert kind == WIRE_KINDS[wire.decode(b)[0].type]
            jsonschema.validate(d, schema_of(kind)[1])
            w.write(key, kind, d, time.time_ns(), pub, seq)
            sent[key] = (b, d)
    got = _records(path)
    assert len(got) == len(SAMPLES) and not list(tmp_path.glob(".*part"))
    for schema, ch, m, d in got:
        assert schema.encoding == SCHEMA_ENCODING and ch.message_encoding == MESSAGE_ENCODING
        b, expect = sent[ch.topic]
        h, p = wire.decode(b)
        assert d == expect and m.sequence == h.seq and m.publish_time == round(h.wall_time_s * 1e9)
        assert d["t_s"] == h.t_s and d["wall_time_s"] == h.wall_time_s
        for k, v in vars(p).items():              # every number exactly as published
            if isinstance(v, np.ndarray):
                assert np.array_equal(np.asarray(d[k], dtype=v.dtype), v), k
    cmd = next(d for _, c, _, d in got if c.topic.endswith("legs/command"))
    assert cmd["mode"] == 4 and cmd["mode_name"] == "FADING" and cmd["flags"] == 1
    tgt = next(d for _, c, _, d in got if c.topic.endswith("legs/target"))
    assert tgt["limits"] == wire.mask_to_limits(0b110)


@pytest.mark.parametrize("key, payload, kind, msg", [
    ("motioncue/sim/source/status", b'{"rate_hz": 60.0, "refused": {}}', "source_status",
     {"rate_hz": 60.0, "refused": {}}),
    ("motioncue/sim/config/washout/status", b'{"ok": false, "error": "bad"}', "config_status",
     {"ok": False, "error": "bad"}),
    ("motioncue/sim/config/effects/status", b'{"ok": true, "retunes": 2}', "config_status", {"ok": True, "retunes": 2}),
    ("motioncue/sim/config/washout", b"surge: {gain: 0.4}\n", "config_document", {"yaml": "surge: {gain: 0.4}\n"}),
    ("motioncue/sim/other", b'{"a": 1}', "json", {"a": 1}),
    ("motioncue/sim/other", b"hello", "text", {"text": "hello"}),
])
def test_json_and_text_keys(key, payload, kind, msg):
    k, d, pub, seq = sample_message(key, payload)
    assert (k, d, pub, seq) == (kind, msg, None, 0)
    jsonschema.validate(d, schema_of(k)[1])


def test_malformed_wire_and_binary_samples_are_dropped():
    good = wire.encode(SAMPLES["estop"], 1, 0.0)
    assert sample_message("motioncue/sim/estop", good[:-1]) is None
    assert sample_message("motioncue/sim/x", b"\xff\xfe\x00") is None


def test_an_error_leaves_no_file_and_ctrl_c_finishes_it(tmp_path):
    path = tmp_path / "a.mcap"
    with pytest.raises(RuntimeError):
        with McapRecordingWriter(path) as w:
            w.write("motioncue/sim/x", "text", {"text": "x"}, 1)
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(KeyboardInterrupt):
        with McapRecordingWriter(path) as w:
            w.write("motioncue/sim/x", "text", {"text": "x"}, 1)
            raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["a.mcap"] and len(_records(path)) == 1


def test_nonfinite_numbers_of_a_json_key_become_null(tmp_path):
    path = tmp_path / "n.mcap"
    with McapRecordingWriter(path) as w:
        w.write("motioncue/sim/source/status", "source_status", {"age_ms": float("nan"), "n": [1.0, float("inf")]}, 5)
    assert _records(path)[0][3] == {"age_ms": None, "n": [1.0, None]}


def test_bad_paths_are_refused_naming_them(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir.mcap").mkdir()
    for p, match in [(tmp_path / "x.txt", r"x\.txt: not an \.mcap file name"),
                     (tmp_path / "dir.mcap", r"dir\.mcap: is a folder"),
                     (tmp_path / "file" / "x.mcap", r"file/x\.mcap: cannot write in folder .*file"),
                     ("/proc/x.mcap", r"/proc/x\.mcap: cannot write in folder /proc")]:
        with pytest.raises(RecordingPathError, match="^--record .*" + match):
            check_record_path(p)
    assert check_record_path(tmp_path / "new" / "r.mcap").parent.is_dir()      # missing folders are made


def test_the_recorders_decoding_equals_wire_decode_for_every_message_type():
    from motioncue.flight.recorder import _LAYOUT, _fast_wire_message, wire_message

    # the one variable-length message is decoded by wire.decode itself
    assert set(_LAYOUT) | {wire.MsgType.AIRCRAFT_FORECAST} == set(wire.MsgType) == set(WIRE_KINDS)
    for trial in range(20):
        for key, msg in SAMPLES.items():
            b = wire.encode(msg, seq=trial + 1, t_s=trial / 120, wall_time_s=1.7e9 + trial / 7)
            if isinstance(msg, wire.AircraftForecast):
                assert _fast_wire_message(b) is None
                kind, m, _, seq = sample_message(f"motioncue/sim/{key}", b)
                assert (kind, seq) == ("aircraft_forecast", trial + 1) and m["rows"] == msg.rows.tolist()
                continue
            t, fast = _fast_wire_message(b)
            assert t == wire.decode(b)[0].type and fast == wire_message(*wire.decode(b))
            assert json.dumps(fast) == json.dumps(wire_message(*wire.decode(b)))     # the same JSON, types too
    bad = bytearray(wire.encode(SAMPLES["legs/command"], 1, 0.0))
    bad[32 + 8 * 12 + 8:32 + 8 * 12 + 12] = (9).to_bytes(4, "little")           # an unknown mode
    assert _fast_wire_message(bytes(bad)) is None and sample_message("motioncue/sim/legs/command", bytes(bad)) is None
