"""The console entry points of jlo_controller (``ros2 run jlo_controller <name>``).

Each installs the stack's signal layer (:mod:`jlo_msgs_py.termination`) before anything heavy is
imported: this module imports nothing but that layer, and each function imports its executable's
module only once the handlers are in place. Exit codes when a signal stops them (docs/signals.md):
the nodes 0, the finite jobs (``experiment``, ``switch``) 130.
"""

from __future__ import annotations

from collections.abc import Callable

from jlo_msgs_py import termination


def _controller(kind: str | None) -> Callable[[], int]:
    """``ros2 run jlo_controller <kind>`` (``controller <kind>`` when ``kind`` is None)."""

    @termination.entry_point(termination.STOPPED)
    def main() -> int:
        from .controller_main import run

        return run(kind)

    main.__name__ = main.__qualname__ = kind or "controller"
    return main


pd_star = _controller("pd_star")
feedback_linearizing = _controller("feedback_linearizing")
pd_star_ilc = _controller("pd_star_ilc")
fl_ilc = _controller("fl_ilc")
preview = _controller("preview")
controller = _controller(None)


@termination.entry_point(termination.STOPPED)
def reference() -> int:
    from .reference_node import main

    return main()


@termination.entry_point(termination.STOPPED)
def phase_estimator() -> int:
    from .phase_estimator_node import main

    return main()


@termination.entry_point(termination.STOPPED)
def manager() -> int:
    from .manager_node import main

    return main()


@termination.entry_point(termination.INTERRUPTED, "switch")
def switch() -> int:
    from .switch_cli import main

    return main()


@termination.entry_point(termination.INTERRUPTED, "experiment")
def experiment() -> int:
    from .experiments.cli import main

    return main()
