"""Piecewise elevation and partial load against the static DIN 22101 sum by hand."""

import numpy as np
import pytest
from conftest import small_config

from beltlab.experiments.model.conveyor import build
from beltlab.experiments.runs import run, summary
from beltlab.experiments.scenario import config

g, f, L, C = 9.81, 0.025, 500.0, 1.1
BELT, IDL_C, IDL_R, LOAD, MT = 40.0, 20.0, 10.0, 60.0, 8000.0


def steady_run(carry_extra: str, sections: str):
    text = small_config(elements=100, t_end=40.0, eta=2.0e7).replace(
        "load = 60.0", "load = 60.0\n" + carry_extra).replace('name = "small"', f'name = "small"\nC = {C}')
    text += sections
    cfg = config.loads(text)
    return cfg, run.simulate(cfg, progress=False)


def test_partial_load_steady_force_is_the_din_sum():
    q, a, b = 80.0, 110.0, 290.0  # section ends inside elements
    cfg, ds = steady_run("", f"[[carry.load_section]]\nstart = {a}\nend = {b}\nload = {q}")
    FU = C * f * g * ((BELT + IDL_C + LOAD) * L + q * (b - a) + (BELT + IDL_R) * L)
    assert float(ds.drive_force[-10:].mean()) == pytest.approx(FU, rel=0.01)
    assert build(cfg).ring.node_mass.sum() == pytest.approx(
        (2 * BELT + IDL_C + IDL_R + LOAD) * L + q * (b - a) + 2000.0, rel=1e-12)
    carry = ds.element_load.where(ds.strand == "carry", drop=True)
    assert float((carry * ds.attrs["element_length"]).sum()) == pytest.approx(LOAD * L + q * (b - a))


def test_piecewise_elevation_steady_force_is_resistance_plus_lifting():
    """A rise, a level stretch and a steeper rise, with extra load on the upper part: the
    profile's shape matters through the section, sum of m·g·Δz over the belt."""
    points = [[0.0, 0.0], [150.0, 12.0], [300.0, 12.0], [500.0, 30.0]]
    q, a = 50.0, 150.0
    section = f"[[carry.load_section]]\nstart = {a}\nend = {L}\nload = {q}"
    cfg, ds = steady_run(f"elevation = {points}", section)
    assert float(ds.velocity.isel(time=0).max()) == 0.0 and float(ds.displacement.isel(time=0).std()) > 0
    z = lambda x: np.interp(x, *np.array(points).T)  # noqa: E731
    FH = f * g * ((BELT + IDL_C + LOAD) * L + q * (L - a) + (BELT + IDL_R) * L)
    lifting = g * (LOAD * z(L) + q * (z(L) - z(a)))  # the belt goes up and comes down again
    FU = C * FH + lifting
    assert float(ds.drive_force[-10:].mean()) == pytest.approx(FU, rel=0.01)
    # the slack side from the take-up (50 m from the drive, where the return runs x = 500 -> 450)
    T2 = MT * g / 2 - (C * f * g * (BELT + IDL_R) * 50.0 - BELT * g * (z(500.0) - z(450.0)))
    assert summary.summarize(ds)["steady_tension"] == pytest.approx(T2 + FU, rel=0.01)


def test_lift_is_the_two_point_elevation():
    base = small_config()
    lift = build(config.loads(base.replace("load = 60.0", "load = 60.0\nlift = 20.0")))
    prof = build(config.loads(base.replace("load = 60.0", "load = 60.0\nelevation = [[0, 0], [500, 20]]")))
    np.testing.assert_allclose(prof.slope, lift.slope, rtol=1e-12)
