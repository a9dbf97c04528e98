"""The `beltlab` command line.  Bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

from experiments.errors import BeltlabError, ConfigError

DEFAULT_OUT = Path("beltlab-out")
DESCRIPTION = ("Longitudinal dynamics of belt conveyors: viscoelastic belt laws from energies, "
               "pluggable integrators, xarray outputs.")


def _number(kind):
    """Parse a number of ``kind``; its range is for the config validation to judge."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {kind.__name__}") from None
        return value
    return parse


def _settings(items: list[str] | None) -> dict:
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        try:
            if not sep or not key:
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            raise ConfigError("command line", "--set", item, "must be KEY=NUMBER, e.g. beta=0.3") from None
    return out


def _fresh(paths, force: bool) -> None:
    """Never overwrite silently: an existing output needs --force."""
    for p in paths:
        if Path(p).exists() and not force:
            raise ConfigError("command line", "--out", str(p), "exists; pass --force to overwrite")


def _out_dir(path: str) -> Path:
    """An --out folder: never empty (an empty --out would silently mean the current folder)."""
    if not str(path).strip():
        raise ConfigError("command line", "--out", path, "must be a folder name, not empty")
    return Path(path)


def _out_file(path: str | None, force: bool, default: Path) -> Path:
    if path is not None and not path.strip():
        raise ConfigError("command line", "--out", path, "must be a file name ending in .nc, not empty")
    out = Path(path) if path else default
    if out.suffix != ".nc":
        raise ConfigError("command line", "--out", str(out), "must be a file name ending in .nc")
    _fresh([out], force)
    return out


def cmd_run(args) -> int:
    from experiments import output, run, summary

    settings = _settings(args.set)
    overrides = {**_overrides(args), "law": args.law, "integrator": args.integrator, "set": settings}
    cfg = _load(args.config, overrides, settings)
    if args.case is not None:
        from experiments.settings import load_case

        cfg = load_case(cfg, f"{args.case} {'stop' if cfg.drive['mode'] == 'coast' else 'start'}")
    out = _out_file(args.out, args.force, DEFAULT_OUT / f"{cfg.conveyor['name'].lower()}.nc")
    ckpt = out.with_name(out.name + ".ckpt") if args.checkpoint_every or args.resume else None
    if args.resume and not ckpt.exists():
        raise ConfigError("command line", "--resume", str(ckpt), "no checkpoint there to resume from")
    if args.resume and out.exists():
        raise ConfigError("command line", "--out", str(out), "exists: the run it would resume has finished")
    if args.stream and (ckpt is not None or args.keep_partial):
        raise ConfigError("command line", "--stream", "", "not with --checkpoint-every, --resume or "
                          "--keep-partial: a streamed run keeps nothing but the finished file")
    big = run.field_bytes(cfg) > run.STREAM_ABOVE
    est = run.check_resources(cfg, streamed=big and ckpt is None and not args.keep_partial)
    if est["seconds"] > 60:
        print(f"estimate: about {est['seconds']:.3g} s of compute ({est['steps']:.3g} steps of "
              f"{cfg.conveyor['elements']} elements at {run.DOF_STEPS_PER_S:.0e} DOF-steps/s; the Python "
              f"steps are about 10x slower), {est['memory'] / 2**30:.3g} GiB of memory", flush=True)
    if big and (ckpt is not None or args.keep_partial):
        warnings.warn(f"{run.field_bytes(cfg) / 2**30:.1f} GiB of node and element fields are held in "
                      "memory: a checkpointed or --keep-partial run does not stream", stacklevel=2)
        big = False
    if args.stream or big:
        print(f"streaming to {out} ({run.field_bytes(cfg) / 2**30:.1f} GiB of node and element fields)")
        ds = run.simulate(cfg, progress=None, stream_to=out)
    else:
        ds = run.simulate(cfg, progress=None, checkpoint=ckpt, checkpoint_every=args.checkpoint_every,
                          resume=args.resume, keep_partial=args.keep_partial)
        output.write_netcdf(ds, out)
    if ckpt is not None and ckpt.exists():
        ckpt.unlink()
    print(summary.format_summary(ds) if not ds.attrs.get("partial") else "partial run kept")
    ds.close()  # a streamed run's dataset is open on the file
    print(f"wrote {out}")
    return 0


def _load(path, overrides: dict, settings: dict | None = None):
    """config.load, with a bad --set or --output-interval blamed on the command line."""
    from experiments import config

    try:
        return config.load(path, overrides)
    except ConfigError as e:
        parts = e.key.split(".")
        if settings and len(parts) == 3 and parts[0] == "simulation" and parts[2] in settings:
            raise ConfigError("command line", "--set", f"{parts[2]}={settings[parts[2]]:g}",
                              f"{e.allowed} (integrator {parts[1]})") from None
        if e.key in ("simulation.output_interval", "--simulation.output-interval") \
                and overrides.get("simulation.output_interval") is not None:
            raise ConfigError("command line", "--output-interval", e.value, e.allowed) from None
        raise


def cmd_reproduce(args) -> int:
    from experiments import config, figures, output, run, summary

    start = time.perf_counter()
    outdir = _out_dir(args.out)
    _fresh([outdir / "dt1307.nc", outdir / "summary.csv"]
           + ([] if args.no_compare else [outdir / "compare" / "compare.nc"]), args.force)
    cfg = config.load(None)
    ds = run.simulate(cfg, progress=None)
    files = [output.write_netcdf(ds, outdir / "dt1307.nc"),
             output.write_text(outdir / "summary.csv", summary.csv(ds)),
             *figures.paper_figures(ds, outdir)]
    print(summary.format_summary(ds))
    print("  paper (Gao 2014): peak 467.85 kN, steady 378.61 kN")
    if not args.no_compare:
        from experiments import compare

        laws, ints = ("voigt", "maxwell", "nordell4"), ("wilson", "newmark", "bdf")
        print(f"comparing laws {', '.join(laws)} x integrators {', '.join(ints)} ...", flush=True)
        cmp = compare.compare(None, laws, ints)
        sub = outdir / "compare"
        files += [output.write_netcdf(cmp, sub / "compare.nc"),
                  output.write_text(sub / "summary.csv", compare.csv(cmp)),
                  output.write_text(sub / "summary.md", compare.markdown(cmp)),
                  *figures.comparison_figures(cmp, sub)]
        print(compare.markdown(cmp))
    for f in files:
        print(f"wrote {f}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


def cmd_crosscheck(args) -> int:
    from experiments import config, crosscheck, figures, output

    overrides = {"elements": args.elements, "t_end": args.t_end}
    cfg = config.load(args.config, overrides)
    outdir = _out_dir(args.out)
    _fresh([outdir / "crosscheck.nc"], args.force)
    cc = crosscheck.crosscheck(cfg)
    print(crosscheck.report(cc))
    for f in [output.write_netcdf(cc, outdir / "crosscheck.nc"), *figures.crosscheck_figures(cc, outdir)]:
        print(f"wrote {f}")
    return 0


def _choices(items: list[str] | None) -> dict:
    """--choice KEY=VALUE (VALUE in TOML: 1e8, "nordell", [[0, 0], [5, 3e4]])."""
    import tomllib

    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        try:
            if not sep or not key.strip():
                raise ValueError
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except (ValueError, tomllib.TOMLDecodeError):
            raise ConfigError("command line", "--choice", item,
                              "must be KEY=VALUE with a TOML value, e.g. belt.parameters.eta=1e5") from None
    return out


def cmd_validate(args) -> int:
    from experiments import output, validate, validate_figures

    outdir = _out_dir(args.out)
    choices = _choices(args.choice)
    if args.candidates:
        _fresh([outdir / "candidates.md"], args.force)
        df = validate.candidates(validate.CANDIDATES, progress=lambda label: print(f"done: {label}",
                                                                                   flush=True))
        text = validate.candidates_markdown(df)
        print(text)
        for f in (output.write_text(outdir / "candidates.md", text),
                  output.write_text(outdir / "candidates.csv", df.to_csv(index=False, float_format="%.6g"))):
            print(f"wrote {f}")
        return 0
    _fresh([outdir / "validation.md", outdir / "validation.nc"], args.force)
    df, runs = validate.validate(choices, quick=args.quick)
    text = validate.markdown(df)
    print(text)
    EA = validate.case("lodewijks1996", choices).belt["law_object"].values.get("EA", 4.2137e6)
    files = [output.write_text(outdir / "validation.md", text),
             output.write_text(outdir / "validation.csv", df.to_csv(index=False, float_format="%.6g")),
             output.write_netcdf(validate.to_dataset(df, choices), outdir / "validation.nc"),
             *validate_figures.write(df, runs, outdir, EA)]
    print("\n".join(f"wrote {f}" for f in files))
    return 0


def cmd_cases(args) -> int:
    from experiments import load_cases, output

    outdir = _out_dir(args.out)
    _fresh([outdir / "cases.nc"], args.force)
    ds = load_cases.cases(_load(args.config, _overrides(args)),
                          progress=lambda c: print(f"done: {c}", flush=True))
    text = load_cases.markdown(ds)
    print(text)
    for f in (output.write_netcdf(ds, outdir / "cases.nc"), output.write_text(outdir / "cases.md", text),
              output.write_text(outdir / "cases.csv", load_cases.frame(ds).to_csv(index=False))):
        print(f"wrote {f}")
    return 0


def cmd_compare(args) -> int:
    from experiments import compare, figures, output

    if args.cases:
        return cmd_cases(args)
    laws = compare.parse_list("--laws", args.laws, compare.KNOWN_LAWS, ("voigt", "maxwell", "nordell4"))
    ints = compare.parse_list("--integrators", args.integrators, compare.KNOWN_INTEGRATORS,
                              ("wilson", "newmark", "bdf"))
    from experiments.config import PROFILES
    profiles = compare.parse_list("--profiles", args.profiles, PROFILES, ()) or None
    overrides = _overrides(args)
    outdir = _out_dir(args.out)
    _fresh([outdir / "compare.nc"], args.force)
    _load(args.config, overrides)  # a bad flag is an error before the first run
    ds = compare.compare(args.config, laws, ints, profiles, overrides)
    files = [output.write_netcdf(ds, outdir / "compare.nc"),
             output.write_text(outdir / "summary.csv", compare.csv(ds)),
             output.write_text(outdir / "summary.md", compare.markdown(ds))]
    files += figures.comparison_figures(ds, outdir)
    print(compare.markdown(ds))
    print("\n".join(f"wrote {f}" for f in files))
    return 0


def cmd_figures(args) -> int:
    import xarray as xr

    from experiments import figures

    if not Path(args.file).is_file():
        raise ConfigError("command line", "FILE", args.file, "no such file")
    try:
        ds = xr.open_dataset(args.file)
    except (OSError, ValueError):
        raise ConfigError("command line", "FILE", args.file, "is not a netCDF file written by beltlab "
                          "(a run or compare .nc)") from None
    if "tension" not in ds:
        raise ConfigError("command line", "FILE", args.file, "has no tension variable: not a beltlab run "
                          "or compare file")
    outdir = _out_dir(args.out)
    _fresh([outdir / "space_time_tension.png"], args.force)
    if "law" in ds.dims:
        files = figures.comparison_figures(ds, outdir)
    else:
        files = figures.paper_figures(ds, outdir) + figures.save_both(figures.space_time(ds),
                                                                      outdir / "space_time_tension")
    print("\n".join(f"wrote {f}" for f in files))
    return 0


def cmd_sweep(args) -> int:
    from experiments import output, sweep

    spec = sweep.load(args.sweep)
    outdir = _out_dir(args.out)
    ds = sweep.execute(spec, outdir, args.scheduler, args.workers)
    target = output.write_netcdf(ds, outdir / "sweep.nc")
    print(f"{len(spec['points'])} runs combined")
    for name, value in sweep.sensitivity(ds, spec["names"]).items():
        print(f"  d ln(peak) / d ln({name}) = {value:+.4f}")
    if "sobol_S1" in ds:
        for k, name in enumerate(ds.parameter.values):
            print(f"  Sobol indices of {name}: first order {float(ds.sobol_S1[k]):.3f} ± "
                  f"{float(ds.sobol_S1_conf[k]):.3f}, total {float(ds.sobol_ST[k]):.3f} ± "
                  f"{float(ds.sobol_ST_conf[k]):.3f} (95 %)")
    else:
        for name, value in sweep.sobol_first_order(ds, spec["names"]).items():
            print(f"  first-order Sobol index of {name} (binned estimate): {value:.3f}")
    print(f"wrote {target}")
    return 0


def cmd_optimize_start(args) -> int:
    from experiments import optimize, output

    _fresh([_out_dir(args.out) / "optimize.csv"], args.force)
    r = optimize.optimize(args.config, args.start_time, _overrides(args), args.points)
    print(optimize.report(r))
    print(f"wrote {output.write_text(Path(args.out) / 'optimize.csv', optimize.csv(r))}")
    return 0


def cmd_fit(args) -> int:
    from experiments import figures, fit, output

    outdir = _out_dir(args.out)
    _fresh([outdir / f"fit_{args.law}.nc", outdir / f"fit_{args.law}.png"], args.force)
    r = fit.fit(args.law, args.data)
    print(fit.report(r))
    print("for a config:\n" + fit.toml(r), end="")
    files = [output.write_netcdf(fit.dataset(r), outdir / f"fit_{args.law}.nc"),
             *figures.save_both(fit.figure(r), outdir / f"fit_{args.law}")]
    print("\n".join(f"wrote {f}" for f in files))
    return 0


def _derived(progress: bool | None = None) -> dict:
    """build.outputs(), law by law with a progress bar (a terminal only)."""
    from tqdm import tqdm

    from derive import build

    files = {}
    for law in tqdm(list(build.LAWS.values()), unit="law", desc="derive", leave=False, disable=progress):
        files[build.GENERATED / f"{build.module_name(law)}.py"] = build.generate(law)
    files[build.DOCS] = build.equations_markdown()
    return files


def cmd_derive(args) -> int:
    from derive import build
    from derive._io import write_text

    files = _derived(None)
    if args.check:
        stale = build.stale(files)
        for path in stale:
            print(f"stale: {path}", file=sys.stderr)
        if stale:
            print("beltlab: generated code is stale; run `beltlab derive`", file=sys.stderr)
            return 1
        print("generated code is up to date")
        return 0
    changed = build.stale(files)  # as build.write(), from the files made above
    for path in changed:
        if path in files:
            write_text(path, files[path])
        else:
            path.unlink()
    print("\n".join(f"wrote {p}" for p in changed) or "generated code is up to date")
    return 0


def cmd_equations(args) -> int:
    from derive.docs import describe
    from derive.laws import LAWS

    if args.law not in LAWS:
        raise ConfigError("command line", "LAW", args.law, "must be one of " + ", ".join(LAWS))
    print(describe(LAWS[args.law], latex=args.latex), end="")
    return 0


def cmd_resistance(args) -> int:
    from experiments import output, resistance

    spec = resistance.load(args.config)
    laws = resistance.parse_laws(args.laws, spec)
    outdir = Path(args.out)
    _fresh([outdir / "resistance.nc", outdir / "resistance.csv"], args.force)
    ds = resistance.compute(spec, laws)
    files = [output.write_netcdf(ds, outdir / "resistance.nc"),
             output.write_text(outdir / "resistance.csv", resistance.csv(ds)),
             *resistance.figures(ds, outdir)]
    print(resistance.report(ds))
    print("\n".join(f"wrote {f}" for f in files))
    return 0


def _conveyor_args(p: argparse.ArgumentParser) -> None:
    """CONFIG and the overrides every conveyor command takes."""
    p.add_argument("config", nargs="?", help="TOML config (default: the embedded DT1307)")
    p.add_argument("--dt", type=_number(float), help="time step, s")
    p.add_argument("--t-end", type=_number(float), help="end time, s")
    p.add_argument("--elements", type=_number(int), help="number of loop elements (even)")
    p.add_argument("--output-interval", type=_number(float), metavar="S",
                   help="time between saved samples, s (overrides [simulation] output_interval)")


def _overrides(args) -> dict:
    return {"dt": args.dt, "t_end": args.t_end, "elements": args.elements,
            "simulation.output_interval": args.output_interval}


class _Help(argparse.HelpFormatter):
    """Every option's default in its help, unless it has none or says it already."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in text \
                and (action.option_strings or action.nargs in ("?", "*")):
            text += " (default: %(default)s)"
        return text


def parser() -> argparse.ArgumentParser:
    from derive.laws import LAWS
    from experiments import __version__

    p = argparse.ArgumentParser(prog="beltlab", description=DESCRIPTION, formatter_class=_Help)
    p.add_argument("--version", action="version", version=f"beltlab {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run one config and write a netCDF dataset")
    _conveyor_args(r)
    r.add_argument("--law", help="belt law, overrides [belt] law")
    r.add_argument("--integrator", help="overrides [simulation] integrator")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="an integrator option, e.g. --set beta=0.3 (repeatable)")
    r.add_argument("--out", help="output file (.nc); default beltlab-out/<conveyor>.nc")
    r.add_argument("--force", action="store_true", help="overwrite an existing output file")
    r.add_argument("--checkpoint-every", type=_number(float), metavar="S",
                   help="write OUT.ckpt every S seconds of simulated time (fixed-step integrators)")
    r.add_argument("--resume", action="store_true", help="continue from OUT.ckpt")
    r.add_argument("--keep-partial", action="store_true",
                   help="on a failed run, keep the samples before the failure (marked partial)")
    r.add_argument("--case", choices=("loaded", "empty"),
                   help="the load case: the config's bulk load, or none on the carry strand")
    r.add_argument("--stream", action="store_true",
                   help="write the node and element fields to OUT while running, so that memory holds "
                        "one sample of them (automatic above 1 GiB of them)")
    r.set_defaults(func=cmd_run)

    rp = sub.add_parser("reproduce", help="run the DT1307 default and write the paper's Figs. 4-7")
    rp.add_argument("--out", default=str(DEFAULT_OUT / "reproduce"), help="output folder")
    rp.add_argument("--no-compare", action="store_true",
                    help="skip the default law x integrator comparison (about a minute)")
    rp.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    rp.set_defaults(func=cmd_reproduce)

    c = sub.add_parser("crosscheck", help="every integrator on one problem: orders, agreement, energy")
    c.add_argument("config", nargs="?", help="TOML config (default: the embedded DT1307, coarsened)")
    c.add_argument("--elements", type=_number(int), default=80, help="loop elements")
    c.add_argument("--t-end", type=_number(float), default=20.0, help="end time, s")
    c.add_argument("--out", default=str(DEFAULT_OUT / "crosscheck"), help="output folder")
    c.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    c.set_defaults(func=cmd_crosscheck)

    v = sub.add_parser("validate", help="published cases (Lodewijks 1996, Harrison 1985) against beltlab")
    v.add_argument("--out", default=str(DEFAULT_OUT / "validation"),
                   help="output folder (default: %(default)s)")
    v.add_argument("--quick", action="store_true", help="the Lodewijks reference start only")
    v.add_argument("--candidates", action="store_true",
                   help="tabulate what each candidate modelling choice does to the Lodewijks deviations")
    v.add_argument("--choice", action="append", metavar="KEY=VALUE",
                   help="a modelling choice applied to every case, e.g. takeup.inertia=1606 (repeatable)")
    v.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    v.set_defaults(func=cmd_validate)

    m = sub.add_parser("compare", help="law x integrator (x profile) matrix on one conveyor")
    _conveyor_args(m)
    m.add_argument("--laws", help="comma-separated laws (default voigt,maxwell,nordell4)")
    m.add_argument("--integrators", help="comma-separated integrators (default wilson,newmark,bdf)")
    m.add_argument("--profiles", help="comma-separated start profiles to sweep (default: the config's)")
    m.add_argument("--cases", action="store_true",
                   help="the four standard load cases instead (start and stop, loaded and empty): "
                        "cases.nc, cases.md, cases.csv")
    m.add_argument("--out", default=str(DEFAULT_OUT / "compare"), help="output folder")
    m.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    m.set_defaults(func=cmd_compare)

    f = sub.add_parser("figures", help="journal figures from a run or compare netCDF file")
    f.add_argument("file", metavar="FILE.nc")
    f.add_argument("--out", default=str(DEFAULT_OUT / "figures"), help="output folder")
    f.add_argument("--force", action="store_true", help="overwrite earlier figures")
    f.set_defaults(func=cmd_figures)

    sw = sub.add_parser("sweep", help="many runs on a Dask cluster (resumable), combined")
    sw.add_argument("sweep", metavar="SWEEP.toml")
    sw.add_argument("--scheduler", help="address of a running Dask scheduler (default: a LocalCluster)")
    sw.add_argument("--workers", type=_number(int), default=2, help="LocalCluster workers")
    sw.add_argument("--out", default=str(DEFAULT_OUT / "sweep"), help="output folder")
    sw.set_defaults(func=cmd_sweep)

    op = sub.add_parser("optimize-start", help="the start profile with the lowest peak tension")
    _conveyor_args(op)
    op.add_argument("--start-time", type=_number(float), required=True, help="longest start allowed, s")
    op.add_argument("--points", type=_number(int), default=4, help="start times tried per profile")
    op.add_argument("--out", default=str(DEFAULT_OUT / "optimize"), help="output folder")
    op.add_argument("--force", action="store_true", help="overwrite an earlier optimize.csv")
    op.set_defaults(func=cmd_optimize_start)

    ft = sub.add_parser("fit", help="fit a law to a relaxation curve or dynamic-mechanical data")
    ft.add_argument("law", metavar="LAW", help="one of: " + ", ".join(LAWS))
    ft.add_argument("data", metavar="DATA.csv",
                    help="comma-separated with a header: 't,G' a relaxation curve, t in s and G the "
                         "tension per unit strain T/eps in N; or 'f,E1,E2' dynamic-mechanical data, f in "
                         "Hz and the storage and loss moduli E1, E2 per unit strain in N")
    ft.add_argument("--out", default=str(DEFAULT_OUT / "fit"),
                    help="output folder for fit_LAW.nc (parameters, 1-sigma, covariance, data) and the "
                         "figure")
    ft.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    ft.set_defaults(func=cmd_fit)

    d = sub.add_parser("derive", help="regenerate derive/generated/ and docs/equations.md")
    d.add_argument("--check", action="store_true", help="exit 1 if generated code is stale")
    d.set_defaults(func=cmd_derive)

    e = sub.add_parser("equations", help="print a law's derived element equations")
    e.add_argument("law", metavar="LAW", help="one of: " + ", ".join(LAWS))
    e.add_argument("--latex", action="store_true", help="print LaTeX")
    e.set_defaults(func=cmd_equations)

    rs = sub.add_parser("resistance", help="indentation rolling resistance of the bottom cover per roll")
    rs.add_argument("config", nargs="?", metavar="COVERS.toml",
                    help="covers and conditions (default: the embedded experiments/configs/covers.toml)")
    rs.add_argument("--laws", help="comma-separated covers of the file (default zener,prony,burgers)")
    rs.add_argument("--out", default=str(DEFAULT_OUT / "resistance"), help="output folder")
    rs.add_argument("--force", action="store_true", help="overwrite earlier outputs")
    rs.set_defaults(func=cmd_resistance)
    for command in sub.choices.values():  # the defaults in every command's --help
        command.formatter_class = _Help
    return p


_warned: set[str] = set()


def _warn(message, category, filename, lineno, file=None, line=None):
    """Each cause once per command, however many runs raise it."""
    text = str(message)
    if text not in _warned:
        _warned.add(text)
        print(f"beltlab: warning: {text}", file=sys.stderr)


def _terminated(signum, frame):
    """SIGTERM unwinds like an interrupt, so that temporary files are removed."""
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    import signal

    from experiments import output

    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser().parse_args(argv)
    output.set_command_line(argv)
    warnings.showwarning = _warn
    _warned.clear()
    try:
        previous = signal.signal(signal.SIGTERM, _terminated)
    except ValueError:  # not the main thread
        previous = None
    try:
        return args.func(args)
    except BeltlabError as e:
        print(f"beltlab: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("beltlab: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
