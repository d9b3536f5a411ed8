"""The local-expansion evaluator (near sum + far series per box): gates, error laws, laziness, threads."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from squidflow import checks
from squidflow.fields import LocalEvaluator, basis, make_evaluator
from squidflow.fields.local import far_kernel_error
from squidflow.flow import build_flow
from squidflow.study.flows import oneoff_evaluator
from squidflow.transport import simulate_batch


def _rel_error(ev, direct, pts):
    a = np.hstack(basis(ev, pts))
    b = np.hstack(basis(direct, pts))
    scale = np.abs(b).reshape(-1, 2, 2).max(axis=(0, 2))
    return (np.abs(a - b).reshape(-1, 2, 2).max(axis=(0, 2)) / scale).max()


def test_the_grid_gates_pass(cfg10, flow10):
    """The grid evaluator's three gates (velocity at random and trajectory points, nominal metrics,
    random sets against the tolerance effect), with the local evaluator in the grid's place."""
    loc = make_evaluator("local", flow10, cfg10)
    pts = checks.evaluator_point_check(cfg10, flow=flow10, grid=loc, n_points=3000)
    assert pts["passed"], pts
    assert pts["max_rel_error"] <= 5e-5  # the grid's gate is 1e-4; measured 2.2e-5 at this ρ = 10 (ε = 2.25 µm)
    nom = checks.evaluator_nominal_check(cfg10, flow=flow10, grid=loc)
    assert nom["passed"], nom
    ran = checks.evaluator_random_check(cfg10, flow=flow10, grid=loc, n_sets=4)
    assert ran["failures"] == 0 and ran["passed"], ran


def test_far_kernel_error_is_the_eps_cubed_term():
    """The far series keeps the kernel up to ε²/r²: what it drops falls as (ε/r)³ with the stated factors."""
    for r in (20.0, 40.0, 80.0):
        ea, eb = far_kernel_error(r)
        assert ea == pytest.approx(4.0 / 3.0 / r**3, rel=0.05)
        assert eb == pytest.approx(2.0 / r**3, rel=0.05)


def test_error_falls_with_the_order_and_the_near_distance(cfg10, flow10, rng):
    """A wrong far series could not converge: the error falls with the order p (truncation ρ^(p+1)) and,
    at high order, with the box side (the dropped ε³ term, (ε / m L)³)."""
    direct = make_evaluator("direct", flow10, cfg10)
    pts = checks.cavity_points(flow10.geometry, 400, 2.0, rng)
    errs = {}
    for L, p in ((32.0, 2), (32.0, 4), (32.0, 12), (16.0, 12), (64.0, 12)):
        c = cfg10.with_overrides({"flow.local_box": L, "flow.local_order": p})
        errs[L, p] = _rel_error(make_evaluator("local", flow10, c), direct, pts)
    assert errs[32.0, 2] > 10 * errs[32.0, 4] > errs[32.0, 12]
    assert errs[64.0, 12] < errs[32.0, 12] < errs[16.0, 12] < 1e-4
    # no far series at all (every source near): the exact sum to round-off
    c = cfg10.with_overrides({"flow.local_box": 1000.0, "flow.local_near": 8})
    assert _rel_error(make_evaluator("local", flow10, c), direct, pts) < 1e-12


def _local(flow, cfg, **kw):
    return make_evaluator("local", flow, cfg.with_overrides({f"flow.local_{k}": v for k, v in kw.items()}))


def test_levels_differ_from_one_level_only_by_the_truncation(cfg10, flow10, rng):
    """The quadtree's boxes take their parents' polynomials moved to their centres: exact on polynomials,
    so against one level (every box summing all its far sources) only the truncation differs, and it
    falls geometrically with the order to round-off (measured 4.4e-5, 1.5e-7, 4.3e-10, 1.9e-13 at
    p = 6, 10, 14, 20).  A wrong shift or a source counted twice or never would stay at O(1)."""
    pts = checks.cavity_points(flow10.geometry, 300, 2.0, rng)
    diff = {}
    for p in (6, 10, 14, 20):
        one = np.hstack(basis(_local(flow10, cfg10, order=p, levels=1), pts))
        tree = np.hstack(basis(_local(flow10, cfg10, order=p, levels=6), pts))
        diff[p] = np.abs(tree - one).max() / np.abs(one).max()
    assert diff[6] > 30 * diff[10] > 30 * diff[14] > diff[20]
    assert diff[10] < 1e-5 and diff[20] < 1e-11


@pytest.mark.parametrize("m", [1, 2, 3])
def test_levels_meet_the_exact_sum(cfg10, flow10, rng, m):
    """Every near-box count m keeps a box's near boxes inside its parent's (the sources a box adds are
    its parent's near ones outside its own): the tree meets the exact sum as one level does."""
    direct = make_evaluator("direct", flow10, cfg10)
    pts = checks.cavity_points(flow10.geometry, 300, 2.0, rng)
    one = _rel_error(_local(flow10, cfg10, near=m, order=16, levels=1), direct, pts)
    tree = _rel_error(_local(flow10, cfg10, near=m, order=16, levels=8), direct, pts)
    assert tree < 1e-4 and tree == pytest.approx(one, rel=0.05, abs=1e-7)


@pytest.mark.parametrize("levels", [1, 3])
def test_sources_on_the_far_edge_are_counted(cfg10, flow10, rng, levels):
    """With no margin and a box side that divides the sources' extent, the last sources lie on the
    boxes' far edge: they still belong to a box (else their term would be lost)."""
    src = flow10.basis_arrays()["sources"]
    side = float(src[:, 0].max() - src[:, 0].min()) / 10.0
    direct = make_evaluator("direct", flow10, cfg10)
    pts = checks.cavity_points(flow10.geometry, 200, 2.0, rng)
    loc = _local(flow10, cfg10, box=side, margin=0.0, order=16, levels=levels)
    assert _rel_error(loc, direct, pts) < 1e-5


def test_levels_build_each_ancestor_once(cfg10, flow10, rng):
    loc = _local(flow10, cfg10, levels=5)
    pts = checks.cavity_points(flow10.geometry, 200, 2.0, rng)
    first = np.hstack(basis(loc, pts))
    leaves, boxes = loc.leaves_built, loc.boxes_built
    assert 0 < leaves < boxes <= 5 * leaves  # no level has more boxes than the one below
    n_slots = loc.i.shape[1] - loc.n_boxes - 2
    built = loc.i[0, :n_slots]
    assert np.array_equal(np.sort(built[built >= 0]), np.arange(boxes))  # each slot once
    assert np.array_equal(np.hstack(basis(loc, pts)), first) and loc.boxes_built == boxes


def test_a_full_series_store_leaves_the_exact_sum(cfg10, flow10, rng):
    """Once the boxes' store is full (``SERIES_BYTES``), the boxes not built take the exact sum."""
    pts = checks.cavity_points(flow10.geometry, 200, 2.0, rng)
    loc = _local(flow10, cfg10, levels=4)
    loc.f[-2] = 3.0  # room for three boxes: one chain of three levels, not the fourth
    direct = make_evaluator("direct", flow10, cfg10)
    a, b = np.hstack(basis(loc, pts)), np.hstack(basis(direct, pts))
    assert loc.boxes_built == 3 and loc.leaves_built == 0
    assert np.abs(a - b).max() < 1e-12 * np.abs(b).max()


def test_too_many_boxes_is_refused(cfg10, flow10):
    with pytest.raises(ValueError, match=r"flow.local_box = 0.5 µm with flow.local_margin = 1000 µm cuts the plane "
                                         r"into [\d,]+ boxes; allowed: at most 4,000,000") as exc:
        _local(flow10, cfg10, box=0.5)
    assert "\n" not in str(exc.value)


def test_boxes_are_built_once_on_first_use(cfg10, flow10, rng):
    loc = make_evaluator("local", flow10, cfg10)
    assert loc.boxes_built == 0
    pts = checks.cavity_points(flow10.geometry, 200, 2.0, rng)
    first = np.hstack(basis(loc, pts))
    n = loc.boxes_built
    assert 0 < n <= len(pts)
    again = np.hstack(basis(loc, pts))
    assert loc.boxes_built == n
    assert np.array_equal(first, again)


def test_outside_the_boxes_is_the_exact_sum(cfg10, flow10):
    loc = make_evaluator("local", flow10, cfg10)
    direct = make_evaluator("direct", flow10, cfg10)
    src = flow10.basis_arrays()["sources"]
    far = src.max(axis=0) + cfg10["flow.local_margin"] + 50.0
    pts = np.array([far, far + 10.0])
    a, b = np.hstack(basis(loc, pts)), np.hstack(basis(direct, pts))
    assert np.abs(a - b).max() < 1e-12 * np.abs(b).max()  # the same sum in another source order
    assert loc.boxes_built == 0


@pytest.mark.parametrize("levels", [1, 6])
def test_batch_is_the_same_on_any_thread_count_and_agrees_with_direct(cfg10, flow10, levels):
    """The boxes are filled as the kernel runs: the batch runs on one thread (single_threaded), so two
    threads give the same bits; and the metrics agree with the exact sum's."""
    cfg10 = cfg10.with_overrides({"flow.local_levels": levels})
    P = np.array([[125.0, 3.0, 600.0, 180.0], [60.0, 1.0, 900.0, 120.0], [200.0, 5.0, 300.0, 240.0]])
    threads = nb.get_num_threads()
    res = []
    for n in (1, min(2, nb.config.NUMBA_NUM_THREADS)):
        nb.set_num_threads(n)
        try:
            res.append(simulate_batch(cfg10, P, flow=flow10, evaluator=make_evaluator("local", flow10, cfg10)))
        finally:
            nb.set_num_threads(threads)
    assert np.array_equal(res[0].tau_tot_s, res[1].tau_tot_s)
    assert np.array_equal(res[0].tau_max_s, res[1].tau_max_s)
    ref = simulate_batch(cfg10, P, flow=flow10, evaluator=make_evaluator("direct", flow10, cfg10))
    assert np.allclose(res[0].tau_tot_s, ref.tau_tot_s, rtol=5e-3)
    assert np.allclose(res[0].tau_max_s, ref.tau_max_s, rtol=5e-3)


def test_kernels_the_series_does_not_describe_are_refused(cfg10):
    deep = cfg10.with_overrides({"flow.depth": 300.0})
    flow = build_flow(deep)
    assert not LocalEvaluator.supports(flow)
    with pytest.raises(ValueError, match="only for the 2D Stokes kernel"):
        make_evaluator("local", flow, deep)
    # a study's one-off flow then falls back to the exact sum
    ev = oneoff_evaluator(flow, deep.with_overrides({"study.oneoff_evaluator": "local"}))
    assert type(ev).__name__ == "DirectEvaluator"


def test_one_off_evaluator_follows_the_setting(cfg10, flow10):
    assert type(oneoff_evaluator(flow10, cfg10)).__name__ == "DirectEvaluator"  # the preset keeps the exact sum
    c = cfg10.with_overrides({"study.oneoff_evaluator": "local"})
    assert isinstance(oneoff_evaluator(flow10, c), LocalEvaluator)


@pytest.mark.parametrize("key, value, allowed", [("flow.local_near", 0, "1"), ("flow.local_order", 1, "2"),
                                                 ("flow.local_levels", 13, "12"),
                                                 ("flow.local_box", 0.0, "0"),
                                                 ("study.oneoff_evaluator", "fmm", "local")])
def test_bad_settings_name_the_key(cfg10, key, value, allowed):
    with pytest.raises(ValueError, match=key.split(".")[1]) as exc:
        cfg10.with_overrides({key: value})
    assert allowed in str(exc.value)
    assert "\n" not in str(exc.value)
