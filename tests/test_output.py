"""Atomic writes: a failure leaves neither a partial target nor a temporary file."""

import pytest

from beltlab.experiments.runs.output import atomic_path, write_text


def test_failed_write_leaves_old_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


def test_write_replaces_and_keeps_normal_permissions(tmp_path):
    target = tmp_path / "sub" / "out.txt"
    write_text(target, "new")
    assert target.read_text() == "new"
    assert target.stat().st_mode & 0o044  # readable by others, unlike mkstemp's 0600


def test_streamed_run_equals_in_memory_and_holds_less(tmp_path):
    """A streamed run writes the same dataset at well under half the traced peak memory: the
    in-memory run holds the four (time, node) fields, and more while checking and writing;
    the streamed one a sample of them while running, then the tension field for the checks."""
    import tracemalloc

    import xarray as xr

    from beltlab.experiments.runs import run
    from beltlab.experiments.scenario import config

    cfg = config.load(None, {"t_end": 10.0, "simulation.output_interval": 0.01})
    run.simulate(config.load(None, {"t_end": 0.1}), progress=False, stream_to=tmp_path / "warm.nc")
    (tmp_path / "warm.nc").unlink()  # the imports and caches of a first run are not the run's memory
    peaks, out = {}, {}
    for how in ("memory", "stream"):
        tracemalloc.start()
        out[how] = run.simulate(cfg, progress=False, stream_to=tmp_path / "s.nc" if how == "stream" else None)
        peaks[how] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    a, b = out["memory"], out["stream"].load()
    from beltlab.experiments.runs.output import provenance

    # the file has the stamp write_netcdf gives an in-memory run when it writes it
    assert set(a.data_vars) == set(b.data_vars)
    assert set(b.attrs) - set(a.attrs) == {"date_created", *provenance()} - set(a.attrs)
    for name in a.data_vars:
        assert a[name].attrs == b[name].attrs
        xr.testing.assert_equal(a[name].reset_coords(drop=True), b[name].reset_coords(drop=True))
    assert peaks["memory"] > run.field_bytes(cfg)
    assert peaks["stream"] < 0.5 * peaks["memory"]
    assert [p.name for p in tmp_path.iterdir()] == ["s.nc"]  # no temporary left


@pytest.mark.parametrize("command", [["run", "--t-end", "1"], ["crosscheck"], ["resistance"]])
def test_an_unwritable_out_is_one_line_before_any_run(tmp_path, capsys, command):
    from beltlab.experiments.interface.cli import main

    a_file = tmp_path / "file.txt"
    a_file.write_text("")
    out = str(a_file / ("x.nc" if command[0] == "run" else "folder"))
    assert main([*command, "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out = '{out}': cannot be written" in err and "is a file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]
