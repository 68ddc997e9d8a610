"""Errors of the bag package (rosbags style: one module, one base class).

Every error a user can cause (a path that is not a bag, a truncated file, a topic that is not in
the bag, a type nobody can decode) is a :class:`BagError` with a one-line message that says what
is wrong and what to do; the CLI prints it and exits with status 2, no traceback.
"""

from __future__ import annotations


class BagError(Exception):
    """Base class of all bag errors."""


class NotABagError(BagError):
    """The path is neither a rosbag2 directory nor an MCAP file."""


class BagFormatError(BagError):
    """The bag exists but its metadata or MCAP records are malformed."""


class TruncatedBagError(BagFormatError):
    """The MCAP file ends early (recorder killed, disk full, copy cut short).

    ``recoverable_messages`` messages in ``complete_chunks`` complete chunks can still be read
    with ``BagReader(path, recover=True)`` or made permanent with ``ros2 bag reindex``.
    """

    def __init__(self, message: str, *, recoverable_messages: int = 0, complete_chunks: int = 0) -> None:
        super().__init__(message)
        self.recoverable_messages = recoverable_messages
        self.complete_chunks = complete_chunks


class CorruptChunkError(BagFormatError):
    """A chunk's data do not match its CRC32 (bytes altered on disk or in a copy).

    ``BagReader(path, skip_corrupt=True)`` (``ros2 bag play --skip-corrupt``) reads the other
    chunks; ``ros2 bag info`` lists every corrupt chunk with its log-time range.
    """

    def __init__(self, message: str, *, offset: int = 0, start_ns: int = 0, end_ns: int = 0) -> None:
        super().__init__(message)
        self.offset = offset
        self.start_ns = start_ns
        self.end_ns = end_ns


class UnknownTypeError(BagError):
    """A topic's message type has no definition in the bag and is not a known ROS 2 Jazzy type."""


class MissingTopicError(BagError, KeyError):
    """A requested topic is not in the bag; the message lists the topics that are."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class BagExistsError(BagError):
    """The output path of a recording exists already (bags are never overwritten)."""


class RecordError(BagError):
    """The recorder cannot start or write (bad arguments, unknown topic type, write failure)."""


class PlayError(BagError):
    """The player cannot run (bad remap, lock-step partner silent past its timeout)."""
