"""The 3D cavity's flow for ParaView (MODEL.md §15): meshio meshes of the 3D grid and of the surface.

Lengths in µm, velocities in µm/s (tractions per unit strength, μ = 1).

* :func:`field3d_mesh`: the hexahedral cells of the 3D sampling grid
  (:class:`squidflow.flow3d.FieldGrid3D`) whose eight corners lie in the fluid,
  with both basis fields and their nominal combination as point data;
* :func:`surface3d_mesh`: the force points of the discretised surface as a point
  cloud (vertex cells) with their tractions and boundary velocities in both basis
  problems, and the part and kind of each.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..flow3d import CavityFlow3D, FieldGrid3D
from .formats import import_optional

if TYPE_CHECKING:
    import meshio

__all__ = ["KINDS", "field3d_mesh", "surface3d_mesh"]

#: The ``kind`` point data of :func:`surface3d_mesh`: its number is the position here (``cap``: a capped
#: cylinder's tip, ``discretisation3d.cylinder_height``).
KINDS = ("wall", "inlet", "cylinder", "plate", "cap")


def field3d_mesh(grid: FieldGrid3D, *, U_B: float, U_C: float) -> "meshio.Mesh":
    """The fluid hexahedra of the 3D grid with the velocity at the nominal strengths, a(t) = 1.

    Parameters
    ----------
    grid : FieldGrid3D
        Both basis fields on x × y × z (NaN outside the fluid).
    U_B, U_C : float
        The strengths of the combination, µm/s.

    Returns
    -------
    meshio.Mesh
        Points: the grid points used by the cells, (x, y, z) in µm, z fastest last
        (row-major over (z, y, x)). Point data (3 components): ``v_c`` (per µm/s of
        U_C), ``v_b`` (per µm/s of U_B), ``velocity`` = U_C v_c + U_B v_b (µm/s, exhale);
        ``speed``, |velocity|.
    """
    meshio = import_optional("meshio", "the VTK export")
    nz, ny, nx = len(grid.z), len(grid.y), len(grid.x)
    idx = np.arange(nz * ny * nx).reshape(nz, ny, nx)
    c = [idx[:-1, :-1, :-1], idx[:-1, :-1, 1:], idx[:-1, 1:, 1:], idx[:-1, 1:, :-1],
         idx[1:, :-1, :-1], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[1:, 1:, :-1]]
    hexes = np.stack(c, axis=-1).reshape(-1, 8)
    fluid = np.isfinite(grid.v_c[..., 0]).ravel()  # NaN at the points in a solid (discs below capped tips)
    hexes = hexes[fluid[hexes].all(axis=1)]
    used = np.unique(hexes)
    Z, Y, X = np.meshgrid(grid.z, grid.y, grid.x, indexing="ij")
    points = np.c_[X.ravel(), Y.ravel(), Z.ravel()][used]
    v_c = grid.v_c.reshape(-1, 3)[used]
    v_b = grid.v_b.reshape(-1, 3)[used]
    u = U_C * v_c + U_B * v_b
    return meshio.Mesh(points, [("hexahedron", np.searchsorted(used, hexes))],
                       point_data={"v_c": v_c, "v_b": v_b, "velocity": u, "speed": np.linalg.norm(u, axis=1)})


def surface3d_mesh(flow: CavityFlow3D, *, U_B: float, U_C: float) -> "meshio.Mesh":
    """The force points with their tractions at the nominal strengths (a = 1).

    Parameters
    ----------
    flow : CavityFlow3D
        The solved cavity.
    U_B, U_C : float
        The strengths the tractions and boundary velocities are multiplied by, µm/s.

    Returns
    -------
    meshio.Mesh
        Vertex cells at the N force points (µm). Point data: ``traction_cilia`` (U_C f_c),
        ``traction_breathing`` (U_B f_b), ``boundary_velocity_cilia``,
        ``boundary_velocity_breathing`` (3 components); ``cell_area`` (µm², the area each
        force point stands for), ``part`` (its part's number, in the order of
        ``flow.surface.parts``) and ``kind`` (the position of its kind in :data:`KINDS`).
    """
    meshio = import_optional("meshio", "the VTK export")
    cs = flow.surface
    n = cs.n_force
    part = np.zeros(n, dtype=np.int32)
    kind = np.zeros(n, dtype=np.int32)
    for k, p in enumerate(cs.parts):
        part[p.force] = k
        kind[p.force] = KINDS.index(p.kind)
    return meshio.Mesh(
        cs.surface.force_points, [("vertex", np.arange(n).reshape(-1, 1))],
        point_data={"traction_cilia": U_C * flow.cilia.forces, "traction_breathing": U_B * flow.inlet.forces,
                    "boundary_velocity_cilia": U_C * flow.b_c, "boundary_velocity_breathing": U_B * flow.b_b,
                    "cell_area": cs.surface.cell_areas(), "part": part, "kind": kind},
    )
