"""The observables registry: one entry makes a new output variable, in memory and streamed."""

import numpy as np
import pytest

from beltlab.experiments.runs import observables, resources, run
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario import config
from beltlab.experiments.studies import comparison


@pytest.fixture
def cfg(write_config):
    return config.load(write_config(t_end=2.0, output_interval=0.1))


@pytest.fixture
def registered():
    """Two new observables, registered here only: a time series and a (time, node) field."""
    new = [observables.Observable("mean_belt_speed", ("time",), "m s-1", "mean speed of the belt nodes",
                                  lambda p: p.v[: p.n].mean(), attrs={"cell_methods": "node: mean"}),
           observables.Observable("node_momentum", ("time", "node"), "kg m s-1", "momentum of the node",
                                  lambda p: p.ring.node_mass * p.v[: p.n])]
    for obs in new:
        observables.register(obs)
    return new  # (conftest's registries_restored removes them after the test)


def test_a_registered_observable_appears_in_memory_and_streamed(cfg, tmp_path, registered):
    mem = run.simulate(cfg, progress=False)
    streamed = run.simulate(cfg, progress=False, stream_to=tmp_path / "s.nc")
    with streamed, open_dataset(tmp_path / "s.nc") as again:
        for ds in (mem, streamed, again):
            speed, momentum = ds.mean_belt_speed, ds.node_momentum
            assert speed.dims == ("time",) and momentum.dims == ("time", "node")
            assert speed.attrs == {"units": "m s-1", "long_name": "mean speed of the belt nodes",
                                   "cell_methods": "node: mean"}
            assert momentum.attrs["units"] == "kg m s-1"
            np.testing.assert_array_equal(speed.values, mem.velocity.mean("node").values)
            np.testing.assert_array_equal(momentum.values, mem.node_momentum.values)
    assert "mean_belt_speed" in comparison.run_vars() and "node_momentum" in observables.fields()


def test_unregistered_it_is_gone(cfg):
    assert "mean_belt_speed" not in run.simulate(cfg, progress=False)


def test_the_registry_is_what_a_run_records(cfg):
    ds = run.simulate(cfg, progress=False)
    sampled = [name for name, o in observables.SAMPLED.items() if not o.coord]
    assert [v for v in ds.data_vars if v in observables.SAMPLED] == sampled  # take-up present here
    for name, obs in observables.SAMPLED.items():
        assert ds[name].dims == obs.dims and ds[name].attrs == obs.cf_attrs(), name
    assert ds.newton_iterations.dtype == np.int32
    # the memory estimate counts the registry's fields: 8 bytes per value of each
    samples, n = ds.sizes["time"], cfg.conveyor.elements
    assert resources.field_bytes(cfg) == 8 * samples * n * len(observables.fields()) == \
        sum(ds[name].nbytes for name in observables.fields())


def test_run_quantities_with_a_unit_are_scalar_variables(cfg):
    ds = run.simulate(cfg, progress=False)
    for name, units in (("start_time", "s"), ("breaking_strength", "N"), ("takeup_s", "m")):
        assert ds[name].dims == () and ds[name].attrs["units"] == units and ds[name].attrs["long_name"]
        assert name not in ds.attrs
    assert float(ds.start_time) == 10.0 and float(ds.breaking_strength) == 2.0e6
    assert float(ds.takeup_s) == float(ds.s_node[ds.attrs["takeup_node"]])
    # the attributes that keep a number with a unit list it
    units = dict(item.split(": ") for item in ds.attrs["attribute_units"].split(", "))
    assert units["dt"] == "s" and units["design_speed"] == "m s-1" and units["law_EA"] == "N"
    assert "elements" not in units and "tight_element" not in units


def test_an_observable_needs_time_first_and_known_dims(cfg):
    with pytest.raises(ValueError, match="first dim"):
        observables.register(observables.Observable("x", ("node",), "1", "x", lambda p: 0.0))
    bad = observables.Observable("y", ("time", "idler"), "1", "y", lambda p: 0.0)
    with pytest.raises(ValueError, match="unknown dim 'idler'"):
        bad.shape(run.build(cfg), 3)
