"""Platform profiles: ``config/platforms/NAME/profile.yaml`` and ``--platform NAME|PATH`` (docs/platforms.md).

A profile names a platform's files (geometry and limits, linear model or physics, controller,
washout, perception); resolving one reads YAML only, so a command can check ``--platform`` and
find the profile's washout file without importing the controller design (:mod:`motioncue.rig`
assembles the rig from it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import model_validator

from motioncue.config import Strict, config_dir, load, load_yaml
from motioncue.errors import ConfigError

#: the profile the Python API and most commands use; ``fly`` and ``up`` default to FLIGHT_PROFILE
DEFAULT_PROFILE = "paper"
FLIGHT_PROFILE = "full-size"


def profiles_dir() -> Path:
    """The shipped profiles: ``config/platforms/``."""
    return config_dir() / "platforms"


class ProfileFile(Strict):
    """``profile.yaml``: what a platform profile is made of (paths relative to its folder)."""

    name: str
    description: str = ""
    plant: Literal["linear", "nonlinear"] = "linear"
    platform: str = "platform.yaml"
    model: str | None = None
    physics: str | None = None
    controller: str = "controller.yaml"
    washout: str = "washout.yaml"
    perception: str = "perception.yaml"

    @model_validator(mode="after")
    def _one_model(self):
        if (self.model is None) == (self.physics is None):
            raise ValueError("give exactly one of model (a linear-model file) and physics (a physical description "
                             "the model is built from)")
        if self.plant == "nonlinear" and self.physics is None:
            raise ValueError("plant: nonlinear needs a physics description")
        return self


@dataclass(frozen=True)
class Profile:
    """A resolved platform profile: its name and the absolute paths of its files."""

    name: str
    folder: Path
    source: str
    plant: str
    platform_path: Path
    model_path: Path | None
    physics_path: Path | None
    controller_path: Path
    washout_path: Path
    perception_path: Path
    description: str = ""


def available_profiles() -> list[str]:
    """Names of the shipped profiles."""
    d = profiles_dir()
    return sorted(p.name for p in d.iterdir() if (p / "profile.yaml").is_file()) if d.is_dir() else []


def load_profile(folder_or_file: str | Path) -> Profile:
    """Load a profile from its folder or its ``profile.yaml``; errors name key and file."""
    p = Path(folder_or_file)
    f = p / "profile.yaml" if p.is_dir() else p
    cfg = load(ProfileFile, f, prefix="profile")
    base = f.parent

    def at(rel: str | None) -> Path | None:
        if rel is None:
            return None
        q = Path(rel)
        return q if q.is_absolute() else base / q

    out = Profile(name=cfg.name, folder=base, source=str(f), plant=cfg.plant, platform_path=at(cfg.platform),
                  model_path=at(cfg.model), physics_path=at(cfg.physics), controller_path=at(cfg.controller),
                  washout_path=at(cfg.washout), perception_path=at(cfg.perception), description=cfg.description)
    for key in ("platform", "model", "physics", "controller", "washout", "perception"):
        q = getattr(out, f"{key}_path")
        if q is not None and not q.is_file():
            raise ConfigError(f"profile.{key}: file not found: {q} ({f})")
    return out


def resolve_profile(spec: str | Path | None, default: str = DEFAULT_PROFILE) -> tuple[Profile, Path | None]:
    """``--platform NAME|PATH`` -> (profile, geometry override or None).

    NAME is a folder of ``config/platforms/``; PATH a profile folder, a ``profile.yaml``, or a
    geometry YAML (the paper's profile with that geometry and limits, as before profiles).
    """
    spec = default if spec is None else spec
    s = str(spec)
    named = profiles_dir() / s
    if "/" not in s and (named / "profile.yaml").is_file():
        return load_profile(named), None
    p = Path(s)
    if p.is_dir():
        if not (p / "profile.yaml").is_file():
            raise ConfigError(f"--platform: {p} is a folder without a profile.yaml")
        return load_profile(p), None
    if p.is_file():
        data = load_yaml(p)
        if "plant" in data or "name" in data and ("model" in data or "physics" in data):
            return load_profile(p), None
        return load_profile(profiles_dir() / DEFAULT_PROFILE), p
    raise ConfigError(f"--platform: no profile named {s!r} (shipped: {', '.join(available_profiles())}) "
                      f"and no such file or folder")
