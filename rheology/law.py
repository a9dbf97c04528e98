"""The law base class: parameters, internal coordinates and the two energies.

A law is written per element of length ``l`` in terms of its elongation
``delta`` and elongation rate ``delta_dot``.  Parameters are per unit strain
(an element gets stiffness EA/l), so one law serves any mesh.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from types import MappingProxyType, SimpleNamespace
from typing import TYPE_CHECKING, ClassVar

if TYPE_CHECKING:  # sympy is imported where energies are built: a run need not pay for it
    import sympy as sp


class ParameterError(ValueError):
    """A law parameter is missing, unknown or out of range."""

    def __init__(self, law: str, key: str, value: object, allowed: str):
        self.law, self.key, self.value, self.allowed = law, key, value, allowed
        super().__init__(f"law {law!r}: parameter {key} = {value!r}: {allowed}")


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    long_name: str
    positive: bool = True  # True: value > 0; False: value >= 0

    @property
    def allowed(self) -> str:
        return "must be a finite number " + ("> 0" if self.positive else ">= 0")

    def check(self, law: str, value: object) -> float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        ok = ok and math.isfinite(value) and (value > 0 if self.positive else value >= 0)
        if not ok:
            raise ParameterError(law, self.name, value, self.allowed)
        return float(value)


class LawError(ValueError):
    """A law's definition or energies cannot be used: one line naming the law, what is wrong and
    what is expected."""


class LawSymbols(SimpleNamespace):
    """The sympy symbols a law's energies are written in."""


class Law:
    """A viscoelastic belt law given by its potential U and dissipation D.

    Subclasses set ``name``, ``title``, ``parameters`` and, for laws with
    massless internal displacements, ``internal``; and implement
    :meth:`energies`.  An instance holds validated parameter values.
    """

    name: ClassVar[str]
    title: ClassVar[str]
    reference: ClassVar[str] = ""
    parameters: ClassVar[tuple[Parameter, ...]]
    internal: ClassVar[tuple[str, ...]] = ()

    def __init__(self, **values: float):
        names = [p.name for p in self.parameters]
        for key in values:
            if key not in names:
                raise ParameterError(self.name, key, values[key], f"unknown; known: {', '.join(names)}")
        for p in self.parameters:
            if p.name not in values:
                raise ParameterError(self.name, p.name, None, "missing; " + p.allowed)
        checked = {p.name: p.check(self.name, values[p.name]) for p in self.parameters}
        # read-only: a law is a value; a changed parameter is a new law, never a silent edit of a run's
        self.values = MappingProxyType({k: tuple(v) if isinstance(v, list) else v
                                        for k, v in checked.items()})

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and dict(self.values) == dict(other.values)

    def __hash__(self) -> int:
        return hash((type(self), tuple(self.values.items())))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.values.items())
        return f"{type(self).__name__}({args})"

    @classmethod
    def rest_guess(cls, values: dict, l: float, tension: float) -> list[float] | None:
        """A start for the rest-state solve when zero elongations will not do."""
        return None

    @staticmethod
    def energies(s: LawSymbols) -> tuple[sp.Expr, sp.Expr]:
        """Return (U, D) of one element in the symbols ``s``."""
        raise NotImplementedError

    @classmethod
    def symbols(cls) -> LawSymbols:
        import sympy as sp

        s = LawSymbols(
            delta=sp.Symbol("delta", real=True),
            delta_dot=sp.Symbol("delta_dot", real=True),
            l=sp.Symbol("l", positive=True),
        )
        for p in cls.parameters:
            assume = {"positive": True} if p.positive else {"nonnegative": True}
            setattr(s, p.name, sp.Symbol(p.name, **assume))
        s.q = tuple(sp.Symbol(q, real=True) for q in cls.internal)
        s.q_dot = tuple(sp.Symbol(f"{q}_dot", real=True) for q in cls.internal)
        return s

    @classmethod
    def where(cls) -> str:
        """The law as a user finds it: its name, module and class."""
        return f"law {getattr(cls, 'name', cls.__name__)!r} ({cls.__module__}:{cls.__qualname__})"

    @classmethod
    def symbolic_energies(cls) -> tuple[LawSymbols, sp.Expr, sp.Expr]:
        """(symbols, U, D), or a ``LawError`` saying what is wrong with ``energies``."""
        import sympy as sp

        where = cls.where()
        if cls.energies is Law.energies:
            raise LawError(f"{where}: has no energies; define a staticmethod energies(s) that returns (U, D)")
        s = cls.symbols()
        known = [k for k in vars(s) if k not in ("q", "q_dot")] + [q.name for q in (*s.q, *s.q_dot)]
        try:
            out = cls.energies(s)
        except AttributeError as e:
            name = getattr(e, "name", None) or e
            raise LawError(f"{where}: energies(s) uses s.{name}, which the law does not declare; s holds "
                           f"{', '.join(known)} (declare a Parameter, or an internal coordinate)") from None
        except Exception as e:  # noqa: BLE001  (a user's code: whatever it raised, said in one line)
            raise LawError(f"{where}: energies(s) raised {type(e).__name__}: {e}") from None
        if not (isinstance(out, (tuple, list)) and len(out) == 2):
            raise LawError(f"{where}: energies(s) must return (U, D), two sympy expressions; it returned "
                           f"{type(out).__name__} {str(out)[:60]!r}")
        exprs = []
        for label, value in zip("UD", out, strict=True):
            if isinstance(value, str):
                raise LawError(f"{where}: {label} is the text {value[:40]!r}; write it with the symbols of s "
                               "(e.g. s.EA * s.delta**2 / (2 * s.l)), not as a string")
            try:
                expr = sp.sympify(value, strict=True)
            except (sp.SympifyError, TypeError):
                raise LawError(f"{where}: {label} is a {type(value).__name__}, "
                               "not a sympy expression") from None
            if not isinstance(expr, sp.Expr):
                raise LawError(f"{where}: {label} is a {type(expr).__name__}, not a scalar sympy expression")
            exprs.append(expr)
        U, D = exprs
        declared = {v for k, v in vars(s).items() if k not in ("q", "q_dot")} | set(s.q) | set(s.q_dot)
        extra = sorted(str(x) for x in (U.free_symbols | D.free_symbols) - declared)
        if extra:
            raise LawError(f"{where}: the energies hold the free symbol(s) {', '.join(extra)}, which are no "
                           "parameter, coordinate or rate of the law; declare each as a Parameter")
        return s, U, D


def energy_hash(law: type[Law]) -> str:
    """A stable digest of what defines a law: names and energy expressions."""
    import sympy as sp

    s, U, D = law.symbolic_energies()
    text = "|".join(
        [law.name, ",".join(p.name for p in law.parameters), ",".join(law.internal),
         sp.srepr(U), sp.srepr(D)]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]

