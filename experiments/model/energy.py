"""The energy budget of a run: drive work = ΔE + belt dissipation + resistance + lifting work.

All integrals are trapezoidal over the saved samples, so a budget is only as
good as the output interval is fine; save every step for a tight check.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.integrate import cumulative_trapezoid

from beltlab.derive.assembly import NodalFriction


def budget(ds: xr.Dataset) -> xr.Dataset:
    t = ds.time.values
    v = ds.velocity.values
    curves = ds.get("node_resistance_curve")
    friction = NodalFriction(np.zeros(v.shape[1]), ds.node_resistance.values, ds.attrs["v_eps"],
                             speeds=None if curves is None else ds.resistance_speed.values,
                             curves=None if curves is None else curves.values)
    resistance_power = (friction.resistance_force(0.0, v) * v).sum(axis=1)
    slope = ds.node_slope_force.values if "node_slope_force" in ds else np.zeros(v.shape[1])
    lifting_power = -(slope * v).sum(axis=1)

    def cum(p):
        return cumulative_trapezoid(p, t, initial=0.0)

    nodes = ds.drive_node.values if "drive_node" in ds.coords else np.zeros(1, dtype=int)
    drive = cum((ds.drive_force.values.reshape(len(t), -1) * v[:, nodes]).sum(axis=1))
    stored = (ds.kinetic_energy + ds.potential_energy).values
    out = {
        "drive_work": drive,
        "stored_change": stored - stored[0],
        "dissipated": cum(ds.dissipation_power.values),
        "resistance_work": cum(resistance_power),
        "lifting_work": cum(lifting_power),
    }
    out["residual"] = (out["drive_work"] - out["stored_change"] - out["dissipated"] - out["resistance_work"]
                       - out["lifting_work"])
    return xr.Dataset({k: ("time", val, {"units": "J", "long_name": k.replace("_", " ")})
                       for k, val in out.items()}, coords={"time": ds.time})


def relative_residual(ds: xr.Dataset) -> float:
    """Largest |residual| over the run relative to the final drive work."""
    b = budget(ds)
    return float(np.max(np.abs(b.residual)) / abs(b.drive_work[-1]))
