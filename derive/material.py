"""Material functions of a law, derived from its element equations.

With the internal equations condensed out, the law's tension per unit strain
in the Laplace domain is E(s)·ε(s), E(s) = l·[K + sC]_ΔΔ - coupling·[K + sC]_qq⁻¹·coupling.
For a nonlinear law the tangents at rest (Δ = 0) are used, about the internal
coordinates' rest values where those are not zero (voigt-sag: the sag q).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from beltlab.derive.symbolic import element_equations
from beltlab.rheology import Law

s_, t_, w_ = sp.symbols("s t omega", positive=True)


@dataclass(frozen=True)
class MaterialFunctions:
    modulus: sp.Expr  # E(s), N per unit strain
    complex_modulus: sp.Expr  # E*(ω) = E(iω)
    operator: tuple[sp.Poly, sp.Poly]  # (P, Q): P(d/dt) T = Q(d/dt) ε
    relaxation: sp.Expr | None  # G(t), t > 0: tension for a unit strain step (η·δ(t) left out)
    creep: sp.Expr | None  # J(t): strain for a unit tension step, when closed form


@functools.cache
def modulus(law: type[Law]) -> sp.Expr:
    eq = element_equations(law)
    s = eq.symbols
    # Tangents at rest; a law whose rest state is not zero (rest_guess) keeps its internal
    # coordinates as symbols, so its moduli are those of the linearisation about them.
    keep = set(eq.coords[1:]) if law.rest_guess.__func__ is not Law.rest_guess.__func__ else set()
    rest = {c: 0 for c in (*eq.coords, *eq.rates) if c not in keep}
    A = (eq.stiffness + s_ * eq.damping).subs(rest)
    E = A[0, 0]
    if A.shape[0] > 1:
        E -= (A[0, 1:] * A[1:, 1:].inv() * A[1:, 0])[0, 0]
    return sp.factor(sp.simplify(E * s.l))


def _inverse_laplace(F: sp.Expr) -> sp.Expr | None:
    """The inverse Laplace transform, or None where sympy finds no closed form."""
    try:
        f = sp.inverse_laplace_transform(sp.apart(sp.together(F), s_), s_, t_)
    except (TypeError, ValueError, NotImplementedError):
        return None
    if f.has(sp.InverseLaplaceTransform):
        return None
    whole = sp.simplify(f)
    if f.has(sp.sin, sp.cos):
        return whole
    # Real exponentials: simplify term by term too (Zener's J(t) as 1/EA - c·exp(-t/τ) rather
    # than one fraction with exp(+t/τ)·exp(-t/τ)), and keep the shorter form.
    terms = sp.Add(*[sp.simplify(a) for a in sp.Add.make_args(sp.expand(f))])
    return min((whole, terms), key=sp.count_ops)


def state_symbols(law: type[Law]) -> list[str]:
    """The names in a law's modulus E(s) besides its parameters: for a nonlinear law, the state
    and geometry it is linearised at (voigt-sag's element length l and sag coordinate q); none
    for a linear law, whose material functions are then its own."""
    known = {str(s_), *(p.name for p in law.parameters)}
    return sorted(str(x) for x in modulus(law).free_symbols if str(x) not in known)


@functools.cache
def material_functions(law: type[Law], creep: bool = True) -> MaterialFunctions:
    E = modulus(law)
    num, den = sp.fraction(sp.together(E))
    P, Q = sp.Poly(den, s_), sp.Poly(num, s_)
    J = None
    # Closed form when E's numerator splits into linear factors in s (real exponentials).
    if creep and all(sp.degree(f, s_) <= 1 for f, _ in sp.factor_list(num, s_)[1]):
        J = _inverse_laplace(1 / (s_ * E))
    return MaterialFunctions(E, sp.simplify(E.subs(s_, sp.I * w_)), (P, Q),
                             _inverse_laplace(E / s_), J)


def operator_text(law: type[Law], latex: bool = False) -> str:
    """The tension–strain ODE P(D)·T = Q(D)·ε with D = d/dt."""
    P, Q = material_functions(law, creep=False).operator
    D, T, eps = sp.symbols("D T varepsilon")
    lhs, rhs = P.as_expr().subs(s_, D) * T, Q.as_expr().subs(s_, D) * eps
    show = sp.latex if latex else sp.sstr
    return f"{show(sp.collect(sp.expand(lhs), T))} = {show(sp.collect(sp.expand(rhs), eps))}"
