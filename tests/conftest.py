"""Test-wide set-up: isolate this run's DDS traffic and give node tests a fresh Context.

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps discovery on this machine, and a ROS_DOMAIN_ID
reserved from ros-jazzy-domain-coordinator (held for the whole session) keeps concurrent test
runs apart. Both are set before anything initialises rclpy, and subprocesses inherit them.

What the domain does not isolate, and what killed processes leave (Fast DDS 2.14 under LOCALHOST
discovery: discovery over UDP on 127.0.0.1, data over shared memory). Each participant listens on
its data port (``/dev/shm/fastrtps_port<7411 + 250 * domain + 2 * n>``) and on a port of the range
7000-7399 for its graph reader (rmw_fastrtps asks for a unique network flow there), the same range
for every domain: processes of other test runs and benches on the machine take numbers from it
too (domains 57 and 58 both got 7003). A process killed with SIGKILL leaves its ports, their lock
files (``_el``), named mutexes (``sem.fastrtps_port<N>_mutex``) and data segments in /dev/shm:
about 44 files for test_dead_observer, test_backpressure and the stack launch test, run once.
The next participant that opens such a port finds its lock file unlocked and recreates it: run
after test_dead_observer, test_backpressure and test_child_guard, each time, the stack launch test
passed 9 runs of 9 on this machine. For a reader that gets nothing, tests/test_launch_run.py's
``Watch.diagnose()`` (the writers it matched against the graph's publishers, and
``rosutil.shm_ports``) tells discovery from transport. A test's watcher of the per-cycle topics
reads keep-all: a reliable keep-last reader of the loop's keep-all writers can stop acknowledging
for good after its process stalls, and the loop then waits on it (bench/bench_stalled_reader.py).

SIGTERM (``timeout``, a supervisor) ends a test run as Ctrl-C does: pytest then runs the
fixtures' and tests' clean-up, which stops the processes a test started, instead of dying on the
spot and leaving them running with ppid 1. (pytest's own way to stop is KeyboardInterrupt; the
stack's executables use jlo_msgs_py.termination instead.)
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

_domain_ctx = None


def pytest_configure(config: pytest.Config) -> None:
    global _domain_ctx
    import signal

    signal.signal(signal.SIGTERM, signal.default_int_handler)
    from rosutil import track_nodes

    track_nodes()  # every Node of the run, so a test's context can end the ones it left alive
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    if "JLO_TEST_DOMAIN_ID" in os.environ:
        os.environ["ROS_DOMAIN_ID"] = os.environ["JLO_TEST_DOMAIN_ID"]
        return
    import domain_coordinator

    _domain_ctx = domain_coordinator.domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(_domain_ctx.__enter__())


def pytest_unconfigure(config: pytest.Config) -> None:
    if _domain_ctx is not None:
        _domain_ctx.__exit__(None, None, None)


@pytest.fixture
def ros_context() -> Iterator[object]:
    """A fresh rclpy Context per test (as rclpy's own tests do), shut down afterwards.

    The nodes a test left alive in it are destroyed first: a node lives on (its DDS participant
    discoverable, its transient-local samples, e.g. a faulted drive status, delivered to any new
    subscriber of the domain) until the garbage collector frees it, which may be during a later
    test."""
    import rclpy
    from rosutil import destroy_nodes_of

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        destroy_nodes_of(ctx)
        if ctx.ok():
            rclpy.shutdown(context=ctx)
