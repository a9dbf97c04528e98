"""The system protocol, the step state, the integrator registry and the implicit stage solve."""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, replace
from importlib.metadata import entry_points
from typing import ClassVar, Protocol

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from beltlab.integrators.newton import Newton, NotConverged


class System(Protocol):
    """What an integrator needs: M·a = F(t, x, v), with some DOFs prescribed."""

    n_dof: int
    mass: sps.spmatrix  # constant
    linear: bool  # F affine in (x, v): tangents constant
    prescribed: np.ndarray  # DOF indices

    def force(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray: ...

    def tangents(self, t: float, x: np.ndarray, v: np.ndarray) -> tuple: ...  # (-dF/dx, -dF/dv)

    def motion(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def describe_dof(self, i: int) -> str: ...


@dataclass(frozen=True)
class State:
    t: float
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    iterations: int = 0  # Newton iterations of the step that produced this state
    k: int = 0  # steps since init: t = t0 + k·dt exactly, with no accumulated rounding


TINY, INF = float(np.nextafter(0.0, 1.0)), float("inf")


class IntegratorError(RuntimeError):
    """A step failed: no convergence, or a non-finite state."""


class OptionError(ValueError):
    """An unknown or out-of-range integrator option."""

    def __init__(self, key: str, value: object, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key} = {value!r}: {allowed}")


REGISTRY: dict[str, type[Integrator]] = {}


def register(cls: type[Integrator]) -> type[Integrator]:
    REGISTRY[cls.name] = cls
    return cls


def get(name: str) -> type[Integrator]:
    """An integrator class by name: a registered one, ``module:Class``, or one another package
    publishes under the entry-point group ``beltlab.integrators`` (registered on first use)."""
    if name in REGISTRY:
        return REGISTRY[name]
    if isinstance(name, str) and ":" in name:
        module, _, attr = name.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as e:
            raise OptionError("integrator", name, f"cannot import {attr!r} from {module!r} ({e})") from None
        if not (isinstance(cls, type) and issubclass(cls, Integrator)):
            raise OptionError("integrator", name, f"{attr!r} is not a subclass of integrators.Integrator")
        return cls
    for ep in entry_points(group="beltlab.integrators"):
        if ep.name == name:
            return register(ep.load())
    raise OptionError("integrator", name, f"unknown; known: {', '.join(sorted(REGISTRY))}, or module:Class")


def create(name: str, system: System, dt: float, **options) -> Integrator:
    return get(name)(system, dt, **options)


def describe(system: System, i: int) -> str:
    return system.describe_dof(i) if hasattr(system, "describe_dof") else f"DOF {i}"


class Integrator:
    """A one-step method: ``init`` gives a consistent state, ``step`` advances it by dt.

    Subclasses name themselves, list their options with defaults, and say in
    ``check_options`` which values are allowed.
    """

    name: ClassVar[str]
    options: ClassVar[dict[str, float]] = {
        "newton_rtol": 1e-10, "newton_atol": 1e-12, "newton_max_iter": 30,
    }
    # allowed closed interval of each option, and how to say it
    ranges: ClassVar[dict[str, tuple[float, float, str]]] = {
        "newton_rtol": (TINY, INF, "must be > 0"), "newton_atol": (0, INF, "must be >= 0"),
        "newton_max_iter": (1, INF, "must be >= 1"),
    }

    path: str = "python"  # the step code that ran: "python" (the reference) or "compiled"

    @property
    def unconditionally_stable(self) -> bool:
        return True

    def __init__(self, system: System, dt: float, **options):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise OptionError("dt", dt, "must be a finite number > 0")
        self.opts = self.validate(options)
        self.system, self.dt = system, float(dt)
        n = system.n_dof
        self.fixed = np.asarray(system.prescribed, dtype=int)
        self.free = np.setdiff1d(np.arange(n), self.fixed)
        self.M = sps.csr_matrix(system.mass)
        has_mass = np.diff(self.M.tocsr().indptr) > 0
        self.massive = self.free[has_mass[self.free]]
        self.massless = self.free[~has_mass[self.free]]
        self.newton = Newton.from_options(self.opts)  # the stage solve's, the stepper's tolerances

    @classmethod
    def validate(cls, options: dict) -> dict:
        """All options with defaults filled in; OptionError for an unknown or bad one."""
        for key, value in options.items():
            if key not in cls.options:
                raise OptionError(key, value, f"not an option of {cls.name}; valid: "
                                  f"{', '.join(sorted(cls.options))}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise OptionError(key, value, "must be a finite number")
            if isinstance(cls.options[key], int) and not float(value).is_integer():
                raise OptionError(key, value, "must be a whole number")  # a count: never truncated
        opts = {**cls.options, **options}
        opts = {k: int(v) if isinstance(cls.options[k], int) else v for k, v in opts.items()}
        cls.check_options(opts)
        return opts

    @classmethod
    def check_options(cls, opts: dict) -> None:
        for key, (lo, hi, allowed) in cls.ranges.items():
            if not lo <= opts[key] <= hi:
                raise OptionError(key, opts[key], allowed)

    def _motion(self, t: float):
        if len(self.fixed) == 0:
            return (np.zeros(0),) * 3
        return self.system.motion(t)

    def init(self, t0: float, x0: np.ndarray, v0: np.ndarray) -> State:
        """A consistent initial state, without inverting a singular mass matrix.

        Massless free DOFs (internal coordinates of a law) get the rates that
        satisfy their first-order equations F_q(x, v) = 0, by Newton on the
        damping block; they start with zero acceleration.  The DOFs with mass
        then get M_mm a_m = F_m - M_mp a_p.
        """
        x, v = np.array(x0, dtype=float), np.array(v0, dtype=float)
        a = np.zeros_like(x)
        xp, vp, a[self.fixed] = self._motion(t0)
        x[self.fixed], v[self.fixed] = xp, vp
        q = self.massless
        for _ in range(self.newton.max_iter):
            if len(q) == 0:
                break
            Fq = self.system.force(t0, x, v)[q]
            C = sps.csr_matrix(self.system.tangents(t0, x, v)[1])[q][:, q].tocsc()
            dv = spla.spsolve(C, Fq) if len(q) > 1 else Fq / C.toarray().ravel()
            v[q] += dv
            if self.newton.converged(np.max(np.abs(dv)), np.max(np.abs(v))):
                break
        m = self.massive
        rhs = self.system.force(t0, x, v)[m] - (self.M @ a)[m]
        a[m] = spla.splu(self.M[m][:, m].tocsc()).solve(rhs)
        self.t0 = float(t0)
        return State(float(t0), x, v, a)

    def step(self, s: State) -> State:
        raise NotImplementedError

    # -- shared by the implicit methods ---------------------------------------------------
    def solve_stage(self, t: float, x0: np.ndarray, xs: np.ndarray, nu: np.ndarray,
                    alpha: np.ndarray, cv: float, ca: float):
        """Solve M·a* = F(t, x*, v*) for the stage displacement x* on the free DOFs.

        The method fixes v* = cv·(x* - x0) + nu and a* = ca·(x* - x0) + alpha;
        ``xs`` holds the initial guess and the prescribed stage values.  Newton
        uses the effective matrix K + cv·C + ca·M.  A linear system factorises
        it once.  Otherwise the factorisation is kept across iterations and
        steps (modified Newton) and refreshed from the current tangents
        whenever a correction shrinks by less than ``REFRESH`` (or they are
        ``Newton.KEEP`` steps old), which keeps full-Newton robustness at a
        fraction of the refactorisations.
        Returns (x*, v*, a*, iterations).
        """
        f, sysm = self.free, self.system

        def residual(xs):
            return (self.M @ (ca * (xs - x0) + alpha))[f] - sysm.force(t, xs, cv * (xs - x0) + nu)[f]

        def jacobian(xs):
            K, C = sysm.tangents(t, xs, cv * (xs - x0) + nu)
            return sps.csr_matrix(K + cv * C + ca * self.M)[f][:, f].tocsc()
        try:
            xs, it = self.newton.solve(residual, jacobian, xs.copy(), f, x0, sysm.linear)
        except NotConverged as e:
            raise IntegratorError(
                f"{self.name}: Newton did not converge at t = {t:.6g} s after {e.iterations} iterations "
                f"(last correction {e.size:.3g} at {describe(sysm, f[e.worst])}); try a smaller dt or a "
                f"larger newton_max_iter") from None
        return xs, cv * (xs - x0) + nu, ca * (xs - x0) + alpha, it

    REFRESH = Newton.REFRESH

    loop = None  # the compiled loop running this method, if any (integrators.driver)
    restored: dict | None = None  # solver state from a checkpoint, for a loop made later

    def solver_state(self) -> dict[str, np.ndarray]:
        """The matrix behind the kept factorisation (and the compiled loop's kept state), so a
        resumed run repeats the same arithmetic: copies, which further steps leave as they are."""
        out = {} if self.loop is None else self.loop.solver_state()
        if self.newton.lu is not None:
            J = self.newton.J
            out |= {"J_data": J.data, "J_indices": J.indices, "J_indptr": J.indptr,
                    "J_shape": np.array(J.shape), "J_fresh": np.array(self.newton.fresh),
                    "J_age": np.array(self.newton.age)}
        return {k: np.array(v, copy=True) for k, v in out.items()}

    def restore_solver_state(self, saved) -> None:
        self.restored = saved
        if "J_data" in saved:
            J = sps.csc_matrix((saved["J_data"], saved["J_indices"], saved["J_indptr"]),
                               shape=tuple(saved["J_shape"]))
            self.newton.factorise(J)
            self.newton.fresh = bool(saved["J_fresh"])
            self.newton.age = int(saved.get("J_age", 0))

    def next_time(self, s: State) -> float:
        return self.t0 + (s.k + 1) * self.dt

    def finish(self, s: State, x, v, a, iterations: int) -> State:
        """The state one step on, with the prescribed DOFs reset to their exact motion."""
        t = self.next_time(s)
        x[self.fixed], v[self.fixed], a[self.fixed] = self._motion(t)
        return replace(s, t=t, x=x, v=v, a=a, iterations=iterations, k=s.k + 1)


def equilibrium(system: System, t: float, x: np.ndarray, v: np.ndarray | None = None,
                rtol: float = 1e-12, max_iter: int = 50):
    """A steady state F(t, x, v) = 0 on the free DOFs at given velocities (rest by default),
    the prescribed DOFs held, by Newton on K."""
    x = np.array(x, dtype=float)
    free = np.setdiff1d(np.arange(system.n_dof), np.asarray(system.prescribed, dtype=int))
    v = np.zeros_like(x) if v is None else np.asarray(v, dtype=float)
    for _ in range(max_iter):
        F = system.force(t, x, v)[free]
        K = sps.csr_matrix(system.tangents(t, x, v)[0])[free][:, free].tocsc()
        try:
            dx = spla.splu(K).solve(F)
        except RuntimeError:  # singular: nothing holds the system still (a creeping law)
            raise IntegratorError("no static equilibrium: the stiffness at rest is singular") from None
        x[free] += dx
        if np.max(np.abs(dx)) <= rtol * max(1.0, np.max(np.abs(x))):
            return x
    raise IntegratorError(f"no static equilibrium after {max_iter} Newton iterations")
