"""The Newmark family as one generalised-α scheme; each method supplies its coefficients.

Residual at the stage: M·a_{n+1-αm} = F(t_{n+1-αf}, x_{n+1-αf}, v_{n+1-αf}), with
y_{n+1-α} = (1-α)·y_{n+1} + α·y_n and the Newmark updates
x_{n+1} = x_n + Δt·v_n + Δt²·((½-β)·a_n + β·a_{n+1}),  v_{n+1} = v_n + Δt·((1-γ)·a_n + γ·a_{n+1}).
The unknown is the stage displacement x* = x_{n+1-αf}.  Massless internal
coordinates are integrated by the same velocity update (for γ = ½: the
trapezoidal rule on their first-order equations).
"""

from __future__ import annotations

from beltlab.integrators.base import TINY, Integrator, register
from beltlab.integrators.table import Table, TableMethod


class GeneralizedAlphaFamily(TableMethod):
    """Base of the family: subclasses return (alpha_m, alpha_f, beta, gamma) from their options."""

    def coefficients(self) -> tuple[float, float, float, float]:
        raise NotImplementedError

    def table(self) -> Table:
        """The unknown is x* = x_{n+1-αf}: x_{n+1} = (x* - αf·x_n)/(1 - αf); the maps are
        evaluated at x* = x_n; the predictor is x_{n+1} at constant acceleration interpolated
        to the stage as the scheme does."""
        am, af, beta, gamma = self.coefficients()
        dt = self.dt
        # a1_0 = A_v·v + A_a·a and v1_0 = v + Δt((1-γ)a + γ·a1_0), the maps at x* = x_n
        A_v, A_a = -1 / (beta * dt), -(0.5 - beta) / beta
        v1_v, v1_a = 1 + dt * gamma * A_v, dt * ((1 - gamma) + gamma * A_a)
        return Table(c=1 - af, cv=gamma / (beta * dt), ca=(1 - am) / (beta * dt**2 * (1 - af)),
                     nu_v=(1 - af) * v1_v + af, nu_a=(1 - af) * v1_a, al_v=(1 - am) * A_v,
                     al_a=(1 - am) * A_a + am, p_v=(1 - af) * dt, p_a=(1 - af) * dt**2 / 2,
                     q_x=1 - af, q_v=0, q_a=0, q_ap=0,
                     A_d=1 / ((1 - af) * beta * dt**2), A_v=A_v, A_a=A_a, beta=beta, gamma=gamma)


@register
class Newmark(GeneralizedAlphaFamily):
    """Newmark-β; the default is the average-acceleration (trapezoidal) rule."""

    name = "newmark"
    options = {**Integrator.options, "beta": 0.25, "gamma": 0.5}
    ranges = {**Integrator.ranges, "beta": (TINY, 0.5, "must be in (0, 0.5]"),
              "gamma": (0.5, 1, "must be in [0.5, 1] (below 0.5 it is unstable)")}

    def coefficients(self):
        return 0.0, 0.0, self.opts["beta"], self.opts["gamma"]

    @property
    def unconditionally_stable(self) -> bool:
        return 2 * self.opts["beta"] >= self.opts["gamma"] >= 0.5


@register
class NewmarkLinear(Newmark):
    """Newmark with linear acceleration (β = 1/6): conditionally stable, Δt·ω < 2√3."""

    name = "newmark-linear"
    options = {**Integrator.options, "beta": 1 / 6, "gamma": 0.5}


@register
class HHT(GeneralizedAlphaFamily):
    """Hilber–Hughes–Taylor α (α ∈ [-1/3, 0]): numerical damping of the high modes."""

    name = "hht"
    options = {**Integrator.options, "alpha": -0.05}
    ranges = {**Integrator.ranges, "alpha": (-1 / 3, 0, "must be in [-1/3, 0]")}

    def coefficients(self):
        a = self.opts["alpha"]
        return 0.0, -a, (1 - a) ** 2 / 4, 0.5 - a


@register
class GeneralizedAlpha(GeneralizedAlphaFamily):
    """Chung–Hulbert generalised-α, set by the spectral radius at infinity ρ∞ ∈ [0, 1]."""

    name = "generalized-alpha"
    options = {**Integrator.options, "rho_inf": 0.8}
    ranges = {**Integrator.ranges, "rho_inf": (0, 1, "must be in [0, 1]")}

    def coefficients(self):
        r = self.opts["rho_inf"]
        am, af = (2 * r - 1) / (r + 1), r / (r + 1)
        return am, af, (1 - am + af) ** 2 / 4, 0.5 - am + af
