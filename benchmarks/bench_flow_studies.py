"""Per-flow solve and per-set evaluation of a study's one-off flows, side by side with today's methods.

    python benchmarks/bench_flow_studies.py [--rho 30] [--flows 8] [--param geometry.pair_axis_angle=0.75:0.9]
        [--param flow.depth=150:400] [--part solve|evaluation|both|boxes] [--sets-per-flow 4] [--local L,m,p,T ...]
    python benchmarks/bench_flow_studies.py --part subset --study DIR [--subset 32]
    python benchmarks/bench_flow_studies.py --part projection [--study docs/results/sobol-six]
    python benchmarks/bench_flow_studies.py --part solve-parts [--rho 30]

**Solve** (``--part solve``):

Draws ``--flows`` parameter values (uniform in each range, seeded), orders them as the study driver
does (``squidflow.study.flows.solve_order``) and solves every flow twice, side by side in one run:
``lu`` (assemble + LU + two back-solves) and ``gmres`` (the first flow by LU, then each by GMRES
preconditioned with the LU before it, ``study.flow_solver = "gmres"``).  Prints the time per flow of
each, their ratio, the GMRES iterations and the largest relative difference of the two basis fields
at the start line (the solutions agree to the solver's tolerance).

**Evaluation** (``--part evaluation``): on one one-off flow (the pair axis angle turned by 0.05 rad,
the paper preset at ``--rho``), ``--sets-per-flow`` sets of the committed paper study table, one
after the other on one thread (what a study worker runs), by the exact ``direct`` sum and by the
``local`` evaluator in each ``--local`` variant (default: one level; six levels; seven levels of 16 µm
leaves; fresh: its first set builds the boxes it needs), against the batch on the base
flow's cached ``grid``: CPU seconds per set, the boxes built, and the largest difference of τ_tot
and τ_max from the direct sum's.  Timings are CPU times of this process (``time.process_time``);
state the machine and its load beside them.

**Subset** (``--part subset --study DIR``): a finished sweep with flow-changing settings run with
``study.oneoff_evaluator = "local"``: ``--subset`` random rows of its ``results.parquet`` again with
the exact ``direct`` sum (the flows come from the cache, or are solved), and the differences of
τ_tot and τ_max, against the tolerance effect of the nominal set (rtol and atol 10× tighter) on the
first of those flows.

**Projection** (``--part projection``): the committed six-parameter study (``--study``, default
``docs/results/sobol-six``): its own samples and config, planned as the sweep plans them
(``squidflow.study.flows.plan_flows``), and the sweep's own cost estimate
(``squidflow.study.flows.estimate_cost`` and ``wall_estimate``: it measures a factorisation or GMRES
solve and two nominal sets on this machine, each method in an empty flow cache) for three methods
side by side: the LU per new matrix with the exact ``direct`` sum (what a study over flow settings
used before), GMRES on a nearby LU with the ``local`` evaluator on one level (what the committed run
used), and the same with six levels; beside them the wall time the committed run measured (its
manifest's ``runs``).

**Solve parts** (``--part solve-parts``): one GMRES solve of a one-off flow's breathing field (the
pair axis turned by 0.08 rad), preconditioned with the base flow's LU, in its parts: the assembly of
the matrix, one product with it, one pair of the LU's triangular solves; and the same solve with the
LU's factors in float32 (half the bytes to read): iterations, convergence and error against a dense
solve.

**Boxes** (``--part boxes``): the local evaluator's box side L, near boxes m, order p and levels T
(``--local`` variants, or a default scan), on the nominal paper flow: one set on a fresh evaluator, three more, the same three again (all boxes
built), and the largest error at random cavity points (≥ 2 µm from every Stokeslet) against the
direct sum, relative to the largest speed of each field.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rho", type=float, default=30.0)
    ap.add_argument("--flows", type=int, default=8)
    ap.add_argument("--param", action="append", default=None, metavar="KEY=LO:HI")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--part", choices=("solve", "evaluation", "both", "boxes", "subset", "projection", "solve-parts"),
                    default="both")
    ap.add_argument("--sets-per-flow", type=int, default=4)
    ap.add_argument("--study", type=str, default=None, help="a finished sweep folder (--part subset)")
    ap.add_argument("--subset", type=int, default=32)
    ap.add_argument("--local", action="append", default=None, metavar="L,m,p,T",
                    help="a local evaluator variant (box side µm, near boxes, order, levels); repeatable")
    args = ap.parse_args(argv)
    if args.part == "subset":
        if not args.study:
            ap.error("--part subset needs --study DIR")
        subset(args.study, args.subset, args.seed)
        return 0
    if args.part == "solve-parts":
        solve_parts(args.rho)
        return 0
    if args.part == "projection":
        projection(args.study or os.path.join(os.path.dirname(__file__), "..", "docs", "results", "sobol-six"))
        return 0
    if args.part == "boxes":
        boxes(args.rho, args.local or ["12,2,10,7", "16,2,10,7", "24,2,10,7", "32,2,10,1", "32,2,10,6",
                                       "32,1,16,6", "64,1,16,5"])
        return 0
    if args.part in ("evaluation", "both"):
        evaluation(args.rho, args.sets_per_flow, args.local or ["32,2,10,1", "32,2,10,6", "16,2,10,7"])
    if args.part == "evaluation":
        return 0
    params = args.param or ["geometry.pair_axis_angle=0.75:0.9", "flow.depth=150:400"]

    from squidflow.config import load_config
    from squidflow.flow.basis import build_flow
    from squidflow.study import flows as F
    from squidflow.study.models import SquidModel
    from squidflow.study.parameters import parse_param

    spec = [(p.split("=")[0], *map(float, p.split("=")[1].split(":"))) for p in params]
    rng = np.random.default_rng(args.seed)
    base = {"discretisation.rho": args.rho, "flow.evaluator": "direct"}
    table = [parse_param(f"{k}=unif:{lo}:{hi}") for k, lo, hi in spec]
    cfg = load_config("paper", overrides={**base, "study.parameters": table})
    vals = np.column_stack([rng.uniform(lo, hi, args.flows) for _, lo, hi in spec])
    X = np.c_[np.tile([125.0, 3.0, 600.0, 180.0], (args.flows, 1)), vals]
    plan = F.plan_flows(cfg, SquidModel(cfg).table, X)
    order = [g for mk in F.solve_order(plan) for g in plan.matrices[mk]]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; rho = {args.rho:g}; "
          f"{len(order)} flows of {', '.join(k for k, *_ in spec)}")

    rows = {}
    for solver in ("lu", "gmres"):
        os.environ["SQUIDFLOW_CACHE_DIR"] = tempfile.mkdtemp(prefix=f"bench-flow-studies-{solver}-")  # cold
        c0 = cfg.with_overrides({"study.flow_solver": solver})
        F._FAC.clear()
        for gk in order:
            c = c0.with_overrides(plan.flows[gk][0])
            tm: dict = {}
            t0 = time.perf_counter()
            flow = F.oneoff_flow(c, timings=tm)
            dt = time.perf_counter() - t0
            pts = flow.geometry.start_points(40, 150.0)
            rows.setdefault(gk, {})[solver] = (dt, tm.get("near_iterations", 0), flow.basis_velocity(pts))
        F._FAC.clear()
    print(f"{'flow':>4} {'lu s':>8} {'gmres s':>8} {'ratio':>6} {'its':>4} {'max rel diff':>12}")
    tot = {"lu": 0.0, "gmres": 0.0}
    for i, gk in enumerate(order):
        (tl, _, ul), (tg, it, ug) = rows[gk]["lu"], rows[gk]["gmres"]
        diff = max(np.abs(a - b).max() / np.abs(a).max() for a, b in zip(ul, ug))
        tot["lu"] += tl
        tot["gmres"] += tg
        print(f"{i:>4} {tl:>8.2f} {tg:>8.2f} {tg / tl:>6.2f} {it:>4} {diff:>12.1e}")
    rest = order[1:]
    lu_rest = sum(rows[g]["lu"][0] for g in rest) / max(len(rest), 1)
    gm_rest = sum(rows[g]["gmres"][0] for g in rest) / max(len(rest), 1)
    print(f"after the first flow: {lu_rest:.2f} s per flow by LU, {gm_rest:.2f} s by GMRES "
          f"({gm_rest / lu_rest:.2f}x); totals {tot['lu']:.1f} s and {tot['gmres']:.1f} s")
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB")
    return 0


def solve_parts(rho: float) -> None:
    """Where a GMRES solve of a one-off flow's new matrix goes, and a float32 LU as its preconditioner."""
    import scipy.linalg as sla
    from scipy.sparse.linalg import LinearOperator, gmres

    from squidflow.config import load_config
    from squidflow.flow import boundary
    from squidflow.flow.basis import build_flow, flow_kernel
    from squidflow.geometry import build_geometry
    from squidflow.mrs.system import system_matrix
    from squidflow.study.flows import NEAR_MAX_ITER, NEAR_RTOL

    base = load_config("paper", overrides={"discretisation.rho": rho})
    fac = build_flow(base).factorisation
    cfg = base.with_overrides({"geometry.pair_axis_angle": base["geometry.pair_axis_angle"] + 0.08})
    geom = build_geometry(cfg)
    blob, alpha, free = flow_kernel(cfg)
    system_matrix(geom.points, geom.eps, blob, free, alpha)  # compiled and paged in once
    t0 = time.perf_counter()
    mat = system_matrix(geom.points, geom.eps, blob, free, alpha)
    t_asm = time.perf_counter() - t0
    size = mat.shape[0]
    n = len(geom.points)
    b = np.zeros(size)
    b[:2 * n] = np.asarray(boundary.inlet_boundary(geom, alpha)).reshape(-1)
    ref = np.linalg.solve(mat, b)

    def best(fn, k=5):
        fn()
        return min((lambda t: (fn(), time.perf_counter() - t)[1])(time.perf_counter()) for _ in range(k))

    lu64 = (fac.lu, fac.piv)
    lu32 = (np.asfortranarray(fac.lu.astype(np.float32)), fac.piv)
    print(f"\none GMRES solve of a one-off flow's breathing field (rho = {rho:g}, {size} unknowns, "
          f"{mat.nbytes / 1e6:.0f} MB matrix; load average {os.getloadavg()[0]:.1f}):")
    print(f"  assembly {t_asm:.3f} s; one product with the matrix {best(lambda: mat @ b) * 1e3:.1f} ms")
    for name, lu in (("float64", lu64), ("float32", lu32)):
        dt = lu[0].dtype
        t_lu = best(lambda: sla.lu_solve(lu, b.astype(dt), check_finite=False))
        M = LinearOperator((size, size), dtype=float,
                           matvec=lambda r: sla.lu_solve(lu, r.astype(dt), check_finite=False).astype(float))
        op = LinearOperator((size, size), matvec=lambda v: mat @ v, dtype=float)
        count = [0]

        def tick(_):
            count[0] += 1

        t0 = time.perf_counter()
        x, info = gmres(op, b, x0=M.matvec(b), M=M, rtol=NEAR_RTOL, atol=0.0, restart=NEAR_MAX_ITER, maxiter=2,
                        callback=tick, callback_type="pr_norm")
        t_g = time.perf_counter() - t0
        err = np.abs(x - ref).max() / np.abs(ref).max()
        print(f"  LU in {name}: triangular solves {t_lu * 1e3:.1f} ms; GMRES {count[0]} iterations, "
              f"{'converged' if info == 0 else f'not converged (info {info})'}, {t_g:.2f} s, "
              f"error against a dense solve {err:.1e}")


def projection(study: str) -> None:
    """The sweep's cost estimate of a committed study for today's and earlier methods, and its measured time."""
    import json

    from squidflow.config import load_config
    from squidflow.study import flows as F
    from squidflow.study.models import SquidModel

    folder = os.path.abspath(study)
    with open(os.path.join(folder, "manifest.json")) as fh:
        manifest = json.load(fh)
    cfg0 = load_config(load_config_preset(folder), os.path.join(folder, "config.toml"))
    samples = np.load(os.path.join(folder, "samples.npy"))
    workers = manifest["runs"][-1]["workers"]
    chunks = manifest["n_chunks"]
    methods = [("LU per matrix, direct sum", {"study.flow_solver": "lu", "study.oneoff_evaluator": "direct"}),
               ("GMRES on a nearby LU, local, 1 level", {"study.flow_solver": "gmres", "study.oneoff_evaluator": "local",
                                                         "flow.local_levels": 1}),
               ("GMRES on a nearby LU, local, 6 levels", {"study.flow_solver": "gmres", "study.oneoff_evaluator": "local",
                                                          "flow.local_levels": 6})]
    print(f"\nprojection of {folder} ({len(samples)} sets, {workers} workers, {chunks} chunks; "
          f"machine {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f})")
    print(f"  {'method':<40} {'solves s':>9} {'sets s':>8} {'CPU s':>8} {'wall s':>8}")
    used = {k: cfg0[k] for k in ("study.flow_solver", "study.oneoff_evaluator", "flow.local_levels")}
    for name, over in methods:
        os.environ["SQUIDFLOW_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench-flow-studies-projection-")  # cold
        F._FAC.clear()
        cfg = cfg0.with_overrides(over)
        plan = F.plan_flows(cfg, SquidModel(cfg).table, samples)
        est = F.estimate_cost(cfg, plan)
        F._FAC.clear()
        wall = F.wall_estimate(est, workers, chunks)
        mark = "  <- the committed run's method" if all(cfg[k] == v for k, v in used.items()) else ""
        print(f"  {name:<40} {est['flow_seconds']:>9.0f} {est['set_seconds']:>8.0f} {est['seconds']:>8.0f} "
              f"{wall:>8.0f}{mark}")
    run = manifest["runs"][-1]
    print(f"  measured: the committed run took {run['seconds']:.0f} s wall ({run['executor_description']}, "
          f"started {run['started']})")


def subset(study: str, n: int, seed: int) -> None:
    """Random rows of a finished sweep again with the direct evaluator: the local evaluator's difference."""
    import pandas as pd

    from squidflow.config import load_config
    from squidflow.study.models import SquidModel
    from squidflow.transport import simulate_batch

    folder = os.path.abspath(study)
    table = pd.read_parquet(os.path.join(folder, "results.parquet"))
    cfg = load_config(load_config_preset(folder), os.path.join(folder, "config.toml"))
    model = SquidModel(cfg.with_overrides({"study.oneoff_evaluator": "direct"}))
    rows = np.sort(np.random.default_rng(seed).choice(len(table), size=min(n, len(table)), replace=False))
    X = table[list(model.names)].to_numpy()[rows]
    t0 = time.perf_counter()
    ref = model.evaluate(X)
    dt = time.perf_counter() - t0
    out = {}
    for col in ("tau_tot_s", "tau_max_s"):
        got = table[col].to_numpy()[rows]
        d = np.abs(got - ref[col])
        out[col] = (float(d.mean()), float(d.max()), float(np.max(d / np.abs(ref[col]))))
    # the tolerance effect on the nominal set of the first row's flow (the random-set gate's yardstick)
    from squidflow.study.flows import oneoff_flow
    over = model.table.overrides(X[0])
    c = cfg.with_overrides(over)
    flow = oneoff_flow(c, cfg)
    from squidflow.fields import make_evaluator
    ev = make_evaluator("direct", flow, c)
    Pn = model.batch_params(X[:1])
    a = simulate_batch(c, Pn, flow=flow, evaluator=ev)
    tight = c.with_overrides({"transport.rtol": c["transport.rtol"] / 10, "transport.atol": c["transport.atol"] / 10})
    b = simulate_batch(tight, Pn, flow=flow, evaluator=make_evaluator("direct", flow, tight))
    tol = {"tau_tot_s": abs(a.tau_tot_s[0] - b.tau_tot_s[0]), "tau_max_s": abs(a.tau_max_s[0] - b.tau_max_s[0])}
    print(f"\n{len(rows)} random rows of {folder} again with the direct evaluator ({dt:.0f} s):")
    for col, (mean, mx, rel) in out.items():
        print(f"  {col}: mean |local - direct| {mean:.2e} s, max {mx:.2e} s (max relative {rel:.1e}); "
              f"tolerance effect (10x tighter rtol, atol) on row {rows[0]}: {tol[col]:.2e} s")


def load_config_preset(folder: str) -> str:
    """The preset a sweep folder's manifest records."""
    import json

    with open(os.path.join(folder, "manifest.json")) as fh:
        return json.load(fh).get("preset", "paper")


def _local_variant(spec: str) -> dict:
    """``L,m,p,T`` (box side µm, near boxes, order, levels) as ``flow.local_*`` overrides."""
    try:
        L, m, p, T = spec.split(",")
        return {"flow.local_box": float(L), "flow.local_near": int(m), "flow.local_order": int(p),
                "flow.local_levels": int(T)}
    except ValueError:
        raise SystemExit(f"--local: bad value {spec!r}; allowed: L,m,p,T (e.g. 32,2,10,6)") from None


def _variant_name(ov: dict) -> str:
    return (f"L = {ov['flow.local_box']:g} µm, m = {ov['flow.local_near']}, p = {ov['flow.local_order']}, "
            f"T = {ov['flow.local_levels']}")


def boxes(rho: float, variants: list[str]) -> None:
    """The local evaluator's cost and error against its box side, near boxes, order and levels."""
    import numba as nb
    import pandas as pd
    from scipy.spatial import cKDTree

    from squidflow.config import load_config
    from squidflow.fields import basis, make_evaluator
    from squidflow.flow.basis import build_flow
    from squidflow.transport import simulate_batch

    nb.set_num_threads(1)
    cfg0 = load_config("paper", overrides={"discretisation.rho": rho})
    flow = build_flow(cfg0)
    root = os.path.join(os.path.dirname(__file__), "..", "docs", "results", "paper", "sweep", "results.parquet")
    P = pd.read_parquet(root)[["U_B", "omega", "U_C", "Y0"]].to_numpy()[:4]
    direct = make_evaluator("direct", flow, cfg0)
    src = direct.a[:, :2]
    pts = np.random.default_rng(0).uniform(src.min(0), src.max(0), (4000, 2))
    pts = pts[cKDTree(src).query(pts)[0] >= 2.0]
    ref = np.hstack(basis(direct, pts))
    scale = np.abs(ref).reshape(-1, 2, 2).max(axis=(0, 2))
    simulate_batch(cfg0, P[:1], flow=flow, evaluator=make_evaluator("local", flow, cfg0))  # compile
    print(f"\nlocal evaluator: box side L, near boxes m, order p, levels T (rho = {rho:g}, one thread, "
          f"load average {os.getloadavg()[0]:.1f}; {len(pts)} random points)")
    for spec in variants:
        ov = _local_variant(spec)
        cfg = cfg0.with_overrides(ov)
        loc = make_evaluator("local", flow, cfg)
        t0 = time.process_time()
        simulate_batch(cfg, P[:1], flow=flow, evaluator=loc)
        first = time.process_time() - t0
        n_first = loc.boxes_built
        t0 = time.process_time()
        simulate_batch(cfg, P[1:], flow=flow, evaluator=loc)
        nxt = (time.process_time() - t0) / 3
        t0 = time.process_time()
        simulate_batch(cfg, P[1:], flow=flow, evaluator=loc)
        warm = (time.process_time() - t0) / 3
        err = (np.abs(np.hstack(basis(loc, pts)) - ref).reshape(-1, 2, 2).max(axis=(0, 2)) / scale)
        print(f"  {_variant_name(ov)}: first set {first * 1e3:.0f} ms ({n_first} boxes), next sets "
              f"{nxt * 1e3:.1f} ms, all boxes built {warm * 1e3:.1f} ms; mean of the four "
              f"{(first + 3 * nxt) / 4 * 1e3:.1f} ms; error v_c {err[0]:.1e}, v_b {err[1]:.1e}")


def evaluation(rho: float, n_sets: int, variants: list[str]) -> None:
    """Per-set cost on a one-off flow: direct, local (boxes built on first use), and the cached grid's batch."""
    import numba as nb
    import pandas as pd

    from squidflow.config import load_config
    from squidflow.fields import make_evaluator
    from squidflow.flow.basis import build_flow
    from squidflow.study import flows as F
    from squidflow.transport import simulate_batch

    nb.set_num_threads(1)
    base = load_config("paper", overrides={"discretisation.rho": rho})
    cfg = base.with_overrides({"geometry.pair_axis_angle": base["geometry.pair_axis_angle"] + 0.05})
    root = os.path.join(os.path.dirname(__file__), "..", "docs", "results", "paper", "sweep", "results.parquet")
    P = pd.read_parquet(root)[["U_B", "omega", "U_C", "Y0"]].to_numpy()[:n_sets]
    flow = F.oneoff_flow(cfg, base)
    grid_flow = build_flow(base)
    grid = make_evaluator("grid", grid_flow, base)
    methods = [("direct", cfg)] + [(_variant_name(ov), cfg.with_overrides(ov))
                                   for ov in map(_local_variant, variants)]
    for name, c in methods:  # compile first
        ev = make_evaluator("direct" if name == "direct" else "local", flow, c)
        simulate_batch(c.with_overrides({"transport.n_bacteria": 1}), P[:1], flow=flow, evaluator=ev)
    simulate_batch(base, P[:1], flow=grid_flow, evaluator=grid)
    out = {}
    for name, c in methods:
        ev = make_evaluator("direct" if name == "direct" else "local", flow, c)
        times, res = [], []
        for k in range(n_sets):
            t0 = time.process_time()
            res.append(simulate_batch(c, P[k:k + 1], flow=flow, evaluator=ev))
            times.append(time.process_time() - t0)
        out[name] = (times, res, getattr(ev, "boxes_built", 0))
    t0 = time.process_time()
    for _ in range(3):
        simulate_batch(base, P, flow=grid_flow, evaluator=grid)
    t_grid = (time.process_time() - t0) / 3 / n_sets
    print(f"\nper-set evaluation on a one-off flow (rho = {rho:g}, {n_sets} sets of the committed table, one thread, "
          f"load average {os.getloadavg()[0]:.1f}):")
    print(f"  grid batch on the base flow's cached grid: {t_grid * 1e3:.2f} ms per set")
    td, rd, _ = out["direct"]
    print(f"  direct: {np.mean(td) * 1e3:.0f} ms per set ({np.mean(td) / t_grid:.0f}x the grid batch)")
    for name, _c in methods[1:]:
        tl, rl, boxes_built = out[name]
        mean = np.mean(tl)
        dt = max(abs(a.tau_tot_s[0] - b.tau_tot_s[0]) / b.tau_tot_s[0] for a, b in zip(rl, rd))
        dm = max(abs(a.tau_max_s[0] - b.tau_max_s[0]) / b.tau_max_s[0] for a, b in zip(rl, rd))
        print(f"  local, {name}: first set {tl[0] * 1e3:.1f} ms (builds its boxes), then "
              f"{np.mean(tl[1:]) * 1e3:.1f} ms per set; {boxes_built} boxes; mean over the {n_sets} sets "
              f"{mean * 1e3:.1f} ms ({mean / t_grid:.1f}x the grid batch, {np.mean(td) / mean:.0f}x faster than "
              f"direct); largest relative difference from direct tau_tot {dt:.1e}, tau_max {dm:.1e}")


if __name__ == "__main__":
    raise SystemExit(main())
