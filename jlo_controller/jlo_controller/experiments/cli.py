"""``ros2 run jlo_controller experiment <scenario>... [-o out_dir] [--offline-only] [--short]``.

Runs each scenario through the real node graph (plant, reference, controllers as separate
processes in lock-step, one bag per run, metrics computed from the bag) and through the offline
core, checks that the two agree, and writes ``results.md``, ``results.json``, the plots and the
bags into the output folder. User errors print one line and exit 2; a disagreement between the
ROS and the offline path exits 1.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from jlo_msgs_py.atomic import OutputPathError, check_output_dir
from jlo_msgs_py.bag.errors import BagError
from jlo_msgs_py.config import ParameterError

from jlo_controller.errors import ControllerError

from .dask_endpoint import SchedulerError, probe_scheduler
from .errors import AgreementError, ExperimentError

# The offline core (numba, scipy) and the scenarios are imported only after the arguments, the
# output folder and a --scheduler have been checked: a wrong one is one line within seconds.


def _print(msg: str) -> None:
    print(msg, flush=True)


def _scenario_names() -> list[str]:
    if not any(a in ("-h", "--help") for a in sys.argv[1:]):
        return ["(see --help)"]
    from .scenario import available_scenarios

    return available_scenarios()


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="experiment",
        description="Reproduce the thesis's Chapter 5 experiments through the ROS graph and the offline core.",
        epilog="scenarios: " + ", ".join(_scenario_names()) + " (or a path to a scenario YAML file); "
               "'all' runs every checked-in scenario")
    ap.add_argument("scenarios", nargs="+", metavar="scenario")
    ap.add_argument("-o", "--output", default="output", help="output folder (default: output/)")
    ap.add_argument("--offline-only", action="store_true", help="skip the ROS graph, run the offline core only")
    ap.add_argument("--short", action="store_true", help="the short version of each scenario (seconds)")
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="wall-clock seconds a ROS run may go without progress before it is abandoned")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a scenario value in every named scenario (dotted name, YAML value), e.g. "
                         "--set duration_s=30 --set plant.gait.stride_period_s=1.1; repeatable")
    ap.add_argument("--namespace", default="/", metavar="NS",
                    help="run the node graph under this namespace (e.g. /left; default /)")
    ap.add_argument("--plant", choices=("sim", "external"), default="sim",
                    help="sim (default): each run starts our simulated plant in lock-step and is checked against "
                         "the offline core bit for bit; external: start no plant, run against the one that "
                         "publishes jlo/state (the hardware bridge, or a plant you started), enabling its drive "
                         "for each run and disabling it after (docs/experiments.md)")
    ap.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                    help="watch the ROS runs live: also run the Foxglove bridge on ws://127.0.0.1:PORT (default "
                         "8765; docs/foxglove.md)")
    ap.add_argument("--foxglove-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="with --foxglove: a parameter of the bridge (docs/foxglove.md), e.g. sched_idle:=false "
                         "nice:=0 so that it keeps up on a machine other work saturates (in its default idle "
                         "class it only gets the CPU that work leaves)")
    ap.add_argument("--serial", action="store_true",
                    help="do the offline runs, the floors and the bag reading in this process instead of in two "
                         "background workers (the offline half and the bag reading on both cores, before and after the "
                         "ROS runs; same numbers; for timing)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines (and no progress bar)")
    ap.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                    help="compute the offline batches (the robustness sweep's runs) on this existing Dask "
                         "scheduler; default: an embedded local Dask cluster (docs/scale_out.md)")
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="worker processes of the embedded cluster (default: the number of cores; 0 = "
                         "in-process, no Dask)")
    return ap


def parse_sets(items: list[str]) -> dict[str, object]:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a.b": 1, "c": [1, 2]}`` (values parsed as YAML)."""
    import yaml

    out: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ParameterError(f"--set {item!r}: expected NAME=VALUE")
        try:
            out[name.strip()] = yaml.safe_load(value) if value.strip() else ""
        except yaml.YAMLError:
            raise ParameterError(f"--set {item!r}: the value is not valid YAML") from None
    return out


def _check_before_work(args: argparse.Namespace) -> str | None:
    """--workers, --foxglove-param, the output folder and --scheduler, before anything heavy is
    imported or run; returns the checked scheduler address (SchedulerError / ParameterError /
    OutputPathError otherwise)."""
    if args.workers is not None and args.workers < 0:
        raise SchedulerError(f"--workers {args.workers}: must be >= 0 (0 = in-process)")
    for item in args.foxglove_param:
        name, sep, _value = item.partition(":=")
        if not sep or not name.strip():
            raise ParameterError(f"--foxglove-param {item!r}: expected NAME:=VALUE (e.g. sched_idle:=false)")
    if args.foxglove_param and args.foxglove is None:
        raise ParameterError("--foxglove-param: only with --foxglove (it sets the live view's bridge)")
    check_output_dir(args.output, "-o")
    return None if args.scheduler is None else probe_scheduler(args.scheduler)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    progress = (lambda _m: None) if args.quiet else _print
    try:
        scheduler = _check_before_work(args)
        from . import runner
        from .offline import BatchOptions
        from .scenario import available_scenarios, load_scenario, sensing_variants

        names = available_scenarios() if args.scenarios == ["all"] else args.scenarios
        from . import entrainment_runner  # The entrainment scenarios have their own runner

        overrides = parse_sets(args.set)
        scenarios = []
        for name in names:
            sc = load_scenario(name, overrides)
            sc = sc.shortened() if args.short else sc
            # The sensing variants model the simulator's sensors; another plant's are its own, so
            # against it the scenario runs once, scored on what its loadcell measures.
            # An entrainment scenario runs its sensing variants itself (side by side in one table).
            if entrainment_runner.is_entrainment(sc) or args.plant != "sim":
                scenarios.append(sc if args.plant == "sim" else dataclasses.replace(sc, sensing=("ideal",)))
            else:
                scenarios += sensing_variants(sc)
        for sc in scenarios:
            runner.check_scenario(sc)
        batch = BatchOptions(scheduler=scheduler, workers=args.workers, progress=not args.quiet)

        special = [sc for sc in scenarios if entrainment_runner.is_entrainment(sc)]
        if args.plant == "external":
            from .errors import ScenarioError
            from .ros_external import check_external

            if args.offline_only:
                raise ScenarioError("--plant external and --offline-only exclude each other")
            for sc in special:
                raise ScenarioError(f"{sc.name}: needs the simulated wearer (gait.mode entraining): simulator only")
            for sc in scenarios:
                check_external(sc)
        scenarios = [sc for sc in scenarios if not entrainment_runner.is_entrainment(sc)]
        t0 = time.monotonic()
        md = ""
        if scenarios:
            results = runner.run_all(scenarios, Path(args.output), ros=not args.offline_only, progress=progress,
                                     timeout_s=args.timeout, batch=batch, namespace=args.namespace, plant=args.plant,
                                     foxglove_port=args.foxglove, foxglove_params=tuple(args.foxglove_param),
                                     serial=args.serial)
            md = runner.write_outputs(results, Path(args.output), progress)
        for sc in special:
            md += "\n" + entrainment_runner.run(sc, Path(args.output), ros=not args.offline_only, progress=progress,
                                                timeout_s=args.timeout, batch=batch)
        print()
        print(md)
        progress(f"done in {time.monotonic() - t0:.1f} s; results in {Path(args.output).resolve()}")
        if scenarios:
            runner.raise_on_disagreement(results)
    except AgreementError as exc:
        print(f"experiment: {exc}", file=sys.stderr)
        return 1
    except (ExperimentError, ControllerError, BagError, ParameterError, OutputPathError, OSError) as exc:
        print(f"experiment: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    from jlo_controller.entry_points import experiment

    sys.exit(experiment())
