"""Callback wrappers shared by every node of the stack (plant, controllers, reference, manager)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def shutdown_safe(context: Any, callback: Callable[..., Any]) -> Callable[..., None]:
    """``callback`` for a subscription or timer, quiet once ``context`` is shut down (Ctrl-C).

    A publish racing the shutdown fails ("publisher's context is invalid"), which the executor
    would otherwise log as a fatal error or raise out of ``spin_once``. A KeyboardInterrupt raised
    inside the callback shuts the context down; rclpy's signal handler may be shutting it down on
    its own thread at the same moment ("rcl_shutdown already called"), which is not an error either.
    """

    def guarded(*args: Any) -> None:
        try:
            callback(*args)
        except KeyboardInterrupt:  # Ctrl-C raised inside the callback: shut down, the loop ends
            try:
                context.try_shutdown()
            except Exception:  # the signal handler's shutdown won the race: already shut down
                if context.ok():
                    raise
        except Exception:
            if context.ok():
                raise

    return guarded


def try_shutdown_quietly(context: Any = None) -> None:
    """``rclpy.try_shutdown(context)`` that tolerates losing the race with rclpy's signal handler.

    ``try_shutdown`` checks ``ok()`` and then shuts down; a SIGINT/SIGTERM handled between the two
    (rclpy's handler shuts the contexts down on its own) makes it raise "rcl_shutdown already
    called" at the end of a normal stop: a node ending with status 1 and a traceback for a clean
    Ctrl-C (seen once in a fresh-clone CI run, a launch stopping ten nodes)."""
    import rclpy

    try:
        rclpy.try_shutdown(context=context)
    except Exception:
        if rclpy.ok(context=context):
            raise
