"""Borrowed array views for the compiled closed loops: no reference counting per cycle.

Numba counts references to every array with atomic increments and decrements (``NRT_incref`` /
``NRT_decref``) wherever an array variable is copied: when it is passed into an inlined helper,
when a helper's argument dies, when ``refs[i]`` makes a row view. In the closed loops the pruning
pass cannot remove them (the kernel's branches separate each increment from its decrement), so a
control cycle paid 10 or more atomic operations, as much as the physics on this machine (profiled
with perf: half the time of a PD* cycle was in the two ``lock`` instructions of the runtime).

:func:`borrowed` returns the same array (same data, shape, strides) without its memory-info
pointer, as ``numba.carray`` makes views of foreign memory: the runtime's increment and decrement
skip a null pointer, so the loop's copies cost nothing. It is safe only while the owner stays
alive and the view does not escape: the loops take the arrays as arguments (the caller holds
them for the call) and use the borrowed views inside the call only. No number changes.
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _borrowed(typingctx: Any, arr: Any) -> Any:
    """``borrowed(arr)``: ``arr`` as a view without reference counting (module docstring); arrays only."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        src = context.make_array(arr)(context, builder, value=args[0])
        out = context.make_array(arr)(context, builder)
        out.meminfo = cgutils.get_null_value(out.meminfo.type)
        out.parent = cgutils.get_null_value(out.parent.type)
        out.nitems = src.nitems
        out.itemsize = src.itemsize
        out.data = src.data
        out.shape = src.shape
        out.strides = src.strides
        return out._getvalue()

    return arr(arr), codegen


#: ``borrowed(arr)`` in compiled code: ``arr`` without reference counting (see the module docstring).
borrowed: Any = intrinsic(_borrowed)
