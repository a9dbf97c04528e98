"""Time steppers over one small system protocol; each registered by name.

Nothing here knows about belts or conveyors.
"""

from integrators import newmark, scipy_ivp, wilson  # noqa: F401  (they register themselves)
from integrators.base import (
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
from integrators.driver import integrate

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
