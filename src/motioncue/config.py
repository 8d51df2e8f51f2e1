"""YAML loading and validation shared by every config file.

Each file is parsed with PyYAML's safe loader and validated by a pydantic model
that forbids unknown keys and runs in pydantic's strict mode (``gain: "0.6"`` and
``enabled: "yes"`` are refused; an integer is accepted where a float is expected);
errors name the dotted key, the offending value and where it came from, e.g.
``washout.surge.hp_omega_rad_s: Input should be greater than 0, got -1.0
(config/washout/classical.yaml)``.

Layered documents (:func:`merge_layers`): defaults, then a file holding only the keys it
changes, then ``--set KEY=VALUE`` overrides (:func:`parse_set`), merged key by key; an
error names the layer that supplied the offending value. :func:`describe` lists every key
of a schema with its unit, range, default and description (``motioncue config explain``).
"""

from __future__ import annotations

import re
import types
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Annotated, Any, Iterable, Literal, TypeVar, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator
from pydantic_core import PydanticUndefined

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
    """Return the folder that holds the shipped ``config/`` and ``aircraft/`` folders.

    The project root for a source checkout or an editable install; ``motioncue/_data``
    inside the installed package for a wheel (see :func:`config_dir`, :func:`aircraft_dir`).
    """
    return config_dir().parent


def aircraft_dir() -> Path:
    """Return the shipped ``aircraft/`` folder (scenario scripts and aircraft overlays).

    Looked up like :func:`config_dir`: next to ``config/`` at the project root, else in
    ``motioncue/_data/aircraft`` of an installed wheel.
    """
    for candidate in (_PKG_DIR.parent.parent / "aircraft", _PKG_DIR / "_data" / "aircraft"):
        if candidate.is_dir() and (candidate.parent / "config").is_dir():
            return candidate
    raise ConfigError(f"cannot find the shipped aircraft/ folder near {_PKG_DIR}")


def _coerce_containers(value: Any, annotation: Any) -> Any:
    """Turn YAML lists into the tuples (and tuples into the lists) an annotation asks for; str into Path.

    Strict mode refuses a list for a tuple field, although YAML has no tuples; nothing else
    is converted (a string stays a string, so ``"0.6"`` for a float is still refused).
    """
    origin = get_origin(annotation)
    if origin is Annotated:
        return _coerce_containers(value, get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        if value is None:
            return value
        for arm in get_args(annotation):
            if arm is type(None):
                continue
            out = _coerce_containers(value, arm)
            if out is not value:
                return out
        return value
    if origin is tuple and isinstance(value, (list, tuple)):
        args = get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce_containers(v, args[0]) for v in value)
        if len(args) == len(value):
            return tuple(_coerce_containers(v, a) for v, a in zip(value, args))
        return tuple(value)
    if origin is list and isinstance(value, (list, tuple)):
        args = get_args(annotation)
        return [_coerce_containers(v, args[0]) if args else v for v in value]
    if isinstance(annotation, type) and issubclass(annotation, PurePath) and isinstance(value, str):
        return Path(value)
    return value


class Strict(BaseModel):
    """Base of all config models: unknown keys are refused, values are not coerced.

    Pydantic strict mode: a number must be a number (an int is fine for a float, a bool
    is not), a flag a YAML boolean, a string a string. Only containers are adapted to the
    annotation (a YAML list for a tuple), and a string for a path.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    @field_validator("*", mode="before")
    @classmethod
    def _containers(cls, value, info):
        f = cls.model_fields.get(info.field_name)
        return value if f is None else _coerce_containers(value, f.annotation)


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


Origins = dict[tuple, str]


def _origin_of(loc: tuple, origins: Origins | None, source: str) -> str:
    """The source of the longest prefix of ``loc`` that some layer set, else ``source``."""
    if origins:
        for n in range(len(loc), 0, -1):
            o = origins.get(tuple(loc[:n]))
            if o is not None:
                return o
    return source


def format_validation_error(exc: ValidationError, source: str, prefix: str = "",
                            origins: Origins | None = None) -> str:
    """Turn a pydantic error into lines ``key: message, got value (source)``.

    ``origins`` (from :func:`merge_layers`) maps key paths to the layer that set them, so
    that each line names the file or ``--set`` option its value came from.
    """
    lines = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        dotted = ".".join(str(p) for p in loc)
        key = f"{prefix}.{dotted}" if prefix and dotted else (prefix or dotted or "<root>")
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] == "missing":
            msg = "required key is missing"
        got = "" if err["type"] in ("missing", "extra_forbidden") else f", got {err.get('input')!r}"
        lines.append(f"{key}: {msg}{got} ({_origin_of(loc, origins, source)})")
    return "; ".join(lines)


def validate(model: type[M], data: Any, source: str | Path, prefix: str = "", origins: Origins | None = None) -> M:
    """Validate ``data`` against ``model``; errors name key, value and ``source`` (or the key's origin)."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(source), prefix, origins)) from None


# ---------------------------------------------------------------- layered documents
@dataclass(frozen=True)
class Layer:
    """One document of a layered configuration: a (possibly partial) mapping and where it came from."""

    data: dict
    source: str


def deep_merge(base: dict, over: dict) -> dict:
    """``over`` merged key by key over ``base`` (mappings recursively; anything else replaces). Inputs unchanged."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def _record(origins: Origins, data: dict, source: str, path: tuple = ()) -> None:
    for k, v in data.items():
        p = (*path, k)
        if isinstance(v, dict):
            # a whole mapping given: keys below it it does not set keep their own origin
            origins.setdefault(p, source)
            _record(origins, v, source, p)
        else:
            for q in [q for q in origins if q[:len(p)] == p and len(q) > len(p)]:
                del origins[q]
            origins[p] = source


def merge_layers(layers: Iterable[Layer]) -> tuple[dict, Origins]:
    """Merge layers in order (later wins, key by key); return the document and each key's origin.

    Parameters
    ----------
    layers : iterable of Layer
        E.g. the schema's defaults, a partial YAML file, then ``--set`` overrides.

    Returns
    -------
    data : dict
        The merged document.
    origins : dict
        Key path (tuple) -> source of the layer that set it last (for error messages).
    """
    data: dict = {}
    origins: Origins = {}
    for layer in layers:
        if not isinstance(layer.data, dict):
            raise ConfigError(f"{layer.source}: top level must be a mapping, got {type(layer.data).__name__}")
        data = deep_merge(data, layer.data)
        _record(origins, layer.data, layer.source)
    return data, origins


_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


def parse_set(item: str) -> Layer:
    """One ``--set KEY=VALUE`` option as a layer: ``surge.gain=0.6`` -> ``{"surge": {"gain": 0.6}}``.

    The value is read as a YAML scalar or flow collection (``0.6`` a number, ``true`` a
    boolean, ``'"0.6"'`` a string, ``[1, 2]`` a list); the layer's source is ``--set ITEM``.
    """
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not _KEY.match(key):
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE with a dotted key, e.g. --set surge.gain=0.6")
    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"--set {item!r}: the value is not valid YAML: {problem}") from None
    node: Any = value
    for part in reversed(key.split(".")):
        node = {part: node}
    return Layer(node, f"--set {item}")


def parse_sets(items: Iterable[str]) -> list[Layer]:
    """Every ``--set`` option as a layer, in order (see :func:`parse_set`)."""
    return [parse_set(i) for i in items]


def read_layer(path: str | Path) -> Layer:
    """A YAML file as a layer (source: the path)."""
    return Layer(load_yaml(path), str(path))


# ---------------------------------------------------------------- schema description
_UNITS = (("_mps2", "m/s^2"), ("_mps", "m/s"), ("_rad_s2", "rad/s^2"), ("_rad_s", "rad/s"), ("_deg_s", "deg/s"),
          ("_deg", "deg"), ("_rad", "rad"), ("_hz", "Hz"), ("_us", "us"), ("_ms", "ms"), ("_s", "s"), ("_m", "m"),
          ("_v", "V"), ("_ns", "ns"))


def unit_of(key: str, field=None) -> str:
    """A key's unit: the field's ``json_schema_extra["unit"]``, else its name's suffix (``_mps2`` -> m/s^2), else "-"."""
    extra = getattr(field, "json_schema_extra", None)
    if isinstance(extra, dict) and "unit" in extra:
        return str(extra["unit"])
    for suffix, unit in _UNITS:
        if key.endswith(suffix):
            return unit
    return "-"


def fmt_value(v: Any) -> str:
    """A value as the docs write it: true/false, null, 0.3, [a, b]."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "null"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt_value(x) for x in v) + "]"
    return str(v)


def _type_words(ann) -> str:
    """A type in words: ``tuple[float, float, float]`` -> "3 numbers", ``list[int]`` -> "list of integers"."""
    names = {float: "number", int: "integer", str: "string", bool: "boolean"}
    origin, args = get_origin(ann), get_args(ann)
    if ann in names:
        return names[ann]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_words(args[0])}s"
        if args and all(a == args[0] for a in args):
            return f"{len(args)} {_type_words(args[0])}s"
        return "list of " + ", ".join(_type_words(a) for a in args)
    if origin is list:
        return f"list of {_type_words(args[0])}s" if args else "list"
    if origin is dict:
        return "mapping"
    if origin in (Union, types.UnionType):
        return " or ".join(_type_words(a) for a in args if a is not type(None))
    return getattr(ann, "__name__", None) or str(ann).replace("typing.", "")


def range_of(field) -> str:
    """A field's admissible values in words: ``0 <= x <= 2``, ``> 0``, ``one of a, b``, ``true or false``."""
    ann = field.annotation
    nullable = False
    if get_origin(ann) in (Union, types.UnionType):
        arms = [a for a in get_args(ann) if a is not type(None)]
        nullable = len(arms) < len(get_args(ann))
        ann = arms[0] if len(arms) == 1 else ann
    lo = hi = None
    for m in field.metadata:
        for attr, op in (("gt", ">"), ("ge", ">=")):
            if getattr(m, attr, None) is not None:
                lo = (op, getattr(m, attr))
        for attr, op in (("lt", "<"), ("le", "<=")):
            if getattr(m, attr, None) is not None:
                hi = (op, getattr(m, attr))
    if get_origin(ann) is Literal:
        text = "one of " + ", ".join(fmt_value(a) for a in get_args(ann))
    elif ann is bool:
        text = "true or false"
    elif lo and hi:
        text = f"{fmt_value(lo[1])} {'<' if lo[0] == '>' else '<='} x {hi[0]} {fmt_value(hi[1])}"
    elif lo:
        text = f"{lo[0]} {fmt_value(lo[1])}"
    elif hi:
        text = f"{hi[0]} {fmt_value(hi[1])}"
    elif ann in (float, int):
        text = "any number" if ann is float else "any integer"
    else:
        text = _type_words(ann)
    return text + (", or null" if nullable else "")


def _docstring_params(cls) -> dict[str, str]:
    """Field descriptions from a class's numpydoc ``Parameters`` section (``name : type`` lines).

    The fallback of :func:`describe` for models whose fields have no ``Field(description=...)``;
    ``a, b : float`` documents both names.
    """
    lines = (cls.__doc__ or "").expandtabs().splitlines()
    for k in range(len(lines) - 1):
        if lines[k].strip() == "Parameters" and set(lines[k + 1].strip()) == {"-"}:
            body = lines[k + 2:]
            break
    else:
        return {}
    out: dict[str, str] = {}
    indent = None
    names: list[str] = []
    for n, line in enumerate(body):
        if not line.strip():
            continue
        ind = len(line) - len(line.lstrip())
        if indent is None:
            indent = ind
        if ind < indent or (n + 1 < len(body) and set(body[n + 1].strip()) == {"-"}):
            break                                   # the next section
        if ind == indent:
            names = [x.strip() for x in line.split(":", 1)[0].split(",")]
            for x in names:
                out[x] = ""
        else:
            for x in names:
                out[x] = (out[x] + " " + line.strip()).strip()
    return out


@dataclass(frozen=True)
class KeyDoc:
    """One key of a config schema: dotted key, unit, range, default, the value in use, description."""

    key: str
    unit: str
    range: str
    default: Any
    value: Any
    description: str

    def as_dict(self) -> dict:
        """The row as a JSON-ready mapping (``motioncue config explain --json``)."""
        return {"key": self.key, "unit": self.unit, "range": self.range, "default": self.default,
                "value": self.value, "description": self.description}


_NO_DEFAULT = "(required)"


def describe(model: type[BaseModel], default: BaseModel | None = None, value: BaseModel | None = None,
             prefix: str = "", sections: dict[str, type[BaseModel]] | None = None,
             unit: str = "-") -> list[KeyDoc]:
    """Every leaf key of ``model`` with unit, range, default, value and description.

    Parameters
    ----------
    model : pydantic model class
    default : model instance, optional
        Supplies per-key defaults (e.g. the schema's default instance, whose nested
        sections may have defaults of their own); else the fields' own defaults.
    value : model instance, optional
        The configuration in use (``value`` column); None leaves it empty.
    prefix : str
        Dotted prefix of every key.
    sections : dict, optional
        Dotted key -> model of a section held as a plain mapping (``controller.realtime``).
    unit : str
        The unit of keys whose names carry none (inherited from the section's name:
        ``threshold_rate_deg_s.roll`` is in deg/s).
    """
    out: list[KeyDoc] = []
    params: dict[str, str] = {}
    for c in reversed(model.__mro__):
        if isinstance(c, type) and issubclass(c, Strict):
            params.update(_docstring_params(c))
    for name, f in model.model_fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if default is not None:
            dflt = getattr(default, name)
        elif f.default is not PydanticUndefined:
            dflt = f.default
        elif f.default_factory is not None:
            dflt = f.default_factory()
        else:
            dflt = _NO_DEFAULT
        val = getattr(value, name) if value is not None else None
        sub = f.annotation if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel) else None
        sec = (sections or {}).get(key)
        if sec is not None:
            sd = sec() if all(ff.default is not PydanticUndefined or ff.default_factory is not None
                              for ff in sec.model_fields.values()) else None
            sv = sec.model_validate(val) if isinstance(val, dict) else None
            out += describe(sec, sd, sv, key, sections)
            continue
        u = unit_of(name, f)
        u = unit if u == "-" else u
        if sub is not None:
            out += describe(sub, dflt if isinstance(dflt, BaseModel) else None,
                            val if isinstance(val, BaseModel) else None, key, sections, u)
            continue
        desc = f.description or params.get(name, "")
        out.append(KeyDoc(key, u, range_of(f), dflt, val, desc))
    return out


def markdown_table(docs: list[KeyDoc], with_value: bool = False) -> str:
    """The keys as a Markdown table (key, unit, range, default, description)."""
    head = "| key | unit | range | default |" + (" value |" if with_value else "") + " description |"
    sep = "| --- | --- | --- | --- |" + (" --- |" if with_value else "") + " --- |"
    rows = [head, sep]
    for d in docs:
        cells = [f"`{d.key}`", d.unit, d.range.replace("|", "\\|"), fmt_value(d.default)]
        if with_value:
            cells.append(fmt_value(d.value))
        cells.append(d.description.replace("|", "\\|"))
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def load(model: type[M], path: str | Path, prefix: str = "") -> M:
    """Load and validate one YAML file."""
    return validate(model, load_yaml(path), path, prefix)
