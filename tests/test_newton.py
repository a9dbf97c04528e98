"""The one Newton of the fixed-step methods: its rule on a problem with a known root, and one
set of tolerances for the Python steps and the compiled loops."""

import numpy as np
import pytest
import scipy.sparse as sps
from test_compiled import FIXED_STEP, ring

from beltlab import integrators
from beltlab.integrators.newton import Newton, NotConverged
from beltlab.rheology import VoigtSag


def test_kept_factors_reach_the_root_and_refresh_when_contraction_is_slow():
    """y³ + y = 10 and 2y = 4: roots 2 and 2.  Modified Newton from a far start refreshes
    its factors when a correction shrinks by less than 10×, and stops at rtol."""
    count = []

    def residual(y):
        return np.array([y[0] ** 3 + y[0] - 10, 2 * y[1] - 4])

    def jacobian(y):
        count.append(1)
        return sps.csc_matrix(np.diag([3 * y[0] ** 2 + 1, 2.0]))
    nt = Newton(1e-14, 0.0, 50)
    y, it = nt.solve(residual, jacobian, np.array([5.0, 0.0]), np.arange(2), np.zeros(2), False)
    assert y == pytest.approx([2.0, 2.0], rel=1e-13)
    assert 1 < len(count) < it  # refreshed, but not every iteration
    with pytest.raises(NotConverged):
        Newton(1e-14, 0.0, 2).solve(residual, jacobian, np.array([5.0, 0.0]), np.arange(2), np.zeros(2),
                                    False)


@pytest.mark.parametrize("name", FIXED_STEP)
def test_one_set_of_tolerances_for_the_python_steps_and_the_compiled_loops(name):
    r = ring(VoigtSag(EA=2e8, eta=2e6, w=500.0, a=1.2, eta_s=1e6))
    st = integrators.create(name, r, 1e-3, newton_rtol=1e-6, newton_atol=1e-9, newton_max_iter=7)
    assert (st.newton.rtol, st.newton.atol, st.newton.max_iter) == (1e-6, 1e-9, 7)
    # one iteration is never enough on a nonlinear ring: both paths say so
    for compiled in (False, True):
        st = integrators.create(name, r, 1e-3, newton_max_iter=1)
        s = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
        with pytest.raises(integrators.IntegratorError, match="Newton did not converge"):
            integrators.integrate(st, s, 5, 5, lambda k, s: None, False, compiled=compiled)


@pytest.mark.parametrize("max_iter", [2, 3])
@pytest.mark.parametrize("sag", [False, True])
def test_the_compiled_loop_stops_at_the_reference_iteration_limit(max_iter, sag):
    """newton_max_iter counts the iteration that tests the last correction: where the reference
    runs out, the compiled loops (which may prove that test without the solve) run out too, at
    the same step: the stepper on a linear law (voigt) and on a nonlinear one (voigt-sag)."""
    from beltlab.rheology import Voigt

    r = ring(VoigtSag(EA=2e8, eta=2e6, w=500.0, a=1.2, eta_s=1e6) if sag else Voigt(EA=2e8, eta=2e6),
             driven=False)
    outcomes = []
    for compiled in (False, True):
        st = integrators.create("wilson", r, 1e-3, newton_max_iter=max_iter)
        s = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
        try:
            s = integrators.integrate(st, s, 100, 100, lambda k, s: None, False, compiled=compiled)
            outcomes.append(("ok", s.k))
        except integrators.IntegratorError as e:
            outcomes.append(("failed", "Newton did not converge" in str(e)))
    assert outcomes[0] == outcomes[1]
