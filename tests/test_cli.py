"""A CLI without surprises: flags, help, one-line errors before anything starts, warnings once,
a terminated run leaves no temporary file, output folders that do not collide."""

import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
from conftest import small_config

from beltlab.experiments import __version__
from beltlab.experiments.interface.cli import main, parser
from beltlab.experiments.runs.output import open_dataset


def one_line_error(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for w in words:
        assert w in err[0], (w, err[0])
    return err[0]


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"beltlab {__version__}"


def test_help_shows_defaults_and_the_laws(capsys):
    for argv, words in ((["crosscheck", "--help"], ["(default: 80)", "(default: 20.0)"]),
                        (["sweep", "--help"], ["(default: 2)", "(default: beltlab-out/sweep)"]),
                        (["equations", "--help"], ["voigt", "nordell4", "burgers"]),
                        (["run", "--help"], ["--output-interval"])):
        with pytest.raises(SystemExit):
            main(argv)
        text = " ".join(capsys.readouterr().out.split())
        for w in words:
            assert w in text, (argv, w)


@pytest.mark.parametrize("argv", [["run", "--out", ""], ["compare", "--out", ""], ["reproduce", "--out", ""],
                                  ["crosscheck", "--out", " "]])
def test_an_empty_out_is_an_error(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    one_line_error(capsys, "--out")
    assert not list(tmp_path.iterdir())


def test_figures_on_a_file_that_is_not_netcdf(tmp_path, capsys):
    bad = tmp_path / "notes.nc"
    bad.write_text("not a dataset\n")
    assert main(["figures", str(bad), "--out", str(tmp_path / "f")]) == 2
    line = one_line_error(capsys, "FILE", "notes.nc")
    assert "http" not in line
    assert not (tmp_path / "f").exists()


def test_an_impossible_memory_request_is_refused_before_anything_starts(tmp_path, capsys, monkeypatch):
    from beltlab.experiments.runs import resources
    monkeypatch.setattr(resources, "available_memory", lambda: 16 * 2**30)  # whatever this machine has
    out = tmp_path / "o.nc"
    start = time.perf_counter()
    assert main(["run", "--t-end", "1e9", "--out", str(out)]) == 2
    assert time.perf_counter() - start < 10
    one_line_error(capsys, "--t-end", "1000000000.0", "GiB of memory", "16 GiB available")
    assert main(["run", "--elements", "100000000", "--t-end", "1", "--out", str(out)]) == 2
    one_line_error(capsys, "--elements", "100000000")
    assert not list(tmp_path.iterdir())


def test_set_on_an_integrator_without_that_option_blames_the_command_line(tmp_path, capsys):
    assert main(["run", "--set", "beta=0.3", "--t-end", "1", "--out", str(tmp_path / "o.nc")]) == 2
    line = one_line_error(capsys, "command line", "--set", "beta=0.3", "wilson")
    assert "embedded" not in line


def test_output_interval_flag(tmp_path, write_config):
    out = tmp_path / "o.nc"
    assert main(["run", str(write_config(t_end=2.0)), "--output-interval", "0.5", "--out", str(out)]) == 0
    with open_dataset(out) as ds:
        np.testing.assert_allclose(ds.time.values, [0, 0.5, 1.0, 1.5, 2.0])


def test_bad_output_interval_names_the_flag(tmp_path, write_config, capsys):
    assert main(["run", str(write_config(t_end=2.0)), "--output-interval", "5", "--out",
                 str(tmp_path / "o.nc")]) == 2
    one_line_error(capsys, "--output-interval")


def test_each_warning_once(tmp_path, write_config, capsys):
    """Maxwell under two integrators: one cause, one line."""
    path = write_config(t_end=1.0)
    assert main(["compare", str(path), "--laws", "maxwell", "--integrators", "wilson,newmark",
                 "--out", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    assert err.count("cannot hold a static pretension") == 1, err


def test_crosscheck_does_not_warn_about_its_own_unstable_runs(write_config):
    from beltlab.experiments.scenario import config
    from beltlab.experiments.studies import crosscheck
    cfg = config.load(write_config(t_end=0.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        crosscheck._run(cfg, "newmark-linear", 0.05)  # beyond its stability limit, on purpose


def test_sweep_runs_record_their_warnings(tmp_path, write_config):
    from beltlab.experiments.studies import sweeps as sweep
    base = write_config(t_end=1.0)
    (name,) = sweep.run_batch(str(base), {}, [{"law": "maxwell"}], str(tmp_path))
    with open_dataset(tmp_path / name) as ds:
        assert "cannot hold a static pretension" in ds.attrs["warnings"]


def test_default_output_folders_do_not_collide():
    p = parser()
    defaults = {cmd: p.parse_args([cmd, *extra]).out for cmd, extra in
                (("reproduce", []), ("compare", []), ("crosscheck", []),
                 ("optimize-start", ["--start-time", "1"]), ("fit", ["voigt", "x.csv"]))}
    reproduce = defaults.pop("reproduce")
    for cmd, out in defaults.items():
        # reproduce writes <out>/ and <out>/compare/: no other default may be either
        assert out not in (reproduce, f"{reproduce}/compare"), cmd
        assert not reproduce.startswith(out + "/") or out == "beltlab-out", cmd


def test_a_terminated_run_removes_its_temporary_file(tmp_path):
    cfg = tmp_path / "long.toml"
    # long enough (2e9 DOF-steps) that it cannot end by itself before the signal
    cfg.write_text(small_config(elements=20000, length=5000.0, t_end=200.0, dt=0.002,
                                takeup='kind = "gravity"\nmass = 8000.0\nposition = 500.0'))
    out = tmp_path / "o.nc"
    cli = "beltlab.experiments.interface.cli"
    argv = [sys.executable, "-m", cli, "run", str(cfg), "--stream", "--out", str(out)]
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".o.nc.*.tmp")) and p.poll() is None:
        time.sleep(0.05)
    assert list(tmp_path.glob(".o.nc.*.tmp")), "the streamed run never started"
    # wait until samples are being written (numba has compiled the loop, even from a cold cache)
    tmp = next(tmp_path.glob(".o.nc.*.tmp"))
    first = tmp.stat().st_size
    while time.time() < deadline + 60 and tmp.exists() and tmp.stat().st_size <= first and p.poll() is None:
        time.sleep(0.1)
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert not list(tmp_path.glob(".*tmp")) and not out.exists()


def test_a_long_run_prints_its_estimate_before_starting(tmp_path, write_config, capsys, monkeypatch):
    """The estimate is steps × DOFs / rate, from the config: 200 steps of 22 DOFs at a rate of 1
    DOF-step/s (patched, to make a short run look long) is 4400 s."""
    from beltlab.experiments.runs import resources
    monkeypatch.setattr(resources, "DOF_STEPS_PER_S", 1.0)
    assert main(["run", str(write_config(t_end=2.0)), "--out", str(tmp_path / "o.nc")]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("estimate: about 4.4e+03 s of compute (200 steps of 20 elements")


def test_a_streamed_file_that_cannot_fit_on_the_disk_is_refused(tmp_path, write_config, capsys, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(2**30, 2**30 - 1000, 1000))  # 1000 B free
    out = tmp_path / "o.nc"
    assert main(["run", str(write_config(t_end=2.0)), "--stream", "--out", str(out)]) == 2
    one_line_error(capsys, "simulation.t_end", "GiB free")
    assert not list(tmp_path.glob("o.nc*")) and not list(tmp_path.glob(".o.nc*"))


def test_a_reader_that_has_gone_ends_the_command_quietly():
    # `beltlab equations burgers | head -c0`: the pipe is closed before the text is written
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "beltlab.experiments.interface.cli", "equations", "burgers"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait() == 141 and "Traceback" not in err, err


def test_the_command_runs_with_the_collector_on(monkeypatch):
    """`entry` freezes what start-up built, but garbage cycles made by the command itself are
    still collected: a long run must not grow by its own cycles."""
    import gc
    import weakref

    from beltlab.experiments.interface import cli

    class Node:
        pass

    seen = {}

    def command():
        a, b = Node(), Node()
        a.other, b.other = b, a  # a cycle: only the collector frees it
        gone = weakref.ref(a)
        del a, b
        _junk = [[i] for i in range(100000)]  # allocations enough for the collector to run
        seen.update(enabled=gc.isenabled(), frozen=gc.get_freeze_count(), freed=gone() is None)
        return 0

    monkeypatch.setattr(cli, "main", command)
    monkeypatch.setattr(sys, "argv", ["beltlab"])
    monkeypatch.setattr(sys, "path", list(sys.path))  # entry may add the working directory
    try:
        with pytest.raises(SystemExit) as e:
            cli.entry()
    finally:  # the rest of the session as it was, whatever entry did
        gc.unfreeze()
        gc.enable()
    assert e.value.code == 0 and seen["enabled"] and seen["freed"] and seen["frozen"] > 0


def test_an_interrupt_during_the_imports_ends_as_an_interrupted_command(monkeypatch, capsys):
    """Ctrl-C before `main` has set up its handler still gives its one line and exit code 130."""
    import gc
    import importlib.abc
    import os

    from beltlab.experiments import runs
    from beltlab.experiments.interface import cli

    class Interrupted(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name == "beltlab.experiments.runs.run":
                raise KeyboardInterrupt

    def leave(code):
        raise SystemExit(code)

    monkeypatch.delitem(sys.modules, "beltlab.experiments.runs.run")
    monkeypatch.delattr(runs, "run")
    monkeypatch.setattr(sys, "meta_path", [Interrupted(), *sys.meta_path])
    monkeypatch.setattr(os, "_exit", leave)
    monkeypatch.setattr(sys, "path", list(sys.path))
    try:
        with pytest.raises(SystemExit) as e:
            cli.entry()
    finally:
        gc.enable()
    assert e.value.code == 130 and capsys.readouterr().err.strip() == "beltlab: interrupted"
