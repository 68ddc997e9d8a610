"""The JLO's model equations and nominal parameters, shared by the simulator, the controllers and the
identification (never imports rclpy; a hardware install needs this package, not ``jlo_sim``).

``params`` holds the typed, validated parameters with the thesis's defaults (the nominal model),
``models`` the scalar equations (moment arm Eq. 5.5, spring Eqs. 4.1-4.4, friction Eq. B.3),
``gait`` the ankle-angle profiles (Winter's normative gait, CSV profiles), ``borrow`` the compiled
loops' borrowed array views. Numba's cache directory is set here first (``_numba_cache``): every
compiled core imports this package before its ``@njit(cache=True)`` functions are defined.
"""

from . import _numba_cache  # noqa: F401  (first: sets numba's cache directory before any @njit(cache=True))
