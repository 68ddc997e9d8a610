"""Callback wrappers shared by every node of the stack (plant, controllers, reference, manager)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def shutdown_safe(context: Any, callback: Callable[..., Any]) -> Callable[..., None]:
    """``callback`` for a subscription or timer, quiet once ``context`` is shut down.

    A publish racing the shutdown fails ("publisher's context is invalid"), which the executor
    would otherwise log as a fatal error or raise out of ``spin_once``. Any other failure, while
    the context is up, is raised. (Signals never raise inside a callback: the stack's signal layer,
    :mod:`jlo_msgs_py.termination`, only asks the spin loops to end.)
    """

    def guarded(*args: Any) -> None:
        try:
            callback(*args)
        except Exception:
            if context.ok():
                raise

    return guarded
