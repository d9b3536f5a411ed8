"""The 3D cavity between two plates (squidflow.flow3d, MODEL.md §15; docs/3d.md "The cavity between two plates").

Coarse discretisations, so that each solve takes seconds: the slot of
``data/slot.toml`` (400 × 100 µm, one ciliated post of R = 15 µm) at depth
50 µm and h_f = 8 µm (1,724 force points), and the `paper` cavity at depth
100 µm and h_f = 25 µm (3,088 force points).  Every rule is stated beside its check and the measured
value is in docs/3d.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from squidflow.config import load_config
from squidflow.flow.boundary import slip_profile
from squidflow.flow3d import build_flow3d, build_surface, sample_plane, section_flux
from squidflow.flow3d.boundary import inlet_flux_3d, inlet_velocity, slip_taper

SLOT = str(Path(__file__).parent / "data" / "slot.toml")


def slot_config(depth: float = 50.0, spacing: float = 8.0, **extra):
    return load_config("paper", overrides={"geometry.file": SLOT, "flow.depth": depth,
                                           "discretisation3d.spacing": spacing, **extra})


@pytest.fixture(scope="module")
def slot():
    return build_flow3d(slot_config(), cache=False)


@pytest.fixture(scope="module")
def paper():
    cfg = load_config("paper", overrides={"flow.depth": 100.0, "discretisation3d.spacing": 25.0})
    return build_flow3d(cfg, cache=False)


def _mean_inflow_speed(flow) -> float:
    inlet = flow.surface.geometry.layout.inlets[0]
    return inlet_flux_3d(flow.surface) / (inlet.length * flow.depth)


# --------------------------------------------------------------------------- the discretisation
def test_surface_areas_and_counts_follow_the_geometry():
    cs = build_surface(slot_config())
    c = cs.counts()
    assert c["wall"]["area_um2"] == pytest.approx(2 * 400 * 50, rel=1e-12)
    assert c["inlet"]["area_um2"] == pytest.approx(100 * 50, rel=1e-12)
    assert c["cylinder"]["area_um2"] == pytest.approx(2 * np.pi * 14.25 * 50, rel=1e-12)
    # the plates: the slot minus the post's disc, to within the quadrature cells cut by the disc (h_f/4 = 2 µm)
    assert c["plate"]["area_um2"] == pytest.approx(2 * (400 * 100 - np.pi * 14.25 ** 2), rel=2e-3)
    assert cs.eps == pytest.approx(2.0 * 8.0 / 4)  # ε = 2 h_q
    # every force point owns quadrature points of its own part
    assert np.all(np.bincount(cs.surface.nearest, minlength=cs.n_force) > 0)


def test_the_inlet_profile_carries_the_2d_flux_per_unit_depth_times_h():
    cs = build_surface(slot_config())
    inlet = cs.geometry.layout.inlets[0]
    t, w = np.polynomial.legendre.leggauss(64)
    S, Z = np.meshgrid(50.0 * t, 25.0 * (t + 1.0), indexing="ij")
    flux = (np.outer(w, w) * 50.0 * 25.0 * inlet_velocity(inlet, S, Z, 50.0)).sum()
    assert flux == pytest.approx(50.0 * 2.0 / 3.0 * 100.0, rel=1e-6)
    assert np.abs(inlet_velocity(inlet, [50.0, -50.0, 0.0], [25.0, 25.0, 0.0], 50.0)).max() < 1e-12


def test_the_slip_taper_falls_to_zero_at_the_plates():
    z = np.array([0.0, 4.0, 8.0, 25.0, 42.0, 50.0])
    assert slip_taper(z, 50.0, 8.0).tolist() == [0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    assert slip_taper(z, 50.0, 0.0).tolist() == [1.0] * 6


# --------------------------------------------------------------------------- the solved slot
def test_no_slip_on_plates_and_walls_between_force_points(slot, rng):
    U = _mean_inflow_speed(slot)
    n = 400
    plate = np.c_[rng.uniform(16, 384, n), rng.uniform(8, 92, n), np.zeros(n)]
    plate = plate[np.hypot(plate[:, 0] - 260, plate[:, 1] - 50) > 14.25 + 8]
    wall = np.c_[rng.uniform(16, 384, n), np.zeros(n), rng.uniform(4, 46, n)]
    for name, pts in (("bottom plate", plate), ("wall", wall), ("top plate", plate + [0, 0, 50.0])):
        u = slot.inlet.velocity(pts)
        err = np.linalg.norm(u, axis=1) / U
        print(f"no slip, {name}: max {err.max():.4f}, median {np.median(err):.4f} of the mean inflow speed")
        assert err.max() < 0.05 and np.median(err) < 0.01, (err.max(), np.median(err))


def test_the_cylinder_carries_the_2d_slip_between_force_points(slot, rng):
    ob = slot.surface.geometry.obstacle("post")
    th = rng.uniform(-np.pi, np.pi, 300)
    z = rng.uniform(16.0, 34.0, 300)  # where the taper (δ = 16 µm from each plate) is 1
    pts = np.c_[ob.centre[0] + ob.ring_radius * np.cos(th), ob.centre[1] + ob.ring_radius * np.sin(th), z]
    want = slip_profile(th, ob.slip.zero_angle)[:, None] * np.c_[-np.sin(th), np.cos(th), np.zeros(len(th))]
    err = np.linalg.norm(slot.cilia.velocity(pts) - want, axis=1)
    print(f"slip on the post: max {err.max():.4f}, median {np.median(err):.4f} U_C")
    assert err.max() < 0.12 and np.median(err) < 0.03, (err.max(), np.median(err))


def test_flux_is_conserved_along_the_slot(slot):
    q = inlet_flux_3d(slot.surface)
    for x in (5.0, 120.0, 200.0, 340.0, 395.0):
        fb = section_flux(slot.inlet.velocity, (x, 100.0), (x, 0.0), 50.0) / q
        fc = section_flux(slot.cilia.velocity, (x, 100.0), (x, 0.0), 50.0) / q
        print(f"flux at x = {x:g} µm: v_b {fb:.4f}, v_c {fc:.2e} of the inflow")
        assert fb == pytest.approx(1.0, abs=0.01), (x, fb)
        assert abs(fc) < 1e-3, (x, fc)


def test_the_slot_carries_the_duct_profile_upstream_of_the_post(slot):
    Y, Z = np.meshgrid(np.linspace(5, 95, 19), np.linspace(5, 45, 9))
    pts = np.c_[np.full(Y.size, 120.0), Y.ravel(), Z.ravel()]
    u = slot.inlet.velocity(pts)
    exact = inlet_velocity(slot.surface.geometry.layout.inlets[0], 50.0 - Y.ravel(), Z.ravel(), 50.0)
    err = np.abs(u[:, 0] - exact).max() / exact.max()
    print(f"duct profile at x = 120 µm: max error {err:.4f} of the peak")
    assert err < 0.08, err
    assert np.abs(u[:, 1:]).max() / exact.max() < 0.02


def test_the_3d_flow_is_cached_by_everything_that_changes_it(tmp_path):
    cfg = slot_config(depth=25.0, spacing=12.0)
    a = build_flow3d(cfg, cache_dir=tmp_path)
    b = build_flow3d(cfg, cache_dir=tmp_path)
    assert a.cache_status.startswith("miss") and b.cache_status == "hit"
    np.testing.assert_array_equal(a.inlet.forces, b.inlet.forces)
    c = build_flow3d(slot_config(depth=25.0, spacing=12.0, **{"discretisation3d.slip_taper": 4.0}),
                     cache_dir=tmp_path)
    assert c.key != a.key and c.cache_status.startswith("miss")


# --------------------------------------------------------------------------- the paper cavity
@pytest.mark.slow
def test_the_paper_cavity_is_mirror_symmetric(paper, rng):
    n = 300
    pts = np.c_[rng.uniform(20, 480, n), rng.uniform(20, 1000, n), rng.uniform(5, 95, n)]
    inside = paper.surface.geometry.contains(pts[:, :2])
    pts = pts[inside]
    mirror = pts * [-1.0, 1.0, 1.0]
    for sol in (paper.cilia, paper.inlet):
        u, m = sol.velocity(pts), sol.velocity(mirror)
        scale = np.abs(u).max()
        print(f"mirror: {max(np.abs(u[:, 0] + m[:, 0]).max(), np.abs(u[:, 1:] - m[:, 1:]).max()) / scale:.1e}")
        assert np.abs(u[:, 0] + m[:, 0]).max() / scale < 1e-6
        assert np.abs(u[:, 1:] - m[:, 1:]).max() / scale < 1e-6


@pytest.mark.slow
def test_the_paper_cavity_conserves_flux(paper):
    q = inlet_flux_3d(paper.surface)
    for a, b in (((-500.0, 300.0), (500.0, 300.0)), ((-200.0, 1277.0), (200.0, 1277.0)),
                 ((-200.0, 1477.0), (200.0, 1477.0))):
        # four force cells across the depth: 4.7 % measured at the narrow section (docs/3d.md)
        print(f"paper flux {a} -> {b}: v_b {section_flux(paper.inlet.velocity, a, b, 100.0) / q:.4f}")
        assert section_flux(paper.inlet.velocity, a, b, 100.0) / q == pytest.approx(1.0, abs=0.06)
        assert abs(section_flux(paper.cilia.velocity, a, b, 100.0)) / q < 0.02


# --------------------------------------------------------------------------- towards 2D
@pytest.mark.slow
def test_the_mid_plane_tends_to_the_2d_flow_as_the_depth_grows():
    from squidflow.flow import build_flow

    post = {"geometry.post_radius": 25.0}  # a larger post: 16 force points round it at h_f = 10 µm
    flow2d = build_flow(load_config("paper", overrides={"geometry.file": SLOT, "discretisation.rho": 30.0, **post}),
                        cache=False)
    x = np.linspace(20.0, 380.0, 37)
    y = np.linspace(10.0, 90.0, 9)
    X, Y = np.meshgrid(x, y)
    keep = np.hypot(X - 260.0, Y - 50.0) > 23.75 + 8.0
    v_c2, v_b2 = flow2d.basis_velocity(np.c_[X[keep], Y[keep]])
    near = np.hypot(X[keep] - 260.0, Y[keep] - 50.0) < 2.5 * 25.0  # v_c: round the post, where it is not tiny
    errors = []
    for depth in (25.0, 50.0, 100.0, 200.0):
        f = build_flow3d(slot_config(depth=depth, spacing=10.0, **post), cache=False)
        v_c3, v_b3 = sample_plane(f, x, y, 0.5 * depth)
        e_b = np.linalg.norm(v_b3[keep][:, :2] - v_b2) / np.linalg.norm(v_b2)
        e_c = np.linalg.norm(v_c3[keep][near, :2] - v_c2[near]) / np.linalg.norm(v_c2[near])
        errors.append((e_b, e_c))
    errors = np.array(errors)
    print("mid-plane relative L2 error against 2D, (v_b, v_c), h = 25, 50, 100, 200 µm:", errors.round(3).tolist())
    # v_b: the duct's mid-plane tends to the 2D Poiseuille flow as h / W grows (W = 100 µm)
    assert np.all(np.diff(errors[:, 0]) < 0), errors
    assert errors[-1, 0] < 0.65 * errors[0, 0], errors
    # measured at h_f = 10 µm: v_b 0.832, 0.733, 0.629, 0.460 (at 8 µm: 0.775, 0.719, 0.621, 0.456; docs/3d.md)
    # v_c round the post is not monotone at this resolution (0.525, 0.374, 0.495, 0.536 measured; docs/3d.md
    # "Open questions"): only its size is held here
    assert np.all(errors[:, 1] < 0.6), errors


# --------------------------------------------------------------------------- VTK
def test_the_vtk_files_read_back(slot, tmp_path):
    meshio = pytest.importorskip("meshio")
    from squidflow.export.vtk3d import KINDS, field3d_mesh, surface3d_mesh
    from squidflow.export.write import write_vtu
    from squidflow.flow3d import sample_grid

    grid = sample_grid(slot, 20.0, 3)
    write_vtu(field3d_mesh(grid, U_B=125.0, U_C=600.0), tmp_path / "f.vtu")
    write_vtu(surface3d_mesh(slot, U_B=125.0, U_C=600.0), tmp_path / "s.vtu")
    m = meshio.read(tmp_path / "f.vtu")
    hexes = m.cells_dict["hexahedron"]
    assert hexes.shape[1] == 8 and len(hexes) > 0
    for name in ("v_c", "v_b", "velocity"):
        assert m.point_data[name].shape == (len(m.points), 3)
    np.testing.assert_allclose(m.point_data["velocity"], 600.0 * m.point_data["v_c"] + 125.0 * m.point_data["v_b"])
    assert np.isfinite(m.point_data["velocity"]).all()
    s = meshio.read(tmp_path / "s.vtu")
    assert len(s.points) == slot.surface.n_force
    np.testing.assert_allclose(s.point_data["traction_breathing"], 125.0 * slot.inlet.forces)
    assert set(np.unique(s.point_data["kind"])) == set(range(len(KINDS))) - {KINDS.index("cap")}  # no tips here


def test_flow_dims_3_writes_its_summary_figures_and_vtk(tmp_path):
    pytest.importorskip("meshio")
    from squidflow.cli import main

    out = tmp_path / "flow3d"
    rc = main(["flow", "--dims", "3", "--geometry", SLOT, "--set", "flow.depth=32", "--set",
               "discretisation3d.spacing=8", "--set", "discretisation3d.grid_spacing=20", "--set",
               "discretisation3d.grid_nz=5", "--out", str(out)])
    assert rc == 0
    summary = json.loads((out / "flow3d.json").read_text())
    assert summary["n_unknowns"] == 3 * summary["n_force_points"]
    assert summary["peak_memory_gb"] > 0
    for name, row in summary["flux"]["sections"].items():
        assert row["v_b_over_inflow"] == pytest.approx(1.0, abs=0.03), name
    for f in ("flow3d_planes.png", "flow3d_section.png", "flow3d.vtu", "surface3d.vtu", "config.toml"):
        assert (out / f).is_file(), f
    assert main(["flow", "--dims", "3", "--geometry", SLOT, "--out", str(tmp_path / "x")]) == 2  # depth inf
