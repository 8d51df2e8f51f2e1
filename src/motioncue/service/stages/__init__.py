"""The chain's stages as zenoh nodes, one module each; ``STAGES`` maps a stage name to its node class."""

from motioncue.service.stages.controller import ControllerNode
from motioncue.service.stages.fdm import FdmNode
from motioncue.service.stages.kinematics import KinematicsNode
from motioncue.service.stages.plant import PlantNode
from motioncue.service.stages.washout import WashoutNode

STAGES = {"fdm": FdmNode, "washout": WashoutNode, "kinematics": KinematicsNode, "controller": ControllerNode,
          "plant": PlantNode}

__all__ = ["STAGES", "ControllerNode", "FdmNode", "KinematicsNode", "PlantNode", "WashoutNode"]
