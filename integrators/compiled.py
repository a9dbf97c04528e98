"""The fixed-step methods compiled: whole steps run in numba, without returning to Python.

For systems that can be written in the explicit form of ``LinearForm``
(constant M, C, K plus smoothed Coulomb friction on some DOFs), every
one-step method of the registry reduces to a table of scalar coefficients
(``Table``), and one compiled loop runs them all.  The Python step of each
method stays the reference; the tests hold the two to 1e-10.

Solve: the effective matrix is factorised once (banded, see ``banded``).  With
friction its diagonal changes with the velocity: modified Newton keeps the
factors of an earlier tangent, across iterations and steps, and refreshes them
when a correction shrinks by less than ``REFRESH``, the reference's rule.  The
kept factors and the friction state live on the ``Compiled`` object, so that
the chunks between samples do not change the arithmetic, and go into
checkpoints.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
import scipy.sparse as sps

from integrators import banded
from integrators.base import Integrator, IntegratorError, State, describe


@dataclass(frozen=True)
class LinearForm:
    """M·a = g(t) - K·x - C·v - f0 - r(t)·tanh(v/v_eps), M diagonal.

    ``load`` (g) and ``friction`` (r) are constant vectors plus
    ``varying(t) -> (dg, dr)`` on the DOFs ``varying_dofs``.
    """

    mass: np.ndarray
    K: sps.csr_matrix
    C: sps.csr_matrix
    f0: np.ndarray
    load: np.ndarray
    friction: np.ndarray
    v_eps: float = 1.0
    varying_dofs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    varying: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None


class Table(NamedTuple):
    """One step of a method, as coefficients; d = x* - x is the stage displacement increment.

    Stage at t + c·Δt: v* = cv·d + nu_v·v + nu_a·a,  a* = ca·d + al_v·v + al_a·a.
    Predictor: d = p_v·v + p_a·a; prescribed DOFs:
    d = q_x·(x_p - x) + q_v·v + q_a·a + q_ap·a_p, from the motion (x_p, a_p) at t + Δt.
    Update: a' = A_d·d + A_v·v + A_a·a,  v' = v + Δt·((1-γ)·a + γ·a'),
    x' = x + Δt·v + Δt²·((½-β)·a + β·a').
    """

    c: float
    cv: float
    ca: float
    nu_v: float
    nu_a: float
    al_v: float
    al_a: float
    p_v: float
    p_a: float
    q_x: float
    q_v: float
    q_a: float
    q_ap: float
    A_d: float
    A_v: float
    A_a: float
    beta: float
    gamma: float


class Compiled:
    """Runs ``stepper``'s method on ``form`` in compiled chunks; states are the reference's.

    The loop works in a permuted DOF order: the free DOFs in band (RCM) order,
    then the prescribed ones, so that residual rows and band rows coincide.
    """

    def __init__(self, stepper: Integrator, form: LinearForm):
        self.stepper, self.form = stepper, form
        tab = stepper.table()
        self.table = np.array(tab, dtype=float)
        free, f = stepper.free, form
        J = (f.K + tab.cv * f.C + tab.ca * sps.diags(f.mass)).tocsr()
        pattern = (abs(f.K) + abs(f.C)).tocsr()[free][:, free] + sps.identity(len(free))
        order, self.lo, self.hi = banded.ordering(pattern)
        self.perm = np.concatenate([free[order], stepper.fixed]).astype(np.int64)
        self.nb = len(free)
        self.base = banded.to_band(J[self.perm][:, self.perm][: self.nb, : self.nb], self.lo, self.hi)
        self.lu = self.base.copy()
        if banded.factorise(self.lu, self.lo, self.hi) >= 0:
            raise IntegratorError(f"{stepper.name}: singular effective matrix")
        # K and C as bands over the free DOFs, and the few columns of the prescribed ones apart
        Kp, Cp = (A.tocsr()[self.perm][:, self.perm] for A in (f.K, f.C))
        nb = self.nb
        self.bands = tuple(banded.to_band(A[:nb, :nb], self.lo, self.hi) for A in (Kp, Cp))
        self.border = tuple(np.asarray(arr, dtype=dt) for A in (Kp, Cp) for B in [A[:nb, nb:].tocsc()]
                            for arr, dt in ((B.indptr, np.int64), (B.indices, np.int64), (B.data, float)))
        p = self.perm
        self.mass, self.f0, self.load, self.friction = (np.ascontiguousarray(a[p], dtype=float)
                                                        for a in (f.mass, f.f0, f.load, f.friction))
        where = np.empty_like(p)
        where[p] = np.arange(len(p))
        self.varying = where[np.asarray(f.varying_dofs, dtype=np.int64)]
        self.smooth = f.friction.any() or f.varying is not None
        # carried from chunk to chunk: the kept factors, [kept, saturated], the friction signs
        self.kept, self.flags, self.sgn = self.lu.copy(), np.zeros(2, dtype=np.int64), np.zeros(nb)

    def solver_state(self) -> dict[str, np.ndarray]:
        return {"compiled_kept": self.kept, "compiled_flags": self.flags, "compiled_sgn": self.sgn}

    def restore_solver_state(self, saved) -> None:
        if "compiled_kept" in saved and saved["compiled_kept"].shape == self.kept.shape:
            self.kept[:], self.flags[:], self.sgn[:] = (saved[k] for k in self.solver_state())

    def advance(self, s: State, steps: int) -> State:
        """``steps`` steps on from ``s``."""
        st, f, p = self.stepper, self.form, self.perm
        nv, nf = len(self.varying), len(st.fixed)
        times = st.t0 + (s.k + 1 + np.arange(steps)) * st.dt
        vg, vr = np.zeros((steps, nv)), np.zeros((steps, nv))
        if f.varying is not None:
            for i, t in enumerate(times - st.dt + self.table[0] * st.dt):  # at the stage times
                vg[i], vr[i] = f.varying(t)
        xp, vp, ap = (np.zeros((steps, nf)) for _ in range(3))
        if nf:
            for i, t in enumerate(times):
                xp[i], vp[i], ap[i] = st.system.motion(t)
        x, v, a = s.x[p], s.v[p], s.a[p]
        o = st.opts
        status, where, iters, dof = _advance(
            steps, x, v, a, self.table, st.dt, self.mass, *self.bands, *self.border, self.f0, self.load,
            self.friction, f.v_eps, self.varying, vg, vr, self.nb, xp, vp, ap,
            self.base, self.lu, self.lo, self.hi, self.smooth, self.kept, self.flags, self.sgn,
            o["newton_rtol"], o["newton_atol"], int(o["newton_max_iter"]))
        out = [np.empty_like(y) for y in (x, v, a)]
        for o_, y in zip(out, (x, v, a), strict=True):
            o_[p] = y
        if status:
            k = s.k + 1 + where
            what = {1: "Newton did not converge", 2: "non-finite state", 3: "singular effective matrix"}
            raise IntegratorError(f"{st.name} (compiled): {what[status]} at step {k} "
                                  f"(t = {st.t0 + k * st.dt:.6g} s), {describe(st.system, int(p[dof]))}")
        return State(float(times[-1]), *out, iterations=int(iters), k=s.k + steps)


REFRESH = Integrator.REFRESH
SATURATED = 20.0  # |v/v_eps| beyond which tanh is ±1 to double precision and its slope 0


@numba.njit(inline="always")
def _tanh(u):
    """tanh to within 4e-16 relative, from expm1: about half the cost of the libm tanh numba calls."""
    e = math.expm1(-2.0 * abs(u))
    t = -e / (2.0 + e)
    return t if u >= 0 else -t


@numba.njit(inline="always")
def _first_bad(y):
    for i in range(y.shape[0]):
        if not np.isfinite(y[i]):
            return i
    return 0


@numba.njit(inline="always")
def _stays_saturated(u, sign):
    """Friction at v*/v_eps = u is the constant r·sign: saturated, on the side of ``sign``
    (a sign of 0, never set, never passes)."""
    return abs(u) >= SATURATED and u * sign > 0


@numba.njit(inline="always")
def _residual(i, mass, Kb, Cb, f0, g, bor, yp, wp, ad):
    """Row i of M·a* + K·x* + C·v* + f0 - g, with ad = a* at i.  yp and wp hold x* and v* of
    the free DOFs padded by lo zeros in front, so that the band needs no bounds; ``bor`` holds
    the terms of the prescribed DOFs."""
    G = mass[i] * ad + f0[i] - g[i] + bor[i]
    for j in range(Kb.shape[1]):
        G += Kb[i, j] * yp[i + j] + Cb[i, j] * wp[i + j]
    return G


@numba.njit(inline="always")
def _update(i, d, x, v, a, dt, A_d, A_v, A_a, beta, gamma):
    a1 = A_d * d + A_v * v[i] + A_a * a[i]
    x[i] += dt * v[i] + dt * dt * ((0.5 - beta) * a[i] + beta * a1)
    v[i] += dt * ((1 - gamma) * a[i] + gamma * a1)
    a[i] = a1


@numba.njit(cache=True)
def _advance(steps, x, v, a, tab, dt, mass, Kb, Cb, kp, ki, kx, cp, ci, cx, f0, load, fric, v_eps,
             vdofs, vg, vr, nb, xp, vp, ap, base, lu0, lo, hi, smooth, lu, flags, sgn, rtol, atol, max_iter):
    """Advance (x, v, a), in the permuted order, in place.  Free DOFs are the first ``nb``.
    ``lu`` (kept factors), ``flags`` ([kept, saturated]) and ``sgn`` (friction signs) carry
    from call to call.  Returns (status, step, largest iteration count, DOF): status 0 ok,
    1 no Newton convergence, 2 non-finite, 3 singular matrix.

    Without friction one solve from d = 0 is exact, and it is fused with the
    residual (forward sweep) and the update (back sweep): one pass each way.
    """
    _, cv, ca, nu_v, nu_a, al_v, al_a, p_v, p_a = tab[0], tab[1], tab[2], tab[3], tab[4], tab[5], \
        tab[6], tab[7], tab[8]
    q_x, q_v, q_a, q_ap, A_d, A_v, A_a, beta, gamma = tab[9], tab[10], tab[11], tab[12], tab[13], \
        tab[14], tab[15], tab[16], tab[17]
    n = x.shape[0]
    tri = lo == 1 and hi == 1
    d = np.zeros(n)
    yp = np.zeros(nb + lo + hi)
    wp = np.zeros(nb + lo + hi)
    bor = np.zeros(nb)
    slope = np.zeros(nb)
    g = load.copy()
    r = fric.copy()
    b = np.empty(nb)
    saved = np.empty(nb)  # the residual, for a re-solve with refreshed factors
    kept, fresh = flags[0] != 0, False  # lu holds factors of an earlier tangent; factorised just now
    saturated = flags[1] != 0  # the last step's friction was all saturated (signs in sgn)
    worst = 0
    for k in range(steps):
        for j in range(vdofs.shape[0]):
            g[vdofs[j]] = load[vdofs[j]] + vg[k, j]
            r[vdofs[j]] = fric[vdofs[j]] + vr[k, j]
        for j in range(n - nb):
            i = nb + j
            d[i] = q_x * (xp[k, j] - x[i]) + q_v * v[i] + q_a * a[i] + q_ap * ap[k, j]
            for q in range(kp[j], kp[j + 1]):
                bor[ki[q]] += kx[q] * (x[i] + d[i])
            for q in range(cp[j], cp[j + 1]):
                bor[ci[q]] += cx[q] * (cv * d[i] + nu_v * v[i] + nu_a * a[i])
        direct = not smooth or saturated
        if direct:
            # One solve from d = 0 is exact without friction, and with friction that stays
            # saturated (a constant ±r): the residual is fused with the forward sweep, the back
            # sweep with the update (or, with friction, with the check that it stayed saturated).
            # Tridiagonal sweeps carry the neighbour in a register, not through memory: the chain
            # is then one multiply-add per row.  (Band entries outside the matrix are 0.)
            for i in range(nb):
                yp[lo + i] = x[i]
                wp[lo + i] = nu_v * v[i] + nu_a * a[i]
            carry = 0.0
            for i in range(nb):
                b[i] = -_residual(i, mass, Kb, Cb, f0, g, bor, yp, wp, al_v * v[i] + al_a * a[i]) \
                    - r[i] * sgn[i]
                if tri:
                    carry = b[i] - lu0[i, 0] * carry
                    b[i] = carry
                else:
                    banded.forward_row(lu0, lo, b, i)
            total = 0.0
            carry = 0.0
            for i in range(nb - 1, -1, -1):
                if tri:
                    carry = (b[i] - lu0[i, 2] * carry) * lu0[i, 1]
                    b[i] = carry
                else:
                    banded.back_row(lu0, lo, hi, b, i)
                if not smooth:
                    _update(i, b[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
                    total += a[i]
                elif r[i] != 0.0 and saturated:
                    saturated = _stays_saturated((cv * b[i] + wp[lo + i]) / v_eps, sgn[i])
            if smooth and saturated:
                for i in range(nb):
                    _update(i, b[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
                    total += a[i]
            worst = max(worst, 1)
        if smooth and not saturated:  # Newton
            for i in range(nb):
                d[i] = p_v * v[i] + p_a * a[i]
            converged = False
            last = np.inf
            for it in range(1, max_iter + 1):
                for i in range(nb):
                    yp[lo + i] = x[i] + d[i]
                    wp[lo + i] = cv * d[i] + nu_v * v[i] + nu_a * a[i]
                curved = False
                for i in range(nb):
                    G = _residual(i, mass, Kb, Cb, f0, g, bor, yp, wp, ca * d[i] + al_v * v[i] + al_a * a[i])
                    slope[i] = 0.0
                    if r[i] != 0.0:
                        u = wp[lo + i] / v_eps
                        th = 1.0 if u > 0 else -1.0
                        if abs(u) < SATURATED:
                            th = _tanh(u)
                            slope[i] = cv * r[i] / v_eps * (1.0 - th * th)
                            curved = True
                        G += r[i] * th
                    b[i] = -G
                if curved:
                    # Modified Newton, as the reference: the factors are kept across iterations
                    # and steps, and refreshed from the current tangent when contraction is slow.
                    if not kept:
                        if banded.factorise_shifted(lu, base, slope, lo, hi) >= 0:
                            return 3, k, worst, 0
                        kept, fresh = True, True
                    if not fresh:
                        for i in range(nb):
                            saved[i] = b[i]
                    banded.solve(lu, lo, hi, b)
                    size = 0.0
                    if not fresh:
                        for i in range(nb):
                            size = max(size, abs(b[i]))
                    if size > REFRESH * last and not fresh:
                        if banded.factorise_shifted(lu, base, slope, lo, hi) >= 0:
                            return 3, k, worst, 0
                        for i in range(nb):
                            b[i] = saved[i]
                        banded.solve(lu, lo, hi, b)
                    fresh = False
                else:
                    banded.solve(lu0, lo, hi, b)
                size = 0.0
                scale = 0.0
                for i in range(nb):
                    d[i] += b[i]
                    size = max(size, abs(b[i]))
                    scale = max(scale, abs(d[i]))
                if not np.isfinite(size):
                    return 2, k, worst, _first_bad(b)
                if not curved:  # all friction saturated: exact if it still is at the new velocities
                    converged = True
                    for i in range(nb):
                        if r[i] != 0.0 and not _stays_saturated((wp[lo + i] + cv * b[i]) / v_eps,
                                                                1.0 if wp[lo + i] > 0 else -1.0):
                            converged = False
                            break
                if converged or size <= rtol * scale + atol:
                    converged = True
                    worst = max(worst, it)
                    break
                last = size
            if not converged:
                return 1, k, worst, 0
            saturated = not curved  # then try the direct solve next step, with these signs
            total = 0.0
            for i in range(nb):
                if saturated and r[i] != 0.0:
                    sgn[i] = 1.0 if cv * b[i] + wp[lo + i] > 0 else -1.0
                _update(i, d[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
                total += a[i]
        for j in range(n - nb):
            i = nb + j
            x[i], v[i], a[i] = xp[k, j], vp[k, j], ap[k, j]
            for q in range(kp[j], kp[j + 1]):
                bor[ki[q]] = 0.0
            for q in range(cp[j], cp[j + 1]):
                bor[ci[q]] = 0.0
        if not np.isfinite(total):
            return 2, k, worst, _first_bad(a)
    flags[0], flags[1] = kept, saturated
    return 0, steps, worst, 0
