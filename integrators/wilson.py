"""Wilson-θ (Bathe): linear acceleration over [t, t + θΔt], solved at t + θΔt."""

from __future__ import annotations

import warnings

from integrators.base import INF, Integrator, State, register

STABLE_THETA = 1.37


@register
class Wilson(Integrator):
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

    def table(self):
        """The step below as coefficients (for the compiled loop)."""
        from integrators.compiled import Table

        th, dt = self.opts["theta"], self.dt
        tau = th * dt
        a0, a1 = 6 / tau**2, 3 / tau
        return Table(c=th, cv=a1, ca=a0, nu_v=-2, nu_a=-tau / 2, al_v=-2 * a1, al_a=-2, p_v=tau,
                     p_a=tau**2 / 2, q_x=0, q_v=2 * a1 / a0, q_a=(3 - th) / a0, q_ap=th / a0,
                     A_d=a0 / th, A_v=-2 * a1 / th, A_a=1 - 3 / th, beta=1 / 6, gamma=0.5)

    def step(self, s: State) -> State:
        th, dt = self.opts["theta"], self.dt
        tau = th * dt
        a0, a1 = 6 / tau**2, 3 / tau
        nu = -2 * s.v - tau / 2 * s.a  # v* = a1 (x* - x) + nu
        alpha = -2 * a1 * s.v - 2 * s.a  # a* = a0 (x* - x) + alpha
        xs = s.x + tau * s.v + tau**2 / 2 * s.a  # predictor: constant acceleration
        if len(self.fixed):
            # Prescribed DOFs: acceleration extrapolated linearly, as Wilson-θ treats loads.
            ap = s.a[self.fixed] + th * (self._motion(self.next_time(s))[2] - s.a[self.fixed])
            xs[self.fixed] = s.x[self.fixed] + (ap - alpha[self.fixed]) / a0
        xs, _, as_, it = self.solve_stage(s.t + tau, s.x, xs, nu, alpha, a1, a0)
        a = s.a + (as_ - s.a) / th
        v = s.v + dt / 2 * (a + s.a)
        x = s.x + dt * s.v + dt**2 / 6 * (a + 2 * s.a)
        return self.finish(s, x, v, a, it)
