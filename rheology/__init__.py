"""Belt laws written as energies (sympy), with their parameters, and belt data.

Nothing here knows about conveyors or time stepping.
"""

from beltlab.rheology.belts import SteelCordBelt
from beltlab.rheology.law import Law, LawError, LawSymbols, Parameter, ParameterError, energy_hash
from beltlab.rheology.laws import (
    LAWS,
    Burgers,
    Maxwell,
    Nordell4,
    Prony,
    Voigt,
    VoigtSag,
    Zener,
    get_law,
    make_law,
    prony,
    register_law,
)

__all__ = [
    "LAWS",
    "Law",
    "LawError",
    "LawSymbols",
    "Parameter",
    "ParameterError",
    "SteelCordBelt",
    "Burgers",
    "Maxwell",
    "Nordell4",
    "Prony",
    "Voigt",
    "VoigtSag",
    "Zener",
    "make_law",
    "prony",
    "register_law",
    "energy_hash",
    "get_law",
]
