"""The offline batch engine on Dask: same results in-process and on Dask, in task
order; the robustness sweep through it bit for bit; a bad scheduler address is one line, exit 2;
no numba recompilation per task on a worker."""

from __future__ import annotations

import json
import logging
import os
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from jlo_controller.experiments import batch, offline
from jlo_controller.experiments.cli import main as experiment_main
from jlo_controller.experiments.scenario import load_scenario


def _work(i: int) -> tuple[int, float, int]:
    """Uneven, deterministic work (the last tasks are the cheapest, so they tend to finish first)."""
    rng = np.random.default_rng(1000 + i)
    x = rng.normal(size=20_000 * (8 - i % 8))
    return i, float(np.sum(np.sort(x)[::7] ** 2)), os.getpid()


def _fails_on_3(i: int) -> int:
    if i == 3:
        raise ValueError("task 3 refuses")
    return i


def _compiles(task: object) -> tuple[float, int, int]:
    """A sweep task and the numba compilations it caused on its process."""
    _, m0 = batch.numba_compilations()
    value = offline.sweep_task(task)  # type: ignore[arg-type]
    _, m1 = batch.numba_compilations()
    return value, os.getpid(), m1 - m0


# The sweep on 0.5 s runs, 2 draws, the two FL controllers (one compiled law for a worker to load).
SMALL = {"short_duration_s": 0.5, "sweep.short_runs": 2,
         "controllers": [{"label": "FL", "kind": "feedback_linearizing", "params": {"feedforward": False}},
                         {"label": "FL+FF", "kind": "feedback_linearizing", "params": {"feedforward": True}}]}


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """An existing Dask cluster (one worker process) on the loopback interface, as a user would start."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR, scheduler_port=0) as cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def small_sweep() -> tuple[object, list, dict]:
    sc = load_scenario("robustness", SMALL).shortened()
    results, nominal = offline.run_sweep(sc, batch=offline.BatchOptions(workers=0))
    return sc, results, nominal


def test_embedded_cluster_equals_in_process_in_task_order() -> None:
    tasks = list(range(10))
    here = batch.map_tasks(_work, tasks, workers=0, progress=False)
    there = batch.map_tasks(_work, tasks, workers=2, progress=False)  # the default path: a LocalCluster
    assert [r[:2] for r in there] == [r[:2] for r in here]
    assert [r[0] for r in there] == tasks
    assert {r[2] for r in there} != {os.getpid()}  # computed on worker processes, not here


def test_existing_scheduler_and_task_errors(scheduler: str) -> None:
    assert [r[:2] for r in batch.map_tasks(_work, [5, 1, 3], scheduler=scheduler, progress=False)] == \
        [r[:2] for r in map(_work, [5, 1, 3])]
    with pytest.raises(ValueError, match="task 3 refuses"):
        batch.map_tasks(_fails_on_3, range(6), scheduler=scheduler, progress=False)
    with pytest.raises(ValueError, match="task 3 refuses"):
        batch.map_tasks(_fails_on_3, range(6), workers=0, progress=False)
    assert batch.map_tasks(_work, [], scheduler=scheduler) == []


def test_sweep_on_dask_equals_in_process_bit_for_bit(scheduler: str, small_sweep: tuple) -> None:
    sc, here, nominal_here = small_sweep
    there, nominal_there = offline.run_sweep(sc, batch=offline.BatchOptions(scheduler=scheduler, progress=False))
    assert nominal_there == nominal_here
    assert [s.label for s in there] == [s.label for s in here] == ["FL", "FL+FF"]
    for a, b in zip(there, here, strict=True):
        assert np.array_equal(a.rmse_nm, b.rmse_nm) and np.array_equal(a.k_scale, b.k_scale)
        assert a.faults == b.faults
    # in-process equals one run of the first draw, the model and the plant perturbed by hand
    import dataclasses

    from jlo_msgs_py.config import merge

    d = offline.sweep_draws(sc)
    first = tuple(float(d[name][0]) for name in offline.DRAWS)
    pp = sc.plant_params()
    perturbed = dataclasses.replace(sc, plant=merge(dict(sc.plant), offline.perturbed_plant(pp, *first[5:])))
    refs = offline.scenario_references(perturbed, perturbed.plant_params())
    t0 = offline.run_controller(perturbed, sc.controllers[0], refs, offline.perturbed_model(pp, *first[:5]))
    assert here[0].rmse_nm[0] == offline.M.rmse(t0.tau_s, t0.tau_des)


def test_no_recompilation_per_task_on_a_worker(scheduler: str, small_sweep: tuple) -> None:
    sc = small_sweep[0]
    tasks = [task for task in offline.sweep_tasks(sc) if task[1] == 1]  # FL+FF: nominal + 2 perturbed
    out = batch.map_tasks(_compiles, tasks, scheduler=scheduler, progress=False)
    assert len({pid for _, pid, _ in out}) == 1  # the fixture's single worker
    # This process ran the sweep (small_sweep), so numba's on-disk cache holds every compiled core the
    # tasks use, the closed loop of the FL law included (jlo_controller/core/loops.py): the
    # worker loads them, and compiles nothing, not even for its first task.
    assert [n for _, _, n in out] == [0] * len(tasks)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("args", [["--scheduler", "localhost:8786"], ["--scheduler", "tcp://127.0.0.1:99999"],
                                  ["--scheduler", "tcp://127.0.0.1:{port}"], ["--workers", "-1"]])
def test_bad_scheduler_or_workers_is_one_line_exit_2(args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(batch, "CONNECT_TIMEOUT_S", 1.0)
    args = [a.format(port=_free_port()) for a in args]
    out = tmp_path / "out"
    assert experiment_main(["robustness", "--offline-only", "--short", "--quiet", "-o", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("experiment: --") and len(err.splitlines()) == 1, err
    assert not out.exists()  # nothing half-written


@pytest.mark.parametrize("args", [["--foxglove", "--foxglove-param", "sched_idle"],
                                  ["--foxglove", "--foxglove-param", ":=false"], ["--foxglove-param", "nice:=0"]])
def test_bad_foxglove_param_is_one_line_exit_2(args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out"
    assert experiment_main(["robustness", "--offline-only", "--short", "--quiet", "-o", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("experiment: --foxglove-param") and len(err.splitlines()) == 1, err
    assert not out.exists()  # nothing half-written


def test_cli_with_scheduler_gives_the_in_process_sweep(scheduler: str, small_sweep: tuple, tmp_path: Path) -> None:
    sc, here, nominal = small_sweep
    out = tmp_path / "dask"
    sets = [x for key, value in SMALL.items() for x in ("--set", f"{key}={json.dumps(value)}")]
    assert experiment_main(["robustness", "--offline-only", "--short", "--quiet", *sets, "--scheduler", scheduler,
                            "-o", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())["scenarios"][0]
    got = {s["label"]: (s["rmse_nm"], s["nominal_rmse_nm"]) for s in data["sweep"]}
    assert got == {s.label: ([float(v) for v in s.rmse_nm], nominal[s.label]) for s in here}
