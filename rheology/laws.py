"""The built-in belt laws and the registry of laws by name.

Every law is an element of length l with elongation Δ; internal coordinates
are massless elongations inside it (a dashpot's, say).  Parameters are per
unit strain, so each spring or dashpot of the element is the parameter / l.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from beltlab.rheology.law import Law, Parameter, ParameterError


def _stiffness(name, what="stiffness per unit strain"):
    return Parameter(name, "N", what)


def _dashpot(name, what="viscous coefficient per unit strain"):
    return Parameter(name, "N s", what, positive=False)


def _half_square(coefficient, x, l):
    """The energy (or dissipation) ½ (c/l)·x² of a spring (dashpot) per unit strain c."""
    return coefficient / l * x**2 / 2


class Voigt(Law):
    """Kelvin–Voigt: a spring EA and a dashpot eta in parallel.

    U = ½ (EA/l) Δ²,  D = ½ (eta/l) Δ̇²,  so the tension is EA·Δ/l + eta·Δ̇/l.
    """

    name = "voigt"
    title = "Kelvin–Voigt"
    reference = "Gao Yang (2014), eq. (1) and (8)"
    parameters = (_stiffness("EA", "axial stiffness per unit strain"), _dashpot("eta"))

    @staticmethod
    def energies(s):
        return _half_square(s.EA, s.delta, s.l), _half_square(s.eta, s.delta_dot, s.l)


class Maxwell(Law):
    """Maxwell: a spring EA and a dashpot eta in series; q is the dashpot's elongation.

    It cannot hold a static tension: under constant elongation the tension
    relaxes as EA·exp(-t·EA/eta).
    """

    name = "maxwell"
    title = "Maxwell"
    reference = "e.g. Gao Yang (2014), Fig. 1(b)"
    parameters = (_stiffness("EA"), Parameter("eta", "N s", "viscous coefficient per unit strain"))
    internal = ("q",)

    @staticmethod
    def energies(s):
        (q,), (qd,) = s.q, s.q_dot
        return _half_square(s.EA, s.delta - q, s.l), _half_square(s.eta, qd, s.l)


class Nordell4(Law):
    """Nordell's four-parameter belt: K1 ∥ eta1 ∥ (K2 in series with eta2).

    The toolkit's reading of Nordell & Ciozda (1984), "Transient belt stresses
    during starting and stopping: elastic response simulated by finite
    element methods", Bulk Solids Handling 4(1), as used in BELTFLEX: the
    tensile member K1 with a Kelvin dashpot eta1, in parallel with a Maxwell
    arm K2–eta2 for the rubber's relaxation (q is eta2's elongation).
    T = K1·Δ/l + eta1·Δ̇/l + K2·(Δ - q)/l.  The published sources show this
    arrangement only in part; `burgers` is the other four-parameter reading.
    """

    name = "nordell4"
    title = "Nordell four-parameter"
    reference = "Nordell & Ciozda (1984)"
    parameters = (_stiffness("K1", "tensile-member stiffness per unit strain"), _dashpot("eta1"),
                  _stiffness("K2", "Maxwell-arm stiffness per unit strain"),
                  Parameter("eta2", "N s", "Maxwell-arm viscous coefficient per unit strain"))
    internal = ("q",)

    @staticmethod
    def energies(s):
        (q,), (qd,) = s.q, s.q_dot
        U = _half_square(s.K1, s.delta, s.l) + _half_square(s.K2, s.delta - q, s.l)
        return U, _half_square(s.eta1, s.delta_dot, s.l) + _half_square(s.eta2, qd, s.l)


class Zener(Law):
    """Zener (standard linear solid): an equilibrium spring EA ∥ a Maxwell arm EA1–eta1.

    Equilibrium modulus EA, instantaneous modulus EA + EA1, relaxation time eta1/EA1.
    """

    name = "zener"
    title = "Zener"
    reference = "Zener (1948); the Maxwell form of the standard linear solid"
    parameters = (_stiffness("EA", "equilibrium stiffness per unit strain"),
                  _stiffness("EA1", "Maxwell-arm stiffness per unit strain"),
                  Parameter("eta1", "N s", "Maxwell-arm viscous coefficient per unit strain"))
    internal = ("q",)

    @staticmethod
    def energies(s):
        (q,), (qd,) = s.q, s.q_dot
        U = _half_square(s.EA, s.delta, s.l) + _half_square(s.EA1, s.delta - q, s.l)
        return U, _half_square(s.eta1, qd, s.l)


class Burgers(Law):
    """Burgers: a Maxwell unit EA1–eta1 in series with a Kelvin–Voigt unit EA2 ∥ eta2.

    q1 is the Maxwell dashpot's elongation and q2 the Kelvin–Voigt unit's,
    so the spring EA1 stretches by Δ - q1 - q2.
    """

    name = "burgers"
    title = "Burgers"
    reference = "Burgers (1935); a four-parameter reading of belt rheology"
    parameters = (_stiffness("EA1"), Parameter("eta1", "N s", "Maxwell dashpot per unit strain"),
                  _stiffness("EA2"), Parameter("eta2", "N s", "Kelvin dashpot per unit strain"))
    internal = ("q1", "q2")

    @staticmethod
    def energies(s):
        (q1, q2), (q1d, q2d) = s.q, s.q_dot
        U = _half_square(s.EA1, s.delta - q1 - q2, s.l) + _half_square(s.EA2, q2, s.l)
        return U, _half_square(s.eta1, q1d, s.l) + _half_square(s.eta2, q2d, s.l)


class VoigtSag(Law):
    """Kelvin–Voigt belt that sags between idlers: Ernst's equivalent modulus.

    Between idlers a spacing ``a`` apart, a belt under tension T and line load
    ``w`` sags, so its chord is shorter than the belt by (w·a)²/(24·T²) per
    unit length (the parabolic cable; Ernst 1965, "Der E-Modul von Seilen unter
    Berücksichtigung des Durchhanges", Der Bauingenieur 40(2)).  The internal
    coordinate q is that sag shortening of the element.  With
    U = ½ (EA/l)(Δ + q)² - 2·w·a·√(l·q/24), equilibrium in q gives exactly
    Δ/l = T/EA - (w·a)²/(24·T²): the chord modulus is Ernst's
    EA / (1 + EA·(w·a)²/(12·T³)), positive at every tension, falling at low
    tension.  The sag settles through a small dashpot eta_s (transverse belt
    damping); eta acts on the belt's own stretch, as in `voigt`.  One line load
    and spacing serve the whole loop: give the carry strand's to study the
    loaded side.
    """

    name = "voigt-sag"
    title = "Kelvin–Voigt with sag (Ernst)"
    reference = "Ernst (1965); as used for belt conveyors by e.g. Harrison (1983)"
    parameters = (_stiffness("EA"), _dashpot("eta"),
                  Parameter("w", "N m-1", "line load of belt and bulk between idlers"),
                  Parameter("a", "m", "idler spacing"),
                  Parameter("eta_s", "N s", "sag-settling viscous coefficient per unit strain"))
    internal = ("q",)

    @staticmethod
    def energies(s):
        import sympy as sp

        (q,), (qd,) = s.q, s.q_dot
        U = _half_square(s.EA, s.delta + q, s.l) - 2 * s.w * s.a * sp.sqrt(s.l * q / 24)
        D = _half_square(s.eta, s.delta_dot + qd, s.l) + _half_square(s.eta_s, qd, s.l)
        return U, D

    @classmethod
    def rest_guess(cls, values: dict, l: float, tension: float) -> list[float]:
        q = (values["w"] * values["a"]) ** 2 * l / (24 * tension**2)
        return [tension * l / values["EA"] - q, q]


def prony(arms: int) -> type[Law]:
    """Generalised Maxwell: an equilibrium spring EA_inf and ``arms`` Maxwell arms EA_k–eta_k."""
    if not (isinstance(arms, int) and arms >= 1):
        raise ValueError(f"prony: the number of Maxwell arms must be >= 1, got {arms!r}")

    def energies(s):
        U = _half_square(s.EA_inf, s.delta, s.l)
        D = 0
        for k in range(1, arms + 1):
            q, qd = s.q[k - 1], s.q_dot[k - 1]
            U += _half_square(getattr(s, f"EA_{k}"), s.delta - q, s.l)
            D += _half_square(getattr(s, f"eta_{k}"), qd, s.l)
        return U, D

    params = [_stiffness("EA_inf", "equilibrium stiffness per unit strain")]
    for k in range(1, arms + 1):
        params += [_stiffness(f"EA_{k}", f"arm {k} stiffness per unit strain"),
                   Parameter(f"eta_{k}", "N s", f"arm {k} viscous coefficient per unit strain")]
    return type(f"Prony{arms}", (Law,), {
        "name": "prony" if arms == 2 else f"prony{arms}",
        "title": f"generalised Maxwell ({arms} arms)",
        "reference": "Prony series; e.g. Tschoegl (1989)",
        "parameters": tuple(params),
        "internal": tuple(f"q_{k}" for k in range(1, arms + 1)),
        "energies": staticmethod(energies),
        "__doc__": prony.__doc__.replace("``arms``", str(arms)),
    })


Prony = prony(2)

LAWS: dict[str, type[Law]] = {law.name: law for law in (Voigt, Maxwell, Nordell4, Zener, Burgers, Prony,
                                                         VoigtSag)}


def register_law(law: type[Law]) -> type[Law]:
    """Make a user's law known by name to configs, runs and comparisons (usable as a decorator)."""
    LAWS[law.name] = law
    return law


def get_law(name: str) -> type[Law]:
    """A law class by name: a registered one, ``module:Class`` (an importable module's Law
    subclass), or one another package publishes under the entry-point group ``beltlab.laws``."""
    if name in LAWS:
        return LAWS[name]
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            found = importlib.import_module(module)
        except Exception as e:  # noqa: BLE001  (a user's module: a syntax error, or whatever it raised)
            raise KeyError(f"law {name!r}: module {module!r} cannot be imported ({type(e).__name__}: "
                           f"{e})") from None
        cls = getattr(found, attr, None)
        if cls is None:
            raise KeyError(f"law {name!r}: module {module!r} ({getattr(found, '__file__', '?')}) has no "
                           f"{attr!r}") from None
        if not (isinstance(cls, type) and issubclass(cls, Law)):
            raise KeyError(f"law {name!r}: {attr!r} is not a subclass of beltlab.rheology.Law")
        return cls
    for ep in entry_points(group="beltlab.laws"):
        if ep.name == name:
            return register_law(ep.load())
    raise KeyError(f"unknown law {name!r}; known: {', '.join(sorted(LAWS))}, or module:Class") from None


def make_law(name: str, values: dict) -> Law:
    """A law instance from config values.  ``prony`` takes lists ``EA`` and ``eta``
    (one entry per arm) beside ``EA_inf``; the arm count follows from them."""
    if name != "prony":
        return get_law(name)(**values)
    values = dict(values)
    EA, eta = values.pop("EA", None), values.pop("eta", None)
    if not isinstance(EA, list) or not EA:
        raise ParameterError("prony", "EA", EA, "must be a non-empty list, one stiffness per arm")
    if not isinstance(eta, list) or len(eta) != len(EA):
        raise ParameterError("prony", "eta", eta, f"must be a list as long as EA ({len(EA)} arms)")
    for k, (a, b) in enumerate(zip(EA, eta, strict=True), start=1):
        values[f"EA_{k}"], values[f"eta_{k}"] = a, b
    return (Prony if len(EA) == 2 else prony(len(EA)))(**values)
