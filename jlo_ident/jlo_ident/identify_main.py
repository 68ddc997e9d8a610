"""``ros2 run jlo_ident identify BAG [BAG ...] [--experiment motor|stiffness|load|friction|all] [-o DIR]``.

Also runs as a ROS node: ``ros2 run jlo_ident identify --ros-args -p bag:=BAG [-p experiment:=all]
[-p output_dir:=DIR] [-p base_params:=FILE]`` (``bag`` may be a list of bags).

A bag may hold several experiments (the excite node's /jlo/ident/experiment descriptions): each
is cut out and identified on its own; ``--experiment E`` picks the runs of E.

Writes into the output directory (default ``identification``): ``identified.yaml`` (only the
identified keys, ROS params file of node ``plant`` plus the ``feedback_linearizing`` controller's
model), ``plant_identified.yaml`` (the full plant file), ``identification.yaml`` (all fit results)
and ``report.md`` with PNG plots. User errors (a bag that is missing, truncated or lacks a topic,
data a fit cannot use or that shows no experiment's set-up, a fit at its optimizer bound or one
that fails its validation) print one line and exit with status 2, no traceback, and write nothing.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .core.excitation import RPM_TO_RAD_S
from .errors import IdentError

PROG = "identify"


@dataclass
class Outcome:
    results: list = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse prints usage + line)
        self.print_usage(sys.stderr)
        print(f"{PROG}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from .identify import EXPERIMENT_CHOICES

    p = _Parser(prog=PROG, description="Identify the JLO motor, stiffness and friction models from bags "
                "(thesis Ch. 3, 4, App. B); see docs/identification.md.")
    p.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 directories or .mcap files")
    p.add_argument("--experiment", choices=EXPERIMENT_CHOICES, default="all",
                   help="which fits to run (default: all = what each bag holds)")
    p.add_argument("-o", "--output", default="identification", help="output directory (default: identification)")
    p.add_argument("--base-params", metavar="FILE",
                   help="plant params file the bags were recorded with (geometry, screw lead; default: defaults)")
    p.add_argument("--motor-domain", choices=("zoh", "continuous"), default="zoh",
                   help="compare the FRF with the ZOH-sampled model (default) or H(j omega) as the thesis")
    p.add_argument("--clock", choices=("device", "bridge"), default="device",
                   help="a bag from the hardware bridge (with jlo/device/cycle): fit one sample per PLC cycle on the "
                        "PLC's clock (default) or the bridge's samples as they are")
    p.add_argument("--plateau-min-rpm", type=float, metavar="RPM",
                   help="steps at or above this level form the acceleration plateau (thesis: 2000); default: auto")
    p.add_argument("--load-deflection-limit", type=float, metavar="M",
                   help="fit the load side only on deflections x = transmission_ratio*r*theta_e <= M [m] "
                        "(the plant's load.deflection_limit_m; the ratio comes from --base-params)")
    p.add_argument("--load-discard-s", type=float, default=10.0,
                   help="seconds dropped at both ends of the walking data (Sec. 4.1: 10)")
    p.add_argument("--folds", type=int, default=5, help="cross-validation folds (Sec. 4.1: 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fold assignment")
    p.add_argument("--max-nrmse", type=float, default=0.25, metavar="E",
                   help="a fit whose cross-validation or closed-loop NRMSE exceeds E fails (default 0.25)")
    p.add_argument("--no-validate", action="store_true", help="skip the closed-loop simulation")
    p.add_argument("--no-report", action="store_true", help="skip report.md and the plots")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--namespace", metavar="NS", default=None,
                   help="the stack's namespace in the bags (e.g. /left; default: the one that holds jlo/state)")
    return p


def run(bags: Sequence[str], experiment: str, output: Path, *, base_params: str | None = None,
        motor_domain: str = "zoh", plateau_min_rpm: float | None = None,
        load_deflection_limit_m: float | None = None, load_discard_s: float = 10.0, folds: int = 5,
        seed: int = 0, validate: bool = True, report: bool = True, progress: object = None,
        log: object = None, max_nrmse: float = 0.25, namespace: str | None = None, clock: str = "device") -> Outcome:
    """Identify from ``bags`` and write the files into ``output``. Raises IdentError for user errors
    that stop everything (unreadable bag, bad base parameters)."""
    from jlo_msgs_py.atomic import staged_files
    from jlo_msgs_py.config import ParameterError

    from . import identify as I
    from .output import write_parameter_files, write_summary
    from .params_io import plant_params_from
    from .rundata import load_runs

    say = log if callable(log) else (lambda _msg: None)
    try:
        base = plant_params_from(base_params)
    except ParameterError as exc:
        raise IdentError(f"base parameters: {exc}") from None
    if not (math.isfinite(max_nrmse) and max_nrmse > 0):
        raise IdentError(f"--max-nrmse must be a finite number > 0, got {max_nrmse}")
    if folds < 2:
        raise IdentError(f"--folds must be at least 2, got {folds}")
    for name, val in (("--load-discard-s", load_discard_s), ("--load-deflection-limit", load_deflection_limit_m),
                      ("--plateau-min-rpm", plateau_min_rpm)):
        if val is not None and not (math.isfinite(val) and val >= 0):
            raise IdentError(f"{name} must be a finite number >= 0, got {val}")
    options = I.IdentifyOptions(
        experiment=experiment, base=base, motor_domain=motor_domain,
        plateau_min_level_rad_s=None if plateau_min_rpm is None else plateau_min_rpm * RPM_TO_RAD_S,
        load_deflection_limit_m=load_deflection_limit_m, load_discard_s=load_discard_s, folds=folds, seed=seed,
        validate=validate, max_nrmse=max_nrmse, clock=clock)
    outcome = Outcome()
    for bag in bags:
        runs = load_runs(bag, progress=progress, namespace=namespace)  # type: ignore[arg-type]
        if experiment != "all" and any(r.marker for r in runs):
            # a bag with experiment descriptions: the runs of the asked experiment only
            chosen = [r for r in runs if (r.marker or {}).get("experiment") == experiment]
            if not chosen:
                held = ", ".join(sorted({str((r.marker or {}).get("experiment")) for r in runs}))
                outcome.failures.append(f"{experiment} ({Path(bag).name}): the bag holds no {experiment} "
                                        f"experiment (it holds: {held})")
                continue
            runs = chosen
        for run_data in runs:
            kinds = I.classify(run_data) if experiment == "all" else [experiment]
            for kind in kinds:
                say(f"{PROG}: {Path(bag).name}: fitting the {kind} models ({run_data.n} cycles, "
                    f"{run_data.sample_rate_hz:g} Hz)")
                er = I.identify_run(run_data, kind, options)
                outcome.results.append(er)
                if not er.ok:
                    outcome.failures.append(f"{kind} ({Path(bag).name}): {er.error}")
                outcome.failures += [f"{kind} ({Path(bag).name}): {f}" for f in I.failures_of(er)]
    identified = I.identified_plant_parameters(outcome.results)
    try:
        full = I.with_identified(base, identified)
    except ParameterError as exc:
        raise IdentError(f"the identified parameters are not a valid plant file: {exc}") from None
    if validate and not outcome.failures:  # after a failure nothing is written: no need to close the loop
        from .validate import validate as closed_loop

        for er in outcome.results:
            if er.ok and er.run is not None:
                say(f"{PROG}: closing the loop for {er.experiment}")
                try:
                    er.validation = closed_loop(er.experiment, er.run, full, base)
                except Exception as exc:  # noqa: BLE001 - the fits stand without it; say why
                    er.notes.append(f"closed-loop comparison failed: {type(exc).__name__}: "
                                    f"{str(exc).splitlines()[0] if str(exc) else ''}")
                    continue
                nrmse = er.validation.nrmse_identified
                if not nrmse <= max_nrmse:  # the identified plant does not reproduce the bag
                    outcome.failures.append(f"{er.experiment} ({er.source}): fails its "
                                            f"closed-loop validation: {er.validation.signal} NRMSE {nrmse:.3g} > "
                                            f"{max_nrmse:g} (--max-nrmse)")
    if outcome.failures:
        return outcome  # an error writes nothing: no parameter file from a failed fit
    # every file is written into a staging directory and renamed into `output` only when all are
    # complete (jlo_msgs_py.atomic): an error or Ctrl-C on the way leaves `output` as it was
    with staged_files(output) as stage:
        files = write_parameter_files(stage, outcome.results, identified, full, base)
        files.append(write_summary(stage, outcome.results))
        if report:
            from .report import write_report

            files.append(write_report(stage, outcome.results, files[:2]))
    outcome.files = [output / f.name for f in files]
    return outcome


def _print_summary(outcome: Outcome) -> None:
    for er in outcome.results:
        if not er.ok:
            print(f"{er.experiment}: FAILED: {er.error}")
            continue
        for r in er.results:
            params = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.params.items()
                               if not isinstance(v, (list, tuple)))
            fe = "" if r.fit_error is None else f" fit error {r.fit_error:.4g}"
            state = "not written" if r.rejected else "ok" if r.success else "FAILED"
            print(f"{r.name}: {state}{fe} {params}")
        if er.validation is not None:
            print(f"{er.experiment}: closed-loop NRMSE {er.validation.nrmse_identified:.4g} "
                  f"(base {er.validation.nrmse_base:.4g})")
    for f in outcome.files:
        print(f"wrote {f}")


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in args:
        from .identify_node import main as node_main

        return node_main([sys.argv[0], *args])
    ns = build_parser().parse_args(args)
    from jlo_msgs_py.atomic import OutputPathError, check_output_dir

    try:  # before any bag is read or fit started: a place that cannot be written is one line
        check_output_dir(ns.output, "-o")
    except OutputPathError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    from .progress import ProgressBar

    bar = None if ns.quiet else ProgressBar()
    try:
        outcome = run(ns.bags, ns.experiment, Path(ns.output), base_params=ns.base_params,
                      motor_domain=ns.motor_domain, plateau_min_rpm=ns.plateau_min_rpm,
                      load_deflection_limit_m=ns.load_deflection_limit, load_discard_s=ns.load_discard_s,
                      folds=ns.folds, seed=ns.seed, validate=not ns.no_validate, report=not ns.no_report,
                      max_nrmse=ns.max_nrmse,
                      progress=bar, log=None if ns.quiet else (lambda m: print(m, file=sys.stderr)),
                      namespace=ns.namespace, clock=ns.clock)
    except IdentError as exc:
        if bar is not None:
            bar.finish()
        print(f"{PROG}: error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2
    if not ns.quiet:
        _print_summary(outcome)
    if outcome.failures:
        print(f"{PROG}: error: " + "; ".join(outcome.failures), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    from .entry_points import identify

    raise SystemExit(identify())
