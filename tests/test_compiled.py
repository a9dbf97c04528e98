"""The compiled fixed-step stepper against the Python reference steps, and the banded solver."""

import numpy as np
import pytest
import scipy.sparse as sps

from beltlab import integrators
from beltlab.derive.assembly import NodalFriction, Ring
from beltlab.experiments.model import drives
from beltlab.experiments.runs import run
from beltlab.experiments.scenario import config
from beltlab.integrators import banded
from beltlab.integrators.elements import CompiledElements, ElementForm
from beltlab.rheology import Maxwell, Nordell4, Voigt

FIXED_STEP = ("wilson", "newmark", "newmark-linear", "hht", "generalized-alpha")


def ring(law, n=40, friction=True, driven=True, takeup=5):
    """A ring with resistance, a take-up, and either a prescribed drive or a free one under a
    time-varying pulley force and brake (the varying terms)."""
    nf = None
    if friction:
        varying = (lambda t: (np.array([3e3 * min(t, 0.1) * 10]), np.array([50.0 * (t > 0.1)]))) \
            if not driven else None  # a time at a time: the compiled loop calls it for each
        nf = NodalFriction(np.full(n, 5.0), np.full(n, 200.0), 0.01,
                           np.array([0]) if not driven else np.zeros(0, int), varying)
    return Ring(law=law, element_length=10.0, node_mass=np.full(n, 2000.0), pretension=1e5,
                takeup_node=takeup, takeup_mass=2e4 if takeup else 0.0, node_force=nf,
                prescribed=np.array([0]) if driven else np.zeros(0, int),
                motion=lambda t: (np.atleast_1d(t**2 / 20), np.atleast_1d(t / 10), np.atleast_1d(0.1)))


def both(name, r, steps=150, dt=1e-3, speed=0.0, atol=0.0):
    st = integrators.create(name, r, dt, newton_rtol=1e-13, newton_atol=atol)
    s0 = st.init(0.0, np.zeros(r.n_dof), np.r_[np.full(r.n, speed), np.zeros(r.n_dof - r.n)])
    ref = s0
    for _ in range(steps):
        ref = st.step(ref)
    return ref, CompiledElements(st, ElementForm(**r.element_form())).advance(s0, steps)


@pytest.mark.parametrize("name", FIXED_STEP)
@pytest.mark.parametrize("law", [Voigt(EA=2e8, eta=2e6), Maxwell(EA=2e8, eta=2e8),
                                 Nordell4(K1=2e8, eta1=2e6, K2=1e8, eta2=5e7)],
                         ids=lambda law: law.name)
@pytest.mark.parametrize("case", ["linear", "friction", "free-drive", "running"])
def test_compiled_matches_reference(name, law, case):
    """"running": every node well above v_eps, the friction saturated (the loop's shortcut)."""
    r = ring(law, friction=case != "linear", driven=case not in ("free-drive", "running"))
    ref, fast = both(name, r, speed=2.0 if case == "running" else 0.0)
    assert fast.k == ref.k and fast.t == pytest.approx(ref.t, rel=1e-15)
    for a, b, tol in ((fast.x, ref.x, 1e-10), (fast.v, ref.v, 1e-10), (fast.a, ref.a, 1e-8)):
        # a = A_d·d + ...: the rounding of d (1e-16 relative) comes back times A_d ~ 1/Δt²
        assert np.max(np.abs(a - b)) <= tol * np.max(np.abs(b))


def test_every_law_runs_on_the_one_stepper_and_only_a_linear_one_steps_directly():
    """A linear law with one coordinate an element (voigt) and a nonlinear one (voigt-sag) both
    run on ``CompiledElements``; only the first has the direct step's rows."""
    from beltlab.rheology import VoigtSag

    for law, direct in ((Voigt(EA=2e8, eta=2e6), True), (VoigtSag(EA=2e8, eta=2e6, w=500.0, a=1.2, eta_s=1e6),
                                                         False)):
        r = Ring(law=law, element_length=10.0, node_mass=np.full(8, 2000.0), pretension=1e5)
        loop = integrators.driver.compiled_loop(integrators.create("wilson", r, 1e-3))
        assert isinstance(loop, CompiledElements) and loop.direct[0] is direct


@pytest.mark.parametrize("lo", [1, 2, 3])
def test_banded_solve_against_dense(lo):
    rng = np.random.default_rng(lo)
    n = 60
    A = sps.diags([rng.uniform(-1, 1, n - abs(k)) for k in range(-lo, lo + 1)], range(-lo, lo + 1)).toarray()
    A += np.diag(np.abs(A).sum(1) + 1)  # diagonally dominant: no pivoting needed
    order, lo_, hi_ = banded.ordering(sps.csr_matrix(A))
    ab = banded.to_band(sps.csr_matrix(A)[order][:, order], lo_, hi_)
    assert banded.factorise(ab, lo_, hi_) == -1
    b = rng.normal(size=n)
    y = b[order].copy()
    banded.solve(ab, lo_, hi_, y)
    x = np.empty(n)
    x[order] = y
    assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("lo, hi", [(1, 1), (2, 2), (3, 3), (1, 2), (2, 1)])
def test_factors_are_unit_lower_inverse_pivots_and_unit_upper(lo, hi):
    """The stored factors are A = L·D·U as ``banded`` documents (L, U with unit diagonals, D⁻¹
    on the diagonal): multiplied out they give A back, and A + diag(shift) for
    ``factorise_shifted`` into other storage."""
    rng = np.random.default_rng(10 + 4 * lo + hi)
    n = 40
    A = sps.diags([rng.uniform(-1, 1, n - abs(k)) for k in range(-lo, hi + 1)], range(-lo, hi + 1)).toarray()
    A += np.diag(np.abs(A).sum(1) + 1)
    shift = rng.uniform(0, 1, n)
    ab = banded.to_band(sps.csr_matrix(A), lo, hi)
    lu = np.empty_like(ab)
    assert banded.factorise_shifted(lu, ab, shift, lo, hi) == -1
    assert banded.factorise(ab, lo, hi) == -1
    for f, M in ((ab, A), (lu, A + np.diag(shift))):
        L, D, U = np.eye(n), np.zeros((n, n)), np.eye(n)
        for i in range(n):
            D[i, i] = 1.0 / f[i, lo]
            for j in range(max(0, i - lo), i):
                L[i, j] = f[i, lo + j - i]
            for j in range(i + 1, min(n, i + hi + 1)):
                U[i, j] = f[i, lo + j - i]
        np.testing.assert_allclose(L @ D @ U, M, rtol=1e-13, atol=1e-13)


def test_band_storage_sums_repeated_entries_and_refuses_a_wider_matrix():
    rng = np.random.default_rng(7)
    n, lo, hi = 12, 2, 1
    r = rng.integers(0, n, 200)
    c = np.clip(r + rng.integers(-lo, hi + 1, 200), 0, n - 1)
    v = rng.normal(size=200)
    dense = np.zeros((n, n))
    np.add.at(dense, (r, c), v)
    ab = banded.band(r, c, v, n, lo, hi)
    for i in range(n):
        for j in range(max(0, i - lo), min(n, i + hi + 1)):
            assert np.isclose(ab[i, lo + j - i], dense[i, j], rtol=1e-14, atol=1e-14)
    for i in range(n):  # the slots outside the matrix stay 0 (the sweeps read them)
        assert not any(ab[i, lo + j - i] for j in range(i - lo, i + hi + 1) if not 0 <= j < n)
    with pytest.raises(ValueError, match="wider than the band"):
        banded.band([3], [5], [1.0], n, lo, hi)


def test_reverse_cuthill_mckee_bands_a_cyclic_ring():
    """An endless ring has a corner entry in the natural order; RCM makes it a band of half-width 2."""
    n = 50
    A = sps.diags([-np.ones(n - 1), 4 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tolil()
    A[0, n - 1] = A[n - 1, 0] = -1
    _, lo, hi = banded.ordering(A.tocsr())
    assert (lo, hi) == (2, 2)


def test_run_compiled_equals_python():
    """The default conveyor, coarse: the dataset of the compiled run equals the reference run's."""
    over = {"conveyor.elements": 100, "simulation.t_end": 3.0, "simulation.dt": 0.01}
    ds = {}
    for flag in (True, False):
        cfg = config.load(None, {**over, "simulation.compiled": flag})
        ds[flag] = run.simulate(cfg, progress=False)
    assert ds[True].attrs["time_stepping"] == "compiled" and ds[False].attrs["time_stepping"] == "python"
    T1, T0 = ds[True]["tension"].values, ds[False]["tension"].values
    assert np.max(np.abs(T1 - T0)) <= 1e-8 * np.max(np.abs(T0))


@pytest.mark.parametrize("name", ["wilson", "newmark"])
def test_a_brake_switching_on_under_a_reversing_belt(name):
    """Friction that appears mid-run (a brake) on a belt running backwards, saturated: the
    direct solve must not carry a sign that was never set."""
    n = 20
    brake = NodalFriction(np.zeros(n), np.zeros(n), 0.01, np.array([0]),
                          lambda t: (np.zeros(1), np.array([5e4 * (t > 0.15)])))
    r = Ring(law=Voigt(EA=2e8, eta=2e6), element_length=10.0, node_mass=np.full(n, 2000.0),
             pretension=1e5, node_force=brake)
    ref, fast = both(name, r, steps=300, speed=-2.0)
    for a, b in ((fast.x, ref.x), (fast.v, ref.v)):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))


@pytest.mark.parametrize("name", ["wilson", "generalized-alpha"])
def test_chunks_do_not_change_the_arithmetic(name):
    """The kept factors and friction state carry between samples: one chunk or thirty give the
    same bits, and at the default Newton tolerance both stay with the reference."""
    from beltlab.rheology import Zener

    def run(every, compiled):
        r = ring(Zener(EA=2e8, EA1=1e8, eta1=5e7))
        st = integrators.create(name, r, 1e-3)
        s = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
        return integrators.integrate(st, s, 300, every, lambda k, s: None, False, compiled=compiled)
    one, many, ref = run(300, True), run(10, True), run(300, False)
    np.testing.assert_array_equal(one.x, many.x)
    assert np.max(np.abs(many.x - ref.x)) <= 1e-8 * np.max(np.abs(ref.x))


SPEEDS = np.array([0.0, 0.5, 1.0, 3.0])


def curve_ring(law, n=40, driven=True, curve_from_zero=True, flat_tail=False):
    """``ring`` with a resistance that depends on speed on most nodes (tables of different
    shapes, some rows without a curve), the constant part on all."""
    r = ring(law, n=n, driven=driven)
    nf = r.node_force
    rng = np.random.default_rng(3)
    curves = np.cumsum(rng.uniform(0, 150, (n, len(SPEEDS))), axis=1)
    if curve_from_zero:
        curves -= curves[:, :1]
    if flat_tail:  # a flat segment inside the table
        curves[:, 2] = curves[:, 1]
    curves[::7] = 0.0  # rows without a curve
    r.node_force = NodalFriction(nf.load, nf.resistance, nf.v_eps, nf.varying_nodes, nf.varying,
                                 SPEEDS, curves)
    return r


@pytest.mark.parametrize("name", FIXED_STEP)
@pytest.mark.parametrize("case", ["start", "free-drive", "running", "across-the-table"])
def test_speed_curves_compiled_match_reference(name, case):
    """Speed-dependent resistance: from rest through the table (prescribed start), a free
    pulley under a force and brake, a belt running beyond the table (saturated, curve held:
    the shortcut), and one starting at 2.9 m/s, where the curve has a slope and the tanh is
    saturated (the shortcut must not apply)."""
    law = Voigt(EA=2e8, eta=2e6) if name != "hht" else Nordell4(K1=2e8, eta1=2e6, K2=1e8, eta2=5e7)
    r = curve_ring(law, driven=case == "start", flat_tail=case == "free-drive",
                   curve_from_zero=case != "running")
    assert r.element_form()["curves"] is not None
    speed = {"start": 0.0, "free-drive": 0.0, "running": 3.5, "across-the-table": 2.9}[case]
    ref, fast = both(name, r, steps=300, speed=speed)
    for a, b in ((fast.x, ref.x), (fast.v, ref.v)):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))


def whole_run(text, **over):
    """The datasets of a run (TOML text and overrides) compiled and on the Python steps, at a
    tight Newton tolerance."""
    ds = {}
    for flag in (True, False):
        cfg = config.loads(text, overrides={**over, "simulation.compiled": flag,
                                            "set": {"newton_rtol": 1e-12, "newton_atol": 1e-14}})
        ds[flag] = run.simulate(cfg, progress=False)
    assert ds[True].attrs["time_stepping"] == "compiled" and ds[False].attrs["time_stepping"] == "python"
    return ds[True], ds[False]


def close(a, b, tol):
    for var in ("tension", "velocity", "displacement"):
        x, y = a[var].values, b[var].values
        assert np.max(np.abs(x - y)) <= tol * np.max(np.abs(y)), var


def test_a_run_with_speed_curves_compiled_equals_python():
    from conftest import small_config
    from test_running import CURVE, RETURN_CURVE

    text = small_config(eta=2.0e7, t_end=12.0, carry_res=CURVE, return_res=RETURN_CURVE)
    close(*whole_run(text), 1e-8)


def dt1307(mode: str, hard: bool = False) -> str:
    """The DT1307 default (coarse) with one drive kind: a PI start limited to 250 kN (with its
    integral clamped: "pi-clamped"), a motor
    on its torque–speed curve, a fluid coupling, or the two-drive PI example.  ``hard``: the
    PI limits at a few kN (saturated within a few seconds), the coupling's motor at speed in 3 s."""
    from importlib import resources

    configs = resources.files("beltlab.experiments.configs")
    if mode == "two-drive":
        text = configs.joinpath("two-drive.toml").read_text()
        return text.replace("max_force = 2.5e5", "max_force = 1.2e4").replace(
            "max_force = 1.25e5", "max_force = 6.0e3") if hard else text
    text = configs.joinpath("dt1307.toml").read_text()
    head = 'mode = "velocity"'
    assert head in text
    if mode in ("pi", "pi-clamped"):
        clamp = "\nanti_windup = true" if mode == "pi-clamped" else ""
        return text.replace(head, 'mode = "controlled"\nkp = 1.0e6\nki = 5.0e5\nmax_force = '
                            + ("1.2e4" if hard else "2.5e5") + clamp)
    if mode == "coupling":
        text = text.replace("start_time = 63.0", "start_time = 3.0") if hard else text
        return text.replace(head, 'mode = "coupling"\nnominal_force = 2.0e5\nslip = 0.03\nstart_factor = 1.6')
    lines = [ln for ln in text.splitlines() if not ln.startswith(("start_time", "profile"))]
    motor = ('mode = "torque"\ntorque_curve = [[0, 9000.0], [1000, 9500.0], [1480, 0.0]]\n'
             'gear_ratio = 20.0\npulley_radius = 0.6\nefficiency = 0.95')
    return "\n".join(lines).replace(head, motor)


DRIVES = ("pi", "pi-clamped", "torque", "coupling", "two-drive")


@pytest.mark.parametrize("name", FIXED_STEP)
@pytest.mark.parametrize("mode", DRIVES)
def test_drive_forces_compiled_match_reference(name, mode):
    """The drives' explicit forms in the compiled loop against their Python callables in the
    reference steps, from rest, 300 steps of 10 ms: the PI into its limits, the motor from
    standstill along its curve, the coupling through its slip."""
    cfg = config.loads(dt1307(mode, hard=True), overrides={"elements": 120})
    r = run.build(cfg).ring
    assert r.element_form()["source"] is not None
    ref, fast = both(name, r, steps=300, dt=0.01, atol=1e-15)
    for a, b in ((fast.x, ref.x), (fast.v, ref.v)):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))


@pytest.mark.parametrize("mode", DRIVES)
def test_drive_starts_of_dt1307_run_compiled(mode):
    fast, ref = whole_run(dt1307(mode), elements=100, t_end=20.0)
    close(fast, ref, 1e-9)
    assert np.max(np.abs(fast.drive_force.values - ref.drive_force.values)) \
        <= 1e-9 * np.max(np.abs(ref.drive_force.values))


def drive_formula(cfg, t: float, x: float, v: float) -> np.ndarray:
    """Each drive node's force at head-pulley state (x, v), written out here from the drive
    kinds' stated physics (the torque curve, the coupling's tanh, the PI with its limits)."""
    d = cfg.drive
    if d.mode == "torque":
        rpm, T = np.array(d.torque_curve, dtype=float).T
        w, ratio = rpm * 2 * np.pi / 60, d.gear_ratio / d.pulley_radius
        wm = v * ratio
        if wm <= 0:
            torque = T[0]
        elif wm >= w[-1]:  # the last segment continued
            torque = T[-1] + (T[-1] - T[-2]) / (w[-1] - w[-2]) * (wm - w[-1])
        else:
            torque = np.interp(wm, w, T)
        return np.array([d.efficiency * torque * ratio])
    vm = max(float(drives.motion(d)(t)[1]), 1e-9)
    if d.mode == "coupling":
        k, scale = d.start_factor, d.nominal_force * (vm / d.speed) ** 2
        return np.array([scale * k * np.tanh(np.arctanh(1 / k) / d.slip * (vm - v) / vm)])
    x_ref = float(drives.motion(d)(t)[0])
    shares = np.array([u.share for u in cfg.drives])
    limits = np.array([u.max_force or np.inf for u in cfg.drives])
    clamp = limits.sum() if d.anti_windup else np.inf
    u = d.kp * (vm - v) + np.clip(d.ki * (x_ref - x), -clamp, clamp)
    on = np.array([t >= u_.delay for u_ in cfg.drives], dtype=float)
    return on * np.where(np.isinf(limits), shares * u, limits * np.tanh(shares * u / limits))


@pytest.mark.parametrize("mode", DRIVES)
def test_drive_kernels_against_their_formulas(mode):
    """Each drive kind's kernel, which the reference and the compiled loops both call, against
    its physics written out independently (``drive_formula``), over standstill to overspeed,
    before and after the tail drive's delay, into and out of the limits; and its tangents
    against central differences of the formula, away from its kinks."""
    cfg = config.loads(dt1307(mode, hard=True), overrides={"elements": 120})
    term = run.build(cfg).ring.controller.source_term
    rng = np.random.default_rng(7)
    got, want, fd, smooth = [], [], [], []
    for k, (t, x0, v0) in enumerate(zip(rng.uniform(0.1, 70, 300), rng.uniform(-5, 200, 300),
                                        rng.uniform(-1, 7, 300), strict=True)):
        if mode != "torque" and mode != "coupling" and k % 2:  # near the reference: inside the limits
            x_ref, v_ref = drives.motion(cfg.drive)(t)[:2]
            x0, v0 = float(x_ref) + rng.normal(0, 0.01), float(v_ref) + rng.normal(0, 0.01)
        F, Fx, Fv = term.at(t, x0, v0)
        f0 = drive_formula(cfg, t, x0, v0)
        h, s = 1e-6, 1e-3
        dx = (drive_formula(cfg, t, x0 + h, v0) - drive_formula(cfg, t, x0 - h, v0)) / (2 * h)
        dv = (drive_formula(cfg, t, x0, v0 + h) - drive_formula(cfg, t, x0, v0 - h)) / (2 * h)
        bend = [np.abs(drive_formula(cfg, t, x0 + a * s, v0 + b * s) - 2 * f0
                       + drive_formula(cfg, t, x0 - a * s, v0 - b * s)) for a, b in ((1, 0), (0, 1))]
        got.append(np.c_[F, Fx, Fv])
        want.append(f0)
        fd.append(np.c_[dx, dv])
        smooth.append(np.maximum(*bend) <= 1e-4 * np.maximum(np.abs(f0), 1.0))  # no kink within s
    got, want, fd, smooth = (np.concatenate(y) for y in (got, want, fd, smooth))
    scale = np.abs(want).max()
    assert np.all(np.abs(got[:, 0] - want) <= 1e-12 * scale)
    assert np.ptp(want) > 0 and np.any(got[:, 2] != 0)
    for c in (1, 2):  # dF/dx, dF/dv
        assert smooth.sum() > 50
        err = np.abs(got[smooth, c] - fd[smooth, c - 1])
        assert np.all(err <= 1e-5 * np.abs(fd[smooth, c - 1]).max() + 1e-9 * scale), (c, err.max())
