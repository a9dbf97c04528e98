"""The cross-check suite on a small ring: orders, agreement, energy balance, numerical damping."""

import numpy as np
import pytest
from conftest import small_config

from beltlab.experiments.interface.cli import main
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario import config
from beltlab.experiments.studies import crosscheck


@pytest.fixture(scope="module")
def cc():
    cfg = config.loads(small_config(t_end=6.0, output_interval=0.04))
    return crosscheck.crosscheck(cfg)


def test_fixed_step_methods_are_second_order(cc):
    for name in ("wilson", "newmark", "hht", "generalized-alpha", "newmark-linear"):
        assert 1.8 < float(cc.observed_order.sel(fixed=name)) < 2.2, name


def test_integrators_agree_on_the_peak(cc):
    assert cc.attrs["peak_spread"] < 2e-3
    assert np.ptp(cc.peak_time.values) <= 0.04 + 1e-9


def test_energy_balance_per_integrator(cc):
    assert (cc.energy_residual < 1e-3).all(), cc.energy_residual.values


def test_numerical_damping(cc):
    d = cc.decay_per_period
    np.testing.assert_allclose(d.sel(fixed="newmark"), 1.0, atol=1e-9)  # no numerical damping
    assert float(d.sel(fixed="wilson", omega_dt=3.0)) < 0.9  # Wilson-θ damps the high modes
    assert float(d.sel(fixed="wilson", omega_dt=0.1)) > 0.999  # but hardly the resolved ones
    # the one-step map's spectral radius at large ω·Δt is the published ρ∞
    for name in ("newmark", "hht", "generalized-alpha"):
        assert float(cc.rho_measured.sel(fixed=name)) == pytest.approx(
            float(cc.rho_infinity.sel(fixed=name)), abs=1e-4)
    assert float(cc.rho_measured.sel(fixed="newmark-linear")) > 1  # conditionally stable


def test_cli_writes_dataset_and_figures(tmp_path, write_config):
    path = write_config(t_end=3.0, output_interval=0.04)
    assert main(["crosscheck", str(path), "--elements", "20", "--t-end", "3", "--out", str(tmp_path)]) == 0
    ds = open_dataset(tmp_path / "crosscheck.nc")
    assert set(ds.integrator.values) >= {"wilson", "bdf", "radau", "lsoda"}
    assert (tmp_path / "convergence.png").stat().st_size > 0
    assert (tmp_path / "tension_overlay.png").stat().st_size > 0
