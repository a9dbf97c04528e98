"""The element loop's compiled code: strains, the assembled tangent and the stepping loop.

``_elem`` is the law's element evaluator: ``elements.element_loop`` binds it (a copy of these
functions with their own globals, or a generated module in the user cache that imports the
helpers from here), so that numba inlines the law's kernels.
"""

from __future__ import annotations

import numba
import numpy as np

from integrators.terms import (  # noqa: F401  (the names a generated loop module imports from here)
    REFRESH,
    _correct,
    _curve,
    _drive_forces,
    _first_bad,
    _kept_bound,
    _predict,
    _refactor,
    _small,
    _smooth,
    _solve_kept,
    _solve_kept_saving,
    _source_force,
    _undo,
    _update,
)


def _elem(e, r, l, p, fe, Ke, Ce, tangents):  # replaced per law in the loops' globals
    raise NotImplementedError


@numba.njit(inline="always")
def _strains(e, edofs, eloc, eps0, y, w, eps, rate):
    for j in range(eloc.shape[1]):
        eps[j] = eps0[e, j]
        rate[j] = 0.0
        for c in range(edofs.shape[1]):
            q = edofs[e, c]
            if q >= 0:
                eps[j] += eloc[e, j, c] * y[q]
                rate[j] += eloc[e, j, c] * w[q]


def _assemble(jb, mass, ca, cv, nb, lo, edofs, eloc, eps0, y, w, l, params):
    """The effective tangent ca·M + Eᵀ·(∂f/∂ε + cv·∂f/∂ε̇)·E over the free DOFs, in band storage."""
    size, width = eloc.shape[1], edofs.shape[1]
    eps, rate, fe = np.zeros(size), np.zeros(size), np.zeros(size)
    Ke, Ce = np.zeros((size, size)), np.zeros((size, size))
    jb[:, :] = 0.0
    for i in range(nb):
        jb[i, lo] = ca * mass[i]
    for e in range(edofs.shape[0]):
        _strains(e, edofs, eloc, eps0, y, w, eps, rate)
        _elem(eps, rate, l, params, fe, Ke, Ce, True)
        for ci in range(width):
            i = edofs[e, ci]
            if i < 0 or i >= nb:
                continue
            for cj in range(width):
                j = edofs[e, cj]
                if j < 0 or j >= nb:
                    continue
                s = 0.0
                for p in range(size):
                    if eloc[e, p, ci] == 0.0:
                        continue
                    for q in range(size):
                        s += eloc[e, p, ci] * (Ke[p, q] + cv * Ce[p, q]) * eloc[e, q, cj]
                jb[i, lo + j - i] += s


def _advance_elements(steps, x, v, a, tab, dt, mass, external, load, fric, v_eps, vdofs, vg, vr,
                      speeds, has_curve, curves, hold, beyond, dkind, dsrc, drows, dstat, rank1, dpar,
                      nb, xp, vp, ap, edofs, eloc, eps0, l, params, constant, jb, lo, hi, lu, flags, z,
                      bound, rtol, atol, max_iter, keep_steps):
    """Advance (x, v, a), in the permuted order, in place; returns as ``compiled._advance``.
    ``lu`` (kept factors), ``flags`` ([kept, tangent assembled, the factors' age in steps]),
    ``z``, ``bound`` (terms._kept_bound of the kept factors) and ``jb`` (the assembled tangent)
    carry from call to call."""
    _, cv, ca, nu_v, nu_a, al_v, al_a, p_v, p_a = tab[0], tab[1], tab[2], tab[3], tab[4], tab[5], \
        tab[6], tab[7], tab[8]
    q_x, q_v, q_a, q_ap, A_d, A_v, A_a, beta, gamma = tab[9], tab[10], tab[11], tab[12], tab[13], \
        tab[14], tab[15], tab[16], tab[17]
    n = x.shape[0]
    size, width = eloc.shape[1], edofs.shape[1]
    d = np.zeros(n)
    y = np.zeros(n)
    w = np.zeros(n)
    slope = np.zeros(nb)
    col = np.zeros(nb)
    g = load.copy()
    r = fric.copy()
    b = np.empty(nb)
    saved = np.empty(nb)
    eps, rate, fe = np.zeros(size), np.zeros(size), np.zeros(size)
    Ke, Ce = np.zeros((size, size)), np.zeros((size, size))
    kept, fresh = flags[0] != 0, False
    assembled = flags[1] != 0
    age = flags[2]  # refreshed after ``keep_steps``, as the reference
    nu = bound[0]
    worst = 0
    for k in range(steps):
        for j in range(vdofs.shape[0]):
            g[vdofs[j]] = load[vdofs[j]] + vg[k, j]
            r[vdofs[j]] = fric[vdofs[j]] + vr[k, j]
        for j in range(n - nb):
            i = nb + j
            d[i] = q_x * (xp[k, j] - x[i]) + q_v * v[i] + q_a * a[i] + q_ap * ap[k, j]
        scale = _predict(nb, d, v, a, p_v, p_a)
        converged = False
        last = np.inf
        if age >= keep_steps:
            kept = False
        for it in range(1, max_iter + 1):
            tol = rtol * scale + atol  # for the correction of the iterate d (as the reference)
            for i in range(n):
                y[i] = x[i] + d[i]
                w[i] = cv * d[i] + nu_v * v[i] + nu_a * a[i]
            for i in range(nb):  # -(M·a* - external - g), the element forces added below
                b[i] = -(mass[i] * (ca * d[i] + al_v * v[i] + al_a * a[i]) - external[i] - g[i])
            for e in range(edofs.shape[0]):
                _strains(e, edofs, eloc, eps0, y, w, eps, rate)
                _elem(eps, rate, l, params, fe, Ke, Ce, False)
                for c in range(width):
                    i = edofs[e, c]
                    if i < 0 or i >= nb:
                        continue
                    s = 0.0
                    for j in range(size):
                        s += eloc[e, j, c] * fe[j]
                    b[i] -= s
            for i in range(nb):  # running resistance, as in compiled._advance
                slope[i] = 0.0
                if r[i] != 0.0 or has_curve[i]:
                    R, dc = r[i], 0.0
                    if has_curve[i]:
                        c_, dc = _curve(speeds, curves, i, abs(w[i]))
                        R += c_
                    F, slope[i], _ = _smooth(w[i], R, dc, v_eps, cv)
                    b[i] -= F
            if dkind != 0:
                _drive_forces(dkind, dsrc, drows, dstat, dpar[k], y[dsrc], w[dsrc], cv, b, slope, col)
            if not kept:
                if not (constant and assembled):
                    _assemble(jb, mass, ca, cv, nb, lo, edofs, eloc, eps0, y, w, l, params)
                    assembled = True
                if not _refactor(lu, jb, slope, lo, hi, col, z, rank1):
                    return 3, k, worst, 0
                kept, fresh, age = True, True, 0
                nu = _kept_bound(np.inf, lu, jb, slope, lo, hi, z, dsrc, rank1)
            elif _small(b, nu, tol):  # its correction is within tol, proved without it (compiled.py)
                converged = True
                worst = max(worst, it - 1)
                break
            size_ = _solve_kept_saving(lu, lo, hi, b, saved, not fresh, z, dsrc, rank1)
            refreshed = size_ > tol and size_ > REFRESH * last and not fresh
            if refreshed:
                if not constant:
                    _assemble(jb, mass, ca, cv, nb, lo, edofs, eloc, eps0, y, w, l, params)
                if not _refactor(lu, jb, slope, lo, hi, col, z, rank1):
                    return 3, k, worst, 0
                age = 0
                nu = _kept_bound(np.inf, lu, jb, slope, lo, hi, z, dsrc, rank1)
                for i in range(nb):
                    b[i] = saved[i]
                _solve_kept(lu, lo, hi, b, z, dsrc, rank1)
            fresh = False
            size_, scale = _correct(nb, d, b)
            if not np.isfinite(size_):
                return 2, k, worst, _first_bad(b)
            if not refreshed and size_ <= tol:  # the reference stops before this correction
                _undo(nb, d, b)
                converged = True
                worst = max(worst, it - 1)
                break
            last = size_
        if not converged:
            return 1, k, worst, 0
        total = 0.0
        for i in range(nb):
            _update(i, d[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
            total += a[i]
        for j in range(n - nb):
            i = nb + j
            x[i], v[i], a[i] = xp[k, j], vp[k, j], ap[k, j]
        age += 1
        if not np.isfinite(total):
            return 2, k, worst, _first_bad(a)
    flags[0], flags[1], flags[2], bound[0] = kept, assembled, age, nu
    return 0, steps, worst, 0

