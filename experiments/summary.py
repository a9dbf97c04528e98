"""The numbers a designer reads off a start-up run."""

from __future__ import annotations

import xarray as xr

STEADY_WINDOW = 10.0  # s: steady tension is the mean over the last this-many seconds


def summary_dataset(ds: xr.Dataset) -> xr.Dataset:
    """Design numbers of one run or of a comparison (any leading dims: law, integrator, ...).

    peak_tension is the largest tension anywhere at any time, with its time and
    place; steady_tension is the tight side's mean over the last STEADY_WINDOW s.
    """
    T = ds.tension
    at = T.argmax(dim=("time", "element"))  # per leading index; no stacked copy of the field
    peak = T.isel(at)
    t = ds.time.values
    window = min(STEADY_WINDOW, (t[-1] - t[0]) / 2)
    tight = T.isel(element=int(ds.attrs["tight_element"]))
    steady = tight.where(ds.time >= t[-1] - window).mean("time")
    speed = ds.velocity.mean("node") >= 0.99 * ds.attrs["design_speed"]
    reached = ds.time.where(speed).min("time")

    def like_peak(values):
        return xr.DataArray(values, coords={k: v for k, v in peak.coords.items() if k in peak.dims},
                            dims=peak.dims)

    peak = peak.drop_vars([c for c in peak.coords if c not in peak.dims and c not in ("time", "element")])
    out = {
        "peak_tension": (peak.drop_vars(["time", "element"], errors="ignore"), "N",
                         "largest tension anywhere during the run"),
        "peak_tension_time": (like_peak(peak["time"].values), "s",
                              "time of the largest tension"),
        "peak_tension_s": (like_peak(ds.s_element.values[peak["element"].values]), "m",
                           "loop position of the largest tension"),
        "steady_tension": (steady, "N", f"tight-side tension, mean of the last {window:g} s"),
        "time_to_99pct_speed": (reached, "s", "time the mean belt speed first reaches 99 % of design"),
        "min_tension": (T.min(("time", "element")), "N", "lowest tension anywhere during the run"),
    }
    out["overshoot"] = (out["peak_tension"][0] / steady, "1", "peak tension / steady tension")
    if "breaking_strength" in ds.attrs:
        bs = ds.attrs["breaking_strength"]
        out["safety_factor_dynamic"] = (bs / out["peak_tension"][0], "1", "breaking strength / peak")
        out["safety_factor_static"] = (bs / steady, "1", "breaking strength / steady tension")
    return xr.Dataset({k: xr.DataArray(v).reset_coords(drop=True).assign_attrs(units=u, long_name=n)
                       for k, (v, u, n) in out.items()})


def summarize(ds: xr.Dataset) -> dict[str, float]:
    """The design numbers of a single run, as floats."""
    return {k: float(v) for k, v in summary_dataset(ds).data_vars.items()}


def format_summary(ds: xr.Dataset, s: dict[str, float] | None = None) -> str:
    s = s or summarize(ds)
    rest = abs(ds.velocity.mean("node")) <= 0.01 * ds.attrs["design_speed"]
    lines = [
        f"{ds.attrs['conveyor']}: law {ds.attrs['law']}, integrator {ds.attrs['integrator']}, "
        f"dt {ds.attrs['dt']:g} s, {ds.attrs['elements']} elements",
        f"  peak tension              {s['peak_tension'] / 1e3:9.2f} kN at t = "
        f"{s['peak_tension_time']:.1f} s, s = {s['peak_tension_s']:.0f} m",
        f"  steady tight-side tension {s['steady_tension'] / 1e3:9.2f} kN (mean of the last "
        f"{min(STEADY_WINDOW, float(ds.time[-1]) / 2):g} s)",
        f"  peak / steady             {s['overshoot']:9.3f}",
        f"  99 % of design speed at   {s['time_to_99pct_speed']:9.1f} s (mean belt speed)"
        if ds.attrs.get("drive_action") != "stop" and ds.attrs.get("drive_mode") != "coast" else
        f"  at rest (1 % of speed) at {float(ds.time.where(rest).min()):9.1f} s (mean belt speed)",
        f"  lowest tension anywhere   {s['min_tension'] / 1e3:9.2f} kN",
    ]
    if ds.sizes.get("drive", 1) > 1:
        window = min(STEADY_WINDOW, float(ds.time[-1]) / 2)
        steady = ds.drive_force.where(ds.time >= float(ds.time[-1]) - window).mean("time") / 1e3
        lines.append(f"  steady drive forces       {', '.join(f'{float(F):.2f}' for F in steady)} kN "
                     f"(drives at s = {', '.join(f'{float(x):.0f}' for x in ds.drive_s)} m)")
    for name, what in (("slip_margin", "drive slip margin"), ("sag_margin", "sag margin")):
        if name not in ds:
            continue
        per_drive = "drive" in ds[name].dims
        for d, margin in enumerate([ds[name].isel(drive=d) for d in range(ds.sizes["drive"])]
                                   if per_drive else [ds[name]]):
            if bool(margin.isnull().all()):
                continue
            k = int(margin.fillna(float("inf")).argmin("time"))
            label = f"{what} {d}" if per_drive and ds.sizes["drive"] > 1 else what
            lines.append(f"  {label:25s} {float(margin[k]):9.3f} at t = {float(ds.time[k]):.1f} s "
                         "(below 1 fails)")
    if "takeup_force" in ds:
        force = ds.takeup_force / 1e3
        lines.append(f"  take-up travel            {float(ds.takeup_displacement.max()):9.3f} m max; force "
                     f"{float(force.min()):.1f} to {float(force.max()):.1f} kN")
    if "safety_factor_dynamic" in s:
        lines.append(f"  safety factor             {s['safety_factor_dynamic']:9.2f} dynamic (breaking/"
                     f"peak) vs {s['safety_factor_static']:.2f} static (breaking/steady)")
    return "\n".join(lines)
