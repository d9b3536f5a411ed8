"""MRS against exact 2-D Stokes solutions (Cortez 2001 §3) and the free solve.

Exact solutions (μ = 1, f = force on the fluid, S = (1/4π)[−ln r I + x xᵀ/r²]):

* Translating cylinder, radius a, velocity U.  Outside,
      u = S(x) f − (a²/4)(1/2π)[−f/r² + 2 (f·x) x / r⁴],
  a Stokeslet plus a potential dipole (a²/8π)∇((f·x)/r²), which is harmonic, so
  u solves Stokes with p = (1/2π)(f·x)/r².  On r = a the Stokeslet gives
  (1/4π)[−ln a f + (f·x̂)x̂] and the dipole (1/8π)f − (1/4π)(f·x̂)x̂: the sum is
  U = (1/4π)(1/2 − ln a) f, uniform, so f = 4πU/(1/2 − ln a).  Inside, the
  single layer of a uniform density on a circle is the constant U.

* Tangential force density g = γ sin(nθ) t̂ on the unit circle (Cortez 2001's
  second example: γ = 2, n = 3).  Stream function ψ = F(r) sin nθ, with
  u_r = (1/r)∂ψ/∂θ = (n/r) F cos nθ, u_θ = −∂ψ/∂r = −F′ sin nθ,
      F = A rⁿ + B rⁿ⁺² (r < 1),   F = C r⁻ⁿ + D r²⁻ⁿ (r > 1),
  and pressure p = 4(n+1)B rⁿ cos nθ inside, 4(n−1)D r⁻ⁿ cos nθ outside (from
  ∂p/∂r = −(1/r)∂ω/∂θ, ω = −Δψ).  At r = 1: u continuous (F, F′ continuous);
  the jump [σ n] = −g gives [σ_rr] = 0 ⇒ (n−1)D = (n+1)B and, since
  σ_rθ = −(F″ − F′/r + n²F/r²) sin nθ, [F″] = γ.  For n = 3, γ = 2:
      A = 1/24, B = −1/16, C = 5/48, D = −1/8.
  The test checks this against a fine trapezoid quadrature of the singular
  Stokeslet before using it.
"""

from __future__ import annotations

import numpy as np
import pytest

import squidflow.mrs as mrs
from squidflow.mrs.system import system_matrix


def _circle(n, a=1.0, centre=(0.0, 0.0)):
    th = 2 * np.pi * np.arange(n) / n
    return th, np.c_[centre[0] + a * np.cos(th), centre[1] + a * np.sin(th)]


def _ring(r_min, r_max, n_r, n_th, phase=0.13):
    r, th = np.meshgrid(np.linspace(r_min, r_max, n_r),
                        np.linspace(0, 2 * np.pi, n_th, endpoint=False) + phase)
    return np.c_[(r * np.cos(th)).ravel(), (r * np.sin(th)).ravel()]


def _order(errors):
    """Observed orders log2(e_k / e_{k+1}) for N doubling, and the least-squares slope."""
    e = np.asarray(errors)
    steps = np.log2(e[:-1] / e[1:])
    slope = -np.polyfit(np.arange(len(e)), np.log2(e), 1)[0]
    return steps, slope


# ---------------------------------------------------------------------------
# translating cylinder
# ---------------------------------------------------------------------------

A_CYL = 0.25
U_CYL = np.array([1.0, 0.0])
F_CYL = 4 * np.pi * U_CYL / (0.5 - np.log(A_CYL))


def _cylinder_exact(x, a=A_CYL, f=F_CYL):
    r2 = np.einsum("ij,ij->i", x, x)
    fx = x @ f
    stokeslet = (-0.5 * np.log(r2)[:, None] * f + (fx / r2)[:, None] * x) / (4 * np.pi)
    dipole = -(a * a / 4) / (2 * np.pi) * (-f / r2[:, None] + 2 * (fx / r2**2)[:, None] * x)
    return stokeslet + dipole


def test_cylinder_exact_solution_is_consistent():
    """The exact formula itself: velocity U on r = a and divergence free outside."""
    _, bnd = _circle(16, A_CYL)
    np.testing.assert_allclose(_cylinder_exact(bnd), np.tile(U_CYL, (16, 1)), atol=1e-14)
    x = _ring(1.5 * A_CYL, 3 * A_CYL, 3, 8)
    h = 1e-4
    div = ((_cylinder_exact(x + [h, 0]) - _cylinder_exact(x - [h, 0]))[:, 0]
           + (_cylinder_exact(x + [0, h]) - _cylinder_exact(x - [0, h]))[:, 1]) / (2 * h)
    assert np.abs(div).max() < 1e-6


def test_translating_cylinder_converges():
    """N = 32 … 256 points, ε = ds/2 (the ratio the `paper` preset uses, ε = h/2).

    Measured max |u − u_exact| on 2a ≤ r ≤ 4a (|U| = 1): 1.30e-2, 6.01e-3,
    2.87e-3, 1.40e-3 (orders 1.12, 1.07, 1.04, LSQ 1.07: first order, the O(ε)
    error of the MRS next to a boundary, decreasing to 1 from above); relative
    error of Σ f_i: 1.75e-2, 8.2e-3, 4.0e-3, 1.9e-3 (orders 1.09, 1.05, 1.03);
    interior |u − U| for r ≤ a/2: 1.65e-2 … 2.4e-3 (orders 0.89, 0.94, 0.97,
    rising to 1 from below, hence the looser 0.85 there).  Bounds: the last
    errors with a margin of ~2, orders ≥ 1.0 (outside), ≥ 0.9 (force).
    """
    Ns = [32, 64, 128, 256]
    x_out = _ring(2 * A_CYL, 4 * A_CYL, 5, 24)
    x_in = _ring(0.1 * A_CYL, 0.5 * A_CYL, 3, 12)
    u_out = _cylinder_exact(x_out)
    err_out, err_in, err_force = [], [], []
    for n in Ns:
        _, pts = _circle(n, A_CYL)
        ds = 2 * np.pi * A_CYL / n
        sol = mrs.solve(pts, np.tile(U_CYL, (n, 1)), eps=0.5 * ds)
        assert not sol.translation.any() and sol.rotation == 0.0  # free=False
        # the solve reproduces the boundary data at the collocation points
        np.testing.assert_allclose(sol.velocity(pts), np.tile(U_CYL, (n, 1)), atol=1e-10)
        err_out.append(np.abs(sol.velocity(x_out) - u_out).max())
        err_in.append(np.abs(sol.velocity(x_in) - U_CYL).max())
        err_force.append(np.linalg.norm(sol.forces.sum(axis=0) - F_CYL) / np.linalg.norm(F_CYL))
    steps, slope = _order(err_out)
    assert err_out[-1] < 3e-3
    assert np.all(steps >= 1.0), steps
    assert slope >= 1.0
    # the total force approaches f = 4πU/(1/2 − ln a), also at first order
    fsteps, _ = _order(err_force)
    assert err_force[-1] < 5e-3
    assert np.all(fsteps >= 0.9), fsteps
    # inside, the flow is the rigid translation U
    isteps, _ = _order(err_in)
    assert err_in[-1] < 5e-3
    assert np.all(isteps >= 0.85), isteps


def test_cylinder_is_not_fitted_by_stokeslet_alone():
    """Negative control: without the dipole the 'exact' field is off by ≈ 7e-2 at
    r = 2a, ~23 times the MRS error at N = 128, so the dipole term is really tested."""
    _, pts = _circle(128, A_CYL)
    sol = mrs.solve(pts, np.tile(U_CYL, (128, 1)), eps=0.5 * 2 * np.pi * A_CYL / 128)
    x = _ring(2 * A_CYL, 2 * A_CYL, 1, 24)
    r2 = np.einsum("ij,ij->i", x, x)
    stokeslet = (-0.5 * np.log(r2)[:, None] * F_CYL + ((x @ F_CYL) / r2)[:, None] * x) / (4 * np.pi)
    assert np.abs(sol.velocity(x) - stokeslet).max() > 10 * np.abs(sol.velocity(x) - _cylinder_exact(x)).max()


# ---------------------------------------------------------------------------
# tangential force 2 sin 3θ on the unit circle
# ---------------------------------------------------------------------------

def _sin3_exact(x):
    """Exact velocity of g = 2 sin(3θ) t̂ on the unit circle (module docstring)."""
    r = np.hypot(x[:, 0], x[:, 1])
    th = np.arctan2(x[:, 1], x[:, 0])
    inside = r < 1.0
    ri = np.where(inside, r, 1.0)  # avoid negative powers where unused
    ro = np.where(inside, 1.0, r)
    F = np.where(inside, ri**3 / 24 - ri**5 / 16, 5 / 48 * ro**-3 - 1 / 8 * ro**-1)
    Fp = np.where(inside, ri**2 / 8 - 5 * ri**4 / 16, -15 / 48 * ro**-4 + 1 / 8 * ro**-2)
    ur = 3 * F / r * np.cos(3 * th)
    ut = -Fp * np.sin(3 * th)
    return np.c_[ur * np.cos(th) - ut * np.sin(th), ur * np.sin(th) + ut * np.cos(th)]


def _sin3_forces(th, ds):
    return (2 * np.sin(3 * th))[:, None] * np.c_[-np.sin(th), np.cos(th)] * ds


def _singular_quadrature(x, m):
    """Trapezoid rule with m nodes for ∫ S(x − y) g(y) ds_y on the unit circle,
    singular Stokeslet; spectrally accurate for x off the circle."""
    th, y = _circle(m)
    g = _sin3_forces(th, 2 * np.pi / m)
    d = x[:, None, :] - y[None]
    r2 = np.einsum("mnk,mnk->mn", d, d)
    fd = np.einsum("mnk,nk->mn", d, g)
    u = -0.5 * np.log(r2)[..., None] * g[None] + (fd / r2)[..., None] * d
    return u.sum(axis=1) / (4 * np.pi)


def _sin3_targets(rng):
    r = np.r_[rng.uniform(0.2, 0.7, 15), rng.uniform(1.4, 3.0, 15)]
    th = rng.uniform(0, 2 * np.pi, 30)
    return np.c_[r * np.cos(th), r * np.sin(th)]


def test_sin3_exact_formula_matches_quadrature(rng):
    x = _sin3_targets(rng)
    exact = _sin3_exact(x)
    assert np.abs(exact).max() > 1e-2  # non-trivial field
    assert np.abs(_singular_quadrature(x, 2048) - exact).max() < 1e-13
    # and the quadrature is converged (not an accident of one m)
    assert np.abs(_singular_quadrature(x, 1024) - exact).max() < 1e-13


@pytest.mark.parametrize("blob", ["cortez2001", "cortez-common"])
def test_sin3_mrs_converges(rng, blob):
    """f_k = g(θ_k) ds with ε = ds/2, N = 32 … 256.  Far from the circle the
    trapezoid rule is spectrally accurate, so the error is the regularisation
    error, O(ε²) (cf. the far-field test).  Measured max errors relative to
    max|u| ≈ 0.089 over these targets, N = 32 → 256:
      cortez2001    inside (0.2 ≤ r ≤ 0.7) 4.9e-2 → 1.0e-3, orders 1.75, 1.86, 1.94
                    outside (1.4 ≤ r ≤ 3)  2.0e-2 → 3.5e-4, orders 1.91, 1.96, 1.98
      cortez-common inside 3.1e-2 → 5.4e-4 (1.89 … 1.99), outside 1.1e-2 → 1.8e-4 (≈ 2.0)
    Bounds: last error < 3e-3, every order ≥ 1.5, LSQ order ≥ 1.7."""
    x = _sin3_targets(rng)
    exact = _sin3_exact(x)
    inside = np.hypot(x[:, 0], x[:, 1]) < 1
    scale = np.abs(exact).max()
    errs = {"in": [], "out": []}
    for n in [32, 64, 128, 256]:
        th, pts = _circle(n)
        ds = 2 * np.pi / n
        u = mrs.velocity(x, pts, _sin3_forces(th, ds), 0.5 * ds, blob=blob)
        d = np.abs(u - exact).max(axis=1) / scale
        errs["in"].append(d[inside].max())
        errs["out"].append(d[~inside].max())
    for where, e in errs.items():
        steps, slope = _order(e)
        assert e[-1] < 3e-3, (where, e)
        assert np.all(steps >= 1.5), (where, steps)
        assert slope >= 1.7, (where, slope)


# ---------------------------------------------------------------------------
# the free solve (zero net force and torque, unknown U0 and Ω)
# ---------------------------------------------------------------------------

def _ellipse(n=80, centre=(0.3, -0.2), axes=(0.3, 0.15), tilt=0.4):
    th = 2 * np.pi * np.arange(n) / n
    p = np.c_[axes[0] * np.cos(th), axes[1] * np.sin(th)]
    c, s = np.cos(tilt), np.sin(tilt)
    return p @ np.array([[c, s], [-s, c]]) + np.asarray(centre)


def _spacing(pts):
    return float(np.linalg.norm(np.diff(np.r_[pts, pts[:1]], axis=0), axis=1).mean())


@pytest.mark.parametrize("blob", ["cortez2001", "cortez-common"])
def test_free_solve_constraints_and_boundary_data(blob):
    pts = _ellipse()
    x, y = pts[:, 0], pts[:, 1]
    u_b = np.c_[np.sin(3 * x) + y**2, np.cos(2 * y) - 0.5 * x]  # has net "force" and "torque"
    sol = mrs.solve(pts, u_b, eps=0.5 * _spacing(pts), blob=blob, free=True)
    f = sol.forces
    fscale = np.abs(f).sum()
    assert fscale > 1.0  # non-trivial forces
    assert np.abs(f.sum(axis=0)).max() <= 1e-10 * fscale
    assert abs(np.sum(x * f[:, 1] - y * f[:, 0])) <= 1e-10 * np.sum(np.hypot(x, y) * np.abs(f).sum(axis=1))
    # the field (with −U0 − Ω(−y, x)) reproduces the boundary velocity
    assert np.abs(sol.velocity(pts) - u_b).max() <= 1e-8 * np.abs(u_b).max()
    # U0 and Ω are really used: the same data are NOT reproduced without them
    plain = mrs.velocity(pts, pts, f, sol.eps, blob=blob)
    assert np.abs(plain - u_b).max() > 1e-3
    assert np.linalg.norm(sol.translation) > 1e-3 and abs(sol.rotation) > 1e-3
    # Solution.velocity is Σ S f − U0 − Ω(−y, x) at arbitrary targets too
    tg = np.array([[2.0, 1.0], [-1.0, 0.5], [0.3, -0.2]])
    manual = (mrs.velocity(tg, pts, f, sol.eps, blob=blob) - sol.translation
              - sol.rotation * np.c_[-tg[:, 1], tg[:, 0]])
    np.testing.assert_allclose(sol.velocity(tg), manual, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("blob", ["cortez2001", "cortez-common"])
def test_free_solve_rigid_motion(blob):
    """Boundary velocity V + w(−y, x): with u = Σ S f − U0 − Ω(−y, x) the exact
    (unique) solution is f = 0, U0 = −V, Ω = −w."""
    pts = _ellipse()
    V = np.array([0.8, -0.35])
    w = 1.7
    u_b = V + w * np.c_[-pts[:, 1], pts[:, 0]]
    sol = mrs.solve(pts, u_b, eps=0.5 * _spacing(pts), blob=blob, free=True)
    # force scale of a non-rigid datum of the same size, for the tolerance
    ref = mrs.solve(pts, u_b, eps=0.5 * _spacing(pts), blob=blob, free=False)
    assert np.abs(sol.forces).max() <= 1e-10 * np.abs(ref.forces).max()
    np.testing.assert_allclose(sol.translation, -V, rtol=0, atol=1e-10)
    assert sol.rotation == pytest.approx(-w, abs=1e-10)
    x = np.array([[3.0, -2.0], [0.0, 0.0]])
    np.testing.assert_allclose(sol.velocity(x), V + w * np.c_[-x[:, 1], x[:, 0]], atol=1e-9)


def test_free_false_allows_net_force():
    """The plain solve (free=False) is different: for a rigid translation it gives
    a non-zero net force (the cylinder's drag), not U0."""
    _, pts = _circle(64, A_CYL)
    sol = mrs.solve(pts, np.tile(U_CYL, (64, 1)), eps=0.5 * 2 * np.pi * A_CYL / 64, free=False)
    assert sol.forces.sum(axis=0)[0] > 0.9 * F_CYL[0]
    assert not sol.translation.any() and sol.rotation == 0.0


def test_factorisation_reuse_and_linearity(rng):
    """One factorisation serves many right-hand sides (MODEL.md §3 'Linearity')."""
    pts = _ellipse(60)
    eps = 0.5 * _spacing(pts)
    fac = mrs.factorise(pts, eps, free=True)
    assert fac.n_unknowns == 2 * 60 + 3
    u1 = rng.normal(size=(60, 2))
    u2 = rng.normal(size=(60, 2))
    s1, s2 = fac.solve(u1), fac.solve(u2)
    s12 = fac.solve(2.0 * u1 - 3.0 * u2)
    np.testing.assert_allclose(s12.forces, 2 * s1.forces - 3 * s2.forces, atol=1e-9 * np.abs(s12.forces).max())
    np.testing.assert_allclose(s12.translation, 2 * s1.translation - 3 * s2.translation, atol=1e-9)
    direct = mrs.solve(pts, u1, eps, free=True)
    np.testing.assert_allclose(direct.forces, s1.forces, rtol=0, atol=1e-12 * np.abs(s1.forces).max())
    # the full linear system is satisfied by the solution vector
    mat = system_matrix(pts, eps, "cortez2001", True)
    vec = np.r_[s1.forces.reshape(-1), s1.translation, s1.rotation]
    rhs = np.r_[u1.reshape(-1), 0.0, 0.0, 0.0]
    assert np.abs(mat @ vec - rhs).max() < 1e-9 * np.abs(u1).max()
