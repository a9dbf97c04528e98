"""The passes of the compiled stepper over the DOF vectors: the prediction, the
correction and the update of a stage, their largest magnitudes and their checks."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(inline="always")
def not_finite(u):
    """u is NaN or ±inf: ORed over an update pass (their sum instead is a chain of adds, 3-4
    cycles a DOF, and keeps LLVM from vectorising the pass)."""
    return not abs(u) < math.inf


@numba.njit(inline="always")
def first_bad(y):
    for i in range(y.shape[0]):
        if not np.isfinite(y[i]):
            return i
    return 0


@numba.njit(cache=True, fastmath=False)
def within_tol(b, bound, tol):
    """bound·max|b| <= tol, with 0 < bound < inf that of ``terms.kept_bound``: the correction of the
    residual -b is within tol (False for a NaN in b)."""
    if not (bound > 0.0 and math.isfinite(bound)):
        return False
    for i in range(b.shape[0]):
        if not bound * abs(b[i]) <= tol:
            return False
    return True


# |x| of a double, as its bits with the sign masked: as int64 these order as the magnitudes (NaN
# above inf).  LLVM vectorises a max of them; a float max it cannot without fast-math's no-NaN,
# and that one also drops a NaN.  2x on the passes below.
_MAGNITUDE = np.int64(0x7FFFFFFFFFFFFFFF)


@numba.njit(inline="always")
def _as_float(bits):
    """The double of non-negative bits, by arithmetic (exact: the significand fits in 53 bits),
    not through a one-element array, which is an allocation a call."""
    if bits >= np.int64(0x7FF0000000000000):
        return math.inf if bits == np.int64(0x7FF0000000000000) else math.nan
    e, m = bits >> 52, bits & np.int64(0xFFFFFFFFFFFFF)
    return math.ldexp(float(m), -1074) if e == 0 else math.ldexp(float(m | np.int64(1 << 52)), int(e) - 1075)


@numba.njit(inline="always")
def largest_abs(b):
    """max|b| (NaN for a NaN), see _MAGNITUDE."""
    bits = b.view(np.int64)
    size = np.int64(0)
    for i in range(bits.shape[0]):
        size = max(size, bits[i] & _MAGNITUDE)
    return _as_float(size)


@numba.njit(cache=True, fastmath=False)
def predict(nb, d, v, a, p_v, p_a):
    """The predicted stage increment; its largest |d|."""
    for i in range(nb):
        d[i] = p_v * v[i] + p_a * a[i]
    return largest_abs(d[:nb])


@numba.njit(cache=True, fastmath=False)
def undo(nb, d, b):
    """d -= b, and b = 0: the iterate before a correction that was within the tolerance."""
    for i in range(nb):
        d[i] -= b[i]
        b[i] = 0.0


@numba.njit(cache=True, fastmath=False)
def correct(nb, d, b):
    """d += b; (the largest |b|, the largest |d|: NaN for a NaN)."""
    for i in range(nb):
        d[i] += b[i]
    bb, dd = b.view(np.int64), d.view(np.int64)
    size = scale = np.int64(0)
    for i in range(nb):
        size = max(size, bb[i] & _MAGNITUDE)
        scale = max(scale, dd[i] & _MAGNITUDE)
    return _as_float(size), _as_float(scale)


@numba.njit(inline="always")
def update_row(i, d, x, v, a, dt, A_d, A_v, A_a, beta, gamma):
    x[i], v[i], a[i] = stepped(d, x[i], v[i], a[i], dt, A_d, A_v, A_a, beta, gamma)


@numba.njit(inline="always")
def stepped(d, x, v, a, dt, A_d, A_v, A_a, beta, gamma):
    """The Newmark-form update of one DOF from its stage increment d: (x, v, a) after the step."""
    a1 = A_d * d + A_v * v + A_a * a
    x1 = x + (dt * v + dt * dt * ((0.5 - beta) * a + beta * a1))
    return x1, v + dt * ((1 - gamma) * a + gamma * a1), a1


# half the largest |tanh''|, 4/(3·sqrt 3)/2: the Taylor remainder of the friction's tanh
HALF_TANH2 = 0.3849001794597505


@numba.njit(cache=True, fastmath=False)
def correct_bounded(nb, d, b, slope, kslope, r, v_eps, cv):
    """``correct`` (d += b; the largest |b| and |d|) with, in the same pass, a bound on
    the largest |residual| after the correction b, solved with the linear rows' matrix +
    diag(kslope), when the friction is r·tanh(v*/v_eps) with no speed curves: per row
    |slope - kslope|·|b| (slope: the tangent before b) plus the tanh's Taylor remainder
    |r|·max|tanh''|/2·(cv·b/v_eps)²."""
    size, scale, worst, nan = 0.0, 0.0, 0.0, False
    c = cv / v_eps
    for i in range(nb):
        bi = b[i]
        d[i] += bi
        size = max(size, abs(bi))
        scale = max(scale, abs(d[i]))
        du = c * bi
        worst = max(worst, abs(slope[i] - kslope[i]) * abs(bi) + HALF_TANH2 * abs(r[i]) * du * du)
        nan |= bi != bi  # (max drops a NaN)
    return (math.nan, math.nan, math.nan) if nan else (size, scale, worst)


@numba.njit(cache=True, fastmath=False)
def correct_rows(nb, nn, d, b, slope, kslope, r, v_eps, cv):
    """``correct`` over nb rows with ``correct_bounded``'s bound on the next residual over the
    first nn, the only rows with a friction: (the largest |b|, the largest |d|, the bound; NaN
    for a NaN in b)."""
    size, scale, worst = correct_bounded(nn, d, b, slope, kslope, r, v_eps, cv)
    rest, ahead = correct(nb - nn, d[nn:], b[nn:])
    if size != size or rest != rest:
        return math.nan, math.nan, math.nan
    return max(size, rest), max(scale, ahead), worst
