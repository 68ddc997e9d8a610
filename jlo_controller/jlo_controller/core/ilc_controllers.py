"""PD* and FL+FF with iterative learning: ``pd_star_ilc`` and ``fl_ilc``.

Both wrap an existing feedback law -- PD* (Eq. 5.12, :mod:`.pd_star`) or feedback linearization
with feedforward (Eqs. 5.3-5.11, :mod:`.feedback_linearizing`) -- in the one learning layer of
:mod:`.ilc`: per cycle ``ilc_reference`` (pulse detection from the received reference, the
learned correction added to the reference), the unchanged feedback law on that reference, then
``ilc_record`` (the error of this cycle, the learning update once per trial). The parameters are
the feedback controller's own (same names, same defaults) plus the group ``ilc.*``; the state
vector is the feedback law's followed by the learning layer's, so ``reset`` -- which the node
calls when it takes over -- forgets what was learned. Both are compiled laws: the offline loop
and the lifecycle node run the same code and agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from jlo_msgs_py.flat_layout import LayoutError
from numba import njit

from .feedback_linearizing import N_F as FL_N_P
from .feedback_linearizing import N_S as FL_N_S
from .feedback_linearizing import FeedbackLinearizing, FeedbackLinearizingParams, feedback_linearizing_law
from .ilc import (
    I_LAST_TRIAL_RMSE,
    I_MAX_CORRECTION,
    I_PULSES,
    I_UPDATES,
    ILCParams,
    correction,
    ilc_record,
    ilc_reference,
    pack_ilc,
    state_size,
)
from .pd_star import N_P as PD_N_P
from .pd_star import PDStar, PDStarParams, pd_star_law

# The learning layer's state starts after the longer of the two feedback laws' own states (their
# layouts' ends), so a law that grows its state moves the learning layer instead of sharing slots.
S_ILC = max(PDStar.n_state, FL_N_S)


@dataclass(frozen=True)
class PDStarILCParams(PDStarParams):
    """PD*'s parameters (Eq. 5.12) plus the learning layer's (``ilc.*``)."""

    # chosen on the training scenario 'tuning' (experiments/tuning.py), not on the scored pulse run
    ilc: ILCParams = field(default_factory=lambda: ILCParams(learning_gain=0.3, lead_s=0.02,
                                                             window_after_start_fraction=0.4))


@dataclass(frozen=True)
class FLILCParams(FeedbackLinearizingParams):
    """FL+FF's parameters (Eqs. 5.3-5.11, ``model.*`` included) plus the learning layer's (``ilc.*``)."""

    ilc: ILCParams = field(default_factory=ILCParams)


# The laws pass the layer's offset into the parameters as an int64, not as their module constant:
# numba compiles a function once per argument type and a constant is a literal type of its own, so
# the two laws would compile ilc_reference, ilc_record and _learn once each.
@njit(cache=True)
def pd_star_ilc_law(t: float, dt: float, meas: np.ndarray, ref: np.ndarray, params: np.ndarray,
                    state: np.ndarray) -> float:
    po = int(np.int64(PD_N_P))
    r = ilc_reference(dt, ref, params, po, state, S_ILC)
    u = pd_star_law(t, dt, meas, r, params, state)
    ilc_record(dt, meas, ref, params, po, state, S_ILC)
    return u


@njit(cache=True)
def fl_ilc_law(t: float, dt: float, meas: np.ndarray, ref: np.ndarray, params: np.ndarray,
               state: np.ndarray) -> float:
    po = int(np.int64(FL_N_P))
    r = ilc_reference(dt, ref, params, po, state, S_ILC)
    u = feedback_linearizing_law(t, dt, meas, r, params, state)
    ilc_record(dt, meas, ref, params, po, state, S_ILC)
    return u


class _Learning:
    """What both learning controllers add: a state vector sized for the trial buffers, read-outs."""

    params: Any
    params_array: np.ndarray
    state: np.ndarray
    n_state: int  # the feedback law's (the class after _Learning in the MRO)
    _po: int = 0

    def _size_state(self) -> None:
        own = self.n_state
        if own > S_ILC:
            raise LayoutError(f"{type(self).__name__}: the feedback law keeps {own} state entries, "
                              f"the learning layer's start at {S_ILC}")
        self.state = np.zeros(S_ILC + state_size(self.params.ilc.max_trial_s))

    def correction(self) -> np.ndarray:
        """The learned correction [Nm] per cycle since the pulse start (empty before the first update)."""
        return correction(self.params_array, self.state, self._po, S_ILC)

    @property
    def updates(self) -> int:
        """Learning updates since the last reset (takeover)."""
        return int(self.state[S_ILC + I_UPDATES])

    @property
    def pulses_detected(self) -> int:
        return int(self.state[S_ILC + I_PULSES])

    @property
    def max_correction_nm(self) -> float:
        return float(self.state[S_ILC + I_MAX_CORRECTION])

    @property
    def last_trial_rmse_nm(self) -> float:
        return float(self.state[S_ILC + I_LAST_TRIAL_RMSE])


class PDStarILC(_Learning, PDStar):
    """PD* (Eq. 5.12) + iterative learning (:mod:`.ilc`), the JLO's real controller structure ([11], [13])."""

    name = "pd_star_ilc"
    Params = PDStarILCParams
    law = staticmethod(pd_star_ilc_law)
    _po = PD_N_P

    def __init__(self, params: Any = None) -> None:
        super().__init__(params)
        self._size_state()

    @staticmethod
    def pack(params: PDStarParams) -> np.ndarray:
        assert isinstance(params, PDStarILCParams)
        return np.concatenate([PDStar.pack(params), pack_ilc(params.ilc)])


class FLILC(_Learning, FeedbackLinearizing):
    """FL+FF (Eqs. 5.3-5.11) + the same iterative learning layer (:mod:`.ilc`)."""

    name = "fl_ilc"
    Params = FLILCParams
    law = staticmethod(fl_ilc_law)
    _po = FL_N_P

    def __init__(self, params: Any = None) -> None:
        super().__init__(params)
        self._size_state()

    @staticmethod
    def pack(params: FeedbackLinearizingParams) -> np.ndarray:
        assert isinstance(params, FLILCParams)
        return np.concatenate([FeedbackLinearizing.pack(params), pack_ilc(params.ilc)])
