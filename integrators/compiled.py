"""The fixed-step methods compiled: whole steps run in numba, without returning to Python.

For systems in the explicit form of ``LinearForm`` (constant M, C, K plus smoothed Coulomb
friction on some DOFs), every one-step method of the registry reduces to a table of scalar
coefficients (``Table``), and one compiled loop runs them all.  The Python step over the same
table (``integrators.table``) is the reference; the tests hold the two to 1e-10.

Solve: the effective matrix is factorised once (banded, see ``banded``).  With friction its
diagonal changes with the velocity: modified Newton keeps the factors of an earlier tangent
(``kslope`` its friction part), across iterations and steps, refreshed by the reference's
rule (``REFRESH``, ``KEEP``); they live on the ``Compiled`` object, so that the chunks between
samples do not change the arithmetic, and go into checkpoints.  Later iterations of a stage
evaluate only the friction again.  Newton stops, as the reference, at the first iterate whose
correction is within the tolerance, proved without the solve when it can: a bound on |T⁻¹|
(``terms.kept_bound``) times the residual, or times a bound on the residual from the tanh's
Taylor remainder (``passes.correct_bounded``).  The passes over the rows are small compiled
functions of their own (``rows``): inside one large function LLVM compiled some of them several
times slower.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sps

from beltlab.integrators import banded, first_class
from beltlab.integrators.base import Integrator, IntegratorError, State
from beltlab.integrators.direct import direct_wide, down_penta, down_tri, up_saturated, up_update, update_all
from beltlab.integrators.inputs import ChunkInputs
from beltlab.integrators.passes import correct, correct_bounded, first_bad, predict, undo, within_tol
from beltlab.integrators.rows import (
    all_constant,
    friction_swept,
    linear_narrow,
    newton_update,
    solve_correct_ahead,
    stage_rows,
    stage_rows_again,
    stage_rows_narrow,
)
from beltlab.integrators.table import Table  # noqa: F401  (the methods' coefficients, re-exported)
from beltlab.integrators.terms import (
    REFRESH,
    NodeTerms,
    add_source_forces,
    chunk_start,
    chunk_state,
    curve_tables,
    inverse_bound,
    kept_bound,
    refactor,
    solve_kept,
    solve_kept_saving,
    source_terms,
)


@dataclass(frozen=True, kw_only=True)
class LinearForm(NodeTerms):
    """M·a = g(t) - K·x - C·v - f0 - (r(t) + c(|v|))·tanh(v/v_eps) + F(t, x_s, v_s), M diagonal.

    ``load`` (g) and ``friction`` (r) are constant vectors plus
    ``varying(t) -> (dg, dr)`` on the DOFs ``varying_dofs``.  ``curves`` (n_dof × K, or None)
    tabulate c_i against ``speeds`` (K, from 0): linear in |v| between them, held beyond.
    ``source`` (or None) is a ``sources.SourceTerm``: forces on a few DOFs that depend on the
    state of one source DOF s, given by its compiled kernel, with its constants and its
    time-dependent numbers ``params(t)``.  Each of these functions of time may
    take an array of times in one call (``vectorized = True``: see ``inputs._at_times``).
    """

    mass: np.ndarray
    K: sps.csr_matrix
    C: sps.csr_matrix
    f0: np.ndarray


class Compiled:
    """Runs ``stepper``'s method on ``form`` in compiled chunks; states are the reference's.

    The loop works in a permuted DOF order: the free DOFs in band (RCM) order,
    then the prescribed ones, so that residual rows and band rows coincide.
    """

    def __init__(self, stepper: Integrator, form: LinearForm):
        self.stepper, self.form, self.run = stepper, form, None
        self.inputs = ChunkInputs(self)
        tab = stepper.table()
        self.table = np.array(tab, dtype=float)
        free, f = stepper.free, form
        nb, n = len(free), f.K.shape[0]
        # K's and C's entries numbered free DOFs first, then the prescribed ones
        first = banded.renumbering(np.concatenate([free, stepper.fixed]), n)
        KC = [banded.entries(A, first) for A in (f.K, f.C)]
        # the free DOFs' pattern (explicit zeros left out), with its diagonal
        r, c, d = (np.concatenate([e[i] for e in KC]) for i in range(3))
        keep, diag = (r < nb) & (c < nb) & (d != 0), np.arange(nb)
        r, c = np.concatenate([r[keep], diag]), np.concatenate([c[keep], diag])
        order, self.lo, self.hi = banded.ordering(sps.csr_matrix((np.ones(len(r)), (r, c)), shape=(nb, nb)))
        self.perm = p = np.concatenate([free[order], stepper.fixed]).astype(np.int64)
        self.nb, where = nb, banded.renumbering(p, n)
        # K and C as bands over the free DOFs, and the few columns of the prescribed ones apart
        bands, border = [], []
        band_order = np.concatenate([banded.renumbering(order, nb), np.arange(nb, n)])
        for r, c, d in KC:
            r, c = band_order[r], band_order[c]
            inner, rim = (r < nb) & (c < nb), (r < nb) & (c >= nb)
            bands.append(banded.band(r[inner], c[inner], d[inner], nb, self.lo, self.hi))
            B = sps.csc_matrix((d[rim], (r[rim], c[rim] - nb)), shape=(nb, n - nb))
            border += [B.indptr.astype(np.int64), B.indices.astype(np.int64), B.data.astype(float)]
        self.bands, self.border = tuple(bands), tuple(border)
        self.mass, self.f0, self.load, self.friction = (np.ascontiguousarray(a[p], dtype=float)
                                                        for a in (f.mass, f.f0, f.load, f.friction))
        self.base = bands[0] + tab.cv * bands[1]  # K + cv·C + ca·M, entry by entry as a sparse sum
        self.base[:, self.lo] += tab.ca * self.mass[:nb]
        self.lu = self.base.copy()
        if banded.factorise(self.lu, self.lo, self.hi) >= 0:
            raise IntegratorError(f"{stepper.name}: singular effective matrix")
        self.varying = where[np.asarray(f.varying_dofs, dtype=np.int64)]
        self.curve = curve_tables(self.nb, f, p)
        self.source = source_terms(self.nb, f.source, where)
        self.smooth = bool(f.friction.any() or f.varying is not None or self.curve[1].any()
                           or self.source[0])
        # carried from chunk to chunk: the kept factors, [kept, saturated, their age in steps], the
        # friction signs and, for a source term that couples its source into other rows, the kept
        # rank-one correction
        self.kept, self.flags, self.sgn = self.lu.copy(), np.zeros(3, dtype=np.int64), np.zeros(nb)
        self.z = np.zeros(nb)
        self.kslope = np.zeros(nb)  # the friction's tangent in the kept factors
        self.nu0 = inverse_bound(self.lu, self.base, np.zeros(nb), self.lo, self.hi)  # ||base⁻¹||∞ at most

    def solver_state(self) -> dict[str, np.ndarray]:
        return {"compiled_kept": self.kept, "compiled_flags": self.flags, "compiled_sgn": self.sgn,
                "compiled_z": self.z, "compiled_kslope": self.kslope, **banded.FACTORS}

    def restore_solver_state(self, saved) -> None:
        if "compiled_kept" in saved and saved["compiled_kept"].shape == self.kept.shape:
            self.kept[:], self.sgn[:] = saved["compiled_kept"], saved["compiled_sgn"]
            flags = saved["compiled_flags"]
            self.flags[:] = 0  # (older checkpoints: no age, the factors count as new)
            self.flags[: len(flags)] = flags
            if "compiled_z" in saved:
                self.z[:] = saved["compiled_z"]
            if "compiled_kslope" in saved:
                self.kslope[:] = saved["compiled_kslope"]
            else:  # an older checkpoint: the kept factors' tangent is unknown, so factorise afresh
                self.flags[0] = 0
            if not banded.factors_current(saved):
                self.flags[0] = 0

    def advance(self, s: State, steps: int) -> State:
        """``steps`` steps on from ``s``."""
        st, f, p = self.stepper, self.form, self.perm
        times, vg, vr, dpar, xp, vp, ap = self.inputs(s, steps)
        x, v, a = chunk_start(s, p)
        ahead = tuple(np.empty_like(x) for _ in range(4))  # the state ahead (see rows.solve_correct_ahead)
        nt = st.newton  # the one Newton's tolerances
        args = (steps, (x, v, a), ahead, (self.table, st.dt), (self.mass, *self.bands, self.f0, self.nb),
                (*self.border, xp, vp, ap), (self.load, self.varying, vg, vr),
                (self.friction, f.v_eps, *self.curve), (*self.source, dpar),
                (self.base, self.lu, self.lo, self.hi, self.smooth, self.kept, self.flags, self.sgn, self.z,
                 self.kslope, self.nu0), (nt.rtol, nt.atol, nt.max_iter, nt.KEEP))
        if self.run is None:  # (the arguments' types are the same from chunk to chunk)
            self.run = first_class.entry(_advance, args)
        status, where, iters, dof, flipped = self.run(*args)
        xva = ahead[:3] if flipped else (x, v, a)
        return chunk_state(self, s, steps, times, xva, status, where, iters, dof)


@numba.njit(cache=True)
def _advance(steps, state, ahead, method, linear, prescribed, loads, node, source, solver, newton):
    """Advance ``state`` (x, v, a), in the permuted order; free DOFs are the first ``nb``.  The
    groups: ``ahead`` (xn, vn, an, dn), ``method`` (the table, dt), ``linear`` (mass, the K and C
    bands, f0, nb), ``prescribed`` (the border columns kp, ki, kx, cp, ci, cx of K and C, and the
    prescribed DOFs' xp, vp, ap), ``loads`` (load, the varying DOFs, their load and friction rows),
    ``node`` (friction, v_eps and the speed curves: speeds, has_curve, curves, hold, beyond),
    ``source`` (has_src, its kernel, source row, rows, constants, rank1, its params rows), ``solver``
    (base, lu0, lo, hi, smooth, lu, flags, sgn, z, kslope, nu0) and ``newton`` (rtol, atol,
    max_iter, keep_steps).  ``lu`` (kept
    factors), ``flags`` ([kept, saturated, their age]), ``sgn`` (friction signs), ``z`` (the kept
    rank-one column of a source term) and ``kslope`` (the friction's tangent in the kept factors)
    carry from call to call.  Returns (status, step, largest iteration count, DOF, flipped):
    status 0 ok, 1 no Newton convergence, 2 non-finite, 3 singular matrix; the state is in
    (xn, vn, an) if flipped, else in (x, v, a).  Without friction one solve from d = 0 is exact,
    fused with the residual (forward sweep) and the update (back sweep): one pass each way."""
    x, v, a = state
    xn, vn, an, dn = ahead
    tab, dt = method
    mass, Kb, Cb, f0, nb = linear
    kp, ki, kx, cp, ci, cx, xp, vp, ap = prescribed
    load, vdofs, vg, vr = loads
    fric, v_eps, speeds, has_curve, curves, hold, beyond = node
    has_src, skern, dsrc, drows, dstat, rank1, dpar = source
    base, lu0, lo, hi, smooth, lu, flags, sgn, z, kslope, nu0 = solver
    rtol, atol, max_iter, keep_steps = newton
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
    col = np.zeros(nb)  # a source term's coupling of its source into the other rows (the tangent's column)
    g = load.copy()
    r = fric.copy()
    b = np.empty(nb)
    saved = np.empty(nb)  # the residual, for a re-solve with refreshed factors
    kept, fresh = flags[0] != 0, False  # lu holds factors of an earlier tangent; factorised just now
    age = flags[2]  # steps since they were made: refreshed after ``keep_steps``, as the reference
    nu = kept_bound(nu0, lu, base, kslope, lo, hi, z, dsrc, rank1)  # ||their tangent's inverse||∞ at most
    saturated = flags[1] != 0  # the last step's friction was all saturated (signs in sgn)
    any_curve = False  # loop-invariant: the rows' tests cost nothing without speed curves
    for i in range(nb):
        any_curve = any_curve or has_curve[i]
    narrow = (lo == 1 and hi == 1) or (lo == 2 and hi == 2)
    lw, dg, up = lu0[:, :lo].copy(), lu0[:, lo].copy(), lu0[:, lo + 1:].copy()  # the factors' columns
    force = np.zeros(nb)  # the friction at the last Newton iterate, and the tangent of the solve's matrix
    zero = np.zeros(nb)
    used_kept = False
    # f0 - g + the saturated friction (r + held curve)·sign, and the prescribed DOFs' terms during
    # a step: the constant part of the narrow direct step's rows
    c0 = np.empty(nb)
    for i in range(nb):
        c0[i] = f0[i] - g[i] + (r[i] + hold[i]) * sgn[i]
    taylor = not has_src and not any_curve  # the residual after a correction has a cheap bound
    # the groups the passes take (see rows); the state's arrays swap, so they are grouped per call
    rows = (mass, Kb, Cb, f0, g, bor)
    fr = (r, has_curve, any_curve, speeds, curves, beyond, v_eps)
    stage = (cv, ca, nu_v, nu_a, al_v, al_a)
    update = (dt, A_d, A_v, A_a, beta, gamma, p_v, p_a)
    signs = (hold, sgn, c0)
    out = (b, slope, force)
    flipped, bad_ahead, scale_ahead = False, False, 0.0  # (updates made ahead swap the arrays)
    predicted, scale = False, 0.0  # whether d holds this stage's prediction (and its largest |d|)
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
        direct = not smooth or (saturated and not has_src)
        if direct and narrow:
            # the two narrow bands in registers (see direct.down_tri): the same solve, leaner
            for j in range(vdofs.shape[0]):
                q = vdofs[j]
                c0[q] = f0[q] - g[q] + (r[q] + hold[q]) * sgn[q]
            for j in range(n - nb):
                for q in range(kp[j], kp[j + 1]):
                    c0[ki[q]] = f0[ki[q]] - g[ki[q]] + (r[ki[q]] + hold[ki[q]]) * sgn[ki[q]] + bor[ki[q]]
                for q in range(cp[j], cp[j + 1]):
                    c0[ci[q]] = f0[ci[q]] - g[ci[q]] + (r[ci[q]] + hold[ci[q]]) * sgn[ci[q]] + bor[ci[q]]
            if tri:
                down_tri(nb, x, v, a, mass, c0, Kb, Cb, lw, stage, b)
            else:
                down_penta(nb, x, v, a, mass, c0, Kb, Cb, lw, stage, b)
            if not smooth:
                bad = up_update(hi, nb, dg, up, b, x, v, a, update)
            else:
                # (the update made ahead in this back sweep, as in Newton's, ran 3x slower: its own pass)
                saturated = up_saturated(hi, nb, dg, up, b, (x, v, a), stage, fr, sgn)
                if saturated:
                    bad = update_all(nb, b, x, v, a, update)
            for j in range(n - nb):
                for q in range(kp[j], kp[j + 1]):
                    c0[ki[q]] = f0[ki[q]] - g[ki[q]] + (r[ki[q]] + hold[ki[q]]) * sgn[ki[q]]
                for q in range(cp[j], cp[j + 1]):
                    c0[ci[q]] = f0[ci[q]] - g[ci[q]] + (r[ci[q]] + hold[ci[q]]) * sgn[ci[q]]
            worst = max(worst, 1)
        elif direct:
            stays, bad = direct_wide(nb, (lo, hi), (x, v, a), rows, (yp, wp), lu0, fr, signs, smooth, stage,
                                     b, update)
            saturated = stays if smooth else saturated
            worst = max(worst, 1)
        predicted = predicted and not (direct and (saturated or not smooth))
        if smooth and direct and saturated and age >= keep_steps:
            lu[:, :] = lu0  # the reference refreshes now, at its prediction (if saturated, lu0)
            kslope[:], nu, kept, age = 0.0, nu0, True, 0
        if smooth and not (direct and saturated):  # Newton (its passes: small functions, see rows)
            kept = kept and age < keep_steps
            if not predicted:
                scale = predict(nb, d, v, a, p_v, p_a)
            converged, last = False, np.inf
            for it in range(1, max_iter + 1):
                tol = rtol * scale + atol  # for the correction of the iterate d (as the reference)
                swept = small = False  # swept: the kept factors' forward sweep made in the friction's pass
                if it == 1 and narrow and kept and taylor:
                    linear_narrow(hi, nb, lo, (x, v, a), d, rows, wp, stage, b)
                    curved, small = friction_swept(hi, nb, lo, lu, wp, fr, cv, out, saved, nu, tol)
                    swept = True
                elif it == 1 and narrow and not has_src:
                    curved = stage_rows_narrow(hi, nb, lo, (x, v, a), d, rows, wp, fr, stage, out)
                elif it == 1 or has_src:
                    curved = stage_rows(nb, lo, (x, v, a), d, rows, yp, wp, fr, stage, out)
                else:  # the friction alone: the linear rows' part of the residual follows from the solve
                    curved = stage_rows_again(nb, lo, (x, v, a), d, wp, fr, stage,
                                               kslope if used_kept else zero, out)
                if has_src:  # the source term's forces and their tangent (the source's column)
                    add_source_forces(skern, dsrc, drows, dstat, dpar[k], yp[lo + dsrc], wp[lo + dsrc], cv, b,
                                  slope, col)
                    curved = True
                refreshed = fused = False
                if curved:
                    # Modified Newton, as the reference: the factors are kept across iterations
                    # and steps, and refreshed from the current tangent when contraction is slow.
                    if not kept:
                        if not refactor(lu, base, slope, lo, hi, col, z, rank1):
                            return 3, k, worst, 0, flipped
                        kslope[:] = slope
                        nu = kept_bound(nu0, lu, base, slope, lo, hi, z, dsrc, rank1)
                        kept, fresh, age = True, True, 0
                    elif small if swept else within_tol(b, nu, tol):  # its correction is within tol, proved
                        b[:] = 0.0
                        converged = True
                        worst = max(worst, it - 1)
                        break
                    if it == 1 and taylor and narrow and not rank1:  # one pass each way, the update ahead
                        size, after, residual, bad_ahead, scale_ahead = solve_correct_ahead(
                            hi, nb, lu, swept, b, d, (slope, kslope), fr, cv, (x, v, a), (xn, vn, an, dn),
                            update)
                        fused = True
                    else:
                        size = solve_kept_saving(lu, lo, hi, b, saved, not fresh and it > 1, z, dsrc, rank1)
                    if size > tol and size > REFRESH * last and not fresh:
                        if not refactor(lu, base, slope, lo, hi, col, z, rank1):
                            return 3, k, worst, 0, flipped
                        kslope[:] = slope
                        nu = kept_bound(nu0, lu, base, slope, lo, hi, z, dsrc, rank1)
                        age = 0
                        b[:] = saved
                        solve_kept(lu, lo, hi, b, z, dsrc, rank1)
                        refreshed = True
                    fresh = False
                    used_kept = True
                else:
                    if swept:  # the residual, without the kept factors' sweep
                        b[:] = saved
                    banded.solve(lu0, lo, hi, b)
                    used_kept = False
                if taylor and used_kept and not fused:  # and a bound on the next residual (Taylor)
                    size, after, residual = correct_bounded(nb, d, b, slope, kslope, r, v_eps, cv)
                elif not fused:  # (fused: corrected, and the residual bounded, in the solve's back sweep)
                    (size, after), residual = correct(nb, d, b), np.inf
                if not np.isfinite(size):
                    return 2, k, worst, first_bad(b), flipped
                if not refreshed and size <= tol:  # the reference stops before this correction
                    undo(nb, d, b)
                    converged, fused = True, False
                    worst = max(worst, it - 1)
                    break
                scale = after  # (the reference tests this correction at one iteration more)
                if it < max_iter and not curved:  # all friction constant: exact if it still is
                    converged = all_constant(nb, lo, wp, b, cv, r, has_curve, v_eps, beyond)
                if converged or (it < max_iter and nu > 0.0 and nu * residual <= rtol * scale + atol):
                    converged = True  # exact, or the next correction is within tol (proved without it)
                    worst = max(worst, it)
                    break
                last = size
            if not converged:
                return 1, k, worst, 0, flipped
            saturated = not curved  # then try the direct solve next step, with these signs
            if fused:  # the update made ahead: its arrays are the state now
                x, v, a, d, xn, vn, an, dn = xn, vn, an, dn, x, v, a, d
                flipped, bad, scale = not flipped, bad_ahead, scale_ahead
            else:
                bad, scale = newton_update(nb, lo, saturated, d, b, wp, cv, fr, signs, rows, (x, v, a),
                                                update)
            predicted = True  # d holds the next stage's prediction
        for j in range(n - nb):
            i = nb + j
            x[i], v[i], a[i] = xp[k, j], vp[k, j], ap[k, j]
            for q in range(kp[j], kp[j + 1]):
                bor[ki[q]] = 0.0
            for q in range(cp[j], cp[j + 1]):
                bor[ci[q]] = 0.0
        age += 1
        if bad:
            return 2, k, worst, first_bad(a), flipped
    flags[0], flags[1], flags[2] = kept, saturated, age
    return 0, steps, worst, 0, flipped
