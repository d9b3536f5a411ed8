"""A general Method of Regularised Stokeslets in 3-D with the nearest-neighbour discretisation (MODEL.md §15).

Usable without the squid model.  All arrays are float64 with points as rows,
shape (n, 3); the viscosity is μ = 1, so forces are not physical forces.  The
kernel is the regularised Stokeslet of Cortez, Fauci & Medovikov (2005, Phys.
Fluids 17:031504), blob φ_ε = 15ε⁴ / (8π (r² + ε²)^{7/2}); the discretisation
is Smith's (2018, J. Comput. Phys. 358:88) nearest-neighbour method, NEAREST
(:mod:`squidflow.mrs3d.nearest`): tractions on coarse force points, the kernel
summed over finer quadrature points that take the traction of their nearest
force point.

The functions:

- ``velocity(targets, sources, forces, eps)`` → (M, 3)
- ``pressure(targets, sources, forces, eps)`` → (M,)
- ``solve(force_points, boundary_velocity, eps, *, quadrature=None, weights=None, nearest=None)``
  → :class:`Solution`
- ``factorise(force_points, eps, *, quadrature=None, weights=None, nearest=None)`` → :class:`Factorisation`

Without ``quadrature`` each force point is its own quadrature point of weight 1
(the classical MRS with point forces).  :mod:`squidflow.mrs3d.surfaces` makes
point sets of spheres, plane patches and ducts, and :mod:`squidflow.mrs3d.exact`
holds the exact solutions the tests compare with.

Examples
--------
A translating unit sphere (velocity 1 along x), 216 force points and 3,456
quadrature points; its drag is within 1 % of 6π:

>>> import numpy as np, squidflow.mrs3d as mrs3d
>>> s = mrs3d.surfaces.sphere(6, 24)
>>> sol = mrs3d.solve(s.force_points, np.tile([1.0, 0.0, 0.0], (len(s.force_points), 1)), eps=0.01,
...                   quadrature=s.quadrature, weights=s.weights, nearest=s.nearest)
>>> drag = sol.total_force()[0]
>>> u = sol.velocity([[0.0, 0.0, 3.0]])
"""

from __future__ import annotations

from . import cells, exact, nearest, surfaces, validate
from .sums import pressure, velocity
from .system import Factorisation, Solution

__all__ = ["Factorisation", "Solution", "cells", "exact", "factorise", "nearest", "pressure", "solve", "surfaces",
           "velocity"]


def factorise(force_points, eps, *, quadrature=None, weights=None, nearest=None) -> Factorisation:
    """LU-factorise the 3-D MRS system for fixed force and quadrature points (reuse it for many solves).

    Parameters
    ----------
    force_points : (N, 3) array_like
        Distinct force points, also the collocation points.
    eps : float
        Regularisation length ε > 0, in the unit of the points.
    quadrature : (Q, 3) array_like, optional
        Quadrature points (NEAREST, :mod:`squidflow.mrs3d.nearest`); omitted, each force
        point is its own quadrature point of weight 1 and the forces are point forces.
    weights : (Q,) array_like, optional
        The quadrature weights (areas, > 0); required with ``quadrature``.
    nearest : (Q,) int array_like, optional
        ν(q), the force point whose traction each quadrature point takes; by default
        the nearest one (``cKDTree``).  Every force point must be taken at least once.

    Returns
    -------
    Factorisation
        The LU factors; :meth:`Factorisation.solve` gives a :class:`Solution` per
        boundary velocity.

    Raises
    ------
    ValueError
        For points that are not finite (n, 3) arrays, coincident force points, ε ≤ 0,
        weights that are not positive, or a ``nearest`` that is out of range or leaves
        a force point without quadrature points; the message names the argument.
    """
    f = validate.points("force_points", force_points)
    validate.distinct("force_points", f)
    e = validate.eps(eps)
    q, w, nu = validate.quadrature(f, quadrature, weights, nearest)
    return Factorisation.build(f, e, q, w, nu)


def solve(force_points, boundary_velocity, eps, *, quadrature=None, weights=None, nearest=None) -> Solution:
    """Forces that reproduce ``boundary_velocity`` at the force points (MODEL.md §15).

    Parameters
    ----------
    force_points : (N, 3) array_like
        Distinct force points, also the collocation points.
    boundary_velocity : (N, 3) array_like
        Velocity wanted at each force point.
    eps : float
        Regularisation length ε > 0, in the unit of the points.
    quadrature : (Q, 3) array_like, optional
        Quadrature points (NEAREST); omitted, one point per force.
    weights : (Q,) array_like, optional
        The quadrature weights (areas, > 0); required with ``quadrature``.
    nearest : (Q,) int array_like, optional
        ν(q) for each quadrature point; by default the nearest force point.

    Returns
    -------
    Solution
        ``.forces`` (N, 3): tractions with a quadrature, point forces without (μ = 1);
        the field's ``.velocity(targets)`` and ``.pressure(targets)``; ``.total_force()``
        and ``.total_torque(centre)``.

    Raises
    ------
    ValueError
        As :func:`factorise`, and for a ``boundary_velocity`` of another length.
    """
    f = validate.points("force_points", force_points)
    u = validate.points("boundary_velocity", boundary_velocity)
    validate.same_length("boundary_velocity", u, "force_points", f)
    return factorise(f, eps, quadrature=quadrature, weights=weights, nearest=nearest).solve(u)
