"""YAML loading and validation shared by every config file.

Each file is parsed with PyYAML's safe loader and validated by a pydantic model
that forbids unknown keys; errors name the dotted key, the offending value and
the file, e.g. ``washout.surge.hp_omega_rad_s: must be > 0, got -1.0
(config/washout/classical.yaml)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from motioncue.errors import ConfigError

#: Folder holding the shipped configuration (``config/`` at the project root,
#: also installed next to the package for non-editable installs).
_PKG_DIR = Path(__file__).resolve().parent


def config_dir() -> Path:
    """Return the shipped ``config/`` folder."""
    for candidate in (_PKG_DIR.parent.parent / "config", _PKG_DIR / "_data" / "config"):
        if candidate.is_dir():
            return candidate
    raise ConfigError(f"cannot find the shipped config/ folder near {_PKG_DIR}")


def project_dir() -> Path:
    """Return the project root (holds ``config/`` and ``aircraft/``)."""
    return config_dir().parent


class Strict(BaseModel):
    """Base of all config models: unknown keys are refused, values are not coerced silently."""

    model_config = ConfigDict(extra="forbid", frozen=True)


M = TypeVar("M", bound=BaseModel)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML mapping, raising :class:`ConfigError` that names the file."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {p}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {p}: {exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"malformed YAML in {p}{where}: {problem}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    return data


def format_validation_error(exc: ValidationError, source: str, prefix: str = "") -> str:
    """Turn a pydantic error into lines ``key: message, got value (source)``."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        key = f"{prefix}.{loc}" if prefix and loc else (prefix or loc or "<root>")
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] == "missing":
            msg = "required key is missing"
        got = "" if err["type"] in ("missing", "extra_forbidden") else f", got {err.get('input')!r}"
        lines.append(f"{key}: {msg}{got} ({source})")
    return "; ".join(lines)


def validate(model: type[M], data: Any, source: str | Path, prefix: str = "") -> M:
    """Validate ``data`` against ``model``; errors name key, value and ``source``."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(source), prefix)) from None


def load(model: type[M], path: str | Path, prefix: str = "") -> M:
    """Load and validate one YAML file."""
    return validate(model, load_yaml(path), path, prefix)
