"""The cell sum (squidflow.mrs3d.cells): near cells exact, far cells as one Stokeslet at their centroid.

A rectangular duct's NEAREST surface carries two smooth force fields; the cell
sum is compared with the direct sum over every quadrature point at targets
inside the duct, from next to its wall to its axis.
"""

from __future__ import annotations

import numpy as np
import pytest

from squidflow.mrs3d import Solution, surfaces
from squidflow.mrs3d.cells import CellSum

EPS = 0.04


@pytest.fixture(scope="module")
def duct_fields():
    s = surfaces.duct(2.0, 0.5, 0.5, 0.125, 4)  # force spacing 0.125, 4 × 4 quadrature points per cell
    p = s.force_points
    f1 = np.c_[np.sin(p[:, 0]), np.cos(2 * p[:, 1]), p[:, 2] * np.cos(p[:, 0])]
    f2 = np.c_[p[:, 1] ** 2, np.sin(3 * p[:, 2]), np.ones(len(p))]
    sols = tuple(Solution(p, f, EPS, s.quadrature, s.weights, s.nearest) for f in (f1, f2))
    rng = np.random.default_rng(4)
    targets = np.c_[rng.uniform(-1.5, 1.5, 400), rng.uniform(-0.48, 0.48, 400), rng.uniform(-0.48, 0.48, 400)]
    direct = np.concatenate([sol.velocity(targets) for sol in sols], axis=1)
    return s, sols, targets, direct


def _error(cells, targets, direct):
    return np.abs(cells.velocity(targets) - direct).max() / np.abs(direct).max()


def test_a_radius_beyond_the_surface_is_the_direct_sum(duct_fields):
    s, sols, targets, direct = duct_fields
    assert _error(CellSum.from_solutions(sols, 100.0), targets, direct) < 1e-12


def test_the_far_cells_error_falls_fast_with_the_radius(duct_fields):
    """Measured: 3.5e-4, 4.2e-5 and 5.7e-6 of the largest speed at 1, 2 and 4 cell diameters (about 8× per
    doubling: the error of the second-order expansion, O(a³/R²) summed over the surface beyond R)."""
    s, sols, targets, direct = duct_fields
    errs = [_error(CellSum.from_solutions(sols, k), targets, direct) for k in (1, 2, 4)]
    print("cell-sum error at 1, 2, 4 cell diameters:", ", ".join(f"{e:.2g}" for e in errs))
    assert errs[0] < 1e-3
    assert errs[0] / errs[1] > 5 and errs[1] / errs[2] > 5
    assert _error(CellSum.from_solutions(sols, 1e-9), targets, direct) > errs[0]  # every cell far: worse


def test_fields_side_by_side_equal_each_alone(duct_fields):
    s, sols, targets, direct = duct_fields
    both = CellSum.from_solutions(sols, 2.0).velocity(targets)
    for k, sol in enumerate(sols):
        alone = CellSum.from_solutions((sol,), 2.0).velocity(targets)
        np.testing.assert_allclose(both[:, 3 * k:3 * k + 3], alone, rtol=0, atol=1e-14 * np.abs(alone).max())


def test_bad_arguments_name_themselves(duct_fields):
    s, sols, targets, direct = duct_fields
    with pytest.raises(ValueError, match="near"):
        CellSum.from_solutions(sols, 0.0)
    with pytest.raises(ValueError, match="solutions"):
        CellSum.from_solutions((), 1.0)
    other = Solution(sols[0].force_points, sols[0].forces, 2 * EPS, s.quadrature, s.weights, s.nearest)
    with pytest.raises(ValueError, match="different surfaces"):
        CellSum.from_solutions((sols[0], other), 1.0)
