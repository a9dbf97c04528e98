"""Start profiles: the drive speed v(t) from rest to V over the start time t_a.

Each gives (x, v, a) at time t, in closed form, holding V after t_a.
"""

from __future__ import annotations

import numpy as np


def _hold(t, t_a, V, x_a, shape):
    """Evaluate ``shape`` on [0, t_a] and continue at constant speed V after it."""
    t = np.asarray(t, dtype=float)
    tc = np.clip(t, 0.0, t_a)
    x, v, a = shape(tc)
    after = t > t_a
    return (np.where(after, x_a + V * (t - t_a), x), np.where(after, V, v), np.where(after, 0.0, a))


def linear(V, t_a):
    return lambda t: _hold(t, t_a, V, V * t_a / 2,
                           lambda s: (V * s**2 / (2 * t_a), V * s / t_a, np.full_like(s, V / t_a)))


def harrison(V, t_a):
    """v = V/2 (1 - cos πt/t_a) (Harrison 1983)."""
    w = np.pi / t_a
    return lambda t: _hold(t, t_a, V, V * t_a / 2, lambda s: (
        V / 2 * (s - np.sin(w * s) / w), V / 2 * (1 - np.cos(w * s)), V * w / 2 * np.sin(w * s)))


def nordell(V, t_a):
    """Triangular acceleration, peak 2V/t_a at t_a/2 (Nordell & Ciozda 1984)."""
    def shape(s):
        first = s <= t_a / 2
        r = t_a - s
        x = np.where(first, 2 * V * s**3 / (3 * t_a**2), V * (s - t_a / 2) + 2 * V * r**3 / (3 * t_a**2))
        v = np.where(first, 2 * V * s**2 / t_a**2, V - 2 * V * r**2 / t_a**2)
        a = np.where(first, 4 * V * s / t_a**2, 4 * V * r / t_a**2)
        return x, v, a
    return lambda t: _hold(t, t_a, V, V * t_a / 2, shape)


def parabolic(V, t_a):
    """a = 4 a_m (t/t_a)(1 - t/t_a), a_m = 3V/(2 t_a)."""
    am = 3 * V / (2 * t_a)
    return lambda t: _hold(t, t_a, V, V * t_a / 2, lambda s: (
        4 * am * (s**3 / (6 * t_a) - s**4 / (12 * t_a**2)),
        4 * am * (s**2 / (2 * t_a) - s**3 / (3 * t_a**2)),
        4 * am * (s / t_a) * (1 - s / t_a)))


def s_curve_acceleration(V, t_a, jerk):
    """The plateau acceleration of a jerk-limited start reaching V at t_a: V = a·(t_a - a/j)."""
    return (jerk * t_a - np.sqrt(max(jerk**2 * t_a**2 - 4 * V * jerk, 0.0))) / 2


def s_curve(V, t_a, jerk):
    """Jerk-limited start: jerk j up to acceleration a, hold, jerk -j down to zero at t_a."""
    a = s_curve_acceleration(V, t_a, jerk)
    T1 = a / jerk
    T2 = t_a - 2 * T1
    v1, x1 = jerk * T1**2 / 2, jerk * T1**3 / 6
    v2, x2 = v1 + a * T2, x1 + v1 * T2 + a * T2**2 / 2

    def shape(s):
        p1, p3 = s < T1, s >= T1 + T2
        u = s - T1  # time into the plateau
        w = s - T1 - T2  # time into the jerk-down
        x = np.where(p1, jerk * s**3 / 6, np.where(p3, x2 + v2 * w + a * w**2 / 2 - jerk * w**3 / 6,
                                                    x1 + v1 * u + a * u**2 / 2))
        v = np.where(p1, jerk * s**2 / 2, np.where(p3, v2 + a * w - jerk * w**2 / 2, v1 + a * u))
        acc = np.where(p1, jerk * s, np.where(p3, a - jerk * w, a))
        return x, v, acc
    return lambda t: _hold(t, t_a, V, V * t_a / 2, shape)


def piecewise(points):
    """Speeds interpolated linearly between [t, v] points; constant after the last."""
    tp, vp = np.array(points, dtype=float).T
    ap = np.diff(vp) / np.diff(tp)
    xp = np.concatenate([[0.0], np.cumsum(np.diff(tp) * (vp[:-1] + vp[1:]) / 2)])

    def motion(t):
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, len(tp) - 1)
        seg = i < len(ap)
        a = np.where(seg, ap[np.minimum(i, len(ap) - 1)], 0.0)
        h = t - tp[i]
        return xp[i] + vp[i] * h + a * h**2 / 2, vp[i] + a * h, a
    return motion


def make(drive: dict):
    """The profile a ``[drive]`` table asks for, as a function t -> (x, v, a)."""
    if drive["profile"] == "piecewise":
        return piecewise(drive["points"])
    if drive["profile"] == "s-curve":
        return s_curve(drive["speed"], drive["start_time"], drive["jerk"])
    return {"linear": linear, "harrison": harrison, "nordell": nordell,
            "parabolic": parabolic}[drive["profile"]](drive["speed"], drive["start_time"])
