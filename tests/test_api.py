"""The Python front door: objects in, datasets out, nothing silently ignored."""

import sys

import numpy as np
import pytest
import scipy.linalg as sla

from beltlab.experiments import load, simulate
from beltlab.experiments.errors import ConfigError
from beltlab.experiments.interface import api
from beltlab.experiments.model import equivalent
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario import config
from beltlab.rheology import Voigt, register_law

SHORT = {"t_end": 20.0, "elements": 50}


def peak(ds):
    return float(ds.tension.isel(element=ds.attrs["tight_element"]).max())


def test_replace_changes_the_run_and_assignment_is_refused():
    cfg = load(overrides=SHORT)
    soft = cfg.replace({"belt.parameters.eta": 5.0e7})
    assert soft.law_object.values["eta"] == 5.0e7 and cfg.law_object.values["eta"] == 2.0e8
    assert peak(simulate(soft)) != pytest.approx(peak(simulate(cfg)), rel=1e-3)
    with pytest.raises(TypeError):
        cfg.belt["parameters"]["eta"] = 5e7  # read-only: never silently ignored


def test_dotted_overrides_from_python_are_not_blamed_on_the_command_line():
    assert config.load(overrides={"belt.parameters.eta": 1e8}).law_object.values["eta"] == 1e8
    with pytest.raises(ConfigError) as e:
        config.load(overrides={"belt.parameters.etaa": 1e8})
    assert "command line" not in str(e.value) and "belt.parameters.etaa" in str(e.value)


def test_a_sweep_over_a_law_parameter_writes_sweep_nc(tmp_path):
    ds = api.sweep(load(overrides={**SHORT, "t_end": 5.0}), {"belt.parameters.eta": [1e8, 2e8]}, tmp_path,
                   workers=1)
    assert (tmp_path / "sweep.nc").exists() and ds.sizes["run"] == 2
    assert sorted(ds.belt_parameters_eta.values) == [1e8, 2e8]
    assert ds.belt_parameters_eta.attrs["config_key"] == "belt.parameters.eta"


def test_a_user_law_file_runs_from_a_config_and_equals_voigt(tmp_path, monkeypatch):
    (tmp_path / "mylaw.py").write_text("from beltlab.rheology import Voigt\n\n\nclass MyVoigt(Voigt):\n"
                                       '    """A user\'s Kelvin-Voigt."""\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    mine = load(overrides={**SHORT, "belt.law": "mylaw:MyVoigt"})
    assert type(mine.law_object).__name__ == "MyVoigt"
    a, b = simulate(mine), simulate(load(overrides=SHORT))
    assert np.array_equal(a.tension.values, b.tension.values)
    sys.modules.pop("mylaw", None)


def test_a_law_registered_after_import_is_known():
    @register_law
    class LateVoigt(Voigt):
        name = "late-voigt"
        title = "a Voigt registered late"

    cfg = load(overrides={**SHORT, "belt.law": "late-voigt"})
    assert cfg.law_object.name == "late-voigt"


def test_first_frequency_sparse_equals_the_dense_eigenproblem():
    cfg = load(overrides={"elements": 60})
    ring = equivalent.build(cfg).ring
    K = ring.tangents(0.0, np.zeros(ring.n_dof), np.zeros(ring.n_dof))[0].toarray()[1:, 1:]
    M = ring.mass.toarray()[1:, 1:]
    dense = np.sqrt(sla.eigh(K, M, eigvals_only=True, subset_by_index=[0, 0])[0])
    assert equivalent.first_frequency(cfg) == pytest.approx(dense, rel=1e-10)


def test_a_user_law_takes_its_base_rule_or_gets_one_line():
    """A subclass of a built-in law takes that law's rule; a law of its own gets a one-line error."""
    from beltlab.rheology import Law, Parameter

    @register_law
    class Spring(Voigt):
        name = "spring-voigt"
        title = "a Voigt belt by another name"

    @register_law
    class Elastic(Law):
        name = "elastic-only"
        title = "a law with no equivalence rule"
        parameters = (Parameter("EA", "N", "stiffness per unit strain"),)

        @staticmethod
        def energies(s):
            return s.EA * s.delta**2 / (2 * s.l), 0 * s.delta_dot

    same = load(overrides={**SHORT, "law": "spring-voigt"})
    assert dict(same.law_object.values) == dict(load(overrides=SHORT).law_object.values)
    with pytest.raises(ConfigError) as e:
        load(overrides={**SHORT, "law": "elastic-only"})
    assert "no equivalence rule" in str(e.value) and "\n" not in str(e.value)


def test_simulate_to_a_file_streamed_or_not_gives_the_same_dataset(tmp_path):
    import xarray as xr

    cfg = load(overrides={**SHORT, "t_end": 5.0})
    kept = simulate(cfg, out=tmp_path / "a.nc")
    streamed = simulate(cfg, out=tmp_path / "b.nc", stream=True)
    with open_dataset(tmp_path / "a.nc") as a:
        xr.testing.assert_equal(a.tension, streamed.tension.load())
        xr.testing.assert_equal(a.tension, kept.tension)
    streamed.close()
    with pytest.raises(Exception, match="out=PATH"):
        simulate(cfg, stream=True)
