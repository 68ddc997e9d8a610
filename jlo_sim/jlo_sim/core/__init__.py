"""Pure plant cores (never import rclpy); see docs/plant_model.md."""

import jlo_model  # noqa: F401  (first: sets numba's cache directory before any @njit(cache=True))
