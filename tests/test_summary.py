"""Summaries that never mislead: steady values only for a settled run, the summary numbers stored
in every run file (checked against the stored fields), CF attributes, provenance."""

import numpy as np
import pytest
from conftest import small_config

from beltlab.experiments.interface.cli import main
from beltlab.experiments.runs import run, summary
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario import config


@pytest.fixture(scope="module")
def early():
    """DT1307 stopped at 30 s, half-way through its 63 s start (the issue's bdf case, on Wilson-θ and
    100 elements to be quick): nothing is steady yet."""
    return run.simulate(config.load(None, {"t_end": 30.0, "elements": 100}), progress=False)


def test_a_run_stopped_mid_start_is_not_settled(early):
    speed = early.velocity.mean("node")
    assert float(speed[-1]) < 0.9 * early.attrs["design_speed"]  # by hand: still accelerating
    s = summary.summarize(early)
    assert s["settled"] == 0
    assert np.isnan(s["steady_tension"]) and np.isnan(s["overshoot"]) and np.isnan(s["safety_factor_static"])
    assert np.isnan(s["time_to_99pct_speed"])
    text = summary.format_summary(early)
    assert "not settled by t = 30 s" in text and "peak / steady             not settled" in text
    assert "static not given (not settled)" in text and "not reached" in text
    assert "nan" not in text.lower()
    # the remaining swing printed is the tight side's over the last 10 s
    tight = early.tension.isel(element=-1).where(early.time >= 20.0, drop=True)
    assert f"{float(tight.min()) / 1e3:.2f} to {float(tight.max()) / 1e3:.2f} kN" in text


def test_a_swinging_belt_is_not_settled_even_at_design_speed():
    """The small conveyor with little damping reaches its speed at 10 s and swings on."""
    ds = run.simulate(config.loads(small_config(t_end=20.0)), progress=False)
    tight = ds.tension.isel(element=-1).where(ds.time >= 10.0, drop=True)
    assert float((tight.max() - tight.min()) / tight.mean()) > 0.1  # by hand: a large swing
    assert float(abs(ds.velocity.mean("node").where(ds.time >= 10.5, drop=True) - 4.0).max()) < 0.2
    assert int(ds.settled) == 0 and np.isnan(ds.steady_tension)
    assert float(ds.tension_swing) == pytest.approx(float((tight.max() - tight.min()) / tight.mean()))


def test_a_settled_run_has_steady_values():
    """Heavily damped, 40 s after a 10 s start: the tight side is flat over the last 10 s."""
    ds = run.simulate(config.loads(small_config(t_end=40.0, eta=2.0e7, dt=0.02, output_interval=0.2)),
                      progress=False)
    tight = ds.tension.isel(element=-1).where(ds.time >= 30.0, drop=True)
    assert float((tight.max() - tight.min()) / tight.mean()) < summary.SETTLED_SWING
    assert int(ds.settled) == 1
    assert float(ds.steady_tension) == pytest.approx(float(tight.mean()), rel=1e-12)
    assert float(ds.overshoot) == pytest.approx(float(ds.tension.max() / tight.mean()), rel=1e-12)
    assert float(ds.safety_factor_static) == pytest.approx(2.0e6 / float(tight.mean()), rel=1e-12)
    text = summary.format_summary(ds)
    assert "settled)" in text and "not settled" not in text


def test_the_run_file_stores_the_summary_with_cf_attributes(tmp_path, write_config):
    path = write_config(t_end=12.0)
    out = tmp_path / "run.nc"
    assert main(["run", str(path), "--out", str(out)]) == 0
    ds = open_dataset(out)
    T = ds.tension.values
    k, e = np.unravel_index(np.argmax(T), T.shape)
    assert float(ds.peak_tension) == T.max()
    assert float(ds.peak_tension_time) == float(ds.time[k])
    assert float(ds.peak_tension_position) == float(ds.s_element[e])
    assert ds.peak_tension_position.attrs["units"] == "m" and "peak_tension_s" not in ds
    speed = ds.velocity.values.mean(axis=1)
    assert float(ds.time_to_99pct_speed) == float(ds.time[np.argmax(speed >= 0.99 * 4.0)])
    assert float(ds.safety_factor_dynamic) == pytest.approx(2.0e6 / T.max(), rel=1e-12)
    assert float(ds.min_takeup_force) == float(ds.takeup_force.min())
    assert float(ds.max_takeup_travel) == float(abs(ds.takeup_displacement).max())
    for name in ("settled", "steady_tension", "overshoot", "safety_factor_static", "tension_swing"):
        assert name in ds, name
    # one time axis: no other variable claims to be time (cf_xarray's ds.cf["time"] needs one)
    claims = [v for v in [*ds.data_vars, *ds.coords]
              if ds[v].attrs.get("standard_name") == "time" or ds[v].attrs.get("axis") == "T"]
    assert claims == ["time"]
    # provenance
    for key in ("beltlab_version", "git_commit", "package_versions", "command_line", "config"):
        assert key in ds.attrs, key
    for package in ("numpy", "scipy", "sympy", "xarray", "numba", "netCDF4"):
        assert package in ds.attrs["package_versions"]
    assert ds.attrs["command_line"] == f"beltlab run {path} --out {out}"
    assert isinstance(ds.attrs["dt"], float) and isinstance(ds.attrs["elements"], (int, np.integer))


def test_a_streamed_run_stores_the_same_summary(tmp_path, write_config):
    path = write_config(t_end=6.0)
    a, b = tmp_path / "a.nc", tmp_path / "b.nc"
    assert main(["run", str(path), "--out", str(a)]) == 0
    assert main(["run", str(path), "--out", str(b), "--stream", "--compress"]) == 0
    da, db = open_dataset(a), open_dataset(b)
    assert not da.tension.encoding.get("zlib") and db.tension.encoding["zlib"]  # --compress reaches the file
    for name in summary.NAMES:
        if name in da:
            np.testing.assert_array_equal(da[name].values, db[name].values, err_msg=name)
    assert "git_commit" in db.attrs and "command_line" in db.attrs
