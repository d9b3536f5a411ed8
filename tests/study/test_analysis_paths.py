"""Edge cases of the pure analysis functions, each checked against a by-hand answer (MODEL.md §6)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from squidflow.study.analysis import (
    _check_problem,
    _n_base,
    apply_policy,
    row_status,
    saltelli_blocks,
    scipy_crosscheck,
    subset_masks,
)

PROBLEM = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0], [2.0, 5.0]]}


@pytest.mark.parametrize("problem, match", [
    ({"num_vars": 0, "names": [], "bounds": np.zeros((0, 2))}, "num_vars = 0"),
    ({"num_vars": 2, "names": ["a"], "bounds": [[0, 1], [0, 1]]}, "num_vars = 2 but 1 names"),
    ({"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1]]}, r"bounds of shape \(1, 2\)"),
    ({"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1], [0, np.inf]]}, "finite"),
    ({"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1], [3, 3]]}, "lo < hi"),
    ({"names": ["a"], "bounds": [[0, 1]]}, "must have num_vars"),
])
def test_each_bad_problem_alone_is_refused(problem, match):
    with pytest.raises(ValueError, match=match):
        _check_problem(problem)


def test_good_problems():
    assert _check_problem(PROBLEM) == (2, ["a", "b"])
    assert _check_problem({"num_vars": 1, "names": ["x"], "bounds": [[-1.0, 1.0]]}) == (1, ["x"])


def test_n_base_and_saltelli_blocks_by_hand():
    assert _n_base(12, 2) == 2 and _n_base(6, 2) == 1
    for bad in (0, 5, 13):
        with pytest.raises(ValueError, match="not a multiple of 2D \\+ 2 = 6"):
            _n_base(bad, 2)
    f_A, f_B, f_AB, f_BA = saltelli_blocks(np.arange(12.0), 2)  # blocks A, AB1, AB2, BA1, BA2, B
    np.testing.assert_array_equal(f_A, [0, 6])
    np.testing.assert_array_equal(f_B, [5, 11])
    np.testing.assert_array_equal(f_AB, [[1, 7], [2, 8]])
    np.testing.assert_array_equal(f_BA, [[3, 9], [4, 10]])


def test_scipy_crosscheck_shapes_skips_and_agreement():
    rng = np.random.default_rng(1)
    D, N = 2, 4
    with pytest.raises(ValueError, match=r"Y has shape \(23,\); expected \(24,\) for N = 4, D = 2"):
        scipy_crosscheck(np.zeros(23), D, N)
    assert "power of 2" in scipy_crosscheck(np.zeros(18), D, 3)["skipped"]
    assert "constant" in scipy_crosscheck(np.ones(24), D, N)["skipped"]
    Y = rng.random(24)
    plain = scipy_crosscheck(Y, D, N)
    assert "skipped" not in plain and len(plain["S1"]) == D and "agree" not in plain
    n1 = scipy_crosscheck(rng.random(6), D, 1)  # N = 1 is a power of 2
    assert "skipped" not in n1
    s1, st = np.array(plain["S1"]), np.array(plain["ST"])
    # SALib values equal to scipy's with zero-width intervals: inside; move one ST out: not all inside
    inside = {"S1": s1.tolist(), "S1_conf": [0.0, 0.0], "ST": st.tolist(), "ST_conf": [0.0, 0.0]}
    r = scipy_crosscheck(Y, D, N, salib=inside)
    assert r["agree"] is True and r["max_abs_diff_S1"] == 0.0
    off = dict(inside, ST=[st[0], st[1] + 0.5])
    r = scipy_crosscheck(Y, D, N, salib=off)
    assert r["S1_within_salib_interval"] == [True, True] and r["ST_within_salib_interval"] == [True, False]
    assert r["agree"] is False and r["max_abs_diff_ST"] == pytest.approx(0.5)
    off = dict(inside, S1=[s1[0] - 0.25, s1[1]])
    assert scipy_crosscheck(Y, D, N, salib=off)["agree"] is False


def _table(samples, idx=None, **cols):
    idx = np.arange(len(samples)) if idx is None else np.asarray(idx)
    t = pd.DataFrame({"sample_index": idx, "a": samples[idx % len(samples), 0], "b": samples[idx % len(samples), 1],
                      "y": np.arange(len(idx), dtype=float), "status": np.zeros(len(idx), dtype=np.int64),
                      "message": [""] * len(idx)})
    for k, v in cols.items():
        t[k] = v
    return t


def test_sample_index_must_be_integral():
    s = np.c_[np.linspace(0, 1, 6), np.linspace(2, 5, 6)]
    t = _table(s)
    ok = row_status(t.assign(sample_index=t.sample_index.astype(float)), s, ["a", "b"], ["y"])
    np.testing.assert_array_equal(ok.Y[:, 0], np.arange(6.0))
    for bad in (t.sample_index + 0.5, t.sample_index.astype(str), t.sample_index.where(t.index != 2, np.nan)):
        with pytest.raises(ValueError, match="sample_index must hold integers"):
            row_status(t.assign(sample_index=bad), s, ["a", "b"], ["y"])
    with pytest.raises(ValueError, match=r"lacks columns \['status'\]"):
        row_status(t.drop(columns="status"), s, ["a", "b"], ["y"])


def test_parameter_match_is_relative_to_the_sample_scale():
    # tiny values: a difference of 1e-10 is 1e-7 of the scale, a real mismatch
    s = np.c_[np.linspace(1e-4, 1e-3, 6), np.linspace(2e-4, 5e-4, 6)]
    t = _table(s)
    row_status(t, s, ["a", "b"], ["y"])
    moved = t.copy()
    moved.loc[1, "a"] += 1e-10
    with pytest.raises(ValueError, match=r"parameters of 1 rows differ from samples.npy \(first sample indices: \[1\]"):
        row_status(moved, s, ["a", "b"], ["y"])
    # large values: a difference of 1e-8 is 2e-11 of the scale, rounding, accepted
    s = np.c_[np.linspace(100, 500, 6), np.linspace(200, 400, 6)]
    t = _table(s)
    t.loc[4, "b"] += 1e-8
    row_status(t, s, ["a", "b"], ["y"])


def test_refusal_quotes_the_most_common_messages_first():
    s = np.c_[np.linspace(0, 1, 12), np.linspace(2, 5, 12)]
    t = _table(s)
    t.loc[[1, 2, 7], "status"] = 1
    t.loc[[1, 2, 7], "message"] = "boom"
    t.loc[9, "status"] = 2
    t.loc[9, "message"] = "bang"
    rows = row_status(t, s, ["a", "b"], ["y"])
    assert rows.messages == {1: "boom", 2: "boom", 7: "boom", 9: "bang"}
    with pytest.raises(ValueError) as exc:
        apply_policy(rows, 2, "refuse")
    text = str(exc.value)
    assert "4 failed rows" in text and "first sample indices: [1, 2, 7, 9]" in text
    assert "messages: 3× 'boom'; 1× 'bang')" in text
    assert "in 2 of 2 base-sample groups" in text
    t.loc[[3, 4, 5, 6], "status"] = 3
    t.loc[[3, 4, 5, 6], "message"] = "crash"
    text = str(pytest.raises(ValueError, apply_policy, row_status(t, s, ["a", "b"], ["y"]), 2, "refuse").value)
    assert "messages: 4× 'crash'; 3× 'boom'; 1× 'bang')" in text
    assert "8 failed rows (status != 0 or a non-finite output; first sample indices: [1, 2, 3, 4, 5];" in text


def test_subset_masks_boundaries_inclusive():
    p = {"U_B": np.array([50.0, 100.0, 150.0, 200.0, 150.0]), "omega": np.array([0.5, 5.5, 2.0, 0.5, 2.5])}
    m = subset_masks(p, {"U_B": (50.0, 200.0), "omega": (0.5, 5.5)}, 1 / 3)
    np.testing.assert_array_equal(m["deep"], [False, False, True, True, False])
    np.testing.assert_array_equal(m["shallow"], [False, True, False, False, False])
    assert m["baseline"].all()
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="subset fraction"):
            subset_masks(p, {"U_B": (50.0, 200.0), "omega": (0.5, 5.5)}, bad)


def test_refusal_quotes_at_most_three_messages():
    s = np.c_[np.linspace(0, 1, 12), np.linspace(2, 5, 12)]
    t = _table(s)
    for rows, msg in (([0, 1, 2, 3], "w"), ([4, 5, 6], "x"), ([7, 8], "y"), ([9], "z")):
        t.loc[rows, "status"] = 1
        t.loc[rows, "message"] = msg
    text = str(pytest.raises(ValueError, apply_policy, row_status(t, s, ["a", "b"], ["y"]), 2, "refuse").value)
    assert "messages: 4× 'w'; 3× 'x'; 2× 'y')" in text and "'z'" not in text


# --------------------------------------------------------------------------- policies, subsets, folders
def _rows(n_groups, bad_rows, d=2):
    from squidflow.study.analysis import RowStatus

    n = n_groups * (2 * d + 2)
    Y = np.arange(n, dtype=float)[:, None]
    failed = np.zeros(n, bool)
    failed[list(bad_rows)] = True
    return RowStatus(Y=Y, missing=np.zeros(n, bool), failed=failed, messages={int(i): "x" for i in bad_rows})


def test_drop_groups_keeps_the_other_groups_in_order():
    Y, n_used, meta = apply_policy(_rows(3, [7]), 2, "drop-groups")  # group 1 of 3 has a failed row
    assert n_used == 2 and meta["dropped_groups"] == 1 and meta["affected_groups"] == 1
    np.testing.assert_array_equal(Y[:, 0], np.r_[np.arange(6.0), np.arange(12.0, 18.0)])
    with pytest.raises(ValueError, match="leaving 1; at least 2 are needed"):
        apply_policy(_rows(3, [0, 13]), 2, "drop-groups")
    Y, n_used, meta = apply_policy(_rows(2, [3]), 2, "impute-mean")
    assert n_used == 2 and Y[3, 0] == pytest.approx(np.mean(np.delete(np.arange(12.0), 3)))


def test_subset_statistics_density_rules():
    from squidflow.study.analysis import subset_statistics

    p = {"U_B": np.array([60.0, 70.0, 190.0, 195.0, 80.0]), "omega": np.array([5.0, 5.2, 1.0, 1.2, 5.4])}
    b = {"U_B": (50.0, 200.0), "omega": (0.5, 5.5)}
    # small spread (< 1 s): still a density; a constant subset (deep: 2 equal values): none, and no error
    out = subset_statistics(p, {"m": np.array([0.1, 0.12, 0.3, 0.3, 0.15])}, b, 1 / 3, grid_points=7)
    m = out["m"]
    np.testing.assert_allclose(m["grid"], np.linspace(0.1, 0.3, 7))
    assert m["deep"]["count"] == 2 and m["deep"]["density"] is None and m["deep"]["std"] == 0.0
    assert m["shallow"]["count"] == 3 and len(m["shallow"]["density"]) == 7
    assert m["baseline"]["std"] == pytest.approx(np.std([0.1, 0.12, 0.3, 0.3, 0.15], ddof=1))
    for bad in (np.array([0.1, np.nan, 0.3, 0.3, 0.2]), np.array([0.1, 0.2]), np.array([0.1, np.inf, 1, 2, 3])):
        with pytest.raises(ValueError, match="need finite values, one per row"):
            subset_statistics(p, {"m": bad}, b, 1 / 3)
    empty = subset_statistics({"U_B": np.zeros(0), "omega": np.zeros(0)}, {"m": np.zeros(0)}, b, 1 / 3)
    assert empty["m"]["grid"] == [] and empty["m"]["baseline"]["count"] == 0


@pytest.fixture
def folder(tmp_path):
    from .test_analysis import write_sweep

    problem = {"num_vars": 2, "names": ["U_B", "omega"], "bounds": [[50.0, 200.0], [0.5, 5.5]]}
    d = tmp_path / "sw"
    write_sweep(d, "squid", problem, 4, 3, {"tau_tot_s": lambda X: X[:, 0] * 1e-3 + X[:, 1] ** 2 * 1e-2,
                                            "tau_max_s": lambda X: np.full(len(X), 0.5)})
    return d


def test_folder_checks_and_constant_metrics(folder):
    import json

    from squidflow.study.analysis import analyze_job, load_sweep, summary_text

    sw = load_sweep(folder)
    assert sw.n_base == 4 and sw.samples.shape == (24, 2)
    man = json.loads((folder / "manifest.json").read_text())
    for key, value, match in (("n_base", True, "n_base must be a positive integer"),
                              ("n_base", "4", "n_base must be a positive integer"),
                              ("n_base", 0, "n_base must be a positive integer"),
                              ("n_sets", 25, r"n_sets = 25 but n_base \(2D \+ 2\) = 24")):
        (folder / "manifest.json").write_text(json.dumps(dict(man, **{key: value})))
        with pytest.raises(ValueError, match=match):
            load_sweep(folder)
    (folder / "manifest.json").write_text(json.dumps({k: v for k, v in man.items() if k != "n_sets"}))
    assert load_sweep(folder).n_base == 4  # n_sets is optional
    (folder / "manifest.json").write_text(json.dumps(man))
    # BA rows that do not match A and B (the AB rows still do): refused
    X = np.load(folder / "samples.npy")
    bad = X.copy()
    bad[3, 0] += 1.0  # group 0: rows A, AB1, AB2, BA1, BA2, B; row 3 is BA1
    np.save(folder / "samples.npy", bad)
    with pytest.raises(ValueError, match="rows AB/BA of parameter 0 do not match A and B"):
        load_sweep(folder)
    np.save(folder / "samples.npy", X)
    summary = analyze_job(folder)
    meta = json.loads((folder / "sobol.json").read_text())["meta"]
    assert meta["constant_metrics"] == ["tau_max_s"]
    subsets = json.loads((folder / "subsets.json").read_text())
    assert subsets["meta"]["std_ddof"] == 1
    assert summary["indices"]["tau_max_s"]["S1"] == [None, None]
    text = summary_text(summary)
    assert "undefined" in text and "N = 4 of 4 base samples" in text


def test_one_base_sample_is_a_valid_folder(tmp_path):
    from squidflow.study.analysis import load_sweep

    from .test_analysis import write_sweep

    problem = {"num_vars": 2, "names": ["U_B", "omega"], "bounds": [[50.0, 200.0], [0.5, 5.5]]}
    write_sweep(tmp_path / "one", "squid", problem, 1, 3, {"tau_tot_s": lambda X: X[:, 0], "tau_max_s": lambda X: X[:, 1]})
    assert load_sweep(tmp_path / "one").n_base == 1


def test_summary_text_formats_values_without_intervals():
    from squidflow.study.analysis import summary_text

    meta = {"model": "squid", "n_base_used": 4, "n_base": 4, "n_rows": 24, "policy": "refuse", "resamples": 10,
            "confidence": 0.95, "affected_groups": 0, "names": ["a", "b"],
            "crosscheck": {"y": {"skipped": "constant output"}}}
    summary = {"meta": meta, "sobol": "s.json", "subsets": None,
               "indices": {"y": {"S1": [0.5, None], "S1_conf": [None, None], "ST": [0.25, 0.125],
                                 "ST_conf": [0.01, None]}}}
    lines = summary_text(summary).splitlines()
    assert lines[2] == "         a  S1  0.500±  -    ST  0.250±0.010"
    assert lines[3] == "         b  S1   undefined   ST  0.125±  -  "
    assert lines[-1] == "analyze: wrote s.json"
