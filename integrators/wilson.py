"""Wilson-θ (Bathe): linear acceleration over [t, t + θΔt], solved at t + θΔt."""

from __future__ import annotations

import warnings

from beltlab.integrators.base import INF, Integrator, register
from beltlab.integrators.table import Table, TableMethod

STABLE_THETA = 1.37


@register
class Wilson(TableMethod):
    name = "wilson"
    options = {**Integrator.options, "theta": 1.4}
    ranges = {**Integrator.ranges,
              "theta": (1, INF, f"must be >= 1 (>= {STABLE_THETA} for unconditional stability)")}

    @property
    def unconditionally_stable(self) -> bool:
        return self.opts["theta"] >= STABLE_THETA

    def __init__(self, system, dt, **options):
        super().__init__(system, dt, **options)
        if self.opts["theta"] < STABLE_THETA:
            warnings.warn(f"wilson: theta = {self.opts['theta']} < {STABLE_THETA}: the method is "
                          "then not unconditionally stable", stacklevel=2)

    def table(self) -> Table:
        """Linear acceleration over τ = θΔt: v* = a1·d + ..., a* = a0·d + ... with a0 = 6/τ²,
        a1 = 3/τ; the prescribed DOFs' acceleration extrapolated linearly to the stage, as
        Wilson-θ treats loads; a' = a + (a* - a)/θ."""
        th, dt = self.opts["theta"], self.dt
        tau = th * dt
        a0, a1 = 6 / tau**2, 3 / tau
        return Table(c=th, cv=a1, ca=a0, nu_v=-2, nu_a=-tau / 2, al_v=-2 * a1, al_a=-2, p_v=tau,
                     p_a=tau**2 / 2, q_x=0, q_v=2 * a1 / a0, q_a=(3 - th) / a0, q_ap=th / a0,
                     A_d=a0 / th, A_v=-2 * a1 / th, A_a=1 - 3 / th, beta=1 / 6, gamma=0.5)
