"""The `published-code` preset end to end at its real settings, and the MODEL.md §4 check of both presets
(issue 14, item 3).

`published-code` runs what the authors' driver ran: ρ = 10, a fixed 30 s
horizon, all 50 bacteria as one coupled system at rtol 1e-3 / atol 4.5e-5 µm,
metrics from 0.1 s samples with the streak bug.  Its τ are compared with the
independent solve_ivp reference (``reference_solve_ivp.py``; the accurate
trajectories under the same model, with the same sampled metric rule).

"Within that preset's own integration error": the error estimate is the one
MODEL.md §4 prescribes, the change of the metric when both tolerances are
tightened 100× (``squidflow.checks.tolerance_check``).  Measured with the exact
velocity: τ_tot 2.782 s → 2.986 s (7.3 %), τ_max 2.8 s → 2.6 s; the reference
is 3.002 s and 2.6 s, so the preset's actual errors (0.220 s, 0.2 s) are 1.08
and 1.0 times the estimate.  Allowed: 1.5 times the estimate.  The remaining
0.016 s is the 100× run's own error (1000× gives 3.002 s exactly, see
``test_reference_metrics.py``).  A model difference (not an integration error)
would not shrink under tightening and would fail here or there.
"""

from __future__ import annotations

import json

import pytest

from squidflow.checks import METRICS, tolerance_check
from squidflow.config import load_config
from squidflow.fields import make_evaluator

from . import reference_solve_ivp as ref

REF = json.loads(ref.DATA.read_text())["presets"]


def test_published_code_settings():
    """The preset runs at the settings of MODEL.md §10."""
    cfg = load_config("published-code")
    assert cfg["discretisation.rho"] == 10.0 and cfg["flow.evaluator"] == "grid"
    assert (cfg["transport.horizon"], cfg["transport.horizon_fixed_s"]) == ("fixed", 30.0)
    assert (cfg["transport.integration"], cfg["transport.rtol"], cfg["transport.atol"]) == ("coupled", 1e-3, 4.5e-5)
    assert (cfg["metrics.method"], cfg["metrics.sample_interval"], cfg["metrics.streak_bug"]) == ("sampled", 0.1, True)


@pytest.mark.slow
def test_published_code_against_reference_and_tolerance_check(flows, direct):
    """At its own settings (exact velocity): off the reference by no more than its integration error, and
    that error fails the §4 check (τ_tot moves 7.3 % when the tolerances are tightened 100×)."""
    chk = tolerance_check(load_config("published-code"), flow=flows["published-code"],
                          evaluator=direct["published-code"])
    tau_ref = REF["published-code"]["tau"]["sampled"]
    for m in METRICS:
        base, tight = chk[m]["default"], chk[m]["tightened"]
        estimate = abs(base - tight)
        assert abs(base - tau_ref[m]) <= 1.5 * estimate + 1e-9, (m, base, tight, tau_ref[m])
    # the preset's τ_tot is really off (by more than the §4 limit), not only its estimate
    assert abs(chk["tau_tot_s"]["default"] - tau_ref["tau_tot_s"]) > 0.005 * tau_ref["tau_tot_s"]
    assert chk["passed"] is False and chk["max_rel_change"] > 0.05
    # README "Results" (the direct-evaluator numbers in brackets) and docs/transport.md
    assert chk["tau_tot_s"]["default"] == pytest.approx(2.782, abs=1e-9)
    assert chk["tau_max_s"]["default"] == pytest.approx(2.8, abs=1e-9)
    assert chk["tau_tot_s"]["tightened"] == pytest.approx(2.986, abs=1e-9)
    assert chk["tau_max_s"]["tightened"] == pytest.approx(2.6, abs=1e-9)
    assert (tau_ref["tau_tot_s"], tau_ref["tau_max_s"]) == pytest.approx((3.002, 2.6), abs=1e-9)


@pytest.mark.slow
def test_published_code_readme_numbers_grid(flows):
    """The README's 2.678 s / 2.6 s (grid evaluator, the preset's default) and the "11 %" of its
    tolerance check (docs/transport.md: 2.678 s → 2.986 s, +11.5 %).  These are integration noise of
    the preset (docs/performance.md): a change of summation order moves them; then update the README
    with `squidflow check tolerance --preset published-code`."""
    cfg = load_config("published-code")
    grid = make_evaluator("grid", flows["published-code"], cfg)
    chk = tolerance_check(cfg, flow=flows["published-code"], evaluator=grid)
    assert chk["tau_tot_s"]["default"] == pytest.approx(2.678, abs=1e-9)
    assert chk["tau_max_s"]["default"] == pytest.approx(2.6, abs=1e-9)
    assert chk["tau_tot_s"]["tightened"] == pytest.approx(2.986, abs=1e-9)
    assert chk["tau_max_s"]["tightened"] == pytest.approx(2.6, abs=1e-9)
    # the check reports the change relative to the tightened value (10.3 %); relative to the default
    # value, as README and docs/transport.md state it, it is 11.5 %
    assert chk["tau_tot_s"]["rel_change"] == pytest.approx(0.308 / 2.986, rel=1e-6)
    moved = chk["tau_tot_s"]["tightened"] - chk["tau_tot_s"]["default"]
    assert moved / chk["tau_tot_s"]["default"] == pytest.approx(0.115, abs=0.0005)
    assert chk["passed"] is False
    tau_ref = REF["published-code"]["tau"]["sampled"]
    assert abs(chk["tau_tot_s"]["default"] - tau_ref["tau_tot_s"]) <= 1.5 * abs(
        chk["tau_tot_s"]["default"] - chk["tau_tot_s"]["tightened"])


@pytest.mark.slow
def test_tolerance_check_passes_for_paper(flows, direct):
    """`paper` at its own tolerances passes the §4 check (exact velocity: 9.6e-5 and 3.1e-4), and its τ
    are the README's bracketed direct-evaluator values."""
    chk = tolerance_check(load_config("paper"), flow=flows["paper"], evaluator=direct["paper"])
    assert chk["passed"] is True and chk["max_rel_change"] < 1e-3
    assert round(chk["tau_tot_s"]["default"], 4) == 0.5713
    assert round(chk["tau_max_s"]["default"], 4) == 1.8867
    tau_ref = REF["paper"]["tau"]["continuous"]
    for m in METRICS:
        # the tightened run is closer to the reference than the default one: the spread is integration error
        assert abs(chk[m]["tightened"] - tau_ref[m]) < abs(chk[m]["default"] - tau_ref[m])
