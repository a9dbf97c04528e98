"""Assembly of the ring system from the element kernels, vectorised over elements.

DOFs are the n node displacements, then (with a gravity take-up) the carriage
travel y.  Elongations are Δ = B·x with a constant incidence matrix B, so the
internal force is Bᵀ·T and the tangents are Bᵀ·diag(dT)·B.  The class
implements the integrators' system protocol; what forces act on the nodes
(running resistance, drives) is passed in, not known here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps

from derive.kernels import Kernels, load
from rheology import Law

NodeForce = Callable[[float, np.ndarray], tuple[np.ndarray, np.ndarray]]
Motion = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def incidence(n: int, takeup: int | None) -> sps.csr_matrix:
    """B with Δ_e = x_{(e+1) mod n} - x_e, plus y for elements takeup-1 and takeup."""
    e = np.arange(n)
    rows, cols, vals = [e, e], [(e + 1) % n, e], [np.ones(n), -np.ones(n)]
    if takeup is not None:
        rows.append(np.array([takeup - 1, takeup]))
        cols.append(np.array([n, n]))
        vals.append(np.ones(2))
    ndof = n + (takeup is not None)
    return sps.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n, ndof))


@dataclass
class Ring:
    """An endless belt of n equal elements with lumped node masses.

    ``node_force(t, v)`` returns external node forces and their derivative
    with respect to the node velocity (a diagonal tangent).  The prescribed
    DOFs follow ``motion(t) -> (x, v, a)``.
    """

    law: Law
    element_length: float
    node_mass: np.ndarray
    pretension: np.ndarray  # per element, N
    takeup_node: int | None = None
    takeup_mass: float = 0.0
    gravity: float = 9.81
    node_force: NodeForce | None = None
    prescribed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    motion: Motion | None = None
    kernels: Kernels | None = None

    def __post_init__(self):
        self.n = len(self.node_mass)
        self.kernels = self.kernels or load(type(self.law))
        self.B = incidence(self.n, self.takeup_node)
        self.BT = self.B.T.tocsr()
        self.n_dof = self.B.shape[1]
        masses = np.append(self.node_mass, [self.takeup_mass] if self.takeup_node is not None else [])
        self.mass = sps.diags(masses).tocsr()
        self.linear = self.kernels.linear and self.node_force is None
        self._params = tuple(self.law.values.values())
        self._external = np.zeros(self.n_dof)
        if self.takeup_node is not None:
            self._external[self.n] = self.takeup_mass * self.gravity
        self.prescribed = np.asarray(self.prescribed, dtype=int)
        self._element_tangents = None

    # -- the integrators' system protocol -------------------------------------------------
    def force(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Net generalised force F = f_ext - f_int, so that M·a = F."""
        f = self._external - self.BT @ self.tension(x, v)
        if self.node_force is not None:
            f[: self.n] += self.node_force(t, v[: self.n])[0]
        return f

    def tangents(self, t: float, x: np.ndarray, v: np.ndarray):
        """(K, C) = (-dF/dx, -dF/dv), sparse."""
        if self._element_tangents is None or not self.kernels.linear:
            k, c = self._element_call(self.kernels.tangents, x, v)
            self._element_tangents = tuple(
                (self.BT @ sps.diags(np.broadcast_to(d, self.n)) @ self.B).tocsr() for d in (k, c))
        K, C = self._element_tangents
        if self.node_force is not None:
            dfdv = np.zeros(self.n_dof)
            dfdv[: self.n] = self.node_force(t, v[: self.n])[1]
            C = C - sps.diags(dfdv)
        return K.tocsr(), C.tocsr()

    def describe_dof(self, i: int) -> str:
        return f"node {i}" if i < self.n else "take-up carriage"

    # -- outputs ----------------------------------------------------------------------------
    def _element_call(self, kernel, x, v):
        return kernel(self.B @ x, self.B @ v, self.element_length, *self._params)

    def tension(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total element tension, pretension included, N."""
        return self.pretension + self._element_call(self.kernels.tension, x, v)

    def energies(self, x: np.ndarray, v: np.ndarray) -> tuple[float, float, float]:
        """(kinetic J, potential J, dissipated power W) of the ring.

        The potential counts pretension work Σ T0·Δ and the carriage's
        gravity -M_t g y, so that it is the U of the Lagrangian.
        """
        delta = self.B @ x
        kinetic = 0.5 * float(v @ (self.mass @ v))
        strain = np.broadcast_to(self._element_call(self.kernels.potential, x, v), self.n)
        potential = float(np.sum(strain + self.pretension * delta) - self._external @ x)
        power = float(np.sum(np.broadcast_to(self._element_call(self.kernels.power, x, v), self.n)))
        return kinetic, potential, power
