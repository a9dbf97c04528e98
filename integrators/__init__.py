"""Time steppers over one small system protocol; each registered by name.

Nothing here knows about belts or conveyors.
"""

from integrators import wilson  # noqa: F401  (registers "wilson")
from integrators.base import (
    REGISTRY,
    Integrator,
    IntegratorError,
    OptionError,
    State,
    System,
    create,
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
    "integrate",
    "register",
]
