"""The evaluator interface and the compiled dispatch (see :mod:`squidflow.fields`).

Extension contract: a subclass sets ``kind`` (an integer handled in
:func:`basis_at`), registers itself by name with :func:`register`, and returns
from :meth:`Evaluator.pack` a tuple ``(kind, f, a, g, i)`` with ``f`` a 1-D
float64 array, ``a`` a 2-D float64 array, ``g`` a 4-D float64 array and ``i``
a 2-D int64 array (unused ones may be 1-element dummies).  ``basis_at`` must
return (v_c, v_b) at a point exactly as :meth:`CavityFlow.basis_velocity` would
(within the evaluator's documented accuracy).
"""

from __future__ import annotations

import contextlib

import numba as nb
import numpy as np

KIND_DIRECT = 0
KIND_GRID = 1
KIND_LINEAR = 2
KIND_GRID_LAZY = 3  # a grid whose leaves are evaluated on first use (single-threaded callers only)

EVALUATORS: dict[str, type] = {}


def register(name: str):
    def deco(cls):
        cls.name = name
        EVALUATORS[name] = cls
        return cls

    return deco


class Evaluator:
    """Base class: holds the flow and packs compiled-kernel data."""

    name = "abstract"
    kind = -1

    def __init__(self, flow):
        self.flow = flow

    def pack(self) -> tuple:  # pragma: no cover - abstract
        raise NotImplementedError

    def pack_lazy(self) -> tuple:
        """:meth:`pack`, or data the kernel may complete as it runs (the lazy grid); the caller
        then runs its kernel under :func:`single_threaded`."""
        return self.pack()

    def save(self) -> None:
        """Cache what a run evaluated (the lazy grid); nothing for other evaluators."""

    def basis(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(v_c, v_b) at (M, 2) points through the compiled path."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        out = np.empty((len(pts), 4))
        kind, f, a, g, i = self.pack()
        _basis_many(pts, kind, f, a, g, i, out)
        return out[:, :2], out[:, 2:]


@contextlib.contextmanager
def single_threaded(kind: int):
    """Run the compiled kernels called inside on one thread if ``kind`` is :data:`KIND_GRID_LAZY`
    (a lazily filled grid is written by whichever thread first meets a leaf)."""
    if kind != KIND_GRID_LAZY:
        yield
        return
    n = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        yield
    finally:
        nb.set_num_threads(n)


def make_evaluator(name: str, flow, cfg=None, **options) -> Evaluator:
    """An evaluator by name (``flow.evaluator``); unknown names list the valid ones.

    ``options`` go to the evaluator (e.g. ``progress`` for the grid precompute).
    """
    if name not in EVALUATORS or name == "linear":
        raise ValueError(f"flow.evaluator: unknown evaluator {name!r}; allowed: {', '.join(repr(e) for e in EVALUATORS if e != 'linear')}")
    return EVALUATORS[name](flow, cfg, **options)


from .direct import direct_basis  # noqa: E402  (registration order)
from .grid import _interpolate, fill_leaf, grid_locate  # noqa: E402
from .linear import linear_basis  # noqa: E402


@nb.njit(inline="always", cache=True)
def basis_at(x, y, kind, f, a, g, i):
    """(v_c x, v_c y, v_b x, v_b y) at one point for any evaluator kind.

    Inlined into its callers, so it is written to be small: one interpolation
    and one direct sum (the grid's fallback and the direct kind share it).
    The integrator inlines it at one place per hot loop (docs/performance.md,
    "Cold start"): each inlined copy costs compile time.
    """
    if kind == KIND_LINEAR:
        return linear_basis(x, y, f)
    if kind == KIND_GRID or kind == KIND_GRID_LAZY:
        entry, ox, oy, dx = grid_locate(x, y, f, i)
        if entry >= 0:
            if kind == KIND_GRID_LAZY and not g[entry, 0, 0, 0] == g[entry, 0, 0, 0]:
                fill_leaf(entry, ox, oy, dx, f, a, g)  # NaN: not evaluated yet
            return _interpolate(x, y, ox, oy, dx, entry, g)
    return direct_basis(x, y, f, a)


@nb.njit(parallel=True, cache=True)
def _basis_many(pts, kind, f, a, g, i, out):
    for j in nb.prange(pts.shape[0]):
        cx, cy, bx, by = basis_at(pts[j, 0], pts[j, 1], kind, f, a, g, i)
        out[j, 0] = cx
        out[j, 1] = cy
        out[j, 2] = bx
        out[j, 3] = by
