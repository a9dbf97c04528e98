"""The numbers a designer reads off a start-up run."""

from __future__ import annotations

import numpy as np
import xarray as xr

STEADY_WINDOW = 10.0  # s: steady tension is the mean over the last this-many seconds


def summarize(ds: xr.Dataset) -> dict[str, float]:
    tight = ds.tension.isel(element=int(ds.attrs["tight_element"]))
    t = ds.time.values
    k = int(np.argmax(tight.values))
    window = min(STEADY_WINDOW, (t[-1] - t[0]) / 2)
    steady = float(tight.where(ds.time >= t[-1] - window, drop=True).mean())
    peak = float(tight.values[k])
    mean_speed = ds.velocity.mean("node").values
    reached = np.flatnonzero(mean_speed >= 0.99 * ds.attrs["design_speed"])
    out = {
        "peak_tension": peak,
        "peak_time": float(t[k]),
        "steady_tension": steady,
        "overshoot": peak / steady,
        "time_to_99pct_speed": float(t[reached[0]]) if len(reached) else float("nan"),
        "min_tension": float(ds.tension.min()),
    }
    if "breaking_strength" in ds.attrs:
        out["safety_factor_dynamic"] = ds.attrs["breaking_strength"] / peak
        out["safety_factor_static"] = ds.attrs["breaking_strength"] / steady
    return out


def format_summary(ds: xr.Dataset, s: dict[str, float] | None = None) -> str:
    s = s or summarize(ds)
    lines = [
        f"{ds.attrs['conveyor']}: law {ds.attrs['law']}, integrator {ds.attrs['integrator']}, "
        f"dt {ds.attrs['dt']:g} s, {ds.attrs['elements']} elements",
        f"  peak tight-side tension   {s['peak_tension'] / 1e3:9.2f} kN at t = {s['peak_time']:.1f} s",
        f"  steady tight-side tension {s['steady_tension'] / 1e3:9.2f} kN (mean of the last "
        f"{min(STEADY_WINDOW, float(ds.time[-1]) / 2):g} s)",
        f"  peak / steady             {s['overshoot']:9.3f}",
        f"  99 % of design speed at   {s['time_to_99pct_speed']:9.1f} s (mean belt speed)",
        f"  lowest tension anywhere   {s['min_tension'] / 1e3:9.2f} kN",
    ]
    if "safety_factor_dynamic" in s:
        lines.append(f"  safety factor             {s['safety_factor_dynamic']:9.2f} dynamic (breaking/"
                     f"peak) vs {s['safety_factor_static']:.2f} static (breaking/steady)")
    return "\n".join(lines)
