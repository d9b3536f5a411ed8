"""The 3D cavity's fields on grids and its fluxes through sections (MODEL.md §15).

* :func:`fluid_mask`: which (x, y) lie in the fluid region (inside the outline,
  outside the cylinders of radius R_eff);
* :func:`sample_plane`: both basis fields on an (x, y) grid at one height
  (the mid-plane is z = h/2);
* :func:`depth_average`: their mean over 0 ≤ z ≤ h by Gauss–Legendre quadrature;
* :func:`sample_grid`: both fields on a 3D structured grid (:class:`FieldGrid3D`),
  the one the figures, the VTK file and the depth-averaged map of
  ``squidflow flow --dims 3`` are drawn from;
* :func:`section_flux`: the flux of a field through a vertical section (a
  segment in the plane × [0, h]) by Gauss–Legendre quadrature in both directions.

All by the direct NEAREST sum (:meth:`squidflow.mrs3d.Solution.velocity`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from .basis import CavityFlow3D
from .surface import fluid_region

__all__ = ["FieldGrid3D", "depth_average", "fluid_mask", "sample_grid", "sample_plane", "section_flux"]


def fluid_mask(flow: CavityFlow3D, x, y, z: float | None = None) -> np.ndarray:
    """(ny, nx) bool: the grid points (x[j], y[i]) in the fluid at height z.

    The fluid region is the outline minus the cylinders' discs; above the tips of capped
    cylinders (z > ``discretisation3d.cylinder_height``) the discs are fluid too.

    Parameters
    ----------
    flow : CavityFlow3D
    x : (nx,) array_like
        Grid axis, µm.
    y : (ny,) array_like
        Grid axis, µm.
    z : float, optional
        The height, µm; None: the region at the bottom plate (the discs solid).

    Returns
    -------
    (ny, nx) ndarray of bool
    """
    X, Y = np.meshgrid(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    cs = flow.surface
    above_tips = cs.cylinder_height is not None and z is not None and z > cs.cylinder_height
    return shapely.contains_xy(fluid_region(cs.geometry, holes=not above_tips), X, Y)


def _evaluate(flow: CavityFlow3D, points: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both fields at the points of ``inside``; NaN elsewhere."""
    v_c = np.full(points.shape, np.nan)
    v_b = np.full(points.shape, np.nan)
    if inside.any():
        c, b = flow.basis_velocity(points[inside])
        v_c[inside], v_b[inside] = c, b
    return v_c, v_b


def sample_plane(flow: CavityFlow3D, x, y, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Both basis fields on the grid (x, y) at height z (NaN outside the fluid region).

    Parameters
    ----------
    flow : CavityFlow3D
    x, y : (nx,), (ny,) array_like
        Grid axes, µm.
    z : float
        Height, µm (the mid-plane is h/2).

    Returns
    -------
    v_c, v_b : (ny, nx, 3) ndarray
        µm/s per µm/s of U_C and of U_B.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    X, Y = np.meshgrid(x, y)
    pts = np.c_[X.ravel(), Y.ravel(), np.full(X.size, float(z))]
    inside = fluid_mask(flow, x, y, z).ravel()
    v_c, v_b = _evaluate(flow, pts, inside)
    return v_c.reshape(len(y), len(x), 3), v_b.reshape(len(y), len(x), 3)


def depth_average(flow: CavityFlow3D, x, y, n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The depth averages (1/h) ∫₀ʰ v dz of both fields on the grid (x, y), by n-point Gauss–Legendre.

    Parameters
    ----------
    flow : CavityFlow3D
    x, y : (nx,), (ny,) array_like
        Grid axes, µm.
    n : int
        Gauss–Legendre points over the depth.

    Returns
    -------
    v_c, v_b : (ny, nx, 3) ndarray
        Comparable with the depth-averaged (Brinkman) model's ū (MODEL.md §14).
    """
    t, w = np.polynomial.legendre.leggauss(int(n))
    h = flow.depth
    acc_c = acc_b = 0.0
    for ti, wi in zip(t, w):
        c, b = sample_plane(flow, x, y, 0.5 * h * (1.0 + ti))
        acc_c, acc_b = acc_c + 0.5 * wi * c, acc_b + 0.5 * wi * b
    return acc_c, acc_b


@dataclass(frozen=True)
class FieldGrid3D:
    """Both basis fields on a structured grid x × y × z (NaN outside the fluid).

    Attributes
    ----------
    x : (nx,) ndarray
        The x axis, µm.
    y : (ny,) ndarray
        The y axis, µm.
    z : (nz,) ndarray
        The levels, µm, from 0 to h (plates included).
    v_c : (nz, ny, nx, 3) ndarray
        The cilia field, µm/s per µm/s of U_C.
    v_b : (nz, ny, nx, 3) ndarray
        The breathing field, µm/s per µm/s of U_B.
    inside : (ny, nx) ndarray of bool
        The fluid region's mask at the bottom plate (above capped tips the discs are fluid too:
        ``v_c`` is NaN exactly where a level's point is solid).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    v_c: np.ndarray
    v_b: np.ndarray
    inside: np.ndarray

    def velocity(self, a: float, U_B: float, U_C: float) -> np.ndarray:
        """The flow u = U_C v_c + U_B a v_b on the grid.

        Parameters
        ----------
        a : float
            The breathing amplitude a(t) (1 at exhale).
        U_B : float
            µm/s.
        U_C : float
            µm/s.

        Returns
        -------
        (nz, ny, nx, 3) ndarray
            µm/s.
        """
        return U_C * self.v_c + U_B * a * self.v_b

    def level(self, z: float) -> int:
        """The index of the level nearest to a height.

        Parameters
        ----------
        z : float
            The height, µm.

        Returns
        -------
        int
        """
        return int(np.argmin(np.abs(self.z - z)))

    def depth_mean(self, a: float, U_B: float, U_C: float) -> np.ndarray:
        """The depth average of u by the trapezoid rule over the levels (the plates' 0 included).

        Parameters
        ----------
        a : float
            The breathing amplitude a(t).
        U_B : float
            µm/s.
        U_C : float
            µm/s.

        Returns
        -------
        (ny, nx, 3) ndarray
            µm/s.
        """
        return np.trapezoid(self.velocity(a, U_B, U_C), self.z, axis=0) / (self.z[-1] - self.z[0])


def sample_grid(flow: CavityFlow3D, spacing: float, nz: int, *, margin: float = 0.0) -> FieldGrid3D:
    """Both fields on a grid of in-plane spacing ``spacing`` over the outline's box and nz levels over [0, h].

    Parameters
    ----------
    flow : CavityFlow3D
    spacing : float
        In-plane grid spacing, µm.
    nz : int
        Levels, 0 and h included.
    margin : float
        Extent beyond the outline's bounding box, µm.

    Returns
    -------
    FieldGrid3D
    """
    loop = flow.surface.geometry.outline()
    lo, hi = loop.min(axis=0) - margin, loop.max(axis=0) + margin
    nx = int(np.floor((hi[0] - lo[0]) / spacing)) + 1
    ny = int(np.floor((hi[1] - lo[1]) / spacing)) + 1
    cx, cy = 0.5 * (lo + hi)  # centred on the box: a mirror-symmetric outline gives a symmetric grid
    x = cx + spacing * (np.arange(nx) - 0.5 * (nx - 1))
    y = cy + spacing * (np.arange(ny) - 0.5 * (ny - 1))
    z = np.linspace(0.0, flow.depth, int(nz))
    inside = fluid_mask(flow, x, y)
    X, Y = np.meshgrid(x, y)
    pts = np.concatenate([np.c_[X.ravel(), Y.ravel(), np.full(X.size, zk)] for zk in z])
    fluid = np.concatenate([fluid_mask(flow, x, y, zk).ravel() for zk in z])  # above capped tips the discs too
    v_c, v_b = _evaluate(flow, pts, fluid)
    shape = (len(z), len(y), len(x), 3)
    return FieldGrid3D(x, y, z, v_c.reshape(shape), v_b.reshape(shape), inside)


def section_flux(velocity, a, b, depth: float, *, n_along: int = 64, n_depth: int = 16) -> float:
    """The flux ∫∫ u · n dA through the vertical section from (a, 0) to (b, 0) × [0, h].

    n is the unit normal to the left of a → b (the direction the 2D inlets use for
    their inflow), so the flux is positive when the fluid crosses to the left.

    Parameters
    ----------
    velocity : callable
        (M, 3) points → (M, 3) velocities (e.g. ``flow.inlet.velocity``).
    a, b : (2,) array_like
        The section's ends in the plane, µm.
    depth : float
        h, µm.
    n_along, n_depth : int
        Gauss–Legendre points along the section and over the depth.

    Returns
    -------
    float
        µm³/s per unit of the field's strength.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.hypot(*(b - a)))
    t = (b - a) / length
    normal = np.array([-t[1], t[0], 0.0])
    ts, ws = np.polynomial.legendre.leggauss(n_along)
    tz, wz = np.polynomial.legendre.leggauss(n_depth)
    S, Z = np.meshgrid(0.5 * (ts + 1.0), 0.5 * depth * (tz + 1.0), indexing="ij")
    W = np.outer(ws, wz) * 0.25 * length * depth
    xy = a + S.ravel()[:, None] * (b - a)
    u = velocity(np.c_[xy, Z.ravel()])
    return float((W.ravel() * (u @ normal)).sum())
