"""The ``squidflow`` command line: a thin layer over the library.

Each command parses its arguments, loads and validates the config once, and
calls a job function in :mod:`squidflow.jobs`; errors in input become a
one-line message and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import __version__
from .config import PRESETS, ConfigError, load_config
from .export import MissingDependency
from .transport import TransportError

COMMANDS = {
    "run": "the nominal simulation: metrics.json, trajectories, Figs 4 and 5",
    "flow": "breathing flow field: Fig 2, Fig 3, the breath-cycle animation and flow.json",
    "check": "numerical checks with pass rules: tolerance (MODEL.md §4), grid-evaluator accuracy gates, round-off across CPUs",
    "convergence": "convergence of the flow with Stokeslet density (MODEL.md §8): convergence.csv and plot",
    "sweep": "the Saltelli sweep for the sensitivity study (MODEL.md §6): chunked, resumable, results.parquet",
    "analyze": "Sobol' indices S1, S2, ST with intervals and the Fig 7 subsets of a sweep folder (MODEL.md §6)",
    "figures": "rebuild Figs 6, 7 and the supplementary study figures of a sweep folder from saved results",
    "sobol-convergence": "Sobol' indices at every power-of-two prefix N of a sweep: convergence.json and figure",
    "ablation": "every difference between the presets, one switch at a time: ablation.csv, bar figure (MODEL.md §10)",
    "reproduce": "everything: flow, nominal run, convergence, sweep, analysis and every figure, with an index page",
    "explore": "a live web app: sliders for U_B, omega, U_C, Y0, the flow and the bacteria, and a study view",
    "audit": "every claim of the paper in each variant: scorecard.json/.md with the time factor and error budgets "
             "(MODEL.md §13)",
    "export": "a run or flow folder's trajectories and flow fields as CF NetCDF or zarr, the flow as VTK for "
              "ParaView (docs/formats.md)",
    "depth": "the flow and the metrics against the cavity's depth (MODEL.md §14): depth.json/.csv/.png and Fig 3 "
             "at each depth",
    "bacteria3d": "tau_tot and tau_max of the bacteria in the 3D cavity against the 2D Stokes and Brinkman models "
                  "at each depth, and a Morris screening in the three (docs/3d.md): bacteria3d.json, index.md",
    "compare3d": "the 3D cavity between two plates against the 2D Stokes and depth-averaged (Brinkman) models at "
                 "each depth (MODEL.md §14-§15): compare3d.json/.csv, index.md, difference maps and profiles",
    "geometry": "a geometry file: check (validate it and print its parts, Stokeslets, fluid area and inflow), "
                "show (draw it) or from-svg (turn an SVG drawing into one; docs/geometry-svg.md)",
}

EXPORT_HELP = ("also write the results as FORMATS, a comma-separated list of netcdf, zarr, vtk "
               "(as squidflow export; docs/formats.md)")


def _add_config_args(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("--preset", default="paper", choices=PRESETS, help="model preset (default: paper)")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding preset keys")
    p.add_argument("--geometry", metavar="FILE", help="a geometry file (docs/geometry.md) instead of the preset's "
                   "cavity: the same as --set geometry.file=FILE")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override one config key, e.g. --set discretisation.rho=20 (repeatable)")
    p.add_argument("--out", metavar="DIR", default=default_out, help=f"output folder (default: {default_out})")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="squidflow",
        description="Flow and bacterial transport in the Hawaiian bobtail squid's mantle cavity.",
        epilog="commands:\n" + "\n".join(f"  {k:<12} {v}" for k, v in COMMANDS.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"squidflow {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("run", help=COMMANDS["run"], description=COMMANDS["run"])
    _add_config_args(p, "results/run")
    p.add_argument("--no-figures", action="store_true", help="skip Figs 4 and 5")
    p.add_argument("--export", metavar="FORMATS", help=EXPORT_HELP)
    p.add_argument("--dims", type=int, choices=(2, 3), default=2,
                   help="3: the bacteria in the 3D cavity at depth flow.depth (MODEL.md §15, docs/3d.md "
                        "\"Bacteria in 3D\"): metrics.json, trajectories3d.npz and its figure (default: 2)")
    p = sub.add_parser("flow", help=COMMANDS["flow"], description=COMMANDS["flow"])
    _add_config_args(p, "results/flow")
    p.add_argument("--export", metavar="FORMATS", help=EXPORT_HELP)
    p.add_argument("--dims", type=int, choices=(2, 3), default=2,
                   help="3: the 3D cavity between two plates at depth flow.depth (MODEL.md §15, docs/3d.md): "
                        "flow3d.json, its figures, flow3d.vtu and surface3d.vtu (default: 2)")
    p = sub.add_parser("depth", help=COMMANDS["depth"], description=COMMANDS["depth"] + " (docs/depth.md)")
    _add_config_args(p, "results/depth")
    p.add_argument("--depths", metavar="LIST", help="comma-separated depths in µm, inf for the 2D model "
                   "(default: 50,100,200,400,800,1600,inf)")
    p.add_argument("--heights", metavar="LIST", help="comma-separated heights z/h from the mid-plane for the "
                   "bacteria at a height, |z/h| < 0.5 (default: 0,0.25,0.4)")
    p.add_argument("--no-figures", action="store_true", help="skip Fig 3 at each depth and depth.png")
    p = sub.add_parser("compare3d", help=COMMANDS["compare3d"], description=COMMANDS["compare3d"] + " (docs/3d.md)")
    _add_config_args(p, "results/compare3d")
    p.add_argument("--depths", type=float, nargs="+", default=[100.0, 200.0, 400.0], metavar="H",
                   help="depths in µm (default: 100 200 400)")
    p.add_argument("--grid-spacing", type=float, default=20.0, help="the (x, y) comparison grid's spacing, µm (default 20)")
    p.add_argument("--margin", type=float, default=16.0,
                   help="compare only points at least this far from every wall, appendage, inlet and opening, µm "
                        "(default 16)")
    p.add_argument("--max-unknowns", type=int, default=30_000,
                   help="coarsen the 3D spacing (x 1.125 per step) until the cavity has fewer unknowns (default 30000)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p = sub.add_parser("bacteria3d", help=COMMANDS["bacteria3d"], description=COMMANDS["bacteria3d"] + " (docs/3d.md)")
    _add_config_args(p, "results/bacteria3d")
    p.add_argument("--depths", type=float, nargs="+", default=[100.0, 200.0, 400.0], metavar="H",
                   help="depths in µm (default: 100 200 400)")
    p.add_argument("--morris-depth", type=float, default=None, metavar="H",
                   help="also a Morris screening of the four parameters at this depth in the three models")
    p.add_argument("--morris-r", type=int, default=10, metavar="R", help="Morris trajectories (default 10)")
    p.add_argument("--max-unknowns", type=int, default=30_000,
                   help="coarsen the 3D spacing as compare3d does (default 30000)")
    p = sub.add_parser("check", help=COMMANDS["check"], description=COMMANDS["check"])
    p.add_argument("which", choices=("tolerance", "evaluator", "motile", "roundoff", "all"),
                   help="tolerance: the 100x check; evaluator: the three grid gates; motile: the gradient gate "
                        "and the step-halving check of the swimming bacteria (MODEL.md §11); roundoff: the "
                        "metrics with the flow changed in its last bits, as on another CPU, beside the "
                        "integration error (docs/reproducibility.md); all: every check")
    _add_config_args(p, "results/check")
    p.add_argument("--n-points", type=int, default=10_000, help="random points for the velocity gate")
    p.add_argument("--n-sets", type=int, default=32, help="random parameter sets for the metric gate and the round-off check")
    p = sub.add_parser("convergence", help=COMMANDS["convergence"], description=COMMANDS["convergence"])
    _add_config_args(p, "results/convergence")
    p.add_argument("--rho", metavar="LIST", default=None,
                   help="comma-separated densities (default 5,10,20,30; 40 and 60 are opt-in)")
    p = sub.add_parser("sweep", help=COMMANDS["sweep"], description=COMMANDS["sweep"] + ". To continue an "
                       "interrupted sweep, repeat its command with --resume.")
    _add_config_args(p, "results/sweep")
    p.add_argument("--model", default="squid", choices=("squid", "ishigami", "ishigami-slow"),
                   metavar="{squid,ishigami}",
                   help="squid (default) or SALib's Ishigami function, a check of the pipeline "
                        "(ishigami-slow: the same, 0.5 s per chunk, a test aid)")
    p.add_argument("--n-base", type=int, metavar="N",
                   help="Saltelli base samples, a power of 2: N (2D + 2) sets (default: study.n_base)")
    p.add_argument("--seed", type=int, metavar="S", help="non-zero Sobol' scrambling seed (default: study.seed)")
    p.add_argument("--executor", choices=("local", "dask"),
                   help="local: a process pool (default); dask: a LocalCluster, or --scheduler")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="dask: address of a running scheduler, tcp://HOST:PORT (dask scheduler / dask worker, "
                        "or dask_jobqueue.SLURMCluster's scheduler_address)")
    p.add_argument("--workers", type=int, metavar="K",
                   help="worker processes (default: the usable cores; local with 1: in-process)")
    p.add_argument("--chunk-size", type=int, metavar="C", help="parameter sets per chunk file "
                   "(default: study.chunk_size)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out, reusing every verified finished chunk")
    p.add_argument("--param", metavar="KEY=DIST:P1:P2", action="append", default=[], dest="params",
                   help="a study parameter: any real-valued config key with a SALib distribution (unif, norm, "
                        "truncnorm, lognorm, logunif, triang) and its parameters, options ,group=NAME ,mirror; "
                        "KEY=fixed drops one of the four (repeatable; docs/study.md)")
    p.add_argument("--method", choices=("sobol", "morris", "fast", "rbd-fast", "delta", "pawn"),
                   help="sensitivity method, SALib's own sampler (default: study.method = sobol)")
    p.add_argument("--dummy", action="store_true",
                   help="add a parameter the model ignores: its indices are the floor for 'significant'")
    p.add_argument("--allow-expensive", action="store_true",
                   help="run even if the measured cost of new flow solves is above study.max_cost_s")
    p.add_argument("--target-ci", type=float, metavar="W",
                   help="sobol: double N (reusing finished sets) until every S1 and ST interval half-width < W")
    p.add_argument("--n-max", type=int, metavar="N", help="--target-ci: largest N (default 8 x the start N)")
    from .study.analysis import POLICIES

    p = sub.add_parser("analyze", help=COMMANDS["analyze"], description=COMMANDS["analyze"])
    p.add_argument("directory", metavar="DIR", help="sweep folder: manifest.json, samples.npy, results.parquet")
    p.add_argument("--policy", default="refuse", choices=tuple(POLICIES),
                   help="missing or failed rows: " + "; ".join(f"{k}: {v}" for k, v in POLICIES.items()))
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override an analysis setting over DIR/config.toml, e.g. --set study.bootstrap_resamples=1000")
    p = sub.add_parser("figures", help=COMMANDS["figures"], description=COMMANDS["figures"])
    p.add_argument("directory", metavar="DIR", help="sweep folder (after squidflow analyze)")
    p = sub.add_parser("sobol-convergence", help=COMMANDS["sobol-convergence"],
                       description=COMMANDS["sobol-convergence"] + "; optionally K independent scrambles at one N")
    p.add_argument("directory", metavar="DIR", help="a finished Sobol' sweep folder")
    p.add_argument("--scrambles", type=int, metavar="K", default=0,
                   help="also run K sweeps with seeds study.seed + 1 .. + K at --scramble-n (in DIR/scrambles/)")
    p.add_argument("--scramble-n", type=int, metavar="N", default=256, help="N of each scramble (default 256)")
    p.add_argument("--workers", type=int, metavar="K", help="worker processes of the scramble sweeps")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override an analysis setting over DIR/config.toml")
    p = sub.add_parser("reproduce", help=COMMANDS["reproduce"], description=COMMANDS["reproduce"])
    _add_config_args(p, "results/reproduce")
    p.add_argument("--scale", default="quick", choices=("quick", "full"),
                   help="quick: study.quick_n_base base samples (default); full: study.n_base (81,920 sets)")
    p.add_argument("--executor", choices=("local", "dask"), help="sweep executor (default: local)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask: address of a running scheduler")
    p.add_argument("--workers", type=int, metavar="K", help="sweep worker processes")
    p = sub.add_parser("ablation", help=COMMANDS["ablation"], description=COMMANDS["ablation"] + ": the nominal "
                       "run of paper + each switch and of published-code − each switch, and the change from the base")
    p.add_argument("--out", metavar="DIR", default="results/ablation", help="output folder (default: results/ablation)")
    p.add_argument("--n-base", type=int, metavar="N",
                   help="also a Saltelli study of N (2D + 2) sets per variant with S1 and ST (N a power of 2)")
    p.add_argument("--evaluator", choices=("grid", "direct"),
                   help="velocity evaluator of every run (default: the presets' flow.evaluator)")
    p.add_argument("--workers", type=int, default=1, metavar="K",
                   help="worker processes of the studies (default 1: in-process, parallel over numba threads)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override a key on both presets, e.g. --set transport.n_bacteria=10 (keys of a switch "
                        "are refused; repeatable)")
    p = sub.add_parser("explore", help=COMMANDS["explore"], description=COMMANDS["explore"] + " (docs/explore.md)")
    p.add_argument("--preset", default="paper", choices=PRESETS, help="model preset (default: paper)")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding preset keys")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override one config key, e.g. --set transport.n_bacteria=20 (repeatable)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; others warn)")
    p.add_argument("--port", type=int, default=8050, help="port (default 8050)")
    p.add_argument("--results", metavar="DIR", help="a reproduce or sweep folder for the study view "
                   "(e.g. docs/results/paper); no file outside it is read")
    p = sub.add_parser("audit", help=COMMANDS["audit"], description=COMMANDS["audit"] + "; runs only what the "
                       "committed results (--results) do not have")
    p.add_argument("--out", metavar="DIR", default="results/audit", help="output folder (default: results/audit)")
    p.add_argument("--variants", nargs="+", metavar="NAME",
                   help="variants of squidflow/audit/variants.toml (default: the four of the paper's "
                   "reproduction; the depth variants run when named, docs/depth.md)")
    p.add_argument("--quick", action="store_true",
                   help="small sweeps (study.quick_n_base) and a 4-set error budget, a few minutes from a fresh clone")
    p.add_argument("--results", metavar="DIR", default="docs/results",
                   help="committed studies to reuse (default: docs/results; ignored if missing)")
    p.add_argument("--n-sets", type=int, metavar="K", help="random sets of the error budget (default 32; quick 4)")
    p.add_argument("--workers", type=int, metavar="K", help="sweep worker processes (default: the usable cores)")
    p = sub.add_parser("export", help=COMMANDS["export"], description=COMMANDS["export"])
    p.add_argument("directory", metavar="RUN_DIR", help="a folder squidflow run or squidflow flow wrote")
    p.add_argument("--format", default="netcdf", metavar="FORMATS",
                   help="netcdf (default), zarr or vtk, or a comma-separated list of them, e.g. netcdf,vtk")
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN_DIR)")
    p = sub.add_parser("geometry", help=COMMANDS["geometry"], description=COMMANDS["geometry"])
    geo = p.add_subparsers(dest="geometry_command", metavar="{check,show,from-svg}", required=True)
    for name, text in (("check", "validate FILE and print a summary: parts, Stokeslet counts, unknowns, fluid "
                                 "area, inflow flux per inlet; exit 2 with one line if it breaks a rule"),
                       ("show", "draw FILE: parts, Stokeslets by part, inward normals, slip and inflow arrows, "
                                "openings, the critical zone and the seeding at nominal.Y0")):
        q = geo.add_parser(name, help=text, description=text)
        q.add_argument("file", metavar="FILE", help="a geometry TOML file, or a packaged geometry's name")
        q.add_argument("--preset", default="paper", choices=PRESETS, help="the other settings' preset (default: paper)")
        q.add_argument("--config", metavar="CONFIG", help="TOML file overriding preset keys")
        q.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                       help="override one config key, e.g. --set discretisation.rho=10 (repeatable)")
        if name == "check":
            q.add_argument("--json", action="store_true", help="print the summary as JSON")
        else:
            q.add_argument("--out", metavar="PNG", default="geometry.png", help="image file (default: geometry.png)")
        q.set_defaults(geometry_handler=_geometry_command)
    _add_geometry_svg_parser(geo)
    return parser


def _geometry_command(args) -> int:
    """``geometry check`` and ``geometry show``."""
    from .jobs.geometry import geometry_config, geometry_summary, show_job, summary_text

    try:
        cfg = geometry_config(args.file, preset=args.preset, config_file=args.config, overrides=args.overrides)
        if args.geometry_command == "check":
            summary = geometry_summary(cfg)
            print(json.dumps(summary, indent=1) if args.json else summary_text(summary))
        else:
            print(show_job(cfg, args.out))
    except (ValueError, OSError) as exc:  # GeometryError and ConfigError are ValueErrors
        print(f"squidflow geometry {args.geometry_command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _add_geometry_svg_parser(subparsers) -> None:
    """``squidflow geometry from-svg``, on the ``geometry`` command's subparsers."""
    p = subparsers.add_parser(
        "from-svg", help="an SVG drawing as a geometry file (docs/geometry-svg.md)",
        description="Turn the named paths, circles, lines, polylines, polygons and rects of an SVG drawing "
                    "(wall*, inlet*, opening*, obstacle*, zone*, seed*; docs/geometry-svg.md) into a geometry "
                    "file, and check that it builds.")
    p.add_argument("file", metavar="FILE.svg", help="the drawing")
    p.add_argument("--scale", type=float, required=True, metavar="S", help="µm per SVG user unit")
    p.add_argument("--out", metavar="FILE.toml", help="the geometry file to write (default: FILE.toml beside FILE.svg)")
    p.add_argument("--flip-y", action=argparse.BooleanOptionalAction, default=True,
                   help="flip y (SVG's y axis points down) and shift the lowest y to 0 (default: flip)")
    p.add_argument("--snap", type=float, metavar="UM",
                   help="join end points closer than UM µm (default: 1e-6 of the drawing's size)")
    p.set_defaults(geometry_handler=_geometry_svg_command)


def _geometry_svg_command(args) -> int:
    from .jobs.geometry_svg import from_svg_job

    try:
        out, text = from_svg_job(args.file, scale=args.scale, out_path=args.out, flip_y=args.flip_y, snap=args.snap)
    except ValueError as exc:  # GeometryError and ConfigError are ValueErrors
        print(f"squidflow geometry from-svg: error: {exc}", file=sys.stderr)
        return 2
    print(out)
    print(text)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "geometry", None) and hasattr(args, "overrides"):
        path = Path(args.geometry).expanduser().resolve()
        if not path.is_file():
            print(f"squidflow {args.command}: error: --geometry: {args.geometry!r} is not a file; give a geometry "
                  f"TOML file (docs/geometry.md)", file=sys.stderr)
            return 2
        args.overrides = [f"geometry.file={json.dumps(str(path))}", *args.overrides]
    if args.command is None:
        parser.print_help()
        return 0
    if args.command in ("analyze", "figures", "sobol-convergence"):
        return _sweep_folder_command(args)
    if args.command == "ablation":
        return _ablation_command(args)
    if args.command == "explore":
        return _explore_command(args)
    if args.command == "audit":
        return _audit_command(args)
    if args.command == "export":
        return _export_command(args)
    if args.command == "geometry":
        return args.geometry_handler(args)
    try:
        cfg = load_config(args.preset, args.config, args.overrides)
        out = Path(args.out)
        formats = _export_formats(args)  # checked before the run, not after it
        if args.command == "run" and args.dims == 3:
            if formats:
                raise ValueError("--export: not with --dims 3")
            from .jobs.run3d import run3d_job

            run3d_job(cfg, out, figures=not args.no_figures)
        elif args.command == "run":
            from .jobs.run import run_job

            run_job(cfg, out, figures=not args.no_figures)
            _print_paths(_export(out, formats))
        elif args.command == "flow" and args.dims == 3:
            if formats:
                raise ValueError("--export: not with --dims 3 (the 3D flow writes its VTK files itself)")
            from .jobs.flow3d import flow3d_job

            _print_paths(flow3d_job(cfg, out)["files"].values())
        elif args.command == "flow":
            from .jobs.flow import flow_job

            flow_job(cfg, out)
            _print_paths(_export(out, formats))
        elif args.command == "depth":
            from .jobs.depth import depth_job, parse_depths, parse_heights

            depth_job(cfg, out, depths=parse_depths(args.depths), heights=parse_heights(args.heights),
                      figures=not args.no_figures)
        elif args.command == "compare3d":
            from .jobs.compare3d import compare3d_job

            compare3d_job(cfg, out, depths=args.depths, grid_spacing=args.grid_spacing, margin=args.margin,
                          max_unknowns=args.max_unknowns, figures=not args.no_figures)
            _print_paths([out / "index.md", out / "compare3d.json", out / "compare3d.csv"])
        elif args.command == "bacteria3d":
            from .jobs.bacteria3d import bacteria3d_job

            bacteria3d_job(cfg, out, depths=args.depths, morris_depth=args.morris_depth, morris_r=args.morris_r,
                           max_unknowns=args.max_unknowns)
            _print_paths([out / "index.md", out / "bacteria3d.json"])
        elif args.command == "check":
            from .jobs.check import check_job

            ok = check_job(cfg, out, args.which, n_points=args.n_points, n_sets=args.n_sets)
            return 0 if ok else 1
        elif args.command == "convergence":
            from .jobs.convergence import convergence_job, parse_rhos

            convergence_job(cfg, out, rhos=parse_rhos(args.rho))
        elif args.command == "sweep":
            from .study.spec import StudySpec
            from .study.sweep import sweep_job

            try:
                sweep_job(cfg, StudySpec.from_args(args, cfg), out, model=args.model)
            except ConnectionError as exc:
                print(f"squidflow sweep: error: {exc}", file=sys.stderr)
                return 2
            except KeyboardInterrupt:
                print("squidflow sweep: interrupted; finished chunks are kept, continue with --resume",
                      file=sys.stderr)
                return 130
        elif args.command == "reproduce":
            from .jobs.reproduce import reproduce_job

            reproduce_job(cfg, out, scale=args.scale, executor=args.executor, workers=args.workers,
                          scheduler=args.scheduler)
    except ConnectionError as exc:
        print(f"squidflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (ConfigError, ValueError, TransportError, MissingDependency) as exc:
        print(f"squidflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _export_formats(args) -> tuple[str, ...]:
    """The formats of ``--export`` (none without it), their packages checked to be installed."""
    if getattr(args, "export", None) is None:
        return ()
    from .export import parse_formats, require

    formats = parse_formats(args.export, argument="--export")
    require(formats)
    return formats


def _export(run_dir: Path, formats, out_dir: Path | None = None) -> list[Path]:
    """``squidflow export``: the paths written (none without formats)."""
    if not formats:
        return []
    from .jobs.export import export_job

    return [p for paths in export_job(run_dir, formats, out_dir=out_dir).values() for p in paths]


def _print_paths(paths) -> None:
    for path in paths:
        print(path)


def _export_command(args) -> int:
    from .export import parse_formats

    try:
        formats = parse_formats(args.format, argument="--format")
        _print_paths(_export(Path(args.directory), formats, None if args.out is None else Path(args.out)))
    except (ValueError, TransportError, MissingDependency) as exc:  # ConfigError is a ValueError
        print(f"squidflow export: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _explore_command(args) -> int:
    if not 0 <= args.port <= 65535:
        print(f"squidflow explore: error: --port: got {args.port}; allowed: 0 to 65535", file=sys.stderr)
        return 2
    try:
        cfg = load_config(args.preset, args.config, args.overrides)
        if args.results is not None and not Path(args.results).is_dir():
            raise ValueError(f"--results: {args.results!r} is not a folder; give a reproduce or sweep output folder")
        try:
            from .explore.app import serve
        except ImportError as exc:
            print(f"squidflow explore: error: {exc}; install the extra: pip install 'squidflow[explore]'",
                  file=sys.stderr)
            return 2
        return serve(cfg, host=args.host, port=args.port, results=args.results)
    except OSError as exc:
        print(f"squidflow explore: error: cannot serve on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    except (ValueError, TransportError) as exc:  # ConfigError is a ValueError
        print(f"squidflow explore: error: {exc}", file=sys.stderr)
        return 2


def _run_job(command: str, job) -> int:
    """Call ``job()``: 0, or a one-line message and 2 on an error in the input."""
    try:
        job()
    except (ValueError, TransportError) as exc:  # ConfigError is a ValueError
        print(f"squidflow {command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _ablation_command(args) -> int:
    from .config import parse_override
    from .jobs.ablation import ablation_job

    return _run_job("ablation", lambda: ablation_job(
        Path(args.out), n_base=args.n_base, evaluator=args.evaluator, workers=args.workers,
        base_overrides=dict(parse_override(s) for s in args.overrides)))


def _audit_command(args) -> int:
    from .jobs.audit import audit_job

    return _run_job("audit", lambda: audit_job(
        Path(args.out), variants=args.variants, quick=args.quick, results=args.results, n_sets=args.n_sets,
        workers=args.workers, command="squidflow audit " + " ".join(sys.argv[2:] if len(sys.argv) > 2 else [])))


def _sweep_folder_command(args) -> int:
    """``analyze`` and ``figures``: commands on an existing sweep folder."""
    try:
        if args.command == "analyze":
            from .study.analysis import analysis_config, analyze_job, summary_text

            summary = analyze_job(args.directory, policy=args.policy,
                                  config=analysis_config(args.directory, args.overrides))
            print(summary_text(summary), file=sys.stderr)
        elif args.command == "sobol-convergence":
            from .figures.methods import render_method_figures
            from .jobs.study_design import sobol_convergence_job

            print(sobol_convergence_job(args.directory, overrides=args.overrides, scrambles=args.scrambles,
                                        scramble_n=args.scramble_n, workers=args.workers), file=sys.stderr)
            for path in render_method_figures(args.directory):
                print(path)
        else:
            from .figures.methods import render_method_figures
            from .jobs.study_design import default_table_sweep

            if default_table_sweep(args.directory):
                from .figures.study import render_study_figures

                for path in render_study_figures(args.directory):
                    print(path)
            for path in render_method_figures(args.directory):
                print(path)
    except (ValueError, FileNotFoundError) as exc:  # ConfigError is a ValueError
        print(f"squidflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
