"""The one assembly of a rig from files: platform profile, controller design, platform, limits and plant.

Every entry point (the CLI, the zenoh stages, ``motioncue bench``, the tests) builds the chain's
static parts here, so they all get the same objects: the controller design on the linear
model, the platform with the leg capability that model implies (hold-voltage limit,
acceleration budget) at the design's voltage limit, the simulated plant the profile asks for
(the linear model, or the nonlinear physics), and the service sections of the controller YAML
(``safety``) validated with errors that name key and file; the OS-scheduling section
``realtime`` belongs to the service (:func:`motioncue.service.rt.realtime_config`).

**Platform profiles** (``config/platforms/NAME/profile.yaml``, docs/platforms.md): a folder with
the geometry and limits, either the linear model (``model:``, the paper's ADAMS model as printed)
or the physical description it is built from (``physics:``, :mod:`motioncue.stewart.physics`),
the controller settings, the default washout and perception. ``--platform NAME|PATH`` names a
shipped profile, a profile folder or its ``profile.yaml``; a geometry YAML (the old
``--platform FILE``) is the paper's profile with that geometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from motioncue.config import load
from motioncue.control.controller import Design, design, load_controller_config
from motioncue.control.model import LinearModel, ModelFile, leg_capability, load_model, model_from_file_data
from motioncue.errors import ConfigError
from motioncue.profiles import (DEFAULT_PROFILE, FLIGHT_PROFILE, Profile, ProfileFile, available_profiles,  # noqa: F401
                                load_profile, profiles_dir, resolve_profile)
from motioncue.stewart.geometry import GeometryConfig, Platform, load_platform
from motioncue.stewart.kinematics import joints

def load_design(config: str | Path | None = None, model: LinearModel | None = None) -> Design:
    """The eigenstructure design of a controller YAML (default ``config/controller.yaml``).

    Parameters
    ----------
    config : str or Path, optional
        The controller YAML; its ``model`` key names the linear-model file, relative to it.
    model : LinearModel, optional
        Design on this model instead (a profile's physics-built one); the YAML's ``model`` key is
        then ignored.
    """
    cfg, path = load_controller_config(config)
    if model is None:
        if cfg.model is None:
            raise ConfigError(f"controller.model: null means the platform profile builds the model; give a model "
                              f"file here or use --platform with a physics profile ({path})")
        mpath = Path(cfg.model)
        if not mpath.is_absolute():
            mpath = path.parent / mpath
        model = load_model(mpath)
    return design(model, cfg, str(path))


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


def physical_platform(physics_path: str | Path, geometry_path: str | Path):
    """The validated :class:`~motioncue.stewart.physics.PhysicalPlatform` of a physics file and a geometry file."""
    from motioncue.stewart import physics as ph

    pcfg = ph.load_physics(physics_path)
    g = load(GeometryConfig, geometry_path, prefix="platform")
    import numpy as np

    F, M = joints(g.base_radius_m, g.platform_radius_m, np.deg2rad(g.lambda_f_deg), np.deg2rad(g.lambda_m_deg))
    return ph.describe(pcfg, F, M, np.array(g.neutral_pose, float), g.leg_min_length_m, g.leg_max_length_m,
                       physics_src=str(physics_path), geometry_src=str(geometry_path),
                       platform_radius_m=g.platform_radius_m)


def physics_model(physical, source: str = "") -> LinearModel:
    """The linear model at neutral of a physical platform, through the model-file loader (one format)."""
    from motioncue.stewart import physics as ph

    data = ph.model_file_data(ph.linearise(physical))
    return model_from_file_data(ModelFile.model_validate(data), source or f"built from {physical.source}")


@dataclass(frozen=True)
class Rig:
    """A rig's static parts: the controller design, the platform it runs on, its profile and plant.

    Attributes
    ----------
    design : Design
    platform : Platform
    profile : Profile, optional
        The profile it came from (None for the bare :func:`load_design` / :func:`platform_for` path).
    physical : PhysicalPlatform, optional
        The physical description, for profiles built from one.
    choice : PlatformChoice, optional
        The ``--platform`` choice it was selected by (:func:`motioncue.flight.selection.select_platform`).
    """

    design: Design
    platform: Platform
    profile: Profile | None = None
    physical: object | None = None
    choice: object | None = None

    @property
    def name(self) -> str:
        """The profile's name (``platform`` in summaries and reports)."""
        return self.profile.name if self.profile is not None else "paper"

    @property
    def plant_kind(self) -> str:
        """The simulated plant: ``linear`` (the model) or ``nonlinear`` (the physics)."""
        return self.profile.plant if self.profile is not None else "linear"

    @property
    def plant_physics(self):
        """The physical platform when the simulated plant is the nonlinear one, else None."""
        return self.physical if self.plant_kind == "nonlinear" else None

    @property
    def perception_path(self) -> str | None:
        """The profile's perception YAML; None (no profile): config/perception.yaml."""
        return str(self.profile.perception_path) if self.profile is not None else None

    def fly_kwargs(self) -> dict:
        """Extra keyword arguments of :func:`motioncue.flight.inprocess.fly` for this rig's simulated plant."""
        return {} if self.plant_physics is None else {"physical": self.plant_physics}

    def control_loop(self, **kw):
        """A :class:`~motioncue.control.loop.ControlLoop` with the profile's simulated plant."""
        from motioncue.control.loop import ControlLoop

        return ControlLoop(self.design, self.platform, physical=self.plant_physics, **kw)

    def make_plant(self, sensor_noise_m: float, seed: int):
        """The profile's simulated plant alone (the plant stage)."""
        from motioncue.control.plant import NonlinearPlant, SimulatedPlant

        d, pl = self.design, self.platform
        if self.plant_physics is not None:
            return NonlinearPlant(self.plant_physics, d.model.H, d.model.E, pl.neutral_lengths_m, d.T, sensor_noise_m,
                                  seed)
        plant = SimulatedPlant.for_model(d.model, d.T, pl.neutral_lengths_m, None, sensor_noise_m, seed)
        plant.set_end_stops(*pl.stroke_bounds(with_margin=False))      # it stands in for hardware
        return plant


#: rigs a zygote loaded before forking its stages (:func:`preload_rig`), by load_rig's arguments
_PRELOADED: dict[tuple, Rig] = {}


def _rig_key(config, platform, default_profile: str) -> tuple:
    return (None if config is None else str(config), None if platform is None else str(platform), default_profile)


def preload_rig(config: str | Path | None = None, platform: str | Path | None = None) -> Rig:
    """:func:`load_rig`, kept for this process's later calls with the same arguments (and its forks').

    Only the stages' zygote (:mod:`motioncue.service.zygote`) uses it: its children, forked
    within seconds, run the rig as it was when the run started instead of reading and
    designing it again each.
    """
    rig = load_rig(config, platform)
    _PRELOADED[_rig_key(config, platform, DEFAULT_PROFILE)] = rig
    return rig


def rig_facts(rig: Rig) -> dict:
    """What ``motioncue up`` needs of a loaded rig, as JSON (the zygote's ``rig`` answer): its name,
    plant kind and washout file."""
    return {"name": rig.name, "plant_kind": rig.plant_kind, "washout_path": str(rig.profile.washout_path)}


def load_rig(config: str | Path | None = None, platform: str | Path | None = None, *,
             default_profile: str = DEFAULT_PROFILE) -> Rig:
    """Design, platform and plant of a profile (``platform``: NAME|PATH, default ``default_profile``).

    Parameters
    ----------
    config : str or Path, optional
        A controller YAML overriding the profile's (its ``model`` key, if set, names the model;
        if null the profile supplies it).
    platform : str or Path, optional
        Profile name, profile folder or ``profile.yaml``, or a geometry YAML (legacy: the paper's
        profile with that geometry).
    default_profile : str
        The profile when ``platform`` is None.
    """
    kept = _PRELOADED.get(_rig_key(config, platform, default_profile))
    if kept is not None:
        return kept
    prof, geometry = resolve_profile(platform, default_profile)
    cfg_path = Path(config) if config is not None else prof.controller_path
    cfg, _ = load_controller_config(cfg_path)
    physical = None
    model = None
    if prof.physics_path is not None:
        physical = physical_platform(prof.physics_path, geometry or prof.platform_path)
    if config is not None and cfg.model is not None:
        model = None                      # the given controller YAML names its own model
    elif prof.model_path is not None:
        model = load_model(prof.model_path)
    else:
        model = physics_model(physical)
    d = load_design(cfg_path, model)
    if physical is not None and d.config.voltage_limit_v > physical.voltage_limit_v:
        raise ConfigError(f"controller.voltage_limit_v: {d.config.voltage_limit_v} V exceeds the actuators' "
                          f"voltage_limit_v {physical.voltage_limit_v} V ({physical.source}) ({cfg_path})")
    return Rig(design=d, platform=platform_for(d, geometry or prof.platform_path), profile=prof, physical=physical)
