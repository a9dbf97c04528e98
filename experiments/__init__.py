"""Conveyor configs, scenarios, runs → xarray.Dataset → netCDF, figures, and the `beltlab` CLI.

The Python front door (``experiments.api``)::

    from experiments import load, simulate, compare, sweep, fit, optimize_start, validate
    from experiments import open_dataset   # a beltlab netCDF file, time in float seconds
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("beltlab")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

_API = ("load", "simulate", "compare", "sweep", "fit", "optimize_start", "validate")


def __getattr__(name):
    # on first use, so that `import experiments` (and the CLI's start-up) stays light; the study
    # modules have other names (comparison, sweeps, fitting, validation), so these never clash
    if name in _API:
        from experiments import api

        return getattr(api, name)
    if name == "open_dataset":
        from experiments import output

        return output.open_dataset
    raise AttributeError(f"module 'experiments' has no attribute {name!r}")
