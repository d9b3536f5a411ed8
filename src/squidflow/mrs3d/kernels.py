"""Compiled (numba, parallel) 3-D regularised-Stokeslet kernels (MODEL.md §15).

The blob of Cortez, Fauci & Medovikov (2005, Phys. Fluids 17:031504),
φ_ε = 15ε⁴ / (8π (r² + ε²)^{7/2}), with r = x − x_k, s² = r² + ε² and μ = 1:

    u(x) = (1/8π) Σ_k [ A f_k + B (f_k · r) r ],   A = (r² + 2ε²)/s³,  B = 1/s³
    p(x) = (1/8π) Σ_k (f_k · r) P,                 P = (2r² + 5ε²)/s⁵

Same formulas as the NumPy reference in :mod:`squidflow.mrs3d.reference`; the
tests check that the two agree to 1e-12.  No input checks here: callers
validate at the public boundary (:mod:`squidflow.mrs3d.validate`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_INV8PI = 1.0 / (8.0 * math.pi)


@nb.njit(inline="always", cache=True)
def stokeslet_coefficients(r2, eps):
    """A = (r² + 2ε²)/s³ and B = 1/s³ at squared distance ``r2`` (without the 1/8π)."""
    e2 = eps * eps
    s2 = r2 + e2
    B = 1.0 / (s2 * math.sqrt(s2))
    return (r2 + 2.0 * e2) * B, B


@nb.njit(inline="always", cache=True)
def pressure_coefficient(r2, eps):
    """P = (2r² + 5ε²)/s⁵ at squared distance ``r2`` (without the 1/8π)."""
    e2 = eps * eps
    s2 = r2 + e2
    return (2.0 * r2 + 5.0 * e2) / (s2 * s2 * math.sqrt(s2))


@nb.njit(parallel=True, nogil=True, cache=True)
def velocity_sum(targets, sources, forces, eps):
    """(M, 3) velocities at ``targets`` of the point forces ``forces`` (N, 3) at ``sources`` (N, 3)."""
    m = targets.shape[0]
    n = sources.shape[0]
    out = np.empty((m, 3))
    for j in nb.prange(m):
        x = targets[j, 0]
        y = targets[j, 1]
        z = targets[j, 2]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for i in range(n):
            dx = x - sources[i, 0]
            dy = y - sources[i, 1]
            dz = z - sources[i, 2]
            A, B = stokeslet_coefficients(dx * dx + dy * dy + dz * dz, eps)
            fx = forces[i, 0]
            fy = forces[i, 1]
            fz = forces[i, 2]
            fd = B * (fx * dx + fy * dy + fz * dz)
            ux += A * fx + fd * dx
            uy += A * fy + fd * dy
            uz += A * fz + fd * dz
        out[j, 0] = ux * _INV8PI
        out[j, 1] = uy * _INV8PI
        out[j, 2] = uz * _INV8PI
    return out


@nb.njit(parallel=True, cache=True)
def pressure_sum(targets, sources, forces, eps):
    """(M,) pressures at ``targets`` of the point forces ``forces`` (N, 3) at ``sources`` (N, 3)."""
    m = targets.shape[0]
    n = sources.shape[0]
    out = np.empty(m)
    for j in nb.prange(m):
        x = targets[j, 0]
        y = targets[j, 1]
        z = targets[j, 2]
        p = 0.0
        for i in range(n):
            dx = x - sources[i, 0]
            dy = y - sources[i, 1]
            dz = z - sources[i, 2]
            P = pressure_coefficient(dx * dx + dy * dy + dz * dz, eps)
            p += (forces[i, 0] * dx + forces[i, 1] * dy + forces[i, 2] * dz) * P
        out[j] = p * _INV8PI
    return out


@nb.njit(parallel=True, cache=True)
def assemble_matrix_f(collocation, quadrature, indptr, data, eps, out):
    """Fill a Fortran-ordered ``out[:3M, :3N]`` with S · (W ⊗ I₃), unknowns interleaved (f_1x, f_1y, f_1z, ...).

    ``W`` is a sparse (Q, N) matrix in compressed-column form: the entries of column n
    are ``data[indptr[n]:indptr[n + 1]]`` and ``quadrature`` holds, in the same order,
    the points of their rows (the caller gathers them so that this loop reads them
    contiguously).  For the nearest-neighbour matrix (:mod:`squidflow.mrs3d.nearest`)
    column n lists the quadrature points whose nearest force point is n, with their
    weights, so that

        out[3m + i, 3n + j] = (1/8π) Σ_{q → n} w_q S_ij(x_m − X_q).

    The loop runs over columns (force points), each writing its three contiguous
    columns of ``out``.
    """
    m = collocation.shape[0]
    n = indptr.shape[0] - 1
    for k in nb.prange(n):
        a = indptr[k]
        b = indptr[k + 1]
        for j in range(m):
            x = collocation[j, 0]
            y = collocation[j, 1]
            z = collocation[j, 2]
            sxx = 0.0
            syy = 0.0
            szz = 0.0
            sxy = 0.0
            sxz = 0.0
            syz = 0.0
            for q in range(a, b):
                dx = x - quadrature[q, 0]
                dy = y - quadrature[q, 1]
                dz = z - quadrature[q, 2]
                A, B = stokeslet_coefficients(dx * dx + dy * dy + dz * dz, eps)
                w = data[q]
                wa = w * A
                wb = w * B
                sxx += wa + wb * dx * dx
                syy += wa + wb * dy * dy
                szz += wa + wb * dz * dz
                sxy += wb * dx * dy
                sxz += wb * dx * dz
                syz += wb * dy * dz
            r = 3 * j
            c = 3 * k
            out[r, c] = sxx * _INV8PI
            out[r + 1, c] = sxy * _INV8PI
            out[r + 2, c] = sxz * _INV8PI
            out[r, c + 1] = sxy * _INV8PI
            out[r + 1, c + 1] = syy * _INV8PI
            out[r + 2, c + 1] = syz * _INV8PI
            out[r, c + 2] = sxz * _INV8PI
            out[r + 1, c + 2] = syz * _INV8PI
            out[r + 2, c + 2] = szz * _INV8PI


@nb.njit(parallel=True, nogil=True, cache=True)
def velocity_sum_cells(targets, quadrature, q_forces, starts, centroids, moments, c_forces, near2, eps):
    """(M, 3F) velocities of F fields of NEAREST forces: cells near a target summed exactly, far ones expanded.

    The quadrature points are ordered cell by cell: cell k (the points whose nearest force point is k)
    holds rows ``starts[k]:starts[k + 1]`` of ``quadrature`` (Q, 3) and ``q_forces`` (Q, 3F), the point
    forces of the F fields side by side.  A cell whose weighted centroid ``centroids[k]`` lies within
    ``sqrt(near2[k])`` of the target is summed point by point.  A farther one acts as its total point
    force F = ``c_forces[k]`` (K, 3F) at its centroid, plus the second-order term of the Taylor series
    about the centroid (the first-order one vanishes there):

        u_i += ½ M_ab ∂_a ∂_b S_ij(r) F_j,   M = Σ w_q δ_q δ_q / Σ w_q  (``moments[k]``: xx, yy, zz, xy, xz, yz)

    with the singular Stokeslet's derivatives (at r ≫ ε the regularised kernel's differ by O(ε²/r²) of
    a term that is itself O(a²/r²) for a cell of size a):

        ½ M:∇∇S F = ½ [F (3 r·Mr/r⁵ − tr M/r³) + 2 MF/r³ − 6 Mr (r·F)/r⁵ − 6 r (r·MF)/r⁵
                       − 3 r (r·F) tr M/r⁵ + 15 r (r·F)(r·Mr)/r⁷].
    """
    m = targets.shape[0]
    n_cells = centroids.shape[0]
    nf = q_forces.shape[1] // 3
    out = np.zeros((m, 3 * nf))
    for j in nb.prange(m):
        x = targets[j, 0]
        y = targets[j, 1]
        z = targets[j, 2]
        acc = np.zeros(3 * nf)
        for k in range(n_cells):
            dx = x - centroids[k, 0]
            dy = y - centroids[k, 1]
            dz = z - centroids[k, 2]
            r2 = dx * dx + dy * dy + dz * dz
            if r2 >= near2[k]:
                A, B = stokeslet_coefficients(r2, eps)
                mxx = moments[k, 0]
                myy = moments[k, 1]
                mzz = moments[k, 2]
                mxy = moments[k, 3]
                mxz = moments[k, 4]
                myz = moments[k, 5]
                tr = mxx + myy + mzz
                # M r and r·M r
                mrx = mxx * dx + mxy * dy + mxz * dz
                mry = mxy * dx + myy * dy + myz * dz
                mrz = mxz * dx + myz * dy + mzz * dz
                rmr = dx * mrx + dy * mry + dz * mrz
                inv_r = 1.0 / math.sqrt(r2)
                i3 = inv_r * inv_r * inv_r
                i5 = i3 * inv_r * inv_r
                i7 = i5 * inv_r * inv_r
                c_f = 1.5 * rmr * i5 - 0.5 * tr * i3
                for f in range(nf):
                    fx = c_forces[k, 3 * f]
                    fy = c_forces[k, 3 * f + 1]
                    fz = c_forces[k, 3 * f + 2]
                    rf = fx * dx + fy * dy + fz * dz
                    fd = B * rf
                    mfx = mxx * fx + mxy * fy + mxz * fz
                    mfy = mxy * fx + myy * fy + myz * fz
                    mfz = mxz * fx + myz * fy + mzz * fz
                    rmf = dx * mfx + dy * mfy + dz * mfz
                    c_r = -3.0 * rmf * i5 - 1.5 * rf * tr * i5 + 7.5 * rf * rmr * i7
                    c_m = -3.0 * rf * i5
                    acc[3 * f] += A * fx + fd * dx + c_f * fx + mfx * i3 + c_m * mrx + c_r * dx
                    acc[3 * f + 1] += A * fy + fd * dy + c_f * fy + mfy * i3 + c_m * mry + c_r * dy
                    acc[3 * f + 2] += A * fz + fd * dz + c_f * fz + mfz * i3 + c_m * mrz + c_r * dz
            else:
                for i in range(starts[k], starts[k + 1]):
                    dx = x - quadrature[i, 0]
                    dy = y - quadrature[i, 1]
                    dz = z - quadrature[i, 2]
                    A, B = stokeslet_coefficients(dx * dx + dy * dy + dz * dz, eps)
                    for f in range(nf):
                        fx = q_forces[i, 3 * f]
                        fy = q_forces[i, 3 * f + 1]
                        fz = q_forces[i, 3 * f + 2]
                        fd = B * (fx * dx + fy * dy + fz * dz)
                        acc[3 * f] += A * fx + fd * dx
                        acc[3 * f + 1] += A * fy + fd * dy
                        acc[3 * f + 2] += A * fz + fd * dz
        for c in range(3 * nf):
            out[j, c] = acc[c] * _INV8PI
    return out
