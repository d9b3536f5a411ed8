"""The point sets of squidflow.mrs3d.surfaces and the exact solutions of squidflow.mrs3d.exact."""

from __future__ import annotations

import numpy as np
import pytest

import squidflow.mrs3d as mrs3d
from squidflow.mrs3d import exact, surfaces


# --------------------------------------------------------------------------- surfaces
@pytest.mark.parametrize("n", [1, 3, 10])
def test_cube_sphere_points_lie_on_the_sphere_and_areas_sum_to_its_area(n):
    pts, w = surfaces.cube_sphere(n, radius=2.5, centre=(1.0, -2.0, 0.5))
    assert pts.shape == (6 * n * n, 3)
    np.testing.assert_allclose(np.linalg.norm(pts - [1.0, -2.0, 0.5], axis=1), 2.5, rtol=1e-14)
    assert abs(w.sum() - 4 * np.pi * 2.5 ** 2) < 1e-12 * w.sum()
    assert (w > 0).all()
    # the equiangular cells are nearly equal: largest / smallest area below 1.5 (measured 1.30 at n = 10, 1.39 at 40)
    assert w.max() / w.min() < 1.5
    assert len(np.unique(pts.round(12), axis=0)) == len(pts)


def test_sphere_nearest_neighbours_are_the_parent_cells():
    """With n_quadrature = k n_force every quadrature cell lies in one force cell, whose centre is nearest."""
    s = surfaces.sphere(4, 12)
    assert np.bincount(s.nearest).tolist() == [9] * 96
    np.testing.assert_allclose(s.cell_areas().sum(), 4 * np.pi, rtol=1e-14)
    assert s.force_spacing == pytest.approx(np.sqrt(4 * np.pi / 96))


def test_rectangle_areas_and_cells():
    s = surfaces.rectangle((0.0, 0.0, 1.0), (2.0, 0.0, 0.0), (0.0, 1.0, 1.0), 4, 3, 2)
    assert s.force_points.shape == (12, 3) and s.quadrature.shape == (48, 3)
    assert s.area == pytest.approx(2.0 * np.sqrt(2.0))
    assert np.bincount(s.nearest).tolist() == [4] * 12


def test_square_patch_is_graded_and_its_quadrature_follows_the_cells():
    s = surfaces.square_patch(10.0, 20, 4, grading=4.0, centre=(0.0, 0.0, -1.0))
    assert s.area == pytest.approx(400.0)
    assert np.all(s.force_points[:, 2] == -1.0) and np.all(s.quadrature[:, 2] == -1.0)
    x = np.unique(s.force_points[:, 0])
    gaps = np.diff(x)
    assert gaps.max() / gaps.min() > 10  # measured 18.3 (cosh 4 ≈ 27 in the limit of many points)
    assert np.bincount(s.nearest).tolist() == [16] * 400  # each force cell owns its own k² points
    # the cell areas are the rectangles between coordinate midpoints
    cuts = np.r_[-10.0, 0.5 * (x[1:] + x[:-1]), 10.0]
    widths = np.diff(cuts)
    np.testing.assert_allclose(np.sort(s.cell_areas()), np.sort(np.outer(widths, widths).ravel()), rtol=1e-12)
    uniform = surfaces.square_patch(1.0, 4, 1)
    np.testing.assert_allclose(np.unique(uniform.force_points[:, 0]), [-0.75, -0.25, 0.25, 0.75])


def test_duct_is_closed_with_six_parts():
    s = surfaces.duct(1.0, 1.0, 0.5, 0.25, 2)
    assert s.area == pytest.approx(2 * (2 * 2 + 2 * 1 + 2 * 1))
    assert sorted(np.unique(s.part).tolist()) == list(range(6))
    assert np.allclose(s.force_points[s.in_part(4), 0], -1.0) and np.allclose(s.force_points[s.in_part(5), 0], 1.0)
    assert np.allclose(np.abs(s.force_points[s.part <= 1, 1]), 1.0)
    assert np.allclose(np.abs(s.force_points[(s.part == 2) | (s.part == 3), 2]), 0.5)
    # every quadrature point belongs to a force point of its own face
    assert np.array_equal(s.part[s.nearest], np.repeat(np.arange(6), np.bincount(s.part[s.nearest])))


def test_join_keeps_each_parts_nearest_neighbours():
    """A wall quadrature point right under a sphere's force point still takes a wall traction."""
    sph = surfaces.sphere(2, 4, radius=1.0, centre=(0.0, 0.0, 1.05))
    wall = surfaces.square_patch(3.0, 3, 4)  # coarse: its nearest force point is 1 away
    s = surfaces.join(sph, wall)
    assert s.part.tolist() == [0] * 24 + [1] * 9
    assert np.array_equal(s.part[s.nearest], np.r_[np.zeros(96, int), np.ones(144, int)])
    from squidflow.mrs3d.nearest import nearest_force_points

    pooled = nearest_force_points(s.force_points, s.quadrature)
    assert (s.part[pooled[96:]] == 0).any()  # pooling both bodies would mix them
    solved = mrs3d.solve(s.force_points, np.zeros((33, 3)), 0.05, quadrature=s.quadrature, weights=s.weights,
                         nearest=s.nearest)
    assert np.abs(solved.forces).max() < 1e-12


# --------------------------------------------------------------------------- exact solutions
def test_sphere_velocity_is_rigid_on_the_sphere_and_divergence_free():
    U = np.array([0.3, -1.0, 0.5])
    pts, _ = surfaces.cube_sphere(3)
    np.testing.assert_allclose(exact.sphere_velocity(pts, 1.0, U), np.tile(U, (len(pts), 1)), atol=1e-14)
    x = 2.0 * pts
    h = 1e-5
    div = sum((exact.sphere_velocity(x + h * e, 1.0, U)[:, k] - exact.sphere_velocity(x - h * e, 1.0, U)[:, k])
              / (2 * h) for k, e in enumerate(np.eye(3)))
    assert np.abs(div).max() < 1e-9


def test_wall_series_limits():
    """Far from the wall Faxén → 1 + 9/16 λ and Brenner → 1 + 9/8 λ (the method of reflections)."""
    lam = 1e-4
    assert exact.faxen_parallel(lam) == pytest.approx(1 + 9 / 16 * lam, rel=1e-8)
    assert exact.brenner_normal(lam) == pytest.approx(1 + 9 / 8 * lam, rel=1e-7)
    # Brenner's (1961) table: α = 0.5, 1, 2 (d/a = cosh α = 1.1276, 1.5431, 3.7622) → 9.252, 3.036, 1.413
    for alpha, want in ((0.5, 9.252), (1.0, 3.036), (2.0, 1.413)):
        assert exact.brenner_normal(1 / np.cosh(alpha)) == pytest.approx(want, abs=6e-4)


def test_duct_series_solves_the_poisson_problem():
    a, b, G = 1.0, 0.5, 2.0
    y, z = np.meshgrid(np.linspace(-0.6, 0.6, 7), np.linspace(-0.45, 0.45, 7), indexing="ij")
    h = 1e-3

    def u(y, z):  # Δ of the truncated series converges like 1/terms (the Fourier series of 1): many terms
        return exact.duct_velocity(y, z, a, b, G, terms=4000)

    lap = (u(y + h, z) + u(y - h, z) + u(y, z + h) + u(y, z - h) - 4 * u(y, z)) / h ** 2
    np.testing.assert_allclose(lap, -G, atol=1e-4)  # measured 1.0e-6
    edge = np.linspace(-1, 1, 11)
    assert np.abs(exact.duct_velocity(edge * a, b, a, b, G)).max() < 1e-15
    assert np.abs(exact.duct_velocity(a, edge * b, a, b, G)).max() < 1e-15
    n = 120  # the midpoint rule: relative error (h²/24) G A / Q ≈ 2e-4
    ys = ((np.arange(n) + 0.5) / n * 2 - 1) * a
    zs = ((np.arange(n // 2) + 0.5) / (n // 2) * 2 - 1) * b
    flux = exact.duct_velocity(ys[:, None], zs[None, :], a, b, G).sum() * (2 * a / n) * (2 * b / (n // 2))
    assert flux == pytest.approx(exact.duct_flux(a, b, G), rel=1e-3)
    # a wide duct tends to plane Poiseuille flow between z = ±b: u = G (b² − z²)/2
    assert exact.duct_velocity(0.0, 0.0, 50.0, 1.0) == pytest.approx(0.5, rel=1e-5)


def test_cylinder_area_and_mirror_symmetry():
    import numpy as np
    from scipy.spatial import cKDTree

    from squidflow.mrs3d import surfaces as _s

    c = _s.cylinder((3.0, -1.0), 2.0, 0.0, 5.0, 12, 5, 4)
    assert len(c.force_points) == 60 and len(c.quadrature) == 60 * 16
    assert c.area == pytest.approx(2 * np.pi * 2.0 * 5.0, rel=1e-12)
    r = np.hypot(c.quadrature[:, 0] - 3.0, c.quadrature[:, 1] + 1.0)
    np.testing.assert_allclose(r, 2.0, rtol=1e-12)
    mirror = c.force_points * [-1.0, 1.0, 1.0] + [6.0, 0.0, 0.0]  # x -> 2 c_x - x
    assert cKDTree(c.force_points).query(mirror)[0].max() < 1e-12
    assert np.all(np.bincount(c.nearest, minlength=60) == 16)


@pytest.mark.parametrize("radius, spacing, k", [(14.25, 8.0, 4), (14.25, 12.0, 4), (50.0, 8.0, 3), (3.0, 12.0, 4),
                                                (14.25, 8.0, 1)])
def test_disc_area_weights_cells_and_mirror_symmetry(radius, spacing, k):
    from scipy.spatial import cKDTree

    c = np.array([3.0, -1.0])
    d = surfaces.disc(c, radius, 7.5, spacing, k)
    # the weights are the sub-cells' exact areas: they sum to πa² to rounding, all positive, all in the disc
    assert d.area == pytest.approx(np.pi * radius ** 2, rel=1e-12)
    assert (d.weights > 0).all()
    r = np.hypot(*(d.quadrature[:, :2] - c).T)
    assert r.max() < radius and np.all(d.quadrature[:, 2] == 7.5) and np.all(d.force_points[:, 2] == 7.5)
    # every force point owns k² quadrature points of its own cell (k for the centre cell's rings, k² ring cells);
    # a cell's force point is the nearest of all to its quadrature points' weighted centroid
    n = len(d.force_points)
    counts = np.bincount(d.nearest, minlength=n)
    assert counts.min() >= 1 and np.all(counts[1:] == k * k)
    cen = np.array([np.average(d.quadrature[d.nearest == i, :2], axis=0, weights=d.weights[d.nearest == i])
                    for i in range(n)])
    assert np.array_equal(cKDTree(d.force_points[:, :2]).query(cen)[1], np.arange(n))
    # the cells are about h_f: √(cell area) within [0.6, 1.3] h_f (the centre cell is h_f² when r₀ < a)
    side = np.sqrt(d.cell_areas())
    if radius > spacing / np.sqrt(np.pi):
        assert side[0] == pytest.approx(spacing, rel=1e-12)
        assert side.min() > 0.6 * spacing and side.max() < 1.3 * spacing, (side.min(), side.max())
    else:
        assert n == 1
    mirror = d.force_points * [-1.0, 1.0, 1.0] + [2 * c[0], 0.0, 0.0]  # x -> 2 c_x - x
    assert cKDTree(d.force_points).query(mirror)[0].max() < 1e-12
