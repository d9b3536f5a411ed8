"""``squidflow run --dims 3``: the nominal run of bacteria in the 3D cavity (docs/3d.md "Bacteria in 3D").

Writes metrics.json (τ_tot, τ_max, per height, timings, the grid's gate), trajectories3d.npz, config.toml
and the figure trajectories3d.png/pdf.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..config import Config
from ..flow3d import build_flow3d
from ..flow3d.grid import grid_gate, grid_shape
from ..geometry import common_or_each
from ..progress import stage
from ..transport3d import build_grid, simulate3d

__all__ = ["render_run3d_figure", "run3d_job"]

TRAJECTORIES_FILE = "trajectories3d.npz"
GATE_DISTANCE_FACTOR = 1.0  # the gate's least distance to a surface, in force spacings h_f
GATE_THRESHOLD = 0.02  # its largest error, a fraction of the field's largest speed (docs/3d.md)


def run3d_job(cfg: Config, out_dir: Path, *, figures: bool = True, verbose: bool = True,
              gate_points: int = 500) -> dict:
    """The 3D flow (built or cached), its grid (built or cached), the gate, the nominal run and its figure.

    Returns the dict written to ``metrics.json``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg.write(out_dir)
    t0 = time.perf_counter()
    with stage("3D flow (surface, factorisation, cache)", verbose):
        flow = build_flow3d(cfg)
    flow_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    t3 = cfg.section("transport3d")
    shape = grid_shape(flow, t3["grid_spacing"], t3["grid_nz"], t3["grid_margin"])
    how = (f"the cell sum, near = {t3['grid_near']:g} cell diameters" if t3["grid_sum"] == "cells" else
           f"direct sums over {flow.surface.n_quadrature:,} quadrature points")
    with stage(f"3D grid of both basis fields ({int(np.prod(shape)):,} nodes by {how}, or the cache)", verbose):
        grid = build_grid(cfg, flow)
    grid_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    gate = grid_gate(flow, grid, n_points=gate_points, distance=GATE_DISTANCE_FACTOR * flow.surface.spacing,
                     threshold=GATE_THRESHOLD)
    gate_s = time.perf_counter() - t0
    with stage("nominal 3D run (the first call compiles the integrator)", verbose):
        t0 = time.perf_counter()
        res = simulate3d(cfg, flow, grid=grid)
        run_s = time.perf_counter() - t0
    fig_res = simulate3d(cfg, flow, grid=grid, cycles=cfg["transport.figure_cycles"])
    metrics = res.metrics_dict()
    metrics.update({
        "preset": cfg.preset, "config_hash": cfg.hash(), "flow3d_key": flow.key,
        "flow_cache_status": flow.cache_status, "grid_cache_status": grid.cache_status,
        "grid": {"shape_nz_ny_nx": list(grid.shape), "step_um": grid.step.tolist(), "build_s": grid.build_s,
                 "sum": t3["grid_sum"], "near": t3["grid_near"]},
        "grid_gate": gate,
    })
    metrics["timing"].update({"flow_s": flow_s, "grid_s": grid_s, "gate_s": gate_s, "run_with_setup_s": run_s})
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    geom = flow.surface.geometry
    np.savez_compressed(
        out_dir / TRAJECTORIES_FILE, times=res.times, positions=res.positions, starts=res.starts,
        heights=res.heights, total_s=res.total_s, longest_s=res.longest_s, tau_tot_s=res.tau_tot_s,
        tau_max_s=res.tau_max_s, horizon_s=res.horizon_s, depth=res.depth, centres=res.centres,
        zone_radius=res.zone_radius, appendage_radius=common_or_each(geom.radii), walls_xy=geom.walls_xy(),
        fig_times=fig_res.times, fig_positions=fig_res.positions, dpi=cfg["figures.dpi"])
    if figures:
        with stage("trajectory figure", verbose):
            render_run3d_figure(out_dir)
    if verbose:
        print(f"[squidflow] 3D (h = {res.depth:g} µm): tau_tot = {res.tau_tot_s:.4f} s, tau_max = {res.tau_max_s:.4f} s "
              f"({len(res.starts)} bacteria, horizon {res.horizon_s:.3g} s); results in {out_dir}")
    return metrics


def render_run3d_figure(out_dir: str | Path) -> dict[str, Path]:
    """Redraw trajectories3d.png/pdf from ``out_dir/trajectories3d.npz`` alone (the figure-cycles run)."""
    from ..figures.output import save_figure
    from ..figures.transport3d import figure_trajectories3d

    out_dir = Path(out_dir)
    with np.load(out_dir / TRAJECTORIES_FILE, allow_pickle=False) as z:
        d = {k: np.array(z[k]) for k in z.files}
    fig = figure_trajectories3d(d["fig_positions"], depth=float(d["depth"]), walls_xy=d["walls_xy"],
                                centres=d["centres"], radii=d["appendage_radius"], zone_radius=d["zone_radius"],
                                title=f"h = {float(d['depth']):g} µm, {len(d['starts'])} bacteria, "
                                      f"{float(d['fig_times'][-1]):.3g} s")
    return save_figure(fig, out_dir, "trajectories3d", dpi=int(d["dpi"]))
