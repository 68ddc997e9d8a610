"""Errors of the plant core (rosbags style: one module per package)."""

from jlo_msgs_py.config import ParameterError


class PlantError(Exception):
    """Base of the plant core's errors."""


class CommandError(PlantError, ValueError):
    """A command that the drive refuses (NaN/inf)."""


__all__ = ["PlantError", "CommandError", "ParameterError"]
