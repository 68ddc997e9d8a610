"""Does the real lock-step stack run on after one of its own subscribers was stopped, again and again?

bench/bench_stalled_reader.py measures the mechanism with a toy loop; this bench stops a real
subscriber of the real stack. For each subject, a fresh stack in a DDS domain of its own: the plant
in lock-step with the start gate (``node.start_after_subscribers:=3``), the controller and the
reference, and the subject:

* ``recorder``: ``ros2 bag record -a`` (the stack's recorder, jlo_msgs_py.bag), beside
  ``pd_star --with-reference``;
* ``phase_estimator``: ``ros2 run jlo_controller phase_estimator``, beside ``pd_star --with-reference``;
* ``manager``: ``ros2 run jlo_controller manager`` managing ``pd_star`` (started inactive, the
  manager activates it), with ``reference`` in a process of its own;
* ``reference``: the reference of that manager stack;
* ``inactive``: an inactive ``pd_star`` beside ``pd_star --with-reference`` (a second controller
  that reads /jlo/state and never drives);
* ``echo``: ``ros2 topic echo /jlo/state --csv`` (the stack's front), beside ``pd_star
  --with-reference``, started once the loop runs (so it finds the plant's publisher and picks its
  QoS from it, as a user's echo of a running stack does; the start gate then counts 2).

Once the loop has run 2000 cycles the subject's process group is stopped (SIGSTOP) for ``--stop``
s while the loop runs, then continued (SIGCONT), up to ``--rounds`` times. After each stop the
loop must run ``--after`` more cycles within 20 s; this process counts them on /jlo/state with a
best-effort reader (it never holds the loop). If it does not, the subject held the loop: the bench
reports at which stop, the cycles of the 5 s after, and the plant's back-pressure warning (which
names the reliable subscribers of the topic it waits on). Printed: one line per subject, side by
side in one run, with the load.

    .venv/bin/python bench/bench_stalled_stack.py [--subjects recorder phase_estimator manager]
        [--stop 1.3] [--rounds 60] [--before REV]

``--before REV`` runs each subject twice, side by side: first the whole stack as it was at the git
revision REV (its packages' sources, from ``git archive``, first on PYTHONPATH of every process of
the stack), then as the working tree has it.

``--speed S`` stops nothing: with each subject, it measures the loop's cycles per second over
``S`` s with each variant's stack (the subject running, never stopped), in the order A B B A
(A = ``--before``), and prints the rates and the ratio B/A: what the working tree costs the loop.
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from children import domain, start, stop

VENV_BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parent.parent
SUBJECTS = ("recorder", "phase_estimator", "manager", "reference", "inactive", "echo")


def _cmds(subject: str, work: Path) -> tuple[list[list[str]], list[str]]:
    """(the other processes of the stack, the subject's command)."""
    ros2 = str(VENV_BIN / "ros2")
    ctrl = [ros2, "run", "jlo_controller", "pd_star", "--with-reference"]
    if subject == "recorder":
        return [ctrl], [ros2, "bag", "record", "-a", "-o", str(work / "bag")]
    if subject == "phase_estimator":
        return [ctrl], [ros2, "run", "jlo_controller", "phase_estimator"]
    if subject == "echo":
        return [ctrl], [ros2, "topic", "echo", "/jlo/state", "--csv"]
    if subject == "inactive":
        return [ctrl], [ros2, "run", "jlo_controller", "pd_star", "--ros-args", "-r", "__node:=pd_star_idle",
                        "-p", "node.autostart:=inactive"]
    reference = [ros2, "run", "jlo_controller", "reference"]
    pd = [ros2, "run", "jlo_controller", "pd_star", "--ros-args", "-p", "node.autostart:=inactive"]
    manager = [ros2, "run", "jlo_controller", "manager", "--ros-args", "-p", "controllers:=[pd_star]",
               "-p", "initial_controller:=pd_star"]
    if subject == "manager":
        return [reference, pd], manager
    return [pd, manager], reference  # reference


class Cycles:
    """The newest cycle of /jlo/state, read best effort by this process."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import topics

        self.last = -1
        self.node = rclpy.create_node("stalled_stack_bench")
        self.node.create_subscription(JointState, topics.STATE, self._on_state,
                                      QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                                                 reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)

    def _on_state(self, raw: bytes) -> None:
        sec, nsec = struct.unpack_from("<iI", raw, 4)  # CDR: encapsulation, then header.stamp
        self.last = max(self.last, (sec * 1_000_000_000 + nsec) // 1_000_000)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))

    def wait_for(self, cycle: int, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while self.last < cycle and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)
        return self.last >= cycle

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()


def _group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


PACKAGES = ("jlo_controller", "jlo_device", "jlo_hw", "jlo_ident", "jlo_model", "jlo_msgs_py", "jlo_sim")


def old_tree(rev: str, into: Path) -> str:
    """The stack's packages at git revision ``rev``, unpacked under ``into``: the PYTHONPATH that puts
    them first (exit 2 if ``rev`` is not a revision)."""
    into.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, *PACKAGES], capture_output=True)
    if archive.returncode != 0:
        print(f"bench_stalled_stack: error: --before {rev}: {archive.stderr.decode().strip()}", file=sys.stderr)
        sys.exit(2)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return os.pathsep.join(str(into / p) for p in PACKAGES)


def run(subject: str, variant: str, pythonpath: str | None, stop_s: float, rounds: int, after: int,
        work: Path) -> str:
    label = f"{subject} ({variant})"
    work = work / f"{subject}_{variant.split()[0]}"
    work.mkdir(parents=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, env.get("PYTHONPATH")) if p)
    others, subject_cmd = _cmds(subject, work)
    procs: list[subprocess.Popen] = []

    def launch(cmd: list[str], name: str) -> subprocess.Popen:
        p = start(cmd, stdout=(work / f"{name}.log").open("w"), stderr=subprocess.STDOUT, cwd=REPO, env=env)
        procs.append(p)
        return p

    cycles = Cycles()
    try:
        late = subject == "echo"  # started once the loop runs
        subj = None if late else launch(subject_cmd, "subject")
        for i, cmd in enumerate(others):
            launch(cmd, f"other{i}")
        plant = launch([str(VENV_BIN / "ros2"), "run", "jlo_sim", "plant", "--ros-args",
                        "-p", f"node.start_after_subscribers:={2 if late else 3}"], "plant")
        if not cycles.wait_for(2000, 120.0):
            return f"{label}: the loop never reached cycle 2000 (logs in {work})"
        if subj is None:
            subj = launch(subject_cmd, "subject")
            deadline = time.monotonic() + 60.0
            while (work / "subject.log").stat().st_size < 10_000 and time.monotonic() < deadline:
                cycles.spin_for(0.2)  # until it prints states
            if not cycles.wait_for(cycles.last + 2000, 60.0):
                return f"{label}: the loop stopped once the subject started (logs in {work})"
        t0, k0 = time.monotonic(), cycles.last
        if rounds == 0:  # --speed: the loop's rate, nothing stopped
            cycles.spin_for(stop_s)
            return f"{(cycles.last - k0) / (time.monotonic() - t0):.1f}"
        for r in range(1, rounds + 1):
            if plant.poll() is not None or subj.poll() is not None:
                return f"{label}: a process ended at stop {r} (logs in {work})"
            _group(subj, signal.SIGSTOP)
            cycles.spin_for(stop_s)  # the stimulus: a stopped process, as on a loaded machine
            _group(subj, signal.SIGCONT)
            k = cycles.last
            if not cycles.wait_for(k + after, 20.0):
                k1 = cycles.last
                cycles.spin_for(5.0)
                warn = [ln.strip() for ln in (work / "plant.log").read_text().splitlines()
                        if "has not acknowledged" in ln]
                return (f"{label}: HELD after stop {r} of {rounds}: {k1 - k} cycles in the 20 s after it, "
                        f"{cycles.last - k1} in the 5 s after that; plant: "
                        f"{warn[-1] if warn else '(no back-pressure warning)'}")
        rate = (cycles.last - k0) / (time.monotonic() - t0)
        return f"{label}: ran on after each of {rounds} stops of {stop_s} s ({rate:.0f} cycles/s over the stops)"
    finally:
        for p in procs:
            if p.poll() is None:
                _group(p, signal.SIGCONT)
        for p in reversed(procs):  # the plant first
            stop(p)
        cycles.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subjects", nargs="+", default=["recorder", "phase_estimator", "manager"],
                    help=f"which subscriber is stopped, each one of {', '.join(SUBJECTS)} "
                         "(default: recorder phase_estimator manager)")
    ap.add_argument("--stop", type=float, default=1.3, help="seconds each stop lasts (default 1.3)")
    ap.add_argument("--rounds", type=int, default=60, help="stops per subject at most (default 60)")
    ap.add_argument("--before", metavar="REV", help="also run each subject with the stack of git revision REV first")
    ap.add_argument("--speed", type=float, metavar="S", default=0.0,
                    help="stop nothing: the loop's cycles/s over S s per variant, A B B A (see above)")
    ap.add_argument("--after", type=int, default=500, help="cycles the loop must run after each stop (default 500)")
    args = ap.parse_args()
    bad = [s for s in args.subjects if s not in SUBJECTS]
    if bad or args.stop <= 0 or args.rounds < 1 or args.after < 1:
        print(f"bench_stalled_stack: error: --subjects {' '.join(bad) or '(ok)'} (each one of {', '.join(SUBJECTS)}), "
              f"--stop {args.stop} (> 0), --rounds {args.rounds} (>= 1), --after {args.after} (>= 1)", file=sys.stderr)
        return 2
    import rclpy

    import jlo_msgs_py  # noqa: F401  (the stack's Fast DDS profile)

    with domain(), tempfile.TemporaryDirectory(prefix="jlo_stalled_stack_") as tmp:
        variants: list[tuple[str, str | None]] = [("working tree", None)]
        if args.before:
            variants.insert(0, (f"before: {args.before}", old_tree(args.before, Path(tmp) / "before")))
        rclpy.init()
        try:
            print((f"loop speed over {args.speed:g} s per stack, nothing stopped" if args.speed > 0 else
                   f"subject stopped {args.stop} s at a time, up to {args.rounds} times") + "; domain "
                  f"{os.environ['ROS_DOMAIN_ID']}; load {os.getloadavg()[0]:.1f}", flush=True)
            for s in args.subjects:
                if args.speed > 0:
                    order = [variants[0], variants[-1], variants[-1], variants[0]]
                    rates: dict[str, list[float]] = {}
                    for i, (label, pythonpath) in enumerate(order):
                        got = run(s, label, pythonpath, args.speed, 0, args.after, Path(tmp) / f"speed{i}")
                        try:
                            rates.setdefault(label, []).append(float(got))
                        except ValueError:
                            print(got, flush=True)
                    print(f"{s}: cycles/s over {args.speed:g} s, A B B A: "
                          + "; ".join(f"{k} {', '.join(f'{x:.0f}' for x in v)}" for k, v in rates.items())
                          + (f"; ratio {sum(rates[variants[-1][0]]) / sum(rates[variants[0][0]]):.3f}"
                             if len(rates) == 2 and all(len(v) == 2 for v in rates.values()) else "")
                          + f" [load {os.getloadavg()[0]:.1f}]", flush=True)
                    continue
                for label, pythonpath in variants:
                    print(run(s, label, pythonpath, args.stop, args.rounds, args.after, Path(tmp)),
                          f"[load {os.getloadavg()[0]:.1f}]", flush=True)
        finally:
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
