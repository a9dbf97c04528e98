"""The generic step over a method's table (``integrators.table``) against each method's step
written out by hand (the steps these methods had before they became tables): the same
stage, predictor, prescribed motion and update, on linear, frictional and nonlinear rings."""

import numpy as np
import pytest
from test_compiled import FIXED_STEP, ring

from beltlab import integrators
from beltlab.rheology import Nordell4, Voigt, VoigtSag


def wilson_step(self, s):
    th, dt = self.opts["theta"], self.dt
    tau = th * dt
    a0, a1 = 6 / tau**2, 3 / tau
    nu = -2 * s.v - tau / 2 * s.a  # v* = a1 (x* - x) + nu
    alpha = -2 * a1 * s.v - 2 * s.a  # a* = a0 (x* - x) + alpha
    xs = s.x + tau * s.v + tau**2 / 2 * s.a  # predictor: constant acceleration
    if len(self.fixed):
        ap = s.a[self.fixed] + th * (self._motion(self.next_time(s))[2] - s.a[self.fixed])
        xs[self.fixed] = s.x[self.fixed] + (ap - alpha[self.fixed]) / a0
    xs, _, as_, it = self.solve_stage(s.t + tau, s.x, xs, nu, alpha, a1, a0)
    a = s.a + (as_ - s.a) / th
    v = s.v + dt / 2 * (a + s.a)
    x = s.x + dt * s.v + dt**2 / 6 * (a + 2 * s.a)
    return self.finish(s, x, v, a, it)


def alpha_family_step(self, s):
    am, af, beta, gamma = self.coefficients()
    dt = self.dt
    t1 = self.next_time(s)
    a1_0 = (-dt * s.v - dt**2 * (0.5 - beta) * s.a) / (beta * dt**2)
    v1_0 = s.v + dt * ((1 - gamma) * s.a + gamma * a1_0)
    nu = (1 - af) * v1_0 + af * s.v
    alpha = (1 - am) * a1_0 + am * s.a
    cv = gamma / (beta * dt)
    ca = (1 - am) / (beta * dt**2 * (1 - af))
    xs = s.x + (1 - af) * (dt * s.v + dt**2 / 2 * s.a)
    if len(self.fixed):
        xs[self.fixed] = (1 - af) * self._motion(t1)[0] + af * s.x[self.fixed]
    xs, _, _, it = self.solve_stage(s.t + (1 - af) * dt, s.x, xs, nu, alpha, cv, ca)
    x1 = (xs - af * s.x) / (1 - af)
    a1 = (x1 - s.x - dt * s.v - dt**2 * (0.5 - beta) * s.a) / (beta * dt**2)
    v1 = s.v + dt * ((1 - gamma) * s.a + gamma * a1)
    return self.finish(s, x1, v1, a1, it)


@pytest.mark.parametrize("name", FIXED_STEP)
@pytest.mark.parametrize("law,friction,driven", [
    (Voigt(EA=2e8, eta=2e6), False, True), (Nordell4(K1=2e8, eta1=2e6, K2=1e8, eta2=5e7), True, False),
    (VoigtSag(EA=2e8, eta=2e6, w=500.0, a=1.2, eta_s=1e6), True, True)], ids=["linear", "free", "sag"])
def test_the_table_step_is_each_method_written_out(name, law, friction, driven):
    by_hand = wilson_step if name == "wilson" else alpha_family_step
    r = ring(law, friction=friction, driven=driven)
    states = []
    for step in (lambda st, s: st.step(s), by_hand):
        st = integrators.create(name, r, 1e-3, newton_rtol=1e-13, newton_atol=1e-15)
        s = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
        try:
            for _ in range(200):
                s = step(st, s)
        except integrators.IntegratorError:  # newmark-linear on the stiff sag coordinate: both fail
            s = None
        states.append(s)
    if name == "newmark-linear" and isinstance(law, VoigtSag):
        assert states == [None, None]
        return
    table, hand = states
    for a, b in ((table.x, hand.x), (table.v, hand.v)):
        assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(b))
