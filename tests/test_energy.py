"""Energy balance on the ring: drive work = ΔE + belt dissipation + resistance work."""

from beltlab.experiments.model import energy
from beltlab.experiments.runs import run
from beltlab.experiments.scenario import config


def test_energy_balance_small_ring(write_config):
    # Saved every step, so that the trapezoidal integrals are as accurate as the stepper.
    path = write_config(dt=0.002, output_interval=0.002, t_end=15.0, elements=20)
    ds = run.simulate(config.load(path), progress=False)
    residual = energy.relative_residual(ds)
    b = energy.budget(ds)
    assert b.resistance_work[-1] > 0 and b.dissipated[-1] > 0 and b.stored_change[-1] > 0
    assert residual < 1e-3, residual
