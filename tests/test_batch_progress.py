"""The batch progress display (experiments/batch.py): a bar redrawn in place on a terminal, plain
lines at an interval in a log file or pipe. A fake clock, no sleeps."""

from __future__ import annotations

import io

from jlo_controller.experiments.batch import Progress


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_file_gets_a_plain_line_per_interval_and_a_last_one() -> None:
    clock, out = Clock(), io.StringIO()
    bar = Progress(10, label="population", stream=out, line_interval_s=30.0, clock=clock)
    for _ in range(4):  # 4 tasks in 20 s: no line yet
        clock.t += 5.0
        bar.advance()
    assert out.getvalue() == ""
    clock.t += 15.0  # 35 s: 5 tasks
    bar.advance()
    assert out.getvalue() == "[population] 5/10 tasks  0.14/s  35 s  ~35 s left\n"
    clock.t += 10.0
    bar.advance()  # 10 s after the line: none
    assert out.getvalue().count("\n") == 1
    clock.t += 5.0
    bar.close()
    assert out.getvalue().splitlines()[-1] == "[population] 6/10 tasks  0.12/s  50 s  ~33 s left"
    assert "\r" not in out.getvalue()


def test_a_short_batch_writes_nothing_to_a_log_file() -> None:
    clock, out = Clock(), io.StringIO()
    bar = Progress(3, stream=out, clock=clock)
    for _ in range(3):
        clock.t += 1.0
        bar.advance()
    bar.close()
    assert out.getvalue() == ""


def test_a_terminal_gets_one_line_redrawn_in_place() -> None:
    clock, out = Clock(), Terminal()
    bar = Progress(4, label="sweep", stream=out, min_interval_s=0.2, clock=clock)
    for _ in range(4):
        clock.t += 1.0
        bar.advance()
    bar.close()
    text = out.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1
    frames = [f.rstrip() for f in text.rstrip("\n").split("\r") if f]
    assert frames[0] == "[sweep] [........................] 0/4 tasks  0.00/s"
    assert frames[-1] == "[sweep] [########################] 4/4 tasks  1.00/s"
    assert len(frames) == 1 + 4 + 1  # the start, every task (1 s apart > 0.2 s), the close


def test_disabled_writes_nothing_anywhere() -> None:
    for out in (io.StringIO(), Terminal()):
        bar = Progress(5, enabled=False, stream=out, clock=Clock())
        bar.advance(5)
        bar.close()
        assert out.getvalue() == ""
