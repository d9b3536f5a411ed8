"""The exact evaluator: direct summation over the basis forces (MODEL.md §3, §14)."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..mrs.blobs import blob_id
from ..mrs.kernels import stokeslet_term, velocity_coefficients
from .base import KIND_DIRECT, Evaluator, Packed, register

_INV4PI = 1.0 / (4.0 * math.pi)

N_DIRECT = 9
"""Entries of ``f`` the direct sum reads: ε, the blob id, the rigid unknowns (6) and α (index 8)."""


@nb.njit(inline="always", cache=True)
def source_sum(x, y, a, lo, hi, eps, blob, alpha, cx, cy, bx, by):
    """Σ (A f + B (f·d) d) of both basis solves' forces over sources ``a[lo:hi]``, added to
    (cx, cy, bx, by) in source order (without the 1/4π and the rigid terms)."""
    for i in range(lo, hi):
        dx = x - a[i, 0]
        dy = y - a[i, 1]
        A, B = velocity_coefficients(dx * dx + dy * dy, eps, blob, alpha)
        ux, uy = stokeslet_term(A, B, dx, dy, a[i, 2], a[i, 3])
        vx, vy = stokeslet_term(A, B, dx, dy, a[i, 4], a[i, 5])
        cx += ux
        cy += uy
        bx += vx
        by += vy
    return cx, cy, bx, by


@nb.njit(inline="always", cache=True)
def direct_basis(x, y, f, a):
    """(v_c, v_b) at one point by direct summation.

    ``a`` is (N, 6): x, y, f_c (2), f_b (2); ``f`` holds eps, blob id, the
    rigid unknowns (U0_c, Ω_c, U0_b, Ω_b) of the two basis solves and the Brinkman α.
    """
    cx, cy, bx, by = source_sum(x, y, a, 0, a.shape[0], f[0], int(f[1]), f[8], 0.0, 0.0, 0.0, 0.0)
    # u = Σ S f − U0 − Ω (−y, x)
    cx = cx * _INV4PI - f[2] + f[4] * y
    cy = cy * _INV4PI - f[3] - f[4] * x
    bx = bx * _INV4PI - f[5] + f[7] * y
    by = by * _INV4PI - f[6] - f[7] * x
    return cx, cy, bx, by


@nb.njit(parallel=True, cache=True)
def direct_many(pts, f, a, out):
    """(v_c, v_b) at (M, 2) points by direct summation into ``out`` (M, 4) (the grid precompute)."""
    for j in nb.prange(pts.shape[0]):
        cx, cy, bx, by = direct_basis(pts[j, 0], pts[j, 1], f, a)
        out[j, 0] = cx
        out[j, 1] = cy
        out[j, 2] = bx
        out[j, 3] = by


@register("direct")
class DirectEvaluator(Evaluator):
    """Exact summation over all N Stokeslets of both basis solves: O(N) per point.

    The reference evaluator (``flow.evaluator = "direct"``).

    Parameters
    ----------
    flow : CavityFlow
        The solved flow.
    cfg : Config, optional
        Not used (the evaluators share one constructor signature).
    """

    kind = KIND_DIRECT

    def __init__(self, flow, cfg=None, **_options):
        super().__init__(flow)
        arrays = flow.basis_arrays()
        self.a = np.ascontiguousarray(
            np.hstack([arrays["sources"], arrays["forces_c"], arrays["forces_b"]])
        )
        self.f = np.r_[flow.geometry.eps, float(blob_id(flow.cilia.blob)), arrays["rigid_c"],
                       arrays["rigid_b"], flow.cilia.alpha].astype(np.float64)

    def pack(self):
        """The sources, forces and rigid unknowns for the compiled direct sum.

        Returns
        -------
        Packed
            ``kind`` ``KIND_DIRECT``, ``f`` (ε, blob id, rigid unknowns, α), ``a`` (N, 6):
            x, y (µm) and the forces of v_c and v_b.
        """
        return Packed(self.kind, self.f, self.a, _EMPTY_G, _EMPTY_I)


_EMPTY_G = np.zeros((1, 1, 1, 1))
_EMPTY_I = np.zeros((1, 1), dtype=np.int64)
