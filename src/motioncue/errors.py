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
