"""Boundary velocities of the 3D cavity at unit strength (MODEL.md §2, §3, §15).

b_c (U_C = 1): on each ciliated cylinder, the 2D tangential slip law of its
obstacle (:func:`squidflow.flow.boundary.slip_profile`, or its slip table against
arclength) at every height, times the taper T(z) below; no normal velocity.
Everything else is at rest, also the flat cap of a capped cylinder
(``discretisation3d.cylinder_height``: no slip on the tip).

b_b (U_B = 1, a(t) = 1): on each inlet rectangle (the 2D inlet segment × [0, h]),
along the 2D inlet's inward normal,

* a Poiseuille inlet: the fully developed flow of the rectangular duct W × h
  (Boussinesq's series, :func:`squidflow.mrs3d.exact.duct_velocity`), scaled so
  that its flux is the 2D inlet's flux per unit depth times h;
* a plug or tabulated inlet: the 2D profile across the width times the parabola
  (3/2)(1 − (2ζ/h)²) across the depth (ζ from the mid-plane): the same flux rule.

The flux-matching rule: Q_3D = h · q_2D, with q_2D = :func:`squidflow.flow.boundary.inlet_flux`
(2W/3 for the Poiseuille profile at U_B = 1), so that the depth-averaged inflow
of the slab equals the 2D model's inflow.

The taper: the slip is U_C · s(θ) · T(z), T(z) = min(1, z/δ, (z_top − z)/δ) with δ =
``discretisation3d.slip_taper`` and z_top the cylinder's top end: h when it spans the
depth, its tip's height L when capped (δ = 0: T = 1, the slip jumps to the plates' and
the cap's zero there).  Without a taper the boundary velocity is discontinuous along
the two circles where a cylinder meets a plate (or the plate and its cap).
"""

from __future__ import annotations

import numpy as np

from ..flow.boundary import inlet_flux, slip_profile
from ..mrs3d import exact
from .surface import CavitySurface

__all__ = ["cilia_boundary", "inlet_boundary", "inlet_flux_3d", "inlet_velocity", "slip_taper"]


def slip_taper(z, depth: float, delta: float) -> np.ndarray:
    """T(z) = min(1, z/δ, (h − z)/δ), clipped to [0, 1]; 1 for δ = 0 (module docstring).

    Parameters
    ----------
    z : array_like
        Heights, µm (0 and h are the ends of the slipping side: the plates, or the plate and a tip).
    depth : float
        h, µm: the top end (the depth, or a capped cylinder's height L).
    delta : float
        δ, µm (≥ 0).

    Returns
    -------
    ndarray
    """
    z = np.asarray(z, dtype=float)
    if delta <= 0.0:
        return np.ones_like(z)
    return np.clip(np.minimum(z, depth - z) / delta, 0.0, 1.0)


def cilia_boundary(cs: CavitySurface, taper: float) -> np.ndarray:
    """(N, 3) boundary velocity b_c (U_C = 1): the slip on every ciliated cylinder, zero elsewhere.

    Parameters
    ----------
    cs : CavitySurface
        The discretised cavity.
    taper : float
        δ of :func:`slip_taper`, µm.

    Returns
    -------
    (N, 3) ndarray
        Velocity per unit U_C.
    """
    x = cs.surface.force_points
    b = np.zeros_like(x)
    for part in cs.parts:
        if part.kind != "cylinder":
            continue
        ob = cs.geometry.obstacle(part.source)
        if ob.slip is None:
            continue
        p = x[part.force]
        theta = np.arctan2(p[:, 1] - ob.centre[1], p[:, 0] - ob.centre[0])
        if ob.slip.law == "cilia":
            speed = slip_profile(theta, ob.slip.zero_angle)
        else:  # a table against arclength from start_angle, periodic with the perimeter (as in 2D)
            s = np.mod(theta - ob.slip.start_angle, 2.0 * np.pi) * ob.radius
            speed = np.interp(np.mod(s, ob.perimeter), ob.slip.s, ob.slip.u, period=ob.perimeter)
        speed = speed * slip_taper(p[:, 2], cs.cylinder_top, taper)
        b[part.force] = speed[:, None] * np.c_[-np.sin(theta), np.cos(theta), np.zeros(len(p))]
    return b


def _profile_2d(inlet, s: np.ndarray) -> np.ndarray:
    """The 2D profile across an inlet at U_B = 1 (without its scale), s from its midpoint, µm."""
    w = inlet.length
    if inlet.profile == "poiseuille":
        return 1.0 - (2.0 * s / w) ** 2
    if inlet.profile == "plug":
        return np.ones_like(s)
    xi, tab = inlet.profile
    return np.interp(2.0 * s / w, xi, tab)


def inlet_velocity(inlet, s, z, depth: float) -> np.ndarray:
    """The inflow speed of one inlet at U_B = 1, a = 1 (module docstring).

    Parameters
    ----------
    inlet : squidflow.geometry.layout.Inlet
        The 2D inlet (width W, profile, scale).
    s : array_like
        Position along the inlet from its midpoint, µm (|s| ≤ W/2).
    z : array_like
        Height, µm (0 ≤ z ≤ h).
    depth : float
        h, µm.

    Returns
    -------
    ndarray
        The speed along the inward normal, µm/s per µm/s of U_B; its integral over the
        W × h rectangle is h · q_2D.
    """
    s, z = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(z, dtype=float))
    w, h = inlet.length, depth
    target = h * inlet_flux(inlet, 1.0)
    if inlet.profile == "poiseuille":
        shape = exact.duct_velocity(s, z - 0.5 * h, 0.5 * w, 0.5 * h)
        return target / exact.duct_flux(0.5 * w, 0.5 * h) * shape
    zeta = (z - 0.5 * h) / h
    return inlet.scale * _profile_2d(inlet, s) * 1.5 * (1.0 - 4.0 * zeta ** 2)


def inlet_boundary(cs: CavitySurface) -> np.ndarray:
    """(N, 3) boundary velocity b_b (U_B = 1, a = 1): every inlet's 3D profile along its inward normal.

    Parameters
    ----------
    cs : CavitySurface
        The discretised cavity.

    Returns
    -------
    (N, 3) ndarray
        Velocity per unit U_B; zero off the inlets.
    """
    x = cs.surface.force_points
    b = np.zeros_like(x)
    inlets = {i.name: i for i in cs.geometry.layout.inlets}
    for part in cs.parts:
        if part.kind != "inlet":
            continue
        inlet = inlets[part.source]
        t = (inlet.b - inlet.a) / inlet.length
        mid = 0.5 * (inlet.a + inlet.b)
        p = x[part.force]
        s = (p[:, 0] - mid[0]) * t[0] + (p[:, 1] - mid[1]) * t[1]
        u = inlet_velocity(inlet, s, p[:, 2], cs.depth)
        normal = np.array([-t[1], t[0], 0.0]) + 0.0
        b[part.force] = u[:, None] * normal
    return b


def inlet_flux_3d(cs: CavitySurface) -> float:
    """The total inflow h · Σ q_2D at U_B = 1, a = 1 (the matching rule), µm³/s.

    Parameters
    ----------
    cs : CavitySurface

    Returns
    -------
    float
    """
    return cs.depth * sum(inlet_flux(i, 1.0) for i in cs.geometry.layout.inlets)
