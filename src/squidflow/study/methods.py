"""Sensitivity indices of every study method in one JSON shape (MODEL.md §12).

``squidflow analyze DIR`` writes ``DIR/indices.json`` for every method::

    {
      "method": "morris",                      # sobol, morris, fast, rbd-fast, delta, pawn
      "names": ["U_B", ...],                   # the factors: parameters, or groups if grouped
      "indices": ["mu_star", "mu", "sigma"],   # the index names of this method, main one first
      "metrics": {
        "tau_tot_s": {"mu_star": [...], "mu_star_conf": [...], "mu": [...], "sigma": [...]},
        ...
      },
      "meta": {"n", "n_rows", "sampler", "analyser", "resamples", "confidence", "seed", ...}
    }

Each list has one value per factor (``null`` where undefined); ``<index>_conf``
is the half-width of SALib's bootstrap interval at ``meta.confidence`` where
SALib gives one.  The indices of each method (SALib's keys):

=========  =====================================  ==========================================
method     indices                                meaning
=========  =====================================  ==========================================
sobol      S1, ST (+ _conf)                       first-order and total Sobol' indices
morris     mu_star (+ _conf), mu, sigma           mean |elementary effect|, mean, std (units of Y)
fast       S1, ST (+ _conf)                       eFAST first-order and total indices
rbd-fast   S1 (+ _conf)                           RBD-FAST first-order index
delta      delta_raw, delta_balanced, delta_step, Borgonovo's moment-independent δ (SALib 1.6's
           S1 (+ _conf)                           three estimators); S1 from the same sample
pawn       median, mean, minimum, maximum, CV     PAWN KS statistics over the conditioning slices
=========  =====================================  ==========================================
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

__all__ = ["INDICES", "factor_names", "method_indices"]

#: The index names of each method, main index first (the one the bar figures show).
INDICES: dict[str, tuple[str, ...]] = {
    "sobol": ("ST", "S1"),
    "morris": ("mu_star", "mu", "sigma"),
    "fast": ("ST", "S1"),
    "rbd-fast": ("S1",),
    "delta": ("delta_raw", "delta_balanced", "delta_step", "S1"),
    "pawn": ("median", "mean", "minimum", "maximum", "CV"),
}

_CONF = {"sobol": ("S1", "ST"), "morris": ("mu_star",), "fast": ("S1", "ST"), "rbd-fast": ("S1",),
         "delta": ("delta_raw", "delta_balanced", "delta_step", "S1"), "pawn": ()}


def _nums(a) -> list[float | None]:
    out = []
    for x in np.asarray(a, dtype=float).ravel():
        out.append(float(x) if math.isfinite(x) else None)
    return out


def factor_names(problem: Mapping[str, Any]) -> list[str]:
    """The factors the indices are reported for: the groups (in first-appearance order) or the names."""
    if "groups" in problem:
        seen: list[str] = []
        for g in problem["groups"]:
            if g not in seen:
                seen.append(g)
        return seen
    return list(problem["names"])


def method_indices(method: str, problem: Mapping[str, Any], X: np.ndarray, Y: np.ndarray, *,
                   resamples: int = 100, confidence: float = 0.95, seed: int = 1, levels: int = 4,
                   fast_m: int = 4) -> dict[str, Any]:
    """The indices of one output ``Y`` (rows of ``X`` from the method's SALib sampler), JSON-ready.

    Returns ``{index: [value per factor], index_conf: [...]}`` for the method's
    :data:`INDICES`.  A constant output has undefined indices (all ``None``).
    """
    prob = dict(problem)
    Y = np.asarray(Y, dtype=float)
    X = np.asarray(X, dtype=float)
    names = factor_names(prob)
    keys = list(INDICES[method]) + [f"{k}_conf" for k in _CONF[method]]
    if Y.ndim != 1 or len(Y) != len(X):
        raise ValueError(f"Y must have one value per sample row ({len(X)}); got shape {Y.shape}")
    if not np.all(np.isfinite(Y)):
        raise ValueError(f"Y has {int(np.sum(~np.isfinite(Y)))} non-finite values; choose a row policy first")
    if np.ptp(Y) == 0.0:
        return {k: [None] * len(names) for k in keys}
    seed = int(seed)
    if method == "sobol":
        from SALib.analyze import sobol

        res = sobol.analyze(prob, Y, calc_second_order=True, num_resamples=resamples, conf_level=confidence,
                            seed=seed)
    elif method == "morris":
        from SALib.analyze import morris

        res = morris.analyze(prob, X, Y, num_resamples=resamples, conf_level=confidence, num_levels=levels,
                             seed=seed)
    elif method == "fast":
        from SALib.analyze import fast

        res = fast.analyze(prob, Y, M=fast_m, num_resamples=resamples, conf_level=confidence, seed=seed)
    elif method == "rbd-fast":
        from SALib.analyze import rbd_fast

        res = rbd_fast.analyze(prob, X, Y, num_resamples=resamples, conf_level=confidence, seed=seed)
    elif method == "delta":
        from SALib.analyze import delta

        res = delta.analyze(prob, X, Y, num_resamples=resamples, conf_level=confidence, seed=seed)
    elif method == "pawn":
        from SALib.analyze import pawn

        res = pawn.analyze(prob, X, Y, S=10, seed=seed)
    else:
        raise ValueError(f"unknown method {method!r}; allowed: {', '.join(INDICES)}")
    return {k: _nums(res[k]) for k in keys}
