"""`beltlab compare`: dims, units, the summary recomputed from the stored histories, figures."""

import numpy as np
import pytest
from PIL import Image

from beltlab.experiments.interface.cli import main
from beltlab.experiments.runs.output import open_dataset


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    from conftest import small_config
    out = tmp_path_factory.mktemp("compare")
    cfg = out / "small.toml"
    cfg.write_text(small_config(t_end=8.0))
    assert main(["compare", str(cfg), "--laws", "voigt,maxwell,nordell4", "--integrators",
                 "wilson,newmark,bdf", "--out", str(out)]) == 0
    return out


def test_dataset_dims_units_and_summary(compared):
    ds = open_dataset(compared / "compare.nc")
    assert ds.tension.dims == ("law", "integrator", "time", "element")
    assert list(ds.law.values) == ["voigt", "maxwell", "nordell4"]
    for name in [*ds.data_vars, *ds.coords]:
        assert ds[name].attrs.get("units") and ds[name].attrs.get("long_name"), name
    # summary against a recomputation from the stored histories
    for law in ds.law.values:
        for integ in ds.integrator.values:
            T = ds.tension.sel(law=law, integrator=integ).values
            t, e = np.unravel_index(np.argmax(T), T.shape)
            d = ds.sel(law=law, integrator=integ)
            assert float(d.peak_tension) == T.max()
            assert float(d.peak_tension_time) == float(ds.time[t])
            assert float(d.peak_tension_position) == float(ds.s_element[e])
            # an 8 s run of a 10 s start has not reached design speed: it has not settled, so it
            # has no steady tension, no peak/steady ratio and no static safety factor
            speed = ds.velocity.sel(law=law, integrator=integ).mean("node")
            assert float(speed[-1]) < 0.99 * ds.attrs["design_speed"]
            assert int(d.settled) == 0
            assert np.isnan(d.steady_tension) and np.isnan(d.overshoot) and np.isnan(d.safety_factor_static)
            assert np.isnan(d.time_to_99pct_speed)
    # per-run facts are variables on the dims they vary along, with their types
    assert ds.time_stepping.dims == ("integrator",)
    assert ds.law_EA.dims == ("law",) and ds.law_EA.dtype.kind == "f"
    assert ds.law_holds_pretension.dtype.kind == "i"
    assert list(ds.law_holds_pretension.values) == [1, 0, 1]
    assert ds.config_overrides.dims == ("law", "integrator")
    for key in ("time_stepping", "config_overrides", "law", "integrator"):
        assert key not in ds.attrs, key
    assert "config" in ds.attrs and isinstance(ds.attrs["dt"], float) and isinstance(ds.attrs["elements"],
                                                                                       (int, np.integer))
    for key in ("beltlab_version", "git_commit", "package_versions", "command_line"):
        assert key in ds.attrs, key
    assert ds.attrs["command_line"].startswith("beltlab compare")
    assert "numba" in ds.attrs["package_versions"] and "netCDF4" in ds.attrs["package_versions"]
    # one time axis (cf_xarray's ds.cf["time"] needs exactly one)
    assert [v for v in [*ds.data_vars, *ds.coords] if ds[v].attrs.get("standard_name") == "time"
            or ds[v].attrs.get("axis") == "T"] == ["time"]


def test_integrator_spread_per_law_is_small(compared):
    ds = open_dataset(compared / "compare.nc")
    p = ds.peak_tension
    spread = (p.max("integrator") - p.min("integrator")) / p.mean("integrator")
    assert (spread < 0.005).all(), spread.values


def test_tables_and_figures(compared):
    csv = (compared / "summary.csv").read_text().splitlines()
    assert len(csv) == 1 + 9 and csv[0].startswith("law,integrator")
    md = (compared / "summary.md").read_text()
    assert "spread across integrators" in md
    # values that do not exist are said so, never printed as nan
    assert "nan" not in md.lower() and "not settled" in md and "not reached" in md
    assert "nan" not in (compared / "summary.csv").read_text().lower()
    pngs = sorted(compared.glob("*.png"))
    assert len(pngs) >= 6
    for png in pngs:
        with Image.open(png) as im:
            assert im.size[0] >= 900 and im.size[1] >= 500, png
            assert len(np.unique(np.asarray(im.convert("L")))) > 10, png  # not blank
        assert png.with_suffix(".pdf").stat().st_size > 0


def test_unknown_law_lists_the_known(capsys, tmp_path):
    assert main(["compare", "--laws", "voigt,hooke", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--laws" in err and "maxwell" in err and not list(tmp_path.iterdir())


def test_a_profile_the_config_cannot_take_stops_before_any_run(capsys, tmp_path):
    # the embedded DT1307 has no drive.jerk, which s-curve needs: found before the linear runs
    assert main(["compare", "--profiles", "linear,s-curve", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "drive.jerk" in err and "(with profile 's-curve')" in err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("laws, says", [("voigt,voigt", "names 'voigt' twice"), ("", "at least one name")])
def test_a_law_twice_or_none_is_one_line_before_any_run(capsys, tmp_path, laws, says):
    assert main(["compare", "--laws", laws, "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err and not list(tmp_path.iterdir())


def test_figures_command_on_a_run(tmp_path, write_config):
    path = write_config(t_end=2.0)
    nc = tmp_path / "run.nc"
    assert main(["run", str(path), "--out", str(nc)]) == 0
    assert main(["figures", str(nc), "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "space_time_tension.pdf").exists()
    assert main(["figures", str(nc), "--out", str(tmp_path / "fig")]) == 2  # never silently
    assert main(["figures", str(nc), "--out", str(tmp_path / "fig"), "--force"]) == 0
    assert main(["figures", str(tmp_path / "missing.nc")]) == 2
