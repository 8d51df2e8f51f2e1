"""The small exception hierarchy of motioncue: every error names its culprit."""


class MotioncueError(Exception):
    """Base class of every error motioncue raises on purpose."""


class ConfigError(MotioncueError, ValueError):
    """A configuration file or value is missing, malformed or out of range."""


class DesignError(MotioncueError, ValueError):
    """A controller design request cannot be met (rank test, eigenvalues, ...)."""


class KinematicsError(MotioncueError, ValueError):
    """Forward kinematics failed to converge, or a pose/leg input is invalid."""


class ScenarioError(MotioncueError, ValueError):
    """A flight scenario (JSBSim script/aircraft/property) is unknown or broken."""


def port_number(port: str, what: str) -> int:
    """``port`` as a TCP/UDP port number; a ConfigError naming ``what`` (the flag or spec) otherwise."""
    try:
        p = int(port)
    except ValueError:
        raise ConfigError(f"{what}: port {port!r} is not a number") from None
    if not 0 <= p <= 65535:
        raise ConfigError(f"{what}: port {p} out of range 0..65535")
    return p
