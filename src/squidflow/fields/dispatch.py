"""The compiled dispatch over the evaluator kinds (see :mod:`squidflow.fields`).

:func:`basis_at` is what the compiled integrator calls at every right-hand side:
one function for every evaluator, so one compiled integrator serves them all.
It imports the per-kind kernels of :mod:`~squidflow.fields.direct`,
:mod:`~squidflow.fields.grid` and :mod:`~squidflow.fields.linear` (a new kind
adds its kernel here); :func:`basis` evaluates any evaluator at many points
through it.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .base import KIND_GRID, KIND_GRID_LAZY, KIND_LINEAR, KIND_LOCAL, Evaluator, single_threaded
from .direct import direct_basis
from .grid import _interpolate, fill_leaf, grid_locate
from .linear import linear_basis
from .local import local_basis

__all__ = ["basis", "basis_at"]


@nb.njit(inline="always", cache=True)
def basis_at(x, y, field):
    """(v_c x, v_c y, v_b x, v_b y) at one point for any evaluator kind (``field``: a
    :class:`~squidflow.fields.base.Packed`).

    Inlined into its callers, so it is written to be small: one interpolation
    and one direct sum (the grid's fallback and the direct kind share it).
    The integrator inlines it at one place per hot loop (docs/performance.md,
    "Cold start"): each inlined copy costs compile time.
    """
    kind, f, a, g, i = field
    if kind == KIND_LINEAR:
        return linear_basis(x, y, f)
    if kind == KIND_GRID or kind == KIND_GRID_LAZY:
        entry, ox, oy, dx = grid_locate(x, y, f, i)
        if entry >= 0:
            if kind == KIND_GRID_LAZY and not g[entry, 0, 0, 0] == g[entry, 0, 0, 0]:
                fill_leaf(entry, ox, oy, dx, f, a, g)  # NaN: not evaluated yet
            return _interpolate(x, y, ox, oy, dx, entry, g)
    elif kind == KIND_LOCAL:
        return local_basis(x, y, f, a, g, i)
    return direct_basis(x, y, f, a)


@nb.njit(parallel=True, cache=True)
def _basis_many(pts, field, out):
    for j in nb.prange(pts.shape[0]):
        cx, cy, bx, by = basis_at(pts[j, 0], pts[j, 1], field)
        out[j, 0] = cx
        out[j, 1] = cy
        out[j, 2] = bx
        out[j, 3] = by


def basis(evaluator: Evaluator, points) -> tuple[np.ndarray, np.ndarray]:
    """The basis fields (v_c, v_b) of an evaluator at many points, through the compiled path.

    Parameters
    ----------
    evaluator : Evaluator
        Any evaluator (its :meth:`Evaluator.pack` record is used).
    points : (M, 2) array_like
        Points, µm.

    Returns
    -------
    v_c, v_b : (M, 2) ndarray
        The cilia and breathing basis fields (µm/s per µm/s of U_C and of U_B):
        the velocity is u = U_C v_c + U_B a(t) v_b (MODEL.md §3).
    """
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    out = np.empty((len(pts), 4))
    pack = evaluator.pack()
    with single_threaded(pack.kind):  # the local evaluator fills its boxes as it runs
        _basis_many(pts, pack, out)
    return out[:, :2], out[:, 2:]
