"""Wilson-θ against the exact damped oscillator, and its option checks."""

import numpy as np
import pytest
from systems import Cubic, Oscillator

from beltlab import integrators
from beltlab.integrators import IntegratorError, OptionError, create, integrate


def run(system, dt, t_end, **options):
    stepper = create("wilson", system, dt, **options)
    state = stepper.init(0.0, np.ones(system.n_dof), np.zeros(system.n_dof))
    out = []
    integrate(stepper, state, round(t_end / dt), 1, lambda i, s: out.append((s.t, s.x[0])), False)
    return np.array(out).T


def test_observed_order_is_two():
    osc = Oscillator()
    dts = [0.02, 0.01, 0.005, 0.0025]
    errors = []
    for dt in dts:
        t, x = run(osc, dt, 2.0)
        errors.append(np.max(np.abs(x - osc.exact(t))))
    order = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert 1.9 < order < 2.1, (order, errors)


def test_nonlinear_order_is_two_against_a_fine_reference():
    sys_ = Cubic(k3=100.0)
    ref_t, ref = run(sys_, 0.000125, 1.0)
    dts, errors = [0.004, 0.002, 0.001], []
    for dt in dts:
        t, x = run(sys_, dt, 1.0)
        errors.append(np.max(np.abs(x - np.interp(t, ref_t, ref))))
    order = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert 1.8 < order < 2.2, (order, errors)


def test_newton_failure_names_time_and_dof():
    with pytest.raises(IntegratorError, match=r"t = .* s .*DOF 0"):
        run(Cubic(k3=1e9), 0.5, 1.0, newton_max_iter=2)


def test_theta_below_one_is_an_error():
    with pytest.raises(OptionError, match="theta"):
        create("wilson", Oscillator(), 0.01, theta=0.9)


def test_theta_below_137_warns():
    with pytest.warns(UserWarning, match="not unconditionally stable"):
        create("wilson", Oscillator(), 0.01, theta=1.2)


@pytest.mark.parametrize("dt", [0.0, -1.0, float("nan")])
def test_bad_dt(dt):
    with pytest.raises(OptionError, match="dt"):
        create("wilson", Oscillator(), dt)


def test_unknown_option_names_the_valid_ones():
    with pytest.raises(OptionError, match="valid: .*theta"):
        create("wilson", Oscillator(), 0.01, beta=0.25)


def test_unknown_integrator():
    with pytest.raises(OptionError, match="known: .*wilson"):
        create("leapfrog", Oscillator(), 0.01)


def test_registry_has_wilson():
    assert "wilson" in integrators.REGISTRY


def test_non_finite_state_stops_the_run():
    class Exploding(Oscillator):
        def force(self, t, x, v):
            return np.full_like(x, np.nan) if t > 0.05 else super().force(t, x, v)
    with pytest.raises(IntegratorError, match="non-finite|did not converge"):
        run(Exploding(), 0.01, 1.0)
