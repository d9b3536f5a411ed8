"""The saved results a claim predicate reads (MODEL.md §13).

:class:`Evidence` bundles, for one variant, the outputs the predicates of
:mod:`squidflow.audit.claims` need, each as plain data:

==============  ==================================================================
key             what it is (source file)
==============  ==================================================================
``flow``        ``flow.json`` of ``squidflow flow``: peak speeds, per-phase maxima
``metrics``     ``metrics.json`` of ``squidflow run``: nominal τ_tot, τ_max
``sobol``       ``sobol.json`` of ``squidflow analyze``
``subsets``     ``subsets.json`` of ``squidflow analyze``: means, KDEs
``sweep``       the sweep table (``results.parquet``) as arrays, with the bounds
``convergence`` ``convergence.csv`` of ``squidflow convergence`` as arrays
``proxies``     ``proxies.json`` of the audit (trajectory proxies, :mod:`.proxies`)
``settings``    ``{"sample_interval_s": Δ or 0, "zone_radius_um", "appendage_radius_um",
                "figure_grid_spacing_um", "nominal": {...}}``
==============  ==================================================================

Any key may be missing; a predicate that needs it reports *not checkable*.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..study.heatmaps import binned_mean

__all__ = ["Evidence", "MissingEvidence", "heatmap", "load_convergence_csv", "load_sweep_table"]

PARAMETERS = ("U_B", "omega", "U_C", "Y0")


class MissingEvidence(LookupError):
    """A predicate needs an output that the variant's results do not have."""


@dataclass
class Evidence:
    """Saved results of one variant (see the module docstring); ``get`` raises :class:`MissingEvidence`."""

    data: dict[str, Any] = field(default_factory=dict)

    def get(self, key: str) -> Any:
        if self.data.get(key) is None:
            raise MissingEvidence(f"no {key!r} output for this variant")
        return self.data[key]

    def has(self, key: str) -> bool:
        return self.data.get(key) is not None

    @property
    def sample_interval(self) -> float:
        """Sampling interval of the metrics, s (0 for continuous-time metrics)."""
        return float(self.data.get("settings", {}).get("sample_interval_s", 0.0))


def load_convergence_csv(path: str | Path) -> dict[str, np.ndarray]:
    """``convergence.csv`` as ``{column: float array}`` (empty cells are NaN)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def load_sweep_table(directory: str | Path) -> dict[str, Any]:
    """The sweep's parameters and metrics as arrays plus ``bounds`` (from ``manifest.json``).

    Only successful rows (``status == 0``) are kept; ``n_failed`` says how many were not.
    """
    import pyarrow.parquet as pq

    directory = Path(directory)
    manifest = json.loads((directory / "manifest.json").read_text())
    problem = manifest["problem"]
    cols = [*problem["names"], "tau_tot_s", "tau_max_s", "status"]
    t = pq.read_table(directory / "results.parquet", columns=cols)
    arr = {c: t.column(c).to_numpy() for c in cols}
    ok = arr.pop("status") == 0
    out: dict[str, Any] = {c: np.asarray(v, dtype=float)[ok] for c, v in arr.items()}
    out["bounds"] = {n: tuple(float(v) for v in b) for n, b in zip(problem["names"], problem["bounds"])}
    out["n_failed"] = int((~ok).sum())
    return out


def heatmap(sweep: Mapping[str, Any], pair: tuple[str, str], metric: str, bins: int = 50
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Binned mean of ``metric`` over ``pair`` (Fig 6 E–G): cell-centre fractions of each range and the means.

    Returns ``(fx, fy, mean)``: ``fx`` (bins,) and ``fy`` (bins,) are the bin centres as
    fractions of each parameter's range (0 = minimum, 1 = maximum) and ``mean`` is
    (bins, bins), ``mean[i, j]`` for x bin i and y bin j, NaN in empty cells.
    """
    p, q = pair
    bp, bq = sweep["bounds"][p], sweep["bounds"][q]
    ex, ey, mean = binned_mean(sweep[p], sweep[q], sweep[metric], bp, bq, bins)
    fx = ((ex[:-1] + ex[1:]) / 2 - bp[0]) / (bp[1] - bp[0])
    fy = ((ey[:-1] + ey[1:]) / 2 - bq[0]) / (bq[1] - bq[0])
    return fx, fy, mean
