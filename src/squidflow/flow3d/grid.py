"""A precomputed 3D grid of both basis fields with compiled tricubic interpolation (docs/3d.md "Bacteria in 3D").

Both basis fields v_c and v_b are evaluated once by the direct NEAREST sum
(:meth:`CavityFlow3D.basis_velocity`) at every node of a regular grid over the
outline's bounding box (plus ``margin``) × [0, h], and interpolated by the
tensor product of cubic Lagrange polynomials on the 4 × 4 × 4 nodes around a
point (error O(Δ⁴) for a smooth field).  Every node takes the direct sum, also
those inside a cylinder or outside the outline: the regularised field is smooth
across the surfaces, so the stencils next to a surface see no jump; ``inside``
flags the fluid's nodes.

:func:`velocity_at` is the compiled kernel the 3D integrator inlines;
:func:`grid_gate` measures the interpolation against the direct sum.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numba as nb
import numpy as np
import shapely

from ..cache import ArrayCache
from .basis import CavityFlow3D
from .surface import fluid_region

__all__ = ["Grid3D", "build_grid3d", "grid_gate", "grid_shape", "interpolate_reference", "surface_distance", "velocity_at"]


@dataclass(frozen=True)
class Grid3D:
    """Both basis fields on the nodes x0 + i Δx, y0 + j Δy, k Δz (k = 0 … nz − 1, Δz = h / (nz − 1)).

    Attributes
    ----------
    origin : (3,) ndarray
        (x0, y0, 0), µm.
    step : (3,) ndarray
        (Δx, Δy, Δz), µm.
    values : (nz, ny, nx, 6) ndarray
        v_c (components 0–2) and v_b (3–5) at the nodes, µm/s per µm/s.
    inside : (ny, nx) ndarray of bool
        The nodes in the fluid region (inside the outline, outside the cylinders' discs: the fluid at
        z = 0; above a capped cylinder's tip the fluid also covers its disc, :func:`surface_distance`).
    key : str
        The cache key (the flow's key and the grid's parameters).
    build_s : float
        Seconds spent on the direct sums (0 on a cache hit).
    cache_status : str
    """

    origin: np.ndarray
    step: np.ndarray
    values: np.ndarray
    inside: np.ndarray
    key: str
    build_s: float = 0.0
    cache_status: str = "disabled"

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nz, ny, nx)."""
        return self.values.shape[:3]

    def basis_velocity(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Both interpolated fields at points (compiled; :func:`interpolate_reference` is its NumPy twin).

        Parameters
        ----------
        points : (M, 3) array_like
            µm.

        Returns
        -------
        v_c, v_b : (M, 3) ndarray
            µm/s per µm/s of U_C and of U_B; NaN outside the grid's (x, y) box.
        """
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        out = np.empty((len(pts), 6))
        _interpolate_many(pts, self.origin, self.step, self.values, out)
        return out[:, :3], out[:, 3:]


def _axis(lo: float, hi: float, spacing: float) -> tuple[float, int]:
    n = int(np.ceil((hi - lo) / spacing - 1e-9)) + 1
    return lo, n


def grid_shape(flow: CavityFlow3D, spacing: float, nz: int, margin: float) -> tuple[int, int, int]:
    """(nz, ny, nx) of the grid :func:`build_grid3d` builds with these arguments (to tell its cost first)."""
    loop = flow.surface.geometry.outline()
    lo, hi = loop.min(axis=0) - margin, loop.max(axis=0) + margin
    return int(nz), _axis(lo[1], hi[1], spacing)[1], _axis(lo[0], hi[0], spacing)[1]


def grid_key(flow: CavityFlow3D, spacing: float, nz: int, margin: float, near: float | None = None) -> str:
    """The cache key of a grid: the flow's key, the grid's spacing, levels and margin, and how its nodes
    were summed (``near``: the cell sum's radius in cell diameters; None: the direct sum)."""
    tail = "" if near is None else f"|cells{near!r}"
    return hashlib.sha256(f"{flow.key}|grid3d|{spacing!r}|{int(nz)}|{margin!r}{tail}".encode()).hexdigest()


def build_grid3d(flow: CavityFlow3D, spacing: float, nz: int, margin: float, *, near: float | None = None,
                 cache: bool = True, cache_dir: str | Path | None = None) -> Grid3D:
    """Both basis fields on the grid by the direct or the cell sum, cached on disk with the flow's key.

    Parameters
    ----------
    flow : CavityFlow3D
    spacing : float
        In-plane node spacing Δx = Δy, µm.
    nz : int
        Levels over [0, h], plates included (≥ 4).
    margin : float
        Extent of the grid beyond the outline's bounding box, µm.
    near : float, optional
        The nodes by the cell sum (:class:`squidflow.mrs3d.cells.CellSum`), force cells within
        ``near`` of their diameters of a node summed point by point; None: the direct sum.
    cache : bool
        Use the on-disk cache (:class:`squidflow.cache.ArrayCache`, kind ``"grid3d"``).
    cache_dir : str or Path, optional
        Cache root.

    Returns
    -------
    Grid3D
    """
    if not spacing > 0:
        raise ValueError(f"spacing: got {spacing!r}; allowed: a positive length in µm")
    if int(nz) < 4:
        raise ValueError(f"nz: got {nz!r}; allowed: at least 4 levels (the cubic stencil)")
    if not margin >= 0:
        raise ValueError(f"margin: got {margin!r}; allowed: a length ≥ 0 in µm")
    loop = flow.surface.geometry.outline()
    lo, hi = loop.min(axis=0) - margin, loop.max(axis=0) + margin
    x0, nx = _axis(lo[0], hi[0], spacing)
    y0, ny = _axis(lo[1], hi[1], spacing)
    nz = int(nz)
    x = x0 + spacing * np.arange(nx)
    y = y0 + spacing * np.arange(ny)
    z = np.linspace(0.0, flow.depth, nz)
    origin = np.array([x0, y0, 0.0])
    step = np.array([spacing, spacing, flow.depth / (nz - 1)])
    X, Y = np.meshgrid(x, y)
    inside = shapely.contains_xy(fluid_region(flow.surface.geometry), X, Y)
    key = grid_key(flow, spacing, nz, margin, near)
    store = ArrayCache("grid3d", key, cache_dir) if cache else None
    arrays = store.load("values") if store is not None else None
    status = store.last_status if store is not None else "disabled"
    if arrays is not None and arrays["values"].shape != (nz, ny, nx, 6):
        arrays, status = None, "stale (values: shape differs)"
    build_s = 0.0
    if arrays is None:
        t0 = time.perf_counter()
        pts = np.concatenate([np.c_[X.ravel(), Y.ravel(), np.full(X.size, zk)] for zk in z])
        v_c, v_b = flow.basis_velocity(pts, near=near)
        values = np.concatenate([v_c, v_b], axis=1).reshape(nz, ny, nx, 6)
        build_s = time.perf_counter() - t0
        arrays = {"values": values}
        if store is not None:
            store.store("values", arrays)
    return Grid3D(origin, step, np.ascontiguousarray(arrays["values"]), inside, key, build_s, status)


# ----------------------------------------------------------------------------- the compiled kernel
@nb.njit(inline="always", cache=True)
def _weights(f, n):
    """The stencil's first node i (0 ≤ i ≤ n − 4) and the cubic Lagrange weights of the four nodes
    i … i + 3 at the fractional index f (extrapolating beyond the end cells): (i, w0, w1, w2, w3)."""
    i = int(math.floor(f)) - 1
    if i < 0:
        i = 0
    if i > n - 4:
        i = n - 4
    t = f - (i + 1)  # in [0, 1) away from the ends
    return (i, -t * (t - 1.0) * (t - 2.0) / 6.0, (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
            -(t + 1.0) * t * (t - 2.0) / 2.0, (t + 1.0) * t * (t - 1.0) / 6.0)


@nb.njit(cache=True)
def velocity_at(x, y, z, U_C, wb, origin, step, values):
    """u = U_C v_c + wb v_b at (x, y, z) by tricubic interpolation, and whether (x, y) is in the grid's box.

    Outside the box in (x, y) the velocity is 0 (the integrator stops a bacterium before it gets there;
    docs/3d.md).  Returns (u_x, u_y, u_z, in_box)."""
    nz = values.shape[0]
    ny = values.shape[1]
    nx = values.shape[2]
    fx = (x - origin[0]) / step[0]
    fy = (y - origin[1]) / step[1]
    if not (fx >= 0.0 and fx <= nx - 1 and fy >= 0.0 and fy <= ny - 1):
        return 0.0, 0.0, 0.0, False
    fz = (z - origin[2]) / step[2]
    i, ax0, ax1, ax2, ax3 = _weights(fx, nx)
    j, ay0, ay1, ay2, ay3 = _weights(fy, ny)
    k, az0, az1, az2, az3 = _weights(fz, nz)
    wx = (ax0, ax1, ax2, ax3)
    wy = (ay0, ay1, ay2, ay3)
    wz = (az0, az1, az2, az3)
    cx = 0.0
    cy = 0.0
    cz = 0.0
    bx = 0.0
    by = 0.0
    bz = 0.0
    for c in range(4):
        for b in range(4):
            wzy = wz[c] * wy[b]
            for a in range(4):
                w = wzy * wx[a]
                v = values[k + c, j + b, i + a]
                cx += w * v[0]
                cy += w * v[1]
                cz += w * v[2]
                bx += w * v[3]
                by += w * v[4]
                bz += w * v[5]
    return U_C * cx + wb * bx, U_C * cy + wb * by, U_C * cz + wb * bz, True


@nb.njit(cache=True)
def _interpolate_many(pts, origin, step, values, out):
    for m in range(pts.shape[0]):
        a = velocity_at(pts[m, 0], pts[m, 1], pts[m, 2], 1.0, 0.0, origin, step, values)
        b = velocity_at(pts[m, 0], pts[m, 1], pts[m, 2], 0.0, 1.0, origin, step, values)
        if a[3]:
            out[m, 0], out[m, 1], out[m, 2] = a[0], a[1], a[2]
            out[m, 3], out[m, 4], out[m, 5] = b[0], b[1], b[2]
        else:
            out[m, :] = np.nan


def interpolate_reference(grid: Grid3D, points) -> np.ndarray:
    """The readable NumPy twin of :func:`velocity_at`: the six components (v_c, v_b) at points (M, 3), µm.

    The same tensor product of cubic Lagrange polynomials on the 4 × 4 × 4 nodes about each point
    (stencils clamped to the grid, extrapolating beyond its end cells); NaN outside the (x, y) box.

    Returns
    -------
    (M, 6) ndarray
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    nz, ny, nx = grid.shape
    f = (pts - grid.origin) / grid.step
    n = np.array([nx, ny, nz])
    first = np.clip(np.floor(f).astype(int) - 1, 0, n - 4)  # (M, 3)
    t = f - (first + 1)
    nodes = np.arange(-1, 3)  # Lagrange nodes relative to the cell's lower node
    w = np.ones((len(pts), 3, 4))
    for a in range(4):
        for b in range(4):
            if b != a:
                w[:, :, a] *= (t - nodes[b]) / (nodes[a] - nodes[b])
    out = np.zeros((len(pts), 6))
    for c in range(4):
        for b in range(4):
            for a in range(4):
                v = grid.values[first[:, 2] + c, first[:, 1] + b, first[:, 0] + a]
                out += (w[:, 2, c] * w[:, 1, b] * w[:, 0, a])[:, None] * v
    outside = (f[:, 0] < 0) | (f[:, 0] > nx - 1) | (f[:, 1] < 0) | (f[:, 1] > ny - 1)
    out[outside] = np.nan
    return out


# ----------------------------------------------------------------------------- the accuracy gate
def surface_distance(flow: CavityFlow3D, points) -> np.ndarray:
    """(M,) distance from points (M, 3) to the nearest surface: the plates, the side walls, the inlet and
    the cylinders (R_eff), µm; points outside the fluid get 0.

    A capped cylinder (``discretisation3d.cylinder_height`` L) is the solid d ≤ R_eff, 0 ≤ z ≤ L: the
    distance to it is √(max(d − R_eff, 0)² + max(z − L, 0)²), and the points above its cap are fluid.

    Parameters
    ----------
    flow : CavityFlow3D
    points : (M, 3) array_like
        µm.

    Returns
    -------
    (M,) ndarray
        µm.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    cs = flow.surface
    if cs.cylinder_height is None:
        region = fluid_region(cs.geometry)
        inside = shapely.contains_xy(region, pts[:, 0], pts[:, 1])
        d_plane = shapely.distance(region.boundary, shapely.points(pts[:, :2]))
        d = np.minimum(d_plane, np.minimum(pts[:, 2], flow.depth - pts[:, 2]))
        return np.where(inside, d, 0.0)
    whole = fluid_region(cs.geometry, holes=False)
    inside = shapely.contains_xy(whole, pts[:, 0], pts[:, 1])
    d = shapely.distance(whole.boundary, shapely.points(pts[:, :2]))
    d = np.minimum(d, np.minimum(pts[:, 2], flow.depth - pts[:, 2]))
    L = cs.cylinder_height
    for ob in cs.geometry.circles:
        dr = np.hypot(pts[:, 0] - ob.centre[0], pts[:, 1] - ob.centre[1]) - ob.ring_radius
        dz = pts[:, 2] - L
        inside &= ~((dr < 0.0) & (dz < 0.0))
        d = np.minimum(d, np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0)))
    return np.where(inside, d, 0.0)


def grid_gate(flow: CavityFlow3D, grid: Grid3D, *, n_points: int = 2000, distance: float, seed: int = 0,
              threshold: float) -> dict:
    """The grid's error against the direct sum at random fluid points at least ``distance`` from every surface.

    The error of each field at a point is |v_grid − v_direct| / max |v_direct| over the points (the field's
    scale; a relative error point by point is undefined where the field vanishes).

    Parameters
    ----------
    flow : CavityFlow3D
    grid : Grid3D
    n_points : int
        Random points (uniform in the fluid, rejection-sampled).
    distance : float
        Least distance to a surface (plates, walls, inlet, cylinders), µm.
    seed : int
    threshold : float
        Pass when the maximum error of both fields is at most this.

    Returns
    -------
    dict
        ``max``, ``p99`` per field (``v_c``, ``v_b``), ``n_points``, ``distance_um``, ``threshold``, ``passed``.
    """
    rng = np.random.default_rng(seed)
    loop = flow.surface.geometry.outline()
    lo, hi = loop.min(axis=0), loop.max(axis=0)
    kept = []
    n_kept = 0
    while n_kept < n_points:
        cand = rng.uniform([lo[0], lo[1], 0.0], [hi[0], hi[1], flow.depth], (4 * n_points, 3))
        cand = cand[surface_distance(flow, cand) >= distance]
        kept.append(cand)
        n_kept += len(cand)
    pts = np.concatenate(kept)[:n_points]
    d_c, d_b = flow.basis_velocity(pts)
    g_c, g_b = grid.basis_velocity(pts)
    out = {"n_points": int(n_points), "distance_um": float(distance), "threshold": float(threshold)}
    ok = True
    for name, d, g in (("v_c", d_c, g_c), ("v_b", d_b, g_b)):
        err = np.linalg.norm(g - d, axis=1) / np.linalg.norm(d, axis=1).max()
        out[name] = {"max": float(err.max()), "p99": float(np.quantile(err, 0.99))}
        ok &= bool(err.max() <= threshold)
    out["passed"] = ok
    return out
