"""Appendages with a free, capped tip at height L < h in the 3D cavity (``discretisation3d.cylinder_height``).

The slot of ``data/slot.toml`` (400 × 100 µm, one ciliated post of R = 15 µm, R_eff = 14.25 µm):

* the flow: depth 50 µm, h_f = 8 µm, the post's tip at L = 30 µm, the preset's slip taper δ = 16 µm
  (1,666 force points, a few seconds to solve);
* the bacteria: depth 50 µm, h_f = 12 µm, L = 30 µm, the tricubic grid at 4 µm and 9 levels (as
  test_bacteria.py's slot, deeper so that 2 h_f ≤ L < h leaves room).

Every rule is stated beside its check; the measured values are in docs/3d-tips-draft.md.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from squidflow.config import ConfigError, load_config
from squidflow.flow.boundary import slip_profile
from squidflow.flow3d import build_flow3d, build_surface, cavity_surface, section_flux
from squidflow.flow3d.boundary import inlet_flux_3d, slip_taper
from squidflow.flow3d.grid import Grid3D, surface_distance
from squidflow.geometry import build_geometry
from squidflow.transport3d import build_grid, simulate3d

SLOT = str(Path(__file__).parent / "data" / "slot.toml")
DEPTH, TIP, R_EFF, R, R_P, K = 50.0, 30.0, 14.25, 15.0, 1.0, 20.0
CENTRE = np.array([260.0, 50.0])


def tip_config(spacing: float = 8.0, tip: float = TIP, **extra):
    return load_config("paper", overrides={"geometry.file": SLOT, "flow.depth": DEPTH,
                                           "discretisation3d.spacing": spacing,
                                           "discretisation3d.cylinder_height": tip, **extra})


@pytest.fixture(scope="module")
def tipped():
    return build_flow3d(tip_config(), cache=False)


def _mean_inflow_speed(flow) -> float:
    return inlet_flux_3d(flow.surface) / (100.0 * DEPTH)


def _solid_distance(p, radius: float = R, tip: float = TIP):
    """Distance from points (..., 3) to the capped cylinder d ≤ radius, z ≤ tip (0 inside)."""
    dr = np.maximum(np.hypot(p[..., 0] - CENTRE[0], p[..., 1] - CENTRE[1]) - radius, 0.0)
    return np.hypot(dr, np.maximum(p[..., 2] - tip, 0.0))


def _inside_solid(p, radius: float = R, tip: float = TIP):
    return (np.hypot(p[..., 0] - CENTRE[0], p[..., 1] - CENTRE[1]) < radius) & (p[..., 2] < tip)


# --------------------------------------------------------------------------- the discretisation
def test_the_capped_cylinder_has_its_side_its_cap_and_whole_plates():
    cs = build_surface(tip_config())
    assert cs.cylinder_height == TIP and cs.cylinder_top == TIP
    c = cs.counts()
    assert c["cylinder"]["area_um2"] == pytest.approx(2 * np.pi * R_EFF * TIP, rel=1e-12)
    assert c["cap"]["area_um2"] == pytest.approx(np.pi * R_EFF ** 2, rel=1e-12)
    side = cs.surface.force_points[cs.kind_mask("cylinder")]
    cap = cs.surface.force_points[cs.kind_mask("cap")]
    assert side[:, 2].max() < TIP and np.all(cap[:, 2] == TIP)
    assert np.hypot(*(cap[:, :2] - CENTRE).T).max() < R_EFF
    areas = {p.name: cs.surface.weights[np.isin(cs.surface.nearest, np.arange(cs.n_force)[p.force])].sum()
             for p in cs.parts if p.kind == "plate"}
    # the bottom plate: the slot minus the post's disc; the top plate: the whole slot (no hole above the tip);
    # both to within the quadrature cells cut by the edges (h_f/4 = 2 µm), as the spanning plates
    assert areas["plate bottom"] == pytest.approx(400 * 100 - np.pi * R_EFF ** 2, rel=2e-3)
    assert areas["plate top"] == pytest.approx(400 * 100, rel=2e-3)
    assert areas["plate top"] - areas["plate bottom"] == pytest.approx(np.pi * R_EFF ** 2, rel=0.05)
    top = cs.surface.force_points[[p for p in cs.parts if p.name == "plate top"][0].force]
    assert np.any(np.hypot(*(top[:, :2] - CENTRE).T) < R_EFF)  # force points above the tip
    assert np.all(np.bincount(cs.surface.nearest, minlength=cs.n_force) > 0)
    # spanning (the default, 0): no cap, the cylinder over the whole depth
    span = build_surface(tip_config(tip=0.0))
    assert span.cylinder_height is None and "cap" not in span.counts()
    assert span.counts()["cylinder"]["area_um2"] == pytest.approx(2 * np.pi * R_EFF * DEPTH, rel=1e-12)


@pytest.mark.parametrize("tip", [DEPTH, 60.0, 15.9, 1.0])
def test_a_bad_height_raises_naming_the_key(tip):
    # allowed: 0, or 2 h_f = 16 µm ≤ L < h = 50 µm
    with pytest.raises(ValueError, match=rf"^discretisation3d\.cylinder_height: got {tip!r} µm; allowed: 0 .*"
                                         r"\(16 µm\).* 50 µm$"):
        build_surface(tip_config(tip=tip))
    with pytest.raises(ValueError, match="discretisation3d.cylinder_height"):
        cavity_surface(build_geometry(tip_config()), DEPTH, 8.0, 4, cylinder_height=tip)


@pytest.mark.parametrize("tip", [-5.0, float("nan")])
def test_a_negative_height_is_a_config_error(tip):
    with pytest.raises(ConfigError, match="cylinder_height"):
        tip_config(tip=tip)


def test_the_edge_heights_are_allowed():
    geom = build_geometry(tip_config())
    assert cavity_surface(geom, DEPTH, 8.0, 4, cylinder_height=16.0).cylinder_height == 16.0
    assert cavity_surface(geom, DEPTH, 8.0, 4, cylinder_height=49.9).cylinder_height == 49.9


def test_the_slip_is_tapered_at_the_plate_and_the_tip():
    cs = build_surface(tip_config())
    from squidflow.flow3d.boundary import cilia_boundary

    b = cilia_boundary(cs, 8.0)
    assert np.abs(b[cs.kind_mask("cap")]).max() == 0.0  # no slip on the cap
    p = cs.surface.force_points[cs.kind_mask("cylinder")]
    speed = np.linalg.norm(b[cs.kind_mask("cylinder")], axis=1)
    theta = np.arctan2(p[:, 1] - CENTRE[1], p[:, 0] - CENTRE[0])
    want = np.abs(slip_profile(theta, np.pi)) * np.clip(np.minimum(p[:, 2], TIP - p[:, 2]) / 8.0, 0.0, 1.0)
    np.testing.assert_allclose(speed, want, rtol=1e-12, atol=1e-15)
    assert slip_taper(np.array([0.0, 4.0, 15.0, 26.0, 30.0]), TIP, 8.0).tolist() == [0.0, 0.5, 1.0, 0.5, 0.0]


# --------------------------------------------------------------------------- the default stays as it was
def test_the_default_spanning_flow_keeps_its_forces_and_a_height_is_another_flow(tmp_path):
    # the slot of test_bacteria.py (depth 32 µm, h_f = 12 µm) as solved without cylinder_height: its tractions
    # (to 1e-9 against another BLAS's rounding).  Its key is not pinned: the geometry hash holds the geometry
    # file's path, which differs between checkouts.
    cfg = load_config("paper", overrides={"geometry.file": SLOT, "flow.depth": 32.0,
                                          "discretisation3d.spacing": 12.0})
    assert cfg["discretisation3d.cylinder_height"] == 0.0
    f = build_flow3d(cfg, cache=False)
    np.testing.assert_allclose(np.abs(f.cilia.forces).sum(), 118.87843557905667, rtol=1e-9)
    np.testing.assert_allclose(np.abs(f.inlet.forces).sum(), 2660.021618064916, rtol=1e-9)
    np.testing.assert_allclose(f.inlet.forces[0], [-0.23778474023334564, 5.920956932768127, 0.06947116375036506],
                               rtol=1e-9)
    # a height is another flow, cached apart
    a = build_flow3d(tip_config(spacing=12.0), cache_dir=tmp_path)
    b = build_flow3d(tip_config(spacing=12.0), cache_dir=tmp_path)
    c = build_flow3d(tip_config(spacing=12.0, tip=36.0), cache_dir=tmp_path)
    assert a.cache_status.startswith("miss") and b.cache_status == "hit" and c.cache_status.startswith("miss")
    assert len({a.key, c.key, build_flow3d(tip_config(spacing=12.0, tip=0.0), cache=False).key}) == 3


# --------------------------------------------------------------------------- the solved slot with a tip
def test_no_slip_on_the_cap_and_the_plates(tipped, rng):
    U = _mean_inflow_speed(tipped)
    n = 400
    plate = np.c_[rng.uniform(16, 384, n), rng.uniform(8, 92, n), np.zeros(n)]
    bottom = plate[np.hypot(plate[:, 0] - 260, plate[:, 1] - 50) > R_EFF + 8]
    top = np.r_[plate, np.c_[CENTRE + rng.uniform(-25, 25, (100, 2)), np.zeros(100)]] + [0, 0, DEPTH]
    # the cap, up to one h_f/2 + ε (8 µm) from its rim, where the side meets it
    r, th = np.sqrt(rng.uniform(0, 1, 300)) * (R_EFF - 4.0), rng.uniform(-np.pi, np.pi, 300)
    cap = np.c_[CENTRE[0] + r * np.cos(th), CENTRE[1] + r * np.sin(th), np.full(300, TIP)]
    # rules: the plates as the spanning ones (test_cavity.py): max 5 %, median 1 % of the mean inflow speed;
    # the cap, a coarser surface (17 force points): max 8 %, median 4 %; v_c: max 3 % of U_C on the cap (the
    # slip is tapered to 0 at the tip)
    for name, pts, bound in (("bottom plate", bottom, (0.05, 0.01)), ("top plate", top, (0.05, 0.01)),
                             ("cap", cap, (0.08, 0.04))):
        err = np.linalg.norm(tipped.inlet.velocity(pts), axis=1) / U
        print(f"no slip, {name}: max {err.max():.4f}, median {np.median(err):.4f} of the mean inflow speed")
        assert err.max() < bound[0] and np.median(err) < bound[1], (name, err.max(), np.median(err))
    e_c = np.linalg.norm(tipped.cilia.velocity(cap), axis=1)
    print(f"no slip, cap, v_c: max {e_c.max():.4f} U_C")
    assert e_c.max() < 0.03


def test_the_side_carries_the_tapered_slip(tipped, rng):
    th = rng.uniform(-np.pi, np.pi, 300)
    z = rng.uniform(2.0, TIP - 2.0, 300)
    pts = np.c_[CENTRE[0] + R_EFF * np.cos(th), CENTRE[1] + R_EFF * np.sin(th), z]
    # the taper (δ = 16 µm from the plate and from the tip at 30 µm) is a tent, 15/16 at its peak z = 15 µm
    want = (slip_profile(th, np.pi) * slip_taper(z, TIP, 16.0))[:, None] * np.c_[-np.sin(th), np.cos(th), 0 * th]
    err = np.linalg.norm(tipped.cilia.velocity(pts) - want, axis=1)
    print(f"slip on the capped post: max {err.max():.4f}, median {np.median(err):.4f} U_C")
    # rule: max 20 % (the largest errors at the tent's kink, within one 7.5 µm force cell), median 3 % of U_C
    assert err.max() < 0.2 and np.median(err) < 0.03, (err.max(), np.median(err))


def test_flux_is_conserved_along_the_slot_and_over_the_tip(tipped):
    q = inlet_flux_3d(tipped.surface)
    for x in (5.0, 120.0, 200.0, 260.0, 340.0, 395.0):
        fb = section_flux(tipped.inlet.velocity, (x, 100.0), (x, 0.0), DEPTH) / q
        fc = section_flux(tipped.cilia.velocity, (x, 100.0), (x, 0.0), DEPTH) / q
        print(f"flux at x = {x:g} µm: v_b {fb:.4f}, v_c {fc:.2e} of the inflow")
        assert fb == pytest.approx(1.0, abs=0.01), (x, fb)
        # v_c carries no net flux: 1e-3 of the inflow away from the post (as test_cavity.py); the section
        # through the post's axis (x = 260 µm) cuts the cilia's swirl and the surface, 1e-2 there
        assert abs(fc) < (1e-2 if x == 260.0 else 1e-3), (x, fc)


def test_the_flow_passes_over_the_tip(tipped):
    U = _mean_inflow_speed(tipped)
    z = np.linspace(TIP + 4.0, DEPTH - 4.0, 6)
    over = np.c_[np.full(6, CENTRE[0]), np.full(6, CENTRE[1]), z]
    u = tipped.inlet.velocity(over)
    print("v_b over the tip's centre / U:", (u[:, 0] / U).round(3).tolist())
    # rule: the breathing flow crosses the post's axis above the tip downstream at more than half the mean inflow
    # speed in the middle of the gap, and at least 10 % of it next to the cap and the plate
    assert np.all(u[:, 0] > 0.1 * U) and u[2:4, 0].min() > 0.5 * U
    assert np.abs(u[:, 1]).max() < 0.05 * U
    # and the flux through the gap above the tip, over the disc's width, is a share of the inflow
    yy, zz = np.meshgrid(np.linspace(CENTRE[1] - R_EFF, CENTRE[1] + R_EFF, 15), np.linspace(TIP, DEPTH, 11))
    gap = np.c_[np.full(yy.size, CENTRE[0]), yy.ravel(), zz.ravel()]
    share = np.trapezoid(np.trapezoid(tipped.inlet.velocity(gap)[:, 0].reshape(yy.shape), zz[:, 0], axis=0),
                         yy[0]) / inlet_flux_3d(tipped.surface)
    print(f"flux over the tip: {share:.4f} of the inflow")
    assert share > 0.05


def test_surface_distance_measures_to_the_capped_cylinder(tipped):
    pts = np.array([[260.0, 50.0, 40.0],   # above the cap's centre: 10 µm to the cap, 10 to the top plate
                    [260.0, 50.0, 33.0],   # 3 µm above the cap
                    [260.0 + R_EFF + 3.0, 50.0, 34.0],  # beside and above the rim: 5 µm to the rim
                    [260.0 + R_EFF + 2.0, 50.0, 15.0],  # beside the side: 2 µm
                    [260.0, 50.0, 15.0]])  # inside the solid
    d = surface_distance(tipped, pts)
    np.testing.assert_allclose(d, [10.0, 3.0, 5.0, 2.0, 0.0], atol=1e-9)


# --------------------------------------------------------------------------- bacteria
def bacteria_config(**extra):
    return tip_config(spacing=12.0, **{"transport3d.grid_spacing": 4.0, "transport3d.grid_nz": 9,
                                       "transport3d.grid_margin": 8.0, **extra})


@pytest.fixture(scope="module")
def tipped_bacteria():
    cfg = bacteria_config()
    flow = build_flow3d(cfg)
    return cfg, flow, build_grid(cfg, flow)


def plug(grid: Grid3D, direction) -> Grid3D:
    values = np.zeros_like(grid.values)
    values[..., :3] = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    return dataclasses.replace(grid, values=values, key="plug")


def test_the_push_is_along_the_normal_of_the_capped_cylinder():
    from squidflow.transport3d import integrator as I3

    c, r = np.array([[260.0, 50.0]]), np.array([R + R_P])
    none = (np.zeros((0, 4)), np.zeros((0, 2)))

    def push(p, tip=TIP):
        return np.array(I3.contact3d(*p, K, c, r, np.array([tip]), R_P, DEPTH, *none))

    s = 0.3 / np.sqrt(2.0)  # 0.3 µm from the rim along the diagonal
    cases = [((260.0, 50.0, TIP + 0.2), (0.0, 0.0, K * 0.8)),           # over the cap: up, k (R_p − 0.2)
             ((260.0, 50.0, TIP + 1.5), (0.0, 0.0, 0.0)),               # beyond the reach
             ((260.0 + R + s, 50.0, TIP + s), (K * 0.7 / np.sqrt(2), 0.0, K * 0.7 / np.sqrt(2))),  # the rim
             ((260.0 + R - 3.0, 50.0, TIP - 1.0), (0.0, 0.0, K * 2.0)),  # inside, nearer the cap: up
             ((260.0 + R - 1.0, 50.0, TIP - 3.0), (K * 2.0, 0.0, 0.0)),  # inside, nearer the side: out
             ((260.0 + R + 0.4, 50.0, 10.0), (K * 0.6, 0.0, 0.0))]       # beside the side below the tip
    for p, want in cases:
        np.testing.assert_allclose(push(p), want, atol=1e-9, err_msg=str(p))
    # a cylinder spanning the depth (inf) pushes radially at every height, as before the tips
    np.testing.assert_allclose(push((260.0 + R - 3.0, 50.0, TIP - 1.0), np.inf), (K * 4.0, 0.0, 0.0), atol=1e-9)


def test_contact_holds_bacteria_off_the_side_below_the_tip(tipped_bacteria):
    cfg, flow, grid = tipped_bacteria
    g = plug(grid, (1.0, 0.0, 0.0))

    def closest(k):
        res = simulate3d(cfg, flow, grid=g, params={"U_C": 10.0, "U_B": 0.0, "Y0": 30.0}, heights=[0.3],
                         contact_k=k)
        return np.hypot(res.positions[..., 0] - 260.0, res.positions[..., 1] - 50.0).min() - R

    held, free = closest(K), closest(0.0)
    print("below the tip, least distance to the side with k = 20:", held, "with k = 0:", free)
    assert held == pytest.approx(R_P - 10.0 / K, abs=5e-3)  # as the spanning post (test_bacteria.py)
    assert free < 0.0


def test_contact_holds_bacteria_off_the_cap_and_without_it_they_go_in(tipped_bacteria):
    cfg, flow, grid = tipped_bacteria
    # a plug flow of 10 µm/s straight down from z = 45 µm on the line through the post's axis (Y0 = 0): the
    # points over the disc land on the cap, the others pass beside the post to the bottom plate
    g = plug(grid, (0.0, 0.0, -1.0))

    def run(k):
        res = simulate3d(cfg, flow, grid=g, params={"U_C": 10.0, "U_B": 0.0, "Y0": 0.0}, heights=[0.9],
                         contact_k=k, cycles=20.0)  # 6.7 s: 67 µm down
        assert np.all(res.starts[:, 0] == 260.0) and np.all(res.starts[:, 2] == 45.0)
        return res.positions

    held, free = run(K), run(0.0)
    over = np.hypot(held[..., 0] - 260.0, held[..., 1] - 50.0) < R
    print("rest height over the cap with k = 20:", held[..., 2][over].min() - TIP,
          "inside with k = 0:", _inside_solid(free).any())
    assert over[:, 0].sum() >= 10
    assert not _inside_solid(held).any()  # never in the solid
    # over the cap a bacterium rests where k (R_p − (z − L)) balances the 10 µm/s down: 0.5 µm above the cap
    np.testing.assert_allclose(held[over[:, 0], -1, 2] - TIP, R_P - 10.0 / K, atol=1e-3)
    beside = ~over[:, 0]
    np.testing.assert_allclose(held[beside, -1, 2], R_P - 10.0 / K, atol=1e-3)  # those beside it on the plate
    assert _inside_solid(free).any()  # without the push the plug carries them through the cap


def test_zone_times_match_a_dense_sampled_3d_indicator(tipped_bacteria):
    cfg, flow, grid = tipped_bacteria
    # a 10 µm margin: above the tip the zone ends 10 µm over the cap (z = 40 µm), below the plate at 50 µm
    cfg = bacteria_config(**{"metrics.zone_margin": 10.0})
    res = simulate3d(cfg, flow, grid=grid, output_interval=1e-3, heights=[0.5, 0.7, 0.9],
                     params={"Y0": 40.0, "U_C": 200.0})
    dt = 1e-3
    flags = _solid_distance(res.positions) <= 10.0
    flags2d = np.hypot(res.positions[..., 0] - 260.0, res.positions[..., 1] - 50.0) <= R + 10.0
    assert flags.any() and not flags.all()
    assert (flags2d & ~flags).any()  # paths over the tip that the (x, y) rule would count
    print("samples in the 3D zone:", int(flags.sum()), "in the (x, y) zone:", int(flags2d.sum()))
    for b in range(len(res.starts)):
        flips = np.flatnonzero(flags[b, 1:] != flags[b, :-1])
        ev = res.events[b][1:] if flags[b, 0] else res.events[b]
        assert len(ev) == len(flips), b
        # each crossing lies between the two samples whose indicator differs
        assert np.all(ev >= res.times[flips] - 1e-12) and np.all(ev <= res.times[flips + 1] + 1e-12)
        assert abs(res.total_s[b] - flags[b].sum() * dt) <= (len(flips) + 1) * dt


def test_flow_dims_3_writes_a_capped_cavity(tmp_path):
    pytest.importorskip("meshio")
    import json

    import meshio

    from squidflow.cli import main
    from squidflow.export.vtk3d import KINDS

    out = tmp_path / "tips3d"
    rc = main(["flow", "--dims", "3", "--geometry", SLOT, "--set", f"flow.depth={DEPTH}", "--set",
               "discretisation3d.spacing=12", "--set", f"discretisation3d.cylinder_height={TIP}", "--set",
               "discretisation3d.grid_spacing=20", "--set", "discretisation3d.grid_nz=5", "--out", str(out)])
    assert rc == 0
    summary = json.loads((out / "flow3d.json").read_text())
    assert summary["parts"]["cap"]["area_um2"] == pytest.approx(np.pi * R_EFF ** 2, rel=1e-12)
    kinds = meshio.read(out / "surface3d.vtu").point_data["kind"]
    assert (kinds == KINDS.index("cap")).sum() == summary["parts"]["cap"]["force"] > 0
    assert main(["flow", "--dims", "3", "--geometry", SLOT, "--set", f"flow.depth={DEPTH}", "--set",
                 f"discretisation3d.cylinder_height={DEPTH}", "--out", str(tmp_path / "x")]) == 2


def test_the_sampled_fields_hold_the_fluid_above_the_tip(tipped):
    from squidflow.export.vtk3d import field3d_mesh
    from squidflow.flow3d import fluid_mask, sample_grid, sample_plane

    x = np.array([CENTRE[0] - 40.0, CENTRE[0]])
    y = np.array([CENTRE[1]])
    # the disc's centre is solid below the tip and fluid above it; the point beside the post is fluid at both
    assert fluid_mask(tipped, x, y, 0.5 * TIP).tolist() == [[True, False]]
    assert fluid_mask(tipped, x, y, 0.5 * (TIP + DEPTH)).tolist() == [[True, True]]
    below, _ = sample_plane(tipped, x, y, 0.5 * TIP)
    above, _ = sample_plane(tipped, x, y, 0.5 * (TIP + DEPTH))
    assert np.isnan(below[0, 1]).all() and np.isfinite(above).all()
    grid = sample_grid(tipped, 10.0, 11)  # levels every 5 µm: 35–50 µm are above the tip
    j = int(np.argmin(np.abs(grid.y - CENTRE[1])))
    i = int(np.argmin(np.abs(grid.x - CENTRE[0])))
    col = np.isfinite(grid.v_c[:, j, i, 0])
    assert col.tolist() == (grid.z > TIP).tolist()  # solid up to the cap, fluid above it
    pytest.importorskip("meshio")
    mesh = field3d_mesh(grid, U_B=125.0, U_C=600.0)
    over = (np.hypot(mesh.points[:, 0] - CENTRE[0], mesh.points[:, 1] - CENTRE[1]) < R_EFF - 5.0)
    assert over.any() and (mesh.points[over, 2] > TIP).all()  # the VTK cells over the disc lie above the cap
