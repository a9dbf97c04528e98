"""Time steppers over one small system protocol; each registered by name.

Nothing here knows what a system models: its parts (masses, element kernels, node terms,
prescribed DOFs) come from the caller.
"""

# (numba_cache clears a stale cache of the loops on import, before any loop is called; the
# methods register themselves)
from beltlab.integrators import newmark, numba_cache, scipy_ivp, wilson  # noqa: F401
from beltlab.integrators.base import (
    REGISTRY,
    Integrator,
    IntegratorError,
    OptionError,
    State,
    System,
    create,
    equilibrium,
    get,
    register,
)
from beltlab.integrators.driver import integrate

__all__ = [
    "REGISTRY",
    "Integrator",
    "IntegratorError",
    "OptionError",
    "State",
    "System",
    "create",
    "get",
    "equilibrium",
    "integrate",
    "register",
]
