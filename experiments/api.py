"""The Python front door: objects in, ``xarray.Dataset`` out.

    from beltlab.experiments import load, simulate, compare, sweep, fit, optimize_start, validate

Each function takes a config object (``load()`` gives the embedded DT1307; ``cfg.replace({...})``
changes it, revalidated) and returns a Dataset; the command line calls the same functions.
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from beltlab.experiments import config as _config
from beltlab.experiments.errors import ARGUMENTS, BeltlabError, ConfigError
from beltlab.experiments.settings import Config

__all__ = ["load", "simulate", "compare", "sweep", "fit", "identify", "optimize_start", "validate", "Config"]


def load(path: str | Path | None = None, overrides: dict | None = None) -> Config:
    """A validated config: ``path`` (TOML; None: the embedded DT1307 default) with ``overrides``
    (dotted keys such as ``"belt.parameters.eta"``, or the flags ``law``, ``integrator``, ``dt``,
    ``t_end``, ``elements``)."""
    return _config.load(path, overrides)


def scenario(cfg: Config | str | Path | None) -> Config:
    """``cfg`` as a Config: a Config as it is, a TOML path loaded, None the embedded default."""
    if cfg is None or isinstance(cfg, (str, Path)):
        return load(cfg)
    if not isinstance(cfg, Config):
        raise ConfigError(ARGUMENTS, "cfg", type(cfg).__name__,
                          "must be a Config (from beltlab.load) or the path of a TOML config")
    return cfg


def simulate(cfg: Config | str | Path, out: str | Path | None = None, stream: bool | None = None,
             progress: bool | None = False, compress: bool = False) -> xr.Dataset:
    """Run ``cfg``; always a Dataset.  With ``out`` the run is also written there (netCDF,
    atomically); its node and element fields stream to the file while it runs when ``stream``
    is True, or when None and they exceed ``run.STREAM_ABOVE`` (the same rule as `beltlab run`),
    and the Dataset is then the file opened lazily (close it when done).  ``compress`` compresses
    the file's floats (zlib level 1)."""
    from beltlab.experiments import run

    cfg = scenario(cfg)
    big = run.field_bytes(cfg) > run.STREAM_ABOVE
    if out is None:
        if stream:
            raise BeltlabError("stream=True needs out=PATH: the fields stream to that file")
        if big:
            raise BeltlabError(f"the node and element fields take {run.field_bytes(cfg) / 2**30:.1f} GiB: "
                               "give out=PATH so that they stream to a file")
        if compress:
            raise BeltlabError("compress=True needs out=PATH: it compresses that file")
        return run.simulate(cfg, progress=progress)
    from beltlab.experiments import output

    return run.simulate_to(cfg, output.target(out), stream, progress, compress)


def compare(cfg: Config | None = None, laws=("voigt", "maxwell", "nordell4"),
            integrators=("wilson", "newmark", "bdf"), profiles=None,
            progress: bool | None = False) -> xr.Dataset:
    """Every law × integrator (× start profile) on one conveyor (laws by the equivalent-law rule)."""
    from beltlab.experiments import comparison as _compare

    return _compare.compare(scenario(cfg), laws, integrators, profiles or None,
                            progress=progress)


def sweep(cfg: Config | None, parameters: dict[str, list], outdir: str | Path, workers: int = 2,
          address: str | None = None, batch: int = 4) -> xr.Dataset:
    """A grid of runs over dotted keys (``{"belt.parameters.eta": [1e8, 2e8]}``) on Dask, written
    to ``outdir/runs`` (resumable) and combined into ``outdir/sweep.nc``, which is returned."""
    from beltlab.experiments import output
    from beltlab.experiments import sweeps as _sweep

    base = scenario(cfg)
    for key, value in (("workers", workers), ("batch", batch)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(ARGUMENTS, key, value, "must be a whole number >= 1")
    points = _sweep.grid(parameters, ARGUMENTS)
    _sweep.checked_points(base, {}, points, ARGUMENTS)
    spec = {"base": base, "points": points, "fixed": {}, "batch": batch, "names": list(parameters),
            "text": repr(parameters)}
    outdir = Path(outdir)
    ds = _sweep.execute(spec, outdir, address, workers, progress=False)
    output.write_netcdf(ds, outdir / "sweep.nc")
    return ds


def fit(law: str, data):
    """A law's parameters from a relaxation curve or DMA data: a CSV path (``t,G`` or
    ``f,E1,E2``), or a pandas DataFrame with those columns.  Returns the fit's Dataset."""
    import tempfile

    from beltlab.experiments import fitting as _fit

    if hasattr(data, "to_csv"):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "data.csv"
            data.to_csv(path, index=False)
            try:
                return _fit.dataset(_fit.fit(law, path)).assign_attrs(data_file="a pandas DataFrame")
            except ConfigError as e:  # named as the caller gave it, not by the temporary file
                source = ARGUMENTS if e.source == str(path) else e.source
                value = "a pandas DataFrame" if e.value == str(path) else e.value
                raise ConfigError(source, e.key, value, e.allowed) from None
    return _fit.dataset(_fit.fit(law, data))


def identify(record: str | Path, cfg: Config | str | Path | None = None,
             laws=("voigt", "maxwell", "zener"), free=(), progress: bool | None = False,
             predict: str | Path | None = None, predict_cfg: Config | str | Path | None = None,
             workers: int = 1, columns: str | Path | None = None) -> xr.Dataset:
    """Which law explains a measured start (``beltlab identify``): each law of ``laws`` fitted
    to ``record`` (a netCDF path, or a CSV one with ``columns``, the TOML that maps its columns)
    over runs of the scenario ``cfg``, with 95 % intervals,
    correlations, identifiability notes, AICc, BIC and Akaike weights; ``free`` names dotted
    numeric keys fitted too; ``predict`` is a second record the fitted laws predict, without
    refitting, on ``predict_cfg`` (default: ``cfg``); ``workers`` processes run the Jacobian's
    finite differences.  The Dataset of ``identify.nc``."""
    from beltlab.experiments import identification as _identify

    second = None if predict_cfg is None else scenario(predict_cfg)
    return _identify.identify(scenario(cfg), record, tuple(laws), tuple(free), progress, predict, second,
                              workers, columns)


def optimize_start(cfg: Config | None, max_start: float, points: int = 4,
                   progress: bool | None = False) -> xr.Dataset:
    """Start profiles and times up to ``max_start`` ranked by peak tension (best first), as a
    Dataset over ``candidate``; the config's own start and the reduction are its attributes."""
    from beltlab.experiments import optimize

    r = optimize.optimize(scenario(cfg), max_start, points=points, progress=progress)
    return optimize.dataset(r)


def validate(choices: dict | None = None, quick: bool = False) -> xr.Dataset:
    """The published cases against beltlab, as the table's Dataset (``beltlab validate``)."""
    from beltlab.experiments import validation as _validate

    df, _ = _validate.validate(choices, quick=quick)
    return _validate.to_dataset(df, choices)
