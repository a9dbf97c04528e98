"""Text of the derived equations: `beltlab equations` and docs/equations.md."""

from __future__ import annotations

import functools

import sympy as sp

from derive.material import material_functions, operator_text
from derive.paper import TYPOS
from derive.symbolic import element_equations, ring_equations
from rheology import LAWS, Law


def _rename(expr: sp.Expr, eqs, names: dict[int, str]) -> sp.Expr:
    """Rename node i to ``names[i]`` (e.g. 'i-1') in a small ring's equation."""
    sub = {}
    for i, name in names.items():
        sub[eqs.x[i]] = sp.Function(f"x_{{{name}}}")(eqs.t)
        for p, sym in eqs.element_parameters[i].items():
            sub[sym] = sp.Symbol(f"{p}_{{{name}}}")
        sub[sp.Symbol(f"m_{i}", positive=True)] = sp.Symbol(f"m_{{{name}}}")
        for q in eqs.x:
            base, _, idx = q.func.__name__.rpartition("_")
            if base and base not in ("x",) and idx == str(i):
                sub[q] = sp.Function(f"{base}_{{{name}}}")(eqs.t)
        sub[sp.Symbol(f"w_{i}")] = sp.Symbol(f"w_{{{name}}}")
    return expr.subs(sub)


@functools.cache
def node_equations(law: type[Law]) -> dict[str, sp.Expr]:
    """The drive, interior, take-up and carriage rows, each as 'expr = 0'."""
    drive = ring_equations(law, 4)
    interior = ring_equations(law, 4, drive_inertia=False)
    tk = ring_equations(law, 4, drive_inertia=False, takeup=2)
    rows = {
        "drive node 0": (drive, 0, {0: "0", 1: "1", 3: "n-1"}),
        "interior node i": (interior, 1, {0: "i-1", 1: "i", 2: "i+1"}),
        "take-up node t": (tk, 2, {1: "t-1", 2: "t", 3: "t+1"}),
        "take-up carriage y": (tk, 4, {1: "t-1", 2: "t", 3: "t+1"}),
    }
    names = {0: "i-1", 1: "i", 2: "i+1"}
    for q in law.internal:
        k = next(j for j, f in enumerate(interior.x) if f.func.__name__ == f"{q}_1")
        rows[f"internal {q} of element i"] = (interior, k, names)
    return {k: tidy(_rename(e.equations[i], e, names), e) for k, (e, i, names) in rows.items()}


GREEK = ("eta", "tau", "mu", "alpha", "beta", "gamma", "lambda")


def to_latex(expr: sp.Expr) -> str:
    """LaTeX with Δ for the elongation and Greek parameter names as Greek letters."""
    names = {}
    for s in expr.free_symbols:
        base, _, sub = s.name.partition("_")
        if base == "delta":
            names[s] = r"\dot{\Delta}" if sub == "dot" else r"\Delta"
        elif base in GREEK or (base.rstrip("0123456789") in GREEK):
            names[s] = "\\" + base + (f"_{sub}" if sub else "")
    return sp.latex(expr, symbol_names=names)


def tidy(expr: sp.Expr, eqs) -> sp.Expr:
    """Group a node equation by displacements, velocities and accelerations."""
    t = eqs.t
    terms = [f for x in expr.atoms(sp.Function) for f in (x.diff(t, 2), x.diff(t), x)]
    return sp.collect(sp.expand(expr), terms)


def describe(law: type[Law], latex: bool = False) -> str:
    """The element equations of ``law`` as plain text or LaTeX."""
    eq = element_equations(law)
    show = to_latex if latex else sp.sstr
    rows = [
        ("potential U", eq.potential),
        ("dissipation D", eq.dissipation),
        ("element tension T = dU/d(delta) + dD/d(delta_dot)", eq.tension),
        ("tangent stiffness dT/d(delta)", eq.stiffness),
        ("tangent damping dT/d(delta_dot)", eq.damping),
        ("dissipated power", eq.power),
    ]
    rows += [(f"node equation, {k} (= 0)", v) for k, v in node_equations(law).items()]
    m = material_functions(law)
    rows += [("modulus E(s) per unit strain (Laplace)", m.modulus),
             ("complex modulus E*(omega)", m.complex_modulus)]
    rows += [(name, f) for name, f in (("relaxation function G(t), t > 0", m.relaxation),
                                       ("creep function J(t)", m.creep)) if f is not None]
    head = f"{law.title} ({law.name}); parameters: " + ", ".join(
        f"{p.name} [{p.unit}] {p.long_name}" for p in law.parameters)
    body = [f"{name}:\n    {show(expr)}" for name, expr in rows]
    body.insert(len(rows) - 2 - (m.relaxation is not None) - (m.creep is not None),
                f"tension-strain ODE, D = d/dt:\n    {operator_text(law, latex=latex)}")
    return "\n".join([head, *body]) + "\n"


WILSON = r"""
## Wilson-θ, corrected (Bathe's form, as `integrators/wilson.py` implements it)

With $\tau = \theta\Delta t$ and the stage displacement $x_\tau$ the unknown:

$$\ddot x_\tau = \frac{6}{\tau^2}(x_\tau - x_t) - \frac{6}{\tau}\dot x_t - 2\ddot x_t,\qquad
\dot x_\tau = \frac{3}{\tau}(x_\tau - x_t) - 2\dot x_t - \frac{\tau}{2}\ddot x_t$$

$$M\ddot x_\tau + C\dot x_\tau + Kx_\tau = F_t + \theta(F_{t+\Delta t} - F_t)$$

(for nonlinear forces the residual $M\ddot x_\tau - F(t+\tau, x_\tau, \dot x_\tau) = 0$ is solved by
Newton with the effective matrix $K + \frac{3}{\tau}C + \frac{6}{\tau^2}M$), then

$$\ddot x_{t+\Delta t} = \frac{6}{\theta^3\Delta t^2}(x_\tau - x_t) - \frac{6}{\theta^2\Delta t}\dot x_t
+ \left(1 - \frac{3}{\theta}\right)\ddot x_t$$

$$\dot x_{t+\Delta t} = \dot x_t + \frac{\Delta t}{2}(\ddot x_{t+\Delta t} + \ddot x_t),\qquad
x_{t+\Delta t} = x_t + \Delta t\,\dot x_t + \frac{\Delta t^2}{6}(\ddot x_{t+\Delta t} + 2\ddot x_t)$$
"""


def equations_markdown() -> str:
    parts = [
        "# Derived equations\n",
        "Generated by `beltlab derive` from the energies in `rheology/`. Do not edit by hand.\n",
        "Node i sits at s = i·l; element e joins node e to node (e+1) mod n and its elongation is "
        "Δ_e = x_{e+1} − x_e (plus the carriage travel y for the two elements at the take-up). "
        "The generalised force on node i is Q_i = −w_i (running resistance), plus F_d at the "
        "drive node 0. Each row below is the Lagrange equation (paper eq. 2), "
        "d/dt(∂T/∂ẋ) − ∂T/∂x + ∂U/∂x + ∂D/∂ẋ − Q = 0.\n",
    ]
    for law in LAWS.values():
        parts.append(f"\n## {law.title} (`{law.name}`)\n")
        eq = element_equations(law)
        parts.append(f"\n$$U = {to_latex(eq.potential)},\\qquad D = {to_latex(eq.dissipation)}$$\n")
        parts.append(f"\nElement tension (paper eq. 8): $$T = {to_latex(eq.tension)}$$\n")
        for name, expr in node_equations(law).items():
            parts.append(f"\n{name}: $${to_latex(expr)} = 0$$\n")
        m = material_functions(law)
        parts.append(f"\nTension–strain law: $${operator_text(law, latex=True)}$$\n")
        parts.append(f"\nComplex modulus: $$E^*(\\omega) = {to_latex(m.complex_modulus)}$$\n")
        if m.relaxation is not None:
            parts.append(f"\nRelaxation function (t > 0): $$G(t) = {to_latex(m.relaxation)}$$\n")
        if m.creep is not None:
            parts.append(f"\nCreep function: $$J(t) = {to_latex(m.creep)}$$\n")
    parts.append(WILSON)
    parts.append("\n## Typos of the paper corrected here\n\n| where | printed | corrected |\n"
                 "| --- | --- | --- |\n")
    parts += [f"| {w} | {p} | {c} |\n" for w, p, c in TYPOS]
    return "".join(parts)
