"""Tests of squidflow.study.analysis: known answers (Ishigami, linear model), the
scipy cross-check, the row policies, folder checks and the Fig 7 subsets."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from SALib.sample import sobol as salib_sample
from SALib.test_functions import Ishigami

from squidflow.config import load_config
from squidflow.study.analysis import (
    POLICIES,
    RowStatus,
    analyze_job,
    apply_policy,
    check_saltelli_layout,
    row_status,
    saltelli_blocks,
    scipy_crosscheck,
    sobol_indices,
    subset_masks,
    subset_statistics,
    summary_text,
)

ISHIGAMI = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
SQUID_NAMES = ["U_B", "omega", "U_C", "Y0"]


def squid_problem() -> dict:
    cfg = load_config("paper")
    return {"num_vars": 4, "names": SQUID_NAMES, "bounds": [cfg[f"study.{n}_range"] for n in SQUID_NAMES]}


# Linear outputs Y = Σ a_i x_i of independent uniform x_i: S1_i = ST_i = a_i² Var x_i / Σ_j a_j² Var x_j.
LINEAR = {"tau_tot_s": np.array([0.02, -0.5, 0.001, 0.004]), "tau_max_s": np.array([0.01, 1.0, 0.002, 0.0])}


def linear_indices(a: np.ndarray, bounds) -> np.ndarray:
    var = np.array([(hi - lo) ** 2 / 12.0 for lo, hi in bounds])
    return a**2 * var / np.sum(a**2 * var)


def ishigami_analytic(a: float = 7.0, b: float = 0.1):
    """S1, ST and S13 of the Ishigami function (Saltelli et al. 2008, §4.6)."""
    v1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = 8 * b**2 * math.pi**8 / 225
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v, v13 / v


def write_sweep(directory, model: str, problem: dict, n: int, seed: int, outputs: dict) -> pd.DataFrame:
    """A sweep folder as `squidflow sweep` writes it; ``outputs`` maps name -> f(X)."""
    X = salib_sample.sample(problem, n, calc_second_order=True, scramble=True, seed=seed)
    directory.mkdir(parents=True, exist_ok=True)
    np.save(directory / "samples.npy", X)
    table = pd.DataFrame({"sample_index": np.arange(len(X))})
    for j, name in enumerate(problem["names"]):
        table[name] = X[:, j]
    for name, f in outputs.items():
        table[name] = f(X)
    table["status"] = 0
    table["message"] = ""
    table["seconds"] = 0.01
    table.to_parquet(directory / "results.parquet")
    manifest = {"model": model, "preset": "paper", "config_hash": "test", "n_base": n, "seed": seed,
                "n_sets": len(X), "problem": problem}
    (directory / "manifest.json").write_text(json.dumps(manifest))
    return table


def linear_outputs():
    return {name: (lambda X, a=a: X @ a) for name, a in LINEAR.items()}


@pytest.fixture(scope="module")
def ishigami_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("ishigami")
    write_sweep(d, "ishigami", ISHIGAMI, 1024, 7, {"Y": Ishigami.evaluate})
    return d


@pytest.fixture(scope="module")
def linear_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("linear")
    write_sweep(d, "squid", squid_problem(), 256, 11, linear_outputs())
    return d


def within(est, conf, exact, factor=1.0):
    est, conf = np.asarray(est, dtype=float), np.asarray(conf, dtype=float)
    return np.abs(est - exact) <= factor * conf


# --------------------------------------------------------------------------- known answers
def test_ishigami_indices_within_intervals(ishigami_dir):
    """N = 1024: every analytic index lies inside the 95 % interval, |S − S_exact| ≤ S_conf."""
    summary = analyze_job(ishigami_dir)
    s1, st, s13 = ishigami_analytic()
    np.testing.assert_allclose(s1, [0.314, 0.442, 0.0], atol=5e-4)
    np.testing.assert_allclose(st, [0.558, 0.442, 0.244], atol=5e-4)
    ind = summary["indices"]["Y"]
    assert within(ind["S1"], ind["S1_conf"], s1).all(), ind
    assert within(ind["ST"], ind["ST_conf"], st).all(), ind
    res = json.loads((ishigami_dir / "sobol.json").read_text())["Y"]
    s2 = np.array([[np.nan if v is None else v for v in row] for row in res["S2"]])
    c2 = np.array([[np.nan if v is None else v for v in row] for row in res["S2_conf"]])
    exact2 = {(0, 1): 0.0, (0, 2): s13, (1, 2): 0.0}
    for (j, k), v in exact2.items():
        assert abs(s2[j, k] - v) <= c2[j, k], (j, k, s2[j, k], c2[j, k])
    # intervals are informative, not huge
    assert max(ind["S1_conf"] + ind["ST_conf"]) < 0.1
    assert summary["subsets"] is None and not (ishigami_dir / "subsets.json").exists()


def test_ishigami_crosscheck_agrees(ishigami_dir):
    summary = analyze_job(ishigami_dir)
    cc = summary["meta"]["crosscheck"]["Y"]
    assert cc["agree"] is True
    assert all(cc["S1_within_salib_interval"]) and all(cc["ST_within_salib_interval"])
    # same formulas, different centring: ST identical to rounding, S1 close
    assert cc["max_abs_diff_ST"] < 1e-12
    assert cc["max_abs_diff_S1"] < 1e-4


def test_linear_model_indices_and_shape(linear_dir):
    summary = analyze_job(linear_dir)
    doc = json.loads((linear_dir / "sobol.json").read_text())
    bounds = squid_problem()["bounds"]
    assert set(doc) == {"tau_tot_s", "tau_max_s", "meta"}
    for metric, a in LINEAR.items():
        res = doc[metric]
        assert set(res) == {"names", "S1", "S1_conf", "ST", "ST_conf", "S2", "S2_conf"}
        assert res["names"] == SQUID_NAMES
        for key in ("S1", "S1_conf", "ST", "ST_conf"):
            assert len(res[key]) == 4 and all(isinstance(v, float) for v in res[key])
        for key in ("S2", "S2_conf"):
            m = res[key]
            assert len(m) == 4 and all(len(row) == 4 for row in m)
            for j in range(4):
                for k in range(4):
                    assert (m[j][k] is None) == (k <= j), (key, j, k)
        exact = linear_indices(a, bounds)
        assert within(res["S1"], res["S1_conf"], exact).all(), (metric, res["S1"], exact)
        assert within(res["ST"], res["ST_conf"], exact).all(), (metric, res["ST"], exact)
        np.testing.assert_allclose(res["ST"], exact, atol=0.02)
        s2 = [res["S2"][j][k] for j in range(4) for k in range(j + 1, 4)]
        c2 = [res["S2_conf"][j][k] for j in range(4) for k in range(j + 1, 4)]
        assert within(s2, c2, 0.0).all()
        assert doc["meta"]["crosscheck"][metric]["agree"] is True
    meta = doc["meta"]
    cfg = load_config("paper")
    assert meta["n_base"] == meta["n_base_used"] == 256 and meta["n_rows"] == 256 * 10
    assert meta["policy"] == "refuse" and meta["affected_groups"] == 0
    assert (meta["resamples"], meta["confidence"], meta["seed"]) == (
        cfg["study.bootstrap_resamples"], cfg["study.confidence"], cfg["study.analysis_seed"])
    assert "tau_tot_s" in summary_text(summary)


def test_config_toml_in_folder_is_used(tmp_path):
    d = tmp_path / "sweep"
    write_sweep(d, "squid", squid_problem(), 32, 3, linear_outputs())
    load_config("paper", overrides={"study.bootstrap_resamples": 37, "study.confidence": 0.9}).write(d)
    meta = analyze_job(d)["meta"]
    assert (meta["resamples"], meta["confidence"]) == (37, 0.9)


# --------------------------------------------------------------------------- pure pieces
def test_saltelli_blocks_match_sample_layout():
    """The A, AB, BA, B extraction is SALib's sample layout (SALib/sample/sobol.py)."""
    problem = {"num_vars": 3, "names": ["a", "b", "c"], "bounds": [[0, 1]] * 3}
    X = salib_sample.sample(problem, 8, calc_second_order=True, seed=5)
    check_saltelli_layout(X, 3)
    for j in range(3):
        A, B, AB, BA = saltelli_blocks(X[:, j], 3)
        for k in range(3):
            np.testing.assert_array_equal(AB[k], B if k == j else A)
            np.testing.assert_array_equal(BA[k], A if k == j else B)
    with pytest.raises(ValueError, match="layout"):
        check_saltelli_layout(X[np.r_[1, 0, 2:len(X)]], 3)


def test_constant_output_gives_nulls_and_skipped_crosscheck():
    Y = np.full(8 * 8, 2.0)
    problem = {"num_vars": 3, "names": ["a", "b", "c"], "bounds": [[0, 1]] * 3}
    res = sobol_indices(Y, problem, resamples=20, confidence=0.95, seed=1)
    assert res["S1"] == [None] * 3 and res["S2"][0][1] is None
    assert "skipped" in scipy_crosscheck(Y, 3, 8)


def test_crosscheck_skips_non_power_of_two():
    rng = np.random.default_rng(0)
    cc = scipy_crosscheck(rng.random(6 * 6), 2, 6)
    assert "power of 2" in cc["skipped"]


def test_sobol_indices_rejects_seed_zero_and_bad_length():
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1]] * 2}
    with pytest.raises(ValueError, match="non-zero"):
        sobol_indices(np.arange(12.0), problem, resamples=10, confidence=0.95, seed=0)
    with pytest.raises(ValueError, match="multiple of 2D"):
        sobol_indices(np.arange(13.0), problem, resamples=10, confidence=0.95, seed=1)


# --------------------------------------------------------------------------- policies
def _break(d, *, fail=(), drop=(), nan=()):
    table = pd.read_parquet(d / "results.parquet")
    table.loc[table.sample_index.isin(fail), "status"] = 1
    table.loc[table.sample_index.isin(fail), "message"] = "max_steps exceeded"
    table.loc[table.sample_index.isin(nan), "tau_max_s"] = np.nan
    table = table[~table.sample_index.isin(drop)].sample(frac=1.0, random_state=1)  # shuffled rows too
    table.to_parquet(d / "results.parquet")


@pytest.fixture
def broken_dir(tmp_path):
    d = tmp_path / "broken"
    write_sweep(d, "squid", squid_problem(), 64, 5, linear_outputs())
    # groups of 10 rows: failures in groups 0 and 3, a missing row in group 3, a NaN in group 7
    _break(d, fail=[4, 31], drop=[35], nan=[77])
    return d


def test_refuse_names_counts_and_policies(broken_dir):
    with pytest.raises(ValueError) as err:
        analyze_job(broken_dir)
    msg = str(err.value)
    for part in ("1 missing rows", "[35]", "3 failed rows", "[4, 31, 77]", "3 of 64 base-sample groups",
                 "max_steps exceeded", "--policy drop-groups", "--policy impute-mean"):
        assert part in msg, (part, msg)
    assert not (broken_dir / "sobol.json").exists()


def test_drop_groups(broken_dir):
    meta = analyze_job(broken_dir, policy="drop-groups")["meta"]
    assert meta["policy"] == "drop-groups"
    assert (meta["affected_groups"], meta["dropped_groups"], meta["n_base_used"]) == (3, 3, 61)
    assert (meta["missing_rows"], meta["failed_rows"], meta["n_rows"]) == (1, 3, 610)
    assert "power of 2" in meta["crosscheck"]["tau_tot_s"]["skipped"]
    doc = json.loads((broken_dir / "sobol.json").read_text())
    assert doc["meta"]["policy"] == "drop-groups"
    # dropping whole groups keeps the estimator valid: the linear answer still holds
    exact = linear_indices(LINEAR["tau_tot_s"], squid_problem()["bounds"])
    assert within(doc["tau_tot_s"]["ST"], doc["tau_tot_s"]["ST_conf"], exact).all()


def test_impute_mean(broken_dir):
    meta = analyze_job(broken_dir, policy="impute-mean")["meta"]
    assert (meta["policy"], meta["imputed_rows"], meta["affected_groups"], meta["n_base_used"]) == (
        "impute-mean", 4, 3, 64)
    assert "biased" in meta["policy_description"]
    table = pd.read_parquet(broken_dir / "results.parquet")
    good = table[(table.status == 0) & np.isfinite(table.tau_max_s)]
    np.testing.assert_allclose(meta["imputed_values"], [good.tau_tot_s.mean(), good.tau_max_s.mean()])
    assert "tau_tot_s" in meta["crosscheck"] and "skipped" not in meta["crosscheck"]["tau_tot_s"]
    subsets = json.loads((broken_dir / "subsets.json").read_text())
    assert subsets["tau_tot_s"]["baseline"]["count"] == 640 - 4  # imputed rows are not data


def test_unknown_policy(linear_dir):
    with pytest.raises(ValueError, match="allowed: refuse, drop-groups, impute-mean"):
        analyze_job(linear_dir, policy="drop")
    assert set(POLICIES) == {"refuse", "drop-groups", "impute-mean"}


def test_drop_groups_apply_policy_keeps_order():
    """apply_policy drops whole groups and keeps the remaining rows in order."""
    d = 2
    step = 2 * d + 2
    Y = np.arange(4 * step, dtype=float)[:, None]
    failed = np.zeros(4 * step, dtype=bool)
    failed[step + 2] = True
    rows = RowStatus(Y=Y, missing=np.zeros_like(failed), failed=failed, messages={step + 2: "x"})
    out, n_used, meta = apply_policy(rows, d, "drop-groups")
    assert n_used == 3 and meta["affected_groups"] == 1
    np.testing.assert_array_equal(out[:, 0], np.r_[0:step, 2 * step:4 * step])


# --------------------------------------------------------------------------- folder checks
def test_parameters_must_match_samples(tmp_path):
    d = tmp_path / "mismatch"
    write_sweep(d, "squid", squid_problem(), 16, 2, linear_outputs())
    table = pd.read_parquet(d / "results.parquet")
    table.loc[table.sample_index == 42, "U_C"] += 1.0
    table.to_parquet(d / "results.parquet")
    for policy in POLICIES:
        with pytest.raises(ValueError, match=r"differ from samples.npy \(first sample indices: \[42\]"):
            analyze_job(d, policy=policy)


def test_duplicated_and_out_of_range_indices_are_refused(tmp_path):
    d = tmp_path / "dup"
    table = write_sweep(d, "squid", squid_problem(), 16, 2, linear_outputs())
    samples = np.load(d / "samples.npy")
    with pytest.raises(ValueError, match="duplicated sample_index"):
        row_status(pd.concat([table, table.iloc[[3]]]), samples, SQUID_NAMES, list(LINEAR))
    bad = table.copy()
    bad.loc[0, "sample_index"] = 10**6
    with pytest.raises(ValueError, match="outside"):
        row_status(bad, samples, SQUID_NAMES, list(LINEAR))


def test_incomplete_folder(tmp_path):
    with pytest.raises(ValueError, match="not a complete sweep folder"):
        analyze_job(tmp_path)


# --------------------------------------------------------------------------- subsets (Fig 7)
def test_subset_masks_by_hand():
    """Ranges U_B 50–200, ω 0.5–5.5, fraction 1/3: deep is U_B ≥ 150 & ω ≤ 13/6, shallow U_B ≤ 100 & ω ≥ 23/6."""
    bounds = {"U_B": (50.0, 200.0), "omega": (0.5, 5.5)}
    ub = np.array([190.0, 160.0, 150.0, 60.0, 100.0, 125.0, 190.0, 60.0, 120.0])
    om = np.array([1.0, 2.0, 2.5, 5.0, 4.0, 3.0, 5.0, 1.0, 3.0])
    masks = subset_masks({"U_B": ub, "omega": om}, bounds, 1 / 3)
    np.testing.assert_array_equal(np.flatnonzero(masks["deep"]), [0, 1])  # 150 & 2.5: ω too high
    np.testing.assert_array_equal(np.flatnonzero(masks["shallow"]), [3, 4])
    assert masks["baseline"].all()
    tau = np.array([5.0, 7.0, 1.0, 2.0, 4.0, 3.0, 3.0, 3.0, 3.0])
    stats = subset_statistics({"U_B": ub, "omega": om}, {"tau_tot_s": tau}, bounds, 1 / 3, grid_points=50)
    s = stats["tau_tot_s"]
    assert len(s["grid"]) == 50 and (s["grid"][0], s["grid"][-1]) == (1.0, 7.0)
    assert (s["deep"]["count"], s["deep"]["mean"]) == (2, 6.0)
    assert s["deep"]["std"] == pytest.approx(math.sqrt(2.0))
    assert (s["shallow"]["count"], s["shallow"]["mean"]) == (2, 3.0)
    assert s["baseline"]["count"] == 9 and s["baseline"]["mean"] == pytest.approx(31 / 9)
    assert len(s["deep"]["density"]) == 50 and len(s["baseline"]["density"]) == 50


def test_subsets_json_of_a_folder(linear_dir):
    analyze_job(linear_dir)
    doc = json.loads((linear_dir / "subsets.json").read_text())
    X = np.load(linear_dir / "samples.npy")
    ub, om = X[:, 0], X[:, 1]
    deep = (ub >= 150.0 - 1e-9) & (om <= 0.5 + 5 / 3 + 1e-9)
    shallow = (ub <= 100.0 + 1e-9) & (om >= 5.5 - 5 / 3 - 1e-9)
    assert set(doc) == {"tau_tot_s", "tau_max_s", "meta"}
    for metric, a in LINEAR.items():
        m = doc[metric]
        y = X @ a
        assert m["deep"]["count"] == deep.sum() > 0 and m["shallow"]["count"] == shallow.sum() > 0
        assert m["baseline"]["count"] == len(X)
        assert m["deep"]["mean"] == pytest.approx(y[deep].mean())
        assert m["shallow"]["std"] == pytest.approx(y[shallow].std(ddof=1))
        grid = np.array(m["grid"])
        assert grid.size == 200 and grid[0] == pytest.approx(y.min()) and grid[-1] == pytest.approx(y.max())
        area = np.trapezoid(m["baseline"]["density"], grid)
        assert 0.9 < area < 1.01
