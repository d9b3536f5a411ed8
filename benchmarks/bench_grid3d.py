#!/usr/bin/env python
"""Benchmark of the 3D grid's node sums: the direct NEAREST sum against the cell sum, side by side (docs/3d.md).

For the 3D cavity of ``--preset`` at depth ``--depth`` (built, or loaded from the
cache), ``--nodes`` random nodes of the ``transport3d`` grid are summed

* directly (every quadrature point: ``CavityFlow3D.basis_velocity(points)``), and
* by the cell sum at each radius of ``--near`` (``basis_velocity(points, near=...)``),

in the same process, one after the other, each after a warm-up call (numba's
compilation is not timed).  Reported: seconds per node, the ratio to the direct sum,
the largest error over the largest direct speed among the nodes (v_c and v_b), and
the time the whole grid would take at that rate.  The machine's load average is
recorded before and after: only the ratios are comparable between machines.

Usage::

    python benchmarks/bench_grid3d.py [--depth 200] [--nodes 1000] [--near 2,3,4] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--depth", type=float, default=200.0)
    ap.add_argument("--nodes", type=int, default=1000)
    ap.add_argument("--near", default="2,3,4", help="comma-separated radii in cell diameters")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    import numpy as np

    from squidflow.config import load_config
    from squidflow.flow3d import build_flow3d
    from squidflow.flow3d.grid import grid_shape

    cfg = load_config(args.preset, overrides={"flow.depth": args.depth})
    t3 = cfg.section("transport3d")
    out = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                       "python": platform.python_version()},
           "preset": args.preset, "depth_um": args.depth, "load_before": os.getloadavg()[0]}
    try:
        with open("/proc/cpuinfo") as fh:
            out["machine"]["cpu"] = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    flow = build_flow3d(cfg)
    shape = grid_shape(flow, t3["grid_spacing"], t3["grid_nz"], t3["grid_margin"])  # (nz, ny, nx)
    n_grid = int(np.prod(shape))
    loop = flow.surface.geometry.outline()
    lo = loop.min(axis=0) - t3["grid_margin"]
    rng = np.random.default_rng(args.seed)
    idx = rng.integers(0, np.array(shape[::-1]), (args.nodes, 3))  # (ix, iy, iz)
    step = np.array([t3["grid_spacing"], t3["grid_spacing"], args.depth / (t3["grid_nz"] - 1)])
    nodes = np.array([lo[0], lo[1], 0.0]) + idx * step
    out.update(n_force=flow.surface.n_force, n_quadrature=flow.surface.n_quadrature, grid_nodes=n_grid,
               nodes=args.nodes)

    def timed(near):
        flow.basis_velocity(nodes[:2], near=near)  # compile / warm
        t0 = time.perf_counter()
        v = flow.basis_velocity(nodes, near=near)
        return time.perf_counter() - t0, v

    t_direct, (dc, db) = timed(None)
    rows = [{"sum": "direct", "s_per_node": t_direct / args.nodes, "ratio": 1.0,
             "grid_projected_s": t_direct / args.nodes * n_grid}]
    for near in (float(x) for x in args.near.split(",")):
        t, (c, b) = timed(near)
        rows.append({"sum": f"cells, near = {near:g}", "near": near, "s_per_node": t / args.nodes,
                     "ratio": t / t_direct, "grid_projected_s": t / args.nodes * n_grid,
                     "err_v_c": float(np.abs(c - dc).max() / np.abs(dc).max()),
                     "err_v_b": float(np.abs(b - db).max() / np.abs(db).max())})
    out["rows"] = rows
    out["load_after"] = os.getloadavg()[0]
    print(f"{args.preset}, h = {args.depth:g} µm: {out['n_force']:,} force points, {out['n_quadrature']:,} quadrature "
          f"points; {args.nodes} of the grid's {n_grid:,} nodes; {out['machine']['cpu']}, load "
          f"{out['load_before']:.1f} -> {out['load_after']:.1f}")
    print(f"{'sum':<18} {'ms/node':>9} {'ratio':>7} {'grid (s)':>9} {'err v_c':>9} {'err v_b':>9}")
    for r in rows:
        print(f"{r['sum']:<18} {1e3 * r['s_per_node']:9.3f} {r['ratio']:7.3f} {r['grid_projected_s']:9.0f} "
              f"{r.get('err_v_c', 0.0):9.2e} {r.get('err_v_b', 0.0):9.2e}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
