"""The proofs with which the compiled loop stops Newton without the last solve, against dense
linear algebra and the tanh itself; and the reference's stopping rule they reproduce."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sps

from beltlab.integrators import banded
from beltlab.integrators.newton import Newton
from beltlab.integrators.passes import correct_bounded
from beltlab.integrators.terms import SATURATED, inverse_bound, kept_bound


def chain(n, rng, takeup=False):
    """An effective matrix of a belt's chain (mass + stiffness + damping, couplings negative);
    with ``takeup`` a carriage coupled to both sides of a pulley with opposite signs, as the
    gravity take-up does, so that it is no longer an M-matrix."""
    k = rng.uniform(1e8, 1e9, n)
    A = sps.diags(rng.uniform(1e6, 1e8, n)).tolil()
    for e in range(n - 1):
        A[e, e] += k[e]
        A[e + 1, e + 1] += k[e]
        A[e, e + 1] -= k[e]
        A[e + 1, e] -= k[e]
    if takeup:  # the last DOF: a carriage on rows n//2 - 1 and n//2 + 1
        c, i, j = 5e8, n // 2 - 1, n // 2 + 1
        for p, s in ((i, -1.0), (j, 1.0)):
            A[p, n - 1] += s * c
            A[n - 1, p] += s * c
        A[n - 1, n - 1] += 2 * c
    return A.tocsr()


def band(A):
    order, lo, hi = banded.ordering(abs(A) + sps.identity(A.shape[0]))
    P = A[order][:, order]
    ab = banded.to_band(P, lo, hi)
    lu = ab.copy()
    assert banded.factorise(lu, lo, hi) < 0
    return P.toarray(), ab, lu, lo, hi


def inf_norm_of_inverse(T):
    return np.max(np.sum(np.abs(np.linalg.inv(T)), axis=1))


@pytest.mark.parametrize("takeup", [False, True])
def test_the_inverse_bound_holds_and_is_exact_for_a_chain(takeup):
    rng = np.random.default_rng(3)
    T, ab, lu, lo, hi = band(chain(60, rng, takeup))
    nu, exact = inverse_bound(lu, ab, np.zeros(len(T)), lo, hi), inf_norm_of_inverse(T)
    assert nu >= exact * (1 - 1e-12)
    if not takeup:  # an M-matrix: ⟨A⟩ = A, the bound is the norm
        assert nu == pytest.approx(exact, rel=1e-10)
    else:
        assert nu < 100 * exact


def test_the_kept_bound_covers_a_resistance_tangent_and_a_drive_column():
    rng = np.random.default_rng(4)
    T, ab, lu0, lo, hi = band(chain(50, rng))
    nu0 = inverse_bound(lu0, ab, np.zeros(len(T)), lo, hi)
    for scale in (1e5, 1e9):  # the Neumann series, then the tangent's own bound
        slope = rng.uniform(0, scale, len(T))
        col, src = np.zeros(len(T)), 7
        col[[3, 20]] = rng.uniform(-1e8, 1e8, 2)
        lu = ab.copy()
        assert banded.factorise_shifted(lu, ab, slope, lo, hi) < 0
        z = col.copy()
        banded.solve(lu, lo, hi, z)
        B = T + np.diag(slope)
        Tk = B + np.outer(col, np.eye(len(T))[src])
        for rank1, M in ((False, B), (True, Tk)):
            nu = kept_bound(nu0, lu, ab, slope, lo, hi, z, src, rank1)
            assert nu >= inf_norm_of_inverse(M) * (1 - 1e-12)


def test_the_next_residual_bound_covers_the_tanh():
    """After a correction b solved with the tangent kslope, the residual of r·tanh(v/v_eps) is
    kslope·b - (F(v + cv·b) - F(v)) on each row: the bound covers it, saturated rows included.
    With kslope = slope it bounds the error of the first-order resistance F(v) + slope·b, with
    which the element loop proves the stop of a law whose tangents change."""
    rng = np.random.default_rng(5)
    n, lo, cv, v_eps = 4000, 2, 2000.0, 0.01
    w = np.r_[np.zeros(lo), rng.normal(0, 0.05, n)]
    w[lo:lo + 100] = rng.choice([-1, 1], 100) * SATURATED * v_eps * rng.uniform(1.0, 2.0, 100)
    r = rng.uniform(-10, 50, n)  # a time-varying r(t) may go negative: |r| bounds it
    r[::7] = 0.0
    b = rng.normal(0, 1e-6, n)
    u0 = w[lo:] / v_eps

    def F(u):
        return r * np.where(np.abs(u) < SATURATED, np.tanh(u), np.sign(u))
    slope = np.where(np.abs(u0) < SATURATED, cv * r / v_eps / np.cosh(u0) ** 2, 0.0)
    for kslope in (slope, slope * rng.uniform(0, 2, n)):
        actual = np.abs(kslope * b - (F(u0 + cv * b / v_eps) - F(u0)))
        d = np.ones(n)
        size, scale, bound = correct_bounded(n, d, b, slope, kslope, r, v_eps, cv)
        assert np.array_equal(d, 1.0 + b) and size == np.max(np.abs(b)) and scale == np.max(np.abs(d))
        assert np.max(actual) <= bound * (1 + 1e-9)
        assert bound < 10 * np.max(actual) + 1e-300  # a bound, not a wild one


def test_a_stop_proved_within_a_margin_is_the_bound_of_the_widened_residual():
    """``condense.within_proved``: the correction of a residual within rem of -b on the node
    rows is within tol by nu·max(|b_N| + rem, |b_I|), or, where nu is not finite, by
    ``cproved`` of that widened residual; never while the constants are unknown, nor for a NaN."""
    from beltlab.integrators.condense import cproved, within_proved

    rng = np.random.default_rng(12)
    nn, nb = 50, 80
    cb = np.array([1.0, 2e-9, 3.0, 1e-9, 0.5, 1.2])
    for rem, tol in itertools.product((0.0, 1e-4, 1e-2), (1e-12, 1e-11, 1e-10)):
        b = rng.normal(0, 1e-3, nb)
        big = max(np.max(np.abs(b[:nn])) + rem, np.max(np.abs(b[nn:])))
        assert within_proved(b, nb, nn, rem, 5e-9, cb, tol) == (5e-9 * big <= tol)
        widened = np.r_[np.full(nn, np.max(np.abs(b[:nn])) + rem), b[nn:]]
        assert within_proved(b, nb, nn, rem, np.inf, cb, tol) == cproved(widened, nb, nn, cb, tol)
        assert not within_proved(b, nb, nn, rem, np.inf, np.zeros(6), tol)
    b[3] = np.nan
    assert not within_proved(b, nb, nn, 0.0, 5e-9, cb, 1.0)
    assert not within_proved(b, nb, nn, 0.0, np.inf, cb, 1.0)


@pytest.mark.parametrize("name", ["voigt-sag", "user"])
def test_a_nonlinear_law_takes_the_references_newton_iterations_step_by_step(name):
    """The element loop of a law whose tangents change proves its stop from the residual with
    the resistance to first order: every step takes the reference's number of Newton
    iterations, and the states agree."""
    from test_compiled_laws import law, ring

    from beltlab import integrators

    r = ring(law(name), driven=True)
    st = integrators.create("wilson", r, 1e-3)
    loop = integrators.driver.compiled_loop(st)
    ref = fast = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
    counts = []
    for _ in range(120):
        ref, fast = st.step(ref), loop.advance(fast, 1)
        counts.append((ref.iterations, fast.iterations))
    assert all(p == q for p, q in counts), counts
    assert {p for p, _ in counts} >= {1}  # (the resistance's stage takes a correction)
    assert np.max(np.abs(fast.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x))


def test_the_element_loops_stop_after_a_correction_is_the_bound_of_its_nodes_rows():
    """The element loop's stop after its first correction: ``passes.correct_rows`` is
    ``correct`` over every row with ``correct_bounded``'s bound over the node rows alone, and
    ``condense.bound_proved`` is nu·g <= tol for a finite nu, else ``cproved`` of a residual of
    max g on the nodes and 0 on the condensed rows (False while its constants are unknown)."""
    from beltlab.integrators.condense import bound_proved, cproved
    from beltlab.integrators.passes import correct, correct_rows

    rng = np.random.default_rng(9)
    nb, nn = 400, 100
    d, b = rng.normal(0, 1, nb), rng.normal(0, 1e-4, nb)
    slope, kslope, r = rng.uniform(0, 1e6, nb), rng.uniform(0, 1e6, nb), rng.uniform(0, 300, nb)
    d1, d2 = d.copy(), d.copy()
    got = correct_rows(nb, nn, d1, b, slope, kslope, r, 0.01, 700.0)
    size, scale = correct(nb, d2, b)
    bound = correct_bounded(nn, d.copy(), b, slope, kslope, r, 0.01, 700.0)[2]
    assert got == (size, scale, bound) and np.array_equal(d1, d2)
    b[nb - 1] = np.nan  # a NaN on a condensed row
    assert all(np.isnan(correct_rows(nb, nn, d.copy(), b, slope, kslope, r, 0.01, 700.0)))
    cb = np.array([1.0, 2e-9, 3.0, 1e-9, 0.5, 1.2])
    for g, tol in ((1e-3, 1e-12), (1e-3, 1e-11), (np.nan, 1.0)):
        assert bound_proved(g, 5e-9, cb, tol) == (5e-9 * g <= tol)
        residual = np.r_[np.full(nn, g), np.zeros(nb - nn)]
        assert bound_proved(g, np.inf, cb, tol) == cproved(residual, nb, nn, cb, tol)
        assert not bound_proved(g, np.inf, np.zeros(6), tol)


@pytest.mark.parametrize("at", [0, 5, 11])
def test_the_largest_magnitudes_see_a_nan_wherever_it_is(at):
    """The passes' maxima (bit patterns, and the bounded correction's float max) give NaN for
    a NaN in b at any place, so the loop's finiteness test after a correction sees it."""
    from beltlab.integrators.passes import correct

    n = 12
    b, d = np.linspace(-1, 1, n), np.ones(n)
    b[at] = np.nan
    assert np.isnan(correct(n, d.copy(), b)[0])
    z = np.zeros(n)
    assert all(np.isnan(correct_bounded(n, d.copy(), b, z, z, z, 0.01, 100.0)))


def test_the_magnitudes_bits_read_back_as_the_doubles():
    """passes._as_float, by arithmetic: the largest magnitude read back from its bits is the
    double it was, subnormal, normal, the largest and inf."""
    from beltlab.integrators.passes import largest_abs

    tiny = np.nextafter(0.0, 1.0)
    values = np.array([0.0, tiny, 3 * tiny, 2.2250738585072014e-308, 2.225073858507201e-308, 1e-300, 0.1,
                       1.0, 1.5, 3.0, 1e300, np.finfo(float).max, np.inf])
    for v in values:
        for sign in (1.0, -1.0):
            got = largest_abs(np.array([0.0, sign * v, 0.5 * v]))
            assert got == v and (got != 0.0 or np.signbit(got) == np.signbit(0.0)), v
    assert np.isnan(largest_abs(np.array([1.0, np.nan]))) and largest_abs(np.zeros(0)) == 0.0


def test_newton_stops_before_a_correction_within_the_tolerance_and_refreshes_old_factors():
    """y³ + y = 10: the returned iterate's own correction is within tol (it is not applied),
    and the factors are made again once they are ``KEEP`` steps old."""
    made = []

    def residual(y):
        return np.array([y[0] ** 3 + y[0] - 10])

    def jacobian(y):
        made.append(1)
        return sps.csc_matrix([[3 * y[0] ** 2 + 1]])
    nt = Newton(1e-6, 0.0, 50)
    y, it = nt.solve(residual, jacobian, np.array([2.1]), np.arange(1), np.zeros(1), False)
    step = -residual(y)[0] / (3 * 2.0 ** 2 + 1)
    assert abs(step) <= 1e-6 * abs(y[0]) and it >= 1
    assert abs(y[0] - 2.0) > 1e-15  # stopped before that correction
    for _ in range(Newton.KEEP):
        nt.solve(residual, jacobian, np.array([2.0001]), np.arange(1), np.zeros(1), False)
    assert len(made) == 2  # once at the start, once KEEP steps later


def _dense_bound(f, cv, ca, free, columns=None):
    """max(⟨A⟩⁻¹·1) of the whole stage tangent, dense, if ⟨A⟩ is an M-matrix (a Z-matrix with a
    nonnegative inverse), its row sums over ``columns`` (free DOFs) only if given; inf if not."""
    args = (*np.zeros(2 * f.size), f.length, *f.params)
    block = np.reshape(f.kernels[1](*args), (f.size, f.size)) + cv * np.reshape(f.kernels[2](*args),
                                                                              (f.size, f.size))
    E = sps.csr_matrix(f.E).toarray()
    A = E.T @ np.kron(np.eye(E.shape[0] // f.size), block) @ E + ca * np.diag(f.mass)
    A = A[np.ix_(free, free)]
    cmp = -np.abs(A) + 2 * np.diag(np.abs(np.diag(A)))
    inv = np.linalg.inv(cmp)
    if columns is not None:
        where = {d: i for i, d in enumerate(free)}
        ok = np.all(inv >= -1e-12 * np.abs(inv).max())
        inv = inv[:, [where[d] for d in columns]]
        assert np.all(np.abs(np.linalg.inv(A))[:, [where[d] for d in columns]].sum(axis=1)
                      <= inv.sum(axis=1) * (1 + 1e-9)) or not ok  # Ostrowski: |A⁻¹| <= ⟨A⟩⁻¹
        return np.max(inv.sum(axis=1)) if ok else np.inf
    return np.max(inv.sum(axis=1)) if np.all(inv >= -1e-12 * np.abs(inv).max()) else np.inf


@pytest.mark.parametrize("law", ["maxwell", "burgers", "prony"])
@pytest.mark.parametrize("takeup", [None, 7])
@pytest.mark.parametrize("condense", [True, False])
def test_the_constant_tangents_bound_is_the_dense_comparison_matrix_s(law, takeup, condense):
    """layout.constant_bound works by blocks (the condensed DOFs eliminated first) in band order;
    the dense ⟨A⟩ over every free DOF gives the same bounds, over every column and over the
    nodes' columns alone (the second bounds |A⁻¹| there too, and is the smaller: for prony,
    condensed, by more than 5×), and the same verdict."""
    from beltlab.derive.assembly import Ring
    from beltlab.integrators import create, layout
    from beltlab.integrators.elements import ElementForm
    from beltlab.rheology import make_law

    params = {"maxwell": {"EA": 2e8, "eta": 2e8},
              "burgers": {"EA1": 2e8, "eta1": 2e9, "EA2": 1e8, "eta2": 5e7},
              "prony": {"EA_inf": 1.5e8, "EA": [3e7, 2e7, 1e7], "eta": [3e6, 2e7, 1e8]}}[law]
    n = 16
    r = Ring(law=make_law(law, params), element_length=10.0, node_mass=np.full(n, 2000.0), pretension=1e5,
             takeup_node=takeup, takeup_mass=2e4 if takeup else 0.0, prescribed=np.array([0]),
             motion=lambda t: (np.atleast_1d(0.0), np.atleast_1d(0.0), np.atleast_1d(0.0)))
    verdicts = set()
    for method, dt in itertools.product(("wilson", "newmark"), (1e-3, 1e-1)):  # Δt = 0.1 s: no M-matrix
        st = create(method, r, dt)
        f, tab = ElementForm(**r.element_form()), st.table()
        lay = layout.layout(f, st.free, st.fixed, condense=condense)
        assert (lay.nb > lay.nn) == condense
        expected = _dense_bound(f, tab[1], tab[2], st.free)
        nodes = _dense_bound(f, tab[1], tab[2], st.free, columns=lay.perm[:lay.nn])
        got, got_nodes = layout.constant_bound(f, tab[1], tab[2], lay)
        verdicts.add(bool(np.isinf(expected)))
        if np.isinf(expected):
            assert np.isinf(got) and np.isinf(got_nodes)
        else:
            assert got == pytest.approx(expected, rel=2e-9, abs=0) and got >= expected  # (its 1e-9 margin)
            assert got_nodes == pytest.approx(nodes, rel=2e-9, abs=0) and got_nodes >= nodes
            assert got_nodes <= got
            if law == "prony" and condense and dt == 1e-3:
                assert got_nodes < got / 5
    assert verdicts == {True, False}  # both branches seen
