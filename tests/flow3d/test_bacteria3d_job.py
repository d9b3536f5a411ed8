"""``squidflow bacteria3d`` on the slot (src/squidflow/jobs/bacteria3d.py; docs/3d.md "The bacteria in 3D
against the 2D models").

One depth and a two-trajectory Morris screening: the three models' τ_tot and τ_max are those of their own
runs, the screening's indices are SALib's on its own sample, a second run keeps the finished work, and bad
arguments name themselves.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from squidflow.config import load_config
from squidflow.jobs.bacteria3d import MODELS, bacteria3d_job

SLOT = str(Path(__file__).parent / "data" / "slot.toml")
DEPTH = 32.0


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    cfg = load_config("paper", overrides={
        "geometry.file": SLOT, "discretisation3d.spacing": 12.0, "transport3d.grid_spacing": 4.0,
        "transport3d.grid_nz": 9, "transport3d.grid_margin": 8.0, "transport.n_bacteria": 6,
        "nominal.Y0": 100.0, "study.Y0_range": [60.0, 180.0]})  # the start line x = 260 − Y0 inside the slot
    out = tmp_path_factory.mktemp("bacteria3d")
    return cfg, out, bacteria3d_job(cfg, out, depths=[DEPTH], morris_depth=DEPTH, morris_r=2, gate_points=200,
                                    verbose=False)


def test_each_model_reports_its_own_run(job):
    from squidflow.flow import build_flow
    from squidflow.transport import simulate

    cfg, out, summary = job
    (row,) = summary["depths"]
    assert set(row["models"]) == set(MODELS) and row["depth_um"] == DEPTH
    assert row["gated"] == row["grid_gate"]["passed"] and row["grid"]["sum"] == "cells"
    assert len(row["models"]["3d"]["per_height"]) == len(cfg["transport3d.heights"])
    for name, depth in (("stokes", math.inf), ("brinkman", DEPTH)):  # the 2D models: their own direct runs
        c = cfg.with_overrides({"flow.depth": depth})
        r = simulate(c, flow=build_flow(c), evaluator=_direct(c))
        assert row["models"][name]["tau_tot_s"] == pytest.approx(r.tau_tot_s, rel=1e-12)
        assert row["models"][name]["tau_max_s"] == pytest.approx(r.tau_max_s, rel=1e-12)
    # the Brinkman model has plate friction, the 2D Stokes model none: they are different flows
    assert row["models"]["stokes"]["tau_tot_s"] != row["models"]["brinkman"]["tau_tot_s"]
    text = (out / "index.md").read_text()
    assert f"| {DEPTH:g} |" in text


def _direct(c):
    from squidflow.fields import make_evaluator
    from squidflow.flow import build_flow

    return make_evaluator("direct", build_flow(c), c)


def test_the_screening_is_salib_morris_on_its_sample(job):
    from SALib.analyze import morris

    cfg, out, summary = job
    mo = json.loads((out / f"morris-h-{DEPTH:g}.json").read_text())
    X = np.array(mo["X"])
    assert X.shape == (2 * 5, 4) and mo["names"] == ["U_B", "omega", "U_C", "Y0"]
    for name in MODELS:
        Y = np.array(mo["models"][name]["Y"])
        res = morris.analyze({"num_vars": 4, "names": mo["names"], "bounds": mo["bounds"]}, X, Y[:, 0],
                             num_levels=mo["levels"], seed=mo["seed"])
        np.testing.assert_allclose(mo["models"][name]["tau_tot_s"]["mu_star"], res["mu_star"], rtol=1e-12)
        assert sorted(mo["models"][name]["tau_tot_s"]["ranking"]) == sorted(mo["names"])
    assert "## Morris screening at h = 32 µm" in (out / "index.md").read_text()


def test_a_second_run_keeps_the_finished_depth(job):
    cfg, out, summary = job
    before = (out / f"h-{DEPTH:g}" / "bacteria.json").read_text()
    again = bacteria3d_job(cfg, out, depths=[DEPTH], morris_depth=DEPTH, morris_r=2, gate_points=200, verbose=False)
    assert (out / f"h-{DEPTH:g}" / "bacteria.json").read_text() == before
    assert again["depths"][0]["models"] == summary["depths"][0]["models"]


@pytest.mark.parametrize("kwargs, match", [({"depths": [0.0]}, "--depths"), ({"depths": [math.inf]}, "--depths"),
                                           ({"depths": [50.0], "morris_r": 1}, "--morris-r")])
def test_bad_arguments_name_themselves(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        bacteria3d_job(load_config("paper"), tmp_path, verbose=False, **kwargs)
