"""``ros2 bag record|play|info|reindex`` (the ros2 front calls :func:`main` with the words after ``bag``).

Also runnable as ``python -m jlo_msgs_py.bag ...``. User errors (not a bag, missing topic, bad
argument, existing output) print one line and exit with status 2; SIGINT/SIGTERM end a recording
or a replay cleanly (the bag is closed, exit status 0).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path
from typing import NoReturn

from .. import termination
from .errors import BagError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse's own convention too)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return v


def _size(text: str) -> int:
    """Bytes, with an optional K/M/G suffix (binary: 1K = 1024)."""
    mult = {"k": 1024, "m": 1024**2, "g": 1024**3}
    t = text.strip().lower().rstrip("b").rstrip("i")
    try:
        n = int(float(t[:-1]) * mult[t[-1]]) if t and t[-1] in mult else int(t)
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(f"{text!r} is not a size (e.g. 1048576, 512K, 2M)") from None
    if n <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0 bytes")
    return n


def add_record_arguments(r: argparse.ArgumentParser) -> None:
    r.add_argument("topics", nargs="*", help="topics to record")
    r.add_argument("-a", "--all", action="store_true", help="record every topic (hidden ones too with "
                   "--include-hidden-topics)")
    r.add_argument("-e", "--regex", help="record topics matching this regular expression")
    r.add_argument("-x", "--exclude-regex", "--exclude", dest="exclude", help="do not record topics matching this")
    r.add_argument("--include-hidden-topics", action="store_true")
    r.add_argument("-o", "--output", help="bag directory to create (default rosbag2_YYYY_MM_DD-HH_MM_SS)")
    r.add_argument("-s", "--storage", default="mcap", help="storage plugin (only mcap)")
    r.add_argument("--use-sim-time", action="store_true", help="log times from /clock instead of the wall clock")
    r.add_argument("--max-duration", type=_positive_float, metavar="S",
                   help="stop when the bag spans S seconds of log time")
    r.add_argument("--max-size", type=_size, metavar="BYTES", help="stop when the MCAP file reaches this size")
    r.add_argument("--max-cache-size", type=_size, metavar="BYTES", default=None,
                   help="bytes buffered in memory before a chunk is written (default 512K)")
    r.add_argument("--flush-interval", type=float, metavar="S", default=None,
                   help="write the pending chunk at least this often (default 0.5 s): bounds what a "
                        "SIGKILL loses")
    r.add_argument("--queue-depth", type=int, default=10_000, help="history depth of the subscriptions")
    r.add_argument("-p", "--polling-interval", type=int, default=100, metavar="MS",
                   help="topic discovery interval in milliseconds")
    r.add_argument("--qos-profile-overrides-path", type=Path, help="YAML {topic: {reliability, durability, "
                   "history, depth}} for the subscriptions")
    r.add_argument("--node-name", default="jlo_bag_recorder")
    r.add_argument("--compression-format", choices=("zstd",), default="",
                   help="compress each MCAP chunk with zstd (readable by rosbags, the mcap reader and rosbag2)")
    # rosbag2's splitting options: accepted so that the refusal below is one clear line
    r.add_argument("-b", "--max-bag-size", dest="split", action="append_const", const="--max-bag-size",
                   help=argparse.SUPPRESS)
    r.add_argument("-d", "--max-bag-duration", dest="split", action="append_const", const="--max-bag-duration",
                   help=argparse.SUPPRESS)


def add_play_arguments(pl: argparse.ArgumentParser) -> None:
    pl.add_argument("bag_path", type=Path)
    pl.add_argument("-r", "--rate", type=_positive_float, default=1.0, help="speed factor (timed mode)")
    pl.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S seconds")
    pl.add_argument("--playback-duration", type=_positive_float, default=None, metavar="S",
                    help="play only S seconds of the bag (after --start-offset)")
    pl.add_argument("-l", "--loop", action="store_true", help="play again and again until stopped")
    pl.add_argument("-d", "--delay", type=float, default=0.0, metavar="S",
                    help="sleep S seconds before playing (each loop), e.g. to let new subscribers match")
    pl.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="play only these topics")
    pl.add_argument("-m", "--remap", nargs="+", default=[], metavar="OLD:=NEW", help="publish OLD as NEW")
    pl.add_argument("--clock", nargs="?", type=_positive_float, const=40.0, default=None, metavar="HZ",
                    help="publish /clock (the bag's own /clock messages when it has them, else one made "
                         "from the log times: timed at HZ, default 40; fast/lockstep: per message)")
    mode = pl.add_mutually_exclusive_group()
    mode.add_argument("--fast", action="store_true", help="as fast as possible (no timing), loss-free into "
                      "the subscribers' queues")
    mode.add_argument("--lockstep", action="store_true", help="publish each trigger message and wait for the "
                      "ack with the same header stamp")
    pl.add_argument("--lockstep-trigger", default="/jlo/state", metavar="TOPIC")
    pl.add_argument("--lockstep-ack", default="/jlo/command", metavar="TOPIC")
    pl.add_argument("--lockstep-timeout", type=_positive_float, default=10.0, metavar="S")
    pl.add_argument("--lockstep-resend", type=_positive_float, default=0.5, metavar="S")
    pl.add_argument("--wait-for-subscribers", action="store_true", default=None,
                    help="wait until every publisher has a subscriber (default in fast/lockstep mode)")
    pl.add_argument("--wait-timeout", type=_positive_float, default=30.0, metavar="S")
    pl.add_argument("--recover", action="store_true", help="play a bag that was not closed cleanly")
    pl.add_argument("--skip-corrupt", action="store_true",
                    help="skip chunks whose data fail their CRC32 check (default: stop with an error)")
    pl.add_argument("--qos-profile-overrides-path", type=Path)
    pl.add_argument("--node-name", default="jlo_bag_player")


def add_info_arguments(i: argparse.ArgumentParser) -> None:
    i.add_argument("bag_path", type=Path)
    i.add_argument("-t", "--topic-name", action="store_true", help="only display topic names")
    i.add_argument("-s", "--storage", default="mcap", help="storage plugin (only mcap)")


def add_reindex_arguments(x: argparse.ArgumentParser) -> None:
    x.add_argument("bag_path", type=Path)


# verb -> (one-line help, arguments); the ros2 front and the ros2cli verb extensions
# (jlo_msgs_py.cli.extensions) build their parsers from this one table.
VERBS = {
    "record": ("record topics into a bag", add_record_arguments),
    "play": ("publish the messages of a bag", add_play_arguments),
    "info": ("print a bag's summary (rosbag2's layout; problems as warnings on stderr)", add_info_arguments),
    "reindex": ("rebuild the summary and metadata.yaml of a bag that was not closed", add_reindex_arguments),
}


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ros2 bag", description="Record, play and inspect rosbag2 MCAP bags (jlo implementation).")
    sub = p.add_subparsers(dest="verb", metavar="{" + ",".join(VERBS) + "}", parser_class=_Parser)
    sub.required = True
    for verb, (text, add_arguments) in VERBS.items():
        add_arguments(sub.add_parser(verb, help=text))
    return p


def _rcl_args(verb: str, ros_args: list[str]) -> list[str]:
    """What rcl parses: only the words after --ros-args (never sys.argv, whose OLD:=NEW remap
    arguments of ``play --remap`` rcl would take as its own deprecated remap syntax)."""
    return [f"ros2 bag {verb}", *(["--ros-args", *ros_args] if ros_args else [])]


def _record(a: argparse.Namespace, ros_args: list[str]) -> int:
    from .qos import load_overrides
    from .recorder import RecordOptions, record
    from .writer import DEFAULT_FLUSH_INTERVAL_S, DEFAULT_MAX_CACHE_BYTES, check_output_path

    if a.storage != "mcap":
        raise BagError(f"storage {a.storage!r} is not supported: this recorder writes mcap only")
    out = Path(a.output) if a.output else Path(_dt.datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    opts = RecordOptions(
        output=out, topics=tuple(a.topics), all_topics=a.all, regex=a.regex, exclude=a.exclude,
        include_hidden_topics=a.include_hidden_topics, use_sim_time=a.use_sim_time,
        max_duration_s=a.max_duration, max_size_bytes=a.max_size,
        max_cache_bytes=a.max_cache_size or DEFAULT_MAX_CACHE_BYTES,
        flush_interval_s=DEFAULT_FLUSH_INTERVAL_S if a.flush_interval is None else a.flush_interval,
        queue_depth=a.queue_depth, polling_interval_s=a.polling_interval / 1000.0,
        qos_overrides=load_overrides(a.qos_profile_overrides_path) if a.qos_profile_overrides_path else {},
        node_name=a.node_name, compression=a.compression_format)
    check_output_path(out)  # a path the bag cannot be created at: one line, before anything starts
    # SIGINT/SIGTERM (jlo_msgs_py.termination) end the recording; the bag is closed, not cut off
    with termination.hold(interrupt=False):
        stats = record(opts, stop=termination.stop_event(), args=_rcl_args("record", ros_args),
                       started=lambda: print(f"[bag record] recording into {out} (Ctrl-C to stop)",
                                             file=sys.stderr, flush=True))
        print(stats.report(), flush=True)
    return 0 if stats.lost == 0 else 1


def _play(a: argparse.Namespace, ros_args: list[str]) -> int:
    from .player import PlayOptions, parse_remap, play
    from .qos import load_overrides

    remaps = dict(parse_remap(r) for r in a.remap)
    opts = PlayOptions(
        bag=a.bag_path, rate=a.rate, start_offset_s=a.start_offset, playback_duration_s=a.playback_duration,
        loop=a.loop, delay_s=a.delay, topics=tuple(a.topics),
        remaps=remaps, clock_hz=a.clock, mode="fast" if a.fast else "lockstep" if a.lockstep else "timed",
        lockstep_trigger=a.lockstep_trigger, lockstep_ack=a.lockstep_ack, lockstep_timeout_s=a.lockstep_timeout,
        lockstep_resend_s=a.lockstep_resend, wait_for_subscribers=a.wait_for_subscribers,
        wait_timeout_s=a.wait_timeout, recover=a.recover, skip_corrupt=a.skip_corrupt,
        qos_overrides=load_overrides(a.qos_profile_overrides_path) if a.qos_profile_overrides_path else {},
        node_name=a.node_name)
    with termination.hold(interrupt=False):  # SIGINT/SIGTERM end the playback
        stats = play(opts, stop=termination.stop_event(), args=_rcl_args("play", ros_args))
        print(stats.report(), flush=True)
    return 0


def run(verb: str, a: argparse.Namespace, ros_args: list[str]) -> int:
    """Run ``verb`` with its parsed arguments ``a`` (built by ``VERBS[verb]``); the exit status.
    User errors are one line on stderr and status 2."""
    try:
        if verb == "record":
            if getattr(a, "split", None):
                raise BagError(f"splitting a bag into several files ({a.split[0]}) is not supported; use "
                               "--max-size/--max-duration to stop, and record the next bag")
            return _record(a, ros_args)
        if verb == "play":
            return _play(a, ros_args)
        if verb == "info":
            from .info import info

            text, problems = info(a.bag_path, a.topic_name)
            print(text)
            for line in problems:
                print(f"ros2 bag info: warning: {line}", file=sys.stderr)
            return 0
        if verb == "reindex":
            from .info import reindex

            print(reindex(a.bag_path))
            return 0
    except BagError as exc:
        print(f"ros2 bag {verb}: error: {exc}", file=sys.stderr)
        return 2
    return 2


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``argv`` are the words after ``ros2 bag``. Returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        k = argv.index("--ros-args")
        argv, ros_args = argv[:k], argv[k + 1:]
    try:
        a = _parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return run(a.verb, a, ros_args)


@termination.entry_point(termination.STOPPED)
def console_main() -> int:
    """``python -m jlo_msgs_py.bag ...``: :func:`main` under the stack's signal layer."""
    return main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(console_main())
