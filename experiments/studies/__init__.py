"""Studies over runs: law and integrator comparisons, cross-checks, sweeps, fits, identification,
optimisation and validation."""
