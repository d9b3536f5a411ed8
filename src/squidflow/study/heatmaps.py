"""Binned means of a metric over a pair of parameters (Fig 6 E–G, supplementary heatmaps).

Each parameter range is split into ``bins`` equal bins (``study.heatmap_bins``,
50 in the paper), giving a bins × bins grid; each cell holds the mean of the
metric over the parameter sets that fall in it (paper, Supplement "Data scatter
plots"). Cells that no set falls in are NaN: at small N many of the 2,500 cells
are empty.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

__all__ = ["binned_mean", "parameter_pairs"]


def parameter_pairs(names) -> list[tuple[str, str]]:
    """The parameter pairs in SALib's S2 order: (0, 1), (0, 2), …, (d − 2, d − 1)."""
    return list(combinations(list(names), 2))


def _range(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a pair (lo, hi) of numbers, got {value!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"{name}: got {value!r}; allowed: finite lo < hi")
    return lo, hi


def binned_mean(x, y, z, x_range, y_range, bins: int, *, status=None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean of ``z`` in each cell of a ``bins`` × ``bins`` grid over (x, y).

    Binning is that of :func:`numpy.histogram2d` with ``range=[x_range, y_range]``:
    bins are half-open ``[lo, hi)`` except the last, which includes its upper edge.

    Parameters
    ----------
    x, y, z : (n,) parameter values and metric values
    x_range, y_range : (lo, hi) of each parameter (the sweep's bounds); every used
        point must lie within them
    bins : number of bins per axis, >= 1
    status : optional (n,) integer run status; only rows with ``status == 0`` are
        used (failed runs of the sweep carry no metric)

    Returns
    -------
    edges_x : (bins + 1,), edges_y : (bins + 1,)
    mean : (bins, bins), ``mean[i, j]`` for ``edges_x[i] <= x < edges_x[i + 1]``
        and ``edges_y[j] <= y < edges_y[j + 1]`` (so ``mean.T`` for ``pcolormesh``);
        NaN where no point falls.

    Raises
    ------
    ValueError
        If the arrays differ in length, a used ``z`` is not finite, a used point is
        outside the ranges, or ``bins`` / a range is invalid.
    """
    x, y, z = (np.asarray(v, dtype=float).ravel() for v in (x, y, z))
    if not (len(x) == len(y) == len(z)):
        raise ValueError(f"x, y, z: lengths differ ({len(x)}, {len(y)}, {len(z)})")
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins: got {bins!r}; allowed: an integer >= 1")
    xr, yr = _range("x_range", x_range), _range("y_range", y_range)
    if status is not None:
        status = np.asarray(status).ravel()
        if len(status) != len(x):
            raise ValueError(f"status: length {len(status)} differs from x ({len(x)})")
        keep = status == 0
        x, y, z = x[keep], y[keep], z[keep]
    if not np.all(np.isfinite(z)):
        raise ValueError(f"z: {int(np.sum(~np.isfinite(z)))} used values are not finite "
                         "(pass the run status to exclude failed runs)")
    for name, v, (lo, hi) in (("x", x, xr), ("y", y, yr)):
        out = ~((v >= lo) & (v <= hi))
        if np.any(out):
            raise ValueError(f"{name}: {int(out.sum())} values outside the range [{lo:g}, {hi:g}], "
                             f"e.g. {v[out][0]!r}")
    rng = [xr, yr]
    counts, ex, ey = np.histogram2d(x, y, bins=bins, range=rng)
    sums, _, _ = np.histogram2d(x, y, bins=bins, range=rng, weights=z)
    mean = np.full(counts.shape, np.nan)
    np.divide(sums, counts, out=mean, where=counts > 0)
    return ex, ey, mean
