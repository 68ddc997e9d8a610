"""The controller registry: entry points of group jlo_controller.controllers, and a user's plugin."""

from __future__ import annotations

import importlib
import sys
import textwrap

import numpy as np
import pytest
from jlo_controller.core import ENTRY_POINT_GROUP, FeedbackLinearizing, PDStar, available, create, get, simulate
from jlo_controller.core import base as registry
from jlo_controller.errors import UnknownControllerError
from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError
from jlo_sim.core.plant import Plant

PLUGIN = '''
"""A user's controller: one class, registered by an entry point of its own distribution."""
from dataclasses import dataclass

import numpy as np

from jlo_controller.core import Controller
from jlo_msgs_py.config import param


@dataclass(frozen=True)
class BangParams:
    velocity_rad_s: float = param(20.0, lo=0.0, doc="speed of the bang-bang law")


class Bang(Controller):
    """Pure-Python law (no numba): +-v towards the desired torque."""

    name = "bang"
    Params = BangParams

    def update(self, t_s, dt_s, measurement, reference):
        u = self.params.velocity_rad_s * float(np.sign(reference[0] - measurement[5]))
        self.state[0] = u
        return u
'''


@pytest.fixture
def user_plugin(tmp_path, monkeypatch):
    """A distribution 'jlo-user-plugin' with an entry point, importable from tmp_path."""
    (tmp_path / "user_bang.py").write_text(textwrap.dedent(PLUGIN))
    dist = tmp_path / "jlo_user_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: jlo-user-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nbang = user_bang:Bang\nbroken = user_bang:Nope\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    yield tmp_path
    sys.modules.pop("user_bang", None)


def test_builtin_controllers_are_registered_by_entry_points() -> None:
    names = available()
    assert names["pd_star"] == "jlo_controller.core.pd_star:PDStar"
    assert names["feedback_linearizing"] == "jlo_controller.core.feedback_linearizing:FeedbackLinearizing"
    assert get("pd_star") is PDStar and get("feedback_linearizing") is FeedbackLinearizing
    ctrl = create("pd_star", {"kd": 0.5})
    assert isinstance(ctrl, PDStar) and ctrl.params.kd == 0.5
    with pytest.raises(ParameterError, match="'kp_rad_s_per_nm'"):
        create("pd_star", {"kp_rad_s_per_nm": -1.0})


def test_unknown_controller_lists_the_registered_ones() -> None:
    with pytest.raises(UnknownControllerError, match="unknown controller 'lqr' .*feedback_linearizing.*pd_star"):
        get("lqr")


def test_a_user_controller_plugs_in_without_changes_elsewhere(user_plugin) -> None:
    assert available()["bang"] == "user_bang:Bang"
    cls = get("bang")
    ctrl = create("bang", {"velocity_rad_s": 5.0})
    assert type(ctrl) is cls and not ctrl.compiled
    # The offline runner steps a non-compiled controller from Python.
    run = simulate(Plant(PlantParams()), ctrl, np.tile([1.0, 0.0], (50, 1)))
    assert np.all(run.commands == 5.0)
    with pytest.raises(UnknownControllerError, match="cannot be loaded"):
        get("broken")


def test_in_process_registration() -> None:
    @registry.register(name="pd_star_copy")
    class PDCopy(PDStar):
        pass

    try:
        assert get("pd_star_copy") is PDCopy
        assert "pd_star_copy" in available()
    finally:
        registry._registered.pop("pd_star_copy")
