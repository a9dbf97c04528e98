"""Symbolic derivation: element equations of a law, and the Lagrange equations of a ring."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from beltlab.derive.errors import DerivationError
from beltlab.rheology import Law

__all__ = ["DerivationError", "ElementEquations", "RingEquations", "element_equations", "ring_equations"]


def _negative_minor(M: sp.Matrix, at: dict):
    """The first principal minor (1×1, then 2×2) of ``M`` at ``at`` that sympy proves negative,
    under the symbols' assumptions (parameters > 0 or >= 0, l > 0): (its indices, its value), or
    None.  A matrix with one is not positive semi-definite there, whatever the parameters."""
    n = M.shape[0]
    for idx in [(i,) for i in range(n)] + [(i, j) for i in range(n) for j in range(i + 1, n)]:
        minor = sp.simplify(M.extract(list(idx), list(idx)).det().subs(at))
        if minor.is_negative:
            return idx, minor
    return None


@dataclass(frozen=True)
class ElementEquations:
    """What a law implies for one element, all as sympy expressions.

    The element's coordinates are (Δ, q_1..q_m) and its rates (Δ̇, q̇_1..q̇_m).
    ``forces`` is f = ∂U/∂coords + ∂D/∂rates: f[0] is the tension, and the
    internal equations are f[j] = 0 for j >= 1 (no inertia: the q are massless).
    """

    symbols: object
    potential: sp.Expr
    dissipation: sp.Expr
    forces: tuple[sp.Expr, ...]
    stiffness: sp.Matrix  # ∂f/∂coords
    damping: sp.Matrix  # ∂f/∂rates
    power: sp.Expr  # dissipated power, Σ rate·∂D/∂rate

    @property
    def tension(self) -> sp.Expr:
        return self.forces[0]

    @property
    def coords(self) -> tuple:
        return (self.symbols.delta, *self.symbols.q)

    @property
    def rates(self) -> tuple:
        return (self.symbols.delta_dot, *self.symbols.q_dot)

    @property
    def linear(self) -> bool:
        state = set(self.coords) | set(self.rates)
        return not any(state & e.free_symbols for e in (*self.stiffness, *self.damping))


@functools.cache
def element_equations(law: type[Law]) -> ElementEquations:
    s, U, D = law.symbolic_energies()
    coords, rates = (s.delta, *s.q), (s.delta_dot, *s.q_dot)
    if U.free_symbols & set(rates) or D.free_symbols & set(coords):
        wrong = sorted(map(str, (U.free_symbols & set(rates)) | (D.free_symbols & set(coords))))
        raise DerivationError(f"{law.where()}: U must depend on elongations only and D on rates only "
                              f"(it uses {', '.join(wrong)} where it may not)")
    forces = tuple(sp.simplify(sp.diff(U, c) + sp.diff(D, r)) for c, r in zip(coords, rates, strict=True))
    K = sp.Matrix([[sp.simplify(sp.diff(f, c)) for c in coords] for f in forces])
    C = sp.Matrix([[sp.simplify(sp.diff(f, r)) for r in rates] for f in forces])
    if s.q and sp.simplify(C[1:, 1:].det()) == 0:
        raise DerivationError(
            f"{law.where()}: the damping block of the internal coordinates {', '.join(law.internal)} "
            "is singular; every internal coordinate needs its own dashpot (dD/dq_dot)")
    names = [str(c) for c in coords]
    rest = {x: 0 for x in (*coords, *rates)}
    for M, what, energy, of in ((K, "stiffness", "U must be convex at rest", coords),
                                (C, "damping", "D must be non-negative", rates)):
        if (bad := _negative_minor(M, rest)) is not None:
            idx, value = bad
            entry = f"∂²{'U' if M is K else 'D'}/∂{of[idx[0]]}²" if len(idx) == 1 \
                else f"the {what} minor of {', '.join(names[i] for i in idx)}"
            raise DerivationError(f"{law.where()}: {energy}: {entry} = {value} < 0 for every parameter in "
                                  "its range")
    power = sp.simplify(sum(r * sp.diff(D, r) for r in rates))
    return ElementEquations(s, U, D, forces, K, C, power)


@dataclass(frozen=True)
class RingEquations:
    """Lagrange equations (paper eq. 2) of an n-node ring with lumped masses."""

    t: sp.Symbol
    x: tuple  # node displacements x_i(t)
    masses: tuple
    forces: tuple  # generalised forces Q_i
    element_parameters: tuple  # per element: {parameter name: symbol}
    tensions: tuple  # element tensions (eq. 8)
    equations: tuple  # one sp.Expr per node, "lhs - Q_i" (= 0)


def ring_equations(law: type[Law], n: int, drive_inertia: bool = True,
                   takeup: int | None = None) -> RingEquations:
    """Derive the ring's equations from T = ½Σ m_i ẋ_i², U = ΣU_e, D = ΣD_e.

    Element e joins node e to node (e+1) mod n and has its own parameter
    symbols, so the result shows the general (non-uniform) ring.  Node 0 is
    the drive: it carries the pulley inertia J/R² and the drive force F_d.
    With ``takeup = t`` a gravity carriage of mass M_t hangs in the loop at
    node t (2:1 reeving): its travel y lengthens elements t-1 and t, it adds
    ½ M_t ẏ² to T and -M_t g y to U, and its equation follows the nodes'.
    Internal coordinates q_{e,j}(t) of the law come last, massless.
    """
    t = sp.Symbol("t")
    x = tuple(sp.Function(f"x_{i}")(t) for i in range(n))
    xd = tuple(xi.diff(t) for xi in x)
    masses = [sp.Symbol(f"m_{i}", positive=True) for i in range(n)]
    if drive_inertia:
        J, R = sp.symbols("J R", positive=True)
        masses[0] = masses[0] + J / R**2
    w = sp.symbols(f"w_0:{n}")
    forces = [-wi for wi in w]
    forces[0] += sp.Symbol("F_d")
    eq = element_equations(law)
    s = eq.symbols
    T = sum(m * v**2 for m, v in zip(masses, xd, strict=True)) / 2
    U = D = 0
    lengthening = [0] * n
    if takeup is not None:
        y = sp.Function("y")(t)
        Mt, g = sp.symbols("M_t g", positive=True)
        x, xd = (*x, y), (*xd, y.diff(t))
        masses.append(Mt)
        forces.append(0)
        T += Mt * y.diff(t) ** 2 / 2
        U -= Mt * g * y
        lengthening[takeup - 1] = lengthening[takeup] = y
    params, tensions = [], []
    for e in range(n):
        sub = {getattr(s, p.name): sp.Symbol(f"{p.name}_{e}", **getattr(s, p.name).assumptions0)
               for p in law.parameters}
        delta = x[(e + 1) % n] - x[e] + lengthening[e]
        sub_x = {**sub, s.delta: delta, s.delta_dot: delta.diff(t)}
        for q, qd in zip(s.q, s.q_dot, strict=True):
            qe = sp.Function(f"{q.name}_{e}")(t)
            x, xd = (*x, qe), (*xd, qe.diff(t))
            masses.append(0)
            forces.append(0)
            sub_x.update({q: qe, qd: qe.diff(t)})
        U += eq.potential.subs(sub_x)
        D += eq.dissipation.subs(sub_x)
        params.append({p.name: sub[getattr(s, p.name)] for p in law.parameters})
        tensions.append(eq.tension.subs(sub_x))
    equations = []
    for xi, vi, Q in zip(x, xd, forces, strict=True):
        lhs = sp.diff(sp.diff(T, vi), t) - sp.diff(T, xi) + sp.diff(U, xi) + sp.diff(D, vi)
        equations.append(sp.expand(lhs - Q))
    return RingEquations(t, x, tuple(masses), tuple(forces), tuple(params), tuple(tensions),
                         tuple(equations))
