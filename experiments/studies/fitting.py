"""`beltlab fit LAW DATA.csv`: a law's parameters from measured material data.

DATA.csv has a header naming its kind:
  ``t,G``           a relaxation curve: time (s) and tension per unit strain T/ε (N);
  ``f,E1,E2``       dynamic-mechanical data: frequency (Hz), storage and loss modulus (N).
Least squares (scipy) on log-parameters, so every parameter stays positive;
uncertainties are one standard deviation from the Jacobian at the optimum, and the covariance
is carried to the parameters to first order (C_ij = p_i·p_j·C_log,ij).  A parameter whose
1σ exceeds its value (``UNIDENTIFIED``) is not identified by the data: a warning says so.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize as so
import sympy as sp

from beltlab.derive.laws import get_law
from beltlab.derive.material import material_functions, s_, state_symbols, t_
from beltlab.experiments.errors import ARGUMENTS, ConfigError
from beltlab.experiments.scenario.schema import known_law


@dataclass
class Fit:
    law: str
    kind: str
    names: list[str]
    values: np.ndarray
    sigma: np.ndarray
    residual: float  # RMS of the relative residuals
    x: np.ndarray
    data: np.ndarray
    model: np.ndarray
    covariance: np.ndarray | None = None  # of the parameters, to first order
    source: str = ""

    @property
    def relative_sigma(self) -> np.ndarray:
        return self.sigma / self.values

    def unidentified(self) -> list[str]:
        return [n for n, r in zip(self.names, self.relative_sigma, strict=True) if not r <= UNIDENTIFIED]


UNIDENTIFIED = 1.0  # relative 1σ above which a parameter is not identified by the data
RCOND = 1e-8  # singular values of the Jacobian below this fraction of the largest: directions not seen


def read(path: str | Path) -> tuple[str, np.ndarray, np.ndarray]:
    if not isinstance(path, (str, Path)):
        raise ConfigError(ARGUMENTS, "data", type(path).__name__,
                          "must be the path of a CSV file, or a pandas DataFrame")
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").strip().splitlines()
        header = [h.strip() for h in lines[0].split(",")]
        rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:] if ln.strip()])
    except (OSError, ValueError, IndexError) as e:  # (a UnicodeDecodeError is a ValueError)
        reason = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise ConfigError(ARGUMENTS, "data", str(path),
                          f"must be a readable CSV of numbers with a header ({reason})") from None
    kinds = {("t", "G"): "relaxation", ("f", "E1", "E2"): "dynamic"}
    if tuple(header) not in kinds or rows.ndim != 2 or len(rows) < 3:
        raise ConfigError(str(path), "header", ",".join(header),
                          "must be 't,G' (relaxation) or 'f,E1,E2' (dynamic) with at least 3 rows")
    if not np.isfinite(rows).all() or (rows[:, 0] < 0).any():
        bad = int(np.argmax(~np.isfinite(rows).all(axis=1) | (rows[:, 0] < 0)))
        raise ConfigError(str(path), f"row {bad + 1}", ",".join(f"{v:g}" for v in rows[bad]),
                          "must be finite, with times or frequencies >= 0")
    return kinds[tuple(header)], rows[:, 0], rows[:, 1:]


def fit(law_name: str, path: str | Path) -> Fit:
    if (why := known_law(law_name)) is not None:  # a registered name, module:Class or an entry point
        raise ConfigError(ARGUMENTS, "law_name", law_name, why)
    law = get_law(law_name)
    kind, x, y = read(path)
    m = material_functions(law, creep=False)
    names = [p.name for p in law.parameters]
    syms = [getattr(law.symbols(), n) for n in names]
    state = state_symbols(law)
    if state:  # voigt-sag, say: its stiffness follows the tension
        raise ConfigError(ARGUMENTS, "law_name", law_name, "is nonlinear (its response depends on "
                          f"{', '.join(state)}): only a linear law fits {kind} data")
    if kind == "relaxation" and m.relaxation is None:
        raise ConfigError(ARGUMENTS, "law_name", law_name, "has no closed-form relaxation function G(t): "
                          "fit it to dynamic data (f,E1,E2)")
    if kind == "relaxation":
        f = sp.lambdify([t_, *syms], m.relaxation, "numpy")
        data = y[:, 0]

        def model(p):  # complex: a law's G(t) may hold the square root of a negative discriminant
            return np.broadcast_to(np.real(f(x.astype(complex), *p)), x.shape)
    else:
        E = sp.lambdify([s_, *syms], m.modulus, "numpy")
        data = np.concatenate([y[:, 0], y[:, 1]])

        def model(p):
            z = np.broadcast_to(E(2j * np.pi * x, *p), x.shape)
            return np.concatenate([z.real, z.imag])
    scale = np.abs(data).max()

    def residual(logp):
        return (model(np.exp(logp)) - data) / scale

    guess = np.log(np.full(len(names), scale))
    if kind == "relaxation":  # time constants near the data's time span
        guess = np.array([np.log(scale * (x.max() if n.startswith("eta") else 1)) for n in names])
    else:
        guess = np.array([np.log(scale / (2 * np.pi * np.median(x[x > 0])) if n.startswith("eta")
                                 else scale) for n in names])
    best, failed = None, None
    for shift in (0.0, -2.0, 2.0):  # a few starts: exponentials have local minima
        try:
            r = so.least_squares(residual, guess + shift * np.array([n.startswith("eta") for n in names]),
                                 method="trf", x_scale="jac")
        except ValueError as e:  # the model is not finite at this start (a fluid law's G(t), say)
            failed = e
            continue
        if best is None or r.cost < best.cost:
            best = r
    if best is None:
        raise ConfigError(ARGUMENTS, "data", str(path), f"the {law_name} law could not be fitted to these "
                          f"{kind} data from any starting guess ({failed})")
    J = best.jac
    dof = max(1, len(best.fun) - len(names))
    s2 = 2 * best.cost / dof
    values = np.exp(best.x)
    # Covariance from the SVD of the Jacobian: the directions the data do not see (singular values
    # below RCOND of the largest) leave the parameters on them unidentified (σ = inf) and the
    # others with their σ, where inverting JᵀJ would fail or make every σ inf.
    _, S, Vt = np.linalg.svd(J)  # full Vᵀ: fewer data than parameters leave directions unseen
    S = np.concatenate([S, np.zeros(len(names) - len(S))])
    seen = S > RCOND * S[0] if S.size and S[0] > 0 else np.zeros(len(S), bool)
    cov = (Vt[seen].T / S[seen] ** 2) @ Vt[seen] * s2
    blind = (np.abs(Vt[~seen]) > 1e-3).any(axis=0) if (~seen).any() else np.zeros(len(names), bool)
    cov[blind, :] = cov[:, blind] = np.inf
    sigma_log = np.where(blind, np.inf, np.sqrt(np.clip(np.diag(cov), 0, None)))
    r = Fit(law_name, kind, names, values, values * sigma_log, float(np.sqrt(np.mean(best.fun**2))),
            x, data, model(values), cov * np.outer(values, values), str(path))
    for name in r.unidentified():
        k = names.index(name)
        warnings.warn(f"fit of {law_name}: {name} is not identified by the data: 1 sigma = "
                      f"{r.sigma[k]:.3g} is {r.relative_sigma[k]:.0%} of its value {values[k]:.6g}",
                      stacklevel=2)
    return r


def report(r: Fit) -> str:
    lines = [f"fit of {r.law} to {r.kind} data: RMS relative residual {r.residual:.3e}"]
    unit = {p.name: p.unit for p in get_law(r.law).parameters}
    lines += [f"  {n:8s} = {v:.6g} ± {s:.2g} {unit[n]} (1 sigma, {s / v:.1%})"
              + ("  NOT IDENTIFIED by the data" if n in r.unidentified() else "")
              for n, v, s in zip(r.names, r.values, r.sigma, strict=True)]
    return "\n".join(lines)


def toml(r: Fit) -> str:
    """The fitted parameters as a config snippet."""
    lines = ["[belt]", f'law = "{r.law}"', "", "[belt.parameters]"]
    loose = r.unidentified()
    lines += [f"{n} = {v:.6g}" + ("  # NOT IDENTIFIED by the data: choose it yourself" if n in loose else "")
              for n, v in zip(r.names, r.values, strict=True)]
    return "\n".join(lines) + "\n"


def dataset(r: Fit):
    """The result as a Dataset: parameters, 1σ, covariance, the data and the fitted model."""
    import xarray as xr

    unit = {p.name: p.unit for p in get_law(r.law).parameters}
    units = [unit[n] for n in r.names]
    n = len(r.x)
    if r.kind == "relaxation":
        data = {"G": ("sample", r.data, "N", "measured relaxation modulus per unit strain T/eps"),
                "G_model": ("sample", r.model, "N", "fitted relaxation modulus")}
        x = ("t", "s", "time")
    else:
        data = {"E1": ("sample", r.data[:n], "N", "measured storage modulus per unit strain"),
                "E2": ("sample", r.data[n:], "N", "measured loss modulus per unit strain"),
                "E1_model": ("sample", r.model[:n], "N", "fitted storage modulus"),
                "E2_model": ("sample", r.model[n:], "N", "fitted loss modulus")}
        x = ("f", "Hz", "frequency")
    ds = xr.Dataset(
        {"value": ("parameter", r.values, {"units": "see parameter_units", "long_name": "fitted value"}),
         "sigma": ("parameter", r.sigma, {"units": "see parameter_units",
                                          "long_name": "one standard deviation"}),
         "relative_sigma": ("parameter", r.relative_sigma, {"units": "1", "long_name": "sigma / value"}),
         "identified": ("parameter", (r.relative_sigma <= UNIDENTIFIED).astype(np.int8),
                        {"units": "1", "long_name": f"1 when sigma / value <= {UNIDENTIFIED:g}"}),
         "covariance": (("parameter", "parameter_j"), r.covariance,
                        {"units": "parameter_units[i] times parameter_units[j]",
                         "long_name": "covariance of the parameters (first order)"}),
         **{k: (d, v, {"units": u, "long_name": ln}) for k, (d, v, u, ln) in data.items()}},
        coords={"parameter": ("parameter", r.names, {"long_name": "law parameter", "units": "1"}),
                "parameter_j": ("parameter_j", r.names, {"long_name": "law parameter", "units": "1"}),
                "parameter_units": ("parameter", units, {"long_name": "unit of the parameter",
                                                         "units": "1"}),
                x[0]: ("sample", r.x, {"units": x[1], "long_name": x[2]})},
        attrs={"Conventions": "CF-1.10", "title": f"beltlab fit: {r.law} to {r.kind} data",
               "law": r.law, "data_kind": r.kind, "data_file": r.source,
               "rms_relative_residual": r.residual, "config": toml(r)})
    return ds


def figure(r: Fit):
    from beltlab.experiments.plots.figures import COLUMN, STYLE, legend_below, plt

    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        if r.kind == "relaxation":
            ax.plot(r.x, r.data / 1e6, "o", ms=2.5, color="0.5", mfc="none", label="data")
            ax.plot(r.x, r.model / 1e6, "-", color="0", label=f"{r.law} fit")
            if r.x.min() > 0 and r.x.max() > 100 * r.x.min():  # log-spaced data: a log time axis
                ax.set_xscale("log")
            ax.set_xlabel("Time (s)")
            ax.set_ylabel("Relaxation modulus G (MN)")
        else:
            n = len(r.x)
            for part, (lo, hi), mk in (("E′", (0, n), "o"), ("E″", (n, 2 * n), "s")):
                ax.loglog(r.x, r.data[lo:hi], mk, ms=2.5, color="0.5", mfc="none", label=f"{part} data")
                ax.loglog(r.x, r.model[lo:hi], "-" if mk == "o" else "--", color="0",
                          label=f"{part} {r.law} fit")
            ax.set_xlabel("Frequency (Hz)")
            ax.set_ylabel("Modulus (N)")
        legend_below(fig, ax, ncol=2)
    return fig
