"""The two basis flows of the 3D cavity from one factorisation (MODEL.md §3 "Linearity", §15).

    u(x, t) = U_C · v_c(x) + U_B · a(t) · v_b(x),   x = (x, y, z)

v_c is the flow of the cilia slip on the cylinders at U_C = 1 (inlet at rest),
v_b that of the inlet's duct profile at U_B = 1 (no cilia).  The 3N × 3N
NEAREST system (:mod:`squidflow.mrs3d`) is assembled and LU-factorised once;
the two right-hand sides reuse the factors, which are then dropped (they are
(3N)² × 8 bytes; nothing later needs them).  The two traction sets are cached
on disk, keyed by :func:`flow3d_key`.
"""

from __future__ import annotations

import hashlib
import math
import resource
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from .. import mrs3d
from ..cache import ArrayCache
from ..config import Config
from ..geometry import build_geometry
from ..mrs3d.cells import CellSum
from ..mrs3d.system import Solution, system_matrix
from . import boundary
from .surface import CavitySurface, cavity_surface

__all__ = ["CavityFlow3D", "build_flow3d", "build_surface", "flow3d_key", "peak_memory_gb"]


def peak_memory_gb() -> float:
    """The process's peak resident memory so far (``getrusage`` ru_maxrss), GB (10⁹ bytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def flow3d_key(cfg: Config, cs: CavitySurface, b_c: np.ndarray, b_b: np.ndarray) -> str:
    """The cache key of a 3D flow: everything that changes it.

    The config's geometry hash (the geometry file's text, the geometry, cilia and
    discretisation keys, the depth), every ``discretisation3d`` key (``cylinder_height``
    only when set: at 0, the cylinders spanning the depth, the key is that of the
    configs before the key existed), and the bytes of
    the discretised surface (force and quadrature points, weights, nearest neighbours,
    ε) and of both boundary velocities: a change in how the cavity is discretised or
    its boundary data computed is a new key even when the config is the same.

    Parameters
    ----------
    cfg : Config
    cs : CavitySurface
        Its discretised cavity (:func:`build_surface`).
    b_c : (N, 3) ndarray
        The boundary velocity of the v_c solve (the cilia slip).
    b_b : (N, 3) ndarray
        The boundary velocity of the v_b solve (the inlet profile).

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    spanning = cfg["discretisation3d.cylinder_height"] == 0.0
    d3 = cfg.hash(["discretisation3d"], omit=["discretisation3d.cylinder_height"] if spanning else [])
    h = hashlib.sha256((cfg.geometry_hash() + d3 + "|flow3d").encode())
    s = cs.surface
    for arr in (s.force_points, s.quadrature, s.weights, s.nearest, np.array([cs.eps]), b_c, b_b):
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def build_surface(cfg: Config) -> CavitySurface:
    """The discretised 3D cavity of a config (``geometry.file`` at ``flow.depth``, ``discretisation3d``).

    Parameters
    ----------
    cfg : Config
        A validated config with a finite ``flow.depth``.

    Returns
    -------
    CavitySurface

    Raises
    ------
    ValueError
        For ``flow.depth = inf`` (the 3D cavity needs a depth), naming the key.
    """
    depth = cfg["flow.depth"]
    if not math.isfinite(depth):
        raise ValueError("flow.depth: got inf; allowed: a finite depth in µm for the 3D cavity "
                         "(e.g. --set flow.depth=200)")
    d = cfg.section("discretisation3d")
    return cavity_surface(build_geometry(cfg), depth, d["spacing"], d["quadrature_ratio"],
                          eps_over_quadrature=d["eps_over_quadrature"], plate_grading=d["plate_grading"],
                          plate_max_factor=d["plate_max_factor"], cylinder_height=d["cylinder_height"])


@dataclass
class CavityFlow3D:
    """The solved 3D cavity: both basis fields, u = U_C v_c + U_B a(t) v_b.

    Made by :func:`build_flow3d`.

    Attributes
    ----------
    surface : CavitySurface
        The discretised cavity.
    cilia : mrs3d.Solution
        The v_c solve (U_C = 1): ``cilia.velocity(points (M, 3)) -> (M, 3)``.
    inlet : mrs3d.Solution
        The v_b solve (U_B = 1): ``inlet.velocity(points)``.
    b_c : (N, 3) ndarray
        The boundary velocity of the v_c solve (the cilia slip).
    b_b : (N, 3) ndarray
        The boundary velocity of the v_b solve (the inlet profile).
    convention : str
        The breathing convention.
    key : str
        :func:`flow3d_key`.
    timings : dict
        ``assembly_s``, ``lu_s``, ``solve_s`` (two right-hand sides), 0 on a cache hit.
    peak_memory_gb : float
        The process's peak resident memory after the solve.
    cache_status : str
        As :class:`squidflow.flow.CavityFlow`'s.
    """

    surface: CavitySurface
    cilia: Solution
    inlet: Solution
    b_c: np.ndarray
    b_b: np.ndarray
    convention: str
    key: str
    timings: dict = field(default_factory=dict)
    peak_memory_gb: float = 0.0
    cache_status: str = "disabled"

    @property
    def depth(self) -> float:
        """h, µm."""
        return self.surface.depth

    def basis_velocity(self, points, *, near: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Both basis fields at points by the direct NEAREST sum, or by the cell sum.

        Parameters
        ----------
        points : (M, 3) array_like
            µm.
        near : float, optional
            With a value, the cell sum (:class:`squidflow.mrs3d.cells.CellSum`): the force cells
            within ``near`` of their diameters of a point summed point by point, farther ones by
            their two-term expansion.  None (default): the direct sum over every quadrature point.

        Returns
        -------
        v_c, v_b : (M, 3) ndarray
            µm/s per µm/s of U_C and of U_B.
        """
        pts = mrs3d.validate.points("points", points, allow_empty=True)
        if near is None:
            return self.cilia.velocity(pts), self.inlet.velocity(pts)
        if not (isinstance(near, (int, float)) and math.isfinite(near) and near > 0):
            raise ValueError(f"near: got {near!r}; allowed: a positive number of cell diameters")
        out = CellSum.from_solutions((self.cilia, self.inlet), near).velocity(pts)
        return out[:, :3], out[:, 3:]

    def velocity(self, points, a: float, U_B: float, U_C: float) -> np.ndarray:
        """u = U_C v_c + U_B a v_b at points (one sum with the combined tractions).

        Parameters
        ----------
        points : (M, 3) array_like
            µm.
        a : float
            The breathing amplitude a(t) (1 at exhale).
        U_B, U_C : float
            µm/s.

        Returns
        -------
        (M, 3) ndarray
            µm/s.
        """
        pts = mrs3d.validate.points("points", points, allow_empty=True)
        s = self.cilia
        forces = U_C * self.cilia.forces + U_B * a * self.inlet.forces
        return Solution(s.force_points, forces, s.eps, s.quadrature, s.weights, s.nearest).velocity(pts)


def _solution(cs: CavitySurface, forces: np.ndarray) -> Solution:
    s = cs.surface
    return Solution(s.force_points, forces, cs.eps, s.quadrature, s.weights, s.nearest)


def build_flow3d(cfg: Config, *, cache: bool = True, cache_dir: str | Path | None = None) -> CavityFlow3D:
    """The discretised cavity, one LU factorisation and the two basis solves (cached).

    Parameters
    ----------
    cfg : Config
        A validated config with a finite ``flow.depth``.
    cache : bool
        Use the on-disk cache (default True), keyed by :func:`flow3d_key`.
    cache_dir : str or Path, optional
        Cache root (default :func:`squidflow.cache.default_cache_dir`).

    Returns
    -------
    CavityFlow3D
    """
    cs = build_surface(cfg)
    b_c = boundary.cilia_boundary(cs, cfg["discretisation3d.slip_taper"])  # tapered at the plate and a tip
    b_b = boundary.inlet_boundary(cs)
    key = flow3d_key(cfg, cs, b_c, b_b)
    store = ArrayCache("flow3d", key, cache_dir) if cache else None
    arrays = store.load("basis") if store is not None else None
    status = store.last_status if store is not None else "disabled"
    if arrays is not None and arrays["forces_c"].shape != cs.surface.force_points.shape:
        arrays, status = None, "stale (basis: shape differs from the surface)"
    timings = {"assembly_s": 0.0, "lu_s": 0.0, "solve_s": 0.0}
    if arrays is None:
        s = cs.surface
        t0 = time.perf_counter()
        mat = system_matrix(s.force_points, s.quadrature, s.weights, s.nearest, cs.eps)
        timings["assembly_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        lu, piv = sla.lu_factor(mat, overwrite_a=True, check_finite=False)
        del mat
        timings["lu_s"] = time.perf_counter() - t0
        fac = mrs3d.Factorisation(s.force_points, cs.eps, s.quadrature, s.weights, s.nearest, lu, piv)
        t0 = time.perf_counter()
        forces_c, forces_b = fac.solve(b_c).forces, fac.solve(b_b).forces
        timings["solve_s"] = time.perf_counter() - t0
        del fac, lu, piv
        arrays = {"forces_c": forces_c, "forces_b": forces_b,
                  "timings": np.array([timings["assembly_s"], timings["lu_s"], timings["solve_s"]])}
        if store is not None:
            store.store("basis", arrays)
    return CavityFlow3D(cs, _solution(cs, arrays["forces_c"]), _solution(cs, arrays["forces_b"]), b_c, b_b,
                        cfg["breathing.convention"], key, timings, peak_memory_gb(), status)
