"""Runs: a scenario stepped in time into an xarray.Dataset (CF attributes, provenance) and netCDF."""
