"""Errors of the experiment runner (rosbags style: one module per package area).

Every user error (unknown scenario, bad YAML value, missing topic in a bag, a node that died)
is one of these or a ``ParameterError``; the command line prints its message and exits 2.
"""

from jlo_msgs_py.config import ParameterError


class ExperimentError(Exception):
    """Base of the experiment runner's errors."""


class ScenarioError(ExperimentError, ValueError):
    """A scenario cannot be found or used."""


class RunError(ExperimentError, RuntimeError):
    """A run did not complete (controller fault, dead node, incomplete bag)."""


class IncompleteRecordingError(RunError):
    """The bag of a run misses cycles: the recorder did not receive everything the graph published.
    The per-cycle publishers are keep-all (a lagging recorder slows the loop down
    instead of losing samples), so this is a bug to report; the runner does not repeat the run."""


class AgreementError(ExperimentError, RuntimeError):
    """The ROS path and the offline path of one scenario gave different numbers."""


__all__ = ["ExperimentError", "ScenarioError", "RunError", "IncompleteRecordingError", "AgreementError",
           "ParameterError"]
