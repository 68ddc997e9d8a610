"""Out-of-sample tuning (experiments/tuning.py): the choice is made on the training scenario, scored on
another, reproducibly, and written as parameters the controllers load."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import yaml
from jlo_controller.core import create
from jlo_controller.core.preview_params import PreviewParams
from jlo_controller.experiments import offline
from jlo_controller.experiments.scenario import TuningGroup, load_scenario
from jlo_controller.experiments.tuning import (
    Candidate,
    GroupResult,
    candidates,
    choice_yaml,
    group_candidates,
    markdown,
    run_task,
    run_tuning,
)


def test_candidates_are_the_defaults_then_a_seeded_draw_of_the_grid() -> None:
    g = TuningGroup("FL+FF+ILC", grid={"ilc.lead_s": [0.01, 0.02, 0.03], "ilc.learning_gain": [0.2, 0.3]})
    full = candidates(g, 0, 1)
    assert full[0] == {} and len(full) == 7 and {"ilc.lead_s": 0.03, "ilc.learning_gain": 0.3} in full
    a, b, c = candidates(g, 3, 5), candidates(g, 3, 5), candidates(g, 3, 6)
    assert a == b and len(a) == 4 and a[0] == {} and all(x in full for x in a)
    assert a != c or candidates(g, 3, 7) != a  # the seed draws


def test_a_group_may_search_its_whole_grid_while_the_others_are_drawn() -> None:
    spec = load_scenario("tuning").tuning
    by_label = {g.label: i for i, g in enumerate(spec.groups)}
    pv = spec.groups[by_label["Preview"]]
    assert pv.samples == 0 and pv.grid["forecast_prior"] == ["none", "template"]
    n_grid = int(np.prod([len(v) for v in pv.grid.values()]))
    assert n_grid > spec.samples  # more than the draw the learners get
    assert len(group_candidates(spec, by_label["Preview"])) == n_grid + 1
    assert len(group_candidates(spec, by_label["FL+FF+ILC"])) == spec.samples + 1


def test_a_small_search_chooses_on_training_and_reports_the_in_sample_best() -> None:
    sc = load_scenario("tuning", {"duration_s": 2.5})
    train_pulses = sc.reference["pulses"]
    score = load_scenario(sc.tuning.score_scenario)
    # The training scenario is another walk than the scored one.
    assert train_pulses["period_s"] != score.reference["pulses"]["period_s"]
    assert sc.plant_params().gait.stride_period_s != score.plant_params().gait.stride_period_s
    assert sc.realistic_plant["sensors"]["seed"] != 1
    grid = {"ilc.learning_gain": [0.0, 0.5]}
    sc = dataclasses.replace(sc, tuning=dataclasses.replace(sc.tuning, score_duration_s=2.5, samples=0,
                                                            groups=(TuningGroup("FL+FF+ILC", grid=grid),)))
    res = run_tuning(sc, batch=offline.BatchOptions(workers=0, progress=False))
    (g,) = res.groups
    assert g.train_variants == ["tuning", "tuning_realistic"]
    assert g.score_variants == ["pulse_limit", "pulse_limit_realistic"] and res.runs == 3 * 4
    train = [c.train_objective for c in g.candidates]
    assert g.chosen is g.candidates[int(np.argmin(train))]
    assert g.in_sample is g.candidates[int(np.argmin([c.score_objective for c in g.candidates]))]
    assert g.out_of_sample_ratio >= 1.0
    assert len(set(train)) == 3  # the overrides act (no learning, the default gain, 0.5)
    # Reproducible: one run again gives the same number.
    c = g.candidates[2]
    assert run_task((dataclasses.replace(sc, sensing=("ideal",)), "FL+FF+ILC", c.overrides)) == c.train[0]
    # The choice names every searched parameter and loads into the controller.
    choice = yaml.safe_load(choice_yaml(res))
    gain = choice["fl_ilc"]["ilc"]["learning_gain"]
    assert gain == g.chosen.overrides.get("ilc.learning_gain", g.base_params["ilc"]["learning_gain"])
    assert create("fl_ilc", choice["fl_ilc"]).params.ilc.learning_gain == gain
    text = markdown(res)
    assert "scored / in-sample" in text and "FL+FF+ILC" in text


def test_the_choice_is_the_lowest_training_objective_not_the_lowest_scored_one() -> None:
    # A plan space that wins on the scored run but not on the training walk is not chosen: the
    # choice is made on training alone; the scored run's best is only reported (in-sample).
    g = GroupResult("Preview", "preview", ["t", "t_r"], ["s", "s_r"],
                    base_params={"plan_space": "position", "limit_margin": 0.8})
    g.candidates = [Candidate({}, [0.60, 0.70], [0.50, 0.54]),
                    Candidate({"plan_space": "command", "limit_margin": 0.85}, [0.62, 0.71], [0.49, 0.52]),
                    Candidate({"plan_space": "position", "limit_margin": 0.9}, [0.59, 0.69], [0.51, 0.55]),
                    Candidate({"plan_space": "command", "limit_margin": 0.9}, [float("nan"), 0.5], [0.6, 0.6])]
    assert g.chosen is g.candidates[2] and g.in_sample is g.candidates[1]  # NaN (a faulted run) never wins
    assert g.choice() == {"plan_space": "position", "limit_margin": 0.9}
    assert math.isclose(g.out_of_sample_ratio, (0.51 + 0.55) / (0.49 + 0.52), rel_tol=1e-12)


def test_the_preview_grid_searches_the_plan_space_and_the_choice_loads_into_preview() -> None:
    sc = load_scenario("tuning", {"duration_s": 2.5})
    (pv,) = [g for g in sc.tuning.groups if g.label == "Preview"]
    assert pv.grid["plan_space"] == ["position", "command"]
    assert {"limit_margin", "plan_iterations"} <= set(pv.grid)
    grid = {"plan_space": ["position", "command"]}
    sc = dataclasses.replace(sc, tuning=dataclasses.replace(sc.tuning, score_duration_s=2.5, samples=0,
                                                            groups=(TuningGroup("Preview", grid=grid),)))
    res = run_tuning(sc, batch=offline.BatchOptions(workers=0, progress=False))
    (g,) = res.groups
    assert [c.overrides for c in g.candidates] == [{}, {"plan_space": "position"}, {"plan_space": "command"}]
    default = 1 + ["position", "command"].index(PreviewParams().plan_space)
    assert g.candidates[0].train == g.candidates[default].train  # the defaults plan in the default space
    assert g.candidates[2].train != g.candidates[1].train and g.candidates[2].score != g.candidates[1].score
    assert g.chosen is g.candidates[int(np.argmin([c.train_objective for c in g.candidates]))]
    assert g.in_sample is g.candidates[int(np.argmin([c.score_objective for c in g.candidates]))]
    choice = yaml.safe_load(choice_yaml(res))["preview"]
    assert choice["plan_space"] == g.chosen.overrides.get("plan_space", PreviewParams().plan_space)
    assert create("preview", choice).params.plan_space == choice["plan_space"]


def test_short_is_a_smoke_run_of_two_candidates_in_every_group() -> None:
    # --short (Scenario.shortened): the defaults and one drawn candidate per group, a group that
    # searches its whole grid in the full run (the preview's, samples 0) included.
    full = load_scenario("tuning").tuning
    assert any(g.samples == 0 for g in full.groups)
    short = load_scenario("tuning").shortened().tuning
    assert [len(group_candidates(short, i)) for i in range(len(short.groups))] == [2] * len(short.groups)
    assert [g.label for g in short.groups] == [g.label for g in full.groups]
    assert [g.grid for g in short.groups] == [g.grid for g in full.groups]


def test_every_candidate_of_a_group_searching_its_whole_grid_runs() -> None:
    # The smoke run (--short, above) tries two candidates per group; a group that searches its whole
    # grid (the preview's 200) has every combination built and run here, on the training walk over
    # its first pulse (0.3-0.42 s, 20 ms edges) with the plans that meet it: a combination that cannot
    # be built or run raises (a faulted run is NaN, as in the search itself). Ideal sensing: the grid
    # holds the planner's parameters, which the realistic sensors' path does not change.
    from jlo_controller.experiments.tuning import _label_in

    sc = load_scenario("tuning", {"duration_s": 0.4, "sensing": ["ideal"]})
    spec = sc.tuning
    whole = [i for i, g in enumerate(spec.groups) if g.samples == 0]
    assert whole, "no group searches its whole grid"
    train = dataclasses.replace(sc, tuning=dataclasses.replace(spec, enabled=False))
    for gi in whole:
        g = spec.groups[gi]
        cands = group_candidates(spec, gi)
        assert len(cands) == int(np.prod([len(v) for v in g.grid.values()])) + 1
        for c in cands:
            assert isinstance(run_task((train, _label_in(train, g.label), c)), float), (g.label, c)
