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
    return {"linear": linear, "harrison": harrison, "nordell": nordell,
            "parabolic": parabolic}[drive["profile"]](drive["speed"], drive["start_time"])
