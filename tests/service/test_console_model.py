"""The console's transport-free parts: the model's frames, operator logins, washout tuning, the web API.

No zenoh here: the model takes decoded messages, the web API runs on a stand-in bridge
(aiohttp's test client on loopback). tests/service/test_console.py drives the real thing in a browser.
"""

import asyncio
import json

import numpy as np
import pytest
import yaml

from motioncue.errors import ConfigError
from motioncue.service import wire
from motioncue.service.console import tuning
from motioncue.service.console.auth import Operators
from motioncue.service.console.model import ConsoleModel, RateMeter, RigDirectory
from motioncue.service.console.run import is_loopback, parse_listen
from motioncue.service.estop import EstopResult, acknowledges
from motioncue.service.transport import Keys

DT = 1 / 120


def _h(t, seq, wall=None, typ=wire.MsgType.LEGS_TARGET):
    return wire.Header(typ, seq, t, t if wall is None else wall)


def test_forward_kinematics_of_measured_and_commanded_legs(platform):
    m = ConsoleModel(platform, "sim")
    pose = platform.neutral_abs + np.array([0.02, -0.01, 0.03, 0.02, -0.01, 0.015])
    L = platform.joints.lengths(pose[None])[0]
    m.on_sample("legs/measured", _h(0, 1, 100.0, wire.MsgType.LEGS_MEASURED), wire.LegsMeasured(L, 1), 100.01)
    cmd = wire.LegsCommand(platform.neutral_lengths_m, np.full(6, 1.5), 3, wire.Mode.ENGAGED)
    m.on_sample("legs/command", _h(0, 1, typ=wire.MsgType.LEGS_COMMAND), cmd, 100.01)
    f = m.frame(100.02)
    assert f["mode"] == "ENGAGED" and not f["measurement_lost"]
    np.testing.assert_allclose(f["measured"]["pose"], pose, atol=1e-6)
    np.testing.assert_allclose(f["ghost"]["pose"], platform.neutral_abs, atol=1e-6)
    lo, hi = platform.cfg.leg_min_length_m, platform.cfg.leg_max_length_m
    np.testing.assert_allclose(f["measured"]["stroke_use"], (L - lo) / (hi - lo))
    assert f["measurement_age_ms"] == pytest.approx(20.0)
    R = np.array(f["measured"]["platform_joints_m"])
    legs = np.linalg.norm(R - platform.joints.base_joints_m, axis=1)
    np.testing.assert_allclose(legs, L, atol=1e-5)                 # the drawn legs have the measured lengths
    assert f["trace"]["v"] == [1.5] * 6
    json.dumps(f)                                                    # JSON-ready
    assert m.frame(100.03, views=False)["measured"] is None         # no page: no forward kinematics
    assert m.frame(101.0)["mode"] is None                            # the controller silent: no mode


def test_clamp_counters_and_platform_motion(platform):
    m = ConsoleModel(platform, "sim", head_m=(0, 0, 0))
    a = 0.5                                                          # surge at 0.5 m/s^2
    for k in range(12):
        t = k * DT
        off = np.array([0.5 * a * t * t, 0, 0, 0, 0, 0])
        mask = wire.limits_to_mask(["stroke"]) if k % 4 == 0 else 0
        m.on_sample("legs/target", _h(t, k + 1), wire.LegsTarget(platform.neutral_lengths_m, off, k, mask), 50 + t)
    ac = wire.AircraftState(np.array([1.0, 0.0, -9.80665]), np.array([0.1, 0, 0]), np.zeros(3), np.zeros(3), 0, 0, True)
    m.on_sample("aircraft/state", _h(0, 1, typ=wire.MsgType.AIRCRAFT_STATE), ac, 50.0)
    f = m.frame(50.1)
    assert f["clamp"]["events"] == 3 and f["clamp"]["samples"] == 12 and f["clamp"]["counts"] == {"stroke": 3}
    assert f["clamp"]["last_limits"] == ["stroke"]
    np.testing.assert_allclose(f["trace"]["pf_f"], [a, 0, 0], atol=1e-6)
    np.testing.assert_allclose(f["trace"]["ac_f"], [1.0, 0, 0], atol=1e-9)    # platform axes, minus 1 g
    np.testing.assert_allclose(f["trace"]["ac_w"], [0.1, 0, 0], atol=1e-9)
    assert f["health"]["kinematics"]["rate_hz"] == pytest.approx(120, rel=0.01)
    # the next frame continues the differences across the frame boundary, and a gap restarts them
    m.on_sample("legs/target", _h(12 * DT, 13), wire.LegsTarget(platform.neutral_lengths_m,
                                                              np.array([0.5 * a * (12 * DT) ** 2, 0, 0, 0, 0, 0]), 12, 0), 50.2)
    np.testing.assert_allclose(m.frame(50.2)["trace"]["pf_f"], [a, 0, 0], atol=1e-6)
    m.on_sample("legs/target", _h(5.0, 14), wire.LegsTarget(platform.neutral_lengths_m, np.zeros(6), 13, 0), 50.3)
    assert m.frame(50.3)["trace"] is None                             # nothing to show: no trace point
    assert len(m.init()["history"]) == 2


def test_rates_health_and_rigs():
    r = RateMeter(1.0)
    assert r.rate_hz(0.0) is None
    for k in range(11):
        r.add(10 + k * 0.1, 100 + 100 * k)                          # 1000 samples per s by their seq
    assert r.rate_hz(11.0) == pytest.approx(1000)
    assert r.rate_hz(13.0) == 0.0                                    # silent for a window
    r.add(13.0, 5)                                                   # restarted publisher
    assert r.rate_hz(13.0) is None
    d = RigDirectory()
    assert d.on_key("motioncue/a/health/fdm", True) == "a"
    d.on_key("motioncue/b/source/status")
    d.on_key("motioncue/a/health/plant", True)
    d.on_key("motioncue/a/health/fdm", False)
    assert d.on_key("other/x") is None
    assert d.rigs() == [{"rig": "a", "stages": ["plant"]}, {"rig": "b", "stages": []}]


def test_operator_logins(capsys, tmp_path):
    f = tmp_path / "ops.txt"
    f.write_text("alice:pw1\nbob:pw2\n")
    now = [0.0]
    ops = Operators.from_file(f)
    ops.clock = lambda: now[0]
    assert ops.login("alice", "nope", "127.0.0.1") is None and ops.login("carol", "pw1") is None
    err = capsys.readouterr().err
    assert "refused the operator login of user 'alice' from 127.0.0.1" in err and "'carol'" in err
    tok = ops.login("bob", "pw2")
    assert ops.user_of(tok) == "bob" and ops.user_of("forged") is None and ops.user_of(None) is None
    now[0] = ops.ttl_s + 1
    assert ops.user_of(tok) is None                                  # expired
    f.write_text("# operators\nalice:pw\n")
    with pytest.raises(ConfigError, match="line 1: comments are not allowed"):
        Operators.from_file(f)
    gen, pw = Operators.generated()
    assert gen.user_of(gen.login("operator", pw)) == "operator"


def test_washout_rows_updates_and_partial_file():
    from motioncue.cueing.washout import load_washout_config

    cfg = load_washout_config("x.yaml", data={"surge": {"gain": 0.4}})
    rows = {r["key"]: r for r in tuning.washout_rows(cfg)}
    g = rows["surge.gain"]
    assert g["value"] == 0.4 and g["default"] == 0.3 and g["unit"] == "-" and g["range"] == "0 <= x <= 2"
    assert rows["surge.limit_mps2"]["unit"] == "m/s^2" and not rows["algorithm"]["editable"]
    assert yaml.safe_load(tuning.update_document("surge.gain", "0.5")) == {"surge": {"gain": 0.5}}
    with pytest.raises(ConfigError):
        tuning.update_document("algorithm", "mpc")
    text = tuning.partial_file(cfg)
    assert yaml.safe_load(text) == {"algorithm": "classical", "surge": {"gain": 0.4}}
    assert tuning.config_of({"config": cfg.model_dump(mode="json")}) == cfg
    with pytest.raises(ConfigError):
        tuning.config_of({"nothing": 1})


def test_estop_acknowledgement_rules_and_messages():
    c = lambda mode, flags=0: wire.LegsCommand(np.ones(6), np.zeros(6), 0, mode, flags)  # noqa: E731
    assert acknowledges(c(wire.Mode.ESTOP), True)
    assert not acknowledges(c(wire.Mode.ESTOP, wire.FLAG_MEASUREMENT_LOST), True)
    assert acknowledges(c(wire.Mode.RAISING), False) and not acknowledges(c(wire.Mode.ESTOP), False)
    k = Keys("sim")
    assert "no leg command on motioncue/sim/legs/command at all" in EstopResult(True, 2.0).message(k)
    assert EstopResult(True, 1.0, 0.25, c(wire.Mode.ESTOP)).message(k) == (
        "e-stop engaged: the controller acknowledged (mode ESTOP) after 0.25 s; the platform descends to parked")
    assert "0 V because its leg measurements are lost" in EstopResult(True, 1, None, c(wire.Mode.ESTOP, 2)).message(k)


def test_listen_address():
    assert parse_listen("127.0.0.1:8080") == ("127.0.0.1", 8080) and parse_listen("[::1]:9") == ("::1", 9)
    for bad in ("8080", "host:x", ":80", "h:70000"):
        with pytest.raises(ConfigError, match="--listen"):
            parse_listen(bad)
    assert is_loopback("127.0.0.2") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.1")


class FakeBridge:
    """The bridge's methods without zenoh: records what the web API asked for."""

    def __init__(self, cfg):
        self.keys = Keys("sim")
        self.cfg = cfg
        self.puts = []

    def select(self, rig):
        self.keys = Keys(rig)

    def poll(self, model, directory, now_s=None):
        directory.on_key("motioncue/sim/health/fdm", True)

    def estop(self, engage, timeout_s):
        return EstopResult(engage, timeout_s, 0.1, wire.LegsCommand(np.ones(6), np.zeros(6), 0,
                                                                    wire.Mode.ESTOP if engage else wire.Mode.RAISING))

    def washout_current(self, timeout_s=2.0):
        return {"config": self.cfg.model_dump(mode="json"), "retunes": len(self.puts)}

    def retune(self, doc, timeout_s=5.0):
        from motioncue.cueing.washout import load_washout_config

        self.puts.append(doc)
        try:
            self.cfg = load_washout_config(self.keys.config_washout, data=yaml.safe_load(doc), base=self.cfg)
        except ConfigError as exc:
            return {"ok": False, "error": str(exc), "source": self.keys.config_washout}
        return {"ok": True, "source": self.keys.config_washout, "retunes": len(self.puts)}


def test_web_api_logins_actions_and_frames(platform, tmp_path):
    from aiohttp.test_utils import TestClient, TestServer

    from motioncue.cueing.washout import load_washout_config
    from motioncue.service.console.server import Console

    ops = Operators({"alice": "pw"})
    bridge = FakeBridge(load_washout_config())
    console = Console(bridge, lambda r: ConsoleModel(platform, r), ops, "sim", frame_hz=50)

    async def scenario():
        async with TestClient(TestServer(console.app())) as c:
            assert "motioncue console" in await (await c.get("/")).text()
            assert (await c.get("/static/console.js")).status == 200
            assert (await c.get("/static/../server.py")).status == 404
            assert (await c.post("/api/estop", json={"engage": True})).status == 401       # no login
            r = await c.post("/api/login", json={"user": "alice", "password": "wrong"})
            assert r.status == 401 and "login refused for user 'alice'" in (await r.json())["error"]
            assert (await c.post("/api/login", json={"user": "alice", "password": "pw"})).status == 200
            assert (await (await c.get("/api/me")).json()) == {"user": "alice"}
            r = await c.post("/api/estop", json={"engage": True}, headers={"Origin": "http://evil.example"})
            assert r.status == 403
            d = await (await c.post("/api/estop", json={"engage": True})).json()
            assert d["acknowledged"] and d["mode"] == "ESTOP" and "acknowledged (mode ESTOP)" in d["message"]
            d = await (await c.get("/api/washout")).json()
            assert d["available"] and any(r["key"] == "surge.gain" for r in d["rows"])
            r = await c.post("/api/washout", json={"key": "surge.gain", "value": "0.45"})
            assert r.status == 200 and (await r.json())["ok"]
            r = await c.post("/api/washout", json={"key": "surge.gain", "value": "-3"})
            assert r.status == 422 and "surge.gain" in (await r.json())["error"]
            y = await (await c.get("/api/washout.yaml")).text()
            assert yaml.safe_load(y) == {"algorithm": "classical", "surge": {"gain": 0.45}}
            ws = await c.ws_connect("/ws")
            init = json.loads((await ws.receive()).data)
            assert init["type"] == "init" and len(init["base_joints_m"]) == 6
            stop = asyncio.Event()
            task = asyncio.create_task(console.run_frames(stop))
            frame = json.loads((await ws.receive(timeout=5)).data)
            assert frame["type"] == "frame" and frame["rigs"] == [{"rig": "sim", "stages": ["fdm"]}]
            await ws.send_str(json.dumps({"select_rig": "other"}))
            assert json.loads((await ws.receive(timeout=5)).data)["type"] in ("init", "frame")
            stop.set()
            await task
            await ws.close()

    asyncio.run(scenario())
    assert bridge.keys.rig == "other" and len(bridge.puts) == 2


def test_the_page_loads_nothing_from_elsewhere():
    """Every asset ships in the package: no http(s) address, no CDN, in the page's files."""
    import re
    from importlib import resources

    static = resources.files("motioncue.service.console").joinpath("static")
    names = sorted(p.name for p in static.iterdir())
    assert names == ["console.css", "console.js", "index.html"]
    for n in names:
        text = static.joinpath(n).read_text()
        assert not re.search(r"https?://|//cdn|@import", text), n


@pytest.mark.parametrize("text, msg", [("127.0.0.1:http", r"--listen '127.0.0.1:http': port 'http' is not a number"),
                                       ("127.0.0.1:70000", r"--listen '127.0.0.1:70000': port 70000 out of range"),
                                       ("8080", r"expected HOST:PORT")])
def test_a_bad_listen_address_is_refused_naming_it(text, msg):
    from motioncue.errors import ConfigError
    from motioncue.service.console.run import parse_listen

    with pytest.raises(ConfigError, match=msg):
        parse_listen(text)
    assert parse_listen("[::1]:8081") == ("::1", 8081)
