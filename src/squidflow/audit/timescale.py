"""One time factor per variant: paper_time ≈ variant_time / c (MODEL.md §13).

MODEL.md §13 names one hypothesis to test, not to assume: the paper's reported
times are the published code's times divided by 2π (its breathing is
a(t) = ½(1 + cos ωt) with ω in rad/s). For each variant the single factor c
that best maps its times onto the paper's is fitted by least squares in log
space over the time claims (nominal metrics, subset means, PDF peaks):

    log c = mean_k (log v_k − log p_k),

with a percentile bootstrap over the claims for its uncertainty. 2π appears
only here, as :data:`HYPOTHESIS`, the value the interval is tested against.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

__all__ = ["HYPOTHESIS", "fit_time_factor"]

#: The hypothesis of MODEL.md §13 (paper times = published-code times / 2π); tested, never applied.
HYPOTHESIS = 2.0 * math.pi


def fit_time_factor(values: Mapping[str, float], paper: Mapping[str, float], *, resamples: int = 2000,
                    confidence: float = 0.95, seed: int = 20251216, hypothesis: float = HYPOTHESIS) -> dict:
    """Fit c with paper ≈ value / c over the claims present in both mappings with positive values.

    Returns a JSON-ready dict: ``factor``, ``interval`` (percentile bootstrap over the
    claims, ``resamples`` draws), ``log_residual_sd`` (spread of log(v/p) around
    log c), ``n_claims``, ``claims`` and ``hypothesis_inside`` (is ``hypothesis`` in the interval).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: got {confidence!r}; allowed: 0 < confidence < 1")
    if resamples < 1:
        raise ValueError(f"resamples: got {resamples!r}; allowed: an integer >= 1")
    ids = [k for k in paper if values.get(k) is not None and np.isfinite(values[k]) and values[k] > 0
           and paper[k] > 0]
    if len(ids) < 2:
        return {"factor": None, "interval": None, "n_claims": len(ids), "claims": ids,
                "hypothesis": hypothesis, "hypothesis_inside": None, "note": "fewer than 2 positive time claims"}
    r = np.array([math.log(values[k]) - math.log(paper[k]) for k in ids])
    logc = float(r.mean())
    rng = np.random.default_rng(seed)
    boots = r[rng.integers(0, len(r), size=(resamples, len(r)))].mean(axis=1)
    a = (1.0 - confidence) / 2.0
    lo, hi = (float(math.exp(q)) for q in np.quantile(boots, [a, 1.0 - a]))
    return {
        "factor": math.exp(logc), "interval": [lo, hi], "confidence": confidence, "resamples": resamples,
        "seed": seed, "log_residual_sd": float(r.std(ddof=1)), "n_claims": len(ids), "claims": ids,
        "ratios": {k: float(math.exp(x)) for k, x in zip(ids, r)},
        "hypothesis": hypothesis, "hypothesis_inside": bool(lo <= hypothesis <= hi),
        "method": "least squares in log space, percentile bootstrap over the claims",
    }
