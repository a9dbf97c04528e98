"""`python -m benchmarks [--quick] [--json benchmarks/results.json]`

DOF-steps per second of the toolkit's Wilson-θ path on a Voigt ring with
running resistance, for several ring sizes, with ratios measured in the same
run against:
  1. a literal dense implementation of the paper's Table 1 (dense M, C, K and
     a dense LDLᵀ factorisation, as a Matlab program would do; linear, so the
     tanh resistance is left out of both for this pair);
  2. scipy solve_ivp BDF with a finite-difference Jacobian (what a user would
     write without this toolkit), on the same first-order system.
Quote the ratios: absolute times vary between machines.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp

import integrators
from derive.assembly import Ring
from rheology import Voigt


def ring(n: int, resistance: bool) -> Ring:
    R = np.full(n, 200.0)
    node_force = (lambda t, v: (-R * np.tanh(v / 0.01), -R / 0.01 / np.cosh(v / 0.01) ** 2)) \
        if resistance else None
    return Ring(law=Voigt(EA=2e8, eta=2e6), element_length=10.0, node_mass=np.full(n, 2000.0),
                pretension=1e5, node_force=node_force, prescribed=np.array([0]),
                motion=lambda t: (np.atleast_1d(t**2 / 20), np.atleast_1d(t / 10), np.atleast_1d(0.1)))


def toolkit(n, steps, resistance=True, dt=1e-3):
    r = ring(n, resistance)
    st = integrators.create("wilson", r, dt)
    s = st.init(0.0, np.zeros(r.n_dof), np.zeros(r.n_dof))
    t0 = time.perf_counter()
    integrators.integrate(st, s, steps, 10, lambda k, s: None, False)
    return n * steps / (time.perf_counter() - t0)


def table1_dense(n, steps, dt=1e-3, theta=1.4):
    """The paper's Table 1 as printed (typos corrected), dense, load at t + θΔt."""
    r = ring(n, resistance=False)
    K, C = (A.toarray() for A in r.tangents(0, np.zeros(n), np.zeros(n)))
    M = r.mass.toarray()
    a0, a1 = 6 / (theta * dt) ** 2, 3 / (theta * dt)
    a2, a3, a4, a5, a6, a7, a8 = 2 * a1, theta * dt / 2, a0 / theta, -2 * a1 / theta, 1 - 3 / theta, \
        dt / 2, dt**2 / 6
    f = np.arange(1, n)  # drive node 0 prescribed
    Kh = (K + a1 * C + a0 * M)[np.ix_(f, f)]
    x = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * dt
        tt = t + theta * dt
        xp = np.array([tt**2 / 20])
        rhs = M @ (a0 * x + a2 * v + 2 * a) + C @ (a1 * x + 2 * v + a3 * a)
        rhs = rhs[f] - (K + a1 * C + a0 * M)[np.ix_(f, [0])] @ xp
        sla.ldl(Kh)  # Table 1 step 1.5, redone every step as a naive dense program does
        xt = np.empty(n)
        xt[0] = xp[0]
        xt[f] = sla.solve(Kh, rhs, assume_a="sym")
        an = a4 * (xt - x) + a5 * v + a6 * a
        x, v, a = x + dt * v + a8 * (an + 2 * a), v + a7 * (an + a), an
    return n * steps / (time.perf_counter() - t0)


def scipy_fd(n, t_end=0.1):
    """BDF with a finite-difference Jacobian on the same ring; DOF-steps counted per output step."""
    r = ring(n, resistance=True)
    m = r.node_mass[1:]

    def rhs(t, y):
        x = np.concatenate([[t**2 / 20], y[: n - 1]])
        v = np.concatenate([[t / 10], y[n - 1:]])
        return np.concatenate([y[n - 1:], r.force(t, x, v)[1:] / m])

    t0 = time.perf_counter()
    solve_ivp(rhs, (0, t_end), np.zeros(2 * (n - 1)), method="BDF", rtol=1e-6, atol=1e-9)
    return n * (t_end / 1e-3) / (time.perf_counter() - t0)


def scaling_plot(rows, path):
    """Time per step against n, log-log, with an O(n) guide."""
    from pathlib import Path

    from experiments.figures import COLUMN, STYLE, plt, save

    n = np.array([r["n"] for r in rows], dtype=float)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=COLUMN, layout="constrained")
        for key, ls, label in (("toolkit_linear", "-", "toolkit, linear"),
                               ("toolkit_nonlinear", "--", "toolkit, tanh resistance"),
                               ("table1_dense", ":", "dense Table-1 program")):
            rate = np.array([r[key] for r in rows])
            ok = np.isfinite(rate)
            ax.loglog(n[ok], n[ok] / rate[ok], ls=ls, marker="o", ms=3, color="0.2", label=label)
        per = n[0] / rows[0]["toolkit_linear"]
        ax.loglog(n, per * n / n[0], color="0.8", lw=2, zorder=0, label="O(n)")
        ax.set_xlabel("Elements n")
        ax.set_ylabel("Time per step (s)")
        ax.legend(frameon=False, fontsize=6)
    save(fig, Path(path))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks")
    p.add_argument("--quick", action="store_true", help="smaller sizes and fewer steps")
    p.add_argument("--json", help="write the results here")
    p.add_argument("--plot", help="write a log-log plot of time per step against n here (PNG)")
    args = p.parse_args(argv)
    sizes = (100, 1000) if args.quick else (100, 1000, 10000)
    rows = []
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"{'n':>7} {'toolkit linear':>15} {'toolkit tanh':>13} {'Table-1 dense':>14} {'BDF+FD Jac':>11}"
          f"  {'vs dense':>9} {'vs BDF-FD':>9}   (DOF-steps/s)")
    for n in sizes:
        steps = max(20, 200000 // n)
        lin, non = toolkit(n, steps, resistance=False), toolkit(n, steps)
        dense = table1_dense(n, max(5, min(steps, 2000000 // n**2))) if n <= 2000 else float("nan")
        fd = scipy_fd(n, 0.05 if n <= 1000 else 0.01) if n <= 1000 else float("nan")
        rows.append({"n": n, "toolkit_linear": lin, "toolkit_nonlinear": non, "table1_dense": dense,
                     "bdf_fd": fd, "ratio_dense": lin / dense, "ratio_bdf_fd": non / fd})
        print(f"{n:7d} {lin:15.3g} {non:13.3g} {dense:14.3g} {fd:11.3g}  {lin / dense:9.1f} {non / fd:9.1f}")
    if args.plot:
        scaling_plot(rows, args.plot)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": platform.platform(), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
