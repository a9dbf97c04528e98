"""Belt laws written as energies (sympy), with their parameters, and belt data.

Nothing here knows about conveyors or time stepping.
"""

from rheology.belts import SteelCordBelt
from rheology.law import Law, LawSymbols, Parameter, ParameterError, energy_hash
from rheology.laws import LAWS, Voigt, get_law

__all__ = [
    "LAWS",
    "Law",
    "LawSymbols",
    "Parameter",
    "ParameterError",
    "SteelCordBelt",
    "Voigt",
    "energy_hash",
    "get_law",
]
