"""Compiled Dormand–Prince 5(4) transport of bacteria in the 3D cavity (MODEL.md §4–§5, §15).

    dx/dt = U_C v_c(x) + U_B a(t) v_b(x) + p(x),   a(t) = ½(1 + cos w t),   x = (x, y, z)

with v_c, v_b the tricubic interpolants of :mod:`squidflow.flow3d.grid` and p the §4 contact push
k (reach − distance) n̂ (positive part), summed over three kinds of surface:

* the cylinders: distance d to the axis in (x, y), push k (R + R_p − d) radially when d < R + R_p
  (the nearest cylinder in (x, y), as in 2D).  A capped cylinder of height L (``heights``; inf: it
  spans the depth) is the solid d ≤ R, 0 ≤ z ≤ L: below its cap's plane the push is radial as above,
  except inside the solid nearer the cap than the side (L − z < R − d), where it is k (R_p + L − z) up;
  above the cap's plane (z ≥ L) it is k (R_p − D) along the outward normal, D the distance to the solid
  (z − L over the cap, the distance to its rim beside it), when D < R_p;
* the plates z = 0 and z = h: push k (R_p − z) up when z < R_p, k (z − h + R_p) down when z > h − R_p;
* the side walls (wall segments × [0, h]): s the signed distance to the nearest segment in (x, y),
  positive on the fluid's side; push k (R_p − s) along the segment's normal into the fluid when s < R_p.

The step control, the initial step and the dense output are those of the 2D integrator
(:mod:`squidflow.transport.integrator`) on three components.  The critical zone is the points within
``metrics.zone_margin`` of an appendage's surface.  When every zone cylinder spans the depth that
distance depends on (x, y) only, so its entry and exit times are found by the 2D
:func:`~squidflow.transport.integrator.zone_step` on the (x, y) rows of the dense output.  With capped
cylinders it is the 3D distance to the solid d ≤ R, z ≤ L: g = min over the zone's cylinders of
√(max(d − R, 0)² + max(z − L, 0)²) − margin (:func:`zone_value3`; for z ≤ L the 2D rule), and
:func:`zone_step3d` finds its sign changes on the three rows of the dense output with the 2D rule's
sampling, refinement and Illinois method (g is 1-Lipschitz in 3D as the 2D g is in the plane).

A bacterium whose accepted position leaves the inner box (the grid's (x, y) box shrunk by ``stop_inset``
on each side) is stopped there: its position is held for the rest of the horizon (status ``LEFT``).

Status codes: 0 ok, 1 step budget exhausted, 2 non-finite state, 3 step size underflow, 4 left the box.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..flow3d.grid import velocity_at
from ..transport.dopri5 import A, B, C, E, MAX_FACTOR, MIN_FACTOR, P, SAFETY
from ..transport.integrator import MAX_DEPTH, N_SUB, ROOT_TOL, close_stay, zone_event, zone_step, zone_value

OK, MAX_STEPS, NON_FINITE, STEP_UNDERFLOW, LEFT = 0, 1, 2, 3, 4
STATUS_TEXT = {OK: "ok", MAX_STEPS: "step budget exhausted", NON_FINITE: "non-finite state",
               STEP_UNDERFLOW: "step size underflow", LEFT: "left the grid's box"}
HORIZON_SLACK = 1e-9


@nb.njit(cache=True)
def contact3d(x, y, z, k, centres, radii, heights, r_p, depth, segs, normals):
    """The §4 push p(x) from the cylinders (``radii`` R + R_p, ``heights`` L, inf for one spanning the
    depth), the plates and the side walls (module docstring), µm/s."""
    px = 0.0
    py = 0.0
    pz = 0.0
    if centres.shape[0] > 0:
        best = 0
        bp = 1e300
        bd2 = 0.0
        for m in range(centres.shape[0]):
            dx = x - centres[m, 0]
            dy = y - centres[m, 1]
            d2 = dx * dx + dy * dy
            p = d2 - radii[m] * radii[m]
            if p < bp:
                bp = p
                bd2 = d2
                best = m
        d = math.sqrt(bd2)
        r = radii[best]
        top = heights[best]
        if z >= top:  # above a capped cylinder's tip: along the normal of the nearest point of the solid
            r0 = r - r_p
            if d <= r0:
                gap = z - top
                if gap < r_p:
                    pz += k * (r_p - gap)
            else:
                dr = d - r0
                dz = z - top
                gap = math.sqrt(dr * dr + dz * dz)
                if gap < r_p and gap > 0.0:
                    f = k * (r_p - gap) / gap
                    px += f * dr * (x - centres[best, 0]) / d
                    py += f * dr * (y - centres[best, 1]) / d
                    pz += f * dz
        elif d < r and d > 0.0:
            r0 = r - r_p
            if d < r0 and top - z < r0 - d:  # inside the solid, nearer its cap than its side
                pz += k * (r_p + top - z)
            else:
                s = k * (r - d) / d
                px += s * (x - centres[best, 0])
                py += s * (y - centres[best, 1])
    if z < r_p:
        pz += k * (r_p - z)
    elif z > depth - r_p:
        pz -= k * (z - depth + r_p)
    if segs.shape[0] > 0:
        best = 0
        bd2 = 1e300
        bs = 0.0
        for q in range(segs.shape[0]):
            ax = segs[q, 0]
            ay = segs[q, 1]
            ex = segs[q, 2] - ax
            ey = segs[q, 3] - ay
            wx = x - ax
            wy = y - ay
            t = (wx * ex + wy * ey) / (ex * ex + ey * ey)
            t = min(1.0, max(0.0, t))
            dx = wx - t * ex
            dy = wy - t * ey
            d2 = dx * dx + dy * dy
            if d2 < bd2:
                bd2 = d2
                best = q
                side = dx * normals[q, 0] + dy * normals[q, 1]
                bs = math.sqrt(d2) if side >= 0.0 else -math.sqrt(d2)
        if bs < r_p:
            f = k * (r_p - bs)
            px += f * normals[best, 0]
            py += f * normals[best, 1]
    return px, py, pz


@nb.njit(cache=True)
def rhs3d(t, x, y, z, U_B, U_C, w, origin, step, values, k, centres, radii, heights, r_p, depth, segs, normals):
    """dx/dt at one bacterium; the last value: whether (x, y) is inside the grid's box."""
    wb = U_B * 0.5 * (1.0 + math.cos(w * t))
    ux, uy, uz, ok = velocity_at(x, y, z, U_C, wb, origin, step, values)
    px, py, pz = contact3d(x, y, z, k, centres, radii, heights, r_p, depth, segs, normals)
    return ux + px, uy + py, uz + pz, ok


@nb.njit(cache=True)
def rhs3d_call(t, x, y, z, U_B, U_C, w, origin, step, values, k, centres, radii, heights, r_p, depth, segs, normals):
    """:func:`rhs3d` as a called function (the cold paths; the tests' reference right-hand side)."""
    return rhs3d(t, x, y, z, U_B, U_C, w, origin, step, values, k, centres, radii, heights, r_p, depth, segs, normals)


@nb.njit(inline="always", cache=True)
def _dense3(K, h, Q):
    for d in range(3):
        for j in range(4):
            s = 0.0
            for i in range(7):
                s += K[i, d] * P[i, j]
            Q[d, j] = h * s


@nb.njit(inline="always", cache=True)
def _eval3(x, y, z, Q, th):
    t2 = th * th
    t3 = t2 * th
    t4 = t3 * th
    return (x + Q[0, 0] * th + Q[0, 1] * t2 + Q[0, 2] * t3 + Q[0, 3] * t4,
            y + Q[1, 0] * th + Q[1, 1] * t2 + Q[1, 2] * t3 + Q[1, 3] * t4,
            z + Q[2, 0] * th + Q[2, 1] * t2 + Q[2, 2] * t3 + Q[2, 3] * t4)


class ZoneTips(NamedTuple):
    """The critical zone's cylinders as solids for the 3D zone rule (module docstring)."""

    radii: np.ndarray  #: (q,) R of the zone's cylinders (without the margin), µm
    heights: np.ndarray  #: (q,) their tips' heights L, µm; inf for a cylinder spanning the depth
    margin: float  #: ``metrics.zone_margin``, µm


@nb.njit(inline="always", cache=True)
def zone_value3(x, y, z, centres, radii, heights, margin):
    """g = min over the cylinders of the distance to the solid d ≤ R, z ≤ L, minus the margin (≤ 0: in the
    zone): √(max(d − R, 0)² + max(z − L, 0)²) − margin."""
    g = 1e300
    for m in range(centres.shape[0]):
        dr = math.sqrt((x - centres[m, 0]) ** 2 + (y - centres[m, 1]) ** 2) - radii[m]
        if dr < 0.0:
            dr = 0.0
        dz = z - heights[m]
        if dz < 0.0:
            dz = 0.0
        gm = math.sqrt(dr * dr + dz * dz) - margin
        if gm < g:
            g = gm
    return g


@nb.njit(cache=True)
def _crossing3(x0, y0, z0, Q, th_a, g_a, th_b, g_b, centres, tips):
    """θ ∈ (th_a, th_b] where the 3D zone's g changes sign (Illinois method on the dense output)."""
    side = 0
    for _ in range(100):
        th = (th_a * g_b - th_b * g_a) / (g_b - g_a)
        if not (th > th_a and th < th_b):
            th = 0.5 * (th_a + th_b)
        x, y, z = _eval3(x0, y0, z0, Q, th)
        gm = zone_value3(x, y, z, centres, tips.radii, tips.heights, tips.margin)
        if (gm > 0.0) == (g_b > 0.0):
            th_b, g_b = th, gm
            if side == -1:
                g_a *= 0.5
            side = -1
        else:
            th_a, g_a = th, gm
            if side == 1:
                g_b *= 0.5
            side = 1
        if th_b - th_a < ROOT_TOL:
            break
    return th_b


@nb.njit(cache=True)
def zone_step3d(x, y, z, xn, yn, zn, Q, t, h, gz, t_entry, total, longest, n_ev, ev_out, centres, tips):
    """Crossings of the 3D zone (:func:`zone_value3`) within one accepted step [t, t + h] from its dense output.

    The 2D :func:`~squidflow.transport.integrator.zone_step` in three coordinates: ``N_SUB`` pieces, a piece
    whose 3D chord is at least half of |g_a| + |g_b| cut again into ``N_SUB`` down to ``MAX_DEPTH`` levels,
    sign changes at the finest pieces refined by the Illinois method, pieces visited in time order.
    ``gz`` is g at the step start.  Returns (g at the step end, entry time of the current stay, total,
    longest, event count)."""
    st = np.empty((4 * MAX_DEPTH + 8, 11))  # (θa, ga, xa, ya, za, θb, gb, xb, yb, zb, depth)
    top = 0
    pts = np.empty((N_SUB + 1, 4))
    pts[0, 0] = x
    pts[0, 1] = y
    pts[0, 2] = z
    pts[0, 3] = gz
    for q in range(1, N_SUB + 1):
        if q == N_SUB:
            xq, yq, zq = xn, yn, zn
        else:
            xq, yq, zq = _eval3(x, y, z, Q, q / N_SUB)
        pts[q, 0] = xq
        pts[q, 1] = yq
        pts[q, 2] = zq
        pts[q, 3] = zone_value3(xq, yq, zq, centres, tips.radii, tips.heights, tips.margin)
    for q in range(N_SUB, 0, -1):
        st[top, 0] = (q - 1) / N_SUB
        st[top, 1] = pts[q - 1, 3]
        st[top, 2] = pts[q - 1, 0]
        st[top, 3] = pts[q - 1, 1]
        st[top, 4] = pts[q - 1, 2]
        st[top, 5] = q / N_SUB
        st[top, 6] = pts[q, 3]
        st[top, 7] = pts[q, 0]
        st[top, 8] = pts[q, 1]
        st[top, 9] = pts[q, 2]
        st[top, 10] = 1.0
        top += 1
    while top > 0:
        top -= 1
        tha = st[top, 0]
        ga = st[top, 1]
        xa = st[top, 2]
        ya = st[top, 3]
        za = st[top, 4]
        thb = st[top, 5]
        gb = st[top, 6]
        xb = st[top, 7]
        yb = st[top, 8]
        zb = st[top, 9]
        depth = int(st[top, 10])
        chord = math.sqrt((xb - xa) ** 2 + (yb - ya) ** 2 + (zb - za) ** 2)
        if depth < MAX_DEPTH and chord >= 0.5 * (abs(ga) + abs(gb)):
            prev = (tha, ga, xa, ya, za)
            for q in range(1, N_SUB + 1):
                thq = tha + (thb - tha) * q / N_SUB
                if q == N_SUB:
                    xq, yq, zq, gq = xb, yb, zb, gb
                else:
                    xq, yq, zq = _eval3(x, y, z, Q, thq)
                    gq = zone_value3(xq, yq, zq, centres, tips.radii, tips.heights, tips.margin)
                row = top + N_SUB - q  # child q spans (prev, q); pushed so that child 1 is popped first
                st[row, 0] = prev[0]
                st[row, 1] = prev[1]
                st[row, 2] = prev[2]
                st[row, 3] = prev[3]
                st[row, 4] = prev[4]
                st[row, 5] = thq
                st[row, 6] = gq
                st[row, 7] = xq
                st[row, 8] = yq
                st[row, 9] = zq
                st[row, 10] = depth + 1.0
                prev = (thq, gq, xq, yq, zq)
            top += N_SUB
            continue
        if (gb <= 0.0) != (ga <= 0.0):
            thc = _crossing3(x, y, z, Q, tha, ga, thb, gb, centres, tips)
            t_entry, total, longest, n_ev = zone_event(t + thc * h, gb <= 0.0, t_entry, total, longest, n_ev,
                                                       ev_out)
    return pts[N_SUB, 3], t_entry, total, longest, n_ev


@nb.njit(cache=True)
def integrate_one3d(x0, y0, z0, T, U_B, U_C, w, origin, step, values, k, centres, radii, heights, r_p, depth,
                    segs, normals, box, rtol, atol, max_steps, metrics, tips, pos_out, ev_out):
    """One bacterium over [0, T]; positions at ``metrics.sample_t`` into ``pos_out`` (m, 3), zone entry/exit
    times into ``ev_out``.  ``box`` (4,): x_min, x_max, y_min, y_max of the inner box; ``tips``: the zone's
    cylinders' :class:`ZoneTips` (the 3D zone when one of them is capped, else the 2D rule).

    Returns (total, longest, t_end, n_steps, n_events, status)."""
    sample_t = metrics.sample_t
    K = np.empty((7, 3))
    Q = np.empty((3, 4))
    Q2 = np.empty((2, 4))
    t = 0.0
    x = x0
    y = y0
    z = z0
    fx, fy, fz, _ = rhs3d_call(t, x, y, z, U_B, U_C, w, origin, step, values, k, centres, radii, heights, r_p,
                               depth, segs, normals)
    # initial step (Hairer, Nørsett & Wanner II.4), as in 2D
    sx = atol + rtol * abs(x)
    sy = atol + rtol * abs(y)
    sz = atol + rtol * abs(z)
    d0 = math.sqrt(((x / sx) ** 2 + (y / sy) ** 2 + (z / sz) ** 2) / 3.0)
    d1 = math.sqrt(((fx / sx) ** 2 + (fy / sy) ** 2 + (fz / sz) ** 2) / 3.0)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, T)
    f1x, f1y, f1z, _ = rhs3d_call(t + h0, x + h0 * fx, y + h0 * fy, z + h0 * fz, U_B, U_C, w, origin, step,
                                  values, k, centres, radii, heights, r_p, depth, segs, normals)
    d2 = math.sqrt((((f1x - fx) / sx) ** 2 + ((f1y - fy) / sy) ** 2 + ((f1z - fz) / sz) ** 2) / 3.0) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    h = min(100.0 * h0, h1, T)

    total = 0.0
    longest = 0.0
    capped = False
    for q in range(tips.heights.shape[0]):
        if math.isfinite(tips.heights[q]):
            capped = True
    if capped:
        gz = zone_value3(x, y, z, metrics.zone_centres, tips.radii, tips.heights, tips.margin)
    else:
        gz = zone_value(x, y, metrics)
    t_entry = 0.0
    n_ev = 0
    if gz <= 0.0:
        if n_ev < ev_out.shape[0]:
            ev_out[n_ev] = 0.0
        n_ev += 1
    m = sample_t.shape[0]
    js = 0
    n_steps = 0
    status = OK
    K[0, 0] = fx
    K[0, 1] = fy
    K[0, 2] = fz
    while t < T:
        if not (x >= box[0] and x <= box[1] and y >= box[2] and y <= box[3]):
            status = LEFT
            break
        if n_steps >= max_steps:
            status = MAX_STEPS
            break
        if h < 1e-14 * max(1.0, abs(t)):
            status = STEP_UNDERFLOW
            break
        last = False
        if t + h >= T:
            h = T - t
            last = True
        finite = True
        for s in range(1, 7):
            xs = x
            ys = y
            zs = z
            if s < 6:
                for j in range(s):
                    xs += h * A[s, j] * K[j, 0]
                    ys += h * A[s, j] * K[j, 1]
                    zs += h * A[s, j] * K[j, 2]
                ts = t + C[s] * h
            else:
                for j in range(6):
                    xs += h * B[j] * K[j, 0]
                    ys += h * B[j] * K[j, 1]
                    zs += h * B[j] * K[j, 2]
                if not (math.isfinite(xs) and math.isfinite(ys) and math.isfinite(zs)):
                    finite = False
                    break
                ts = t + h
            K[s, 0], K[s, 1], K[s, 2], _ = rhs3d(ts, xs, ys, zs, U_B, U_C, w, origin, step, values, k, centres,
                                                 radii, heights, r_p, depth, segs, normals)
        if not finite:
            status = NON_FINITE
            break
        xn = xs
        yn = ys
        zn = zs
        ex = 0.0
        ey = 0.0
        ez = 0.0
        for j in range(7):
            ex += E[j] * K[j, 0]
            ey += E[j] * K[j, 1]
            ez += E[j] * K[j, 2]
        ex *= h
        ey *= h
        ez *= h
        sx = atol + rtol * max(abs(x), abs(xn))
        sy = atol + rtol * max(abs(y), abs(yn))
        sz = atol + rtol * max(abs(z), abs(zn))
        err = math.sqrt(((ex / sx) ** 2 + (ey / sy) ** 2 + (ez / sz) ** 2) / 3.0)
        n_steps += 1
        if not math.isfinite(err):
            status = NON_FINITE
            break
        if err > 1.0:
            h *= max(MIN_FACTOR, SAFETY * err ** -0.2)
            continue
        t_new = T if last else t + h
        _dense3(K, h, Q)
        if capped:
            gz, t_entry, total, longest, n_ev = zone_step3d(x, y, z, xn, yn, zn, Q, t, h, gz, t_entry, total,
                                                            longest, n_ev, ev_out, metrics.zone_centres, tips)
        else:
            for d in range(2):
                for j in range(4):
                    Q2[d, j] = Q[d, j]
            gz, t_entry, total, longest, n_ev = zone_step(x, y, xn, yn, Q2, t, h, gz, t_entry, total, longest,
                                                          n_ev, ev_out, metrics)
        t_lim = t_new + HORIZON_SLACK * max(1.0, T) if last else t_new
        while js < m and sample_t[js] <= t_lim:
            th = min(1.0, max(0.0, (sample_t[js] - t) / h))
            pos_out[js, 0], pos_out[js, 1], pos_out[js, 2] = _eval3(x, y, z, Q, th)
            js += 1
        t = t_new
        x = xn
        y = yn
        z = zn
        K[0, 0] = K[6, 0]
        K[0, 1] = K[6, 1]
        K[0, 2] = K[6, 2]
        fac = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** -0.2)
        h *= fac
    if status == LEFT:  # held where it stopped for the rest of the horizon
        while js < m:
            pos_out[js, 0] = x
            pos_out[js, 1] = y
            pos_out[js, 2] = z
            js += 1
        t = T
    if gz <= 0.0:  # a stay still running at the end counts up to it
        total, longest = close_stay(t, t_entry, total, longest)
    return total, longest, t, n_steps, n_ev, status


@nb.njit(cache=True)
def integrate3d(starts, T, U_B, U_C, w, origin, step, values, k, centres, radii, heights, r_p, depth, segs, normals,
                box, rtol, atol, max_steps, metrics, tips, pos_out, ev_out, res_f, res_i):
    """Every bacterium of ``starts`` (n, 3) in turn, each with its own step control (one thread: a run on the
    slot takes hundredths of a second; the compile is what costs).

    ``res_f`` (n, 3) gets total, longest, t_end; ``res_i`` (n, 3) the step count, the event count and
    the status; ``pos_out`` (n, m, 3), ``ev_out`` (n, n_ev)."""
    for q in range(starts.shape[0]):
        r = integrate_one3d(starts[q, 0], starts[q, 1], starts[q, 2], T, U_B, U_C, w, origin, step, values, k,
                            centres, radii, heights, r_p, depth, segs, normals, box, rtol, atol, max_steps,
                            metrics, tips, pos_out[q], ev_out[q])
        res_f[q, 0] = r[0]
        res_f[q, 1] = r[1]
        res_f[q, 2] = r[2]
        res_i[q, 0] = r[3]
        res_i[q, 1] = r[4]
        res_i[q, 2] = r[5]
