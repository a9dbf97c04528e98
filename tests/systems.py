"""Small systems for integrator tests, written against the protocol only."""

import numpy as np
import scipy.sparse as sps


class Oscillator:
    """m ẍ + c ẋ + k x = 0 on independent DOFs, with an exact solution."""

    linear = True
    prescribed = np.zeros(0, dtype=int)

    def __init__(self, m=1.0, c=0.4, k=25.0, n=1):
        self.m, self.c, self.k, self.n_dof = m, c, k, n
        self.mass = sps.identity(n, format="csr") * m

    def force(self, t, x, v):
        return -self.c * v - self.k * x

    def tangents(self, t, x, v):
        eye = sps.identity(self.n_dof, format="csr")
        return eye * self.k, eye * self.c

    def exact(self, t, x0=1.0):
        wn = np.sqrt(self.k / self.m)
        z = self.c / (2 * np.sqrt(self.k * self.m))
        wd = wn * np.sqrt(1 - z * z)
        return x0 * np.exp(-z * wn * t) * (np.cos(wd * t) + z * wn / wd * np.sin(wd * t))


class Cubic(Oscillator):
    """A hardening spring, k x + k3 x³, to exercise Newton."""

    linear = False

    def __init__(self, k3=1e4, **kw):
        super().__init__(**kw)
        self.k3 = k3

    def force(self, t, x, v):
        return super().force(t, x, v) - self.k3 * x**3

    def tangents(self, t, x, v):
        K, C = super().tangents(t, x, v)
        return K + sps.diags(3 * self.k3 * x**2), C
