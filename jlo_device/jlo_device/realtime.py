"""The device's realtime mode (``node.mode: realtime``): the wall-clock cycle, its scheduling
set-up and the ring buffers of its timing statistics. A part of :class:`jlo_device.shell.DeviceNode`
(a mixin: it calls the backend's ``step`` and uses the node's executor-facing state and statistics),
so the simulated plant and the ADS bridge are paced by the same loop."""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from jlo_msgs_py.realtime import adopt_new_threads, make_realtime

STATS_WINDOW = 8192  # cycles the realtime percentiles are taken over
GC_EVERY_CYCLES = 1000  # realtime: a gen-0 collection this often, right after a step
#: realtime: the busy part stops taking messages in this long before the deadline [ns] (a
#: command's callback, ~15-30 us, then ends before the step is due)
POLL_GUARD_NS = 30_000
_DONE = object()


class _Window:
    """A ring buffer of the last STATS_WINDOW samples [ns] and the maximum since start."""

    def __init__(self) -> None:
        self.values = np.zeros(STATS_WINDOW)
        self.n = 0
        self.max_ns = -math.inf
        self.interval_max_ns = -math.inf  # since the last take_interval_max_us()

    def record(self, ns: float) -> None:
        self.values[self.n % STATS_WINDOW] = ns
        self.n += 1
        if ns > self.max_ns:
            self.max_ns = ns
        if ns > self.interval_max_ns:
            self.interval_max_ns = ns

    def take_interval_max_us(self) -> float:
        """The maximum [us] since the previous call (one diagnostics period); nan if none."""
        value, self.interval_max_ns = self.interval_max_ns, -math.inf
        return value * 1e-3 if value > -math.inf else math.nan

    def summary_us(self) -> tuple[float, float, float]:
        """(p50, p99, max) [us]; nan if nothing was recorded. The percentiles as numpy's default
        (linear between the two nearest ranks) from one partial sort: ``np.percentile`` cost ~1 ms
        per window, and the three windows are summarized in a realtime cycle."""
        n = min(self.n, STATS_WINDOW)
        if n == 0:
            return math.nan, math.nan, math.nan
        pos = [q * (n - 1) for q in (0.5, 0.99)]
        ranks = sorted({int(math.floor(x)) for x in pos} | {int(math.ceil(x)) for x in pos})
        part = np.partition(self.values[:n], ranks)
        out = []
        for x in pos:
            lo, hi = int(math.floor(x)), int(math.ceil(x))
            out.append(part[lo] + (part[hi] - part[lo]) * (x - lo))
        return float(out[0]) * 1e-3, float(out[1]) * 1e-3, self.max_ns * 1e-3



class RealtimeMixin:
    """``spin_realtime`` and its helpers, mixed into :class:`jlo_device.shell.DeviceNode`.

    The annotations name the node's attributes these methods use (set by ``PlantNode``)."""

    node_params: Any
    _diag_timer: Any
    drive: Any
    device_cycle: int
    _delay_cycle: int
    start_lateness: _Window
    diagnostics_steps: Callable[[], Iterator[None]]
    publish_lateness: _Window
    finished: bool
    _gated: bool
    _busy_ns: int
    _last_send_ns: int
    overruns: int
    schedule_resets: int
    context: Any
    period_ns: int

    def spin_realtime(self, executor: Any, until: Callable[[], bool] | None = None) -> None:
        """Run the wall-clock cycle until shutdown, ``max_cycles`` or ``until()``.

        Cycle k+1 is due at ``deadline = t0 + (k+1) * period`` (CLOCK_MONOTONIC). Until
        ``realtime_busy_wait_s`` before it, the executor handles commands, services and timers
        (``spin_once`` with the remaining time as timeout: its wake-up is 20-100 us late here,
        which the busy part absorbs). For the last ``realtime_busy_wait_s`` the thread *busy-waits*
        -- a full core for that fraction of every cycle (20 % of a core at the default 200 us /
        1 ms; ``busy_wait_percent`` and ``cpu_percent`` in /diagnostics): while the cycle's command
        has not come it turns the executor without blocking (``spin_once(0)``), so a command
        arriving in the busy part is taken in too, until ``POLL_GUARD_NS`` before the deadline;
        from then on (or once the command is in) it polls the clock alone. A command that misses
        that point counts late (applied one cycle later, if at most
        ``realtime_max_command_age_cycles`` old). Then the drive window closes, the plant steps and
        /jlo/state of the new cycle is published.

        Measured per cycle (last 8192 cycles; max since start), published on /diagnostics:

        * ``jitter``: cycle start (the moment the step begins) minus its deadline. With the busy
          wait reached in time this is the clock-poll granularity (a fraction of a microsecond);
          it is large only when the OS preempts the process or a callback overran into the
          busy part. This is the plant's scheduling precision, not the controller's.
        * ``publish_latency``: /jlo/state of the new cycle handed to DDS minus the deadline
          (the step's physics and message building included): when a controller can start.
        * ``command_delay``: /jlo/command k taken in minus /jlo/state k sent (the controller's
          round trip, as the plant sees it; the first answer per cycle, late ones included); an
          answer is on time while this stays below period - busy wait - publish latency.

        A cycle that starts more than one period late is an overrun: the missed cycles are then
        stepped back to back, without handling messages in between, so that simulated time stays
        on wall time (their commands are late or missed); after more than 100 missed cycles the
        schedule restarts from now (``schedule_resets``).
        """
        if self.node_params.mode != "realtime":
            raise RuntimeError("spin_realtime needs node.mode = realtime")
        ctx = self.context
        while self._gated and ctx.ok() and not (until is not None and until()):
            executor.spin_once(timeout_sec=0.01)
        restore = self._realtime_setup()
        # GC: every object alive now is frozen out of the collector, and the automatic
        # collector is off during the loop (a gen-2 pass costs milliseconds); a gen-0 pass runs
        # every GC_EVERY_CYCLES cycles right after a step, where the cycle has the most slack.
        gc.collect()
        gc.freeze()
        was_enabled = gc.isenabled()
        gc.disable()
        # The command delay is measured from the states the loop publishes: the answer to a state
        # published before it (cycle 0, sent before this set-up, which takes up to a second to
        # lock the process's memory) would count the set-up as the controller's delay.
        self._delay_cycle = max(self._delay_cycle, self.device_cycle)
        since_gc = 0
        period = self.period_ns
        clock = time.monotonic_ns
        deadline = self._next_deadline(clock() + period)
        # No timer runs inside the loop's executor: /diagnostics goes out right after a step, where
        # the cycle has the most slack, one slice per cycle (StatusMixin.diagnostics_steps), not
        # from its timer inside the executor's wait (which can fire just before a deadline: the
        # whole costs 0.35-0.8 ms, several under load); the lock-step supervisor has nothing to
        # do in realtime mode. A live timer also wakes the EventsExecutor's timer thread, which
        # takes the executor's queue lock (see jlo_msgs_py.realtime: priority inversion).
        paused = self._pause_timers()
        try:
            self._realtime_loop(executor, until, ctx, period, clock, deadline, since_gc)
        finally:
            for timer in paused:
                timer.reset()
            if was_enabled:
                gc.enable()
            gc.unfreeze()
            restore()

    def _next_deadline(self, deadline_ns: int) -> int:
        """The next cycle's deadline [ns, CLOCK_MONOTONIC], one period after the last: a backend
        may move it (the ADS bridge locks its phase to the PLC's cycle); unchanged by default."""
        return deadline_ns

    def _pause_timers(self) -> list[Any]:
        """Cancel the node's running timers (the diagnostics timer among them); returns them."""
        paused = [t for t in getattr(self, "timers", ()) if not t.is_canceled()]
        for timer in paused:
            timer.cancel()
        if self._diag_timer not in paused and not self._diag_timer.is_canceled():
            self._diag_timer.cancel()
            paused.append(self._diag_timer)
        return paused

    def _realtime_setup(self) -> Callable[[], None]:
        """SCHED_FIFO for every thread of the process (the DDS threads that deliver the commands
        too), memory locked and CPU affinity, where permitted (``realtime_priority``,
        ``realtime_cpu``; :func:`jlo_msgs_py.realtime.make_realtime`), with one log line saying
        what was and was not granted. Returns what puts the previous scheduling back (the loop may
        run inside a larger process, e.g. a test)."""
        np_ = self.node_params
        notes, restore = make_realtime(np_.realtime_priority, np_.realtime_cpu,
                                       lock_memory=np_.realtime_priority > 0)
        if notes:
            self.get_logger().info("realtime scheduling: " + "; ".join(notes))
        return restore

    def _realtime_loop(self, executor: Any, until: Callable[[], bool] | None, ctx: Any, period: int,
                       clock: Callable[[], int], deadline: int, since_gc: int) -> None:
        diag_period = int(self._diag_timer.timer_period_ns)
        next_diag = clock() + diag_period
        diag: Iterator[None] | None = None  # the diagnostics being published, slice by slice
        while ctx.ok() and not self.finished and not (until is not None and until()):
            busy_ns = self.node_params.realtime_busy_wait_s * 1e9
            rem = deadline - clock()
            if rem > busy_ns:
                executor.spin_once(timeout_sec=(rem - busy_ns) * 1e-9)
                continue
            t_busy = clock()
            # The busy part: the cycle's own command is still taken in (a non-blocking turn of the
            # executor, ~5 us when nothing is ready) until it has come or POLL_GUARD_NS remain;
            # then the clock alone is polled, so the step starts on the deadline.
            drive = self.drive
            while not drive.answered and deadline - clock() > POLL_GUARD_NS:
                executor.spin_once(timeout_sec=0.0)
            while clock() < deadline:
                pass
            start = clock()
            if t_busy < deadline:
                self._busy_ns += start - t_busy
            late = start - deadline
            self.start_lateness.record(late)
            if late > period:
                self.overruns += 1
                if late > 100 * period:
                    self.schedule_resets += 1
                    deadline = start
            self.step()
            self.publish_lateness.record(self._last_send_ns - deadline)
            if diag is not None:  # one slice of the diagnostics per cycle, in its slack
                if next(diag, _DONE) is _DONE:
                    diag = None
            elif start >= next_diag:
                next_diag = start + diag_period
                diag = self.diagnostics_steps()
                adopt_new_threads()  # a thread started meanwhile (the middleware's) gets the loop's policy
            deadline = self._next_deadline(deadline + period)
            since_gc += 1
            if since_gc >= GC_EVERY_CYCLES:
                since_gc = 0
                gc.collect(0)

    def jitter_us(self) -> tuple[float, float, float]:
        """(p50, p99, max) of the cycle start lateness [us] (see spin_realtime); nan if none."""
        return self.start_lateness.summary_us()
