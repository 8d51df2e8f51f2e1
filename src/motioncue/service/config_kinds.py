"""The kinds of configuration file (``motioncue config explain|check``): each one's schema, default and loader.

In the service layer because it is the lowest that sees every kind: the washouts and the
perception (cueing), the controller with its OS scheduling section ``realtime`` (validated by
the service: :func:`motioncue.service.rt.realtime_config`), the geometry and the linear model.
"""

from __future__ import annotations

from pathlib import Path

from motioncue.errors import MotioncueError

CONFIG_KINDS = ("washout", "mpc", "controller", "platform", "perception", "platform_model")


def config_kinds() -> dict:
    """KIND -> (schema, its default instance or None, sections held as mappings, shipped default file)."""
    from motioncue.config import config_dir
    from motioncue.control.controller import ControllerConfig
    from motioncue.control.model import ModelFile
    from motioncue.cueing.perception import PerceptionConfig
    from motioncue.cueing.washout import default_config
    from motioncue.cueing.washout.classical import ClassicalConfig
    from motioncue.cueing.washout.mpc import MPCConfig
    from motioncue.service.rt import RealtimeCfg
    from motioncue.stewart.geometry import GeometryConfig

    c = config_dir()
    ctrl_sections = {"realtime": RealtimeCfg}          # held as a mapping, validated by the service
    return {
        "washout": (ClassicalConfig, ClassicalConfig(), {}, c / "washout" / "classical.yaml"),
        "mpc": (MPCConfig, default_config("mpc"), {}, c / "washout" / "mpc.yaml"),
        "controller": (ControllerConfig, None, ctrl_sections, c / "controller.yaml"),
        "platform": (GeometryConfig, None, {}, c / "platform.yaml"),
        "perception": (PerceptionConfig, None, {}, c / "perception.yaml"),
        "platform_model": (ModelFile, None, {}, c / "platform_model.yaml"),
    }


def kind_of(path: Path, kinds: dict) -> str:
    """The kind of a config file, from its top-level keys (the schema holding most of them)."""
    from motioncue.config import load_yaml

    data = load_yaml(path)
    keys = set(data)
    if not keys:
        raise MotioncueError(f"{path}: an empty file; say which kind it is with --kind ({', '.join(kinds)})")
    if data.get("algorithm") == "mpc":
        return "mpc"
    score = {k: len(keys & set(v[0].model_fields)) for k, v in kinds.items()}
    best = max(score.values())
    winners = [k for k, n in score.items() if n == best]
    if best == 0 or len(winners) > 1:
        raise MotioncueError(f"{path}: cannot tell which kind of config this is from its keys {sorted(keys)}; "
                             f"give --kind ({', '.join(kinds)})")
    return winners[0]


def load_kind(kind: str, path: Path, sets=()):
    """Load and validate a config file of ``kind`` as the commands do; returns the model instance."""
    if sets and kind not in ("washout", "mpc"):
        raise MotioncueError("--set applies to washout configurations only")
    if kind in ("washout", "mpc"):
        from motioncue.cueing.washout import load_washout_config

        return load_washout_config(path, overrides=sets)
    if kind == "controller":
        from motioncue.rig import load_design
        from motioncue.service.rt import realtime_config

        d = load_design(str(path))               # also designs the controller
        realtime_config(d)                       # and checks its section realtime:
        return d.config
    if kind == "platform":
        from motioncue.rig import load_design, platform_for

        return platform_for(load_design(None), path).cfg
    if kind == "perception":
        from motioncue.cueing.perception import load_perception

        return load_perception(path)
    from motioncue.config import load
    from motioncue.control.model import ModelFile, load_model

    load_model(path)
    return load(ModelFile, path, prefix="model")


def explain(target: str, kind: str | None = None, sets=()) -> tuple[str, list, object]:
    """What ``config explain TARGET`` shows: (kind, every key's description, the file's values or None).

    ``target``: a kind (its schema's defaults; with ``sets``, the shipped file's values with them)
    or a file (of ``kind``, else guessed from its keys). A washout whose ``--set algorithm=...``
    chose the other algorithm is explained as the one in use.
    """
    from motioncue.config import describe

    kinds = config_kinds()
    value = None
    if target in kinds and not Path(target).is_file():
        kind = target
        if sets:
            value = load_kind(kind, kinds[kind][3], sets)
    else:
        p = Path(target)
        if not p.is_file():
            raise MotioncueError(f"{target}: neither a config kind ({', '.join(kinds)}) nor a file")
        kind = kind or kind_of(p, kinds)
        value = load_kind(kind, p, sets)
    model, default, sections, _ = kinds[kind]
    if value is not None and kind in ("washout", "mpc") and not isinstance(value, model):
        # --set algorithm=... (or --kind) chose the other washout: explain the one in use
        kind = value.algorithm if value.algorithm != "classical" else "washout"
        model, default, sections, _ = kinds[kind]
    return kind, describe(model, default, value, sections=sections), value


def check(file: str | Path, kind: str | None = None, sets=()) -> tuple[str, int]:
    """Validate ``file`` as the commands load it: (its kind, the number of its top-level keys)."""
    from motioncue.config import load_yaml

    p = Path(file)
    kinds = config_kinds()
    kind = kind or kind_of(p, kinds)
    load_kind(kind, p, sets)
    return kind, len(load_yaml(p))
