"""Each fixed-step method as a table of coefficients, and one Python step over any table.

A method supplies only ``table()``; ``TableMethod.step`` is the readable reference (and the
test oracle of the compiled stepper, which runs the same table): the stage at t + c·Δt is
solved by the shared Newton (``Integrator.solve_stage``), then the Newmark-form update.
"""

from __future__ import annotations

from typing import NamedTuple

from beltlab.integrators.base import Integrator, State


class Table(NamedTuple):
    """One step of a method, as coefficients; d = x* - x is the stage displacement increment.

    Stage at t + c·Δt: v* = cv·d + nu_v·v + nu_a·a,  a* = ca·d + al_v·v + al_a·a.
    Predictor: d = p_v·v + p_a·a; prescribed DOFs:
    d = q_x·(x_p - x) + q_v·v + q_a·a + q_ap·a_p, from the motion (x_p, a_p) at t + Δt.
    Update: a' = A_d·d + A_v·v + A_a·a,  v' = v + Δt·((1-γ)·a + γ·a'),
    x' = x + Δt·v + Δt²·((½-β)·a + β·a').
    """

    c: float
    cv: float
    ca: float
    nu_v: float
    nu_a: float
    al_v: float
    al_a: float
    p_v: float
    p_a: float
    q_x: float
    q_v: float
    q_a: float
    q_ap: float
    A_d: float
    A_v: float
    A_a: float
    beta: float
    gamma: float


class TableMethod(Integrator):
    """A one-step method given by its ``table()``; the step below is the same for all."""

    def table(self) -> Table:
        raise NotImplementedError

    def step(self, s: State) -> State:
        T, dt = self.table(), self.dt
        d = T.p_v * s.v + T.p_a * s.a  # predictor
        if len(self.fixed):
            xp, _, ap = self._motion(self.next_time(s))
            f = self.fixed
            d[f] = T.q_x * (xp - s.x[f]) + T.q_v * s.v[f] + T.q_a * s.a[f] + T.q_ap * ap
        nu, alpha = T.nu_v * s.v + T.nu_a * s.a, T.al_v * s.v + T.al_a * s.a
        xs, _, _, it = self.solve_stage(s.t + T.c * dt, s.x, s.x + d, nu, alpha, T.cv, T.ca)
        d = xs - s.x
        a = T.A_d * d + T.A_v * s.v + T.A_a * s.a
        v = s.v + dt * ((1 - T.gamma) * s.a + T.gamma * a)
        x = s.x + dt * s.v + dt * dt * ((0.5 - T.beta) * s.a + T.beta * a)
        return self.finish(s, x, v, a, it)
