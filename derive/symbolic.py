"""Symbolic derivation: element equations of a law, and the Lagrange equations of a ring."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from rheology import Law


@dataclass(frozen=True)
class ElementEquations:
    """What a law implies for one element, all as sympy expressions."""

    symbols: object
    potential: sp.Expr
    dissipation: sp.Expr
    tension: sp.Expr  # generalised force conjugate to the elongation
    stiffness: sp.Expr  # d tension / d delta
    damping: sp.Expr  # d tension / d delta_dot
    power: sp.Expr  # dissipated power, sum of rate * dD/d(rate)
    internal: tuple[sp.Expr, ...]  # residuals dU/dq + dD/dq_dot = 0

    @property
    def linear(self) -> bool:
        s = self.symbols
        return not ({s.delta, s.delta_dot} & (self.stiffness.free_symbols | self.damping.free_symbols))


def element_equations(law: type[Law]) -> ElementEquations:
    s, U, D = law.symbolic_energies()
    tension = sp.diff(U, s.delta) + sp.diff(D, s.delta_dot)
    rates = (s.delta_dot, *s.q_dot)
    return ElementEquations(
        symbols=s,
        potential=U,
        dissipation=D,
        tension=sp.simplify(tension),
        stiffness=sp.simplify(sp.diff(tension, s.delta)),
        damping=sp.simplify(sp.diff(tension, s.delta_dot)),
        power=sp.simplify(sum(r * sp.diff(D, r) for r in rates)),
        internal=tuple(sp.diff(U, q) + sp.diff(D, qd) for q, qd in zip(s.q, s.q_dot, strict=True)),
    )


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
    ½ M_t ẏ² to T and -M_t g y to U, and its equation comes last.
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
    if law.internal:
        raise NotImplementedError("ring_equations: laws with internal coordinates")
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
