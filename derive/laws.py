"""The laws as the layers above see them: experiments reach rheology only through derive."""

from beltlab.rheology import LAWS, Law, LawError, ParameterError, Voigt, get_law, make_law, register_law

__all__ = ["LAWS", "Law", "LawError", "ParameterError", "Voigt", "get_law", "make_law", "register_law"]
