"""The chain's stages as zenoh nodes, one module each; :func:`stage_class` maps a stage name to its node class.

A stage process imports only its own module: the controller's (filterpy, the observer, the
loop's kernels) is seconds of a start-up the other stages need not pay.
"""

from importlib import import_module

#: stage name -> (module, node class)
STAGES = {"fdm": ("fdm", "FdmNode"), "washout": ("washout", "WashoutNode"),
          "kinematics": ("kinematics", "KinematicsNode"), "controller": ("controller", "ControllerNode"),
          "plant": ("plant", "PlantNode")}


def stage_module(name: str):
    """The module of stage ``name`` (imported: its node class and its ``warm``)."""
    return import_module(f"motioncue.service.stages.{STAGES[name][0]}")


def stage_class(name: str):
    """The node class of stage ``name`` (importing its module only)."""
    return getattr(stage_module(name), STAGES[name][1])


__all__ = ["STAGES", "stage_class", "stage_module"]
