"""The assembled ring against the symbolic Lagrange equations, and its matrix structure."""

import numpy as np
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from beltlab.derive.assembly import Ring
from beltlab.derive.symbolic import ring_equations
from beltlab.rheology import Voigt


def make_ring(n, takeup, rng, EA=2e8, eta=1e6):
    return Ring(law=Voigt(EA=EA, eta=eta), element_length=10.0,
                node_mass=rng.uniform(100, 1000, n), pretension=0.0,
                takeup_node=takeup, takeup_mass=500.0 if takeup else 0.0, gravity=9.81)


def test_assembled_force_equals_symbolic_lagrange():
    n, tk = 6, 2
    rng = np.random.default_rng(3)
    ring = make_ring(n, tk, rng)
    eqs = ring_equations(Voigt, n, drive_inertia=False, takeup=tk)
    x, v = rng.normal(size=n + 1) * 1e-3, rng.normal(size=n + 1) * 1e-2
    sub = {sp.Symbol("l", positive=True): 10.0, sp.Symbol("M_t", positive=True): 500.0,
           sp.Symbol("g", positive=True): 9.81, sp.Symbol("F_d"): 0.0}
    sub.update({sp.Symbol(f"w_{i}"): 0.0 for i in range(n)})
    for params in eqs.element_parameters:
        sub.update({params["EA"]: 2e8, params["eta"]: 1e6})
    for xi in eqs.x:
        sub.update({xi.diff(eqs.t, 2): 0.0})
    for i, xi in enumerate(eqs.x):
        sub.update({xi.diff(eqs.t): v[i]})
    for i, xi in enumerate(eqs.x):
        sub.update({xi: x[i]})
    symbolic = np.array([float(e.subs(sub)) for e in eqs.equations])  # = -F when a = 0
    np.testing.assert_allclose(ring.force(0.0, x, v), -symbolic, rtol=1e-10, atol=1e-6)


@given(n=st.sampled_from([4, 6, 10, 16]), seed=st.integers(0, 2**16),
       EA=st.floats(1e6, 1e9), eta=st.floats(0, 1e8))
def test_matrices_symmetric_psd_with_rigid_body_null_space(n, seed, EA, eta):
    ring = make_ring(n, None, np.random.default_rng(seed), EA, eta)
    K, C = (m.toarray() for m in ring.tangents(0.0, np.zeros(n), np.zeros(n)))
    M = ring.mass.toarray()
    for A in (M, K, C):
        np.testing.assert_allclose(A, A.T, atol=1e-9 * np.abs(A).max())
    assert np.linalg.eigvalsh(M).min() > 0
    eig = np.linalg.eigvalsh(K)
    assert eig.min() > -1e-9 * eig.max()
    ones = np.ones(n)
    np.testing.assert_allclose(K @ ones, 0, atol=1e-9 * EA)  # the free ring's rigid-body mode
    assert np.sum(eig < 1e-9 * eig.max()) == 1  # and nothing else


def test_tangents_match_finite_differences():
    rng = np.random.default_rng(5)
    ring = make_ring(8, 3, rng)
    R = rng.uniform(100, 500, 8)
    ring.node_force = lambda t, v: (-R * np.tanh(v / 0.01), -R / 0.01 / np.cosh(v / 0.01) ** 2)
    ring.linear = False
    x, v = rng.normal(size=9) * 1e-3, rng.normal(size=9) * 1e-2
    K, C = ring.tangents(0.0, x, v)
    h = 1e-7
    for j in range(9):
        e = np.zeros(9)
        e[j] = h
        dFdx = (ring.force(0, x + e, v) - ring.force(0, x - e, v)) / (2 * h)
        dFdv = (ring.force(0, x, v + e) - ring.force(0, x, v - e)) / (2 * h)
        np.testing.assert_allclose(-dFdx, K[:, [j]].toarray().ravel(), rtol=1e-5, atol=1e-3)
        np.testing.assert_allclose(-dFdv, C[:, [j]].toarray().ravel(), rtol=1e-5, atol=1e-3)



def test_controller_forces_and_tangents_enter_the_node_block():
    """A controller force on node 2 from node 0's state: F = tanh(x0 - 2·v0); its tangents
    land in the node rows and columns and agree with finite differences."""
    import dataclasses

    import scipy.sparse as sps
    rng = np.random.default_rng(7)
    plain = make_ring(6, 3, rng)
    n = plain.n

    def control(t, x, v):
        u = 1e4 * np.tanh(x[0] - 2 * v[0])
        du = 1e4 * (1 - np.tanh(x[0] - 2 * v[0]) ** 2)
        f = np.zeros(n)
        f[2] = u
        return f, sps.csr_matrix(([-du], ([2], [0])), (n, n)), sps.csr_matrix(([2 * du], ([2], [0])), (n, n))
    ring = dataclasses.replace(plain, controller=control)
    assert plain.linear and not ring.linear
    x, v = rng.normal(size=ring.n_dof) * 1e-2, rng.normal(size=ring.n_dof) * 1e-2
    extra = ring.force(0.0, x, v) - plain.force(0.0, x, v)
    np.testing.assert_allclose(extra, np.eye(ring.n_dof)[2] * 1e4 * np.tanh(x[0] - 2 * v[0]), atol=1e-9)
    K, C = ring.tangents(0.0, x, v)
    h = 1e-7
    for j in range(ring.n_dof):
        e = np.zeros(ring.n_dof)
        e[j] = h
        dFdx = (ring.force(0, x + e, v) - ring.force(0, x - e, v)) / (2 * h)
        dFdv = (ring.force(0, x, v + e) - ring.force(0, x, v - e)) / (2 * h)
        np.testing.assert_allclose(-dFdx, K[:, [j]].toarray().ravel(), rtol=1e-5, atol=1e-3)
        np.testing.assert_allclose(-dFdv, C[:, [j]].toarray().ravel(), rtol=1e-5, atol=1e-3)

def driven(sign, n, seed, law, params):
    """A ring with odd (tanh) resistance whose drive follows sign·(t - sin t)."""
    from beltlab import integrators
    from beltlab.rheology import make_law
    rng = np.random.default_rng(seed)
    R = rng.uniform(10, 100, n)
    ring = Ring(law=make_law(law, params), element_length=10.0, node_mass=rng.uniform(100, 500, n),
                node_force=lambda t, v: (-R * np.tanh(v / 0.05), -R / 0.05 / np.cosh(v / 0.05) ** 2),
                prescribed=np.array([0]),
                motion=lambda t: tuple(sign * np.atleast_1d(f) for f in (t - np.sin(t), 1 - np.cos(t),
                                                                          np.sin(t))))
    stepper = integrators.create("newmark", ring, 0.01)
    out = []
    integrators.integrate(stepper, stepper.init(0.0, np.zeros(ring.n_dof), np.zeros(ring.n_dof)), 100, 10,
                          lambda i, s: out.append((s.x.copy(), ring.tension(s.x, s.v))), False)
    return out


@given(n=st.sampled_from([6, 8, 12]), seed=st.integers(0, 2**16), EA=st.floats(1e7, 1e9),
       eta=st.floats(0, 1e7), law=st.sampled_from(["voigt", "zener", "maxwell"]))
def test_reversing_the_drive_mirrors_the_response(n, seed, EA, eta, law):
    """The equations are odd in (x, v) when resistance is odd and nothing else acts:
    driving the belt backwards gives exactly the negated motion and tension change."""
    params = {"voigt": {"EA": EA, "eta": eta}, "zener": {"EA": EA, "EA1": EA / 2, "eta1": eta + 1e5},
              "maxwell": {"EA": EA, "eta": eta + 1e5}}[law]
    forward, backward = driven(1.0, n, seed, law, params), driven(-1.0, n, seed, law, params)
    for (x1, T1), (x2, T2) in zip(forward, backward, strict=True):
        np.testing.assert_allclose(x2, -x1, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(T2, -T1, rtol=1e-9, atol=1e-6)
