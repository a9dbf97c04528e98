"""Steady running tension on an inclined, loaded conveyor against the static DIN 22101 calculation."""

import pytest
from conftest import small_config

from beltlab.experiments.model import energy
from beltlab.experiments.runs import run, summary
from beltlab.experiments.scenario import config


def test_inclined_steady_tension_matches_din_22101(write_config):
    H, C, f, g, L = 20.0, 1.2, 0.025, 9.81, 500.0
    text = small_config(elements=100, t_end=50.0, eta=2.0e7).replace(
        "load = 60.0", f"load = 60.0\nlift = {H}").replace('name = "small"', f'name = "small"\nC = {C}')
    ds = run.simulate(config.loads(text), progress=False)
    steady = summary.summarize(ds)["steady_tension"]
    # DIN 22101 by hand: main resistance times C, plus the lift of the load (the belt's own
    # weight goes up the carry strand and down the return strand, and cancels).
    belt, idl_c, idl_r, load, Mt, s_t = 40.0, 20.0, 10.0, 60.0, 8000.0, 50.0
    FH = f * g * L * ((belt + idl_c + load) + (belt + idl_r))
    FU = C * FH + load * g * H
    per_m_return = C * f * g * (belt + idl_r) - belt * g * H / L  # resistance minus downhill aid
    T2 = Mt * g / 2 - per_m_return * s_t  # slack side at the drive, from the take-up
    assert steady == pytest.approx(T2 + FU, rel=0.01)
    assert float(ds.drive_force[-10:].mean()) == pytest.approx(FU, rel=0.01)


def test_energy_balance_with_lift(write_config):
    text = small_config(dt=0.002, output_interval=0.002, t_end=10.0).replace(
        "load = 60.0", "load = 60.0\nlift = 15.0")
    ds = run.simulate(config.loads(text), progress=False)
    assert float(energy.budget(ds).lifting_work[-1]) > 0
    assert energy.relative_residual(ds) < 1e-3


def test_lift_must_be_shorter_than_the_conveyor():
    with pytest.raises(config.ConfigError, match="carry.lift"):
        config.loads(small_config().replace("load = 60.0", "load = 60.0\nlift = 900.0"))


def test_coasting_stop_distance_matches_the_energy_estimate():
    """From steady running with the drive off, the belt stops in about KE / total resistance."""
    import numpy as np

    from beltlab.experiments.model.conveyor import build
    text = small_config(t_end=40.0).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', 'mode = "coast"')
    cfg = config.loads(text)
    ds = run.simulate(cfg, progress=False)
    assert float(ds.velocity.isel(time=0).min()) == cfg.drive["speed"]  # starts at steady speed
    assert float(np.abs(ds.drive_force).max()) == 0.0
    stopped = int(np.argmax(ds.velocity.mean("node").values <= 0.01 * cfg.drive["speed"]))
    distance = float(ds.displacement.isel(node=0, time=stopped))
    conv = build(cfg)
    estimate = 0.5 * conv.ring.node_mass.sum() * cfg.drive["speed"] ** 2 / conv.node_resistance.sum()
    assert distance == pytest.approx(estimate, rel=0.05)


def test_coast_refuses_start_keys():
    text = small_config().replace('profile = "harrison"', 'mode = "coast"')
    with pytest.raises(config.ConfigError, match="drive.start_time"):
        config.loads(text)


def test_braked_stop_is_shorter_by_the_brake_work():
    import numpy as np

    from beltlab.experiments.model.conveyor import build
    B = 3000.0
    text = small_config(t_end=30.0).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', f'mode = "coast"\nbrake_force = {B}')
    cfg = config.loads(text)
    ds = run.simulate(cfg, progress=False)
    stopped = int(np.argmax(ds.velocity.mean("node").values <= 0.01 * cfg.drive["speed"]))
    conv = build(cfg)
    estimate = 0.5 * conv.ring.node_mass.sum() * cfg.drive["speed"] ** 2 / (conv.node_resistance.sum() + B)
    assert float(ds.displacement.isel(node=0, time=stopped)) == pytest.approx(estimate, rel=0.05)
    assert float(ds.drive_force.isel(time=1).sum("drive")) == pytest.approx(-B, rel=1e-3)  # the brake


def test_torque_drive_accelerates_the_loop_by_newtons_law():
    """A constant drive force F on the free pulley: the whole loop accelerates at (F - ΣR)/M."""
    import numpy as np

    from beltlab.experiments.model.conveyor import build
    F = 40000.0  # about twice the running resistance
    text = small_config(t_end=12.0).replace("start_time = 10.0\n", "").replace(
        'profile = "harrison"', f'mode = "torque"\nforce = [[0.0, {F}], [100.0, {F}]]')
    cfg = config.loads(text)
    ds = run.simulate(cfg, progress=False)
    conv = build(cfg)
    expected = (F - conv.node_resistance.sum()) / conv.ring.node_mass.sum()
    late = ds.sel(time=slice(6.0, 12.0))
    mean_v = late.velocity.mean("node")  # the carriage moves little once the belt is running
    slope = np.polyfit(late.time, mean_v, 1)[0]
    assert slope == pytest.approx(expected, rel=0.03)
    assert float(ds.drive_force.isel(time=3).sum("drive")) == F


def test_the_idlers_rotating_mass_sets_the_din_resistance_and_not_the_inertia():
    # DIN 22101's m'_R is the rolls' rotating mass; `idlers` is their reduced mass, the inertia's
    C, f, g, L = 1.0, 0.025, 9.81, 500.0
    belt, load, rot_c, rot_r = 40.0, 60.0, 25.0, 12.5
    base = config.loads(small_config())
    given = base.replace({"carry.idler_rotating_mass": rot_c, "return.idler_rotating_mass": rot_r})
    a, b = run.build(base).ring, run.build(given).ring
    by_hand = C * f * g * L * ((belt + rot_c + load) + (belt + rot_r))
    assert b.node_force.resistance.sum() == pytest.approx(by_hand, rel=1e-12)
    default = C * f * g * L * ((belt + 20.0 + load) + (belt + 10.0))  # the same as idlers
    assert a.node_force.resistance.sum() == pytest.approx(default, rel=1e-12)
    assert (a.node_mass == b.node_mass).all()
