"""The built-in belt laws and the registry of laws by name."""

from __future__ import annotations

from rheology.law import Law, Parameter


class Voigt(Law):
    """Kelvin–Voigt: a spring EA and a dashpot eta in parallel.

    U = ½ (EA/l) Δ²,  D = ½ (eta/l) Δ̇²,  so the tension is EA·Δ/l + eta·Δ̇/l.
    """

    name = "voigt"
    title = "Kelvin–Voigt"
    reference = "Gao Yang (2014), eq. (1) and (8)"
    parameters = (
        Parameter("EA", "N", "axial stiffness per unit strain"),
        Parameter("eta", "N s", "viscous coefficient per unit strain", positive=False),
    )

    @staticmethod
    def energies(s):
        return s.EA / s.l * s.delta**2 / 2, s.eta / s.l * s.delta_dot**2 / 2


LAWS: dict[str, type[Law]] = {law.name: law for law in (Voigt,)}


def get_law(name: str) -> type[Law]:
    try:
        return LAWS[name]
    except KeyError:
        raise KeyError(f"unknown law {name!r}; known: {', '.join(sorted(LAWS))}") from None
