"""The kinematics stage: ``platform/pose_target`` -> IK + workspace clamp -> ``legs/target``."""

from __future__ import annotations

import numpy as np

from motioncue.service import wire
from motioncue.service.node import Node


class KinematicsNode(Node):
    """``platform/pose_target`` -> IK + workspace clamp -> ``legs/target``."""

    name = "kinematics"

    def loop(self) -> int:
        from motioncue.stewart.workspace import WorkspaceClamp

        x = self.args.extra
        d, pl = self.design_and_platform()
        clamp = WorkspaceClamp(pl, float(x.get("dt_s", 1.0 / 120.0)))
        clamp.step(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0]))    # compile (static and speed paths) before announcing
        clamp = WorkspaceClamp(pl, float(x.get("dt_s", 1.0 / 120.0)))
        clamp.reset()
        pub = self.publisher(self.keys.legs_target)

        def on_pose(h, p):
            res = clamp.step(p.pose_offset)
            msg = wire.LegsTarget(res.lengths_m, res.pose_offset, h.seq, wire.limits_to_mask(res.limits))
            pub.put(wire.encode(msg, h.seq, h.t_s))

        sub = self.on_each(self.keys.pose_target, wire.MsgType.POSE_TARGET, on_pose)
        self.wait_matching([pub])
        self.announce()
        self.stop.wait()
        sub.undeclare()
        return 0
