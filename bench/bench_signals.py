"""SIGINT and SIGTERM at random moments to every executable of the stack, start-up to shutdown.

Each trial starts one executable the way a user does (``ros2 run ...``, ``ros2 launch ...``,
``ros2 bag ...``: through the venv's ``ros2`` front, which execs the executable), waits a random
time drawn uniformly from ``[0, window]`` (the executable's start-up plus a few seconds of work;
for the finite jobs, about their whole run), sends SIGINT or SIGTERM (seeded draws), to the
process alone or to its whole process group as a terminal's Ctrl-C does, and watches it end:

* exit code: the documented one (docs/signals.md: 0 for what runs until stopped, 130 for the
  finite jobs experiment, identify, excite, switch; a job whose natural end came first may
  end with its own code, recognised by its last line);
* tracebacks, ``[FATAL]`` lines, ``Exception ignored`` / ``KeyboardInterrupt`` in the output;
* hangs: not ended ``--deadline`` s after the signal (then killed);
* processes left behind: any process still carrying the trial's tag (an environment variable
  every child inherits) 3 s after the executable ended (then killed);
* the time from the signal to the exit, and the lines printed after the signal.

``--hogs N`` runs N busy-looping processes beside it (CPU hogs). Trials run one at a time, on
a DDS domain of their own (domain_coordinator). The figures and the load (``uptime``) before
and after are printed; the exit status is 1 if anything was wrong.

    nice -n 5 .venv/bin/python bench/bench_signals.py [--signals 200] [--seed 1] [--hogs 2]
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from children import adopt, hogs, release

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
ROS2 = str(VENV_BIN / "ros2")
BAD = {"traceback": "Traceback", "fatal": "[FATAL]", "ignored": "Exception ignored",
       "keyboardinterrupt": "KeyboardInterrupt"}


@dataclass(frozen=True)
class Target:
    name: str
    args: tuple[str, ...]  # after "ros2"; {tmp} is the trial's scratch directory
    window_s: float  # the signal is drawn from [0, window_s] after the start
    code: int  # documented exit code when a signal stops it
    natural: tuple[tuple[int, str], ...] = ()  # (code, marker line): its own end came first


TARGETS = (
    Target("plant", ("run", "jlo_sim", "plant"), 6.0, 0),
    Target("pd_star", ("run", "jlo_controller", "pd_star"), 6.0, 0),
    Target("pd_star --with-reference", ("run", "jlo_controller", "pd_star", "--with-reference"), 6.0, 0),
    Target("feedback_linearizing", ("run", "jlo_controller", "feedback_linearizing"), 6.0, 0),
    Target("pd_star_ilc", ("run", "jlo_controller", "pd_star_ilc"), 6.0, 0),
    Target("fl_ilc", ("run", "jlo_controller", "fl_ilc"), 6.0, 0),
    Target("controller preview", ("run", "jlo_controller", "controller", "preview"), 6.0, 0),
    Target("reference", ("run", "jlo_controller", "reference"), 5.0, 0),
    Target("phase_estimator", ("run", "jlo_controller", "phase_estimator"), 5.0, 0),
    Target("manager", ("run", "jlo_controller", "manager"), 7.0, 0),
    Target("switch", ("run", "jlo_controller", "switch", "feedback_linearizing", "--timeout", "4"), 5.0, 130,
           ((2, "switch: error:"),)),
    Target("launch stack", ("launch", "jlo_controller", "stack.launch.xml"), 10.0, 0),
    Target("bag record", ("bag", "record", "-a", "-o", "{tmp}/bag"), 4.0, 0),
    Target("bag play", ("bag", "play", str(REPO / "bags" / "pulses_pd_star" / "bag")), 6.0, 0,
           ((0, "played"),)),
    Target("topic echo", ("topic", "echo", "/jlo/state"), 3.0, 0),
    Target("experiment (ROS)", ("run", "jlo_controller", "experiment", "step_1nm", "--short", "-o", "{tmp}/exp",
                                "--timeout", "30"), 25.0, 130, ((0, "done in"),)),
    Target("experiment (Dask)", ("run", "jlo_controller", "experiment", "robustness", "--short", "--offline-only",
                                 "--workers", "2", "-o", "{tmp}/exp"), 20.0, 130, ((0, "done in"),)),
    Target("identify", ("run", "jlo_ident", "identify", str(REPO / "bags" / "motor_steps" / "bag"),
                        "-o", "{tmp}/ident", "--no-report"), 12.0, 130, ((0, "wrote"),)),
    Target("excite", ("run", "jlo_ident", "excite", "--experiment", "motor", "--timeout-s", "3"), 6.0, 130,
           ((2, "excite: error:"),)),
)


@dataclass
class Trial:
    target: Target
    sig: int
    group: bool
    delay_s: float
    rc: int | None = None
    ended_before: bool = False
    exit_after_s: float = float("nan")
    hung: bool = False
    left: int = 0
    bad: dict[str, int] = field(default_factory=dict)
    lines_after: int = 0
    ok_code: bool = False
    out: str = ""


def _tagged(tag: str) -> list[int]:
    """Pids of the processes whose environment carries ``JLO_BENCH_TAG=tag``."""
    needle = f"JLO_BENCH_TAG={tag}".encode()
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == os.getpid():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as f:
                if needle in f.read().split(b"\0"):
                    found.append(int(d))
        except OSError:
            continue
    return found


def run_trial(t: Trial, env: dict[str, str], deadline_s: float, after_first_line: bool = False) -> Trial:
    tmp = Path(tempfile.mkdtemp(prefix="bench_signals_"))
    tag = uuid.uuid4().hex
    cmd = [ROS2, *(a.replace("{tmp}", str(tmp)) for a in t.target.args)]
    lines: list[tuple[float, str]] = []
    # started as a user starts it (no guard in front: a signal may come in its first milliseconds),
    # tracked so that the bench stopped by a signal ends it too (bench/children.py)
    proc = adopt(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                  env=dict(env, JLO_BENCH_TAG=tag), cwd=tmp, start_new_session=True))

    def pump() -> None:
        assert proc.stdout is not None
        for raw in iter(proc.stdout.readline, b""):
            lines.append((time.monotonic(), raw.decode(errors="replace").rstrip("\n")))

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    if after_first_line:  # the delay counts from the first line the process printed
        first_deadline = time.monotonic() + 120.0
        while not lines and proc.poll() is None and time.monotonic() < first_deadline:
            time.sleep(0.01)
    try:
        proc.wait(timeout=t.delay_s)
        t.ended_before = True
    except subprocess.TimeoutExpired:
        pass
    t_sig = time.monotonic()
    if not t.ended_before:
        try:
            if t.group:
                os.killpg(proc.pid, t.sig)
            else:
                proc.send_signal(t.sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=deadline_s)
        except subprocess.TimeoutExpired:
            t.hung = True
            with _suppress():
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    t_end = time.monotonic()
    release(proc)
    reader.join(timeout=5.0)
    t.rc = proc.returncode
    t.exit_after_s = t_end - t_sig if not t.ended_before else float("nan")
    # processes left behind: the tag is inherited by every child, whatever its process group
    left_deadline = time.monotonic() + 3.0
    left = _tagged(tag)
    while left and time.monotonic() < left_deadline:
        time.sleep(0.1)
        left = _tagged(tag)
    t.left = len(left)
    for pid in left:
        with _suppress():
            os.kill(pid, signal.SIGKILL)
    t.out = "\n".join(text for _, text in lines)
    t.bad = {k: t.out.count(v) for k, v in BAD.items() if v in t.out}
    t.lines_after = sum(1 for ts, text in lines if ts >= t_sig and text.strip())
    codes = {t.target.code} | {c for c, marker in t.target.natural if marker in t.out}
    if t.ended_before:
        codes = {c for c, marker in t.target.natural if marker in t.out} or {0}
    t.ok_code = t.rc in codes and not t.hung
    shutil.rmtree(tmp, ignore_errors=True)
    return t


class _suppress:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return exc[0] is not None and issubclass(exc[0], OSError)  # type: ignore[arg-type]


def _uptime() -> str:
    try:
        return Path("/proc/loadavg").read_text().split(" ", 3)[:3].__str__()
    except OSError:
        return "?"


def start_hogs(n: int) -> list[subprocess.Popen]:
    return hogs(n)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--signals", type=int, default=200, help="signals in all (default 200)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--hogs", type=int, default=0, help="busy-looping processes beside the bench")
    ap.add_argument("--deadline", type=float, default=30.0, help="s after the signal before a process counts as hung")
    ap.add_argument("--only", default=None, help="comma-separated target names (default: all)")
    ap.add_argument("--show", action="store_true", help="print the output of every trial that went wrong")
    ap.add_argument("--after-first-line", action="store_true",
                    help="draw the signal's moment from the process's first output line on (not its start): the "
                         "'exit after signal' figures are then those of a running process (its teardown)")
    a = ap.parse_args()
    # Children must get SIGINT's default disposition even if this bench was started with it
    # ignored (a non-interactive shell's `cmd &`): dispositions set to "ignore" survive exec.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    targets = [t for t in TARGETS if a.only is None or t.name in a.only.split(",")]
    rng = random.Random(a.seed)
    import domain_coordinator

    dom = domain_coordinator.domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(dom.__enter__()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    hogs = start_hogs(a.hogs)
    load_before = _uptime()
    trials: list[Trial] = []
    t0 = time.monotonic()
    try:
        sent = 0
        while sent < a.signals:
            target = targets[len(trials) % len(targets)] if len(trials) < len(targets) else rng.choice(targets)
            tr = Trial(target, rng.choice((signal.SIGINT, signal.SIGTERM)), rng.random() < 0.5,
                       rng.uniform(0.0, target.window_s))
            run_trial(tr, env, a.deadline, a.after_first_line)
            trials.append(tr)
            sent += 0 if tr.ended_before else 1
            wrong = (not tr.ok_code) or tr.bad or tr.left or tr.hung
            print(f"[{len(trials):3d}] {target.name:26s} {signal.Signals(tr.sig).name:7s} "
                  f"{'group' if tr.group else 'pid  '} at {tr.delay_s:5.2f} s -> rc {tr.rc} "
                  f"{'(ended before) ' if tr.ended_before else ''}"
                  f"exit +{tr.exit_after_s:.2f} s{'  WRONG' if wrong else ''}", flush=True)
            if wrong and a.show:
                print("      " + "\n      ".join(tr.out.splitlines()[-25:]), flush=True)
    except KeyboardInterrupt:
        print("bench interrupted: partial figures", file=sys.stderr)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        dom.__exit__(None, None, None)
    load_after = _uptime()
    wall = time.monotonic() - t0
    return report(trials, a, load_before, load_after, wall)


def _before_python(t: Trial) -> bool:
    """Wrong, and in the interpreter's own start-up, before any line of the stack could run:
    killed by the signal without a word, or KeyboardInterrupt raised inside ``site`` before the
    venv's first .pth file ran (no frame of the stack's or an installed package's code)."""
    if t.ok_code:
        return False
    if (t.rc or 0) < 0 and not t.out.strip():
        return True
    frames = [ln for ln in t.out.splitlines() if ln.strip().startswith("File ")]
    return ("KeyboardInterrupt" in t.out and "<frozen site>" in t.out and bool(frames)
            and not any(str(REPO) in f or "site-packages" in f for f in frames))


def _row(ts: list[Trial]) -> dict[str, object]:
    lat = [t.exit_after_s for t in ts if not t.hung]
    return dict(
        signals=len(ts), code=sum(not t.ok_code for t in ts),
        early=sum(_before_python(t) for t in ts),
        tb=sum(t.bad.get("traceback", 0) > 0 for t in ts), fatal=sum(t.bad.get("fatal", 0) > 0 for t in ts),
        ign=sum((t.bad.get("ignored", 0) + t.bad.get("keyboardinterrupt", 0)) > 0 for t in ts),
        hung=sum(t.hung for t in ts), left=sum(t.left for t in ts),
        p50=statistics.median(lat) if lat else float("nan"), max=max(lat) if lat else float("nan"),
        lines=max((t.lines_after for t in ts), default=0))


COLUMNS = (("signals", "signals"), ("code", "wrong code"), ("early", "of which in the interpreter's start-up"),
           ("tb", "tracebacks"), ("fatal", "FATAL"), ("ign", "ignored/KeyboardInterrupt"), ("hung", "hung"),
           ("left", "left behind"), ("p50", "exit after signal p50 [s]"), ("max", "max [s]"),
           ("lines", "lines after signal, max"))


def report(trials: list[Trial], a: argparse.Namespace, load_before: str, load_after: str, wall: float) -> int:
    sig = [t for t in trials if not t.ended_before]
    print()
    print(f"bench_signals: {len(sig)} signals ({sum(t.sig == signal.SIGINT for t in sig)} SIGINT, "
          f"{sum(t.sig == signal.SIGTERM for t in sig)} SIGTERM; {sum(t.group for t in sig)} to the process "
          f"group), seed {a.seed}, {a.hogs} CPU hog(s), "
          f"{'drawn from the first output line, ' if a.after_first_line else ''}{wall / 60:.1f} min; "
          f"load average before {load_before}, "
          f"after {load_after}")
    print()
    print("| executable | " + " | ".join(title for _, title in COLUMNS) + " |")
    print("|---|" + "---:|" * len(COLUMNS))
    names: list[str] = []
    for t in trials:
        if t.target.name not in names:
            names.append(t.target.name)
    for name in [*names, "all"]:
        ts = sig if name == "all" else [t for t in sig if t.target.name == name]
        if not ts:
            continue
        row = _row(ts)
        cells = [f"{row[k]:.2f}" if isinstance(row[k], float) else str(row[k]) for k, _ in COLUMNS]
        print(f"| {'**all**' if name == 'all' else name} | " + " | ".join(cells) + " |")
    ended = len(trials) - len(sig)
    if ended:
        print(f"\n{ended} trial(s) ended by themselves before their signal (not counted as signals)")
    wrong = [t for t in sig if not t.ok_code or t.bad or t.left or t.hung]
    for t in wrong[:12]:
        print(f"\nWRONG: {t.target.name} {signal.Signals(t.sig).name} at {t.delay_s:.2f} s "
              f"({'group' if t.group else 'pid'}): rc {t.rc}, {t.bad or ''} left {t.left}; last lines:")
        print("    " + "\n    ".join(t.out.splitlines()[-12:]))
    return 1 if wrong else 0


if __name__ == "__main__":
    sys.exit(main())
