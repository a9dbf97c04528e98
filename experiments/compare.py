"""`beltlab compare`: the same conveyor under each law × integrator (× start profile).

One tidy Dataset: the run variables gain leading dims ``profile`` (when
profiles are swept), ``law`` and ``integrator``, plus the summary variables
over those dims, and every input in the attributes.
"""

from __future__ import annotations

import importlib.metadata as md
import subprocess
from pathlib import Path

import numpy as np
import xarray as xr

import integrators
from derive.laws import LAWS
from experiments import config, run, summary
from experiments.errors import ConfigError

RUN_VARS = ("displacement", "velocity", "acceleration", "tension", "drive_force", "takeup_displacement")


def parse_list(flag: str, text: str | None, known, default: tuple[str, ...]) -> tuple[str, ...]:
    if text is None:
        return default
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in names if x not in known]
    if bad or not names:
        raise ConfigError("command line", flag, text, "must be a comma-separated list of: "
                          + ", ".join(sorted(known)))
    return names


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).parent)
        return out.stdout.strip() if out.returncode == 0 else "none"
    except (OSError, subprocess.TimeoutExpired):
        return "none"


def versions() -> str:
    names = ("beltlab", "numpy", "scipy", "sympy", "xarray", "netCDF4", "matplotlib")
    found = []
    for n in names:
        try:
            found.append(f"{n} {md.version(n)}")
        except md.PackageNotFoundError:
            found.append(f"{n} (not installed)")
    return ", ".join(found)


def compare(path, laws, integrators_, profiles=None, overrides=None, progress=None) -> xr.Dataset:
    """Run every combination; return one Dataset with dims (profile,) law, integrator."""
    overrides = dict(overrides or {})
    grid, params = [], {}
    for profile in profiles or [None]:
        row = []
        for law in laws:
            cells = []
            for name in integrators_:
                o = {**overrides, "law": law, "integrator": name}
                if profile is not None:
                    o["drive.profile"] = profile
                cfg = config.load(path, o)
                params[law] = cfg.belt["law_object"].values
                ds = run.simulate(cfg, progress=progress)
                base = ds  # the attributes every run shares
                cells.append(ds[[v for v in RUN_VARS if v in ds]])
            row.append(cells)
        grid.append(row)
    dims = ["law", "integrator"] if profiles is None else ["profile", "law", "integrator"]
    nested = grid[0] if profiles is None else grid
    out = xr.combine_nested(nested, concat_dim=dims, combine_attrs="drop_conflicts").transpose(*dims, ...)
    out = out.assign_coords(law=("law", list(laws), {"long_name": "belt law", "units": "1"}),
                            integrator=("integrator", list(integrators_),
                                        {"long_name": "integrator", "units": "1"}))
    if profiles is not None:
        out = out.assign_coords(profile=("profile", list(profiles),
                                         {"long_name": "start profile", "units": "1"}))
    for name in RUN_VARS:
        if name in out:
            out[name].attrs = base[name].attrs
    out.attrs = {k: v for k, v in base.attrs.items() if k not in ("law", "integrator", "start_profile")
                 and not k.startswith(("law_", "integrator_"))}
    out.attrs.update({
        "title": f"beltlab compare: {base.attrs['conveyor']}",
        "laws": ",".join(laws), "integrators": ",".join(integrators_),
        "profiles": ",".join(profiles) if profiles else base.attrs["start_profile"],
        "versions": versions(), "git_commit": git_commit(),
        **{f"law_parameters_{k}": repr(v) for k, v in params.items()},
    })
    return out.merge(summary.summary_dataset(out))


def spreads(ds: xr.Dataset) -> tuple[xr.DataArray, xr.DataArray]:
    """Relative spread (max - min) / mean of the peak: across integrators, and across laws."""
    p = ds.peak_tension

    def spread(dim):
        return (p.max(dim) - p.min(dim)) / p.mean(dim)
    return spread("integrator"), spread("law")


def table(ds: xr.Dataset) -> list[dict]:
    s = ds[["peak_tension", "peak_tension_time", "peak_tension_s", "steady_tension", "overshoot"]
           + [v for v in ("safety_factor_dynamic", "safety_factor_static") if v in ds]]
    rows = []
    frame = s.to_dataframe().reset_index()
    for rec in frame.to_dict("records"):
        rows.append({k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in rec.items()})
    return rows


def markdown(ds: xr.Dataset) -> str:
    rows = table(ds)
    keys = [k for k in rows[0] if k not in ("conveyor",)]
    fmt = {"peak_tension": 1e-3, "steady_tension": 1e-3}
    head = [k + (" (kN)" if k in fmt else "") for k in keys]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(keys)]
    for r in rows:
        cells = [f"{r[k] * fmt.get(k, 1):.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys]
        lines.append("| " + " | ".join(cells) + " |")
    by_int, by_law = spreads(ds)
    lines.append("")
    lines += [f"- spread across integrators, law {law}: {float(v):.3%}" for law, v in
              zip(ds.law.values, by_int.transpose("law", ...).values.reshape(len(ds.law), -1).max(1),
                  strict=True)]
    lines += [f"- spread across laws, integrator {i}: {float(v):.3%}" for i, v in
              zip(ds.integrator.values,
                  by_law.transpose("integrator", ...).values.reshape(len(ds.integrator), -1).max(1),
                  strict=True)]
    return "\n".join(lines) + "\n"


def csv(ds: xr.Dataset) -> str:
    rows = table(ds)
    keys = list(rows[0])
    return "\n".join([",".join(keys)] + [",".join(f"{r[k]!s}" for k in keys) for r in rows]) + "\n"


KNOWN_LAWS, KNOWN_INTEGRATORS = LAWS, integrators.REGISTRY
