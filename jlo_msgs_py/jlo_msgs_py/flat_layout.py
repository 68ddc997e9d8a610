"""Layouts of flat float64 vectors (a kernel's parameters, a law's state): named entries in order.

The compiled cores (numba) pass their parameters and states as flat arrays and index them with
module-level integer constants, which numba reads as compile-time constants. A :class:`FlatLayout`
hands those integers out in declaration order, each entry starting where the previous one ends,
so no offset is numbered by hand and no two entries can share a slot::

    _P = FlatLayout("P_")
    P_DT = _P.add("P_DT")                  # physics sub-step [s]
    P_SPRING_POLY = _P.add("P_SPRING_POLY", 5)
    N_PARAMS = _P.end()
    _P.check(globals())                    # every name is bound to its offset

A vector made of parts (a feedback law's state followed by a learning layer's) is one layout whose
entries are the parts, each sized by the part's own layout (``_S.add("S_ILC", n)``, or ``start=``
the end of the part before): a law that grows its state moves what follows it instead of sharing
slots. Never imports rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping


class LayoutError(ValueError):
    """Two entries of a flat vector would overlap, or a name is bound to the wrong offset."""


class FlatLayout:
    """Offsets of the named entries of one flat vector (see the module docstring)."""

    def __init__(self, prefix: str, start: int = 0) -> None:
        if start < 0:
            raise LayoutError(f"layout {prefix}*: start {start} < 0")
        self.prefix = prefix
        self.start = start
        self._next = start
        self._closed = False
        #: name -> (offset, size), in declaration order
        self.entries: dict[str, tuple[int, int]] = {}

    def add(self, name: str, size: int = 1) -> int:
        """The offset of a new entry of ``size`` slots (the end of the previous one)."""
        if self._closed:
            raise LayoutError(f"layout {self.prefix}*: {name} added after end()")
        if not name.startswith(self.prefix):
            raise LayoutError(f"layout {self.prefix}*: {name} does not start with {self.prefix!r}")
        if name in self.entries:
            raise LayoutError(f"layout {self.prefix}*: {name} declared twice")
        if size < 1:
            raise LayoutError(f"layout {self.prefix}*: {name} has size {size} (at least 1)")
        offset = self._next
        self.entries[name] = (offset, size)
        self._next += size
        return offset

    def end(self) -> int:
        """Close the layout; the vector's length (one past the last entry)."""
        self._closed = True
        return self._next

    @property
    def size(self) -> int:
        return self._next

    def names(self) -> list[str]:
        return list(self.entries)

    def slice(self, name: str) -> slice:
        offset, size = self.entries[name]
        return slice(offset, offset + size)

    def check(self, namespace: Mapping[str, object]) -> None:
        """Every declared name is bound in ``namespace`` (a module's ``globals()``) to its offset."""
        for name, (offset, _) in self.entries.items():
            bound = namespace.get(name)
            if bound != offset or isinstance(bound, bool):
                raise LayoutError(f"layout {self.prefix}*: {name} is bound to {bound!r}, its offset is {offset}")

