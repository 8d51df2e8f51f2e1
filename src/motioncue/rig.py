"""The one assembly of a rig from files: controller design, platform, limits and service settings.

Every entry point (the CLI, the zenoh stages, ``motioncue bench``, the tests) builds the chain's
static parts here, so they all get the same objects: the controller design on the linear
model, the platform with the leg capability that model implies (hold-voltage limit,
acceleration budget) at the design's voltage limit, and the service sections of the
controller YAML (``safety``) validated with errors that name key and file; the OS-scheduling
section ``realtime`` belongs to the service (:func:`motioncue.service.rt.realtime_config`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from motioncue.control.controller import Design, design, load_controller_config
from motioncue.control.model import leg_capability, load_model
from motioncue.stewart.geometry import Platform, load_platform


def load_design(config: str | Path | None = None) -> Design:
    """The eigenstructure design of a controller YAML (default ``config/controller.yaml``).

    Parameters
    ----------
    config : str or Path, optional
        The controller YAML; its ``model`` key names the linear-model file, relative to it.
    """
    cfg, path = load_controller_config(config)
    mpath = Path(cfg.model)
    if not mpath.is_absolute():
        mpath = path.parent / mpath
    return design(load_model(mpath), cfg, str(path))


def platform_for(d: Design | None, platform: str | Path | None = None) -> Platform:
    """The platform of a geometry YAML with the leg capability of design ``d``'s model.

    Parameters
    ----------
    d : Design, optional
        Supplies the linear model and the voltage limit (V); without it the platform has no
        hold-voltage limit.
    platform : str or Path, optional
        Geometry-and-limits YAML (default ``config/platform.yaml``).
    """
    cap = None if d is None else leg_capability(d.model, d.config.voltage_limit_v)
    return load_platform(platform, cap)


@dataclass(frozen=True)
class Rig:
    """A rig's static parts: the controller design and the platform it runs on."""

    design: Design
    platform: Platform


def load_rig(config: str | Path | None = None, platform: str | Path | None = None) -> Rig:
    """Design and platform from a controller YAML and a geometry YAML (defaults: the shipped ones)."""
    d = load_design(config)
    return Rig(design=d, platform=platform_for(d, platform))
