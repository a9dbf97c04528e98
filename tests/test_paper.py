"""The derived ring equations equal Gao Yang (2014) eq. (6), typos corrected.

Eq. (6) is written out here by hand, in the paper's notation, with its rows
numbered 1..n (paper node p is node p-1 here; element k_p joins nodes p and
p+1, as in eq. (8)).  The typos this test corrects:

1. eq. (4) prints (m_1 + J_1/R_1²)·ẍ_i and (c_n + c_1)·ẋ_i in the drive row;
   the row is for node 1: ẍ_1 and ẋ_1 (eq. (6) row 1 has them right).
2. eq. (5) prints (c_{j-1} + c_j)·ẋ_i; it is ẋ_j.
3. eq. (4)/(6) write the drive forces F_d1 + F_d2 of a two-pulley head; one
   drive node carries their sum F_d.
4. the paper writes c and k per element; the laws here are per unit strain,
   so k_p = EA_p/l and c_p = eta_p/l.
"""

import sympy as sp

from beltlab.derive.symbolic import ring_equations
from beltlab.rheology import Voigt

N = 6


def paper_eq6(eqs):
    """Eq. (6) as printed, rows p = 1..n, after the corrections above."""
    t, x = eqs.t, eqs.x
    l = sp.Symbol("l", positive=True)
    k = [eqs.element_parameters[e]["EA"] / l for e in range(N)]
    c = [eqs.element_parameters[e]["eta"] / l for e in range(N)]
    m = [sp.Symbol(f"m_{i}", positive=True) for i in range(N)]
    J, R = sp.symbols("J R", positive=True)
    Fd = sp.Symbol("F_d")
    w = sp.symbols(f"w_0:{N}")
    d, dd = (lambda i: x[i].diff(t)), (lambda i: x[i].diff(t, 2))
    rows = []
    for p in range(1, N + 1):
        i = p - 1  # this node
        prev, nxt = (i - 1) % N, (i + 1) % N  # p = 1 uses x_n, p = n uses x_1: eq. (9) ring closure
        mass = m[i] + (J / R**2 if p == 1 else 0)
        lhs = (mass * dd(i) - k[prev] * x[prev] + (k[prev] + k[i]) * x[i] - k[i] * x[nxt]
               - c[prev] * d(prev) + (c[prev] + c[i]) * d(i) - c[i] * d(nxt))
        rhs = (Fd if p == 1 else 0) - w[i]
        rows.append(lhs - rhs)
    return rows


def test_derived_ring_equals_corrected_eq6():
    eqs = ring_equations(Voigt, N, drive_inertia=True)
    for derived, printed in zip(eqs.equations, paper_eq6(eqs), strict=True):
        assert sp.simplify(derived - printed) == 0


def test_tension_is_eq8():
    eqs = ring_equations(Voigt, N)
    l = sp.Symbol("l", positive=True)
    t, x = eqs.t, eqs.x
    for e in range(N):
        k = eqs.element_parameters[e]["EA"] / l
        c = eqs.element_parameters[e]["eta"] / l
        nxt = (e + 1) % N
        eq8 = k * (x[nxt] - x[e]) + c * (x[nxt].diff(t) - x[e].diff(t))
        assert sp.simplify(eqs.tensions[e] - eq8) == 0


def test_takeup_carriage_equation():
    """M_t ÿ = M_t g - (T_{t-1} + T_t): the corrected eq. (9) with 2:1 reeving."""
    eqs = ring_equations(Voigt, N, drive_inertia=False, takeup=2)
    t, y = eqs.t, eqs.x[-1]
    Mt, g = sp.symbols("M_t g", positive=True)
    expected = Mt * y.diff(t, 2) - Mt * g + eqs.tensions[1] + eqs.tensions[2]
    assert sp.simplify(eqs.equations[-1] - expected) == 0
