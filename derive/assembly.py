"""Assembly of the ring system from the element kernels, vectorised over elements.

DOFs: the n node displacements, then (with a gravity take-up) the carriage
travel y, then the law's internal coordinates, m per element (massless).
Each element's coordinates ε_e = (Δ_e, q_e1..q_em) are E·x + ε0 with a
constant strain operator E (Δ_e = x_{e+1} - x_e, plus y at the take-up) and
the pre-strain ε0 that carries the pretension.  So the internal force is
Eᵀ·f(ε, ε̇) and the tangents are Eᵀ·blockdiag(∂f)·E.  The class implements
the integrators' system protocol; what forces act on the nodes (running
resistance, drives) is passed in, not known here.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps

from beltlab.derive.errors import DerivationError
from beltlab.derive.kernels import Kernels, load
from beltlab.rheology import Law

NodeForce = Callable[[float, np.ndarray], tuple[np.ndarray, np.ndarray]]
Motion = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
# (t, x_nodes, v_nodes) -> (f, Kc, Cc): node forces that depend on the state, such as a speed
# controller's, with Kc = -df/dx and Cc = -df/dv as sparse n×n matrices.  A controller that takes
# a ``tangents`` keyword is asked with tangents=False where its force alone is needed.
Controller = Callable[[float, np.ndarray, np.ndarray], tuple[np.ndarray, sps.spmatrix, sps.spmatrix]]


def _takes_tangents(controller) -> bool:
    try:
        return controller is not None and "tangents" in inspect.signature(controller).parameters
    except (TypeError, ValueError):  # a callable without a signature
        return False


@dataclass(frozen=True)
class NodalFriction:
    """Node forces f = g(t) - (r(t) + c(|v|))·tanh(v/v_eps): loads and smoothed resistance.

    g and r are constant vectors, plus ``varying(t) -> (dg, dr)`` on the few
    ``varying_nodes`` (driven or braked pulleys); one with ``vectorized = True`` also takes an
    array of times and returns a row per time (see ``integrators.inputs._at_times``).
    ``curves`` (n × K, N) adds a resistance that depends on the speed, linear in |v| between
    the ``speeds`` (K, from 0) and held beyond the last; a curve that starts from 0 makes the
    breakaway smooth whatever v_eps.  One explicit form, so that the compiled loops can
    evaluate the constant part without calling back into Python.
    """

    load: np.ndarray
    resistance: np.ndarray
    v_eps: float
    varying_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    varying: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None
    speeds: np.ndarray | None = None
    curves: np.ndarray | None = None

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        g, r = self.load.astype(float), self.resistance.astype(float)
        if self.varying is not None:
            dg, dr = self.varying(t)
            g[self.varying_nodes] += dg
            r[self.varying_nodes] += dr
        return g, r

    def varying_force(self, t: float, v: np.ndarray) -> np.ndarray:
        """The force of the varying terms alone, at ``varying_nodes`` (what a pulley applies)."""
        dg, dr = self.varying(t)
        return dg - dr * np.tanh(v[self.varying_nodes] / self.v_eps)

    def curve(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c(|v|), dc/d|v|) of the speed-dependent resistance; v is (..., n)."""
        if self.curves is None:
            return np.zeros_like(v), np.zeros_like(v)
        u = np.abs(v)
        k = np.clip(np.searchsorted(self.speeds, u, side="right") - 1, 0, len(self.speeds) - 2)
        node = np.broadcast_to(np.arange(v.shape[-1]), v.shape)
        lo, hi = self.curves[node, k], self.curves[node, k + 1]
        slope = (hi - lo) / (self.speeds[k + 1] - self.speeds[k])
        beyond = u >= self.speeds[-1]
        return np.where(beyond, hi, lo + slope * (u - self.speeds[k])), np.where(beyond, 0.0, slope)

    def resistance_force(self, t: float, v: np.ndarray) -> np.ndarray:
        """The resistance alone, (r + c(|v|))·tanh(v/v_eps): what the belt's motion pays."""
        return (self.at(t)[1] + self.curve(v)[0]) * np.tanh(v / self.v_eps)

    def __call__(self, t: float, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, r = self.at(t)
        c, dc = self.curve(v)
        th = np.tanh(v / self.v_eps)
        return g - (r + c) * th, -(r + c) / self.v_eps * (1 - th**2) - dc * np.abs(th)


@dataclass(frozen=True)
class CarriageForce:
    """What acts on a take-up carriage besides its constant pull, with its tangents:

    F = -B·tanh(ẏ/v_eps) - c·ẏ - c_lim·(ẏ - clip(ẏ, ±v_max)) - k_end·(y - clip(y, ±y_max)),

    a Coulomb force B (carriage friction, a winch's or a relief valve's band, a capstan brake),
    viscous damping c (a cylinder), a speed limit v_max held by c_lim (a winch), and elastic end
    stops k_end beyond ±y_max.  Dissipative but for the end stops, whose energy is stored.
    """

    friction: float = 0.0
    damping: float = 0.0
    v_eps: float = 0.01
    speed_limit: float = np.inf
    limit_damping: float = 0.0
    travel: float = np.inf
    end_stiffness: float = 0.0

    def __call__(self, y: float, v: float) -> tuple[float, float, float]:
        """(F, dF/dy, dF/dẏ)."""
        th = np.tanh(v / self.v_eps)
        over_v = v - np.clip(v, -self.speed_limit, self.speed_limit)
        over_y = y - np.clip(y, -self.travel, self.travel)
        F = -self.friction * th - self.damping * v - self.limit_damping * over_v - self.end_stiffness * over_y
        dFdv = -self.friction / self.v_eps * (1 - th**2) - self.damping - self.limit_damping * (over_v != 0)
        return float(F), -self.end_stiffness * float(over_y != 0), float(dFdv)

    def power(self, v: float) -> float:
        """Power dissipated, W."""
        over_v = v - np.clip(v, -self.speed_limit, self.speed_limit)
        return float(self.friction * np.tanh(v / self.v_eps) * v + self.damping * v * v
                     + self.limit_damping * over_v * v)

    def energy(self, y: float) -> float:
        """Energy stored in the end stops, J."""
        return 0.5 * self.end_stiffness * float(y - np.clip(y, -self.travel, self.travel)) ** 2


def strain_operator(n: int, takeup: int | None, m: int, reeving: float = 2.0) -> sps.csr_matrix:
    """E: rows e·(m+1) + j give element e's coordinate j (0 = elongation).

    A carriage on ``reeving`` strands takes up reeving·y of belt, half in each element beside it.
    """
    size, first_q = m + 1, n + (takeup is not None)
    e = np.arange(n)
    rows, cols, vals = [e * size, e * size], [(e + 1) % n, e], [np.ones(n), -np.ones(n)]
    if takeup is not None:
        rows.append(np.array([takeup - 1, takeup]) * size)
        cols.append(np.array([n, n]))
        vals.append(np.full(2, reeving / 2))
    for j in range(1, size):
        rows.append(e * size + j)
        cols.append(first_q + e * m + j - 1)
        vals.append(np.ones(n))
    return sps.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n * size, first_q + n * m))


def prestrain(kernels: Kernels, l: float, params: tuple, tension: float,
              guess=None) -> tuple[np.ndarray, bool]:
    """Element coordinates at rest under ``tension``: f(ε0, 0) = (tension, 0, ..., 0).

    Returns (ε0, True) for a law with a static equilibrium.  A law without one
    (Maxwell: its dashpot creeps under any load) gets the instantaneous state,
    the internal coordinates at zero, and False.
    """
    size = kernels.size
    rhs = np.zeros(size)
    rhs[0] = tension
    zero = np.zeros(size)

    def call(kernel, eps):
        return np.array(kernel(eps[0], 0.0, *eps[1:], *zero[1:], l, *params), dtype=float)

    for free in (slice(None), slice(0, 1)):  # full equilibrium, else the elongation alone
        eps = np.zeros(size) if guess is None else np.array(guess, dtype=float)
        for _ in range(50):
            K = call(kernels.stiffness, eps).reshape(size, size)[free, free]
            if abs(np.linalg.det(K)) <= 1e-12 * np.abs(K).max() ** K.shape[0]:
                break
            step = np.linalg.solve(K, (rhs - call(kernels.forces, eps))[free])
            eps[free] += step
            if np.max(np.abs(step)) <= 1e-14 * max(1.0, np.max(np.abs(eps))):
                stable_at_rest(kernels, l, params, tension, eps)
                return eps, free == slice(None)
    raise DerivationError(f"{kernels.law.where()}: no rest state under tension {tension:g} N")


def stable_at_rest(kernels: Kernels, l: float, params: tuple, tension: float, eps: np.ndarray) -> None:
    """A ``DerivationError`` unless the element is stable at its rest state ``eps`` under
    ``tension`` with these parameter values: U convex there (∂f/∂(δ, q) positive semi-definite)
    and D non-negative (∂f/∂(δ̇, q̇) positive semi-definite), to rounding."""
    size, zero = kernels.size, np.zeros(kernels.size)
    checks = ((kernels.stiffness, "stiffness", "U must be convex at rest under the pretension"),
              (kernels.damping, "damping", "D must be non-negative"))
    for kernel, name, what in checks:
        M = np.array(kernel(eps[0], 0.0, *eps[1:], *zero[1:], l, *params), dtype=float).reshape(size, size)
        lowest = float(np.linalg.eigvalsh((M + M.T) / 2)[0])
        if not np.isfinite(M).all() or lowest < -1e-9 * max(np.abs(M).max(), 1e-300):
            raise DerivationError(f"{kernels.law.where()}: {what} ({tension:g} N): the element's "
                                  f"{name} matrix has the eigenvalue {lowest:.4g} "
                                  f"(element of {l:g} m, parameters {', '.join(f'{p:g}' for p in params)})")


@dataclass
class Ring:
    """An endless belt of n equal elements with lumped node masses.

    ``pretension`` is the uniform tension of the rest state.  A gravity carriage hangs on
    ``reeving`` belt strands: it weighs ``takeup_weight`` (N, default M_t·g) and accelerates
    ``takeup_mass`` (which may include mass that does not weigh on it, such as a pulley's);
    ``carriage`` adds its friction, damping and end stops.  ``node_force(t, v)``
    returns external node forces and their derivative with respect to the node
    velocity (a diagonal tangent).  ``controller(t, x, v)`` adds node forces that depend on
    node displacements and velocities, with their full tangents (see ``Controller``).
    The prescribed DOFs follow ``motion(t)``; a motion with ``vectorized = True`` also takes
    an array of times and returns a row per time (the compiled loops ask for several chunks at
    once: a motion is a function of time alone).
    """

    law: Law
    element_length: float
    node_mass: np.ndarray
    pretension: float = 0.0
    takeup_node: int | None = None
    takeup_mass: float = 0.0
    gravity: float = 9.81
    reeving: float = 2.0
    takeup_weight: float | None = None
    carriage: CarriageForce | None = None
    node_force: NodeForce | None = None
    prescribed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    motion: Motion | None = None
    kernels: Kernels | None = None
    controller: Controller | None = None

    def __post_init__(self):
        self.n = n = len(self.node_mass)
        self.kernels = k = self.kernels or load(type(self.law))
        self.size = size = k.size
        self.E = strain_operator(n, self.takeup_node, size - 1, self.reeving)
        self.ET = self.E.T.tocsr()
        self.n_dof = self.E.shape[1]
        self.internal = np.arange(n + (self.takeup_node is not None), self.n_dof)
        masses = np.zeros(self.n_dof)
        masses[:n] = self.node_mass
        if self.takeup_node is not None:
            masses[n] = self.takeup_mass
        self.mass, self._masses = sps.diags(masses).tocsr(), masses
        self.linear = k.linear and self.node_force is None and self.controller is None \
            and self.carriage is None
        self._params = tuple(self.law.values.values())
        self._force_only = _takes_tangents(self.controller)
        self._external = np.zeros(self.n_dof)
        if self.takeup_node is not None:
            self._external[n] = self.takeup_mass * self.gravity if self.takeup_weight is None \
                else self.takeup_weight
        self.prescribed = np.asarray(self.prescribed, dtype=int)
        guess = self.law.rest_guess(self.law.values, self.element_length, self.pretension) \
            if self.pretension > 0 else None
        eps0, self.holds_pretension = prestrain(k, self.element_length, self._params, self.pretension, guess)
        self._eps0 = np.tile(eps0, n)
        self._U0 = self._sum(self._call(k.potential, np.zeros(self.n_dof), np.zeros(self.n_dof)))
        block = np.arange(n * size).reshape(n, size)
        self._rows = np.repeat(block, size, axis=1).ravel()
        self._cols = np.tile(block, (1, size)).ravel()
        self._element_tangents = None

    # -- the integrators' system protocol -------------------------------------------------
    def force(self, t: float, x: np.ndarray, v: np.ndarray,
              element_forces: np.ndarray | None = None) -> np.ndarray:
        """Net generalised force F = f_ext - f_int, so that M·a = F; ``element_forces`` are those
        of (x, v) when the caller has them already."""
        ef = self.element_forces(x, v) if element_forces is None else element_forces
        f = self._external - self.ET @ ef.ravel()
        if self.node_force is not None:
            f[: self.n] += self.node_force(t, v[: self.n])[0]
        if self.carriage is not None:
            f[self.n] += self.carriage(x[self.n], v[self.n])[0]
        if self.controller is not None:
            f[: self.n] += self.controller_force(t, x[: self.n], v[: self.n])
        return f

    def controller_force(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The controller's node forces at node state (x, v), without its tangents if it can."""
        if self._force_only:
            return self.controller(t, x, v, tangents=False)[0]
        return self.controller(t, x, v)[0]

    def tangents(self, t: float, x: np.ndarray, v: np.ndarray):
        """(K, C) = (-dF/dx, -dF/dv), sparse."""
        if self._element_tangents is None or not self.kernels.linear:
            self._element_tangents = tuple(
                (self.ET @ self._blocks(self._call(kern, x, v)) @ self.E).tocsr()
                for kern in (self.kernels.stiffness, self.kernels.damping))
        K, C = self._element_tangents
        if self.node_force is not None:
            dfdv = np.zeros(self.n_dof)
            dfdv[: self.n] = self.node_force(t, v[: self.n])[1]
            C = C - sps.diags(dfdv)
        if self.controller is not None:
            _, Kc, Cc = self.controller(t, x[: self.n], v[: self.n])
            K, C = K + self._node_block(Kc), C + self._node_block(Cc)
        if self.carriage is not None:
            _, dfdy, dfdv = self.carriage(x[self.n], v[self.n])
            at = sps.csr_matrix(([1.0], ([self.n], [self.n])), shape=(self.n_dof, self.n_dof))
            K, C = K - dfdy * at, C - dfdv * at
        return K, C

    def element_form(self):
        """The fields of the integrators' ``ElementForm`` (any law: its element kernels, the
        strain operator and the pre-strain, with its node terms); None for
        node forces without an explicit form or parameters that are not numbers."""
        node = self._node_form()
        params = np.array([float(p) if np.ndim(p) == 0 else np.nan for p in self._params])
        if node is None or not np.all(np.isfinite(params)):
            return None
        k = self.kernels
        return {"mass": self.mass.diagonal(), "external": self._external.copy(), "E": self.E,
                "eps0": self._eps0, "size": self.size, "length": float(self.element_length),
                "params": params, "kernels": (k.forces, k.stiffness, k.damping),
                "passes": (k.element_forces, k.element_tangents),
                "constant_tangents": bool(k.linear), **node}

    def _node_form(self):
        """The node terms of the compiled forms: loads and resistance (``NodalFriction``, with
        its speed curves) and a controller's ``source_term`` (an ``integrators.sources.SourceTerm``);
        None when a node force, a controller or a carriage force has no explicit form."""
        nf, ctrl = self.node_force, self.controller
        source = None if ctrl is None else getattr(ctrl, "source_term", None)
        if (ctrl is not None and source is None) or getattr(self, "carriage", None) is not None \
                or not (nf is None or isinstance(nf, NodalFriction)):
            return None
        load, friction = np.zeros(self.n_dof), np.zeros(self.n_dof)
        varying, vary, speeds, curves = np.zeros(0, dtype=np.int64), None, None, None
        if nf is not None:
            load[: self.n], friction[: self.n] = nf.load, nf.resistance
            varying, vary = np.asarray(nf.varying_nodes, dtype=np.int64), nf.varying
            if nf.curves is not None:
                speeds = np.asarray(nf.speeds, dtype=float)
                curves = np.zeros((self.n_dof, len(speeds)))
                curves[: self.n] = nf.curves
        return {"load": load, "friction": friction, "v_eps": float(nf.v_eps) if nf else 1.0,
                "varying_dofs": varying, "varying": vary, "speeds": speeds, "curves": curves,
                "source": source}

    def _node_block(self, A) -> sps.csr_matrix:
        """An n×n node matrix placed in the node rows and columns of the DOF matrix."""
        A = sps.coo_matrix(A)
        return sps.csr_matrix((A.data, (A.row, A.col)), shape=(self.n_dof, self.n_dof))

    def describe_dof(self, i: int) -> str:
        if i < self.n:
            return f"node {i}"
        if self.takeup_node is not None and i == self.n:
            return "take-up carriage"
        e, j = divmod(i - int(self.internal[0]), self.size - 1)
        return f"internal coordinate {self.law.internal[j]} of element {e}"

    # -- element evaluation -----------------------------------------------------------------
    def strains(self, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """The kernels' state arguments at (x, v): per element (δ, δ̇, q..., q̇...); a caller that
        evaluates several kernels at one state passes them on (``strains=``)."""
        eps = (self.E @ x + self._eps0).reshape(self.n, self.size).T
        rate = (self.E @ v).reshape(self.n, self.size).T
        return (eps[0], rate[0], *eps[1:], *rate[1:])

    def _call(self, kernel, x, v, strains=None):
        return kernel(*(strains or self.strains(x, v)), self.element_length, *self._params)

    def _blocks(self, entries) -> sps.csr_matrix:
        N = self.n * self.size
        return sps.csr_matrix((self._columns(entries).ravel(), (self._rows, self._cols)), shape=(N, N))

    def _sum(self, values) -> float:
        """The sum over the elements of a kernel's value (a number stands for every element)."""
        return float(np.sum(values if np.ndim(values) else np.full(self.n, values, dtype=float)))

    def _columns(self, values) -> np.ndarray:
        """(n, k): the kernels' k values per element (a number stands for every element)."""
        return np.column_stack([np.full(self.n, c, dtype=float) if np.ndim(c) == 0 else
                                np.asarray(c, dtype=float) for c in values])

    def element_forces(self, x: np.ndarray, v: np.ndarray, strains=None) -> np.ndarray:
        """f per element, shape (n, 1 + m): tension, then internal residuals."""
        return self._columns(self._call(self.kernels.forces, x, v, strains))

    def tension(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total element tension, pretension included, N."""
        return self.element_forces(x, v)[:, 0]

    def energies(self, x: np.ndarray, v: np.ndarray, strains=None) -> tuple[float, float, float]:
        """(kinetic J, potential J, dissipated power W) of the ring.  The potential is
        U(ε) - U(ε0) - M_t·g·y, the U of the Lagrangian measured from the rest state."""
        strains = strains or self.strains(x, v)
        kinetic = 0.5 * float(v @ (self._masses * v))
        stored = self._sum(self._call(self.kernels.potential, x, v, strains))
        potential = stored - self._U0 - self._external @ x
        power = self._sum(self._call(self.kernels.power, x, v, strains))
        if self.carriage is not None:  # the carriage's dissipation counts with the belt's
            potential += self.carriage.energy(x[self.n])
            power += self.carriage.power(v[self.n])
        return kinetic, potential, power
