"""Live washout tuning from the console (transport-free).

The running washout stage answers a query on ``config/washout/current`` with the configuration
in use (JSON ``{"config": {...}, "retunes": n}``); :func:`washout_rows` turns it into the
rows of ``motioncue config explain washout`` (key, unit, range, default, value, description:
the same :func:`motioncue.config.describe`). A change on the page becomes a partial YAML
document (:func:`update_document`, only that key) that the console puts on ``config/washout``,
the stage's own live-tuning path; the stage validates it and answers on
``config/washout/status``. :func:`partial_file` is the "save as YAML" file: the keys whose
value differs from the algorithm's defaults, validated before it is offered.
"""

from __future__ import annotations

import yaml

from motioncue.config import describe, fmt_value, parse_set
from motioncue.errors import ConfigError

#: keys the page shows but does not let the operator change live
READ_ONLY = ("algorithm",)


def config_of(current: dict):
    """The validated washout configuration of a ``config/washout/current`` answer."""
    from motioncue.cueing.washout import load_washout_config

    if not isinstance(current, dict) or not isinstance(current.get("config"), dict):
        raise ConfigError("config/washout/current: the answer has no 'config' mapping")
    return load_washout_config("config/washout/current", data=current["config"])


def washout_rows(cfg) -> list[dict]:
    """Every key of the washout in use: key, unit, range, default, value (as text too), description, editable."""
    from motioncue.cueing.washout import ALGORITHMS, default_config

    model, _ = ALGORITHMS[cfg.algorithm]
    rows = []
    for d in describe(model, default_config(cfg.algorithm), cfg):
        r = d.as_dict()
        r["value_text"] = fmt_value(d.value)
        r["default_text"] = fmt_value(d.default)
        r["editable"] = d.key not in READ_ONLY
        rows.append(r)
    return rows


def update_document(key: str, value_text: str) -> str:
    """The partial YAML document that changes one key (``surge.gain``, ``"0.4"`` -> ``surge: {gain: 0.4}``).

    The value is read as YAML (as ``--set`` does); ConfigError for a malformed key or value,
    or a read-only key.
    """
    if key in READ_ONLY:
        raise ConfigError(f"washout.{key} cannot be changed live from the console")
    layer = parse_set(f"{key}={value_text}")
    return yaml.safe_dump(layer.data, default_flow_style=False, sort_keys=False)


def _differences(value: dict, default: dict) -> dict:
    out = {}
    for k, v in value.items():
        d = default.get(k) if isinstance(default, dict) else None
        if isinstance(v, dict):
            sub = _differences(v, d if isinstance(d, dict) else {})
            if sub:
                out[k] = sub
        elif v != d:
            out[k] = v
    return out


def partial_file(cfg) -> str:
    """A partial washout YAML of ``cfg``: its algorithm and the keys that differ from that algorithm's defaults.

    Loading it (``--washout FILE``) gives ``cfg`` again; it is checked so before it is returned.
    """
    from motioncue.cueing.washout import default_config, load_washout_config

    value = cfg.model_dump(mode="json")
    diff = _differences(value, default_config(cfg.algorithm).model_dump(mode="json"))
    diff.pop("algorithm", None)
    doc = {"algorithm": cfg.algorithm, **diff}
    text = ("# washout saved by motioncue console: only the keys that differ from the defaults\n"
            + yaml.safe_dump(doc, default_flow_style=False, sort_keys=False))
    back = load_washout_config("console.yaml", data=yaml.safe_load(text))
    if back.model_dump(mode="json") != value:
        raise ConfigError("the saved washout file would not load back to the configuration in use")
    return text
