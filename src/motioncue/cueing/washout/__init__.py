"""Washout (motion-cueing) algorithms: aircraft motion -> platform pose targets.

Every algorithm is a transport-free object with ``step(f_pilot_body_mps2,
omega_body_rad_s) -> pose_offset`` (platform frame, offset from neutral:
x, y, z in m, roll, pitch, yaw in rad) and ``reset()``. The registry maps the
config's ``algorithm`` key to the implementation, ready for optimal or
model-predictive washouts.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Iterable, Protocol

import numpy as np
from pydantic import ValidationError

from motioncue.config import Layer, config_dir, load_yaml, merge_layers, parse_set, validate
from motioncue.errors import ConfigError
from motioncue.cueing.washout.classical import ClassicalConfig, ClassicalWashout
from motioncue.cueing.washout.mpc import MPCConfig, MPCWashout
from motioncue.cueing.washout.optimal import OptimalConfig, OptimalWashout
from motioncue.cueing.washout.precomputed import PrecomputedConfig, PrecomputedWashout


class Washout(Protocol):
    """What every washout algorithm provides: ``step(f, omega) -> pose offset`` at ``dt_s``, and ``reset``."""

    dt_s: float

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        """Pose target (m, rad; platform frame, offset from neutral) for the pilot's specific force (m/s^2, body)
        and angular rates (rad/s, body)."""
        ...

    def reset(self) -> None:
        """Back to rest (filters zeroed, platform at neutral)."""
        ...


ALGORITHMS = {"classical": (ClassicalConfig, ClassicalWashout), "mpc": (MPCConfig, MPCWashout),
              "optimal": (OptimalConfig, OptimalWashout), "precomputed": (PrecomputedConfig, PrecomputedWashout)}
#: algorithms whose constraints are the platform's own (make_washout needs the platform)
NEEDS_PLATFORM = {"mpc", "optimal"}
#: algorithms that need the whole flight before the first step (``washout.set_future(recorded flight)``)
NEEDS_FUTURE = {"optimal"}


def default_washout_path() -> Path:
    """The shipped default washout (config/washout/classical.yaml)."""
    return config_dir() / "washout" / "classical.yaml"


@lru_cache(maxsize=None)
def default_config(algorithm: str = "classical"):
    """The configuration a partial washout document of ``algorithm`` is merged over.

    The schema's own defaults when every key has one (classical: equal to
    ``config/washout/classical.yaml``, tested), else the shipped ``config/washout/{algorithm}.yaml``.
    """
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"washout.algorithm: unknown algorithm {algorithm!r}, expected one of {sorted(ALGORITHMS)}")
    cfg_cls, _ = ALGORITHMS[algorithm]
    try:
        return cfg_cls()
    except ValidationError:
        path = config_dir() / "washout" / f"{algorithm}.yaml"
        return validate(cfg_cls, load_yaml(path), path, prefix="washout")


def _defaults_source(algorithm: str) -> str:
    cfg_cls, _ = ALGORITHMS[algorithm]
    try:
        cfg_cls()
        return f"the {algorithm} defaults"
    except ValidationError:
        return f"the {algorithm} defaults (config/washout/{algorithm}.yaml)"


def _algorithm(layers: list[Layer], base) -> str:
    algo = base.algorithm if base is not None else "classical"
    where = "defaults"
    for layer in layers:
        if isinstance(layer.data, dict) and "algorithm" in layer.data:
            algo, where = layer.data["algorithm"], layer.source
    if not isinstance(algo, str) or algo not in ALGORITHMS:
        raise ConfigError(f"washout.algorithm: unknown algorithm {algo!r}, expected one of {sorted(ALGORITHMS)} "
                          f"({where})")
    return algo


def load_washout_config(path: str | Path | None = None, data: dict | None = None,
                        overrides: Iterable[str | Layer] = (), base=None):
    """A washout configuration from layers: defaults <- a (partial) YAML document <- overrides.

    A document needs only the keys it changes (``surge: {gain: 0.6}``); the rest comes from
    ``base`` (live retuning: the configuration in use) or, without it, from the algorithm's
    defaults (:func:`default_config`: for classical the schema's, equal to
    ``config/washout/classical.yaml``; for mpc ``config/washout/mpc.yaml``). Types are strict
    (``gain: "0.6"`` is refused); errors name the key, the value and the file or ``--set``
    option it came from.

    Parameters
    ----------
    path : str or Path, optional
        The YAML file (default ``config/washout/classical.yaml``). With ``data``: only the
        name used in error messages (e.g. the zenoh key of a live update).
    data : dict, optional
        An already parsed document (instead of reading ``path``).
    overrides : iterable of str or Layer
        ``KEY=VALUE`` strings as given to ``--set`` (``surge.gain=0.6``), applied in order.
    base : washout config, optional
        The configuration the document is merged over (same algorithm), instead of the defaults.
    """
    p = Path(path) if path is not None else default_washout_path()
    if data is None:
        data = load_yaml(p)
    if not isinstance(data, dict):
        raise ConfigError(f"washout: the top level must be a mapping, got {type(data).__name__} ({p})")
    layers = [Layer(data, str(p))] + [o if isinstance(o, Layer) else parse_set(o) for o in overrides]
    algo = _algorithm(layers, base)
    cfg_cls, _ = ALGORITHMS[algo]
    if base is not None and base.algorithm == algo:
        start = Layer(base.model_dump(), "the configuration in use")
    else:
        start = Layer(default_config(algo).model_dump(), _defaults_source(algo))
    merged, origins = merge_layers([start, *layers])
    cfg = validate(cfg_cls, merged, p, prefix="washout", origins=origins)
    return _resolve_perception(cfg, p)


def _resolve_perception(cfg, p: Path):
    """An MPC washout's relative ``perception`` path names a file next to the washout YAML when
    one is there (config/platforms/full-size/mpc.yaml: ``perception: perception.yaml``), else
    it stays relative to the working folder; a file that exists nowhere is refused here."""
    rel = getattr(cfg, "perception", None)
    if not rel or Path(rel).is_absolute():
        return cfg
    beside = p.parent / rel
    if beside.is_file():
        return cfg.model_copy(update={"perception": str(beside.resolve())})
    if not Path(rel).is_file():
        raise ConfigError(f"washout.perception: file not found: {rel} (looked next to {p} and in the working folder)")
    return cfg


def make_washout(cfg, dt_s: float, platform=None, realtime: bool = False):
    """The washout object of a validated config, stepping at ``dt_s`` (s).

    Parameters
    ----------
    cfg : a validated washout config (``algorithm`` selects the class)
    dt_s : float
        The FDM period (s).
    platform : motioncue.stewart.geometry.Platform, optional
        Needed by algorithms in NEEDS_PLATFORM (their constraints are the platform's limits).
    realtime : bool
        Running against the wall clock (the zenoh stage): an optimising washout may then discard a
        late solution (MPCWashout); offline runs are deterministic.
    """
    _, cls = ALGORITHMS[cfg.algorithm]
    if cfg.algorithm in NEEDS_PLATFORM:
        return cls(cfg, dt_s, platform, realtime=realtime)
    return cls(cfg, dt_s)


class RetunableWashout:
    """A washout whose configuration can be replaced while running, without a jump.

    ``retune(cfg)`` starts a new filter set alongside the old one; both receive the same
    inputs and the output cross-fades from old to new over ``blend_time_s`` (a C1 ramp),
    after which the old one is dropped. Validation is the caller's job (the node refuses
    an invalid YAML before it gets here and keeps the old configuration).
    """

    def __init__(self, cfg, dt_s: float, blend_time_s: float = 2.0, platform=None, realtime: bool = False):
        self.cfg = cfg
        self.dt_s = float(dt_s)
        self.blend_time_s = float(blend_time_s)
        self.platform = platform
        self.realtime = bool(realtime)
        self.active = make_washout(cfg, dt_s, platform, realtime=self.realtime)
        self.old = None
        self._k = 0
        self._n = max(1, int(round(self.blend_time_s / self.dt_s)))
        self.pose = np.zeros(6)
        self.retunes = 0

    def reset(self) -> None:
        """Reset the active washout and drop any blend in progress."""
        self.active.reset()
        self.old = None
        self.pose[:] = 0.0

    def retune(self, cfg) -> None:
        """Switch to the washout of ``cfg``, blending from the old one's output over ``blend_time_s``."""
        new = make_washout(cfg, self.dt_s, self.platform, realtime=self.realtime)
        # a blend in progress continues from the current output as "old"
        self.old = self.active if self.old is None else _Frozen(self.pose.copy(), self.old, self.active, self._k / self._n)
        self.active = new
        self.cfg = cfg
        self._k = 0
        self.retunes += 1

    def take_forecast(self, forecast) -> None:
        """The source's look-ahead (:meth:`MPCWashout.take_forecast`) to every washout in use that takes one."""
        _give_forecast((self.active, self.old), forecast)

    def step(self, f_pilot_body_mps2, omega_body_rad_s):
        """The (blended) pose target for this FDM period (see :meth:`Washout.step`)."""
        new = self.active.step(f_pilot_body_mps2, omega_body_rad_s)
        if self.old is None:
            self.pose[:] = new
            return self.pose
        old = self.old.step(f_pilot_body_mps2, omega_body_rad_s)
        self._k += 1
        x = min(self._k / self._n, 1.0)
        w = x * x * (3.0 - 2.0 * x)
        self.pose[:] = (1.0 - w) * old + w * new
        if self._k >= self._n:
            self.old = None
        return self.pose


def _give_forecast(washouts, forecast) -> None:
    for w in washouts:
        take = getattr(w, "take_forecast", None)
        if take is not None:
            take(forecast)


class _Frozen:
    """An interrupted blend, itself still blending, used as the 'old' side of a new blend."""

    def __init__(self, pose, old, active, x):
        self.old, self.active, self.x0 = old, active, x
        self.out = pose

    def take_forecast(self, forecast) -> None:
        _give_forecast((self.old, self.active), forecast)

    def step(self, f, w):
        a = self.old.step(f, w)
        b = self.active.step(f, w)
        x = self.x0
        s = x * x * (3.0 - 2.0 * x)
        self.out = (1.0 - s) * a + s * b
        return self.out


__all__ = ["RetunableWashout", "default_config", "ClassicalConfig", "ClassicalWashout", "MPCConfig", "MPCWashout",
           "NEEDS_FUTURE", "NEEDS_PLATFORM", "OptimalConfig", "OptimalWashout", "PrecomputedConfig",
           "PrecomputedWashout", "Washout",
           "load_washout_config", "make_washout", "default_washout_path"]
