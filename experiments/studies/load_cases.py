"""The four standard load cases from one config, side by side: starting and stopping (power
off from steady running), each loaded and empty (``experiments.scenario.settings.load_case``)."""

from __future__ import annotations

import pandas as pd
import xarray as xr

from beltlab.experiments.runs import run, summary
from beltlab.experiments.scenario.settings import CASES, Scenario, load_case

COLUMNS = {"peak_tension": ("peak tension", 1e-3, "kN"), "min_tension": ("lowest tension", 1e-3, "kN"),
           "max_takeup_travel": ("take-up travel", 1.0, "m"), "min_slip_margin": ("slip margin", 1.0, "1"),
           "min_sag_margin": ("sag margin", 1.0, "1")}


def cases(cfg: Scenario, progress=None) -> xr.Dataset:
    """Every case's summary numbers on a ``case`` dimension."""
    rows = []
    for name in CASES:
        ds = run.simulate(load_case(cfg, name), progress=False)
        rows.append(summary.summary_dataset(ds).expand_dims(case=[name]))
        if progress is not None:
            progress(name)
    out = xr.concat(rows, dim="case", join="outer", combine_attrs="drop_conflicts")
    out["case"].attrs.update(long_name="load case", units="1")
    out.attrs.update(title=f"beltlab load cases: {cfg.conveyor['name']}", config=cfg.text)
    return out


def frame(ds: xr.Dataset) -> pd.DataFrame:
    data = {"case": list(ds.case.values)}
    for var, (label, scale, unit) in COLUMNS.items():
        if var in ds:  # the least over drives where a value is per drive
            v = ds[var].min([d for d in ds[var].dims if d != "case"]) if ds[var].ndim > 1 else ds[var]
            data[f"{label} ({unit})"] = v.values * scale
    return pd.DataFrame(data)


def markdown(ds: xr.Dataset) -> str:
    df = frame(ds)
    lines = ["| " + " | ".join(df.columns) + " |", "|" + " --- |" * len(df.columns)]
    for rec in df.itertuples(index=False):
        lines.append("| " + " | ".join(v if isinstance(v, str) else "–" if v != v else f"{v:.4g}"
                                        for v in rec) + " |")
    return "\n".join(lines) + "\n"
