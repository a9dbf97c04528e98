"""Conveyor configs, scenarios, runs → xarray.Dataset → netCDF, figures, and the `beltlab` CLI."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("beltlab")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
