"""The surfaces of the 3D cavity: the 2D outline extruded between two plates (MODEL.md §15).

A 2D geometry (:class:`squidflow.geometry.Geometry`) and a depth h give, all in
µm, with the force-point spacing h_f and k quadrature cells per force cell edge
(NEAREST, :mod:`squidflow.mrs3d.nearest`):

* **side walls**: every straight segment of every wall chain (arcs as their
  chords, :meth:`Geometry.wall_polylines`) extruded over 0 ≤ z ≤ h, a rectangle
  of round(L/h_f) × round(h/h_f) force cells (at least one each way);
* **inlets**: each inlet segment × [0, h], a rectangle as the walls;
* **cylinders**: each circular obstacle's ring radius R_eff (the 2D
  discretisation radius) over [0, h], an even number 2·round(πR_eff/h_f) of cells
  round (so that a mirror-symmetric outline gives mirror-symmetric points) and
  round(h/h_f) along;
* **capped cylinders** (``cylinder_height`` L < h; the appendages' free tips): the
  side over [0, L] only (round(L/h_f) cells along) and a flat **cap**, the disc of
  radius R_eff at z = L (:func:`squidflow.mrs3d.surfaces.disc`, kind ``"cap"``);
  the top plate then spans the whole outline (no hole above the appendage);
* **plates** z = 0 and z = h: the fluid region (the outline's polygon minus the
  discs of radius R_eff; the top plate over capped cylinders: the outline's
  whole polygon, graded from its edge and from the circles above the tips as
  if they were edges), covered by a quadtree of square cells of sizes
  h_f · 2^j up to h_f · ``plate_max_factor``; a cell of size s is split while
  s > h_f + ``plate_grading`` · d, d the distance from the cell to the region's
  edge (walls, inlets, openings, discs), so the cells are h_f at every edge and
  grow with the distance from it.  Each leaf cell is cut into quadrature cells
  of size h_f/k (the same on every leaf: ε is set against it); those whose
  centre lies in the region are kept, with their areas as weights; the leaf's
  force point is the mean of its kept quadrature points, and its quadrature
  points take its traction (the leaf is the force point's cell: no ties between
  equidistant force points, so a mirror-symmetric outline stays symmetric).  A
  leaf cut by the edge that keeps less than :data:`MIN_CUT_FRACTION` of its area
  gets no force point: its quadrature points take the traction of their nearest
  force point of the same plate.  The quadtree's root cells are centred on the
  outline's bounding box in x (so a mirror-symmetric outline gives
  mirror-symmetric plates) and start at its lower edge in y;
* **openings**: no surface (the fluid leaves there, as in 2D).

Every part is a separate NEAREST part (:func:`squidflow.mrs3d.surfaces.join`):
a quadrature point takes the traction of a force point of its own part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import cKDTree

from ..geometry import Geometry
from ..mrs3d import surfaces
from ..mrs3d.surfaces import Surface

__all__ = ["CavitySurface", "MIN_CUT_FRACTION", "MIN_CYLINDER_HEIGHT", "Part", "cavity_surface", "fluid_region"]

#: A plate leaf cut by the region's edge keeps its own force point only if at least this share
#: of its area is fluid (smaller fragments would put force points almost on top of the walls').
MIN_CUT_FRACTION = 0.3

#: The least height of a capped cylinder, in force spacings h_f (two cells along its side).
MIN_CYLINDER_HEIGHT = 2.0


@dataclass(frozen=True)
class Part:
    """One named piece of the 3D cavity's surface.

    Attributes
    ----------
    name : str
        ``wall <wall>/<k>`` (the k-th segment of a wall chain), ``inlet <name>``,
        ``cylinder <obstacle>``, ``cap <obstacle>`` (a capped cylinder's tip), ``plate bottom`` or ``plate top``.
    kind : str
        ``"wall"``, ``"inlet"``, ``"cylinder"``, ``"cap"`` or ``"plate"``.
    force : slice
        Its force points in :attr:`CavitySurface.surface`.
    source : str
        The 2D part it comes from (wall, inlet or obstacle name; ``""`` for a plate).
    """

    name: str
    kind: str
    force: slice
    source: str


@dataclass(frozen=True)
class CavitySurface:
    """The discretised surface of the 3D cavity.

    Attributes
    ----------
    surface : Surface
        Force points (N, 3), quadrature points (Q, 3), weights (areas, µm²), nearest
        neighbours and part numbers (:mod:`squidflow.mrs3d.surfaces`).
    parts : tuple of Part
        The named pieces, in force-point order.
    geometry : Geometry
        The 2D geometry extruded.
    depth : float
        h, µm.
    spacing : float
        h_f, µm.
    quadrature_ratio : int
        k.
    eps : float
        The regularisation length ε, µm.
    cylinder_height : float or None
        L, µm: the cylinders rise from z = 0 to a capped tip at z = L < h; None: they span the depth.
    """

    surface: Surface
    parts: tuple[Part, ...]
    geometry: Geometry
    depth: float
    spacing: float
    quadrature_ratio: int
    eps: float
    cylinder_height: float | None = None

    @property
    def cylinder_top(self) -> float:
        """The height of the cylinders' top end: L when capped, h when they span the depth, µm."""
        return self.depth if self.cylinder_height is None else self.cylinder_height

    @property
    def n_force(self) -> int:
        """N, the number of force points (3N unknowns)."""
        return len(self.surface.force_points)

    @property
    def n_quadrature(self) -> int:
        """Q, the number of quadrature points."""
        return len(self.surface.quadrature)

    def kind_mask(self, kind: str) -> np.ndarray:
        """The force points of the parts of one kind.

        Parameters
        ----------
        kind : str
            ``wall``, ``inlet``, ``cylinder``, ``cap`` or ``plate``.

        Returns
        -------
        (N,) ndarray of bool
        """
        m = np.zeros(self.n_force, dtype=bool)
        for p in self.parts:
            if p.kind == kind:
                m[p.force] = True
        return m

    def counts(self) -> dict[str, dict[str, int]]:
        """Force and quadrature points per kind of part.

        Returns
        -------
        dict
            ``{kind: {"force": n, "quadrature": q, "area_um2": a}}`` (``cap`` only with capped cylinders).
        """
        out: dict[str, dict] = {}
        q_owner = self.surface.nearest
        kinds = ("wall", "inlet", "cylinder", "plate") + (("cap",) if self.cylinder_height is not None else ())
        for kind in kinds:
            m = self.kind_mask(kind)
            qm = m[q_owner]
            out[kind] = {"force": int(m.sum()), "quadrature": int(qm.sum()),
                         "area_um2": float(self.surface.weights[qm].sum())}
        return out


def fluid_region(geom: Geometry, *, holes: bool = True) -> shapely.Polygon:
    """The fluid region of a 2D geometry: its outline's polygon minus every circle's disc of radius R_eff.

    Parameters
    ----------
    geom : Geometry
        The 2D geometry (circle obstacles only).
    holes : bool
        Cut the discs out (default); False: the outline's whole polygon (the top plate above capped cylinders).

    Returns
    -------
    shapely.Polygon
        µm.
    """
    region = shapely.Polygon(geom.outline())
    if not holes:
        return region
    for ob in geom.circles:
        region = region.difference(shapely.Point(*ob.centre).buffer(ob.ring_radius, quad_segs=256))
    return region


def _cells(length: float, spacing: float) -> int:
    return max(1, int(round(length / spacing)))


def _plate_cells(geom: Geometry, region, spacing: float, grading: float, max_factor: int, edge=None):
    """Leaf cells (centre x, centre y, size) of the plates' quadtree, graded from ``edge`` (default: the
    region's boundary)."""
    levels = max(0, int(math.floor(math.log2(max_factor))))
    s0 = spacing * 2 ** levels
    x0, y0, x1, y1 = region.bounds
    nx, ny = int(math.ceil((x1 - x0) / s0)), int(math.ceil((y1 - y0) / s0))
    cx = 0.5 * (x0 + x1)
    gx = cx + s0 * (np.arange(nx) - 0.5 * (nx - 1))
    gy = y0 + s0 * (np.arange(ny) + 0.5)  # rows start at the box's lower edge (the squid's inlet)
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    cells = np.c_[X.ravel(), Y.ravel()]
    size = s0
    edge = region.boundary if edge is None else edge
    leaves = []
    while len(cells):
        d = shapely.distance(edge, shapely.points(cells))
        half_diag = size * math.sqrt(0.5)
        inside = shapely.contains_xy(region, cells[:, 0], cells[:, 1])
        keep = inside | (d <= half_diag)  # the cell overlaps the region
        cells, d = cells[keep], d[keep]
        d_cell = np.maximum(d - half_diag, 0.0)
        split = (size > spacing * (1.0 + 1e-9)) & (size > spacing + grading * d_cell)
        leaves.append(np.c_[cells[~split], np.full((~split).sum(), size)])
        c = cells[split]
        q = 0.25 * size
        cells = np.concatenate([c + [-q, -q], c + [q, -q], c + [-q, q], c + [q, q]])
        size *= 0.5
    return np.concatenate(leaves)


def _plate(region, leaves: np.ndarray, spacing: float, k: int, z: float) -> Surface:
    """One plate at height z from the quadtree's leaves (module docstring).

    Every leaf is cut into quadrature cells of the same size h_f/k (a leaf of size
    2^j h_f into (2^j k)² of them): the quadrature spacing, and so its error against ε,
    is the same on every cell.
    """
    qxy, qw, owner = [], [], []
    for size in np.unique(leaves[:, 2]):
        idx = np.flatnonzero(leaves[:, 2] == size)
        m = int(round(k * size / spacing))
        t = (np.arange(m) + 0.5) / m - 0.5
        ox, oy = np.meshgrid(t, t, indexing="ij")
        off = np.c_[ox.ravel(), oy.ravel()] * size
        qxy.append((leaves[idx, None, :2] + off[None]).reshape(-1, 2))
        qw.append(np.full(len(idx) * m * m, (size / m) ** 2))
        owner.append(np.repeat(idx, m * m))
    qxy, qw, owner = np.concatenate(qxy), np.concatenate(qw), np.concatenate(owner)
    keep = shapely.contains_xy(region, qxy[:, 0], qxy[:, 1])
    qxy, qw, owner = qxy[keep], qw[keep], owner[keep]
    area = np.bincount(owner, weights=qw, minlength=len(leaves))
    own = area >= MIN_CUT_FRACTION * leaves[:, 2] ** 2
    sums = np.zeros((len(leaves), 2))
    np.add.at(sums, owner, qxy * qw[:, None])
    fxy = sums[own] / area[own, None]
    number = np.cumsum(own) - 1  # leaf -> its force point's index (for the leaves that own one)
    nearest = np.where(own[owner], number[owner], -1)
    orphans = nearest < 0
    if orphans.any():  # quadrature of the small cut fragments: the nearest force point
        nearest[orphans] = cKDTree(fxy).query(qxy[orphans])[1]
    f = np.c_[fxy, np.full(len(fxy), z)]
    q = np.c_[qxy, np.full(len(qxy), z)]
    return Surface(np.ascontiguousarray(f), np.ascontiguousarray(q), qw, nearest.astype(np.intp),
                   np.zeros(len(f), dtype=np.intp))


def cavity_surface(geom: Geometry, depth: float, spacing: float, quadrature_ratio: int, *,
                   eps_over_quadrature: float = 1.0, plate_grading: float = 0.0,
                   plate_max_factor: int = 1, cylinder_height: float = 0.0) -> CavitySurface:
    """The discretised surface of a 2D geometry extruded to depth h between two plates (module docstring).

    Parameters
    ----------
    geom : Geometry
        The 2D geometry (its walls, inlets, openings and circle obstacles).
    depth : float
        h, µm (finite, > 0).
    spacing : float
        h_f, the force-point spacing, µm.
    quadrature_ratio : int
        k: quadrature cells per force cell edge (spacing h_f/k, k² per force point).
    eps_over_quadrature : float
        ε = eps_over_quadrature · h_f / k.
    plate_grading : float
        The plates' cells grow as h_f + plate_grading · d (0: uniform).
    plate_max_factor : int
        The plates' largest cell, in units of h_f (rounded down to a power of 2).
    cylinder_height : float
        L, µm: the cylinders rise from z = 0 to a capped tip at z = L (:data:`MIN_CYLINDER_HEIGHT`
        force spacings ≤ L < h); 0 (default): they span the depth.

    Returns
    -------
    CavitySurface

    Raises
    ------
    ValueError
        For an infinite or non-positive depth, a polygon obstacle (not extruded yet), or a cylinder
        height outside [2 h_f, h) (naming ``discretisation3d.cylinder_height``).
    """
    if not (math.isfinite(depth) and depth > 0.0):
        raise ValueError(f"depth: got {depth!r}; allowed: a finite depth > 0 µm (flow.depth)")
    if geom.polygons:
        names = ", ".join(o.name for o in geom.polygons)
        raise ValueError(f"obstacles {names}: polygon obstacles are not extruded in 3D yet; allowed: circles")
    L = float(cylinder_height)
    if L != 0.0 and not (MIN_CYLINDER_HEIGHT * spacing <= L < depth):
        raise ValueError(f"discretisation3d.cylinder_height: got {cylinder_height!r} µm; allowed: 0 (the cylinders "
                         f"span the depth) or a height from {MIN_CYLINDER_HEIGHT:g} force spacings "
                         f"({MIN_CYLINDER_HEIGHT * spacing:g} µm) up to, not including, the depth h = {depth:g} µm")
    capped = L != 0.0
    k = int(quadrature_ratio)
    h = float(depth)
    nz = _cells(h, spacing)
    pieces: list[tuple[str, str, str, Surface]] = []
    for wall, chain in zip(geom.layout.walls, geom.wall_polylines()):
        for j, (a, b) in enumerate(zip(chain[:-1], chain[1:])):
            e = b - a
            pieces.append((f"wall {wall.name}/{j}", "wall", wall.name,
                           surfaces.rectangle((a[0], a[1], 0.0), (e[0], e[1], 0.0), (0.0, 0.0, h),
                                              _cells(float(np.hypot(*e)), spacing), nz, k)))
    for inlet in geom.layout.inlets:
        e = inlet.b - inlet.a
        pieces.append((f"inlet {inlet.name}", "inlet", inlet.name,
                       surfaces.rectangle((inlet.a[0], inlet.a[1], 0.0), (e[0], e[1], 0.0), (0.0, 0.0, h),
                                          _cells(inlet.length, spacing), nz, k)))
    top = L if capped else h
    for ob in geom.circles:
        n_theta = 2 * max(2, int(round(math.pi * ob.ring_radius / spacing)))
        pieces.append((f"cylinder {ob.name}", "cylinder", ob.name,
                       surfaces.cylinder(ob.centre, ob.ring_radius, 0.0, top, n_theta, _cells(top, spacing), k)))
        if capped:
            pieces.append((f"cap {ob.name}", "cap", ob.name, surfaces.disc(ob.centre, ob.ring_radius, L, spacing, k)))
    region = fluid_region(geom)
    leaves = _plate_cells(geom, region, spacing, plate_grading, plate_max_factor)
    pieces.append(("plate bottom", "plate", "", _plate(region, leaves, spacing, k, 0.0)))
    if capped:  # the top plate spans the whole outline, graded from its edge and from the circles above the tips
        whole = fluid_region(geom, holes=False)
        edge = shapely.union(whole.boundary, region.boundary)
        top_leaves = _plate_cells(geom, whole, spacing, plate_grading, plate_max_factor, edge)
        pieces.append(("plate top", "plate", "", _plate(whole, top_leaves, spacing, k, h)))
    else:
        pieces.append(("plate top", "plate", "", _plate(region, leaves, spacing, k, h)))

    surf = surfaces.join(*(p[3] for p in pieces))
    parts, start = [], 0
    for name, kind, source, s in pieces:
        n = len(s.force_points)
        parts.append(Part(name, kind, slice(start, start + n), source))
        start += n
    eps = eps_over_quadrature * spacing / k
    return CavitySurface(surf, tuple(parts), geom, h, float(spacing), k, float(eps), L if capped else None)
