"""The device shell's hook for a command the drive accepted for its window
(``DeviceNode._on_window_command``, what the ADS bridge writes to the PLC on arrival): called for
exactly the commands that become the value ``Drive.advance`` applies, with the real shell and the
real drive (commands handed to the shell's command path as the subscription does)."""

from __future__ import annotations

import math

from jlo_device.drive import DriveParams
from jlo_device.shell import DeviceNode

PERIOD_NS = 1_000_000


class _Device(DeviceNode):
    def __init__(self, ctx: object) -> None:
        super().__init__("shell_under_test", context=ctx)
        self._setup_device(DriveParams(auto_enable=False), period_ns=PERIOD_NS, realtime=True,
                           max_command_age_cycles=2, quick_stop_step_rad_s=None, diagnostics_period_s=1.0)
        self.window_commands: list[tuple[int, float]] = []

    @property
    def device_cycle(self) -> int:
        return self.drive.cycle

    @property
    def device_stamp_ns(self) -> int:
        return self.drive.cycle * PERIOD_NS

    def _on_window_command(self, stamp_cycle: int, value: float) -> None:
        self.window_commands.append((stamp_cycle, value))


def _command(dev: _Device, cycle: int, value: float, source: str = "a") -> None:
    dev._on_command(cycle * PERIOD_NS, value, source, source)


def test_the_window_command_hook_sees_what_the_drive_applies(ros_context):
    dev = _Device(ros_context)
    try:
        assert dev.drive.enable()[0]
        _command(dev, 0, 1.5)  # the answer to the newest state
        assert dev.window_commands == [(0, 1.5)]
        _command(dev, 0, 1.5)  # the same source again: a duplicate, not the window's command
        _command(dev, 1, 9.0)  # a state not published yet
        dev._on_command(PERIOD_NS // 2, 3.0, "a", "a")  # not a cycle stamp (rejected before the drive)
        assert dev.window_commands == [(0, 1.5)]
        assert dev.drive.advance() == 1.5
        # window 1: another source for cycle 0, which 'a' answered: a fault, no window command
        _command(dev, 0, 4.0, "b")
        assert dev.drive.counters.faults == 1  # cycle 0 was answered by 'a' already: two sources
        assert dev.window_commands == [(0, 1.5)]
        assert dev.drive.reset_fault()[0] and dev.drive.enable()[0]
        dev.drive.advance()
        _command(dev, 1, 5.0)  # window 2 (the drive's cycle is 2): one cycle late, still applied,
        _command(dev, 2, 6.0)  # until the newest state's answer comes
        assert dev.window_commands[1:] == [(1, 5.0), (2, 6.0)]
        assert dev.drive.advance() == 6.0
        # disabled: still the window's command (it applies 0); in fault: none
        assert dev.drive.disable()[0]
        _command(dev, 3, 8.0)
        assert dev.window_commands[-1] == (3, 8.0) and dev.drive.advance() == 0.0
        _command(dev, 4, math.nan)
        assert dev.drive.faulted and dev.window_commands[-1] == (3, 8.0)
        dev.drive.advance()
        _command(dev, 5, 1.0)
        assert dev.window_commands[-1] == (3, 8.0)
    finally:
        dev.destroy_node()
