"""Out-of-sample tuning: the gains are chosen on a training scenario and scored on another.

A gain chosen on the run it is then scored on is an in-sample result: it fits that run's pulse
schedule, stride period and noise, and says little about another walk. So every tuned gain of the
project (preview's ``limit_margin`` and ``plan_iterations``, the learning layer's gains and window)
is chosen here on a *training* scenario -- another pulse schedule, another stride period, another
sensor-noise seed than the scored default -- and only then scored on the default scenario.

One group per tuned controller (``tuning.groups``): a controller of the training scenario (its
label) and a grid of parameter values (dotted names, e.g. ``ilc.lead_s``). The candidates are the
controller's current defaults plus the grid's combinations (all of them, or ``samples`` of them
drawn with ``seed``: reproducible; a group's own ``samples`` overrides the scenario's). Each
candidate runs on every sensing variant of the training scenario (ideal and realistic: the
objective is the mean of their RMSE over the run, on the torque the wearer receives) and the best
one is the **training choice**. Every candidate then also runs on the score scenario
(``tuning.score_scenario``, its own sensing variants): the training choice's result there is the
**out-of-sample** number; the best candidate *on the score scenario itself* is the **in-sample**
one (what choosing on the scored run would have given). The report puts both side by side with
their ratio; ``tuning_choice.yaml`` holds the choices, one section per controller kind.

Every run is an independent offline task (:func:`.batch.map_tasks`: in-process, or on Dask with
``--workers``), self-contained and deterministic: the same choices wherever it runs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from jlo_msgs_py.config import nest_dotted, to_dict

from . import metrics as M
from .offline import make_controller
from .scenario import Scenario, TuningGroup, load_scenario, sensing_variants

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def candidates(group: TuningGroup, samples: int, seed: int) -> list[dict[str, Any]]:
    """The group's candidates as dotted-name overrides: ``{}`` (the current defaults) first, then
    the grid's combinations in their product order (all, or ``samples`` of them drawn with ``seed``
    and kept in that order)."""
    names = sorted(group.grid)
    combos = [dict(zip(names, values, strict=True)) for values in itertools.product(*(group.grid[n] for n in names))]
    if 0 < samples < len(combos):
        pick = np.sort(np.random.default_rng(seed).choice(len(combos), size=samples, replace=False))
        combos = [combos[i] for i in pick]
    return [{}] + combos


def group_candidates(spec: Any, index: int) -> list[dict[str, Any]]:
    """The candidates of group ``index`` of the tuning spec: its own ``samples`` if it sets one (>= 0),
    else the spec's, drawn with the spec's seed + the group's index."""
    g = spec.groups[index]
    return candidates(g, spec.samples if g.samples < 0 else g.samples, spec.seed + index)


Task = tuple[Scenario, str, dict[str, Any]]


def run_task(task: Task) -> float:
    """RMSE over the run [Nm] of controller ``label`` of ``scenario`` with the overrides (the
    scored torque: the delivered one with realistic sensors); NaN when the controller faulted."""
    from . import offline
    from .errors import RunError
    from .scoring import scored_torque

    scenario, label, overrides = task
    spec = scenario.controller(label)
    try:
        tr = offline.run_controller(scenario, spec, None, nest_dotted(dict(overrides)))
    except RunError:
        return math.nan
    return float(M.rmse(scored_torque(tr, scenario), tr.tau_des))


@dataclass
class Candidate:
    overrides: dict[str, Any]  # dotted names; {} = the defaults the search started from
    train: list[float]  # RMSE per training sensing variant [Nm]
    score: list[float]  # RMSE per score sensing variant [Nm]

    @property
    def train_objective(self) -> float:
        return _mean(self.train)

    @property
    def score_objective(self) -> float:
        return _mean(self.score)


def _mean(values: Sequence[float]) -> float:
    return math.nan if not values or any(math.isnan(v) for v in values) else float(np.mean(values))


@dataclass
class GroupResult:
    label: str
    kind: str
    train_variants: list[str]
    score_variants: list[str]
    candidates: list[Candidate] = field(default_factory=list)
    base_params: dict[str, Any] = field(default_factory=dict)  # the controller's parameters searched from

    def _best(self, key: Callable[[Candidate], float]) -> Candidate:
        finite = [c for c in self.candidates if math.isfinite(key(c))]
        return min(finite or self.candidates, key=key)  # first of equals: the order is fixed

    @property
    def chosen(self) -> Candidate:
        """The training choice: the lowest mean RMSE on the training scenario."""
        return self._best(lambda c: c.train_objective)

    @property
    def in_sample(self) -> Candidate:
        """The best candidate on the score scenario itself (choosing on the scored run)."""
        return self._best(lambda c: c.score_objective)

    @property
    def defaults(self) -> Candidate:
        return self.candidates[0]

    @property
    def out_of_sample_ratio(self) -> float:
        """Scored result of the training choice / the in-sample best's (1.0 = no loss)."""
        return self.chosen.score_objective / self.in_sample.score_objective

    def choice(self) -> dict[str, Any]:
        """The training choice, every grid parameter named (the defaults' value where it won)."""
        out = {}
        for c in self.candidates[1:]:
            for name in c.overrides:
                out[name] = _dotted_get(self.base_params, name)
        out.update(self.chosen.overrides)
        return out


def _dotted_get(d: Mapping[str, Any], name: str) -> Any:
    v: Any = d
    for part in name.split("."):
        v = v[part]
    return v


@dataclass
class TuningResult:
    train_scenario: str
    score_scenario: str
    groups: list[GroupResult]
    runs: int = 0


def run_tuning(scenario: Scenario, progress: Progress = _quiet, batch: Any = None) -> TuningResult:
    """The search of every group of ``scenario.tuning`` (module docstring); ``scenario`` itself is
    the training scenario."""
    from .batch import map_tasks
    from .offline import BatchOptions

    spec = scenario.tuning
    opts = BatchOptions() if batch is None else batch
    train = [dataclasses.replace(v, tuning=dataclasses.replace(v.tuning, enabled=False))
             for v in sensing_variants(dataclasses.replace(scenario, sensing=spec.sensing,
                                                           sweep=dataclasses.replace(scenario.sweep, runs=0)))]
    over: dict[str, Any] = {"sweep.runs": 0, "floor": False}
    if spec.score_duration_s > 0:
        over["duration_s"] = spec.score_duration_s
    scored = sensing_variants(load_scenario(spec.score_scenario, over))
    groups: list[GroupResult] = []
    tasks: list[Task] = []
    for gi, g in enumerate(spec.groups):
        ctrl = scenario.controller(g.label)
        cands = group_candidates(spec, gi)
        gr = GroupResult(g.label, ctrl.kind, [v.name for v in train], [v.name for v in scored],
                         base_params=to_dict(make_controller(ctrl).params))
        for c in cands:
            gr.candidates.append(Candidate(dict(c), [], []))
            for v in train:
                tasks.append((v, _label_in(v, g.label), c))
            for v in scored:
                tasks.append((v, _label_in(v, g.score_label or g.label), c))
        groups.append(gr)
    progress(f"[tuning] {scenario.name}: {sum(len(g.candidates) for g in groups)} candidates in {len(groups)} "
             f"groups, {len(tasks)} runs (training {', '.join(v.name for v in train)}; scored on "
             f"{', '.join(v.name for v in scored)})")
    values = map_tasks(run_task, tasks, scheduler=opts.scheduler, workers=opts.workers, progress=opts.progress,
                       label=f"tuning {scenario.name}")
    it = iter(values)
    for gr in groups:
        for c in gr.candidates:
            c.train = [float(next(it)) for _ in train]
            c.score = [float(next(it)) for _ in scored]
        progress(f"[tuning] {gr.label}: chose {_fmt_over(gr.chosen.overrides)} on {scenario.name} "
                 f"({gr.chosen.train_objective:.4f} Nm); on {spec.score_scenario} {gr.chosen.score_objective:.4f} Nm "
                 f"against {gr.in_sample.score_objective:.4f} Nm in-sample ({_fmt_over(gr.in_sample.overrides)})")
    return TuningResult(scenario.name, spec.score_scenario, groups, runs=len(tasks))


def _label_in(variant: Scenario, label: str) -> str:
    """The label of ``label`` in a sensing variant ('FL+FF' -> 'FL+FF [realistic]')."""
    from .scenario import REALISTIC_SUFFIX

    for c in variant.controllers:
        if c.label in (label, label + REALISTIC_SUFFIX):
            return c.label
    raise KeyError(f"controller {label!r} is not in scenario {variant.name}")


def _fmt_over(o: Mapping[str, Any]) -> str:
    return "the defaults" if not o else ", ".join(f"{k} = {v}" for k, v in sorted(o.items()))


def _nm(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.4f}"


def markdown(res: TuningResult) -> str:
    out = [f"Out-of-sample tuning: every gain chosen on `{res.train_scenario}` (training), scored on "
           f"`{res.score_scenario}` ({res.runs} offline runs). Objective = mean RMSE over the run of the "
           "sensing variants (ideal, realistic: the delivered torque). 'in-sample' = the best candidate chosen on "
           f"`{res.score_scenario}` itself:", "",
           "| controller | training choice | on training [Nm] | scored [Nm] (per variant) | in-sample choice | "
           "in-sample [Nm] (per variant) | scored / in-sample | the defaults searched from, scored [Nm] |",
           "|---|---|---|---|---|---|---|---|"]
    for g in res.groups:
        ch, ins, d = g.chosen, g.in_sample, g.defaults
        out.append(f"| {g.label} | {_fmt_over(ch.overrides)} | {_nm(ch.train_objective)} | "
                   f"{_nm(ch.score_objective)} ({' / '.join(_nm(v) for v in ch.score)}) | {_fmt_over(ins.overrides)} | "
                   f"{_nm(ins.score_objective)} ({' / '.join(_nm(v) for v in ins.score)}) | "
                   f"{g.out_of_sample_ratio:.3f} | {_nm(d.score_objective)} |")
    for g in res.groups:
        ranked = sorted(g.candidates, key=lambda c: (not math.isfinite(c.train_objective), c.train_objective))
        out += ["", f"{g.label}: the {len(g.candidates)} candidates by their training objective (best 8):", "",
                "| candidate | training: " + " / ".join(g.train_variants) + " [Nm] | scored: "
                + " / ".join(g.score_variants) + " [Nm] |", "|---|---|---|"]
        for c in ranked[:8]:
            out.append(f"| {_fmt_over(c.overrides)} | {' / '.join(_nm(v) for v in c.train)} | "
                       f"{' / '.join(_nm(v) for v in c.score)} |")
    return "\n".join(out)


def as_json(res: TuningResult) -> dict[str, Any]:
    def num(x: float) -> float | None:
        return None if not math.isfinite(x) else float(x)

    return {
        "train_scenario": res.train_scenario, "score_scenario": res.score_scenario, "runs": res.runs,
        "groups": [{
            "label": g.label, "kind": g.kind, "train_variants": g.train_variants, "score_variants": g.score_variants,
            "chosen": g.chosen.overrides, "in_sample": g.in_sample.overrides, "choice": g.choice(),
            "out_of_sample_ratio": num(g.out_of_sample_ratio),
            "candidates": [{"overrides": c.overrides, "train_rmse_nm": [num(v) for v in c.train],
                            "score_rmse_nm": [num(v) for v in c.score]} for c in g.candidates],
        } for g in res.groups],
    }


def choice_yaml(res: TuningResult) -> str:
    """The training choices, one section per controller kind (nested parameter names)."""
    import yaml

    data = {g.kind: nest_dotted(g.choice()) for g in res.groups}
    head = (f"# Gains chosen on the training scenario '{res.train_scenario}' (experiments/tuning.py), scored on "
            f"'{res.score_scenario}'.\n")
    return head + yaml.safe_dump(data, sort_keys=True)


def write_choice(res: TuningResult, out_dir: Path) -> Path:
    from jlo_msgs_py.atomic import atomic_write_text

    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "tuning_choice.yaml"
    atomic_write_text(path, choice_yaml(res))
    return path
