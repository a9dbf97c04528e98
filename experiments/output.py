"""Atomic writes of datasets, figures and tables."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import xarray as xr

from derive._io import atomic_path, write_text

__all__ = ["atomic_path", "write_netcdf", "write_text", "CREATED"]

CREATED = "date_created"  # the one attribute that differs between identical runs


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    ds = ds.copy()
    ds.attrs[CREATED] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    encoding = {name: {"zlib": True, "complevel": 4} for name in ds.data_vars
                if ds[name].dtype.kind == "f"}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)
    return Path(path)
