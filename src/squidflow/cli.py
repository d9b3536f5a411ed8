"""The ``squidflow`` command line: a thin layer over the library.

Each command parses its arguments, loads and validates the config once, and
calls a job function in :mod:`squidflow.jobs`; errors in input become a
one-line message and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import PRESETS, ConfigError, load_config
from .transport import TransportError

COMMANDS = {
    "run": "the nominal simulation: metrics.json, trajectories, Figs 4 and 5",
    "flow": "breathing flow field: Fig 2, Fig 3, the breath-cycle animation and flow.json",
    "check": "numerical checks with pass rules: tolerance (MODEL.md §4) and grid-evaluator accuracy gates",
    "convergence": "convergence of the flow with Stokeslet density (MODEL.md §8): convergence.csv and plot",
}


def _add_config_args(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("--preset", default="paper", choices=PRESETS, help="model preset (default: paper)")
    p.add_argument("--config", metavar="FILE", help="TOML file overriding preset keys")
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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("run", help=COMMANDS["run"], description=COMMANDS["run"])
    _add_config_args(p, "results/run")
    p.add_argument("--no-figures", action="store_true", help="skip Figs 4 and 5")
    p = sub.add_parser("flow", help=COMMANDS["flow"], description=COMMANDS["flow"])
    _add_config_args(p, "results/flow")
    p = sub.add_parser("check", help=COMMANDS["check"], description=COMMANDS["check"])
    p.add_argument("which", choices=("tolerance", "evaluator", "all"),
                   help="tolerance: the 100x check; evaluator: the three grid gates; all: both")
    _add_config_args(p, "results/check")
    p.add_argument("--n-points", type=int, default=10_000, help="random points for the velocity gate")
    p.add_argument("--n-sets", type=int, default=32, help="random parameter sets for the metric gate")
    p = sub.add_parser("convergence", help=COMMANDS["convergence"], description=COMMANDS["convergence"])
    _add_config_args(p, "results/convergence")
    p.add_argument("--rho", metavar="LIST", default=None,
                   help="comma-separated densities (default 5,10,20,30; 40 and 60 are opt-in)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        cfg = load_config(args.preset, args.config, args.overrides)
        out = Path(args.out)
        if args.command == "run":
            from .jobs.run import run_job

            run_job(cfg, out, figures=not args.no_figures)
        elif args.command == "flow":
            from .jobs.flow import flow_job

            flow_job(cfg, out)
        elif args.command == "check":
            from .jobs.check import check_job

            ok = check_job(cfg, out, args.which, n_points=args.n_points, n_sets=args.n_sets)
            return 0 if ok else 1
        elif args.command == "convergence":
            from .jobs.convergence import convergence_job, parse_rhos

            convergence_job(cfg, out, rhos=parse_rhos(args.rho))
    except (ConfigError, ValueError, TransportError) as exc:
        print(f"squidflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
