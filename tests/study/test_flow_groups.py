"""One-off flows of one system matrix solved together (solve_matrix_group), and the estimate that counts them."""

from __future__ import annotations

import numpy as np
import pytest

from squidflow.cache import ArrayCache
from squidflow.config import load_config
from squidflow.study import flows as F


@pytest.fixture
def cfgs():
    base = load_config("paper", overrides={"discretisation.rho": 10.0})
    turned = base.with_overrides({"geometry.pair_axis_angle": base["geometry.pair_axis_angle"] + 0.03})
    slips = [turned.with_overrides({"cilia.zero_angle_right_inner_deg": a}) for a in (262.0, 281.0)]
    return base, slips


def _arrays(c):
    return ArrayCache(F.CACHE_KIND, c.geometry_hash()).load("basis")


@pytest.mark.parametrize("solver", ["gmres", "lu"])
def test_a_group_equals_its_flows_solved_one_by_one(cfgs, tmp_path, monkeypatch, solver):
    base, slips = cfgs
    base = base.with_overrides({"study.flow_solver": solver})
    slips = [c.with_overrides({"study.flow_solver": solver}) for c in slips]
    got = {}
    for how in ("one-by-one", "group"):
        monkeypatch.setenv("SQUIDFLOW_CACHE_DIR", str(tmp_path / how / solver))
        F._FAC.clear()
        if how == "group":
            tm = {}
            assert F.solve_matrix_group(slips, base, timings=tm) == 2
            assert F.solve_matrix_group(slips, base) == 0  # cached now
            assert tm["near_s" if solver == "gmres" else "factorise_s"] > 0
        else:
            for c in slips:
                F.oneoff_flow(c, base)
        got[how] = [_arrays(c) for c in slips]
    F._FAC.clear()
    for a, b in zip(got["one-by-one"], got["group"]):
        for k in ("forces_c", "forces_b", "rigid_c", "rigid_b"):
            assert np.array_equal(a[k], b[k]), k
    # the two slips share the breathing field and differ in the cilia field
    assert np.array_equal(got["group"][0]["forces_b"], got["group"][1]["forces_b"])
    assert not np.allclose(got["group"][0]["forces_c"], got["group"][1]["forces_c"])


def test_flows_of_different_matrices_are_refused(cfgs, tmp_path, monkeypatch):
    base, slips = cfgs
    monkeypatch.setenv("SQUIDFLOW_CACHE_DIR", str(tmp_path))
    other = slips[0].with_overrides({"geometry.pair_axis_angle": slips[0]["geometry.pair_axis_angle"] + 0.02})
    with pytest.raises(ValueError, match="2 different system matrices"):
        F.solve_matrix_group([slips[0], other], base)


def test_grouped_solve_estimate_counts_the_breathing_field_once(cfgs, tmp_path, monkeypatch):
    """Two uncached flows on a new matrix: (2 + 2) thirds of a measured one-flow GMRES solve; on a
    factorised matrix: (2 + 1) half back-solve pairs."""
    base, slips = cfgs
    monkeypatch.setenv("SQUIDFLOW_CACHE_DIR", str(tmp_path))
    plan = F.FlowPlan(base_key=base.geometry_hash())
    mk = F.matrix_key(slips[0])
    for c in slips:
        plan.flows[c.geometry_hash()] = ({}, 1)
    plan.matrices[mk] = [c.geometry_hash() for c in slips]
    F._FAC.clear()
    assert F._grouped_solves(plan, set(plan.flows), 3.0, 0.5) == pytest.approx(4.0)
    F._FAC[mk] = object()
    try:
        assert F._grouped_solves(plan, set(plan.flows), 3.0, 0.5) == pytest.approx(0.75)
    finally:
        F._FAC.clear()


def test_the_cost_line_names_the_evaluator_and_its_levels():
    from squidflow.study.flows import describe_cost

    est = {"distinct_flows": 8, "flows_to_solve": 8, "matrices_to_factorise": 4, "oneoff_sets": 28,
           "set_s": 0.015, "build_s": 0.01, "solve_s": 0.3, "factorise_s": None, "near_s": 1.2,
           "near_iterations": 6, "seconds": 10.0, "flow_seconds": 9.0, "set_seconds": 1.0,
           "evaluator": "LocalEvaluator", "local_levels": 6}
    line = describe_cost(est, 2, 2)
    assert "(local evaluator, 6 levels of boxes)" in line and "0.01 s per flow to build it" in line
    one = describe_cost({**est, "local_levels": 1}, 2, 2)
    assert "(local evaluator, 1 level of boxes)" in one
    direct = describe_cost({**est, "evaluator": "DirectEvaluator", "local_levels": None}, 2, 2)
    assert "(direct evaluator)" in direct and "to build it" not in direct
