"""Atomic writes of datasets, figures and tables."""

from __future__ import annotations

import datetime as _dt
import functools
import importlib.metadata as _md
import shlex
import subprocess
import sys
from pathlib import Path

import xarray as xr

from derive._io import atomic_path, write_text

__all__ = ["atomic_path", "write_netcdf", "write_text", "CREATED", "COMPRESSION", "provenance"]

CREATED = "date_created"  # the one attribute that differs between identical runs
COMPRESSION = {"zlib": True, "complevel": 4}  # of every float variable


PACKAGES = ("numpy", "scipy", "sympy", "xarray", "numba", "netCDF4", "pandas", "matplotlib")
_command_line: list[str] | None = None


def set_command_line(argv: list[str]) -> None:
    """The `beltlab` arguments of this process, recorded in every output file."""
    global _command_line
    _command_line = ["beltlab", *argv]


def command_line() -> str:
    return shlex.join(_command_line if _command_line is not None else [Path(sys.argv[0]).name, *sys.argv[1:]])


@functools.cache
def git_commit() -> str | None:
    """The commit of the source checkout this package runs from ("-dirty" when it has changes);
    None when it is not run from a git checkout."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=40"],
                             capture_output=True, text=True, timeout=5, cwd=Path(__file__).parent)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else None


@functools.cache
def package_versions() -> str:
    found = []
    for name in PACKAGES:
        try:
            found.append(f"{name} {_md.version(name)}")
        except _md.PackageNotFoundError:
            found.append(f"{name} (not installed)")
    return ", ".join(found)


def provenance() -> dict[str, str]:
    """beltlab_version, git_commit (from a checkout), package_versions and the command line."""
    from experiments import __version__

    out = {"beltlab_version": __version__, "package_versions": package_versions(),
           "python_version": sys.version.split()[0], "command_line": command_line()}
    commit = git_commit()
    if commit is not None:
        out["git_commit"] = commit
    return out


def stamp(ds: xr.Dataset) -> None:
    """The creation date and the provenance; the config text is the caller's (``config``)."""
    ds.attrs.update(provenance())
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
