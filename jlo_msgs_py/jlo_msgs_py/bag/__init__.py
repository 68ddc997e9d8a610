"""MCAP bags of the JLO stack: record, play, inspect and read rosbag2 (version 9) bags.

rosbag2 is not installable here, so the stack brings its own ``ros2 bag record|play|info|reindex``
writing the rosbag2 layout (``metadata.yaml`` + one ``.mcap`` file, profile ``ros2``, ``ros2msg``
schemas, ``cdr`` encoding) with rosbags' writer. :class:`BagReader` gives the rest of the stack
numpy arrays per topic (see docs/bags.md).

The reader never imports rclpy; the recorder and player do (import them from their modules).
"""

from .errors import (
    BagError,
    BagExistsError,
    BagFormatError,
    CorruptChunkError,
    MissingTopicError,
    NotABagError,
    PlayError,
    RecordError,
    TruncatedBagError,
    UnknownTypeError,
)

__all__ = [
    "BagError",
    "BagExistsError",
    "BagFormatError",
    "BagReader",
    "CorruptChunkError",
    "MissingTopicError",
    "NotABagError",
    "PlayError",
    "RecordError",
    "TopicArrays",
    "TruncatedBagError",
    "UnknownTypeError",
]


def __getattr__(name: str):  # lazy: importing the package must stay cheap for the CLI front
    if name in ("BagReader", "TopicArrays"):
        from . import reader

        return getattr(reader, name)
    raise AttributeError(name)
