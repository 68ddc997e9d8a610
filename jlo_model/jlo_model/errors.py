"""Errors of the model package."""

from jlo_msgs_py.config import ParameterError


class ModelError(Exception):
    """Base of the model package's errors."""


class GaitProfileError(ModelError, ValueError):
    """A gait profile (CSV or samples) cannot be used."""


__all__ = ["ModelError", "GaitProfileError", "ParameterError"]
