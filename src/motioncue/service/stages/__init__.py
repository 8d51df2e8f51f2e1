"""The chain's stages as zenoh nodes, one module each; :func:`stage_class` maps a stage name to its node class.

A stage process imports only its own module: the controller's (filterpy, the observer, the
loop's kernels) is seconds of a start-up the other stages need not pay. :func:`run_stage`
checks a stage's options and runs it (``motioncue stage``: :mod:`.command`).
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


def _check_flags(name: str, flags: dict) -> None:
    """Refuse the flags that do not apply to stage ``name``, a bad washout configuration or source spec."""
    from motioncue.errors import MotioncueError

    sets = tuple(flags.get("washout_set") or ())
    if sets and name != "washout":
        raise MotioncueError("--set only applies to the washout stage")
    if flags.get("lookahead_s") and name != "fdm":
        raise MotioncueError("--lookahead-s only applies to the fdm stage")
    if name == "washout":
        from motioncue.cueing.washout import load_washout_config

        load_washout_config(flags.get("washout"), overrides=sets)
    if flags.get("source") is not None:
        from motioncue.cueing.sources import parse_source

        if name != "fdm":
            raise MotioncueError("--source only applies to the fdm stage")
        if flags.get("scenario"):
            raise MotioncueError("give the fdm stage --scenario or --source, not both")
        parse_source(flags["source"])


def run_stage(name: str, *, connect: list[str] | None = None, rig: str = "sim", zenoh_config: str | None = None,
              lockstep: bool = False, user: str | None = None, password_file: str | None = None, **flags) -> int:
    """Run stage ``name`` as a zenoh node until it ends; its exit code.

    ``flags`` are the stages' options as ``motioncue stage`` names them (``Options.from_flags``:
    ``scenario``, ``washout``, ``washout_set``, ``platform``, ...; another stage's are ignored).
    Flags that do not apply, a bad washout configuration or source spec and a half login
    (``user`` and ``password_file``, or MOTIONCUE_ZENOH_USER / _PASSWORD) are refused
    (:class:`~motioncue.errors.MotioncueError`) before any connection.
    """
    from motioncue.service.node import NodeArgs
    from motioncue.service.security import credentials_from

    _check_flags(name, flags)
    cls = stage_class(name)
    opts = cls.Options.from_flags(**flags)
    user, password = credentials_from(user, password_file)
    node = cls(NodeArgs(rig=rig, connect=connect, config_file=zenoh_config, lockstep=lockstep, options=opts,
                        user=user, password=password))
    return node.run()


__all__ = ["STAGES", "run_stage", "stage_class", "stage_module"]
