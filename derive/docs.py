"""Text of the derived equations: `beltlab equations` and docs/equations.md."""

from __future__ import annotations

import functools
import re

import sympy as sp

from beltlab.derive.material import material_functions, s_, state_symbols
from beltlab.derive.paper import TYPOS
from beltlab.derive.symbolic import element_equations, ring_equations
from beltlab.rheology import LAWS, Law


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
            if base and base not in ("x",) and idx == str(i):  # q_1 of element i: q_{1,i}
                head, _, arm = base.partition("_")
                sub[q] = sp.Function(f"{head}_{{{arm + ',' if arm else ''}{name}}}")(eqs.t)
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
        "take-up node k": (tk, 2, {1: "k-1", 2: "k", 3: "k+1"}),
        "take-up carriage y": (tk, 4, {1: "k-1", 2: "k", 3: "k+1"}),
    }
    names = {0: "i-1", 1: "i", 2: "i+1"}
    for q in law.internal:
        k = next(j for j, f in enumerate(interior.x) if f.func.__name__ == f"{q}_1")
        rows[f"internal {q} of element i"] = (interior, k, names)
    out = {}
    for k, (e, i, names) in rows.items():
        expr = _rename(e.equations[i], e, names)
        expr = expr.subs({sym: sp.Symbol(RENAMED[sym.name]) for sym in expr.free_symbols
                          if sym.name in RENAMED})
        out[k] = tidy(expr, e)
    return out


# One symbol per meaning in the docs: the carriage mass is M_c (t is time), the drive's inertia
# I_d (J is the creep function).
RENAMED = {"M_t": "M_c", "J": "I_d"}
GREEK = ("eta", "tau", "mu", "alpha", "beta", "gamma", "lambda", "theta", "omega", "rho", "sigma", "phi",
         "varepsilon")
SUBSCRIPTS = {"inf": r"\infty"}
DDT = sp.Symbol("DDT")  # d/dt in the tension–strain ODE: ∂_t, so that D is only the dissipation


def latex_name(name: str) -> str:
    """A symbol's LaTeX, one pattern for every name: base, then its subscripts joined by commas,
    ``eta1_{i-1}`` → η_{1,i-1}, ``EA_1`` → EA_{1}, ``EA_inf`` → EA_∞, ``q_dot`` → q̇,
    ``delta`` → Δ (the elongation)."""
    elem = None
    if (m := re.fullmatch(r"(.*?)_\{(.+)\}", name)) is not None:
        name, elem = m.groups()
    m = re.fullmatch(r"([A-Za-z]+?)(\d*)(?:_(.+))?", name)
    if m is None:
        return name
    base, digits, rest = m.groups()
    parts = [] if rest is None else rest.split("_")
    dot = "dot" in parts
    subs = [digits] if digits else []
    subs += [SUBSCRIPTS.get(p, p) for p in parts if p != "dot"]
    if elem is not None:
        subs.append(elem)
    text = r"\Delta" if base == "delta" else "\\" + base if base in GREEK else base
    if dot:
        text = rf"\dot{{{text}}}"
    return text + (f"_{{{','.join(subs)}}}" if subs else "")


def to_latex(expr: sp.Expr) -> str:
    """LaTeX with Δ for the elongation, Greek parameter names as Greek letters, subscripts
    alike for every symbol, and ∂_t for d/dt."""
    names = {s: latex_name(s.name) for s in expr.free_symbols if s.name != "DDT"}
    names[DDT] = r"\partial_t"
    return sp.latex(expr, symbol_names=names)


def operator(law: type[Law], latex: bool = False) -> str:
    """The tension–strain ODE P(∂_t)·T = Q(∂_t)·ε."""
    P, Q = material_functions(law, creep=False).operator
    T, eps = sp.symbols("T varepsilon")
    lhs, rhs = P.as_expr().subs(s_, DDT) * T, Q.as_expr().subs(s_, DDT) * eps
    if latex:
        return f"{to_latex(sp.collect(sp.expand(lhs), T))} = {to_latex(sp.collect(sp.expand(rhs), eps))}"
    text = f"{sp.sstr(sp.collect(sp.expand(lhs), T))} = {sp.sstr(sp.collect(sp.expand(rhs), eps))}"
    return text.replace("DDT", "d_dt").replace("varepsilon", "eps")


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
    m, state = material_functions(law), state_symbols(law)
    about = f"; nonlinear: linearised at given {', '.join(state)}" if state else ""
    rows += [(f"modulus E(s) per unit strain (Laplace{about})", m.modulus),
             (f"complex modulus E*(omega) ({about[2:]})" if state else "complex modulus E*(omega)",
              m.complex_modulus)]
    if not state:  # a nonlinear law has no one relaxation or creep function
        rows += [(name, f) for name, f in (("relaxation function G(t), t > 0", m.relaxation),
                                           ("creep function J(t)", m.creep)) if f is not None]
    head = f"{law.title} ({law.name}); parameters: " + ", ".join(
        f"{p.name} [{p.unit}] {p.long_name}" for p in law.parameters)
    body = [f"{name}:\n    {show(expr)}" for name, expr in rows]
    shown = 0 if state else (m.relaxation is not None) + (m.creep is not None)
    body.insert(len(rows) - 2 - shown,
                f"tension-strain ODE, {'∂_t' if latex else 'd_dt'} = d/dt:\n    {operator(law, latex=latex)}")
    return "\n".join([head, *body]) + "\n"


WILSON = r"""
## Wilson-θ, corrected (Bathe's form, as `integrators/wilson.py` implements it)

With $\tau = \theta\Delta t$ and the stage displacement $x_\tau$ the unknown:

$$\ddot x_\tau = \frac{6}{\tau^2}(x_\tau - x_t) - \frac{6}{\tau}\dot x_t - 2\ddot x_t,\qquad
\dot x_\tau = \frac{3}{\tau}(x_\tau - x_t) - 2\dot x_t - \frac{\tau}{2}\ddot x_t$$

$$M\ddot x_\tau + C\dot x_\tau + Kx_\tau = F_t + \theta(F_{t+\Delta t} - F_t)$$

(for nonlinear forces the residual $M\ddot x_\tau - F(t+\tau, x_\tau, \dot x_\tau) = 0$ is solved by
Newton with the effective matrix $K + \frac{3}{\tau}C + \frac{6}{\tau^2}M$).  beltlab takes every
load so, at $t+\tau$: the two forms agree for a load linear in time over the step, and a load with a
kink or a step inside it (a piecewise force-time drive, say) is felt up to $(\theta-1)\Delta t$
early.  Then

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
        "d/dt(∂E_k/∂ẋ) − ∂E_k/∂x + ∂U/∂x + ∂D/∂ẋ − Q = 0.\n",
        "\nSymbols, one meaning each: t time and ∂_t = d/dt; i a node (and the element from node i "
        "to i+1), k the take-up node, n the number of nodes, l the element length; x_i the node "
        "displacements, y the carriage travel, q the internal coordinates of an element (q_{1,i}: "
        "arm 1 of element i), Δ the elongation and ε the strain; E_k the kinetic energy, U the "
        "potential energy, D the dissipation function, T the element tension; m_i the node masses, "
        "I_d/R² the drive's reduced inertia, M_c the carriage mass and g gravity; w_i the running "
        "resistance; G(t) the relaxation and J(t) the creep function. A parameter's number and "
        "the element index are subscripts, in that order: η_{1,i} is η₁ of element i.\n",
    ]
    for law in LAWS.values():
        parts.append(f"\n## {law.title} (`{law.name}`)\n")
        eq = element_equations(law)
        parts.append(f"\n$$U = {to_latex(eq.potential)},\\qquad D = {to_latex(eq.dissipation)}$$\n")
        parts.append(f"\nElement tension (paper eq. 8): $$T = {to_latex(eq.tension)}$$\n")
        for name, expr in node_equations(law).items():
            parts.append(f"\n{name}: $${to_latex(expr)} = 0$$\n")
        m, state = material_functions(law), state_symbols(law)
        parts.append(f"\nTension–strain law: $${operator(law, latex=True)}$$\n")
        about = f" (nonlinear: linearised at given {', '.join(state)})" if state else ""
        parts.append(f"\nComplex modulus{about}: $$E^*(\\omega) = {to_latex(m.complex_modulus)}$$\n")
        if m.relaxation is not None and not state:  # a nonlinear law has no one G(t) or J(t)
            parts.append(f"\nRelaxation function (t > 0): $$G(t) = {to_latex(m.relaxation)}$$\n")
        if m.creep is not None and not state:
            parts.append(f"\nCreep function: $$J(t) = {to_latex(m.creep)}$$\n")
    parts.append(WILSON)
    parts.append("\n## Typos of the paper corrected here\n\n| where | printed | corrected |\n"
                 "| --- | --- | --- |\n")
    parts += [f"| {w} | {p} | {c} |\n" for w, p, c in TYPOS]
    return "".join(parts)
