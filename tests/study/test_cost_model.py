"""The study's cost estimate for flow-changing parameters (squidflow.study.flows; docs/study.md "Cost").

A set's cost grows with its metric horizon (T = horizon_cycles / ω), so the nominal set's measured time is
scaled by the sample's mean T / T_nominal; the flow solves run in the driver one after the other, the sets
on at most as many processes as there are chunks.
"""

from __future__ import annotations

import numpy as np
import pytest

from squidflow.config import load_config
from squidflow.study.flows import horizon_ratio, plan_flows, wall_estimate
from squidflow.study.parameters import parse_param, study_table


@pytest.fixture(scope="module")
def depth_study():
    cfg = load_config("paper", overrides={"study.parameters": [parse_param("flow.depth=unif:100:800")]})
    return cfg, study_table(cfg)


def test_the_horizon_ratio_is_the_mean_of_the_nominal_omega_over_omega(depth_study):
    cfg, table = depth_study
    assert table.names[1] == "omega" and cfg["nominal.omega"] == 3.0
    rows = np.array([[125.0, w, 600.0, 225.0, 200.0] for w in (1.5, 3.0, 6.0)])
    assert horizon_ratio(cfg, table, rows) == pytest.approx((2.0 + 1.0 + 0.5) / 3, rel=1e-15)
    assert horizon_ratio(cfg.with_overrides({"transport.horizon": "fixed"}), table, rows) == 1.0
    fixed = cfg.with_overrides({"study.parameters": [parse_param("flow.depth=unif:100:800"),
                                                     {"key": "nominal.omega", "dist": "fixed"}]})
    t2 = study_table(fixed)
    assert "omega" not in t2.names and horizon_ratio(fixed, t2, rows[:, [0, 2, 3, 4]]) == 1.0


def test_the_plan_takes_the_ratio_of_its_one_off_sets_only(depth_study):
    cfg, table = depth_study
    base = cfg["flow.depth"]
    X = np.array([[125.0, 1.5, 600.0, 225.0, base], [125.0, 6.0, 600.0, 225.0, 200.0],
                  [125.0, 6.0, 600.0, 225.0, 400.0]])
    plan = plan_flows(cfg, table, X)
    assert plan.n_sets_base == 1 and plan.n_oneoff_sets == 2
    assert plan.horizon_ratio == pytest.approx(0.5, rel=1e-15)  # only the two rows at ω = 6


def test_the_wall_estimate_runs_the_solves_in_turn_and_the_sets_on_the_busy_workers():
    est = {"seconds": 50.0, "flow_seconds": 10.0, "set_seconds": 40.0}
    assert wall_estimate(est, 2, 1) == 50.0  # one chunk: one worker at a time
    assert wall_estimate(est, 2, 4) == 30.0
    assert wall_estimate(est, 8, 4) == 20.0
    assert wall_estimate(est, 2) == 30.0
    assert wall_estimate({"seconds": 12.0}, 3) == 4.0  # an estimate without the split: all in parallel
