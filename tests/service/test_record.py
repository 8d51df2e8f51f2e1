"""Recordings as a person makes them: ``fly --fast --transport zenoh --record X.mcap`` read back with the ``mcap``
reader gives log.csv's values; the recording replays to the recorded leg commands; ``motioncue record`` ends
cleanly on Ctrl-C; bad paths are refused before anything flies."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from _support.net import kill_leftovers, start_router, stop_process, wait_for
from motioncue.cli import main
from motioncue.service import wire
from motioncue.service.transport import free_port, open_session

pytestmark = pytest.mark.rig          # starts a rig's processes: one such test at a time (tests/conftest.py)

mcap_reader = pytest.importorskip("mcap.reader")
jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parents[2]
FLIGHT_S = 3.0
FLY_TIMEOUT_S = 400.0
AC = "motioncue/sim/aircraft/state"


def _motioncue(*args, timeout_s: float = FLY_TIMEOUT_S) -> subprocess.CompletedProcess:
    """Run the CLI in a fresh process group; killed with its group if it outlives ``timeout_s``."""
    proc = subprocess.Popen([sys.executable, "-m", "motioncue", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, cwd=ROOT)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=30)
        raise AssertionError(f"motioncue {' '.join(args)} did not end within {timeout_s} s:\n{err[-3000:]}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _lockstep(tmp: Path, name: str, *extra: str) -> tuple[subprocess.CompletedProcess, Path]:
    port = free_port()
    out = tmp / name
    r = _motioncue("fly", "--fast", "--transport", "zenoh", "--platform", "paper", "--connect", f"tcp/127.0.0.1:{port}",
                   "--out", str(out), "--no-plots", *extra)
    kill_leftovers(f"127.0.0.1:{port}", f"the lockstep flight {name}")
    assert r.returncode == 0, r.stderr[-3000:]
    return r, out


def _messages(path: Path) -> dict:
    """topic -> [(schema, channel, message, decoded JSON)] in log-time order."""
    out = defaultdict(list)
    with path.open("rb") as f:
        for s, c, m in mcap_reader.make_reader(f).iter_messages():
            out[c.topic].append((s, c, m, json.loads(m.data)))
    return out


def _log(path: Path) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(path.open()))
    return rows[0], rows[1:]


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("record")
    mcap = tmp / "X.mcap"
    r, out = _lockstep(tmp, "flight", "--duration", str(FLIGHT_S), "--record", str(mcap))
    assert f"recorded every key of rig sim to {mcap}" in r.stderr
    return mcap, out, _messages(mcap)


@pytest.mark.wallclock
def test_the_recording_reads_back_to_the_values_of_log_csv(flight):
    mcap, out, msgs = flight
    head, rows = _log(out / "log.csv")
    col = {c: i for i, c in enumerate(head)}
    ac = {d["seq"]: d for *_, d in msgs[AC]}
    tg = {d["seq"]: d for *_, d in msgs["motioncue/sim/legs/target"]}
    po = {d["seq"]: d for *_, d in msgs["motioncue/sim/platform/pose_target"]}
    # log.csv's rows are the FDM steps through every stage (zenoh_runner.result_from_recording), in seq order
    seqs = sorted(s for s in ac if s in tg and s in po)
    assert len(seqs) == len(rows) and len(rows) >= FLIGHT_S * 120
    # the voltages of a row: the last command (lockstep: seq > 0) engaged on that step's target
    last = {}
    for *_, c in sorted(msgs["motioncue/sim/legs/command"], key=lambda x: x[3]["seq"]):
        if c["seq"] > 0 and c["mode_name"] in ("ENGAGED", "FADING"):
            last[c["target_seq"]] = c
    g9 = lambda x: f"{x:.9g}"          # noqa: E731 - log.csv's format of these columns
    for s, row in zip(seqs, rows):
        a = ac[s]
        assert g9(a["t_s"]) == row[col["t_s"]]
        # the aircraft's motion: log.csv keeps it at repr precision, the recording too: the same floats
        for k, names in (("f_pilot_body_mps2", ("f_x_mps2", "f_y_mps2", "f_z_mps2")),
                         ("omega_body_rad_s", ("p_rad_s", "q_rad_s", "r_rad_s"))):
            assert a[k] == [float(row[col[n]]) for n in names], (s, k)
        assert [g9(x) for x in tg[s]["lengths_m"]] == [row[col[f"leg{i}_target_m"]] for i in range(1, 7)], s
        assert [g9(x) for x in last[s]["voltages_v"]] == [row[col[f"u{i}_v"]] for i in range(1, 7)], s
        assert int(a["on_ground"]) == int(row[col["on_ground"]])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recording"] == str(mcap) and summary["transport"] == "zenoh-lockstep"


@pytest.mark.wallclock
def test_every_channel_has_a_json_schema_and_its_key_as_topic(flight):
    mcap, _, msgs = flight
    assert not list(mcap.parent.glob(".X.mcap.*")), "a temporary file was left"
    expected = {f"motioncue/sim/{k}" for k in ("aircraft/state", "platform/pose_target", "legs/target", "legs/command",
                                               "legs/measured", "sync/period_done")}
    expected |= {f"motioncue/sim/health/{s}" for s in ("fdm", "washout", "kinematics", "controller", "plant")}
    assert expected <= set(msgs), sorted(set(msgs))
    with mcap.open("rb") as f:
        r = mcap_reader.make_reader(f)
        summ = r.get_summary()
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    assert meta["motioncue"]["rig"] == "sim" and meta["motioncue"]["mode"] == "zenoh-lockstep"
    assert {c.topic for c in summ.channels.values()} == set(msgs)      # one channel per key
    for topic, lst in msgs.items():
        schema, ch, _, _ = lst[0]
        assert schema.encoding == "jsonschema" and ch.message_encoding == "json", topic
        js = json.loads(schema.data)
        jsonschema.Draft202012Validator.check_schema(js)
        for _, _, m, d in lst[:: max(1, len(lst) // 50)]:
            jsonschema.validate(d, js)
            if "wall_time_s" in d:            # a wire message: publish time and sequence from its header
                assert m.publish_time == round(d["wall_time_s"] * 1e9) and m.sequence == d["seq"]
                assert m.log_time >= m.publish_time - 10**9    # received after it was sent (same clock)
    cmd = msgs["motioncue/sim/legs/command"][0][3]
    assert cmd["mode"] == int(wire.Mode.ENGAGED) and cmd["mode_name"] == "ENGAGED" and len(cmd["voltages_v"]) == 6


@pytest.mark.wallclock
def test_replay_of_the_recording_flies_the_recorded_leg_commands(flight, tmp_path):
    mcap, out, _ = flight
    head, rec_rows = _log(out / "log.csv")
    # over zenoh in lockstep, as it was recorded: log.csv cell for cell
    _, z = _lockstep(tmp_path, "replay-zenoh", "--source", f"replay:{mcap}")
    assert (z / "log.csv").read_text() == (out / "log.csv").read_text()
    # in-process: the same as a replay of log.csv (whose aircraft columns are at full precision), bit for bit; the
    # fused in-process chain differs from the stage-by-stage one by rounding only
    for src, name in ((f"replay:{mcap}", "mcap"), (f"replay:{out / 'log.csv'}", "csv")):
        r = CliRunner().invoke(main, ["fly", "--source", src, "--fast", "--platform", "paper", "--no-plots",
                                      "--out", str(tmp_path / name)], catch_exceptions=False)
        assert r.exit_code == 0, r.output
    assert (tmp_path / "mcap" / "log.csv").read_text() == (tmp_path / "csv" / "log.csv").read_text()
    _, rows = _log(tmp_path / "mcap" / "log.csv")
    assert len(rows) == len(rec_rows)
    idx = [head.index(c) for c in head if c.startswith(("u", "leg")) and c.endswith(("_v", "_target_m"))]
    a = np.array([[float(r[i]) for i in idx] for r in rows])
    b = np.array([[float(r[i]) for i in idx] for r in rec_rows])
    assert np.max(np.abs(a - b)) <= 1e-9


@pytest.mark.parametrize("args, match", [
    (["fly", "--fast", "--transport", "zenoh", "--record", "{file}/x.mcap"], r"--record {file}/x\.mcap: cannot write in folder {file}"),
    (["fly", "--record", "{tmp}/x.txt"], r"--record {tmp}/x\.txt: not an \.mcap file name"),
    (["fly", "--record", "/proc/x.mcap"], r"--record /proc/x\.mcap: cannot write in folder /proc"),
    (["fly", "--fast", "--record", "{tmp}/x.mcap"], r"--record records the zenoh keys the stages publish; an "
                                                   r"in-process --fast flight publishes none"),
    (["up", "--record", "{file}/x.mcap"], r"--record {file}/x\.mcap: cannot write in folder {file}"),
    (["record", "{tmp}/x.txt"], r"record {tmp}/x\.txt: not an \.mcap file name"),
    (["record", "{file}/x.mcap"], r"record {file}/x\.mcap: cannot write in folder {file}"),
])
def test_a_bad_record_path_is_refused_before_anything_starts(tmp_path, args, match):
    (tmp_path / "file").write_text("a file, not a folder")
    port = free_port()
    fill = lambda s: s.format(tmp=tmp_path, file=tmp_path / "file")      # noqa: E731
    r = CliRunner().invoke(main, [fill(a) for a in args] + ["--connect", f"tcp/127.0.0.1:{port}", "--platform", "paper"]
                           if args[0] != "record" else [fill(a) for a in args] + ["--connect", f"tcp/127.0.0.1:{port}"])
    assert r.exit_code == 2, r.output
    assert "motioncue: error: " in r.output and re.search(fill(match), r.output), r.output
    assert "start-up" not in r.output and "router" not in r.output         # nothing started
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]          # nothing written


def _publish(session, key: str, msgs: list[bytes]) -> None:
    import zenoh

    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    try:
        assert wait_for(lambda: pub.matching_status.matching, 20.0), f"no subscriber matched {key}"
        for b in msgs:
            pub.put(b)
    finally:
        pub.undeclare()


@pytest.mark.wallclock
def test_ctrl_c_during_record_leaves_a_valid_file(tmp_path):
    router, ep, port = start_router(tmp_path / "router.log")
    path = tmp_path / "live.mcap"
    proc = None
    try:
        proc = subprocess.Popen([sys.executable, "-m", "motioncue", "record", str(path), "--connect", ep],
                                stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=ROOT)
        rng = np.random.default_rng(3)
        sent = [wire.AircraftState(rng.normal(size=3), rng.normal(size=3) / 7, rng.normal(size=3), rng.normal(size=3),
                                   float(i), 30.0 + i / 3, i % 2 == 0) for i in range(200)]
        with open_session("client", [ep]) as s:
            _publish(s, AC, [wire.encode(m, i + 1, i / 120) for i, m in enumerate(sent)])
            _publish(s, "motioncue/sim/config/washout", [b"surge: {gain: 0.4}\n"])
            time.sleep(1.0)                                   # delivery to the recorder (loopback)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
        err = proc.stderr.read()
    finally:
        if proc is not None:
            stop_process(proc, signal.SIGKILL)
        stop_process(router)
    assert rc == 130, err
    assert "recorded 201 messages on 2 keys" in err, err
    assert [p.name for p in tmp_path.iterdir() if p.suffix != ".log"] == ["live.mcap"]     # no temporary file left
    msgs = _messages(path)
    got = [d for *_, d in msgs[AC]]
    assert [d["seq"] for d in got] == list(range(1, 201))
    for d, m in zip(got, sent):          # every number as published
        assert d["f_pilot_body_mps2"] == m.f_pilot_body_mps2.tolist() and d["vc_mps"] == m.vc_mps
        assert d["omega_body_rad_s"] == m.omega_body_rad_s.tolist() and d["on_ground"] == m.on_ground
    assert msgs["motioncue/sim/config/washout"][0][3] == {"yaml": "surge: {gain: 0.4}\n"}


@pytest.mark.wallclock
def test_record_duration_and_an_unreachable_router(tmp_path):
    router, ep, _ = start_router(tmp_path / "router.log")
    try:
        r = _motioncue("record", str(tmp_path / "quiet.mcap"), "--connect", ep, "--duration", "1", timeout_s=60)
    finally:
        stop_process(router)
    assert r.returncode == 0 and "recorded 0 messages on 0 keys" in r.stderr, r.stderr
    assert _messages(tmp_path / "quiet.mcap") == {}
    r = _motioncue("record", str(tmp_path / "none.mcap"), "--connect", f"tcp/127.0.0.1:{free_port()}", timeout_s=60)
    assert r.returncode == 3 and "no zenoh router reachable" in r.stderr, r.stderr
    assert not list(tmp_path.glob("*none.mcap*"))


@pytest.mark.wallclock
def test_up_record_holds_the_service_from_start_up_to_the_park(tmp_path):
    import threading

    port = free_port()
    path = tmp_path / "up.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "motioncue", "up", "--connect",
                             f"tcp/127.0.0.1:{port}", "--record", str(path)], stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=ROOT)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        engaged = wait_for(lambda: any("controller: ENGAGED" in x for x in err) or proc.poll() is not None, 240.0)
        assert engaged and proc.poll() is None, "".join(err)
        time.sleep(1.0)                                      # a second of flight
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        reader.join(timeout=10)
        kill_leftovers(f"127.0.0.1:{port}", "up --record")
    text = "".join(err)
    assert rc == 130, text
    assert re.search(rf"recorded \d+ messages on \d+ keys to {re.escape(str(path))}", text), text
    msgs = _messages(path)
    modes = [d["mode_name"] for *_, d in msgs["motioncue/sim/legs/command"]]
    assert modes[0] in ("PARKED", "RAISING") and {"ENGAGED", "PARKING"} <= set(modes), sorted(set(modes))
    # up's own subscriber saw the controller end in the mode the recording ends with (PARKED; on a
    # loaded machine a measurement loss during the park can end it in ESTOP: the park is
    # tests/service/test_interrupt.py's business, the recording's is to hold it to the end)
    last = re.search(r"controller's last mode (\w+)", text)
    assert last and modes[-1] == last.group(1), (modes[-5:], text)
    assert len(msgs[AC]) > 60                                # the flight's aircraft states (120 Hz)
    for stage in ("fdm", "washout", "kinematics", "controller", "plant"):
        alive = [d["alive"] for *_, d in msgs[f"motioncue/sim/health/{stage}"]]
        assert alive[0] is True and alive[-1] is False, (stage, alive)    # came up, went at the stop


def test_a_drain_with_a_time_budget_leaves_the_rest_for_the_next(tmp_path):
    from collections import deque

    from motioncue.flight.recording import McapRecordingWriter
    from motioncue.flight.recorder import KeyTap

    b = wire.encode(wire.Estop(True, 1), 1, 0.0)
    with McapRecordingWriter(tmp_path / "b.mcap") as w:
        tap = KeyTap.__new__(KeyTap)                     # no session: the buffer as the stamping thread fills it
        tap.writer, tap.malformed = w, 0
        tap._buf = deque((i, "motioncue/sim/estop", b) for i in range(1000))
        tap._buf.append((1000, "motioncue/sim/estop", b"MC\x01"))               # malformed: counted, not written
        assert tap.drain(max_s=0.0) == 63 and tap.backlog == 938 and w.n_messages == 63     # checks every 64
        assert tap.drain() == 938 and tap.backlog == 0 and w.n_messages == 1000 and tap.malformed == 1
    assert len(_messages(tmp_path / "b.mcap")["motioncue/sim/estop"]) == 1000


@pytest.mark.wallclock
def test_ctrl_c_during_a_real_time_fly_finishes_its_recording(tmp_path):
    import threading

    port = free_port()
    path = tmp_path / "rt.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "motioncue", "fly", "--connect", f"tcp/127.0.0.1:{port}",
                             "--out", str(tmp_path / "out"), "--no-plots", "--record", str(path)],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, start_new_session=True,
                            cwd=ROOT)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: any("engaged: the platform follows" in x for x in err) or proc.poll() is not None,
                        240.0) and proc.poll() is None, "".join(err)
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        reader.join(timeout=10)
        kill_leftovers(f"127.0.0.1:{port}", "fly --record")
    assert rc == 130, "".join(err)
    assert not list(tmp_path.glob(".rt.mcap.*")), "a temporary file was left"
    msgs = _messages(path)
    modes = {d["mode_name"] for *_, d in msgs["motioncue/sim/legs/command"]}
    assert {"RAISING", "ENGAGED", "PARKING"} <= modes, modes            # the raise, the flight, the park
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["recording"] == str(path)
    head, rows = _log(tmp_path / "out" / "log.csv")
    ac = {d["seq"] for *_, d in msgs[AC]}
    assert len(ac) >= len(rows) > 0                                     # every row's aircraft state is recorded
