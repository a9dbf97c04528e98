"""The compiled linear loop's passes over the rows in a Newton stage: the stage residual rows,
the friction, the first correction fused with the update, the Newton update and the later
iterations (each pass a small function of its own: LLVM compiled these loops several times
slower inside one large function; the direct step's passes are in ``direct``).

Their arguments come in groups (tuples), the same in every pass: ``state`` (x, v, a); ``rows``
(mass, Kb, Cb, f0, g, bor: the linear rows, see ``terms.residual_row``); ``friction`` (r,
has_curve, any_curve, speeds, curves, beyond, v_eps); ``stage`` (cv, ca, nu_v, nu_a, al_v, al_a:
the stage's coefficients, ``table.Table``); ``update`` (dt, A_d, A_v, A_a, beta, gamma, p_v, p_a:
the update's and the prediction's); ``signs`` (hold, sgn, c0); ``out`` (b, slope, force)."""

from __future__ import annotations

import math

import numba

from beltlab.integrators import banded
from beltlab.integrators.passes import HALF_TANH2, not_finite, stepped, update_row
from beltlab.integrators.terms import curve_at, residual_row, saturated_constant, smooth_tanh


@numba.njit(cache=True)
def stage_rows(nb, lo, state, d, rows, yp, wp, friction, stage, out):
    """A Newton iteration's rows at the stage increment d: b = -(residual), the friction's
    tangent in ``slope`` and its force in ``force`` (on its rows), x* and v* in ``yp`` and
    ``wp`` (padded by lo in front).  Returns whether some friction is on its smooth part (or
    on a speed curve that may change)."""
    x, v, a = state
    mass, Kb, Cb, f0, g, bor = rows
    cv, ca, nu_v, nu_a, al_v, al_a = stage
    b = out[0]
    for i in range(nb):
        yp[lo + i] = x[i] + d[i]
        wp[lo + i] = cv * d[i] + nu_v * v[i] + nu_a * a[i]
    for i in range(nb):
        b[i] = -residual_row(i, mass, Kb, Cb, f0, g, bor, yp, wp, ca * d[i] + al_v * v[i] + al_a * a[i])
    return _friction(nb, lo, wp, friction, cv, out)


# The friction is a pass of its own after the linear rows: in the loop of the band rows, with
# their neighbours in registers, the tanh made the whole pass twice as slow.

@numba.njit(cache=True)
def _friction(nb, lo, wp, friction, cv, out):
    """b -= the friction at the velocities wp (padded by lo in front); its tangent in
    ``slope`` and its force in ``force``.  Whether some friction is on its smooth part (or
    on a speed curve that may change)."""
    r, has_curve, any_curve, speeds, curves, beyond, v_eps = friction
    b, slope, force = out
    curved = 0
    for i in range(nb):
        s = 0.0
        if r[i] != 0.0 or (any_curve and has_curve[i]):
            w = wp[lo + i]
            R, dc = r[i], 0.0
            if any_curve and has_curve[i]:
                c, dc = curve_at(speeds, curves, i, abs(w))
                R += c
                if abs(w) < beyond[i]:  # the curve may change: not the constant shortcut
                    curved += 1
            F, s, k = smooth_tanh(w, R, dc, v_eps, cv)
            curved += k
            b[i] -= F
            force[i] = F
        slope[i] = s
    return curved > 0


@numba.njit(cache=True)
def friction_swept(h, nb, lo, lu, wp, friction, cv, out, saved, bound, tol):
    """``_friction`` without speed curves fused with the forward sweep of the kept factors
    ``lu`` of a narrow band (h = 1 or 2), the residual kept in ``saved``: (whether some
    friction is on its smooth part, ``passes._small`` of the residual: its correction is within
    tol, proved without it).  (As passes of their own, the tanh and the sweep's chain cost a
    third more.)"""
    r, v_eps = friction[0], friction[6]
    b, slope, force = out
    small, c1, c2 = bound > 0.0 and math.isfinite(bound), 0.0, 0.0
    curved = 0
    for i in range(nb):
        s, bi = 0.0, b[i]
        if r[i] != 0.0:
            F, s, k = smooth_tanh(wp[lo + i], r[i], 0.0, v_eps, cv)
            curved += k
            bi -= F
            force[i] = F
        slope[i] = s
        saved[i] = bi
        small = small and bound * abs(bi) <= tol
        bi = banded.forward_narrow(lu, h, i, bi, c1, c2)
        b[i] = bi
        c1, c2 = bi, c1
    return curved > 0, small


@numba.njit(cache=True)
def solve_correct_ahead(h, nb, lu, swept, b, d, slopes, friction, cv, state, ahead, update):
    """The first correction of a Newton stage with the kept factors ``lu`` of a narrow band
    (h = 1 or 2) in one pass each way: the solve, fused in its back sweep with
    ``_correct_bounded`` and, ahead of the decision it feeds, with ``newton_update`` into
    xn, vn, an and dn, the state and prediction if d converged with b (its arithmetic, so the
    two paths are the same to the bit); ``swept``: b has been through the forward sweep already
    (``friction_swept``).  (size, scale, worst as ``_correct_bounded``; whether an acceleration
    ahead is not finite; the largest |prediction| ahead.)  ``slopes`` is (slope, kslope), ``ahead``
    (xn, vn, an, dn)."""
    slope, kslope = slopes
    r, v_eps = friction[0], friction[6]
    x, v, a = state
    xn, vn, an, dn = ahead
    dt, A_d, A_v, A_a, beta, gamma, p_v, p_a = update
    if not swept:
        banded.forward(lu, h, h, b, b, False)
    size, scale, worst, nan, bad, largest = 0.0, 0.0, 0.0, False, False, 0.0
    c = cv / v_eps
    c1, c2 = 0.0, 0.0
    for i in range(nb - 1, -1, -1):
        bi = banded.back_narrow(lu, h, b, i, c1, c2)
        c1, c2 = bi, c1
        b[i] = bi
        di = d[i] + bi
        d[i] = di
        size = max(size, abs(bi))
        scale = max(scale, abs(di))
        du = c * bi
        worst = max(worst, abs(slope[i] - kslope[i]) * abs(bi) + HALF_TANH2 * abs(r[i]) * du * du)
        nan |= bi != bi  # (max drops a NaN)
        x1, v1, a1 = stepped(di, x[i], v[i], a[i], dt, A_d, A_v, A_a, beta, gamma)
        xn[i], vn[i], an[i] = x1, v1, a1
        bad |= not_finite(a1)
        e = p_v * v1 + p_a * a1
        dn[i] = e
        largest = max(largest, abs(e))
    if nan:
        return math.nan, math.nan, math.nan, bad, largest
    return size, scale, worst, bad, largest


@numba.njit(cache=True)
def all_constant(nb, lo, wp, b, cv, r, has_curve, v_eps, beyond):
    """Every friction stays constant at the velocities after the correction b."""
    for i in range(nb):
        if (r[i] != 0.0 or has_curve[i]) and not saturated_constant(
                wp[lo + i] + cv * b[i], 1.0 if wp[lo + i] > 0 else -1.0, v_eps, beyond[i]):
            return False
    return True


@numba.njit(cache=True)
def newton_update(nb, lo, saturated, d, b, wp, cv, friction, signs, rows, state, update):
    """The update after a converged Newton stage; when every friction was constant, their
    signs (and ``c0``, see ``direct._down_tri``) for a direct step next; and the next stage's
    prediction into d (``passes._predict``, fused: a pass less).  (Whether a new acceleration is not
    finite, the largest |d| predicted.)"""
    r, has_curve = friction[0], friction[1]
    hold, sgn, c0 = signs
    f0, g = rows[3], rows[4]
    x, v, a = state
    dt, A_d, A_v, A_a, beta, gamma, p_v, p_a = update
    bad = False
    scale = 0.0
    for i in range(nb):
        if saturated and (r[i] != 0.0 or has_curve[i]):
            sgn[i] = 1.0 if cv * b[i] + wp[lo + i] > 0 else -1.0
            c0[i] = f0[i] - g[i] + (r[i] + hold[i]) * sgn[i]
        update_row(i, d[i], x, v, a, dt, A_d, A_v, A_a, beta, gamma)
        bad |= not_finite(a[i])
        d[i] = p_v * v[i] + p_a * a[i]
        scale = max(scale, abs(d[i]))
    return bad, scale


@numba.njit(cache=True)
def stage_rows_again(nb, lo, state, d, wp, friction, stage, kslope, out):
    """``stage_rows`` after a correction b (already added to d) that solved J·b = -G with
    J = (the linear rows' matrix) + diag(kslope): the residual's linear part is then known, and
    only the friction is evaluated again, -G' = kslope·b - (F(v*') - F(v*)).  (It leaves out
    the solve's own residual, roundoff, where the whole residual would carry the roundoff of
    K·x*.)  b becomes -G'; wp, slope and force are those at the new d."""
    v, a = state[1], state[2]
    r, has_curve, any_curve, speeds, curves, beyond, v_eps = friction
    cv, nu_v, nu_a = stage[0], stage[2], stage[3]
    b, slope, force = out
    curved = False
    for i in range(nb):
        bi = kslope[i] * b[i]
        slope[i] = 0.0
        w = cv * d[i] + nu_v * v[i] + nu_a * a[i]
        wp[lo + i] = w
        if r[i] != 0.0 or (any_curve and has_curve[i]):
            R, dc = r[i], 0.0
            if any_curve and has_curve[i]:
                c, dc = curve_at(speeds, curves, i, abs(w))
                R += c
                if abs(w) < beyond[i]:  # the curve may change: not the constant shortcut
                    curved = True
            F, slope[i], k = smooth_tanh(w, R, dc, v_eps, cv)
            curved = curved or k > 0
            bi -= F - force[i]
            force[i] = F
        b[i] = bi
    return curved


@numba.njit(cache=True)
def stage_rows_narrow(h, nb, lo, state, d, rows, wp, friction, stage, out):
    """``stage_rows`` (the same arithmetic) for the bands of half-width h = 1 or 2, with x*
    and v* of the neighbours in registers; wp is written, yp is not."""
    linear_narrow(h, nb, lo, state, d, rows, wp, stage, out[0])
    return _friction(nb, lo, wp, friction, stage[0], out)


@numba.njit(inline="always")
def linear_narrow(h, nb, lo, state, d, rows, wp, stage, b):
    """The linear rows of ``stage_rows_narrow``: b = -(their residual), wp = v*."""
    if h == 1:
        _linear_tri(nb, lo, state, d, rows, wp, stage, b)
    else:
        _linear_penta(nb, lo, state, d, rows, wp, stage, b)


@numba.njit(cache=True)
def _linear_tri(nb, lo, state, d, rows, wp, stage, b):
    """b = -(the linear rows' residual) at the stage increment d, tridiagonal; v* into wp."""
    x, v, a = state
    mass, Kb, Cb, f0, g, bor = rows
    cv, ca, nu_v, nu_a, al_v, al_a = stage
    ym1, wm1, y0, w0 = 0.0, 0.0, 0.0, 0.0
    if nb > 0:
        y0 = x[0] + d[0]
        w0 = cv * d[0] + nu_v * v[0] + nu_a * a[0]
    for i in range(nb):
        yn, wn = 0.0, 0.0
        if i + 1 < nb:
            yn = x[i + 1] + d[i + 1]
            wn = cv * d[i + 1] + nu_v * v[i + 1] + nu_a * a[i + 1]
        G = mass[i] * (ca * d[i] + al_v * v[i] + al_a * a[i]) + f0[i] - g[i] + bor[i]
        G += Kb[i, 0] * ym1 + Cb[i, 0] * wm1
        G += Kb[i, 1] * y0 + Cb[i, 1] * w0
        G += Kb[i, 2] * yn + Cb[i, 2] * wn
        wp[lo + i] = w0
        b[i] = -G
        ym1, wm1, y0, w0 = y0, w0, yn, wn


@numba.njit(cache=True)
def _linear_penta(nb, lo, state, d, rows, wp, stage, b):
    """As ``_linear_tri`` for a band of half-width 2."""
    x, v, a = state
    mass, Kb, Cb, f0, g, bor = rows
    cv, ca, nu_v, nu_a, al_v, al_a = stage
    ym2, wm2, ym1, wm1, y0, w0, y1, w1 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if nb > 0:
        y0 = x[0] + d[0]
        w0 = cv * d[0] + nu_v * v[0] + nu_a * a[0]
    if nb > 1:
        y1 = x[1] + d[1]
        w1 = cv * d[1] + nu_v * v[1] + nu_a * a[1]
    for i in range(nb):
        yn, wn = 0.0, 0.0
        if i + 2 < nb:
            yn = x[i + 2] + d[i + 2]
            wn = cv * d[i + 2] + nu_v * v[i + 2] + nu_a * a[i + 2]
        G = mass[i] * (ca * d[i] + al_v * v[i] + al_a * a[i]) + f0[i] - g[i] + bor[i]
        G += Kb[i, 0] * ym2 + Cb[i, 0] * wm2
        G += Kb[i, 1] * ym1 + Cb[i, 1] * wm1
        G += Kb[i, 2] * y0 + Cb[i, 2] * w0
        G += Kb[i, 3] * y1 + Cb[i, 3] * w1
        G += Kb[i, 4] * yn + Cb[i, 4] * wn
        wp[lo + i] = w0
        b[i] = -G
        ym2, wm2, ym1, wm1, y0, w0, y1, w1 = ym1, wm1, y0, w0, y1, w1, yn, wn
