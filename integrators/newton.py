"""The one Newton of the fixed-step methods: modified Newton with kept factors, one set of
tolerances (the options ``newton_rtol``, ``newton_atol``, ``newton_max_iter``).

The Python steps solve their stage with ``Newton.solve``; the compiled stepper runs the same
rule with the same object's tolerances (``CompiledElements`` reads them from
``stepper.newton``).  The adaptive scipy methods keep their own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import numpy as np
import scipy.sparse.linalg as spla


class NotConverged(RuntimeError):
    """Newton stopped: ``iterations`` done, the last correction ``size`` and the free unknown
    (an index into ``free``) where it was largest or not finite."""

    def __init__(self, iterations: int, size: float, worst: int):
        self.iterations, self.size, self.worst = iterations, size, worst
        super().__init__(f"no convergence after {iterations} iterations (last correction {size:.3g})")


class Newton:
    """Modified Newton: the factors of an earlier tangent are kept across iterations and
    steps and refreshed from the current tangent whenever a correction shrinks by less than
    ``REFRESH``, and at the first stage ``KEEP`` steps after they were made (so that the
    bound on the next correction with which the compiled loop stops stays tight); a linear
    system factorises once.  It stops at the first iterate whose
    correction would be at most rtol·(its step from the origin) + atol, and returns that
    iterate without the correction: so a compiled loop may stop on a proof that the
    correction is that small (``terms.inverse_bound``) without computing it, and still
    take the steps of this reference."""

    REFRESH: ClassVar[float] = 0.1
    KEEP: ClassVar[int] = 20  # steps at most between factorisations (LSODE's MSBP is 20)

    def __init__(self, rtol: float, atol: float, max_iter: int):
        self.rtol, self.atol, self.max_iter = float(rtol), float(atol), int(max_iter)
        self.lu, self.J, self.fresh, self.age = None, None, False, 0

    @classmethod
    def from_options(cls, opts: dict) -> Newton:
        return cls(opts["newton_rtol"], opts["newton_atol"], opts["newton_max_iter"])

    def converged(self, size: float, scale: float) -> bool:
        return size <= self.rtol * scale + self.atol

    def factorise(self, J) -> None:
        self.lu, self.J, self.fresh, self.age = spla.splu(J), J, True, 0

    def solve(self, residual: Callable[[np.ndarray], np.ndarray], jacobian: Callable[[np.ndarray], object],
              y: np.ndarray, free: np.ndarray, origin: np.ndarray, linear: bool) -> tuple[np.ndarray, int]:
        """Solve residual(y)[free] = 0 for y[free], from y (changed in place); ``jacobian(y)``
        is the tangent on the free unknowns (sparse, CSC).  Returns (y, corrections applied); raises
        ``NotConverged``."""
        if not linear and self.age >= self.KEEP:
            self.lu = None
        try:
            return self._iterate(residual, jacobian, y, free, origin, linear)
        finally:
            self.age += 1  # a step: the factors' age counts the steps since they were made

    def _iterate(self, residual, jacobian, y, free, origin, linear):
        last, size, dx = np.inf, np.inf, np.zeros(len(free))
        for it in range(1, self.max_iter + 1):
            G = residual(y)
            if self.lu is None:
                self.factorise(jacobian(y))
            dx = self.lu.solve(-G)
            size = np.max(np.abs(dx), initial=0.0)
            if linear:
                y[free] += dx
                return y, it
            if self.converged(size, np.max(np.abs(y[free] - origin[free]), initial=0.0)):
                self.fresh = False
                return y, it - 1
            if size > self.REFRESH * last and not self.fresh:
                self.factorise(jacobian(y))  # slow contraction: use the current tangent
                dx = self.lu.solve(-G)
                size = np.max(np.abs(dx), initial=0.0)
            self.fresh = False
            y[free] += dx
            if not np.isfinite(size):
                break
            last = size
        bad = np.abs(dx)
        raise NotConverged(it, size, int(np.argmax(np.where(np.isfinite(bad), bad, np.inf))))
