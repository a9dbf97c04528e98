"""The compiled stepper's narrow-band paths and its Newton against the Python reference: the
direct step (tridiagonal: a prescribed drive; half-width 2: a free drive or a take-up) and its
rows against the reference's tangents, the direct step against Newton alone, the tanh, and a
checkpoint from before the kept tangent was saved."""

import numpy as np
import pytest
from test_compiled import FIXED_STEP, both, ring

from beltlab import integrators
from beltlab.derive.assembly import NodalFriction, Ring
from beltlab.integrators import banded
from beltlab.integrators.elements import CompiledElements, ElementForm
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
    loop = CompiledElements(st, ElementForm(**r.element_form()))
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


@pytest.mark.parametrize("name", ["wilson", "hht"])
@pytest.mark.parametrize("law", ["burgers", "prony"])
def test_the_wide_bands_match_the_reference(name, law):
    """Laws with more internal coordinates (condensed out of the band) on a free ring with a
    take-up, whose band is wider than 2: the general paths."""
    params = {"burgers": {"EA1": 2e8, "eta1": 2e9, "EA2": 1e8, "eta2": 5e7},
              "prony": {"EA_inf": 1.5e8, "EA": [3e7, 2e7, 1e7], "eta": [3e6, 2e7, 1e8]}}[law]
    r = ring(make_law(law, params), driven=False)
    st = integrators.create(name, r, 1e-3)
    assert CompiledElements(st, ElementForm(**r.element_form())).lo > 2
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
    a = CompiledElements(st, ElementForm(**r.element_form()))
    mid = a.advance(s0, 90)  # (not at 100: the factors' age, 20 steps, would refresh them anyway)
    saved = {k: v.copy() for k, v in a.solver_state().items() if k != left_out}
    b = CompiledElements(st, ElementForm(**r.element_form()))
    b.restore_solver_state(saved)
    assert b.flags[0] == 0
    end = b.advance(mid, 100)
    ref = s0
    for _ in range(190):
        ref = st.step(ref)
    assert np.max(np.abs(end.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x))
    # with the tangent saved, the restored loop repeats the same bits
    c = CompiledElements(st, ElementForm(**r.element_form()))
    c.restore_solver_state({k: v.copy() for k, v in a.solver_state().items()})
    np.testing.assert_array_equal(c.advance(mid, 50).x, a.advance(mid, 50).x)


def test_a_checkpoint_while_running_saturated_carries_the_friction_signs():
    """Running saturated, the steps are direct on the friction's signs: a checkpoint with them
    continues in the same bits; one without them (an older one) takes a Newton step first, and
    both stay with the reference."""
    r = ring(Voigt(EA=2e8, eta=2e6), driven=False)
    st = integrators.create("wilson", r, 1e-3, newton_rtol=1e-13, newton_atol=1e-16)
    s0 = st.init(0.0, np.zeros(r.n_dof), np.r_[np.full(r.n, 2.0), np.zeros(r.n_dof - r.n)])
    a = CompiledElements(st, ElementForm(**r.element_form()))
    mid = a.advance(s0, 90)
    assert a.flags[3] == 1 and np.count_nonzero(a.sgn == 1.0) == r.n  # every node's friction forward
    state = {k: v.copy() for k, v in a.solver_state().items()}
    ends = []
    for saved in (state, {k: v for k, v in state.items() if k != "compiled_sgn"}):
        b = CompiledElements(st, ElementForm(**r.element_form()))
        b.restore_solver_state({k: v.copy() for k, v in saved.items()})
        assert b.flags[3] == (1 if "compiled_sgn" in saved else 0)
        ends.append(b.advance(mid, 100))
    np.testing.assert_array_equal(ends[0].x, a.advance(mid, 100).x)
    ref = s0
    for _ in range(190):
        ref = st.step(ref)
    for end in ends:
        assert np.max(np.abs(end.x - ref.x)) <= 1e-10 * np.max(np.abs(ref.x))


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
        fast = CompiledElements(st, ElementForm(**r.element_form())).advance(s0, 150)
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
    loop = CompiledElements(st, ElementForm(**ring.element_form()))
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


@pytest.mark.parametrize("speed", [0.0, 2.0])
@pytest.mark.parametrize("driven", [True, False])
def test_chunks_do_not_change_the_direct_steps(driven, speed):
    """From rest in the smooth zone of the tanh every step is Newton's; running saturated, the
    steps are direct after a first Newton stage, their friction signs carried from chunk to
    chunk: chunks of one step, of seven and one chunk give the same bits, and stay with the
    reference."""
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

@pytest.mark.parametrize("driven", [True, False])
def test_the_direct_rows_are_the_references_tangents_and_force(driven):
    """``elements.direct_rows`` (K and C from the law's tangents at rest, f0 from its forces at the
    pre-strain) against the reference's sparse tangents and force at rest, in the loop's order:
    the bands, the prescribed columns and f0."""
    import scipy.sparse as sps

    r = ring(Voigt(EA=2e8, eta=2e6), driven=driven, takeup=5)
    st = integrators.create("wilson", r, 1e-3)
    loop = CompiledElements(st, ElementForm(**r.element_form()))
    ok, Kb, Cb, f0, kp, ki, kx, cp, ci, cx = loop.direct[:10]
    assert ok
    zero = np.zeros(r.n_dof)
    nf, r.node_force = r.node_force, None  # the law alone, as the rows hold it
    K, C = (A.tocsr()[loop.perm][:, loop.perm] for A in r.tangents(0.0, zero, zero))
    force = r.force(0.0, zero, zero)[loop.perm]
    r.node_force = nf
    nb = loop.nb
    for band, (p, i, x), A in ((Kb, (kp, ki, kx), K), (Cb, (cp, ci, cx), C)):
        np.testing.assert_allclose(band, banded.to_band(A[:nb, :nb], loop.lo, loop.hi), rtol=1e-14, atol=0)
        rim = sps.csc_matrix((x, i, p), shape=(nb, r.n_dof - nb)).toarray()
        np.testing.assert_allclose(rim, A[:nb, nb:].toarray(), rtol=1e-14, atol=0)
    np.testing.assert_allclose(f0, -force[:nb], rtol=1e-14, atol=1e-9 * np.max(np.abs(force)))


@pytest.mark.parametrize("case", ["linear", "running", "smooth"])
def test_the_direct_step_is_newtons_step(case):
    """The same loop with its direct step switched off (every step Newton's) and on: the same
    states within the (tight) Newton tolerance, linear, running saturated, and from rest through the
    tanh's smooth zone into saturation (2 s at 0.1 m/s², 20·v_eps = 0.2 m/s; direct steps only
    after it).  The states differ in their last bits: the direct steps were taken."""
    r = ring(Voigt(EA=2e8, eta=2e6), friction=case != "linear", driven=True, takeup=5)
    st = integrators.create("wilson", r, 1e-3, newton_rtol=1e-13, newton_atol=1e-16)
    speed = 2.0 if case == "running" else 0.0
    s0 = st.init(0.0, np.zeros(r.n_dof), np.r_[np.full(r.n, speed), np.zeros(r.n_dof - r.n)])
    out = []
    for direct in (True, False):
        loop = CompiledElements(st, ElementForm(**r.element_form()))
        assert loop.direct[0]
        if not direct:
            loop.direct = (False, *loop.direct[1:])
        out.append(loop.advance(s0, 3000 if case == "smooth" else 400))
    a, b = out
    assert not np.array_equal(a.x, b.x)
    for p, q in ((a.x, b.x), (a.v, b.v)):
        assert np.max(np.abs(p - q)) <= 1e-10 * np.max(np.abs(q))
