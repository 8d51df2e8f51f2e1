"""The live-source core: resampling, silence, resume, jumps, pauses, floods and refusals (clock given by the test)."""

import math

import numpy as np
import pytest

from _support.packets import G, coordinated_turn, fg_packet
from motioncue.cueing.sources import parse_source, make_live
from motioncue.cueing.sources.fgnetfdm import decode_into
from motioncue.cueing.sources.live import LiveConfig, LiveSource
from motioncue.errors import ConfigError

DT = 1 / 120


def _src(**cfg) -> LiveSource:
    return LiveSource(decode_into, LiveConfig(**cfg), "fg")


def _run(src, t0, t1, rate_hz=60.0, make=lambda t: fg_packet(), arrivals=True):
    """Feed packets at rate_hz and step at 120 Hz over [t0, t1); the states (or None) per period."""
    out = []
    next_pkt = t0
    for k in range(int(round((t1 - t0) / DT))):
        now = t0 + k * DT
        while arrivals and next_pkt <= now:
            src.feed(make(next_pkt), next_pkt)
            next_pkt += 1.0 / rate_hz
        s = src.step(now)
        out.append(None if s is None else s.f_pilot_body_mps2.copy())
    return out


def test_waits_for_steady_packets_then_holds_the_newest():
    src = _src(resume_after_s=0.5)
    out = _run(src, 0.0, 1.0)
    first = next(i for i, s in enumerate(out) if s is not None)
    assert first * DT == pytest.approx(0.5, abs=2 * DT)
    assert all(s is not None for s in out[first:])
    assert src.stats(1.0)["rate_hz"] == pytest.approx(60.0, rel=1e-6)
    assert src.used_age_s <= 1 / 60 + 1e-9               # zero-order hold: at most one sender period old


def test_silence_fades_then_a_steady_return_resumes():
    src = _src(silence_timeout_s=0.2, resume_after_s=0.5)
    _run(src, 0.0, 1.0)
    gap = _run(src, 1.0, 1.5, arrivals=False)             # the simulator stops sending
    n_live = sum(s is not None for s in gap)
    assert n_live * DT == pytest.approx(0.2, abs=2 * DT) and src.phase == "silent"
    back = _run(src, 1.5, 2.5)
    first = next(i for i, s in enumerate(back) if s is not None)
    assert first * DT == pytest.approx(0.5, abs=2 * DT)     # steady again for resume_after_s
    assert src.restarts == 2 and any("silent" in e for e in src.events)


@pytest.mark.parametrize("jump, why", [
    (dict(phi=1.2), "attitude stepped"),
    (dict(lat=0.7), "position jumped"),
    (dict(v_ned_mps=(150.0, 0.0, 0.0)), "velocity stepped"),
    (dict(cur_time=5), "clock went back"),
])
def test_a_jump_restarts_behind_a_fade(jump, why):
    src = _src(resume_after_s=0.5)
    _run(src, 0.0, 1.0, make=lambda t: fg_packet(cur_time=int(1000 + t * 1000)))
    after = _run(src, 1.0, 2.0, make=lambda t: fg_packet(**{"cur_time": int(1000 + t * 1000), **jump}))
    assert src.jumps == 1 and any(why in e for e in src.events)
    first = next(i for i, s in enumerate(after) if s is not None)
    assert first * DT == pytest.approx(0.5, abs=2 * DT)


def test_a_paused_simulator_keeps_its_frozen_state_and_is_counted():
    src = _src()
    pkt = fg_packet(**{k: v for k, v in coordinated_turn(0.5, 60).items() if k != "expect_pqr"})
    out = _run(src, 0.0, 2.0, make=lambda t: pkt)
    assert out[-1][2] == pytest.approx(-G / math.cos(0.5), rel=1e-6)
    assert src.frozen == src.accepted - 1 and src.jumps == 0


@pytest.mark.parametrize("pkt, reason", [
    (fg_packet()[:300], "short"), (fg_packet(endian="<"), "byte_order"), (fg_packet(theta=math.nan), "nonfinite"),
    (fg_packet(f_mps2=(0.0, 0.0, -200.0)), "implausible"), (fg_packet(psidot=20.0), "implausible"),
    (fg_packet(theta=2.0), "implausible"),
])
def test_bad_packets_are_dropped_and_counted_and_the_state_stays(pkt, reason):
    src = _src()
    _run(src, 0.0, 1.0)
    before = src.step(1.0).f_pilot_body_mps2.copy()
    for i in range(50):
        src.feed(pkt, 1.0 + i * 1e-3)
    s = src.step(1.0 + 0.05)
    assert src.refused == {reason: 50} and np.array_equal(s.f_pilot_body_mps2, before)
    assert sum(reason in e for e in src.events) == 1           # one log line per cause (rate-limited)


def test_a_flood_is_skipped_before_decoding():
    src = _src(max_rate_hz=1000.0)
    for i in range(10_000):                                    # 10 000 packets in one second
        src.feed(fg_packet(), i * 1e-4)
    assert src.refused["flood"] >= 8_800 and src.accepted <= 1_101      # 1000/s plus a 0.1 s burst


def test_allow_list_refuses_other_senders():
    src = _src(allow=("127.0.0.1",))
    assert src.feed(fg_packet(), 0.0, "127.0.0.2") is False
    assert src.feed(fg_packet(), 0.01, "127.0.0.1") is True
    assert src.refused == {"sender": 1}


def test_the_source_ends_after_a_configured_silence():
    src = _src(end_after_s=1.0)
    assert not src.finished(10.0)                               # never live: not ended, still waiting
    _run(src, 0.0, 1.0)
    assert not src.finished(1.5) and src.finished(2.1)


@pytest.mark.parametrize("spec, match", [
    ("flightgear:udp://127.0.0.1:70000", r"port 70000 out of range"),
    ("flightgear:tcp://x:1", r"expected udp://HOST:PORT"),
    ("flightgear?silence_timeout_s=-1", r"silence_timeout_s"),
    ("flightgear?bogus=1", r"unknown option 'bogus'"),
    ("xplane?format=json", r"format='json' is not one of data, rref"),
    ("replay:", r"replay needs a file"),
    ("zenoh:tcp/1.2.3.4:7447", r"zenoh takes no address"),
    ("fs2020:udp://127.0.0.1:1", r"unknown kind 'fs2020'"),
])
def test_spec_errors_name_the_culprit(spec, match):
    with pytest.raises(ConfigError, match=match):
        parse_source(spec)


def test_spec_defaults_are_loopback():
    fg, xp = parse_source("flightgear"), parse_source("xplane")
    assert (fg.host, fg.port, xp.host, xp.port) == ("127.0.0.1", 5500, "127.0.0.1", 49001)
    assert fg.loopback and not parse_source("flightgear:udp://192.0.2.1:5500").loopback
    assert parse_source("c172_takeoff").kind == "jsbsim"
    assert make_live(parse_source("flightgear?silence_timeout_s=0.3")).cfg.silence_timeout_s == 0.3
