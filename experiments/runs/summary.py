"""The numbers a designer reads off a start-up run, and whether the run has settled.

A run has **settled** when, over its last ``STEADY_WINDOW`` s (half the run if it is shorter),

- the tight-side tension swings (max − min) by less than ``SETTLED_SWING`` (2 %) of its mean, and
- the mean belt speed stays within ``SETTLED_SPEED`` (1 %) of design speed of its target: the
  design speed after a start, zero after a stop or a coast; a torque drive has no target speed,
  so there the mean speed must vary by less than 1 % of design speed over the window.

Only a settled run has a steady tension, a peak / steady ratio and a static safety factor; for
the others those are NaN in the dataset and the printout says "not settled by t = …" with the
remaining swing.  A speed never reached is NaN, printed "not reached".
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from beltlab.experiments.runs.output import sample_blocks

STEADY_WINDOW = 10.0  # s: the steady values are taken over the last this-many seconds
SETTLED_SWING = 0.02  # the tight side's (max - min) / mean over the window, below which it is steady
SETTLED_SPEED = 0.01  # of design speed: the mean belt speed's allowed distance from its target

CRITERION = (f"over the last {STEADY_WINDOW:g} s (half the run if shorter) the tight-side tension "
             f"swings by less than {SETTLED_SWING:.0%} of its mean and the mean belt speed stays "
             f"within {SETTLED_SPEED:.0%} of design speed of its target (design speed after a start, "
             "0 after a stop or coast; for a torque drive it varies by less than that)")

# The summary variables of a single run, stored in every run file (and over law/integrator in compare).
NAMES = ("peak_tension", "peak_tension_time", "peak_tension_position", "settled", "tension_swing",
         "window_tension_min", "window_tension_max", "steady_tension", "overshoot",
         "time_to_99pct_speed", "min_tension", "safety_factor_dynamic", "safety_factor_static",
         "min_slip_margin", "min_sag_margin", "max_takeup_travel", "min_takeup_force",
         "max_takeup_force")


def run_quantity(ds: xr.Dataset, name: str):
    """A run quantity with a unit (a scalar variable, or over compare's dims); in a file written
    before they were variables, the attribute; None when the run has none."""
    if name in ds:
        return ds[name].reset_coords(drop=True)
    return ds.attrs.get(name)


def window(ds: xr.Dataset) -> float:
    t = ds.time.values
    return float(min(STEADY_WINDOW, (t[-1] - t[0]) / 2))


def _speed_target(ds: xr.Dataset) -> float | None:
    """The mean belt speed a settled run holds; None for a torque drive (no target)."""
    if ds.attrs.get("drive_action") == "stop" or ds.attrs.get("drive_mode") == "coast":
        return 0.0
    if ds.attrs.get("drive_mode") == "torque":
        return None
    return float(ds.attrs["design_speed"])


def mean_speed(ds: xr.Dataset) -> xr.DataArray:
    """The mean belt speed against time.  A field still on disk (a streamed run opened lazily)
    is read in blocks of time, so that memory never holds the whole velocity field."""
    v = ds.velocity
    if v.variable._in_memory:
        return v.mean("node")
    return xr.concat([v.isel(time=b).mean("node") for b in sample_blocks(v.sizes["time"], v.sizes["node"])],
                     dim="time")


def summary_dataset(ds: xr.Dataset) -> xr.Dataset:
    """Design numbers of one run or of a comparison (any leading dims: law, integrator, ...).

    peak_tension is the largest tension anywhere at any time, with its time and place;
    steady_tension is the tight side's mean over the last window, for a settled run only.
    """
    T = ds.tension
    at = T.argmax(dim=("time", "element"))  # per leading index; no stacked copy of the field
    peak = T.isel(at)
    t = ds.time.values
    w = window(ds)
    last = ds.time >= t[-1] - w
    tight = T.isel(element=int(ds.attrs["tight_element"])).where(last)
    lo, hi, mean = tight.min("time"), tight.max("time"), tight.mean("time")
    swing = (hi - lo) / abs(mean)
    speed = mean_speed(ds)
    design = float(ds.attrs["design_speed"])
    target = _speed_target(ds)
    end_speed = speed.where(last)
    if target is None:
        off = (end_speed.max("time") - end_speed.min("time"))
    else:
        off = abs(end_speed - target).max("time")
    settled = (swing < SETTLED_SWING) & (off <= SETTLED_SPEED * design)
    steady = mean.where(settled)
    reached = ds.time.where(speed >= 0.99 * design).min("time").variable.copy()
    reached.attrs = {}

    def like_peak(values):
        return xr.DataArray(values, coords={k: v for k, v in peak.coords.items() if k in peak.dims},
                            dims=peak.dims)

    peak = peak.drop_vars([c for c in peak.coords if c not in peak.dims and c not in ("time", "element")])
    peak_value = peak.drop_vars(["time", "element"], errors="ignore")
    out = {
        "peak_tension": (peak_value, "N", "largest tension anywhere during the run"),
        "peak_tension_time": (like_peak(peak["time"].values), "s", "time of the largest tension"),
        "peak_tension_position": (like_peak(ds.s_element.values[peak["element"].values]), "m",
                                  "loop coordinate s of the element with the largest tension"),
        "settled": (settled.astype(np.int8), "1", "1 when the run has settled: " + CRITERION),
        "tension_swing": (swing, "1", f"tight-side (max - min) / mean over the last {w:g} s"),
        "window_tension_min": (lo, "N", f"least tight-side tension over the last {w:g} s"),
        "window_tension_max": (hi, "N", f"largest tight-side tension over the last {w:g} s"),
        "steady_tension": (steady, "N", f"tight-side tension, mean of the last {w:g} s "
                                        "(NaN when the run has not settled)"),
        "overshoot": (peak_value / steady, "1", "peak tension / steady tension (NaN when not settled)"),
        "time_to_99pct_speed": (xr.DataArray(reached), "s",
                                "time the mean belt speed first reaches 99 % of design "
                                "(NaN: not reached)"),
        "min_tension": (T.min(("time", "element")), "N", "lowest tension anywhere during the run"),
    }
    bs = run_quantity(ds, "breaking_strength")
    if bs is not None:
        out["safety_factor_dynamic"] = (bs / peak_value, "1", "breaking strength / peak tension")
        out["safety_factor_static"] = (bs / steady, "1", "breaking strength / steady tension "
                                                         "(NaN when not settled)")
    if "slip_margin" in ds:
        out["min_slip_margin"] = (ds.slip_margin.min("time"), "1",
                                  "least drive slip margin during the run (below 1 slips)")
    if "sag_margin" in ds:
        out["min_sag_margin"] = (ds.sag_margin.min("time"), "1",
                                 "least sag margin during the run (below 1 sags more)")
    if "takeup_displacement" in ds:
        out["max_takeup_travel"] = (abs(ds.takeup_displacement).max("time"), "m",
                                    "largest take-up carriage travel")
    if "takeup_force" in ds:
        out["min_takeup_force"] = (ds.takeup_force.min("time"), "N", "least force on the take-up")
        out["max_takeup_force"] = (ds.takeup_force.max("time"), "N", "largest force on the take-up")
    return xr.Dataset({k: xr.DataArray(v).reset_coords(drop=True).assign_attrs(units=u, long_name=n)
                       for k, (v, u, n) in out.items()})


def with_summary(ds: xr.Dataset) -> xr.Dataset:
    """The run with its summary variables (replacing any earlier ones)."""
    s = summary_dataset(ds)
    ds = ds.drop_vars([v for v in s.data_vars if v in ds])
    return ds.merge(s.load())


def summarize(ds: xr.Dataset) -> dict[str, float]:
    """The design numbers of a single run, as floats (the per-drive slip margin as its least);
    read from the run's file when it stores them."""
    stored = ds[[n for n in NAMES if n in ds]] if "settled" in ds and ds.settled.ndim == 0 else None
    values = stored if stored is not None else summary_dataset(ds)
    return {k: float(v.min()) for k, v in values.data_vars.items()}


def csv(ds: xr.Dataset) -> str:
    """The summary of one run as a one-row CSV, with the columns of compare's summary.csv (an
    empty cell where a value does not exist: see the settled column)."""
    row = frame(summary_dataset(ds).expand_dims(law=[ds.attrs["law"]], integrator=[ds.attrs["integrator"]]))
    return row.to_csv(index=False, na_rep="", float_format="%.10g")


def seconds(value: float, fmt: str = "9.1f") -> str:
    """A time, or "not reached" for NaN (never "nan s")."""
    return "not reached" if not math.isfinite(value) else f"{value:{fmt}} s"


def format_summary(ds: xr.Dataset, s: dict[str, float] | None = None) -> str:
    s = s or summarize(ds)
    w = window(ds)
    t_end = float(ds.time[-1])
    stopping = ds.attrs.get("drive_action") == "stop" or ds.attrs.get("drive_mode") == "coast"
    speed = mean_speed(ds)
    rest = abs(speed) <= 0.01 * ds.attrs["design_speed"]
    lines = [
        f"{ds.attrs['conveyor']}: law {ds.attrs['law']}, integrator {ds.attrs['integrator']}, "
        f"dt {ds.attrs['dt']:g} s, {ds.attrs['elements']} elements",
        *([f"  {ds.attrs['drive']}"] if "drive" in ds.attrs else []),
        f"  peak tension              {s['peak_tension'] / 1e3:9.2f} kN at t = "
        f"{s['peak_tension_time']:.1f} s, s = {s['peak_tension_position']:.0f} m",
    ]
    if s["settled"]:
        lines += [f"  steady tight-side tension {s['steady_tension'] / 1e3:9.2f} kN (mean of the last "
                  f"{w:g} s, swing {s['tension_swing']:.2%}: settled)",
                  f"  peak / steady             {s['overshoot']:9.3f}"]
    else:
        end = speed.where(ds.time >= t_end - w)
        lines += [f"  steady tight-side tension not settled by t = {t_end:g} s: over the last {w:g} s "
                  f"it swings {s['window_tension_min'] / 1e3:.2f} to {s['window_tension_max'] / 1e3:.2f} kN "
                  f"({s['tension_swing']:.1%}), mean belt speed {float(end.min()):.3g} to "
                  f"{float(end.max()):.3g} m/s",
                  "  peak / steady             not settled"]
    if not stopping:
        lines.append(f"  99 % of design speed at   {seconds(s['time_to_99pct_speed'])} (mean belt speed)")
    else:
        at_rest = float(ds.time.where(rest).min())
        lines.append(f"  at rest (1 % of speed) at {seconds(at_rest)} (mean belt speed)")
    lines.append(f"  lowest tension anywhere   {s['min_tension'] / 1e3:9.2f} kN")
    if ds.sizes.get("drive", 1) > 1:
        steady = ds.drive_force.where(ds.time >= t_end - w).mean("time") / 1e3
        label = "steady drive forces" if s["settled"] else f"drive forces, last {w:g} s"
        lines.append(f"  {label:25s} {', '.join(f'{float(F):.2f}' for F in steady)} kN "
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
        static = (f"{s['safety_factor_static']:.2f} static (breaking/steady)" if s["settled"]
                  else "static not given (not settled)")
        lines.append(f"  safety factor             {s['safety_factor_dynamic']:9.2f} dynamic (breaking/"
                     f"peak) vs {static}")
    return "\n".join(lines)


COLUMNS = {  # summary variable: (column, scale); the tables' units are in the column names
    "peak_tension": ("peak_tension_kN", 1e-3), "peak_tension_time": ("peak_time_s", 1.0),
    "peak_tension_position": ("peak_position_m", 1.0), "settled": ("settled", 1),
    "steady_tension": ("steady_tension_kN", 1e-3), "overshoot": ("peak_over_steady", 1.0),
    "time_to_99pct_speed": ("time_to_99pct_speed_s", 1.0),
    "safety_factor_dynamic": ("safety_factor_dynamic", 1.0),
    "safety_factor_static": ("safety_factor_static", 1.0),
}


def frame(ds: xr.Dataset):
    """The summary as a pandas DataFrame, one row per run; NaN where a value does not exist
    (steady values of a run that has not settled, a speed not reached)."""
    names = [v for v in COLUMNS if v in ds]
    df = ds[names].reset_coords(drop=True).to_dataframe().reset_index()
    for v in names:
        df[v] = df[v] * COLUMNS[v][1]
    df["settled"] = df["settled"].astype(int)
    return df.rename(columns={v: COLUMNS[v][0] for v in names})


def table(ds: xr.Dataset) -> list[dict]:
    return frame(ds).to_dict("records")
