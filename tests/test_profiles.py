"""Start profiles: x' = v and v' = a (checked numerically), v(t_a) = V, then constant speed."""

import numpy as np
import pytest

from beltlab.experiments.model import profiles

V, TA = 5.0, 20.0
MAKERS = {
    "linear": profiles.linear(V, TA),
    "harrison": profiles.harrison(V, TA),
    "nordell": profiles.nordell(V, TA),
    "parabolic": profiles.parabolic(V, TA),
    "piecewise": profiles.piecewise([[0, 0], [5, 1], [12, 4], [TA, V]]),
    "s-curve": profiles.s_curve(V, TA, 0.1),
}
PEAK_ACCEL = {"linear": V / TA, "harrison": np.pi * V / (2 * TA), "nordell": 2 * V / TA,
              "parabolic": 1.5 * V / TA, "s-curve": profiles.s_curve_acceleration(V, TA, 0.1)}


@pytest.mark.parametrize("name", MAKERS)
def test_profile_is_consistent(name):
    f = MAKERS[name]
    t = np.linspace(0, 2 * TA, 40001)
    x, v, a = f(t)
    assert x[0] == 0 and v[0] == 0
    assert v[-1] == pytest.approx(V) and a[-1] == 0
    assert v[t >= TA].min() == pytest.approx(V)
    mid = (t[1:] + t[:-1]) / 2
    np.testing.assert_allclose(np.diff(x) / np.diff(t), f(mid)[1], atol=1e-6)
    # v' = a away from the kinks of piecewise-constant accelerations
    dv = np.diff(v) / np.diff(t)
    am = f(mid)[2]
    smooth = np.abs(dv - am) < 1e-3
    assert smooth.mean() > 0.999
    if name in PEAK_ACCEL:
        assert a.max() == pytest.approx(PEAK_ACCEL[name], rel=1e-3)


def test_s_curve_is_jerk_limited():
    f = profiles.s_curve(V, TA, 0.1)
    t = np.linspace(0, TA, 20001)
    jerk = np.diff(f(t)[2]) / np.diff(t)
    assert np.abs(jerk).max() <= 0.1 * (1 + 1e-9)
    # V·t_a/2 = x(t_a): the s-curve is symmetric, like the other profiles
    assert f(np.array([TA]))[0][0] == pytest.approx(V * TA / 2)
