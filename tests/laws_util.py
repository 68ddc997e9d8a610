"""A controller law the closed-loop tests share (test_core_closed_loop, test_closed_loop_runners).

It is not registered with ``closed_loop.register_compiled_loops``, so every run goes through the
generic loops that take the law as an argument (``_run_one``, ``_run_heel_strikes``, the batch).
numba compiles those once per law and process and cannot cache them on disk; one law for all of
these tests compiles each generic loop once per test run instead of once per test file's law.
"""

from __future__ import annotations

import math

from jlo_sim.core import kernel as K
from numba import njit


@njit(cache=True)
def pi_law(t_s, dt_s, measurement, reference, params, state):  # noqa: ANN001, ANN201
    """A test law with state: PI on the spring torque plus a torque-rate feedforward.

    params = [kp, ki, kff, fault time (a NaN command from then on; <= 0: never)].
    """
    if params[3] > 0.0 and t_s >= params[3]:
        return math.nan
    error = reference[0] - measurement[K.Y_TAU_S]
    state[0] += error * dt_s
    state[1] = t_s
    return params[0] * error + params[1] * state[0] + params[2] * reference[1]
