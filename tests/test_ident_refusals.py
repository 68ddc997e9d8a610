"""``identify`` refuses what it cannot support and then writes nothing: a bag without an
experiment description whose data show no identification set-up (a walking pulse bag), a fit that
ends at its optimizer bound; and the shared atomic-output helper it writes through."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from jlo_ident.core import excitation as ex
from jlo_ident.offline import write_bag
from jlo_msgs_py.atomic import atomic_path, atomic_write_text, staged_files

from jlo_ident import identify_main

WALKING = Path(__file__).resolve().parents[1] / "bags" / "pulses_pd_star" / "bag"  # the Sec. 5.2 pulse run


def _identify(capsys, *args: str) -> tuple[int, str]:
    code = identify_main.main([*args, "-q"])
    return code, capsys.readouterr().err.strip()


@pytest.mark.parametrize("experiment,needs,shows", [
    ("all", "stiffness needs the ankle locked", "the ankle angle spans"),  # what the commands suggest
    ("motor", "the motor disconnected", "the spring torque reaches"),
    ("load", "the motor held still", "the motor position spans"),
])
def test_a_walking_bag_is_refused_and_nothing_is_written(tmp_path, capsys, experiment, needs, shows):
    out = tmp_path / "ident"
    code, err = _identify(capsys, str(WALKING), "--experiment", experiment, "-o", str(out))
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("identify: error:") and "no /jlo/ident/experiment description" in err
    assert needs in err and shows in err
    assert not out.exists()


def test_a_failed_run_leaves_the_previous_results(tmp_path, capsys):
    out = tmp_path / "ident"
    out.mkdir()
    (out / "identified.yaml").write_text("previous\n")
    code, _ = _identify(capsys, str(WALKING), "-o", str(out))
    assert code == 2
    assert [p.name for p in out.iterdir()] == ["identified.yaml"]
    assert (out / "identified.yaml").read_text() == "previous\n"


def test_a_fit_at_its_optimizer_bound_writes_no_parameter_file(tmp_path, capsys):
    """Two constant velocities do not determine the friction map: alpha2 runs to Sec. B.1's bound
    of 100 N s/m (the plant has 14.15) -- an error, not a result."""
    bag = write_bag(tmp_path / "fr", ex.friction_velocities(velocities_rad_s=(5.0, 10.0), max_leg_s=1.0))
    out = tmp_path / "ident"
    code, err = _identify(capsys, str(bag), "-o", str(out), "--no-report")
    assert code == 2 and len(err.splitlines()) == 1
    assert "friction.static_lugre: ended at the optimizer bound of alpha2" in err
    assert not out.exists()


def test_atomic_helpers_leave_the_old_file_or_the_new_one(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["results.json"]
    atomic_write_text(target, "new")
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["results.json"]

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt), staged_files(out) as stage:
        (stage / "a.yaml").write_text("a")
        raise KeyboardInterrupt
    assert not out.exists()  # created by the call, removed again
    with staged_files(out) as stage:
        (stage / "a.yaml").write_text("a")
        (stage / "b.yaml").write_text("b")
        assert not (out / "a.yaml").exists()  # nothing visible before the block ends
    assert sorted(p.name for p in out.iterdir()) == ["a.yaml", "b.yaml"]


def test_an_offline_bag_is_renamed_into_place_when_complete(tmp_path):
    from jlo_ident.bagwrite import write_run_bag
    from jlo_ident.errors import BagError

    with pytest.raises(BagError, match="answered mask"):  # fails halfway through writing
        write_run_bag(tmp_path / "bag", np.zeros((11, 20)), np.zeros(10), 1_000_000, answered=np.ones(3, bool))
    assert list(tmp_path.iterdir()) == []


def test_a_fit_that_fails_its_validation_writes_nothing(tmp_path, capsys):
    """The same friction experiment with three velocities fits; held to an NRMSE bound it cannot
    meet, its cross-validation fails it, and nothing is written."""
    bag = write_bag(tmp_path / "fr", ex.friction_velocities(velocities_rad_s=(1.0, 5.0, 10.0), max_leg_s=1.0))
    out = tmp_path / "ident"
    code, err = _identify(capsys, str(bag), "-o", str(out), "--no-report", "--max-nrmse", "1e-9")
    assert code == 2 and len(err.splitlines()) == 1
    assert "friction.static_lugre: fails its cross-validation: mean validation NRMSE" in err
    assert not out.exists()
    code, err = _identify(capsys, str(bag), "-o", str(out), "--no-report")
    assert code == 0 and (out / "identified.yaml").exists()
