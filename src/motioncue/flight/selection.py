"""Selecting what a yardstick runs on: platforms, washouts and scenarios, validated up front.

Every ``--platform``, ``--washout`` and ``--scenario`` value of ``motioncue evaluate`` and
``motioncue omct`` goes through one function here before anything runs, so a bad value is
refused with an error naming it. :func:`select_platform` is the single place that turns a
platform specification into the controller design and the :class:`~motioncue.geometry.Platform`
the chain runs on; platform profiles (issue 13, ``config/platforms/<name>/``) plug in here.

Accepted platform specifications: ``None`` or ``"default"`` (the paper's rig), a platform
profile (``paper``, ``full-size``, a profile folder or its ``profile.yaml``: :mod:`motioncue.rig`)
and a path to a platform geometry YAML (the paper's design, that geometry): what the other
commands' ``--platform NAME|PATH`` accepts.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from motioncue.errors import ConfigError

if TYPE_CHECKING:
    from motioncue.rig import Rig

#: the platform names this build knows: the shipped profiles (config/platforms/)
PLATFORM_NAMES = ("full-size", "paper")
DEFAULT_PLATFORM = "paper"


@dataclass(frozen=True)
class PlatformChoice:
    """A validated platform specification.

    Attributes
    ----------
    spec : str
        What the user gave (a name or a path), passed to worker processes.
    name : str
        The label used in reports (``paper``, or the geometry file's stem).
    source : str
        The file(s) it was built from, for reports.
    """

    spec: str
    name: str
    source: str


@dataclass(frozen=True)
class WashoutChoice:
    """A validated washout configuration file.

    Attributes
    ----------
    path : str
        The YAML file (absolute).
    name : str
        The label used in reports (the file's stem, e.g. ``classical``).
    overrides : tuple of str
        ``KEY=VALUE`` overrides applied over the file (``--set surge.gain=0.6``).
    """

    path: str
    name: str
    overrides: tuple[str, ...] = ()
    profile_default: bool = False
    word: str | None = None          # a bare word (``optimal``): resolved per platform (profile_word_path)

    def for_platform(self, spec: str | None) -> "WashoutChoice":
        """The washout flown on platform ``spec``: this file, or, for the default choice (no
        ``--washout`` given: ``profile_default``), the washout the platform's profile names
        (config/platforms/<name>/profile.yaml ``washout``; a geometry YAML: the default washout);
        for a bare word (``word``: ``--washout optimal``) the file it means there (:func:`profile_word_path`)."""
        if self.word is not None:
            return WashoutChoice(profile_word_path(self.word, spec), self.name, self.overrides, word=self.word)
        if not self.profile_default:
            return self
        return WashoutChoice(profile_washout_path(spec), self.name, self.overrides, True)

    def load(self):
        """The validated configuration: the file, then the overrides."""
        from motioncue.cueing.washout import load_washout_config

        return load_washout_config(self.path, overrides=self.overrides)


def _platform_choice(spec: str | None) -> PlatformChoice:
    from motioncue.config import config_dir

    from motioncue.rig import profiles_dir, resolve_profile

    if spec is None or spec in ("default", DEFAULT_PLATFORM):
        return PlatformChoice(DEFAULT_PLATFORM, DEFAULT_PLATFORM, str(config_dir() / "platform.yaml"))
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError("--platform: empty platform name")
    p = Path(spec)
    if ("/" not in spec and (profiles_dir() / spec / "profile.yaml").is_file()) or p.is_dir() \
            or p.name == "profile.yaml":
        prof, _ = resolve_profile(spec)
        return PlatformChoice(spec, prof.name, prof.source)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ConfigError(f"--platform: platform geometry file not found: {p}")
        return PlatformChoice(str(p.resolve()), p.stem, str(p.resolve()))
    raise ConfigError(f"--platform: unknown platform {spec!r}: known platforms are {', '.join(PLATFORM_NAMES)} "
                      "(or a platform geometry YAML path)")


@functools.lru_cache(maxsize=8)
def select_platform(spec: str | None) -> Rig:
    """Build the controller design and platform for a specification (cached per process).

    Parameters
    ----------
    spec : str or None
        ``None``/``"default"``/``"paper"``, or a path to a platform geometry YAML.

    Returns
    -------
    Rig
        The controller design (SI), the platform geometry and limits built against the design's
        linear model and voltage limit, the profile (none for a bare geometry file) and the
        validated choice (``choice``).

    Raises
    ------
    ConfigError
        Unknown name, missing file, or a file that does not validate (key and file named).
    """
    from motioncue.rig import Rig, load_design, load_rig, platform_for  # noqa: F811 (Rig: at run time)

    choice = _platform_choice(spec)
    if choice.spec == DEFAULT_PLATFORM or Path(choice.spec).suffix in (".yaml", ".yml") \
            and Path(choice.spec).name != "profile.yaml":
        d = load_design(None)
        pl = platform_for(d, None if choice.spec == DEFAULT_PLATFORM else choice.spec)
        return Rig(d, pl, choice=choice)
    return replace(load_rig(None, choice.spec), choice=choice)


def select_platforms(specs) -> list[PlatformChoice]:
    """Validate platform specifications (default: the default platform); build each once.

    Raises :class:`ConfigError` naming the culprit for an unknown platform, a missing or
    invalid file, an empty selection or two specifications with the same label.
    """
    specs = _selection(specs, [None], "--platform", "one platform, or none for the default")
    out = [select_platform(s).choice for s in specs]
    _unique([c.name for c in out], [c.spec for c in out], "--platform")
    return out


def profile_washout_path(spec: str | None) -> str:
    """The washout YAML a platform specification flies by default (absolute path).

    A profile (``paper``, ``full-size``, a profile folder or ``profile.yaml``): the file its
    ``washout`` key names; ``None``/``"default"``/a geometry YAML: config/washout/classical.yaml.
    """
    from motioncue.cueing.washout import default_washout_path
    from motioncue.rig import resolve_profile

    choice = _platform_choice(spec)
    p = Path(choice.spec)
    if choice.spec == DEFAULT_PLATFORM or (p.suffix in (".yaml", ".yml") and p.name != "profile.yaml"):
        if choice.spec == DEFAULT_PLATFORM:
            prof, _ = resolve_profile(DEFAULT_PLATFORM)
            return str(Path(prof.washout_path).resolve())
        return str(default_washout_path().resolve())
    prof, _ = resolve_profile(choice.spec)
    return str(Path(prof.washout_path).resolve())


#: washouts named by a bare word (``--washout optimal``), each meaning the platform's own: ``classical``
#: the washout its profile names, ``mpc`` and ``optimal`` the profile folder's mpc.yaml / optimal.yaml,
#: else config/washout/mpc.yaml / optimal.yaml (the paper rig's)
WASHOUT_WORDS = ("classical", "mpc", "optimal")


def profile_word_path(word: str, spec: str | None) -> str:
    """The washout YAML the bare word ``word`` (:data:`WASHOUT_WORDS`) means on platform ``spec`` (absolute path)."""
    from motioncue.config import config_dir
    from motioncue.rig import resolve_profile

    if word not in WASHOUT_WORDS:
        raise ConfigError(f"--washout: unknown washout word {word!r}, expected one of {', '.join(WASHOUT_WORDS)} "
                          "or a YAML file")
    if word == "classical":
        return profile_washout_path(spec)
    choice = _platform_choice(spec)
    p = Path(choice.spec)
    if not (choice.spec == DEFAULT_PLATFORM or (p.suffix in (".yaml", ".yml") and p.name != "profile.yaml")):
        own = resolve_profile(choice.spec)[0].folder / f"{word}.yaml"
        if own.is_file():
            return str(own.resolve())
    elif choice.spec == DEFAULT_PLATFORM:
        own = resolve_profile(DEFAULT_PLATFORM)[0].folder / f"{word}.yaml"
        if own.is_file():
            return str(own.resolve())
    return str((config_dir() / "washout" / f"{word}.yaml").resolve())


def select_washouts(paths, overrides=(), platforms=None) -> list[WashoutChoice]:
    """Validate washout YAML files (``None``: the default washout); errors name key and file.

    ``overrides``: ``KEY=VALUE`` strings (``--set``) applied over every file, in order.
    ``platforms``: the platform specifications the washouts will fly on. ``paths`` None (or a
    None entry in it) is the platforms' own default (``profile_default``: each platform
    flies the washout its profile names, :meth:`WashoutChoice.for_platform`), validated for
    every platform given; its label is the algorithm of those files (``classical``).
    
    """
    from motioncue.cueing.washout import load_washout_config

    paths = _selection(paths, [None], "--washout", "one washout YAML, or none for the default")
    specs = [None] if platforms is None else ([platforms] if isinstance(platforms, str) else list(platforms))
    specs = specs or [None]
    out = []
    for p in paths:
        if p is None:       # each platform's own washout
            files = []
            for s in specs:
                f = profile_washout_path(s)
                files.append((f, load_washout_config(f, overrides=overrides).algorithm))
            algos = sorted({a for _, a in files})
            out.append(WashoutChoice(files[0][0], "-".join(algos), tuple(overrides), True))
            continue
        if not str(p).strip():
            raise ConfigError("--washout: empty file name")
        if str(p) in WASHOUT_WORDS and not Path(p).is_file():     # the platform's own, per platform
            for s in specs:
                load_washout_config(profile_word_path(str(p), s), overrides=overrides)
            out.append(WashoutChoice(profile_word_path(str(p), specs[0]), str(p), tuple(overrides), word=str(p)))
            continue
        path = Path(p)
        if not path.is_file():
            raise ConfigError(f"--washout: washout file not found: {path}")
        load_washout_config(path, overrides=overrides)
        out.append(WashoutChoice(str(path.resolve()), path.stem, tuple(overrides)))
    _unique([c.name for c in out], [c.path for c in out], "--washout")
    return out


def select_scenarios(names):
    """Resolve scenario names, script paths or ``replay:FILE`` recordings (``None``: every shipped scenario).

    Raises :class:`~motioncue.errors.ScenarioError` naming an unknown scenario, and
    :class:`ConfigError` for an empty selection.
    """
    from motioncue.cueing.fdm import list_scenarios, resolve_scenario

    if names is None:
        return list_scenarios(include_jsbsim=False)
    names = _selection(names, None, "--scenario", "one scenario, or none for every shipped one")
    out = []
    for n in names:
        if not str(n).strip():
            raise ConfigError("--scenario: empty scenario name")
        if str(n).startswith("replay:"):       # a recording known in advance (docs/sources.md)
            from motioncue.cueing.sources.replay import ReplaySource

            out.append(ReplaySource(str(n)[len("replay:"):]).scenario)
            continue
        if str(n).split(":", 1)[0] in ("flightgear", "xplane", "zenoh"):
            raise ConfigError(f"--scenario {n}: a live source cannot be evaluated (its flight is not known in "
                              f"advance); record it with fly --source and evaluate replay:out/NAME/log.csv")
        out.append(resolve_scenario(n))
    _unique([s.name for s in out], [str(s.script) for s in out], "--scenario")
    return out


def _selection(given, default: list | None, flag: str, hint: str) -> list:
    """A repeatable option's values as a list: None is ``default``, one value (a str or Path) a list of it; an
    empty selection is refused naming ``flag`` ("give at least ``hint``")."""
    if given is None:
        return list(default)
    if isinstance(given, (str, Path)):
        return [given]
    if len(given) == 0:
        raise ConfigError(f"{flag}: empty selection (give at least {hint})")
    return list(given)


def _unique(labels: list[str], sources: list[str], flag: str) -> None:
    seen: dict[str, str] = {}
    for lab, src in zip(labels, sources):
        if lab in seen:
            raise ConfigError(f"{flag}: {lab!r} selected twice ({seen[lab]} and {src}); labels must be unique")
        seen[lab] = src


__all__ = [
    "DEFAULT_PLATFORM",
    "PLATFORM_NAMES",
    "PlatformChoice",
    "WASHOUT_WORDS",
    "WashoutChoice",
    "profile_washout_path",
    "profile_word_path",
    "select_platform",
    "select_platforms",
    "select_scenarios",
    "select_washouts",
]
