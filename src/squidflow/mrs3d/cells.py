"""A fast evaluation of NEAREST fields: each far force cell as its point force and second moment (docs/3d.md).

In the NEAREST discretisation (:mod:`squidflow.mrs3d.nearest`) the field is the
sum over all Q quadrature points, u(x) = Σ_q S_ε(x − X_q) w_q f_ν(q), and Q is
large (207,172 for the ``paper`` cavity at h = 200 µm, 27 per force point).  The
quadrature points that share a force point k form its *cell*; their point forces
are all parallel (w_q f_k), so far from the cell its field is that of its total
force W_k f_k (W_k = Σ w_q) at its weighted centroid c_k = Σ w_q X_q / W_k (the
first moment about c_k vanishes) plus a second-order term in the cell's second
moment M_k = Σ w_q (X_q − c_k)(X_q − c_k) / W_k.  The expansion's error is of
third order in the cell size a over the distance.

:class:`CellSum` sums a cell point by point (exactly as :meth:`Solution.velocity`)
when the target is within ``near`` × its size of its centroid, the size being
the cell's diameter (twice the largest distance of its quadrature points from
c_k; cells differ in size on graded surfaces), and every farther cell by its
two-term expansion.  With ``near`` of a few it costs K + (the quadrature points
near the target) kernel evaluations instead of Q, and it evaluates several
fields of the same surface (the two basis fields) in one pass.  The tests bound
its difference from the direct sum (``tests/mrs3d/test_cells.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels, validate
from .system import Solution

__all__ = ["CellSum"]


@dataclass(frozen=True)
class CellSum:
    """F fields of one NEAREST surface, cells within ``near`` sizes summed exactly and farther ones expanded.

    Build it with :meth:`from_solutions`.

    Attributes
    ----------
    quadrature : (Q, 3) ndarray
        The quadrature points, cell by cell.
    q_forces : (Q, 3F) ndarray
        Their point forces w_q f_ν(q), the F fields side by side.
    starts : (K + 1,) ndarray of int64
        Cell k holds rows ``starts[k]:starts[k + 1]``.
    centroids : (K, 3) ndarray
        The weighted centroids c_k.
    moments : (K, 6) ndarray
        The cells' weighted second moments about c_k per unit weight (xx, yy, zz, xy, xz, yz).
    c_forces : (K, 3F) ndarray
        The cells' total point forces W_k f_k.
    near2 : (K,) ndarray
        (near × cell diameter)²: a cell whose centroid is nearer than its square root is summed point by point.
    near : float
    eps : float
    """

    quadrature: np.ndarray
    q_forces: np.ndarray
    starts: np.ndarray
    centroids: np.ndarray
    moments: np.ndarray
    c_forces: np.ndarray
    near2: np.ndarray
    near: float
    eps: float

    @classmethod
    def from_solutions(cls, solutions: list[Solution] | tuple[Solution, ...], near: float) -> "CellSum":
        """The cell sum of solutions on one surface (same quadrature, weights, nearest and ε).

        Parameters
        ----------
        solutions : sequence of Solution
            One or more fields solved on the same NEAREST surface.
        near : float
            Near-field radius in cell diameters (> 0): a cell is summed point by point at targets within
            ``near`` × its diameter of its centroid.

        Raises
        ------
        ValueError
            For an empty sequence, solutions on different surfaces, or a ``near`` that is not positive.
        """
        sols = list(solutions)
        if not sols:
            raise ValueError("solutions: got an empty sequence; allowed: one or more Solution objects")
        if not (isinstance(near, (int, float)) and np.isfinite(near) and near > 0):
            raise ValueError(f"near: got {near!r}; allowed: a positive finite number of cell diameters")
        s0 = sols[0]
        for s in sols[1:]:
            same = s.eps == s0.eps and all(
                a is b or (a.shape == b.shape and np.array_equal(a, b))
                for a, b in ((s.quadrature, s0.quadrature), (s.nearest, s0.nearest), (s.weights, s0.weights)))
            if not same:
                raise ValueError("solutions: got fields on different surfaces; allowed: solutions that share "
                                 "quadrature, weights, nearest and eps")
        order = np.argsort(s0.nearest, kind="stable")
        n_cells = len(s0.force_points)
        counts = np.bincount(s0.nearest, minlength=n_cells)
        starts = np.zeros(n_cells + 1, dtype=np.int64)
        np.cumsum(counts, out=starts[1:])
        quad = np.ascontiguousarray(s0.quadrature[order])
        w = s0.weights[order]
        cell = s0.nearest[order]
        W = np.bincount(cell, weights=w, minlength=n_cells)
        centroids = np.zeros((n_cells, 3))
        for d in range(3):
            centroids[:, d] = np.bincount(cell, weights=w * quad[:, d], minlength=n_cells)
        used = W > 0
        centroids[used] /= W[used, None]
        delta = quad - centroids[cell]
        moments = np.zeros((n_cells, 6))
        for c, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
            moments[:, c] = np.bincount(cell, weights=w * delta[:, a] * delta[:, b], minlength=n_cells)
        moments[used] /= W[used, None]
        reach = np.zeros(n_cells)
        np.maximum.at(reach, cell, np.sqrt((delta ** 2).sum(axis=1)))
        near2 = (2.0 * near * reach) ** 2
        q_forces = np.ascontiguousarray(np.concatenate([w[:, None] * s.forces[cell] for s in sols], axis=1))
        c_forces = np.ascontiguousarray(np.concatenate([W[:, None] * s.forces for s in sols], axis=1))
        return cls(quad, q_forces, starts, centroids, moments, c_forces, near2, float(near), float(s0.eps))

    @property
    def n_fields(self) -> int:
        return self.q_forces.shape[1] // 3

    def velocity(self, targets) -> np.ndarray:
        """(M, 3F) the F fields' velocities at targets (components of field f in columns 3f … 3f + 2).

        Parameters
        ----------
        targets : (M, 3) array_like
            Points, in the unit of the force points.
        """
        t = validate.points("targets", targets, allow_empty=True)
        return kernels.velocity_sum_cells(t, self.quadrature, self.q_forces, self.starts, self.centroids,
                                          self.moments, self.c_forces, self.near2, self.eps)
