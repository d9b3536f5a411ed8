#!/usr/bin/env python
"""Appendages with a capped tip at L < h (docs/3d.md "Appendages with a capped tip"): the slot of ``tests/flow3d/data/slot.toml``.

The flow at h = 50 µm, h_f = 8 µm (the post R = 15 µm, R_eff = 14.25 µm) spanning the depth and with its
tip at L = 30 µm: force points, solve time, no slip on the cap against the distance from its centre, the
flux along the slot, the breathing flow over the tip.  Then the bacteria at h_f = 12 µm (the grid at 4 µm,
9 levels): τ_tot and τ_max spanning and with the tip (its 3D zone) (metrics.zone_margin = 10 µm and the preset's).

Usage: ``python benchmarks/flow3d_tips.py``
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from squidflow.config import load_config
from squidflow.flow3d import build_flow3d, section_flux
from squidflow.flow3d.boundary import inlet_flux_3d
from squidflow.transport3d import build_grid, simulate3d

SLOT = str(Path(__file__).resolve().parents[1] / "tests" / "flow3d" / "data" / "slot.toml")
DEPTH, TIP, R_EFF = 50.0, 30.0, 14.25


def config(spacing: float, tip: float, **extra):
    return load_config("paper", overrides={"geometry.file": SLOT, "flow.depth": DEPTH,
                                           "discretisation3d.spacing": spacing,
                                           "discretisation3d.cylinder_height": tip, **extra})


for tip in (0.0, TIP):
    t0 = time.perf_counter()
    flow = build_flow3d(config(8.0, tip), cache=False)
    solve = time.perf_counter() - t0
    q = inlet_flux_3d(flow.surface)
    U = q / (100.0 * DEPTH)
    parts = {k: v["force"] for k, v in flow.surface.counts().items()}
    print(f"L = {tip or DEPTH:g} µm ({'capped' if tip else 'spanning'}): N = {flow.surface.n_force} {parts}, "
          f"built and solved in {solve:.1f} s")
    fluxes = [section_flux(flow.inlet.velocity, (x, 100.0), (x, 0.0), DEPTH) / q for x in (5, 120, 200, 260, 340, 395)]
    print("  v_b flux / inflow at x = 5, 120, 200, 260, 340, 395 µm:", np.round(fluxes, 4).tolist())
    if not tip:
        continue
    th = np.linspace(-np.pi, np.pi, 72, endpoint=False)
    for r in (0.0, 3.0, 6.0, 9.0, 10.25, 12.0, 13.25, 14.0):
        cap = np.c_[260.0 + r * np.cos(th), 50.0 + r * np.sin(th), np.full(len(th), TIP)]
        e_b = np.linalg.norm(flow.inlet.velocity(cap), axis=1) / U
        e_c = np.linalg.norm(flow.cilia.velocity(cap), axis=1)
        print(f"  cap, r = {r:5.2f} µm: |v_b| max {e_b.max():.3f} median {np.median(e_b):.3f} U; "
              f"|v_c| max {e_c.max():.3f} U_C")
    z = np.linspace(TIP + 4.0, DEPTH - 4.0, 6)
    u = flow.inlet.velocity(np.c_[np.full(6, 260.0), np.full(6, 50.0), z])
    print("  v_b,x over the tip's centre at z =", z.round(1).tolist(), "µm:", (u[:, 0] / U).round(3).tolist(), "U")

for tip, margin in ((0.0, 10.0), (TIP, 10.0), (0.0, 67.5), (TIP, 67.5)):
    cfg = config(12.0, tip, **{"transport3d.grid_spacing": 4.0, "transport3d.grid_nz": 9,
                               "transport3d.grid_margin": 8.0, "metrics.zone_margin": margin})
    flow = build_flow3d(cfg)
    res = simulate3d(cfg, flow, grid=build_grid(cfg, flow))
    print(f"bacteria, L = {tip or DEPTH:g} µm, zone margin {margin:g} µm: tau_tot {res.tau_tot_s:.3f} s, "
          f"tau_max {res.tau_max_s:.3f} s, per height {[round(p['tau_tot_s'], 3) for p in res.per_height()]}, "
          f"simulate {res.timing['simulate_s']:.2f} s")
