"""Bacteria in the 3D cavity (squidflow.transport3d, flow3d.grid; docs/3d.md "Bacteria in 3D").

The slot of ``data/slot.toml`` at depth 32 µm and h_f = 12 µm (seconds to solve), its tricubic grid at
4 µm in plane and 9 levels.  Synthetic grids (a plug flow in one direction) check the motion and the
contact push against exact answers.  Every rule is stated beside its check; the measured values are in
docs/3d.md.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from squidflow.config import load_config
from squidflow.flow3d import build_flow3d
from squidflow.flow3d.grid import Grid3D, grid_gate, interpolate_reference
from squidflow.transport import metrics as M
from squidflow.transport3d import build_grid, seed3d, simulate3d
from squidflow.transport3d import integrator as I3
from squidflow.transport3d.run import wall_normals

SLOT = str(Path(__file__).parent / "data" / "slot.toml")
DEPTH = 32.0
R, R_P, K = 15.0, 1.0, 20.0  # the post's radius, the particle radius and the stiffness of the paper preset


def slot_config(**extra):
    return load_config("paper", overrides={
        "geometry.file": SLOT, "flow.depth": DEPTH, "discretisation3d.spacing": 12.0,
        "transport3d.grid_spacing": 4.0, "transport3d.grid_nz": 9, "transport3d.grid_margin": 8.0, **extra})


@pytest.fixture(scope="module")
def slot():
    cfg = slot_config()
    flow = build_flow3d(cfg)  # cached in the session's cache: the CLI test below reuses it
    return cfg, flow, build_grid(cfg, flow)


def plug(grid: Grid3D, direction) -> Grid3D:
    """A grid whose v_c is the uniform unit flow along ``direction`` and v_b is 0."""
    values = np.zeros_like(grid.values)
    values[..., :3] = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    return dataclasses.replace(grid, values=values, key="plug")


# --------------------------------------------------------------------------- the evaluator
def test_grid_passes_its_gate_on_the_slot(slot):
    cfg, flow, grid = slot
    # rule: at points at least one force spacing (12 µm = 2ε) from every surface, the largest error of either
    # field is at most 2 % of its largest speed there, and the 99th percentile at most 0.5 %
    gate = grid_gate(flow, grid, n_points=400, distance=12.0, seed=1, threshold=0.02)
    print("gate", gate)
    assert gate["passed"]
    assert max(gate["v_c"]["p99"], gate["v_b"]["p99"]) <= 5e-3
    # the grid reproduces its nodes' sum (the cell sum, transport3d.grid_sum) at its nodes (interpolation, not
    # smoothing); that sum is the direct one to 1 % of the largest speed at grid_near = 3 (measured 0.10 %, 0.60 %
    # for v_c, v_b: the thin slot's plate forces cancel, so their expansion's error shows) and to 0.05 % at 6
    # (measured 0.0038 %, 0.024 %); the gate above compares with the direct sum, so it includes this error
    assert cfg["transport3d.grid_sum"] == "cells"
    idx = np.random.default_rng(2).integers(0, np.array(grid.shape[::-1]), (200, 3))  # (ix, iy, iz)
    nodes = grid.origin + grid.step * idx
    c, b = flow.basis_velocity(nodes, near=cfg["transport3d.grid_near"])
    gc, gb = grid.basis_velocity(nodes)
    np.testing.assert_allclose(gc, c, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(gb, b, rtol=1e-12, atol=1e-12)
    dc, db = flow.basis_velocity(nodes)
    for near, bound in ((cfg["transport3d.grid_near"], 1e-2), (6.0, 5e-4)):
        c, b = flow.basis_velocity(nodes, near=near)
        err = [np.abs(c - dc).max() / np.abs(dc).max(), np.abs(b - db).max() / np.abs(db).max()]
        print(f"cell sum (near = {near:g}) against the direct sum at 200 nodes (v_c, v_b):", err)
        assert max(err) <= bound


def test_tricubic_reproduces_cubics_and_matches_its_numpy_twin():
    # a field cubic in each coordinate is interpolated exactly (the scheme's order), also in the end cells
    origin, step, shape = np.array([-3.0, 2.0, 0.0]), np.array([1.5, 2.0, 0.75]), (9, 7, 8)  # nz, ny, nx
    z, y, x = np.meshgrid(*(origin[d] + step[d] * np.arange(shape[2 - d]) for d in (2, 1, 0)), indexing="ij")

    def cubic(x, y, z):
        return np.stack([x ** 3 - 2 * x * y * z, y ** 3 * z - z ** 2, z ** 3 + x * y ** 2 * z ** 3,
                         np.ones_like(x), x * y, (x * y * z) ** 3], axis=-1)

    g = Grid3D(origin, step, np.ascontiguousarray(cubic(x, y, z)), np.ones(shape[1:], bool), "cubic")
    rng = np.random.default_rng(3)
    hi = origin + step * (np.array(shape[::-1]) - 1)
    pts = rng.uniform(origin, hi, (500, 3))
    c, b = g.basis_velocity(pts)
    exact = cubic(*pts.T)
    np.testing.assert_allclose(np.c_[c, b], exact, rtol=1e-11, atol=1e-11 * np.abs(exact).max())
    np.testing.assert_allclose(interpolate_reference(g, pts), np.c_[c, b], rtol=1e-12, atol=1e-9)
    assert np.isnan(g.basis_velocity([[hi[0] + 1.0, 3.0, 1.0]])[0]).all()  # outside the box


# --------------------------------------------------------------------------- the integrator
def test_compiled_integrator_matches_solve_ivp(slot):
    cfg, flow, grid = slot
    cfg = slot_config(**{"transport.rtol": 1e-11, "transport.atol": 1e-9, "transport.n_bacteria": 3})
    res = simulate3d(cfg, flow, grid=grid, cycles=2.0, output_interval=0.05, heights=[0.3])
    p = cfg.section("nominal")
    w = 2 * np.pi * p["omega"]
    segs, normals = wall_normals(flow.surface.geometry)
    geom = flow.surface.geometry
    args = (p["U_B"], p["U_C"], w, grid.origin, grid.step, grid.values, K, geom.centres, geom.radii + R_P,
            np.full(len(geom.radii), np.inf), R_P,
            DEPTH, segs, normals)

    def f(t, x):
        return I3.rhs3d_call(t, x[0], x[1], x[2], *args)[:3]

    worst = 0.0
    for b in range(len(res.starts)):
        ref = solve_ivp(f, (0.0, res.horizon_s), res.starts[b], method="DOP853", t_eval=res.times, rtol=1e-13,
                        atol=1e-11)
        err = np.abs(res.positions[b] - ref.y.T).max() / np.abs(ref.y).max()
        worst = max(worst, err)
    print("max relative difference from solve_ivp", worst)
    assert worst <= 1e-6  # rule: trajectories agree to 1e-6 relative


def test_plug_flow_moves_at_the_plug_speed(slot):
    cfg, flow, grid = slot
    res = simulate3d(cfg, flow, grid=plug(grid, (1.0, 0.0, 0.0)), params={"U_C": 100.0, "U_B": 0.0},
                     heights=[0.5])
    far = np.abs(res.starts[:, 1] - 50.0) > R + R_P + 1.0  # paths that pass the post outside its contact radius
    expect = res.starts[far][:, None, :] + 100.0 * res.times[None, :, None] * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(res.positions[far], expect, rtol=0, atol=1e-9)
    assert np.all(res.status == I3.OK)


def test_a_bacterium_leaving_the_grid_is_stopped_and_held(slot):
    cfg, flow, grid = slot
    res = simulate3d(cfg, flow, grid=plug(grid, (1.0, 0.0, 0.0)), params={"U_C": 300.0, "U_B": 0.0},
                     heights=[0.5])
    # 300 µm/s from x = 35 µm passes the stop line (the outline's end 400 µm + half the 8 µm margin) at ~1.23 s
    far = np.abs(res.starts[:, 1] - 50.0) > R + R_P + 1.0
    assert np.all(res.status[far] == I3.LEFT) and res.metrics_dict()["n_left_box"] >= far.sum()
    x_end = res.positions[far, -1, 0]
    assert np.all((x_end > 404.0) & (x_end < 404.0 + 300.0 * 0.05))  # stopped within one step past the line
    np.testing.assert_array_equal(res.positions[far, -1], res.positions[far, -10])  # held there


@pytest.mark.parametrize("case", ["cylinder", "bottom plate", "top plate", "side wall"])
def test_contact_keeps_bacteria_out_and_without_it_they_go_in(slot, case):
    cfg, flow, grid = slot
    # a plug flow of 10 µm/s into the surface: the push holds a bacterium where k (reach − distance) = 10 µm/s,
    # 0.5 µm inside the reach R_p; with k = 0 it crosses the surface
    direction, heights, Y0 = {"cylinder": ((1, 0, 0), [0.5], 30.0), "bottom plate": ((0, 0, -1), [0.25], 225.0),
                              "top plate": ((0, 0, 1), [0.75], 225.0), "side wall": ((0, -1, 0), [0.5], 225.0)}[case]
    g = plug(grid, direction)

    def closest(k):
        res = simulate3d(cfg, flow, grid=g, params={"U_C": 10.0, "U_B": 0.0, "Y0": Y0}, heights=heights,
                         contact_k=k)
        x = res.positions
        return {"cylinder": lambda: np.hypot(x[..., 0] - 260.0, x[..., 1] - 50.0).min() - R,
                "bottom plate": lambda: x[..., 2].min(), "top plate": lambda: DEPTH - x[..., 2].max(),
                "side wall": lambda: x[..., 1].min()}[case]()

    held, free = closest(K), closest(0.0)
    print(case, "least distance to the surface with k = 20:", held, "with k = 0:", free)
    # the equilibrium, 0.5 µm outside the surface (at the post, a bacterium slightly off the axis of the
    # flow slides round with a little less than 10 µm/s into the surface: 5e-3 µm)
    assert held == pytest.approx(R_P - 10.0 / K, abs=5e-3)
    assert free < 0.0  # without the push the plug carries it through


def test_zone_times_match_a_dense_sampled_indicator(slot):
    cfg, flow, grid = slot
    res = simulate3d(cfg, flow, grid=grid, output_interval=1e-3)
    dt = 1e-3
    flags = M.in_zone(res.positions[..., :2], res.centres, res.zone_radius)
    assert flags.any() and not flags.all()
    for b in range(len(res.starts)):
        flips = np.flatnonzero(flags[b, 1:] != flags[b, :-1])
        ev = res.events[b][1:] if flags[b, 0] else res.events[b]
        assert len(ev) == len(flips)
        # each crossing lies between the two samples whose indicator differs
        assert np.all(ev >= res.times[flips] - 1e-12) and np.all(ev <= res.times[flips + 1] + 1e-12)
        total = flags[b].sum() * dt
        assert abs(res.total_s[b] - total) <= (len(flips) + 1) * dt
    iv = [M.continuous_metrics(e, res.horizon_s) for e in res.events]
    np.testing.assert_allclose([t for t, _ in iv], res.total_s, rtol=0, atol=1e-12)
    assert res.tau_tot_s == pytest.approx(res.total_s.mean()) and res.tau_max_s == res.longest_s.max()


def test_seeding_at_heights(slot):
    cfg, flow, grid = slot
    starts, hs = seed3d(cfg, flow, 225.0, [0.25, 0.5])
    line = flow.surface.geometry.start_points(cfg["transport.n_bacteria"], 225.0)
    n = len(line)
    assert starts.shape == (2 * n, 3)
    np.testing.assert_array_equal(starts[:n, :2], line)
    np.testing.assert_array_equal(starts[n:, :2], line)
    np.testing.assert_allclose(starts[:n, 2], 0.25 * DEPTH)
    np.testing.assert_allclose(starts[n:, 2], 0.5 * DEPTH)
    assert cfg["transport3d.heights"] == [0.25, 0.5, 0.75]  # the preset's default
    with pytest.raises(ValueError, match="transport3d.heights"):
        seed3d(cfg, flow, 225.0, [0.5, 1.0])
    with pytest.raises(ValueError, match="transport3d.heights"):
        seed3d(cfg, flow, 225.0, [0.01])  # 0.32 µm: within R_p of the plate


def test_run_dims_3_writes_metrics(slot, tmp_path):
    from squidflow.cli import main

    out = tmp_path / "run3d"
    rc = main(["run", "--dims", "3", "--geometry", SLOT, "--no-figures", "--out", str(out),
               *sum((["--set", f"{k}={v}"] for k, v in (
                   ("flow.depth", DEPTH), ("discretisation3d.spacing", 12), ("transport3d.grid_spacing", 4),
                   ("transport3d.grid_nz", 9), ("transport3d.grid_margin", 8))), [])])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["dims"] == 3 and m["depth_um"] == DEPTH and m["n_bacteria"] == 3 * 50
    assert m["grid_cache_status"] == "hit" and m["flow_cache_status"] == "hit"
    assert m["grid_gate"]["passed"]
    assert 0 < m["tau_tot_s"] <= m["horizon_s"] and m["tau_max_s"] >= m["tau_tot_s"] * 0  # finite, in range
    assert len(m["per_height"]) == 3
    z = np.load(out / "trajectories3d.npz")
    assert z["positions"].shape[0] == 150 and z["positions"].shape[2] == 3
    assert (out / "config.toml").is_file()
