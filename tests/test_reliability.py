"""Reproducible outputs, atomic writes under a kill, and a fuzzed config loader."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import small_config
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from beltlab.experiments.errors import ConfigError
from beltlab.experiments.interface.cli import main
from beltlab.experiments.runs import run
from beltlab.experiments.runs.output import CREATED, open_dataset
from beltlab.experiments.scenario import config

BASE = small_config()


def test_same_config_gives_bit_identical_data(tmp_path, write_config):
    path = write_config(t_end=3.0)
    a, b = tmp_path / "a.nc", tmp_path / "b.nc"
    assert main(["run", str(path), "--out", str(a)]) == 0
    assert main(["run", str(path), "--out", str(b)]) == 0
    da, db = open_dataset(a), open_dataset(b)
    for name in da.data_vars:
        assert np.array_equal(da[name].values, db[name].values, equal_nan=da[name].dtype.kind == "f"), name
    differing = {k for k in da.attrs if da.attrs[k] != db.attrs.get(k)}
    assert differing <= {CREATED, "command_line"}  # the two commands differ in their --out
    assert da.attrs["command_line"].endswith(str(a)) and db.attrs["command_line"].endswith(str(b))


WRITER = """
import sys, numpy as np, xarray as xr
from beltlab.experiments.runs.output import write_netcdf
ds = xr.Dataset({"x": (("a", "b"), np.random.default_rng(0).normal(size=(3000, 3000)))})
print("ready", flush=True)
write_netcdf(ds, sys.argv[1], compress=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_kill_during_write_leaves_old_file_untouched(tmp_path, sig):
    target = tmp_path / "out.nc"
    target.write_bytes(b"older")
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.3)  # inside the write: 72 MB of doubles, compressed to make it last
    p.send_signal(sig)
    p.wait(timeout=30)
    assert target.read_bytes() == b"older" or open_dataset(target).x.shape == (3000, 3000)
    leftovers = [f for f in os.listdir(tmp_path) if f != "out.nc"]
    # a SIGKILL can leave the temporary file, never a half-written target
    assert all(f.startswith(".out.nc.") for f in leftovers)


VALUES = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                   st.booleans(), st.text(max_size=8), st.lists(st.integers(-5, 5), max_size=3),
                   st.lists(st.lists(st.floats(-10, 100), min_size=2, max_size=2), max_size=4))
KEYS = ["length", "elements", "law", "mass", "EA", "eta", "idlers", "load", "friction", "resistance",
        "speed", "start_time", "profile", "points", "inertia", "kind", "position", "tension", "dt",
        "t_end", "output_interval", "theta", "integrator", "lenght", "v_eps", "name", "mode"]
SECTIONS = ["conveyor", "belt", "belt.parameters", "carry", "return", "drive", "takeup", "simulation",
            "nonsense"]


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return {float("inf"): "inf", float("-inf"): "-inf"}.get(v, "nan" if v != v else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\\\", "").replace('"', "").replace("\\n", "") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


@settings(max_examples=1000, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(SECTIONS), st.sampled_from(KEYS), VALUES), max_size=4))
@example([("belt", "law", [])])  # once crashed: a list where a name was expected
def test_fuzzed_configs_raise_only_config_errors(mutations):
    text = BASE
    for section, key, value in mutations:
        text += f"\n[{section}]\n{key} = {toml_value(value)}\n" if section == "nonsense" else ""
        line = f"\n{key} = {toml_value(value)}"
        header = f"[{section}]"
        if section != "nonsense" and header in text:
            lines = text.split("\n")
            lines = [ln for ln in lines if not ln.startswith(f"{key} =")]
            text = "\n".join(lines).replace(header + "\n", header + line + "\n", 1)
    try:
        cfg = config.loads(text)
    except ConfigError:
        return
    assert cfg.conveyor["elements"] % 2 == 0 and cfg.simulation["dt"] > 0


def test_conditionally_stable_method_with_a_large_step_warns(write_config):
    cfg = config.loads(small_config(t_end=0.5, dt=0.05), overrides={"integrator": "newmark-linear"})
    from beltlab.experiments.runs import run
    with pytest.warns(UserWarning, match="conditionally stable"):
        try:
            run.simulate(cfg, progress=False)
        except Exception:  # it may also blow up: the warning came first
            pass


def test_slack_belt_is_flagged_not_hidden():
    from beltlab.experiments.runs import run
    text = small_config(t_end=4.0, start_time=1.0, takeup='kind = "fixed"\ntension = 2.0e3')
    with pytest.warns(UserWarning, match="slack belt"):
        ds = run.simulate(config.loads(text), progress=False)
    assert ds.slack.max() == 1 and ds.slack.attrs["units"] == "1"


@pytest.mark.parametrize("integrator", ["wilson", "newmark"])
def test_checkpoint_resume_equals_an_uninterrupted_run(tmp_path, write_config, integrator):
    path = write_config(t_end=12.0, dt=0.002, output_interval=0.1)
    whole, cut = tmp_path / "whole.nc", tmp_path / "cut.nc"
    assert main(["run", str(path), "--integrator", integrator, "--out", str(whole)]) == 0
    cli = "beltlab.experiments.interface.cli"
    cmd = [sys.executable, "-m", cli, "run", str(path), "--integrator", integrator,
           "--out", str(cut), "--checkpoint-every", "1"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = tmp_path / "cut.nc.ckpt"
    deadline = time.time() + 60
    while not ckpt.exists() and time.time() < deadline and p.poll() is None:
        time.sleep(0.01)
    time.sleep(0.2)
    p.kill()
    p.wait()
    if cut.exists():  # it finished before the kill: nothing to resume, still a valid check
        cut.unlink()
        pytest.skip("the run finished before it could be killed")
    assert ckpt.exists()
    assert main(["run", str(path), "--integrator", integrator, "--out", str(cut), "--resume"]) == 0
    a, b = open_dataset(whole), open_dataset(cut)
    for name in ("tension", "velocity", "displacement", "drive_force"):
        np.testing.assert_allclose(b[name], a[name], rtol=1e-12, atol=1e-12 * float(np.abs(a[name]).max()))
    assert not ckpt.exists()


def test_keep_partial_marks_the_result(tmp_path, write_config, capsys):
    path = write_config(t_end=4.0)
    out = tmp_path / "p.nc"
    # a Newton that may not iterate enough fails at the first hard step: a run that started and
    # failed exits 3 (bad input exits 2), with or without --keep-partial
    assert main(["run", str(path), "--out", str(out), "--dt", "0.1", "--set", "newton_max_iter=1",
                 "--set", "newton_rtol=1e-15", "--set", "newton_atol=0"]) == 3
    assert "--keep-partial" in capsys.readouterr().err and not out.exists()
    assert main(["run", str(path), "--out", str(out), "--dt", "0.1", "--set", "newton_max_iter=1",
                 "--set", "newton_rtol=1e-15", "--set", "newton_atol=0", "--keep-partial"]) == 3
    assert f"partial run kept in {out}" in capsys.readouterr().err  # kept, and not called a success
    ds = open_dataset(out)
    assert ds.attrs["partial"] == 1 and "Newton" in ds.attrs["failure"] and ds.sizes["time"] >= 1
    from beltlab.experiments.plots import figures

    fig = figures.unit_histories(ds, *figures.PAPER["fig4_tension"])
    assert fig._suptitle.get_text().startswith("PARTIAL RUN, failed after t = ")


def test_an_output_interval_off_the_step_is_warned_about_and_rounded():
    cfg = config.loads(small_config(t_end=1.0, dt=0.03, output_interval=0.1))
    with pytest.warns(UserWarning, match=r"saving every 3 steps \(0.09 s\)"):
        ds = run.simulate(cfg, progress=False)
    assert float(ds.time[1] - ds.time[0]) == pytest.approx(0.09)
