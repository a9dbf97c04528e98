"""The compiled loop's narrow-band paths and its Newton against the Python reference: the direct
step and the first Newton rows with the neighbours in registers (tridiagonal: a prescribed drive;
half-width 2: a free drive or a take-up), the first correction fused with the update made
ahead, the later Newton iterations that evaluate only the resistance, the tanh, and a
checkpoint from before the kept tangent was saved."""

import numpy as np
import pytest
from test_compiled import FIXED_STEP, both, ring

from beltlab import integrators
from beltlab.derive.assembly import NodalFriction, Ring
from beltlab.integrators import banded
from beltlab.integrators.compiled import Compiled, LinearForm
from beltlab.integrators.rows import stage_rows, stage_rows_narrow
from beltlab.integrators.terms import _tanh
from beltlab.rheology import Voigt, Zener, make_law


def test_tanh_is_numpys_to_4e_16():
    import numba

    @numba.njit
    def all_(u, out):
        for i in range(u.shape[0]):
            out[i] = _tanh(u[i])

    pos = np.concatenate([np.logspace(-320, 1.4, 200001), np.linspace(0.0, 25.0, 200001),
                          np.nextafter(0.625, [0.0, 1.0]), [1e-8, np.nextafter(1e-8, 0.0), 0.625, 20.0]])
    u = np.concatenate([pos, -pos])
    out = np.empty_like(u)
    all_(u, out)
    ref = np.tanh(u)
    assert np.all(np.abs(out - ref) <= 4e-16 * np.abs(ref))
    assert np.all(np.sign(out) == np.sign(ref))


@pytest.mark.parametrize("driven, width", [(True, 1), (False, 2)])
@pytest.mark.parametrize("case", ["linear", "smooth", "running"])
@pytest.mark.parametrize("name", ["wilson", "newmark", "generalized-alpha"])
def test_the_narrow_bands_match_the_reference(driven, width, case, name):
    """No take-up: a prescribed drive gives a tridiagonal band, a free one (the endless ring) a
    band of half-width 2; linear (the direct step), from rest in the smooth zone of the tanh
    (Newton), and running saturated (the direct step with the resistance's signs)."""
    r = ring(Voigt(EA=2e8, eta=2e6), friction=case != "linear", driven=driven, takeup=None)
    st = integrators.create(name, r, 1e-3)
    loop = Compiled(st, LinearForm(**r.linear_form()))
    assert (loop.lo, loop.hi) == (width, width)
    ref, fast = both(name, r, steps=200, speed=2.0 if case == "running" else 0.0, atol=1e-14)
    for a, b in ((fast.x, ref.x), (fast.v, ref.v)):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))


def test_a_take_up_on_a_free_ring_is_a_band_of_half_width_2_and_matches():
    """The overland layout: an endless ring with a free drive and a take-up, everything in the
    smooth zone of the tanh for the first steps."""
    r = ring(Zener(EA=2e8, EA1=1e8, eta1=5e7), driven=False, takeup=7)
    ref, fast = both("wilson", r, steps=300, atol=1e-14)
    assert np.max(np.abs(fast.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x))


def test_the_narrow_rows_are_the_general_rows():
    """The first Newton iteration's rows with the neighbours in registers give the same bits as
    the general rows over the padded copies."""
    for driven in (True, False):
        r = ring(Voigt(EA=2e8, eta=2e6), driven=driven, takeup=None)
        st = integrators.create("wilson", r, 1e-3)
        c = Compiled(st, LinearForm(**r.linear_form()))
        nb, lo = c.nb, c.lo
        assert (lo, c.hi) == ((1, 1) if driven else (2, 2))
        rng = np.random.default_rng(1)
        x, v, a, d = (rng.normal(0, s, len(c.perm)) for s in (1.0, 0.01, 0.1, 1e-4))
        T = c.table
        out = []
        for f in (stage_rows, stage_rows_narrow):
            b, slope, force, wp = np.zeros(nb), np.zeros(nb), np.zeros(nb), np.zeros(nb + 2 * lo)
            rows = (c.mass, *c.bands, c.f0, c.load, np.zeros(nb))
            friction = (c.friction, c.curve[1], False, c.curve[0], c.curve[2], c.curve[4], 0.01)
            stage, out_ = (T[1], T[2], T[3], T[4], T[5], T[6]), (b, slope, force)
            if f is stage_rows:
                curved = f(nb, lo, (x, v, a), d, rows, np.zeros(nb + 2 * lo), wp, friction, stage, out_)
            else:
                curved = f(c.hi, nb, lo, (x, v, a), d, rows, wp, friction, stage, out_)
            out.append((curved, b, slope, force, wp))
        assert out[0][0] == out[1][0]
        for p, q in zip(out[0][1:], out[1][1:], strict=True):
            np.testing.assert_array_equal(p, q)


@pytest.mark.parametrize("name", ["wilson", "hht"])
@pytest.mark.parametrize("law", ["burgers", "prony"])
def test_the_wide_bands_match_the_reference(name, law):
    """Laws with more internal coordinates (half-widths 3 and 6): the general paths."""
    params = {"burgers": {"EA1": 2e8, "eta1": 2e9, "EA2": 1e8, "eta2": 5e7},
              "prony": {"EA_inf": 1.5e8, "EA": [3e7, 2e7, 1e7], "eta": [3e6, 2e7, 1e8]}}[law]
    r = ring(make_law(law, params), driven=False)
    st = integrators.create(name, r, 1e-3)
    assert Compiled(st, LinearForm(**r.linear_form())).lo > 2
    ref, fast = both(name, r, steps=150, atol=1e-14)
    assert np.max(np.abs(fast.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x))


@pytest.mark.parametrize("left_out", ["compiled_kslope", "compiled_factors"])
def test_a_checkpoint_without_the_kept_tangent_factorises_afresh(left_out):
    """A solver state saved before ``compiled_kslope`` existed (the kept factors' tangent is
    unknown) or before the factors' L·D·U format (``banded.FACTORS``: kept factors of the old
    one would solve wrongly): the loop refactorises, and stays with the reference.  The two then iterate
    from different factors, each stopping within the Newton tolerance of the stage, which
    Wilson-θ's extrapolation (6/(θ³Δt²) on the stage displacement) magnifies in the
    accelerations: hence the tight tolerance."""
    r = ring(Voigt(EA=2e8, eta=2e6), driven=False)
    st = integrators.create("wilson", r, 1e-3, newton_rtol=1e-15, newton_atol=1e-17)
    s0 = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
    a = Compiled(st, LinearForm(**r.linear_form()))
    mid = a.advance(s0, 90)  # (not at 100: the factors' age, 20 steps, would refresh them anyway)
    saved = {k: v.copy() for k, v in a.solver_state().items() if k != left_out}
    b = Compiled(st, LinearForm(**r.linear_form()))
    b.restore_solver_state(saved)
    assert b.flags[0] == 0
    end = b.advance(mid, 100)
    ref = s0
    for _ in range(190):
        ref = st.step(ref)
    assert np.max(np.abs(end.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x))
    # with the tangent saved, the restored loop repeats the same bits
    c = Compiled(st, LinearForm(**r.linear_form()))
    c.restore_solver_state({k: v.copy() for k, v in a.solver_state().items()})
    np.testing.assert_array_equal(c.advance(mid, 50).x, a.advance(mid, 50).x)


@pytest.mark.parametrize("lo", [1, 2])
def test_the_narrow_banded_solves_against_dense(lo):
    rng = np.random.default_rng(lo)
    n = 30
    A = np.zeros((n, n))
    for k in range(-lo, lo + 1):
        A += np.diag(rng.uniform(-1, 1, n - abs(k)), k)
    A += np.diag(np.full(n, 4.0 * lo))
    import scipy.sparse as sps

    ab = banded.to_band(sps.csr_matrix(A), lo, lo)
    assert banded.factorise(ab, lo, lo) < 0
    b = rng.normal(size=n)
    y = b.copy()
    banded.solve(ab, lo, lo, y)
    assert np.max(np.abs(A @ y - b)) <= 1e-13 * np.max(np.abs(b))


def test_a_friction_ring_with_nodes_in_the_smooth_zone_and_others_saturated():
    """Part of a ring saturated, part in the smooth zone (the overland's middle phase), with a
    take-up: every fixed-step method."""
    n = 60
    nf = NodalFriction(np.zeros(n), np.full(n, 300.0), 0.01)
    r = Ring(law=Voigt(EA=2e8, eta=2e6), element_length=10.0, node_mass=np.full(n, 2000.0), pretension=1e5,
             takeup_node=20, takeup_mass=2e4, node_force=nf, prescribed=np.zeros(0, int),
             motion=lambda t: (np.zeros(0), np.zeros(0), np.zeros(0)))
    for name in FIXED_STEP:
        st = integrators.create(name, r, 1e-3, newton_rtol=1e-13, newton_atol=1e-14)
        v0 = np.zeros(r.n_dof)
        v0[: n // 2] = 1.0  # half of it moving, half at rest: the wave between them
        s0 = st.init(0.0, np.zeros(r.n_dof), v0)
        ref = s0
        for _ in range(150):
            ref = st.step(ref)
        fast = Compiled(st, LinearForm(**r.linear_form())).advance(s0, 150)
        assert np.max(np.abs(fast.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x)), name


def test_functions_of_time_at_a_chunks_times_one_call_or_one_a_time_alike():
    """A varying load, called time by time or, when it says it can (``vectorized``), once for a
    chunk's times, gives the same rows; a wrong shape is a one-line error, not a scrambled input."""
    from beltlab.integrators.inputs import _at_times, _rows

    times = np.linspace(0.0, 0.3, 7)

    def scalar(t):
        return np.array([3e4 * min(t, 0.1)]), np.array([50.0 * (t > 0.1)])

    def many(t):
        return (3e4 * np.minimum(t, 0.1))[..., None], (50.0 * (np.asarray(t) > 0.1))[..., None]
    many.vectorized = True
    one, all_ = ([_rows(y, 7, 1, "varying") for y in _at_times(f, times)] for f in (scalar, many))
    assert all(np.array_equal(a, b) for a, b in zip(one, all_, strict=True))
    assert one[0][2, 0] == 3e4 * times[2] and one[1][-1, 0] == 50.0

    def transposed(t):
        return np.vstack([t, t])
    transposed.vectorized = True
    with pytest.raises(ValueError, match=r"drive params: 7 times gave shape \(2, 7\)"):
        _rows(_at_times(transposed, times), 7, None, "drive params")


@pytest.mark.parametrize("mode", ["velocity", "coupling"])
def test_inputs_evaluated_ahead_are_each_chunks_own(mode):
    """The compiled loop's time-dependent inputs, handed out of a block evaluated ahead, are what
    each chunk evaluates alone: through chunks of other sizes, a jump back (a restored
    checkpoint) and a new start time.  DT1307 with its prescribed head pulley (motion) and with a
    fluid coupling (drive parameters)."""
    from importlib import resources

    from beltlab.experiments.runs import run
    from beltlab.experiments.scenario import config
    from beltlab.integrators.inputs import ChunkInputs, chunk_inputs

    text = resources.files("beltlab.experiments.configs").joinpath("dt1307.toml").read_text()
    if mode == "coupling":
        text = text.replace('mode = "velocity"',
                            'mode = "coupling"\nnominal_force = 2.0e5\nslip = 0.03\nstart_factor = 1.6')
    ring = run.build(config.loads(text, overrides={"elements": 100})).ring
    st = integrators.create("wilson", ring, 1e-3)
    zero = np.zeros(ring.n_dof)
    s = st.init(0.0, zero, zero)
    loop = Compiled(st, LinearForm(**ring.linear_form()))
    ahead = ChunkInputs(loop)
    used = 0
    for k, steps in [(0, 100), (100, 100), (200, 37), (237, 250), (487, 100), (50, 100), (50, 3000)]:
        if k == 487:
            s = st.init(0.25, zero, zero)  # the same loop from another start time
        at = integrators.State(s.t, s.x, s.v, s.a, k=k)
        got, own = ahead(at, steps), chunk_inputs(loop, at, steps)
        used += sum(y.size for y in own[1:])
        assert all(np.array_equal(a, b) for a, b in zip(got, own, strict=True)), (k, steps)
    assert used > 0  # the inputs are not all empty
    once = ChunkInputs(loop)
    once(s, 100)
    assert len(once.block[0]) == 100  # a run of one chunk evaluates that chunk alone


@pytest.mark.parametrize("h", [1, 2])
def test_the_first_correction_fused_with_the_update_ahead_is_the_separate_passes(h):
    """``rows.solve_correct_ahead`` (the solve, its correction with the Taylor bound and the
    update made ahead into other arrays, in one pass each way) gives the bits of the solve,
    ``correct_bounded`` and ``newton_update`` one after another, and leaves x, v and a alone;
    a NaN in the residual comes out as a NaN size."""
    from beltlab.integrators.passes import correct_bounded
    from beltlab.integrators.rows import newton_update, solve_correct_ahead

    n, rng = 500, np.random.default_rng(7)
    ab = rng.normal(0.0, 0.3, (n, 2 * h + 1))
    ab[:, h] = 4.0
    lu = ab.copy()
    banded.factorise(lu, h, h)
    x, v, a, d, b = (rng.normal(0.0, s, n) for s in (1.0, 0.01, 0.1, 1e-4, 1e-3))
    slope, kslope, r = rng.uniform(0, 1e6, n), rng.uniform(0, 1e6, n), rng.uniform(0, 300, n)
    coef = (1e-3, 1.4e6, -2.1e3, -0.4, 1 / 6, 0.5, 1.4e-3, 9.8e-7)  # dt, A_d, A_v, A_a, beta, gamma, p_v, p_a
    x1, v1, a1, d1, b1 = (y.copy() for y in (x, v, a, d, b))
    banded.solve(lu, h, h, b1)
    corrected = correct_bounded(n, d1, b1, slope, kslope, r, 0.01, 700.0)
    zeros = np.zeros(n)
    friction = (r, zeros.astype(bool), False, np.zeros(1), np.zeros((n, 1)), np.ones(n), 0.01)
    rows = (zeros, zeros, zeros, zeros, zeros, zeros)  # f0 and g: no sign to set (not saturated)
    bad, scale = newton_update(n, h, False, d1, b1, np.zeros(n + 2 * h), 700.0, friction,
                                (zeros, zeros.copy(), zeros.copy()), rows, (x1, v1, a1), coef)
    xn, vn, an, dn = (np.full(n, np.nan) for _ in range(4))
    x0, v0, a0 = x.copy(), v.copy(), a.copy()
    ahead = ((slope, kslope), friction, 700.0, (x, v, a), (xn, vn, an, dn), coef)
    rhs, d_in = b.copy(), d.copy()
    out = solve_correct_ahead(h, n, lu, False, b, d, *ahead)
    assert out == (*corrected, bad, scale)
    for p, q in ((b, b1), (xn, x1), (vn, v1), (an, a1), (dn, d1), (x, x0), (v, v0), (a, a0)):
        np.testing.assert_array_equal(p, q)
    banded.forward(lu, h, h, rhs, rhs, False)  # swept: the forward sweep made before (rows.friction_swept)
    assert solve_correct_ahead(h, n, lu, True, rhs, d_in, *ahead) == out
    np.testing.assert_array_equal(rhs, b1)
    b[n // 2] = np.nan
    assert np.isnan(solve_correct_ahead(h, n, lu, False, b, d, *ahead)[0])


@pytest.mark.parametrize("speed", [0.0, 2.0])
@pytest.mark.parametrize("driven", [True, False])
def test_updates_made_ahead_carry_across_chunks(driven, speed):
    """From rest in the smooth zone of the tanh every step's Newton takes the fused first
    correction, whose update made ahead swaps the state's arrays; running saturated, the steps
    are direct (their update in place) after a first Newton stage: chunks of one step, of seven
    and one chunk give the same bits, and stay with the reference."""
    def run(every, compiled):
        r = ring(Voigt(EA=2e8, eta=2e6), driven=driven, takeup=None)
        st = integrators.create("wilson", r, 1e-3)
        s = st.init(0.0, np.zeros(r.n_dof), np.r_[np.full(r.n, speed), np.zeros(r.n_dof - r.n)])
        return integrators.integrate(st, s, 210, every, lambda k, s: None, False, compiled=compiled)
    one, sevens, singles, ref = run(210, True), run(7, True), run(1, True), run(210, False)
    for s in (sevens, singles):
        for p, q in ((s.x, one.x), (s.v, one.v), (s.a, one.a)):
            np.testing.assert_array_equal(p, q)
    assert np.max(np.abs(one.x - ref.x)) <= 1e-8 * np.max(np.abs(ref.x))


@pytest.mark.parametrize("h", [1, 2])
def test_the_resistance_with_the_forward_sweep_is_the_separate_passes(h):
    """``rows.friction_swept`` gives the bits of ``_friction``, ``passes.within_tol`` and the
    forward sweep one after another, the residual in ``saved``; some rows on the tanh's smooth
    part, some saturated, some without resistance; and a bound that proves it."""
    from beltlab.integrators.passes import within_tol
    from beltlab.integrators.rows import _friction, friction_swept

    n, rng = 400, np.random.default_rng(11)
    ab = rng.normal(0.0, 0.3, (n, 2 * h + 1))
    ab[:, h] = 4.0
    lu = ab.copy()
    banded.factorise(lu, h, h)
    wp = np.concatenate([np.zeros(h), rng.normal(0.0, 0.05, n), np.zeros(h)])
    r = rng.uniform(0, 300, n)
    r[::9] = 0.0
    b0 = rng.normal(0.0, 1.0, n)
    for bound, tol in ((1e-6, 1e-9), (1e-12, 1e-9), (np.inf, 1.0)):
        b1, s1, f1, b2, s2, f2, saved = (np.zeros(n) for _ in range(7))
        b1[:], b2[:] = b0, b0
        friction = (r, np.zeros(n, bool), False, np.zeros(1), np.zeros((n, 1)), np.ones(n), 0.01)
        curved = _friction(n, h, wp, friction, 700.0, (b1, s1, f1))
        small = within_tol(b1, bound, tol)
        raw = b1.copy()
        banded.forward(lu, h, h, b1, b1, False)
        swept = friction_swept(h, n, h, lu, wp, friction, 700.0, (b2, s2, f2), saved, bound, tol)
        assert swept == (curved, small)
        for p, q in ((b2, b1), (s2, s1), (f2, f1), (saved, raw)):
            np.testing.assert_array_equal(p, q)
    assert curved and not small and within_tol(raw, 1e-12, 1e-9)

