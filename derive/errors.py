"""The derivation's error, apart from sympy: the numeric assembly raises it too."""

from beltlab.rheology import LawError


class DerivationError(LawError):
    """A law's energies do not give a well-posed element."""
