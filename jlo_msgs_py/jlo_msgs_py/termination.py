"""SIGTERM ends every executable of the stack as Ctrl-C (SIGINT) does.

Why this is needed: rclpy's signal handlers (installed by ``rclpy.init()`` on the default context)
treat the two signals differently. On SIGINT they shut the context down *and* chain to Python's
handler, which raises ``KeyboardInterrupt`` in the main thread, so a node blocked in a sleep, a
``Future``/process wait or a loop that does not test ``rclpy.ok()`` stops at once and its
``finally`` clauses run. On SIGTERM the previous handler is the default action, which rclpy does
not chain to: only the context is shut down, and whatever the main thread waits in goes on. A
process that initialises rclpy with its own context and ``SignalHandlerOptions.NO`` (the
experiment runner) has no SIGTERM handler at all and dies on the spot, without stopping the
plant, reference and controllers it started, which then live on with ppid 1.

:func:`sigterm_like_sigint` makes SIGTERM raise ``KeyboardInterrupt`` too. Called *before*
``rclpy.init()``, rclpy's handler chains to it (rclpy calls a previous handler that is not the
default action), so SIGTERM then does exactly what SIGINT does: context shut down, and
``KeyboardInterrupt`` in the main thread.
"""

from __future__ import annotations

import signal
import threading


def sigterm_like_sigint() -> bool:
    """Let SIGTERM raise ``KeyboardInterrupt`` in the main thread, as SIGINT does.

    Call it before ``rclpy.init()``. Does nothing (returns False) outside the main thread, where
    Python cannot install signal handlers (e.g. a node started by a test in a worker thread).
    """
    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    return True
