"""Atomic writes of datasets, figures and tables."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import xarray as xr

from derive._io import atomic_path, write_text

__all__ = ["atomic_path", "write_netcdf", "write_text", "CREATED", "COMPRESSION"]

CREATED = "date_created"  # the one attribute that differs between identical runs
COMPRESSION = {"zlib": True, "complevel": 4}  # of every float variable


def stamp(ds: xr.Dataset) -> None:
    ds.attrs[CREATED] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def to_file(ds: xr.Dataset, path: str | Path, mode: str = "w") -> None:
    """Write (or with mode "a", add) variables, floats compressed.

    Through the netCDF4 store with a plain lock: ``to_netcdf`` would ask dask for its scheduler
    to choose a lock, and importing dask.distributed costs every run a quarter of a second.
    """
    import threading

    encoding = {name: COMPRESSION for name in ds.data_vars if ds[name].dtype.kind == "f"}
    store = xr.backends.NetCDF4DataStore.open(str(path), mode=mode, format="NETCDF4", lock=threading.Lock())
    try:
        ds.dump_to_store(store, encoding=encoding)
    finally:
        store.close()


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    ds = ds.copy()
    stamp(ds)
    with atomic_path(path) as tmp:
        to_file(ds, tmp)
    return Path(path)
