"""The nominal 3D simulation: bacteria seeded on the 2D start line at several heights, their
trajectories through the 3D cavity and the §5 metrics (docs/3d.md "Bacteria in 3D").

>>> from squidflow import load_config
>>> from squidflow.transport3d import simulate3d
>>> res = simulate3d(load_config("paper", overrides={"flow.depth": 200.0}))   # doctest: +SKIP
>>> res.tau_tot_s, res.tau_max_s                                              # doctest: +SKIP
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..config import Config
from ..flow import breathing
from ..flow3d import CavityFlow3D, build_flow3d
from ..flow3d.grid import Grid3D, build_grid3d
from ..geometry import GeometryError, check_seeding, common_or_each
from ..transport import metrics as M
from ..transport.inputs import EVENT_CAPACITY, Zone, horizon, sample_times, validate_params
from ..transport.results import TransportError
from . import integrator as I3

__all__ = ["Transport3DResult", "build_grid", "seed3d", "simulate3d", "wall_normals"]


@dataclass
class Transport3DResult:
    """Trajectories and metrics of one 3D run.

    Attributes
    ----------
    params : dict
        U_B, omega, U_C, Y0.
    horizon_s : float
        T, s.
    heights : (k,) ndarray
        The seeding heights as fractions of h.
    starts : (n, 3) ndarray
        Start points, µm: the 2D start line at each height in turn (n = k × n_bacteria).
    times : (m,) ndarray
        Saved times, s.
    positions : (n, m, 3) ndarray
        Positions at ``times``, µm.
    total_s : (n,) ndarray
        Per bacterium: the total time in the critical zone, s.
    longest_s : (n,) ndarray
        Per bacterium: the longest stay in the critical zone, s.
    tau_tot_s : float
        The mean of ``total_s`` over all bacteria (MODEL.md §5), s.
    tau_max_s : float
        The largest ``longest_s`` over all bacteria, s.
    events : list of (k_i,) ndarray
        Zone entry/exit times per bacterium (alternating, entry first).
    n_steps : (n,) ndarray of int
        Accepted and rejected steps per bacterium.
    status : (n,) ndarray of int
        :data:`squidflow.transport3d.integrator.STATUS_TEXT` codes (4: stopped on leaving the grid's box).
    zone_radius : float or (k,) ndarray
        The critical zone's radius R + margin about each centre (in (x, y), at any z below a capped
        cylinder's tip; above it the zone is within the margin of the tip), µm.
    centres : (k, 2) ndarray
        The zone's centres, µm.
    depth : float
        h, µm.
    timing : dict
        ``setup_s`` (grid, checks), ``simulate_s`` (the compiled integration).
    cylinder_height : float or None
        L, µm, of the capped cylinders (``discretisation3d.cylinder_height``); None: they span the depth.
    """

    params: dict
    horizon_s: float
    heights: np.ndarray
    starts: np.ndarray
    times: np.ndarray
    positions: np.ndarray
    total_s: np.ndarray
    longest_s: np.ndarray
    tau_tot_s: float
    tau_max_s: float
    events: list
    n_steps: np.ndarray
    status: np.ndarray
    zone_radius: object
    centres: np.ndarray
    depth: float
    timing: dict = field(default_factory=dict)
    cylinder_height: float | None = None

    def per_height(self) -> list[dict]:
        """τ_tot and τ_max of the bacteria seeded at each height.

        Returns
        -------
        list of dict
            One per height: ``height_fraction``, ``z_um``, ``tau_tot_s``, ``tau_max_s``.
        """
        n = len(self.starts) // len(self.heights)
        return [{"height_fraction": float(f), "z_um": float(f * self.depth),
                 "tau_tot_s": float(self.total_s[i * n:(i + 1) * n].mean()),
                 "tau_max_s": float(self.longest_s[i * n:(i + 1) * n].max())} for i, f in enumerate(self.heights)]

    def metrics_dict(self) -> dict:
        """The JSON-ready summary ``squidflow run --dims 3`` writes to metrics.json.

        Returns
        -------
        dict
        """
        out = {
            "dims": 3, "depth_um": self.depth, "params": dict(self.params), "horizon_s": self.horizon_s,
            "n_bacteria": int(len(self.starts)), "heights": [float(h) for h in self.heights],
            "tau_tot_s": self.tau_tot_s, "tau_max_s": self.tau_max_s, "per_height": self.per_height(),
            "n_left_box": int(np.sum(self.status == I3.LEFT)),
            "steps_mean": float(self.n_steps.mean()), "steps_max": int(self.n_steps.max()),
            "timing": dict(self.timing),
        }
        if self.cylinder_height is not None:
            out["cylinder_height_um"] = float(self.cylinder_height)
        return out


def build_grid(cfg: Config, flow: CavityFlow3D, *, cache: bool = True, cache_dir=None) -> Grid3D:
    """The config's 3D grid evaluator (``transport3d.grid_spacing``, ``grid_nz``, ``grid_margin``; its nodes
    by the sum ``grid_sum`` with the cell sum's radius ``grid_near``), cached.

    Parameters
    ----------
    cfg : Config
        A validated config with a finite ``flow.depth``.
    flow : CavityFlow3D
        Its solved 3D flow.
    cache : bool
        Use the on-disk cache (kind ``grid3d``).
    cache_dir : str or Path, optional
        The cache root (default: squidflow's cache folder).

    Returns
    -------
    Grid3D
    """
    t = cfg.section("transport3d")
    near = t["grid_near"] if t["grid_sum"] == "cells" else None
    return build_grid3d(flow, t["grid_spacing"], t["grid_nz"], t["grid_margin"], near=near, cache=cache,
                        cache_dir=cache_dir)


def seed3d(cfg: Config, flow: CavityFlow3D, Y0: float, heights=None) -> tuple[np.ndarray, np.ndarray]:
    """The 2D start line (the geometry's seeding at Y0, ``transport.n_bacteria`` points) at each height.

    Parameters
    ----------
    cfg : Config
    flow : CavityFlow3D
    Y0 : float
        µm.
    heights : sequence of float, optional
        Fractions of h in (0, 1) (default ``transport3d.heights``).

    Returns
    -------
    starts : (k n, 3) ndarray
        µm, height after height.
    heights : (k,) ndarray

    Raises
    ------
    ValueError
        For a height outside (0, 1), one within R_p of a plate, or a start point outside the cavity or
        inside a cylinder's contact radius (in (x, y); with capped cylinders not when every height is at least
        R_p above the tips).
    """
    hs = np.asarray(cfg["transport3d.heights"] if heights is None else heights, dtype=float).reshape(-1)
    r_p = cfg["transport.particle_radius"]
    if len(hs) == 0 or not np.all((hs > 0) & (hs < 1)):
        raise ValueError(f"transport3d.heights: got {hs.tolist()}; allowed: fractions of h strictly between 0 and 1")
    z = hs * flow.depth
    if np.any((z < r_p) | (z > flow.depth - r_p)):
        raise ValueError(f"transport3d.heights: got {hs.tolist()}; allowed: heights at least R_p = {r_p:g} µm "
                         f"from the plates (h = {flow.depth:g} µm)")
    geom = flow.surface.geometry
    line = geom.start_points(cfg["transport.n_bacteria"], Y0)
    tip = flow.surface.cylinder_height
    try:
        if tip is None or np.any(z < tip + r_p):
            check_seeding(geom, line, r_p)
        else:  # every height above the capped tips' contact reach: only the outline bounds the start points
            for b in np.flatnonzero(~geom.contains(line))[:1]:
                raise GeometryError(f"seeding: start point of bacterium {b} at {line[b].round(3).tolist()} µm is "
                                    f"outside the domain")
    except GeometryError as exc:
        raise ValueError(str(exc)) from None
    starts = np.concatenate([np.c_[line, np.full(len(line), zk)] for zk in z])
    return np.ascontiguousarray(starts), hs


def wall_normals(geom) -> tuple[np.ndarray, np.ndarray]:
    """The wall segments (s, 4) (x_a, y_a, x_b, y_b) and their unit normals (s, 2) pointing into the fluid."""
    segs = np.ascontiguousarray(np.asarray(geom.wall_segments(), dtype=float).reshape(-1, 4))
    e = segs[:, 2:] - segs[:, :2]
    left = np.c_[-e[:, 1], e[:, 0]] / np.linalg.norm(e, axis=1)[:, None]
    mid = 0.5 * (segs[:, :2] + segs[:, 2:])
    probe = 1e-3 * np.linalg.norm(e, axis=1).clip(max=1.0)[:, None]
    inward = geom.contains(mid + probe * left)
    return segs, np.ascontiguousarray(np.where(inward[:, None], left, -left))


def simulate3d(cfg: Config, flow: CavityFlow3D | None = None, *, grid: Grid3D | None = None,
               params: Mapping[str, float] | None = None, heights=None, cycles: float | None = None,
               output_interval: float | None = None, contact_k: float | None = None) -> Transport3DResult:
    """Simulate the bacteria in the 3D cavity for one parameter set (MODEL.md §4–§5, §15).

    Parameters
    ----------
    cfg : Config
        A validated config with a finite ``flow.depth``.
    flow : CavityFlow3D, optional
        The solved 3D flow of ``cfg`` (built or loaded from the cache if omitted).
    grid : Grid3D, optional
        Its grid evaluator (:func:`build_grid` if omitted).
    params : mapping, optional
        Any of U_B, omega, U_C, Y0 (the others nominal).
    heights : sequence of float, optional
        Seeding heights, fractions of h (default ``transport3d.heights``).
    cycles : float, optional
        This many breath cycles instead of the metric horizon.
    output_interval : float, optional
        s between saved positions (default ``transport.output_interval``).
    contact_k : float, optional
        The push stiffness k instead of ``transport.contact_k`` (0 switches contact off).

    Returns
    -------
    Transport3DResult

    Raises
    ------
    ValueError
        For a bad parameter, height or start point.
    TransportError
        When a bacterium's integration fails (step budget, non-finite state, step underflow).
    """
    t0 = time.perf_counter()
    p = validate_params(cfg, params)
    if flow is None:
        flow = build_flow3d(cfg)
    if grid is None:
        grid = build_grid(cfg, flow)
    tr, met = cfg.section("transport"), cfg.section("metrics")
    starts, hs = seed3d(cfg, flow, p["Y0"], heights)
    T = horizon(cfg, p["omega"], cycles)
    w = breathing.angular_rate(p["omega"], cfg["breathing.convention"])
    dt_out = tr["output_interval"] if output_interval is None else output_interval
    if not dt_out > 0:
        raise ValueError(f"output_interval: got {dt_out!r}; allowed: a number > 0")
    k = tr["contact_k"] if contact_k is None else float(contact_k)
    if not k >= 0:
        raise ValueError(f"contact_k: got {contact_k!r}; allowed: a number >= 0")
    geom = flow.surface.geometry
    geom.transport_obstacles()
    if geom.polygons:
        raise ValueError("geometry.file: polygon obstacles are not supported in 3D; allowed: circular obstacles")
    centres = np.ascontiguousarray(geom.centres)
    radii = np.ascontiguousarray(geom.radii + tr["particle_radius"])
    top = flow.surface.cylinder_height
    top = np.inf if top is None else float(top)  # capped cylinders: the contact and the zone in 3D
    tops = np.full(len(radii), top)
    zone = Zone(np.ascontiguousarray(geom.zone_centres), np.ascontiguousarray(geom.zone_radii + met["zone_margin"]))
    tips = I3.ZoneTips(np.ascontiguousarray(geom.zone_radii, dtype=float), np.full(len(geom.zone_radii), top),
                       float(met["zone_margin"]))
    times = sample_times(T, dt_out)
    metrics = zone.settings(times)
    segs, normals = wall_normals(geom)
    nz, ny, nx = grid.shape
    inset = 0.5 * cfg["transport3d.grid_margin"]
    box = np.array([grid.origin[0] + inset, grid.origin[0] + (nx - 1) * grid.step[0] - inset,
                    grid.origin[1] + inset, grid.origin[1] + (ny - 1) * grid.step[1] - inset])
    n, m = len(starts), len(times)
    pos = np.zeros((n, m, 3))
    ev = np.zeros((n, EVENT_CAPACITY))
    res_f = np.zeros((n, 3))
    res_i = np.zeros((n, 3), dtype=np.int64)
    setup_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    I3.integrate3d(starts, T, p["U_B"], p["U_C"], w, grid.origin, grid.step, grid.values, k, centres, radii,
                   tops, tr["particle_radius"], flow.depth, segs, normals, box, tr["rtol"], tr["atol"],
                   tr["max_steps"], metrics, tips, pos, ev, res_f, res_i)
    simulate_s = time.perf_counter() - t1
    status = res_i[:, 2]
    bad = np.flatnonzero((status != I3.OK) & (status != I3.LEFT))
    if len(bad):
        b = int(bad[0])
        raise TransportError(f"bacterium {b} (start {starts[b].round(3).tolist()} µm): "
                             f"{I3.STATUS_TEXT[int(status[b])]} at t = {res_f[b, 2]:.6g} s; no metrics were written")
    n_ev = res_i[:, 1]
    if np.any(n_ev > EVENT_CAPACITY):
        raise TransportError(f"a bacterium crossed the zone boundary more than {EVENT_CAPACITY} times")
    total, longest = res_f[:, 0].copy(), res_f[:, 1].copy()
    tau_tot, tau_max = M.aggregate(total, longest)
    return Transport3DResult(
        params=p, horizon_s=T, heights=hs, starts=starts, times=times, positions=pos, total_s=total,
        longest_s=longest, tau_tot_s=float(tau_tot), tau_max_s=float(tau_max),
        events=[ev[b, : n_ev[b]].copy() for b in range(n)], n_steps=res_i[:, 0].copy(), status=status.copy(),
        zone_radius=common_or_each(zone.radii), centres=zone.centres, depth=flow.depth,
        timing={"setup_s": setup_s, "simulate_s": simulate_s}, cylinder_height=flow.surface.cylinder_height)
