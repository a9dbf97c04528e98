"""CF time on disk, float seconds in memory: the translation at the I/O boundary."""

import importlib.util

import numpy as np
import pytest
import xarray as xr

from beltlab.experiments.runs import run
from beltlab.experiments.runs.output import TIME_UNITS, open_dataset, write_netcdf
from beltlab.experiments.scenario import config

CF_TIME = {"units": "seconds since 2000-01-01 00:00:00", "calendar": "proleptic_gregorian",
           "standard_name": "time", "axis": "T"}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """An in-memory run, the same run written by write_netcdf, and streamed, each plain and compressed."""
    from conftest import small_config

    tmp = tmp_path_factory.mktemp("cf")
    (tmp / "case.toml").write_text(small_config(t_end=3.0, output_interval=0.1))
    cfg = config.load(tmp / "case.toml")
    ds = run.simulate(cfg, progress=False)
    write_netcdf(ds, tmp / "run.nc")
    write_netcdf(ds, tmp / "zrun.nc", compress=True)
    run.simulate(cfg, progress=False, stream_to=tmp / "stream.nc").close()
    run.simulate(cfg, progress=False, stream_to=tmp / "zstream.nc", compress=True).close()
    return ds, tmp / "run.nc", tmp / "stream.nc"


FILES = ["run.nc", "stream.nc", "zrun.nc", "zstream.nc"]


@pytest.mark.parametrize("which", FILES)
def test_the_file_has_cf_time_and_the_reader_gives_the_seconds_back(written, which):
    ds, path = written[0], written[1].parent / which
    assert ds.time.attrs["units"] == "s" and "calendar" not in ds.time.attrs  # in memory: seconds
    with xr.open_dataset(path, decode_times=False) as raw:
        attrs = raw.time.attrs
        assert {k: attrs[k] for k in CF_TIME} == CF_TIME and attrs["units"] == TIME_UNITS
        assert "nominal" in attrs["comment"]
        # other durations stay seconds, with no standard_name: one time axis
        assert raw.time_to_99pct_speed.attrs["units"] == "s"
        assert "standard_name" not in raw.time_to_99pct_speed.attrs
        assert raw.start_time.attrs["units"] == "s"
        assert np.array_equal(raw.time.values, ds.time.values)
    with xr.open_dataset(path) as decoded:  # xarray's default decoding: dates from the nominal reference
        assert decoded.time.dtype.kind == "M"
        assert decoded.time.values[0] == np.datetime64("2000-01-01T00:00:00")
        assert decoded.time_to_99pct_speed.dtype.kind == "f"
        if importlib.util.find_spec("cf_xarray") is not None:
            import cf_xarray  # noqa: F401

            assert decoded.cf["time"].name == "time"
    with open_dataset(path) as back:
        assert back.time.dtype == np.float64 and np.array_equal(back.time.values, ds.time.values)
        assert back.time.attrs == ds.time.attrs  # as the run had it in memory
        assert np.array_equal(back.tension.values, ds.tension.values)


@pytest.mark.parametrize("which", FILES)
def test_floats_are_compressed_when_asked_and_read_back_the_same(written, which):
    ds, path = written[0], written[1].parent / which
    with xr.open_dataset(path, decode_times=False) as raw:
        for name in ("tension", "velocity", "drive_force"):
            assert bool(raw[name].encoding.get("zlib")) == which.startswith("z"), name
        assert not raw.slack.encoding.get("zlib")  # integers stay plain
    with open_dataset(path) as back:
        for name, var in ds.data_vars.items():
            assert np.array_equal(back[name].values, var.values, equal_nan=var.dtype.kind == "f"), name


def test_writing_leaves_the_dataset_in_memory_unchanged(written, tmp_path):
    ds = written[0]
    before = dict(ds.time.attrs)
    write_netcdf(ds, tmp_path / "again.nc")
    assert ds.time.attrs == before


def test_a_file_without_cf_time_opens_unchanged(tmp_path):
    """Files written before the CF units, and files with no time axis, open as they are."""
    old = xr.Dataset({"a": ("time", [1.0, 2.0])}, coords={"time": ("time", [0.0, 0.5], {"units": "s"})})
    old.to_netcdf(tmp_path / "old.nc")
    with open_dataset(tmp_path / "old.nc") as back:
        assert back.time.attrs == {"units": "s"} and np.array_equal(back.time.values, [0.0, 0.5])
