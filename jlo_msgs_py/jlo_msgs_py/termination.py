"""The one signal layer of every executable of the stack: SIGINT and SIGTERM stop a process at
any moment, from its first import to its last line, promptly, quietly and with its documented
exit code (docs/signals.md).

Why it is built this way. Python's own SIGINT handler raises ``KeyboardInterrupt`` at whatever
bytecode the main thread runs: inside an import, a numba compile, rclpy's executor (which logs
``[FATAL] ... Exception in 'timers' callback``), a ``Task`` half constructed (``Exception ignored
in ... __del__``); SIGTERM's default action kills the process on the spot, children left behind.
rclpy's handlers (``rclpy.init`` with the default ``SignalHandlerOptions``) shut the context
down and then chain to Python's. So every entry point owns the two handlers instead, and they
never raise:

* **Nothing to clean up** (imports, argument parsing, a compile, a node being constructed: no
  child process started, no file being written, no spin loop running yet): the handler writes at
  most one line, flushes the standard streams and ends the process at once with the exit code.
* **Inside** :func:`hold` (a spin loop and its teardown, children running, a bag open, an output
  being written): the handler only records the request. The loops there test :func:`stopping`
  (or wait on :func:`stop_event`) and end; when the outermost :func:`hold` is left with a request
  pending, :class:`Interrupted` is raised there, at a known line of normal code, and unwinds
  through the ``finally`` clauses in order; the entry point (:func:`entry_point`) turns it into
  the exit code.

The handler itself touches no lock: it sets plain attributes and writes one byte to a pipe, which
a small thread turns into :func:`stop_event` (``Event.set`` from inside a handler can deadlock
the main thread waiting on the same event). Contexts are never shut down from the handler
either (rclpy's ``Context`` lock may be held by the interrupted main thread); the loops end and
shut their context down themselves. rclpy must therefore be initialised with
``SignalHandlerOptions.NO`` (:func:`init_rclpy`), or its handlers replace these.

This module imports only the standard library: it runs before anything heavy is imported.
"""

from __future__ import annotations

import faulthandler
import functools
import itertools
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Prints every thread's Python stack on stderr and the process goes on (:func:`install`): what a
#: process is doing when it does not stop (``kill -USR1 PID``; the tests send it before a SIGKILL).
DUMP_STACKS = signal.SIGUSR1
#: Exit code of a finite job (experiment, identify, excite, switch) cut short by a signal:
#: 128 + SIGINT, whichever of the two signals it was (the shell's code for Ctrl-C).
INTERRUPTED = 130
#: Exit code of a process whose job is to run until it is stopped (nodes, launch, bag record/play,
#: the ros2 front's verbs): being stopped is its normal end.
STOPPED = 0
#: Exit code of a command whose stdout's reader went away (`... | head`): 128 + SIGPIPE, the
#: shell's code for a process that SIGPIPE ended, without a traceback.
BROKEN_PIPE = 141


class Interrupted(BaseException):
    """A signal asked the process to stop (raised when the outermost :func:`hold` is left).

    A ``BaseException``, so that ``except Exception`` blocks let it through to the entry point."""


class _State:
    def __init__(self) -> None:
        self.installed = False
        self.code = STOPPED
        self.prog = ""
        self.requested = False
        self.signum = 0
        self.depth = 0
        self.final: int | None = None  # the entry point returned this code (the process is ending)
        self.console = False  # a console script's entry point runs (the process ends with it)
        self.event = threading.Event()
        self.pipe_w = -1
        self.previous: dict[int, Any] = {}


_state = _State()


def stopping() -> bool:
    """A signal asked this process to stop (loops inside :func:`hold` end when this is true)."""
    return _state.requested


def stop_event() -> threading.Event:
    """Set (by a helper thread, moments after the signal) when a signal asked the process to stop:
    for waits, ``stop_event().wait(timeout)`` instead of ``time.sleep``."""
    return _state.event


def exit_code() -> int:
    """The exit code of this executable when a signal stops it."""
    return _state.code


def check() -> None:
    """Raise :class:`Interrupted` if a signal asked the process to stop (call it in normal code only)."""
    if _state.requested:
        raise Interrupted()


def wait(seconds: float) -> bool:
    """Sleep up to ``seconds``; True (early) if a signal asked the process to stop."""
    if _state.requested:
        return True
    _state.event.wait(max(0.0, seconds))
    return _state.requested


@contextmanager
def hold(interrupt: bool = True) -> Iterator[None]:
    """A section that must not be cut off: a signal inside only asks for a stop (:func:`stopping`).
    Leaving the outermost section with a stop pending raises :class:`Interrupted` (unless an
    exception is already on its way out, or ``interrupt`` is False: a section whose normal end is
    the stop, e.g. a recorder, which then returns its own result). Without :func:`install` (a
    library call, a test) it does nothing but count."""
    _state.depth += 1
    ok = False
    try:
        yield
        ok = True
    finally:
        _state.depth -= 1
    if ok and interrupt and _state.depth == 0 and _state.requested:
        raise Interrupted()


def _stdout_reader_gone() -> bool:
    import select

    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _fd, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def _drop_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no stdout, or not a file
        pass


def _quiet_exit(code: int) -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except Exception:  # noqa: BLE001 - a reentrant flush (the signal interrupted a write)
            pass
    os._exit(code)


def _line(text: str) -> None:
    try:
        os.write(2, (text + "\n").encode())
    except OSError:
        pass


def _handler(signum: int, _frame: Any) -> None:
    st = _state
    if st.final is not None:  # the job is done (the signals are ignored from then on)
        _quiet_exit(st.final)
    if not st.requested:
        st.requested = True
        st.signum = signum
        try:
            os.write(st.pipe_w, b"s")
        except OSError:
            pass
    if st.depth == 0:
        if st.code != STOPPED and st.prog:
            _line(f"{st.prog}: interrupted")
        _quiet_exit(st.code)


def _waker(pipe_r: int) -> None:
    try:
        while os.read(pipe_r, 1) == b"s":
            _state.event.set()
    except OSError:
        pass


def install(code: int = STOPPED, prog: str = "", unblock: bool = True) -> bool:
    """Own SIGINT and SIGTERM from now on (see the module docstring): ``code`` is the exit code
    when a signal stops the process, ``prog`` names it in the one line a finite job prints
    (``<prog>: interrupted``). ``unblock`` False leaves the two signals blocked if they are
    (``ros2 run``, which execs another jlo executable: that one handles a pending signal, with
    its own code). False (nothing done) outside the main thread, where Python cannot install
    signal handlers (a node started by a test in a worker thread)."""
    if threading.current_thread() is not threading.main_thread():
        return False
    st = _state
    st.code, st.prog = code, prog
    st.requested, st.signum, st.final = False, 0, None
    st.event.clear()
    if st.pipe_w < 0:
        pipe_r, st.pipe_w = os.pipe()
        threading.Thread(target=_waker, args=(pipe_r,), name="jlo-signals", daemon=True).start()
    # faulthandler's handler is C: it dumps the stacks even when the main thread is stuck inside
    # a C call (rclpy, the middleware) and no Python handler could run.
    try:
        faulthandler.register(DUMP_STACKS, all_threads=True)
    except (RuntimeError, ValueError, OSError, AttributeError):  # no usable stderr
        pass
    for s in SIGNALS:
        previous = signal.signal(s, _handler)
        if not st.installed:
            st.previous[s] = previous
    st.installed = True
    # Held back since the interpreter started (jlo_msgs_py.early_signals, or a parent that started
    # this process with them blocked): a signal that came meanwhile is handled now, by _handler.
    if unblock:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
    return True


@contextmanager
def blocked_for(executable: str) -> Iterator[None]:
    """Start a child inside this block when it is a jlo executable (``ros2 run``'s exec, the
    launch front's and the experiment runner's children): it starts with SIGINT and SIGTERM
    blocked, so a signal during its interpreter's start-up waits until its entry point has
    installed the layer (which unblocks them). Any other executable is started as it is (it
    would never unblock them). Blocks in the calling thread only; a signal for this process
    meanwhile is handled when the block ends."""
    import shutil

    from .early_signals import is_jlo_script

    path = executable if "/" in executable else (shutil.which(executable) or executable)
    if not is_jlo_script(path) or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def uninstall() -> None:
    """Give SIGINT and SIGTERM back to the handlers :func:`install` found (a main called as a
    function, e.g. by a test, leaves the process as it was)."""
    st = _state
    if not st.installed or threading.current_thread() is not threading.main_thread():
        return
    for s, previous in st.previous.items():
        signal.signal(s, previous)
    st.previous.clear()
    st.installed = False
    st.requested, st.depth, st.final = False, 0, None
    st.event.clear()


def entry_point(code: int = STOPPED, prog: str = "") -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorate a console entry point ``main(argv=None) -> int``: the signal layer is installed
    before its first line runs (keep the module's own imports light: the heavy ones belong inside
    the function), :class:`Interrupted` becomes ``code``, and a stop requested while the function
    returned 0 is ``code`` too. Called without arguments (a console script), the process ends
    as soon as the function has returned (:func:`end_process`, with the code it returned; a signal
    meanwhile ends it with that code too); called with arguments (a library call, a test), the
    handlers are given back on return."""

    def decorate(fn: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(fn)
        def run(*args: Any, **kwargs: Any) -> int:
            return run_entry_point(fn, args, kwargs, code, prog)

        run.jlo_signal_layer = True  # type: ignore[attr-defined]  # checked by tests/test_signals.py
        return run

    return decorate


def run_entry_point(fn: Callable[..., int], args: tuple[Any, ...], kwargs: dict[str, Any], code: int,
                    prog: str = "", unblock: bool = True) -> int:
    """What :func:`entry_point` does around ``fn(*args, **kwargs)``."""
    as_library = bool(args or kwargs)
    install(code, prog, unblock=unblock)
    if not as_library:  # a nested library call (a verb run by the front) leaves it as it is
        _state.console = True
    rc: int | None = None
    try:
        rc = int(fn(*args, **kwargs) or 0)
    except Interrupted:
        rc = code
        if code != STOPPED and prog:
            _line(f"{prog}: interrupted")
    except BrokenPipeError:
        # The reader of our stdout went away (`ros2 bag info x | head`): what SIGPIPE's default
        # action does for a C tool, without its traceback: stdout goes to /dev/null (so the final
        # flush cannot raise again) and the code is the shell's for a process ended by SIGPIPE.
        # Any other broken pipe (a child's, a socket's) is an error and goes on up.
        if not _stdout_reader_gone():
            raise
        _drop_stdout()
        rc = BROKEN_PIPE
    finally:
        if rc is not None and stopping() and rc == 0:
            rc = code
        if as_library:
            uninstall()
        elif rc is not None:
            _state.final = rc
            # The job is done: a signal from now on ends the process with rc (_handler).
            if threading.current_thread() is threading.main_thread():
                end_process(rc)
    return rc


def end_process(rc: int) -> None:
    """End a console script whose job returned ``rc``, promptly: what the interpreter's own
    exit does first -- wait for the threads that are not daemons, run the ``atexit`` functions
    (the ``logging`` module's flush and close among them), flush the standard streams -- and then
    ``os._exit(rc)``, without the rest of the interpreter's teardown: collecting every object and
    module, which destroys rclpy's and the middleware's objects one by one and took 1-5 s per node
    on a loaded machine (the launch front's and ros2launch's SIGTERM came at 5 s). Everything the
    job wrote is closed by then (bags, outputs, children: the job's own ``finally`` clauses ran).
    A signal meanwhile ends the process with ``rc`` at once (the handlers stay in place)."""
    import atexit

    main = threading.main_thread()
    # As threading's own shutdown does, first the callbacks registered with
    # threading._register_atexit: concurrent.futures' wakes its pools' idle workers, which would
    # otherwise wait on their queue forever (a node with a ThreadPoolExecutor, preview's planner,
    # hung here until its parent's SIGKILL 10 s later).
    for call in reversed(list(getattr(threading, "_threading_atexits", ()))):
        call()
    for t in threading.enumerate():
        if t is not main and not t.daemon:
            t.join()
    rclpy = sys.modules.get("rclpy")
    if rclpy is not None:  # rcl's logging finished (its log file flushed), as rclpy.shutdown does
        try:
            rclpy.try_shutdown()
        except Exception:  # noqa: BLE001 - never initialised
            pass
    atexit._run_exitfuncs()
    _quiet_exit(rc)


#: Hidden node that holds the process's DDS participant until the process ends (see :func:`init_rclpy`).
ANCHOR_PREFIX = "_jlo_participant_"
_anchors: list[Any] = []
_keeper_numbers = itertools.count()  # the hidden nodes' numbers in this process


def init_rclpy(args: list[str] | None = None, context: Any = None) -> Any:
    """``rclpy.init`` without rclpy's signal handlers (they would replace this layer's); returns
    the context (the default one when ``context`` is None).

    It also creates a hidden node (``_jlo_participant_<pid>_<n>``: no parameters, no rosout, no
    topic but rclpy's /parameter_events) that no executable destroys: rmw_fastrtps destroys the
    process's DDS participant with its last node, and a participant destroyed while another
    process's participant is being removed can hang for good. Fast DDS 2.14's
    ``DomainParticipant::set_listener(nullptr)`` then waits with no time limit for the discovery
    callback in flight, re-taking the mutex in a tight loop, and the callback never gets it back to
    finish. That happens when a whole stack stops at once: gdb showed it in a plant and a manager
    that ignored SIGINT and SIGTERM, 2 of 11 Ctrl-Cs of ``ros2 launch jlo_controller
    bilateral.launch.xml``. The process ends with ``os._exit`` (:func:`end_process`) after its own
    nodes were destroyed (their endpoints leave the graph at once); the participant goes with the
    process and the others drop it after its 1.5 s lease (jlo_msgs_py.dds_profile).

    Only the default context (``context`` None: the process's one participant) and only in a
    console script; everything of a library call (a test calling a main with arguments) is
    destroyed with its last node as before. A job with contexts of its own holds them with
    :func:`hold_participant` (the bag recorder's and player's) or keeps one for all its runs (the
    experiment runner's, :mod:`jlo_controller.experiments.ros_context`)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    ctx = rclpy.get_default_context() if context is None else context
    if context is None:
        hold_participant(ctx)
    return ctx


def participant_keeper(context: Any) -> Any:
    """A new hidden node of ``context`` that keeps its DDS participant while it lives (the node of
    :func:`init_rclpy`; no parameters, no rosout, no topic but rclpy's /parameter_events). Whoever
    creates it decides when it goes: :func:`hold_participant` never destroys it; the experiment
    runner destroys its own once its children have left the graph
    (:mod:`jlo_controller.experiments.ros_context`)."""
    import rclpy
    from rclpy.parameter import Parameter

    return rclpy.create_node(
        f"{ANCHOR_PREFIX}{os.getpid()}_{next(_keeper_numbers)}", context=context, use_global_arguments=False,
        enable_rosout=False, start_parameter_services=False,
        parameter_overrides=[Parameter("start_type_description_service", Parameter.Type.BOOL, False)])


def hold_participant(context: Any) -> bool:
    """The hidden node of :func:`init_rclpy` for the one context of a console script initialised
    some other way (``ros2 bag record``'s and ``play``'s own); nothing in a library call. True when
    the participant is now held until the process ends."""
    if not _state.console:
        return False
    _anchors.append(participant_keeper(context))
    return True


def in_console_script() -> bool:
    """A console script's entry point runs: the process ends with it (by ``os._exit``)."""
    return _state.console


def ok(context: Any = None) -> bool:
    """``rclpy.ok(context)`` and no stop asked for: the condition of every spin loop."""
    import rclpy

    return not _state.requested and rclpy.ok(context=context)

