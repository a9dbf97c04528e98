"""The embedded DT1307 default: calibration targets, outputs of `beltlab reproduce`, wave speed."""

import numpy as np
import pytest
from PIL import Image

from beltlab.experiments.interface.cli import main
from beltlab.experiments.runs import run, summary
from beltlab.experiments.runs.output import open_dataset
from beltlab.experiments.scenario import config

PAPER_STEADY, PAPER_PEAK = 378.61e3, 467.85e3
FILES = ["dt1307.nc", "fig4_tension.png", "fig5_speed.png", "fig6_acceleration.png",
         "fig7_displacement.png", "fig4_tension.pdf", "fig5_speed.pdf", "fig6_acceleration.pdf",
         "fig7_displacement.pdf", "summary.csv"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--no-compare", "--out", str(out)]) == 0  # compare: test_compare.py
    return out


def test_reproduce_writes_the_five_files(reproduced, capsys):
    for name in FILES:
        assert (reproduced / name).stat().st_size > 0, name
    for name in FILES[1:5]:
        with Image.open(reproduced / name) as im:
            w, h = im.size
            assert w >= 900 and h >= 600 and im.getextrema() != ((255, 255), ) * len(im.getbands())


def test_calibration_targets(reproduced):
    ds = open_dataset(reproduced / "dt1307.nc")
    s = summary.summarize(ds)
    assert ds.time[-1] >= 90
    assert abs(s["steady_tension"] / PAPER_STEADY - 1) < 0.01, s
    assert abs(s["peak_tension"] / PAPER_PEAK - 1) < 0.02, s
    # settled: the last 10 s vary by less than 1 % of the steady tension
    tight = ds.tension.isel(element=-1).sel(time=slice(80, 90))
    assert float(tight.max() - tight.min()) < 0.01 * s["steady_tension"]
    assert s["settled"] == 1 and s["steady_tension"] == pytest.approx(float(tight.mean()), rel=1e-12)
    # the static safety factor of the settled run is breaking strength / steady tension
    assert s["safety_factor_static"] == pytest.approx(2.8e6 / float(tight.mean()), rel=1e-12)


def test_reproduce_writes_a_summary_csv(reproduced):
    import pandas as pd

    row = pd.read_csv(reproduced / "summary.csv").iloc[0]
    ds = open_dataset(reproduced / "dt1307.nc")
    assert row["peak_tension_kN"] == pytest.approx(float(ds.tension.max()) / 1e3, rel=1e-9)
    assert row["settled"] == 1
    assert row["time_to_99pct_speed_s"] == pytest.approx(float(ds.time_to_99pct_speed))


def test_dataset_is_cf_described(reproduced):
    ds = open_dataset(reproduced / "dt1307.nc")
    for name in ["displacement", "velocity", "acceleration", "tension", "drive_force",
                 "takeup_displacement"]:
        assert name in ds
    assert ds.tension.dims == ("time", "element") and ds.velocity.dims == ("time", "node")
    for name in [*ds.data_vars, *ds.coords]:
        assert ds[name].attrs.get("units") and ds[name].attrs.get("long_name"), name
    for key in ["law", "integrator", "dt", "config", "beltlab_version", "Conventions"]:
        assert key in ds.attrs, key
    assert "[belt.parameters]" in ds.attrs["config"]
    assert set(ds.strand.values) == {"return", "carry"}
    assert (ds.strand.where(ds.s_element < ds.attrs["length"], drop=True) == "return").all()
    # total tension: the pretension is in it (at rest, before the drive moves)
    assert float(ds.tension.isel(time=0).mean()) == pytest.approx(ds.attrs["pretension"], rel=1e-6)


def test_drive_force_equals_tension_jump_at_steady_state(reproduced):
    """At constant speed the drive force balances T_tight - T_slack + the drive node's resistance."""
    ds = open_dataset(reproduced / "dt1307.nc").isel(time=-1)
    jump = float(ds.tension.isel(element=-1) - ds.tension.isel(element=0))
    expected = jump + float(ds.node_resistance.isel(node=0))
    assert float(ds.drive_force.sum("drive")) == pytest.approx(expected, rel=2e-3)


def test_wave_speed(write_config):
    """The lag between drive and a node d along the return strand is d / sqrt(EA/mu).

    The drive starts with a smooth Harrison ramp; the lag is measured as the
    difference of the times at which the drive node and the node d away first
    reach half the design speed (linear interpolation between samples), long
    before any wave arriving the other way round the loop.
    """
    path = write_config(length=2000.0, elements=400, eta=1e5, load=0.0, carry_res="resistance = 0",
                        return_res="resistance = 0", start_time=2.0,
                        takeup='kind = "fixed"\ntension = 5.0e4', dt=0.002, t_end=2.5,
                        output_interval=0.002)
    cfg = config.load(path)
    ds = run.simulate(cfg, progress=False)
    mu_return = cfg.belt["mass"] + cfg.return_.idlers
    c = np.sqrt(cfg.belt["parameters"]["EA"] / mu_return)
    t = ds.time.values
    half = cfg.drive["speed"] / 2

    def crossing(node):
        v = ds.velocity.isel(node=node).values
        k = int(np.argmax(v >= half))
        return np.interp(half, v[k - 1:k + 1], t[k - 1:k + 1])

    node = 60  # 300 m from the drive, on the return strand
    d = float(ds.s_node[node])
    lag = crossing(node) - crossing(0)
    assert lag == pytest.approx(d / c, rel=0.05), (lag, d / c)
