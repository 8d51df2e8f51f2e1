"""A stage's sample handling (Node.on_each), without a network: decode, lock, errors counted."""

import types

import numpy as np

from motioncue.service import wire
from motioncue.service.node import Node, NodeArgs


class _Session:
    def declare_subscriber(self, key, cb):
        self.key, self.cb = key, cb
        return "subscriber"


def _sample(buf: bytes):
    return types.SimpleNamespace(payload=types.SimpleNamespace(to_bytes=lambda: buf))


def _pose(seq: int, x: float) -> bytes:
    return wire.encode(wire.PoseTarget(np.array([x, 0, 0, 0, 0, 0.0])), seq, seq / 120)


def test_on_each_runs_the_core_per_sample_and_survives_bad_ones(capsys):
    node = Node(NodeArgs())
    node.name = "kinematics"
    node.session = _Session()
    key = node.keys.pose_target
    seen, locked = [], []

    def fn(h, p):
        locked.append(node.lock.locked())
        if p.pose_offset[0] > 0.5:
            raise ValueError("boom")
        seen.append(h.seq)

    assert node.on_each(key, wire.MsgType.POSE_TARGET, fn) == "subscriber" and node.session.key == key
    cb = node.session.cb
    cb(_sample(_pose(1, 0.01)))
    cb(_sample(b"\x00garbage"))                       # malformed: dropped and counted
    cb(_sample(_pose(3, 0.9)))                        # the core raises: logged and counted
    cb(_sample(wire.encode(wire.Estop(True), 4, 0.0)))  # the wrong message type: dropped
    cb(_sample(_pose(5, 0.02)))
    assert seen == [1, 5] and all(locked)
    assert node.malformed == {key: 2} and node.errors == {key: 1}
    err = capsys.readouterr().err
    assert f"error #1 handling a sample on {key}: ValueError: boom" in err
    assert f"dropped malformed sample #1 on {key}" in err
    node.stop.set()                                   # stopping: samples are ignored
    cb(_sample(_pose(6, 0.0)))
    assert seen == [1, 5]
