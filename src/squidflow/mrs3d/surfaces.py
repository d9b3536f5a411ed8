"""Point sets of simple surfaces for the 3-D MRS: force points, quadrature points and weights.

Each helper returns a :class:`Surface`: coarse force points, finer quadrature
points with their weights (areas that sum to the surface's area) and, for each
quadrature point, its nearest force point (:mod:`squidflow.mrs3d.nearest`).
:func:`join` puts several surfaces into one system, keeping the nearest
neighbours of each apart.

- :func:`sphere`: the equiangular cube-sphere (each face of a cube cut into n × n
  cells of equal angles, projected on the sphere; the cube projection Smith 2018
  uses), the cell centres with their exact spherical areas;
- :func:`rectangle`: a flat rectangle (any orientation), a grid of cell centres;
- :func:`square_patch`: a square in a plane z = const, its force points graded
  (fine at the centre) and its quadrature with them: a finite plane wall;
- :func:`duct`: the closed wall of a rectangular box, four side walls and the two
  end caps of a duct;
- :func:`cylinder`: the side of a circular cylinder with its axis along z (no caps);
- :func:`disc`: a flat disc in a plane z = const (a cylinder's cap), in rings of polar cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .nearest import nearest_force_points

__all__ = ["Surface", "cube_sphere", "cylinder", "disc", "duct", "join", "rectangle", "sphere", "square_patch"]


@dataclass(frozen=True)
class Surface:
    """Force points, quadrature points, weights and nearest neighbours of one or more surfaces.

    Parameters
    ----------
    force_points : (N, 3) ndarray
        The force (and collocation) points.
    quadrature : (Q, 3) ndarray
        The quadrature points.
    weights : (Q,) ndarray
        Their weights (areas).
    nearest : (Q,) intp ndarray
        ν(q): the force point of the same part nearest to each quadrature point.
    part : (N,) int ndarray
        The part (body) of each force point, 0, 1, … in the order given to :func:`join`.
    """

    force_points: np.ndarray
    quadrature: np.ndarray
    weights: np.ndarray
    nearest: np.ndarray
    part: np.ndarray

    @classmethod
    def from_points(cls, force_points, quadrature, weights) -> "Surface":
        """One part from its force points, quadrature points and weights (ν by ``cKDTree``).

        Parameters
        ----------
        force_points : (N, 3) array_like
            The force points.
        quadrature : (Q, 3) array_like
            The quadrature points.
        weights : (Q,) array_like
            The quadrature weights (areas).

        Returns
        -------
        Surface
        """
        f = np.ascontiguousarray(force_points, dtype=np.float64)
        q = np.ascontiguousarray(quadrature, dtype=np.float64)
        return cls(f, q, np.ascontiguousarray(weights, dtype=np.float64), nearest_force_points(f, q),
                   np.zeros(len(f), dtype=np.intp))

    @property
    def area(self) -> float:
        """The total area, Σ w_q."""
        return float(self.weights.sum())

    @property
    def force_spacing(self) -> float:
        """h_f = √(area / N), the mean force-point spacing."""
        return float(np.sqrt(self.area / len(self.force_points)))

    @property
    def quadrature_spacing(self) -> float:
        """h_q = √(area / Q), the mean quadrature spacing."""
        return float(np.sqrt(self.area / len(self.quadrature)))

    def cell_areas(self) -> np.ndarray:
        """The area each force point stands for.

        Returns
        -------
        (N,) ndarray
            W_n = Σ_{q → n} w_q.
        """
        return np.bincount(self.nearest, weights=self.weights, minlength=len(self.force_points))

    def in_part(self, part: int) -> np.ndarray:
        """The force points of one part.

        Parameters
        ----------
        part : int
            The part's number (its position among the surfaces given to :func:`join`).

        Returns
        -------
        (N,) bool ndarray
            The ``select`` of :meth:`squidflow.mrs3d.Solution.total_force` for that part.
        """
        return self.part == part


def join(*surfaces: Surface) -> Surface:
    """Several surfaces as one: points concatenated, each keeping its own nearest neighbours.

    Parameters
    ----------
    *surfaces : Surface
        The parts, in order; the parts of each are renumbered after those before it.

    Returns
    -------
    Surface
    """
    nf = np.cumsum([0] + [len(s.force_points) for s in surfaces])
    npart = np.cumsum([0] + [int(s.part.max()) + 1 for s in surfaces])
    return Surface(
        np.concatenate([s.force_points for s in surfaces]),
        np.concatenate([s.quadrature for s in surfaces]),
        np.concatenate([s.weights for s in surfaces]),
        np.concatenate([s.nearest + off for s, off in zip(surfaces, nf)]),
        np.concatenate([s.part + off for s, off in zip(surfaces, npart)]),
    )


# --------------------------------------------------------------------------- the sphere
def _solid_angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Solid angle of the spherical triangles of unit vectors a, b, c (rows): Van Oosterom & Strackee (1983)."""
    num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    den = 1.0 + np.einsum("ij,ij->i", a, b) + np.einsum("ij,ij->i", b, c) + np.einsum("ij,ij->i", c, a)
    return 2.0 * np.arctan2(num, den)


def cube_sphere(n: int, radius: float = 1.0, centre=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The 6n² cell centres of the equiangular cube-sphere and their exact areas.

    Each face of the cube [−1, 1]³ is cut into n × n cells by the lines
    tan(−π/4 + kπ/(2n)); these project to great circles, so each cell is a spherical
    quadrilateral whose area is the sum of two spherical triangles' (exact: the
    areas sum to 4πa² to rounding).  The centre of a cell is the projection of the
    point of mid angles.

    Parameters
    ----------
    n : int
        Cells per face edge (n ≥ 1).
    radius : float
        The sphere's radius a.
    centre : (3,) array_like
        The sphere's centre.

    Returns
    -------
    points : (6n², 3) ndarray
    areas : (6n²,) ndarray
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n: got {n!r}; allowed: an integer ≥ 1")
    n = int(n)
    edges = np.tan(np.linspace(-np.pi / 4, np.pi / 4, n + 1))
    mids = np.tan(np.linspace(-np.pi / 4, np.pi / 4, 2 * n + 1)[1::2])
    pts, areas = [], []
    eye = np.eye(3)
    for axis in range(3):
        e, u, v = eye[axis], eye[(axis + 1) % 3], eye[(axis + 2) % 3]
        for sign in (1.0, -1.0):
            cu, cv = np.meshgrid(mids, mids, indexing="ij")
            c = sign * e + cu[..., None] * u + cv[..., None] * v
            pts.append((c / np.linalg.norm(c, axis=-1, keepdims=True)).reshape(-1, 3))
            gu, gv = np.meshgrid(edges, edges, indexing="ij")
            g = sign * e + gu[..., None] * u + gv[..., None] * v
            g /= np.linalg.norm(g, axis=-1, keepdims=True)
            p00, p10 = g[:-1, :-1].reshape(-1, 3), g[1:, :-1].reshape(-1, 3)
            p11, p01 = g[1:, 1:].reshape(-1, 3), g[:-1, 1:].reshape(-1, 3)
            areas.append(_solid_angle(p00, p10, p11) + _solid_angle(p00, p11, p01))
    points = np.concatenate(pts) * radius + np.asarray(centre, dtype=np.float64)
    return np.ascontiguousarray(points), np.concatenate(areas) * radius ** 2


def sphere(n_force: int, n_quadrature: int, radius: float = 1.0, centre=(0.0, 0.0, 0.0)) -> Surface:
    """A sphere: force points on a coarse cube-sphere, quadrature on a finer one (:func:`cube_sphere`).

    Parameters
    ----------
    n_force : int
        Cells per face edge of the force points (N = 6 n_force²).
    n_quadrature : int
        Cells per face edge of the quadrature (Q = 6 n_quadrature²); ``n_quadrature ==
        n_force`` with weights gives a Nyström rule with areas.
    radius : float
        The radius a.
    centre : (3,) array_like
        The centre.

    Returns
    -------
    Surface
    """
    f, _ = cube_sphere(n_force, radius, centre)
    q, w = cube_sphere(n_quadrature, radius, centre)
    return Surface.from_points(f, q, w)


# --------------------------------------------------------------------------- flat pieces
def _cell_centres(n: int) -> np.ndarray:
    """Centres of n equal cells of [0, 1]."""
    return (np.arange(n) + 0.5) / n


def rectangle(corner, edge1, edge2, n1: int, n2: int, k: int) -> Surface:
    """A flat parallelogram corner + s·edge1 + t·edge2 (0 ≤ s, t ≤ 1).

    Force points: the centres of an n1 × n2 grid of cells; quadrature: each cell cut
    into k × k, their centres with weight area/(k² n1 n2) (the midpoint rule).

    Parameters
    ----------
    corner, edge1, edge2 : (3,) array_like
        A corner and the two edges from it.
    n1, n2 : int
        Force cells along each edge.
    k : int
        Quadrature cells per force cell along each edge (k = 1: one point per force cell).

    Returns
    -------
    Surface
    """
    o, e1, e2 = (np.asarray(v, dtype=np.float64) for v in (corner, edge1, edge2))

    def grid(m1, m2):
        s, t = np.meshgrid(_cell_centres(m1), _cell_centres(m2), indexing="ij")
        return (o + s[..., None] * e1 + t[..., None] * e2).reshape(-1, 3)

    area = float(np.linalg.norm(np.cross(e1, e2)))
    q = grid(k * n1, k * n2)
    return Surface.from_points(grid(n1, n2), q, np.full(len(q), area / (k * k * n1 * n2)))


def square_patch(half_width: float, n_force: int, k: int, *, grading: float = 0.0,
                 centre=(0.0, 0.0, 0.0)) -> Surface:
    """A square |x − c_x|, |y − c_y| ≤ L in the plane z = c_z: a finite plane wall.

    Force points: a tensor grid whose coordinates are c + L sinh(g t)/sinh(g) at the
    centres t of n_force equal cells of [−1, 1] (spacing ∝ cosh(g t): fine at the
    centre, about cosh(g) times coarser at the edges; g = 0 is uniform).  The
    nearest-neighbour cells of a tensor grid are the rectangles between the
    midpoints of its coordinates (Euclidean distance separates into x and y), and
    the quadrature cuts each into k × k equal cells, their centres with their areas
    as weights: the quadrature is as graded as the force points, and each
    quadrature point's nearest force point is that of its cell.

    Parameters
    ----------
    half_width : float
        L.
    n_force : int
        Force points per side (N = n_force²).
    k : int
        Quadrature cells per force cell along each side (Q = k² N).
    grading : float
        g ≥ 0.
    centre : (3,) array_like
        The centre of the square.

    Returns
    -------
    Surface
    """
    c = np.asarray(centre, dtype=np.float64)
    t = 2.0 * _cell_centres(n_force) - 1.0
    x = half_width * (np.sinh(grading * t) / np.sinh(grading) if grading > 0 else t)
    cuts = np.concatenate([[-half_width], 0.5 * (x[1:] + x[:-1]), [half_width]])
    sub = cuts[:-1, None] + np.diff(cuts)[:, None] * _cell_centres(k)[None, :]
    sx = sub.ravel()
    sw = np.repeat(np.diff(cuts) / k, k)
    fx, fy = np.meshgrid(x, x, indexing="ij")
    qx, qy = np.meshgrid(sx, sx, indexing="ij")
    f = np.c_[fx.ravel(), fy.ravel(), np.zeros(fx.size)] + c
    q = np.c_[qx.ravel(), qy.ravel(), np.zeros(qx.size)] + c
    return Surface.from_points(f, q, np.outer(sw, sw).ravel())


def duct(half_length: float, half_width: float, half_height: float, spacing: float, k: int) -> Surface:
    """The closed wall of the box |x| ≤ ℓ, |y| ≤ a, |z| ≤ b: a duct along x with its end caps.

    Six :func:`rectangle` parts, in this order: 0 y = −a, 1 y = +a, 2 z = −b, 3 z = +b
    (the side walls), 4 x = −ℓ (the inlet cap), 5 x = +ℓ (the outlet cap).  Each edge
    gets round(length / spacing) force cells (at least one), each cut into k × k
    quadrature cells.

    Parameters
    ----------
    half_length : float
        ℓ, along x.
    half_width : float
        a, along y.
    half_height : float
        b, along z.
    spacing : float
        The force-point spacing wanted.
    k : int
        Quadrature cells per force cell along each edge.

    Returns
    -------
    Surface
    """
    L, a, b = half_length, half_width, half_height
    nx, ny, nz = (max(1, int(round(2.0 * v / spacing))) for v in (L, a, b))
    ex, ey, ez = np.eye(3) * 2.0 * np.array([L, a, b])[:, None]
    faces = [
        rectangle((-L, -a, -b), ex, ez, nx, nz, k),
        rectangle((-L, a, -b), ex, ez, nx, nz, k),
        rectangle((-L, -a, -b), ex, ey, nx, ny, k),
        rectangle((-L, -a, b), ex, ey, nx, ny, k),
        rectangle((-L, -a, -b), ey, ez, ny, nz, k),
        rectangle((L, -a, -b), ey, ez, ny, nz, k),
    ]
    return join(*faces)


def cylinder(centre, radius: float, z0: float, z1: float, n_theta: int, n_z: int, k: int) -> Surface:
    """The side of the cylinder |(x, y) − c| = a, z0 ≤ z ≤ z1 (open at both ends).

    Force points: the centres of n_theta × n_z cells of equal angle and height, at
    angles 2π(i + ½)/n_theta and heights z0 + (z1 − z0)(j + ½)/n_z, on the surface;
    quadrature: each cell cut into k × k, their centres with their exact areas
    a Δθ Δz / k² as weights (they sum to 2πa (z1 − z0)).  An even n_theta makes the
    points their own mirror image under x → 2c_x − x.

    Parameters
    ----------
    centre : (2,) array_like
        c, the axis's (x, y).
    radius : float
        a.
    z0, z1 : float
        The heights of the ends (z0 < z1).
    n_theta, n_z : int
        Force cells round and along the cylinder.
    k : int
        Quadrature cells per force cell along each edge.

    Returns
    -------
    Surface
    """
    c = np.asarray(centre, dtype=np.float64)

    def grid(m_theta, m_z):
        th, zz = np.meshgrid(2.0 * np.pi * _cell_centres(m_theta), z0 + (z1 - z0) * _cell_centres(m_z),
                             indexing="ij")
        return np.c_[c[0] + radius * np.cos(th).ravel(), c[1] + radius * np.sin(th).ravel(), zz.ravel()]

    q = grid(k * n_theta, k * n_z)
    w = 2.0 * np.pi * radius * (z1 - z0) / (k * k * n_theta * n_z)
    return Surface.from_points(grid(n_theta, n_z), q, np.full(len(q), w))


def disc(centre, radius: float, z: float, spacing: float, k: int) -> Surface:
    """The flat disc |(x, y) − c| ≤ a in the plane z: a centre cell and rings of polar cells.

    The centre cell is the disc r ≤ r₀, r₀ = min(a, h_f/√π) (its area h_f², its force point the
    centre); the annulus r₀ ≤ r ≤ a is cut into n_r = ⌈(a − r₀)/h_f⌉ rings of equal width (at most
    h_f; none when r₀ = a), ring j into an even number 2·max(2, round(π r_j / h_f))
    of cells of equal angle (r_j its mid radius), each force point at its cell's mid radius and mid
    angle.  Quadrature: each ring cell cut into k × k polar sub-cells (k radial, k angular); the
    centre cell into k sub-rings of width r₀/k, the first a disc whose point is the centre, sub-ring
    i ≥ 1 into 2·max(2, round(π (i + ½))) pieces of equal angle (about square).  Each quadrature
    point sits at its sub-cell's mid radius and mid angle with the sub-cell's exact area
    ½ Δθ (r₂² − r₁²) as its weight (they sum to πa²), and takes the traction of the force point of
    its own cell (no ties between equidistant force points).  An even number of cells per ring makes
    the points their own mirror image under x → 2c_x − x.

    Parameters
    ----------
    centre : (2,) array_like
        c, the disc's centre (x, y).
    radius : float
        a (> 0).
    z : float
        The plane's height.
    spacing : float
        h_f, the force-point spacing wanted (> 0).
    k : int
        Quadrature sub-cells per force cell along each edge (k ≥ 1).

    Returns
    -------
    Surface
    """
    c = np.asarray(centre, dtype=np.float64)
    k = int(k)
    r0 = min(radius, spacing / np.sqrt(np.pi))
    n_r = 0 if r0 >= radius else max(1, int(np.ceil((radius - r0) / spacing)))
    f, q, w, owner = [np.zeros((1, 2))], [], [], []
    for i in range(k):  # the centre cell's sub-rings
        r1, r2 = i * r0 / k, (i + 1) * r0 / k
        if i == 0:
            q.append(np.zeros((1, 2)))
            w.append(np.array([np.pi * r2 ** 2]))
        else:
            m = 2 * max(2, int(round(np.pi * (i + 0.5))))
            th = 2.0 * np.pi * _cell_centres(m)
            rm = 0.5 * (r1 + r2)
            q.append(np.c_[rm * np.cos(th), rm * np.sin(th)])
            w.append(np.full(m, np.pi * (r2 ** 2 - r1 ** 2) / m))
        owner.append(np.zeros(len(q[-1]), dtype=np.intp))
    n = 1
    edges = r0 + (radius - r0) * np.arange(n_r + 1) / max(n_r, 1)
    for r1, r2 in zip(edges[:-1], edges[1:]):
        rm = 0.5 * (r1 + r2)
        m = 2 * max(2, int(round(np.pi * rm / spacing)))
        th = 2.0 * np.pi * _cell_centres(m)
        f.append(np.c_[rm * np.cos(th), rm * np.sin(th)])
        sub_edges = r1 + (r2 - r1) * np.arange(k + 1) / k
        R, T = np.meshgrid(0.5 * (sub_edges[1:] + sub_edges[:-1]), 2.0 * np.pi * _cell_centres(k * m), indexing="ij")
        q.append(np.c_[(R * np.cos(T)).ravel(), (R * np.sin(T)).ravel()])
        w.append(np.repeat(np.pi * (sub_edges[1:] ** 2 - sub_edges[:-1] ** 2) / (k * m), k * m))
        owner.append((n + np.tile(np.arange(k * m) // k, k)).astype(np.intp))
        n += m
    fxy = np.concatenate(f) + c
    qxy = np.concatenate(q) + c
    fp = np.c_[fxy, np.full(len(fxy), float(z))]
    qp = np.c_[qxy, np.full(len(qxy), float(z))]
    return Surface(np.ascontiguousarray(fp), np.ascontiguousarray(qp), np.concatenate(w),
                   np.concatenate(owner), np.zeros(len(fp), dtype=np.intp))
