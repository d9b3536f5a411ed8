"""Grid evaluator: accuracy gates at reduced size, exact fallback, cache."""

from __future__ import annotations

import numpy as np
import pytest

from squidflow import checks
from squidflow.flow import build_flow
from squidflow.config import load_config
from squidflow.fields import GridEvaluator, basis, make_evaluator


@pytest.fixture(scope="module")
def grid10(cfg10, flow10):
    return make_evaluator("grid", flow10, cfg10)


def test_velocity_gate_random_points_and_trajectories(cfg10, flow10, grid10):
    res = checks.evaluator_point_check(cfg10, flow=flow10, grid=grid10, n_points=3000)
    assert res["n_points"] == 3000
    assert res["passed"], res
    assert res["max_rel_error"] <= 1e-4


def test_nominal_metric_gate(cfg10, flow10, grid10):
    res = checks.evaluator_nominal_check(cfg10, flow=flow10, grid=grid10)
    assert res["passed"], res
    assert res["rule"] == "0.5 %"


def test_random_set_gate(cfg10, flow10, grid10):
    res = checks.evaluator_random_check(cfg10, flow=flow10, grid=grid10, n_sets=8)
    assert res["failures"] == 0
    assert res["passed"], res


def test_direct_evaluator_is_the_reference_path(flow10, cfg10, rng):
    """flow.evaluator = "direct" evaluates exactly the basis fields of the solve."""
    de = make_evaluator("direct", flow10, cfg10)
    pts = checks.cavity_points(flow10.geometry, 500, 0.5, rng)
    c, b = basis(de, pts)
    ref_c, ref_b = flow10.basis_velocity(pts)
    scale = max(np.abs(ref_c).max(), np.abs(ref_b).max())
    assert np.abs(c - ref_c).max() < 1e-12 * scale
    assert np.abs(b - ref_b).max() < 1e-12 * scale


def test_outside_the_grids_falls_back_to_the_exact_sum(flow10, cfg10, grid10):
    de = make_evaluator("direct", flow10, cfg10)
    beyond = np.array([[0.0, 1e5], [-3e4, -2e4], [2e4, 700.0]])  # outside the far grid too
    gc, gb = basis(grid10, beyond)
    dc, db = basis(de, beyond)
    np.testing.assert_array_equal(gc, dc)
    np.testing.assert_array_equal(gb, db)


def test_far_grid_is_accurate_outside_the_cavity(flow10, cfg10, grid10, rng):
    """Between the refined box and 6 mm beyond it the coarse far grid is used."""
    de = make_evaluator("direct", flow10, cfg10)
    pts = np.c_[rng.uniform(-5000, 5000, 2000), rng.uniform(1800, 6000, 2000)]
    gc, gb = basis(grid10, pts)
    dc, db = basis(de, pts)
    ref = checks.cavity_points(flow10.geometry, 2000, 2.0, rng)
    vmax_c = np.linalg.norm(basis(de, ref)[0], axis=1).max()
    vmax_b = np.linalg.norm(basis(de, ref)[1], axis=1).max()
    assert np.linalg.norm(gc - dc, axis=1).max() <= 1e-5 * vmax_c
    assert np.linalg.norm(gb - db, axis=1).max() <= 1e-5 * vmax_b
    assert not np.array_equal(gc, dc)  # the far grid, not the fallback, answered


def test_grid_cache_hit_corruption_and_key(tmp_path):
    cfg5 = load_config("paper", overrides={"discretisation.rho": 5.0, "flow.grid_far_margin": 500.0})
    flow5 = build_flow(cfg5)
    a = GridEvaluator(flow5, cfg5, cache_dir=tmp_path)
    assert a.cache_status.startswith("miss")
    b = GridEvaluator(flow5, cfg5, cache_dir=tmp_path)
    assert b.cache_status == "hit"
    np.testing.assert_array_equal(a.values, b.values)
    entry = next(tmp_path.glob("grid-*"))
    f = entry / "grid.npz"
    raw = bytearray(f.read_bytes())
    raw[len(raw) // 3] ^= 0x5A
    f.write_bytes(bytes(raw))
    c = GridEvaluator(flow5, cfg5, cache_dir=tmp_path, lazy=True)  # lazy: no second precompute
    assert c.cache_status.startswith("corrupted") and c.n_missing() == c.counts.sum()
    d = GridEvaluator(flow5, cfg5.with_overrides({"flow.grid_refine2": 3.0}), cache_dir=tmp_path, lazy=True)
    assert d.cache_status.startswith("miss")
    d.save()
    assert len(list(tmp_path.glob("grid-*"))) == 2


def test_unknown_evaluator_lists_choices(flow10):
    with pytest.raises(ValueError, match=r"flow.evaluator: unknown evaluator 'fmm'; allowed: 'direct', 'grid'"):
        make_evaluator("fmm", flow10)


def test_lazy_grid_gives_bit_identical_leaves_and_results(cfg10, flow10, grid10, tmp_path):
    """A lazily filled grid (``squidflow run``) equals the precomputed one bit for bit: the
    leaves a run evaluates, the run itself, and the grid completed from the cached partial one."""
    from squidflow.transport import simulate

    total = int(grid10.counts.sum())
    lazy = GridEvaluator(flow10, cfg10, cache_dir=tmp_path, lazy=True)
    assert lazy.n_missing() == total and lazy.pack_lazy()[0] == 3  # KIND_GRID_LAZY
    full_run = simulate(cfg10, flow=flow10, evaluator=grid10)
    lazy_run = simulate(cfg10, flow=flow10, evaluator=lazy)
    np.testing.assert_array_equal(lazy_run.positions, full_run.positions)
    assert (lazy_run.tau_tot_s, lazy_run.tau_max_s) == (full_run.tau_tot_s, full_run.tau_max_s)
    filled = ~np.isnan(lazy.values[:, 0, 0, 0])
    assert 0 < filled.sum() < 0.5 * total  # one run visits a small part of the grid
    np.testing.assert_array_equal(lazy.values[filled], grid10.values[filled])
    assert np.isnan(lazy.values[~filled]).all()

    lazy.save()
    again = GridEvaluator(flow10, cfg10, cache_dir=tmp_path, lazy=True)
    assert again.cache_status == "hit" and again.n_missing() == total - filled.sum()
    assert again.pack()[0] == grid10.pack()[0]  # pack() evaluates the rest first (and caches it)
    assert again.n_missing() == 0
    np.testing.assert_array_equal(again.values, grid10.values)
    assert GridEvaluator(flow10, cfg10, cache_dir=tmp_path, lazy=True).n_missing() == 0  # cached complete


def test_lazy_fill_of_every_level_and_the_far_grid(cfg10, flow10, grid10):
    """fill_leaf on a leaf of each level (0, 1, 2, far) reproduces the precomputed nodes exactly."""
    from squidflow.fields import single_threaded
    from squidflow.fields.base import KIND_GRID_LAZY
    from squidflow.fields.dispatch import _basis_many

    lazy = GridEvaluator(flow10, cfg10, cache=False, lazy=True)
    layout = lazy.layout()
    edges = np.r_[0, np.cumsum(lazy.counts)]
    picks = [int(edges[k] + (edges[k + 1] - edges[k]) // 2) for k in range(4)]
    pts = np.array([layout["leaf_origin"][p] + 4.3 * layout["leaf_dx"][p] for p in picks])
    out = np.empty((len(pts), 4))
    field = lazy.pack_lazy()
    assert field.kind == KIND_GRID_LAZY
    with single_threaded(field.kind):
        _basis_many(pts, field, out)
    for p in picks:
        np.testing.assert_array_equal(lazy.values[p], grid10.values[p])
    want = np.c_[basis(grid10, pts)]
    np.testing.assert_array_equal(out, want)
    assert lazy.n_missing() == lazy.counts.sum() - len(picks)


def test_a_partial_grid_never_replaces_a_fuller_cached_one(tmp_path):
    """A run's partly filled grid, saved after another process cached the complete grid,
    takes the cached leaves instead of overwriting them."""
    cfg5 = load_config("paper", overrides={"discretisation.rho": 5.0, "flow.grid_far_margin": 500.0})
    flow5 = build_flow(cfg5)
    run = GridEvaluator(flow5, cfg5, cache_dir=tmp_path, lazy=True)
    field = run.pack_lazy()
    from squidflow.fields import single_threaded
    from squidflow.fields.dispatch import _basis_many

    with single_threaded(field.kind):
        _basis_many(np.array([[0.0, 300.0]]), field, np.empty((1, 4)))
    assert 0 < run.n_missing() < run.counts.sum()
    sweep = GridEvaluator(flow5, cfg5, cache_dir=tmp_path)  # meanwhile: complete, cached
    assert sweep.n_missing() == 0
    run.save()
    assert run.n_missing() == 0
    np.testing.assert_array_equal(run.values, sweep.values)
    again = GridEvaluator(flow5, cfg5, cache_dir=tmp_path, lazy=True)
    assert again.cache_status == "hit" and again.n_missing() == 0
