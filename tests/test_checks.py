"""Design checks: slip flagged on a case built to slip, sag margin against DIN 22101, take-up force."""

import numpy as np
import pytest
from conftest import small_config

from beltlab.experiments.runs import run
from beltlab.experiments.scenario import config


def test_slip_is_flagged_on_a_case_built_to_slip():
    # a light take-up, a heavy load and a small wrap: T1/T2 far above e^(mu phi)
    text = small_config(t_end=15.0).replace("inertia = 2000.0",
                                           "inertia = 2000.0\nwrap_angle = 60.0\nfriction = 0.2")
    with pytest.warns(UserWarning, match="drive slip"):
        ds = run.simulate(config.loads(text), progress=False)
    T1, T2 = ds.tension.isel(element=-1).values, ds.tension.isel(element=0).values
    tight_over_slack = np.maximum(T1, T2) / np.minimum(T1, T2)  # either side may be the tight one
    np.testing.assert_allclose(ds.slip_margin.isel(drive=0), np.exp(0.2 * np.pi / 3) / tight_over_slack,
                               rtol=1e-12)
    assert float(ds.slip_margin.min()) < 1


def test_no_slip_with_enough_wrap():
    text = small_config(t_end=6.0).replace("inertia = 2000.0",
                                          "inertia = 2000.0\nwrap_angle = 420.0\nfriction = 0.35")
    ds = run.simulate(config.loads(text), progress=False)
    assert float(ds.slip_margin.min()) > 1


def test_sag_margin_and_takeup_force():
    text = small_config(t_end=4.0).replace("load = 60.0", "load = 60.0\nidler_spacing = 1.2").replace(
        "idlers = 10.0", "idlers = 10.0\nidler_spacing = 3.0")
    ds = run.simulate(config.loads(text), progress=False)
    g, h = 9.81, 0.01
    need = np.where(ds.strand == "carry", 100.0 * g * 1.2 / (8 * h), 40.0 * g * 3.0 / (8 * h))
    np.testing.assert_allclose(ds.sag_margin, (ds.tension / need).min("element"), rtol=1e-12)
    t = ds.attrs["takeup_node"]
    assert float(ds.takeup_force[0]) == pytest.approx(8000.0 * g, rel=1e-9)  # at rest: M_t g
    np.testing.assert_allclose(ds.takeup_force, ds.tension[:, t - 1] + ds.tension[:, t])


def test_slip_check_needs_both_keys():
    with pytest.raises(config.ConfigError, match="drive.friction"):
        config.loads(small_config().replace("inertia = 2000.0", "inertia = 2000.0\nwrap_angle = 200.0"))


def test_takeup_overtravel_is_flagged():
    text = small_config(t_end=6.0).replace("position = 50.0", "position = 50.0\ntravel = 0.01")
    with pytest.warns(UserWarning, match="take-up overtravel"):
        ds = run.simulate(config.loads(text), progress=False)
    assert ds.takeup_overtravel.max() == 1


def test_light_takeup_warns_before_the_run():
    text = small_config(t_end=2.0, start_time=1.0).replace("mass = 8000.0", "mass = 300.0")
    with pytest.warns(UserWarning, match="take-up may be too light"):
        run.simulate(config.loads(text), progress=False)
