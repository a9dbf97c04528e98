"""The laws as the layers above see them: experiments reach rheology only through derive."""

from beltlab.rheology import LAWS, Law, ParameterError, Voigt, get_law, make_law, register_law

__all__ = ["LAWS", "Law", "ParameterError", "Voigt", "get_law", "make_law", "register_law"]
