"""The controller interface and the controller registry (pure, no rclpy).

A controller core looks like a ros2_control controller: ``reset(measurement)`` when it takes
over, then ``update(t, dt, measurement, reference) -> command`` once per control cycle, with

* ``measurement`` = /jlo/state as ``[theta_m, theta_e, dtheta_m, dtheta_e, tau_m, tau_s]``,
* ``reference``   = /jlo/reference as ``[tau_des Nm, d tau_des/dt Nm/s]``,
* ``command``     = the desired motor velocity [rad/s] for /jlo/command,
* ``t = stamp_ns * 1e-9`` and ``dt`` the control period [s].

A core built on a numba-compiled *law* (``law(t, dt, meas[6], ref[2], params[:], state[:])``,
the signature of :func:`jlo_sim.core.closed_loop.run_closed_loop`) runs unchanged in the fast
offline loop and in the ROS node, so both give the same numbers. A core without a compiled law
(override :meth:`Controller.update` in Python) works too; the offline runner then steps the plant
from Python.

Adding a controller: write one subclass (a frozen ``Params`` dataclass of
:func:`jlo_msgs_py.config.param` fields, ``pack()`` and a law), and register it under the entry
point group ``jlo_controller.controllers`` of your package's ``setup.py``::

    entry_points={"jlo_controller.controllers": ["my_ctrl = my_pkg.my_ctrl:MyController"]}

Then ``ros2 run jlo_controller controller my_ctrl`` runs it as a lifecycle node, the manager can
switch to it, and ``jlo_controller.core.create("my_ctrl")`` builds it offline.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from jlo_msgs_py.config import load, to_dict
from jlo_msgs_py.flat_layout import FlatLayout

from ..errors import UnknownControllerError

ENTRY_POINT_GROUP = "jlo_controller.controllers"

# Layout of the first entries of every built-in controller's state vector.
_S = FlatLayout("S_")
S_LAST_COMMAND = _S.add("S_LAST_COMMAND")  # last command returned [rad/s]
S_NONFINITE_INPUTS = _S.add("S_NONFINITE_INPUTS")  # cycles with a NaN/inf measurement or reference (command 0 then)
S_LIMITED = _S.add("S_LIMITED")  # cycles whose command was clipped to the command limit
N_S_BASE = _S.end()  # a law's own state entries start here (its layout's ``start``)
_S.check(globals())


@dataclasses.dataclass(frozen=True)
class NoParams:
    """A controller without parameters."""


class Controller:
    """Base class of controller cores; see the module docstring."""

    #: registry name (entry point name), also the default ROS node name
    name: ClassVar[str] = ""
    #: frozen dataclass of the controller's parameters (validated on load)
    Params: ClassVar[type] = NoParams
    #: numba-compiled law or None (then override ``update``)
    law: ClassVar[Any] = None
    #: length of the state vector the law keeps between cycles
    n_state: ClassVar[int] = N_S_BASE
    #: checked-in YAML defaults (ROS params file of node ``name``); None = dataclass defaults only
    default_params_file: ClassVar[Path | None] = None
    #: True if the core wants /jlo/reference/horizon: ``set_horizon`` before each ``update``
    uses_horizon: ClassVar[bool] = False

    def __init__(self, params: Any = None) -> None:
        if params is None:
            params = self.Params()
        elif not isinstance(params, self.Params):
            raise TypeError(f"{type(self).__name__} needs {self.Params.__name__}, got {type(params).__name__}")
        self.params = params
        self.params_array = np.ascontiguousarray(self.pack(params), dtype=np.float64)
        self.state = np.zeros(max(1, self.n_state))

    # ---- construction -----------------------------------------------------------------------
    @classmethod
    def load_params(cls, *sources: str | Path | Mapping[str, Any] | None, node_name: str | None = None) -> Any:
        """Defaults, then each source (YAML path, ROS params file or mapping) on top, validated."""
        return load(cls.Params, *sources, node_name=node_name or cls.name)

    @classmethod
    def from_sources(cls, *sources: str | Path | Mapping[str, Any] | None, node_name: str | None = None
                     ) -> Controller:
        return cls(cls.load_params(*sources, node_name=node_name))

    @staticmethod
    def pack(params: Any) -> np.ndarray:
        """Flat float64 parameter vector of the law (override)."""
        return np.zeros(1)

    def params_dict(self) -> dict[str, Any]:
        return to_dict(self.params)

    # ---- the ros2_control-like interface ----------------------------------------------------
    def reset(self, measurement: np.ndarray) -> None:
        """Prepare to take over from ``measurement`` (bumpless start). Default: clear the state."""
        self.state[:] = 0.0

    def update(self, t_s: float, dt_s: float, measurement: np.ndarray, reference: np.ndarray) -> float:
        """The command [rad/s] for one cycle. ``measurement``/``reference`` are float64 arrays."""
        return self.law(t_s, dt_s, measurement, reference, self.params_array, self.state)

    def set_horizon(self, stamp_ns: int, values: np.ndarray | None) -> None:
        """The reference's next cycles, given before ``update`` of the cycle at
        ``stamp_ns`` to a core with ``uses_horizon``; None = no horizon for it. Default: ignored."""

    def counters(self) -> dict[str, int]:
        """Event counters of the core that a user should see (the node publishes them on
        /diagnostics when there are any). Default: none."""
        return {}

    @property
    def compiled(self) -> bool:
        """True when the law can run inside the compiled offline loop."""
        return self.law is not None

    @property
    def last_command(self) -> float:
        return float(self.state[S_LAST_COMMAND])


# ---- registry -------------------------------------------------------------------------------
_registered: dict[str, type[Controller]] = {}


def register(cls: type[Controller] | None = None, *, name: str | None = None) -> Any:
    """Register a controller class in this process (decorator); entry points do it for installs."""
    def deco(c: type[Controller]) -> type[Controller]:
        key = name or c.name
        if not key:
            raise ValueError(f"{c.__name__} has no name to register under")
        _registered[key] = c
        return c

    return deco(cls) if cls is not None else deco


_entry_point_scans: dict[tuple[str, ...], dict[str, metadata.EntryPoint]] = {}


def _entry_points() -> dict[str, metadata.EntryPoint]:
    """The group's entry points, scanned once per ``sys.path``: a scan reads the metadata of every
    installed distribution (~10 ms in the ROS venv), and every controller built (each run of a
    sweep or a tuning search) looks its class up here. A changed ``sys.path`` (a plugin's folder
    added) scans again; a distribution installed into a folder already scanned is seen by the
    next process."""
    key = tuple(sys.path)
    found = _entry_point_scans.get(key)
    if found is None:
        found = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
        _entry_point_scans[key] = found
    return found


def available() -> dict[str, str]:
    """Registered controller names -> 'module:Class' (entry points and in-process registrations)."""
    out = {name: ep.value for name, ep in _entry_points().items()}
    for key, cls in _registered.items():
        out[key] = f"{cls.__module__}:{cls.__qualname__}"
    return dict(sorted(out.items()))


def get(name: str) -> type[Controller]:
    """The controller class registered as ``name``."""
    if name in _registered:
        return _registered[name]
    eps = _entry_points()
    if name not in eps:
        known = ", ".join(available()) or "none"
        raise UnknownControllerError(f"unknown controller '{name}' (registered: {known})")
    try:
        cls = eps[name].load()
    except Exception as exc:  # a broken plugin must not take the stack down with a traceback
        raise UnknownControllerError(f"controller '{name}' ({eps[name].value}) cannot be loaded: {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise UnknownControllerError(f"entry point '{name}' = {eps[name].value} is not a Controller subclass")
    return cls


def create(name: str, *sources: str | Path | Mapping[str, Any] | None) -> Controller:
    """Build the controller ``name`` with its defaults, then ``sources`` (YAML/mappings) on top."""
    cls = get(name)
    return cls.from_sources(*sources)


