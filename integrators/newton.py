"""The one Newton of the fixed-step methods: modified Newton with kept factors, one set of
tolerances (the options ``newton_rtol``, ``newton_atol``, ``newton_max_iter``).

The Python steps solve their stage with ``Newton.solve``; the compiled loops run the same
rule with the same object's tolerances (``Compiled`` and ``CompiledElements`` read them from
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
    ``REFRESH``; a linear system factorises once.  Converged when the correction is at most
    rtol·(the size of the step from the origin) + atol."""

    REFRESH: ClassVar[float] = 0.1

    def __init__(self, rtol: float, atol: float, max_iter: int):
        self.rtol, self.atol, self.max_iter = float(rtol), float(atol), int(max_iter)
        self.lu, self.J, self.fresh = None, None, False

    @classmethod
    def from_options(cls, opts: dict) -> Newton:
        return cls(opts["newton_rtol"], opts["newton_atol"], opts["newton_max_iter"])

    def converged(self, size: float, scale: float) -> bool:
        return size <= self.rtol * scale + self.atol

    def factorise(self, J) -> None:
        self.lu, self.J, self.fresh = spla.splu(J), J, True

    def solve(self, residual: Callable[[np.ndarray], np.ndarray], jacobian: Callable[[np.ndarray], object],
              y: np.ndarray, free: np.ndarray, origin: np.ndarray, linear: bool) -> tuple[np.ndarray, int]:
        """Solve residual(y)[free] = 0 for y[free], from y (changed in place); ``jacobian(y)``
        is the tangent on the free unknowns (sparse, CSC).  Returns (y, iterations); raises
        ``NotConverged``."""
        last, size, dx = np.inf, np.inf, np.zeros(len(free))
        for it in range(1, self.max_iter + 1):
            G = residual(y)
            if self.lu is None:
                self.factorise(jacobian(y))
            dx = self.lu.solve(-G)
            size = np.max(np.abs(dx), initial=0.0)
            if not linear and size > self.REFRESH * last and not self.fresh:
                self.factorise(jacobian(y))  # slow contraction: use the current tangent
                dx = self.lu.solve(-G)
                size = np.max(np.abs(dx), initial=0.0)
            self.fresh = False
            y[free] += dx
            if linear or self.converged(size, np.max(np.abs(y[free] - origin[free]), initial=0.0)):
                return y, it
            if not np.isfinite(size):
                break
            last = size
        bad = np.abs(dx)
        raise NotConverged(it, size, int(np.argmax(np.where(np.isfinite(bad), bad, np.inf))))
