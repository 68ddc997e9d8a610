"""Counter-based noise of the plant kernel (moved out of ``kernel.py``, which re-exports it)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


# ---- counter-based noise: the same (seed, cycle, stream) always gives the same sample -------
# A counter-based generator (no hidden state): the sample of cycle k depends on (seed, k) only,
# so a run restarted at any cycle, or stepped from ROS or offline, sees the same noise.
@njit(cache=True, error_model="numpy")
def _splitmix64(z: np.uint64) -> np.uint64:
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, error_model="numpy")
def _uniform(seed: float, cycle: int, stream: int) -> float:
    """Uniform sample in (0, 1) for (seed, cycle, stream), stream in 0..7."""
    key = _splitmix64(np.uint64(seed))
    z = _splitmix64(key + np.uint64(cycle) * np.uint64(8) + np.uint64(stream))
    return (float(z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True, error_model="numpy")
def gaussian(seed: float, cycle: int, stream: int) -> float:
    """Standard normal sample, Box-Muller on two counter-based uniforms (stream in 0..3)."""
    u1 = _uniform(seed, cycle, 2 * stream)
    u2 = _uniform(seed, cycle, 2 * stream + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
