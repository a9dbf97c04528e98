"""The small compiled pieces the loops share: the smoothed friction and its speed curves, the
drive forces of one source DOF, the kept factors with a rank-one column, the residual row and
the Newmark-form update (inlined into ``compiled._advance`` and ``elements_loop``)."""

from __future__ import annotations

import math

import numba
import numpy as np

from integrators import banded
from integrators.base import IntegratorError, State, describe
from integrators.newton import Newton

# Kinds of a drive force (see ``_source_force``): how the forces depend on the source DOF.
PI, TABLE, COUPLING = 1, 2, 3
KINDS = {"pi": PI, "table": TABLE, "coupling": COUPLING}


REFRESH = Newton.REFRESH  # the one Newton's refresh rule
SATURATED = 20.0  # |v/v_eps| beyond which tanh is ±1 to double precision and its slope 0


# tanh(z) = z + z·s·P(s)/Q(s), s = z², for |z| < 0.625 (the rational form of Cephes' tanh)
_TP0, _TP1, _TP2 = -9.64399179425052238628e-1, -9.92877231001918586564e1, -1.61468768441708447952e3
_TQ0, _TQ1, _TQ2 = 1.12811678491632931402e2, 2.23548839060100448583e3, 4.84406305325125486048e3


@numba.njit(inline="always")
def _tanh(u):
    """tanh to within 4e-16 relative: z itself below 1e-8, a rational form below 0.625, from
    expm1 above (at a third to a half of the cost of the libm tanh numba calls)."""
    z = abs(u)
    if z < 1e-8:  # tanh(z) = z·(1 - z²/3 ...) is z to double precision; and no denormal squares
        t = z
    elif z < 0.625:
        s = z * z
        t = z + z * s * ((_TP0 * s + _TP1) * s + _TP2) / (((s + _TQ0) * s + _TQ1) * s + _TQ2)
    else:
        e = math.expm1(-2.0 * z)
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
def _constant(w, sign, v_eps, beyond):
    """The resistance at velocity w is constant: saturated on the side of ``sign`` and, with a
    speed curve, at or beyond its last speed ``beyond`` (where the curve is held)."""
    return _stays_saturated(w / v_eps, sign) and abs(w) >= beyond


@numba.njit(cache=True)
def _curve(speeds, curves, i, u):
    """(c_i(u), dc_i/du) at u = |v| >= 0: linear between the speeds, held beyond the last
    (``NodalFriction.curve``)."""
    K = speeds.shape[0]
    if u >= speeds[K - 1]:
        return curves[i, K - 1], 0.0
    k = 0
    while k < K - 2 and speeds[k + 1] <= u:
        k += 1
    lo, hi = curves[i, k], curves[i, k + 1]
    slope = (hi - lo) / (speeds[k + 1] - speeds[k])
    return lo + slope * (u - speeds[k]), slope


@numba.njit(cache=True)
def _source_force(kind, j, xs, vs, st, par, m):
    """(F, dF/dx_s, dF/dv_s) of the j-th of the m DOFs a drive force acts on, at the source
    state (xs, vs).  Kinds, with their constants ``st`` and time-dependent ``par``:

    PI: st = (kp, ki, share_1..m, limit_1..m), par = (x_ref, v_ref, on_1..m);
        u = kp·(v_ref - vs) + ki·(x_ref - xs), F_j = on_j·limit_j·tanh(share_j·u/limit_j)
        (share_j·u for an infinite limit).
    TABLE: st = (ratio, eta, w_1..K, T_1..K): F = eta·T(vs·ratio)·ratio, T linear between the
        points, the first held below 0, the last segment continued beyond.
    COUPLING: st = (gain, k), par = (v_m, scale): F = scale·k·tanh(gain·(v_m - vs)/v_m).
    """
    if kind == PI:
        kp, ki, share, limit = st[0], st[1], st[2 + j], st[2 + m + j]
        on = par[2 + j]
        a = share * (kp * (par[1] - vs) + ki * (par[0] - xs))
        if math.isinf(limit):
            F, dFa = a, 1.0
        else:
            th = math.tanh(a / limit)
            F, dFa = limit * th, 1.0 - th * th
        s = on * dFa * share
        return on * F, -ki * s, -kp * s
    if kind == TABLE:
        ratio, eta = st[0], st[1]
        K = (st.shape[0] - 2) // 2
        wm = vs * ratio
        if wm <= 0:
            return eta * st[2 + K] * ratio, 0.0, 0.0
        k = -1
        while k + 1 < K and st[2 + k + 1] <= wm:
            k += 1
        k = min(k, K - 2)
        q = k if k >= 0 else K - 1  # below the first point: from the last one, as numpy's T[-1]
        s = k if k >= 0 else K - 2
        slope = (st[2 + K + s + 1] - st[2 + K + s]) / (st[2 + s + 1] - st[2 + s])
        return eta * (st[2 + K + q] + slope * (wm - st[2 + q])) * ratio, 0.0, eta * slope * ratio * ratio
    # COUPLING
    gain, k = st[0], st[1]
    vm, scale = par[0], par[1]
    th = math.tanh(gain * (vm - vs) / vm)
    return scale * k * th, 0.0, -scale * k * (1.0 - th * th) * gain / vm


@numba.njit(inline="always")
def _drive_forces(dkind, dsrc, drows, dstat, par, xs, vs, cv, b, slope, col):
    """Add the drives' forces of one source DOF to the residual ``b`` and their tangent to the
    diagonal ``slope`` (at the source) or the kept column ``col`` (elsewhere)."""
    for j in range(drows.shape[0]):
        F, Fx, Fv = _source_force(dkind, j, xs, vs, dstat, par, drows.shape[0])
        i = drows[j]
        b[i] += F
        if i == dsrc:
            slope[i] -= Fx + cv * Fv
        else:
            col[i] = -(Fx + cv * Fv)


@numba.njit(inline="always")
def _refactor(lu, base, slope, lo, hi, col, z, rank1):
    """Factors of base + diag(slope), and for a drive coupling its source into other rows the
    kept rank-one column z = (those factors)⁻¹·col.  False for a zero pivot."""
    if banded.factorise_shifted(lu, base, slope, lo, hi) >= 0:
        return False
    if rank1:
        for i in range(z.shape[0]):
            z[i] = col[i]
        banded.solve(lu, lo, hi, z)
    return True


@numba.njit(inline="always")
def _solve_kept(lu, lo, hi, b, z, src, rank1):
    """Solve with the kept tangent B + col·e_srcᵀ (Sherman–Morrison with z = B⁻¹·col)."""
    banded.solve(lu, lo, hi, b)
    if rank1:
        f = b[src] / (1.0 + z[src])
        for i in range(b.shape[0]):
            b[i] -= f * z[i]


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


def chunk_inputs(loop, s: State, steps: int):
    """The time-dependent inputs of a compiled loop's ``steps`` steps on from ``s``, evaluated in
    Python: (times, varying loads, varying resistances, drive parameters at the stages, and the
    prescribed DOFs' x, v, a at the step ends)."""
    st, f = loop.stepper, loop.form
    nv, nf = len(loop.varying), len(st.fixed)
    times = st.t0 + (s.k + 1 + np.arange(steps)) * st.dt
    stage = times - st.dt + loop.table[0] * st.dt
    vg, vr = np.zeros((steps, nv)), np.zeros((steps, nv))
    if f.varying is not None:
        for i, t in enumerate(stage):
            vg[i], vr[i] = f.varying(t)
    params = None if f.drive is None else f.drive.get("params")
    dpar = np.zeros((steps, 1))
    if params is not None:
        dpar = np.array([params(t) for t in stage], dtype=float).reshape(steps, -1)
    xp, vp, ap = (np.zeros((steps, nf)) for _ in range(3))
    if nf:
        for i, t in enumerate(times):
            xp[i], vp[i], ap[i] = st.system.motion(t)
    return times, vg, vr, dpar, xp, vp, ap


def chunk_state(loop, s: State, steps: int, times, xva, status, where, iters, dof) -> State:
    """The state after a compiled chunk, back in the system's DOF order, or the loop's failure
    as an IntegratorError naming the step, the time and the DOF."""
    st, p = loop.stepper, loop.perm
    out = [np.empty_like(y) for y in xva]
    for o_, y in zip(out, xva, strict=True):
        o_[p] = y
    if status:
        k = s.k + 1 + where
        what = {1: "Newton did not converge", 2: "non-finite state", 3: "singular effective matrix"}
        raise IntegratorError(f"{st.name} (compiled): {what[status]} at step {k} "
                              f"(t = {st.t0 + k * st.dt:.6g} s), {describe(st.system, int(p[dof]))}")
    return State(float(times[-1]), *out, iterations=int(iters), k=s.k + steps)


# The direct step of the linear loop (one solve from d = 0) for the two narrow bands that most
# systems give (tridiagonal: a ring with its drive prescribed; half-width 2: an endless ring, a
# take-up), with the neighbours carried in registers: the residual rows, fused with the forward
# sweep, read x, v and a once and no padded copies of them; the factors are read as separate
# columns (``lw``, ``dg``, ``up``), each sweep only its own.  ``c0`` is f0 - g + the saturated
# resistance (r + held curve)·sign + (the prescribed DOFs' terms), kept by the loop.
# (Band entries outside the matrix are 0, so the registers past the ends may hold 0.)


@numba.njit(cache=True)
def _down_tri(nb, x, v, a, mass, c0, Kb, Cb, lw, nu_v, nu_a, al_v, al_a, b):
    """b = L⁻¹·(-(residual rows)) for a tridiagonal band."""
    xm, wm, carry = 0.0, 0.0, 0.0
    x0 = x[0]
    w0 = nu_v * v[0] + nu_a * a[0]
    ad0 = al_v * v[0] + al_a * a[0]
    for i in range(nb):
        x1, w1, ad1 = 0.0, 0.0, 0.0
        if i + 1 < nb:
            x1 = x[i + 1]
            w1 = nu_v * v[i + 1] + nu_a * a[i + 1]
            ad1 = al_v * v[i + 1] + al_a * a[i + 1]
        G = mass[i] * ad0 + c0[i]
        G += Kb[i, 0] * xm + Cb[i, 0] * wm
        G += Kb[i, 1] * x0 + Cb[i, 1] * w0
        G += Kb[i, 2] * x1 + Cb[i, 2] * w1
        carry = -G - lw[i, 0] * carry
        b[i] = carry
        xm, wm, x0, w0, ad0 = x0, w0, x1, w1, ad1


@numba.njit(cache=True)
def _down_penta(nb, x, v, a, mass, c0, Kb, Cb, lw, nu_v, nu_a, al_v, al_a, b):
    """As ``_down_tri`` for a band of half-width 2."""
    xm2, wm2, xm1, wm1, bm2, bm1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    x0, w0, ad0, x1, w1, ad1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if nb > 0:
        x0 = x[0]
        w0 = nu_v * v[0] + nu_a * a[0]
        ad0 = al_v * v[0] + al_a * a[0]
    if nb > 1:
        x1 = x[1]
        w1 = nu_v * v[1] + nu_a * a[1]
        ad1 = al_v * v[1] + al_a * a[1]
    for i in range(nb):
        x2, w2, ad2 = 0.0, 0.0, 0.0
        if i + 2 < nb:
            x2 = x[i + 2]
            w2 = nu_v * v[i + 2] + nu_a * a[i + 2]
            ad2 = al_v * v[i + 2] + al_a * a[i + 2]
        G = mass[i] * ad0 + c0[i]
        G += Kb[i, 0] * xm2 + Cb[i, 0] * wm2
        G += Kb[i, 1] * xm1 + Cb[i, 1] * wm1
        G += Kb[i, 2] * x0 + Cb[i, 2] * w0
        G += Kb[i, 3] * x1 + Cb[i, 3] * w1
        G += Kb[i, 4] * x2 + Cb[i, 4] * w2
        s = -G
        s -= lw[i, 0] * bm2
        s -= lw[i, 1] * bm1
        b[i] = s
        bm2, bm1 = bm1, s
        xm2, wm2, xm1, wm1, x0, w0, ad0, x1, w1, ad1 = xm1, wm1, x0, w0, x1, w1, ad1, x2, w2, ad2


@numba.njit(inline="always")
def _up_row(h, i, dg, up, b, c1, c2):
    """Row i of the back substitution with the next rows' values c1, c2 (h = 1 or 2)."""
    s = b[i] - up[i, 0] * c1
    if h == 2:
        s -= up[i, 1] * c2
    return s * dg[i]



# Each sweep is a small function of its own, called once a step: in one function with the other
# loops of a step, LLVM compiles these loops several times slower.

@numba.njit(cache=True)
def _up_update(h, nb, dg, up, b, x, v, a, dt, A_d, A_v, A_a, beta, gamma):
    """The back substitution (h = 1 or 2) fused with the update; the sum of the new accelerations."""
    total = 0.0
    c1, c2 = 0.0, 0.0
    for i in range(nb - 1, -1, -1):
        bi = _up_row(h, i, dg, up, b, c1, c2)
        c1, c2 = bi, c1
        _update(i, bi, x, v, a, dt, A_d, A_v, A_a, beta, gamma)
        total += a[i]
    return total


@numba.njit(cache=True)
def _up_saturated(h, nb, dg, up, b, v, a, cv, nu_v, nu_a, r, has_curve, sgn, v_eps, beyond):
    """The back substitution (h = 1 or 2) into b, and whether every resistance stays constant
    at the new velocities, on the side of its sign."""
    saturated = True
    c1, c2 = 0.0, 0.0
    for i in range(nb - 1, -1, -1):
        bi = _up_row(h, i, dg, up, b, c1, c2)
        c1, c2 = bi, c1
        b[i] = bi
        if saturated and (r[i] != 0.0 or has_curve[i]):
            saturated = _constant(cv * bi + (nu_v * v[i] + nu_a * a[i]), sgn[i], v_eps, beyond[i])
    return saturated


@numba.njit(cache=True)
def _update_all(nb, d, x, v, a, dt, A_d, A_v, A_a, beta, gamma):
    """The update of every free DOF from its stage increment d; the sum of the new accelerations."""
    total = 0.0
    for i in range(nb):
        _update(i, d[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
        total += a[i]
    return total


@numba.njit(cache=True)
def _stage_rows(nb, lo, x, v, a, d, mass, Kb, Cb, f0, g, bor, yp, wp, r, has_curve, any_curve, speeds, curves,
                beyond, v_eps, cv, ca, nu_v, nu_a, al_v, al_a, b, slope, force):
    """A Newton iteration's rows at the stage increment d: b = -(residual), the resistance's
    tangent in ``slope`` and its force in ``force`` (on its rows), x* and v* in ``yp`` and
    ``wp`` (padded by lo in front).  Returns whether some resistance is on its smooth part (or
    on a speed curve that may change)."""
    for i in range(nb):
        yp[lo + i] = x[i] + d[i]
        wp[lo + i] = cv * d[i] + nu_v * v[i] + nu_a * a[i]
    curved = False
    for i in range(nb):
        G = _residual(i, mass, Kb, Cb, f0, g, bor, yp, wp, ca * d[i] + al_v * v[i] + al_a * a[i])
        slope[i] = 0.0
        if r[i] != 0.0 or (any_curve and has_curve[i]):
            w = wp[lo + i]
            u = w / v_eps
            R, dc = r[i], 0.0
            if any_curve and has_curve[i]:
                c, dc = _curve(speeds, curves, i, abs(w))
                R += c
                if abs(w) < beyond[i]:  # the curve may change: not the constant shortcut
                    curved = True
            th = 1.0 if u > 0 else -1.0
            if abs(u) < SATURATED:
                th = _tanh(u)
                slope[i] = cv * R / v_eps * (1.0 - th * th)
                curved = True
            if dc != 0.0:
                slope[i] += cv * dc * abs(th)
            F = R * th
            G += F
            force[i] = F
        b[i] = -G
    return curved


@numba.njit(cache=True)
def _correct(nb, d, b):
    """d += b; (the largest |b|, the largest |d|)."""
    size = 0.0
    scale = 0.0
    for i in range(nb):
        d[i] += b[i]
        size = max(size, abs(b[i]))
        scale = max(scale, abs(d[i]))
    return size, scale


@numba.njit(cache=True)
def _max_abs(b):
    size = 0.0
    for i in range(b.shape[0]):
        size = max(size, abs(b[i]))
    return size


@numba.njit(cache=True)
def _predict(nb, d, v, a, p_v, p_a):
    for i in range(nb):
        d[i] = p_v * v[i] + p_a * a[i]


@numba.njit(cache=True)
def _all_constant(nb, lo, wp, b, cv, r, has_curve, v_eps, beyond):
    """Every resistance stays constant at the velocities after the correction b."""
    for i in range(nb):
        if (r[i] != 0.0 or has_curve[i]) and not _constant(
                wp[lo + i] + cv * b[i], 1.0 if wp[lo + i] > 0 else -1.0, v_eps, beyond[i]):
            return False
    return True


@numba.njit(cache=True)
def _newton_update(nb, lo, saturated, d, b, wp, cv, r, hold, has_curve, sgn, c0, f0, g, x, v, a, dt, A_d, A_v,
                   A_a, beta, gamma):
    """The update after a converged Newton stage; when every resistance was constant, their
    signs (and ``c0``, see ``_down_tri``) for a direct step next.  The sum of the new
    accelerations."""
    total = 0.0
    for i in range(nb):
        if saturated and (r[i] != 0.0 or has_curve[i]):
            sgn[i] = 1.0 if cv * b[i] + wp[lo + i] > 0 else -1.0
            c0[i] = f0[i] - g[i] + (r[i] + hold[i]) * sgn[i]
        _update(i, d[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
        total += a[i]
    return total


@numba.njit(cache=True)
def _stage_rows_again(nb, lo, v, a, d, wp, r, has_curve, any_curve, speeds, curves, beyond, v_eps, cv, nu_v,
                      nu_a, kslope, b, slope, force):
    """``_stage_rows`` after a correction b (already added to d) that solved J·b = -G with
    J = (the linear rows' matrix) + diag(kslope): the residual's linear part is then known, and
    only the resistance is evaluated again, -G' = kslope·b - (F(v*') - F(v*)).  (It leaves out
    the solve's own residual, roundoff, where the whole residual would carry the roundoff of
    K·x*.)  b becomes -G'; wp, slope and force are those at the new d."""
    curved = False
    for i in range(nb):
        bi = kslope[i] * b[i]
        slope[i] = 0.0
        w = cv * d[i] + nu_v * v[i] + nu_a * a[i]
        wp[lo + i] = w
        if r[i] != 0.0 or (any_curve and has_curve[i]):
            u = w / v_eps
            R, dc = r[i], 0.0
            if any_curve and has_curve[i]:
                c, dc = _curve(speeds, curves, i, abs(w))
                R += c
                if abs(w) < beyond[i]:  # the curve may change: not the constant shortcut
                    curved = True
            th = 1.0 if u > 0 else -1.0
            if abs(u) < SATURATED:
                th = _tanh(u)
                slope[i] = cv * R / v_eps * (1.0 - th * th)
                curved = True
            if dc != 0.0:
                slope[i] += cv * dc * abs(th)
            F = R * th
            bi -= F - force[i]
            force[i] = F
        b[i] = bi
    return curved


@numba.njit(cache=True)
def _stage_rows_narrow(h, nb, lo, x, v, a, d, mass, Kb, Cb, f0, g, bor, wp, r, has_curve, any_curve, speeds,
                       curves, beyond, v_eps, cv, ca, nu_v, nu_a, al_v, al_a, b, slope, force):
    """``_stage_rows`` (the same arithmetic) for the bands of half-width h = 1 or 2, with x*
    and v* of the neighbours in registers; wp is written, yp is not."""
    ym2, wm2, ym1, wm1, y0, w0, y1, w1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if nb > 0:
        y0 = x[0] + d[0]
        w0 = cv * d[0] + nu_v * v[0] + nu_a * a[0]
    if h == 2 and nb > 1:
        y1 = x[1] + d[1]
        w1 = cv * d[1] + nu_v * v[1] + nu_a * a[1]
    curved = False
    for i in range(nb):
        j = i + h  # the row that enters the window
        yn, wn = 0.0, 0.0
        if j < nb:
            yn = x[j] + d[j]
            wn = cv * d[j] + nu_v * v[j] + nu_a * a[j]
        G = mass[i] * (ca * d[i] + al_v * v[i] + al_a * a[i]) + f0[i] - g[i] + bor[i]
        if h == 1:
            G += Kb[i, 0] * ym1 + Cb[i, 0] * wm1
            G += Kb[i, 1] * y0 + Cb[i, 1] * w0
            G += Kb[i, 2] * yn + Cb[i, 2] * wn
        else:
            G += Kb[i, 0] * ym2 + Cb[i, 0] * wm2
            G += Kb[i, 1] * ym1 + Cb[i, 1] * wm1
            G += Kb[i, 2] * y0 + Cb[i, 2] * w0
            G += Kb[i, 3] * y1 + Cb[i, 3] * w1
            G += Kb[i, 4] * yn + Cb[i, 4] * wn
        wp[lo + i] = w0
        slope[i] = 0.0
        if r[i] != 0.0 or (any_curve and has_curve[i]):
            w = w0
            u = w / v_eps
            R, dc = r[i], 0.0
            if any_curve and has_curve[i]:
                c, dc = _curve(speeds, curves, i, abs(w))
                R += c
                if abs(w) < beyond[i]:  # the curve may change: not the constant shortcut
                    curved = True
            th = 1.0 if u > 0 else -1.0
            if abs(u) < SATURATED:
                th = _tanh(u)
                slope[i] = cv * R / v_eps * (1.0 - th * th)
                curved = True
            if dc != 0.0:
                slope[i] += cv * dc * abs(th)
            F = R * th
            G += F
            force[i] = F
        b[i] = -G
        if h == 1:
            ym1, wm1, y0, w0 = y0, w0, yn, wn
        else:
            ym2, wm2, ym1, wm1, y0, w0, y1, w1 = ym1, wm1, y0, w0, y1, w1, yn, wn
    return curved
