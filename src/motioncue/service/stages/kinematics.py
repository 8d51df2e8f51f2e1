"""The kinematics stage: ``platform/pose_target`` -> IK + workspace clamp -> ``legs/target``."""

from __future__ import annotations

import numpy as np

from motioncue.service import wire

from motioncue.service.node import Node


def warm(rig, dt_s: float) -> None:
    """Compile the clamp's kernels (static and speed paths) on ``rig`` (before announcing; the zygote's warm-up)."""
    from motioncue.stewart.workspace import WorkspaceClamp

    WorkspaceClamp(rig.platform, float(dt_s)).step(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0]))


class KinematicsNode(Node):
    """``platform/pose_target`` -> IK + workspace clamp -> ``legs/target``."""

    name = "kinematics"     # its options: the common ones (platform, controller YAML for limits, FDM step)

    def loop(self) -> int:
        """Clamp every pose target and publish its legs target until stopped."""
        from motioncue.stewart.workspace import WorkspaceClamp

        d, pl = self.design_and_platform()
        warm(self.rig, float(self.opts.dt_s))
        clamp = WorkspaceClamp(pl, float(self.opts.dt_s))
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
