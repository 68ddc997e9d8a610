"""The console entry points of jlo_ident (``ros2 run jlo_ident excite|identify``).

Each installs the stack's signal layer (:mod:`jlo_msgs_py.termination`) before anything heavy is
imported; both are finite jobs: a signal stops them with exit code 130, after closing a bag being
recorded (excite) and with the output left as it was or complete (identify; docs/signals.md).
"""

from __future__ import annotations

from jlo_msgs_py import termination


@termination.entry_point(termination.INTERRUPTED, "excite")
def excite() -> int:
    from .excite_main import main

    return main()


@termination.entry_point(termination.INTERRUPTED, "identify")
def identify() -> int:
    from .identify_main import main

    return main()
