"""The console entry points of jlo_controller (``ros2 run jlo_controller <name>``).

Each installs the stack's signal layer (:mod:`jlo_msgs_py.termination`) before anything heavy is
imported: this module imports nothing but that layer, and each function imports its executable's
module only once the handlers are in place. Exit codes when a signal stops them (docs/signals.md):
the nodes 0, the finite jobs (``experiment``, ``switch``) 130.
"""

from __future__ import annotations

from jlo_msgs_py import termination


@termination.entry_point(termination.STOPPED)
def pd_star() -> int:
    from .controller_main import run

    return run("pd_star")


@termination.entry_point(termination.STOPPED)
def feedback_linearizing() -> int:
    from .controller_main import run

    return run("feedback_linearizing")


@termination.entry_point(termination.STOPPED)
def pd_star_ilc() -> int:
    from .controller_main import run

    return run("pd_star_ilc")


@termination.entry_point(termination.STOPPED)
def fl_ilc() -> int:
    from .controller_main import run

    return run("fl_ilc")


@termination.entry_point(termination.STOPPED)
def preview() -> int:
    from .controller_main import run

    return run("preview")


@termination.entry_point(termination.STOPPED)
def controller() -> int:
    from .controller_main import run

    return run(None)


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
