"""The local-expansion evaluator (``flow.evaluator = "local"``): exact near sum, far field by series.

For a flow that only a few parameter sets use (a study's one-off flows) a
precomputed grid does not pay, and the exact sum over every Stokeslet costs
O(N) per point.  This evaluator cuts the plane into square boxes of side L
(``flow.local_box``) and splits the sources of a point in box b in two:

- **near**: the sources in the (2m + 1)² boxes around b (m = ``flow.local_near``),
  summed exactly with the regularised kernel (MODEL.md §3);
- **far**: every other source, at least m L from any point of b.  Their sum is a
  truncated power series in u = z − c (c the centre of b, z = x + i y), built the
  first time a point falls in b and kept (``flow.local_order`` = p terms).

The far series.  With w = z − z_j, F_j = f_x + i f_y and r = |w| ≫ ε the Cortez
(2001) kernel is A = −ln r + ε²/r² − (4/3) ε³/r³ + …, B r² = 1 − 2ε²/r² + 2 ε³/r³ + …
(check: :func:`far_kernel_error`).  Up to the ε² terms the velocity of one source,
A f + B (f·d) d, is in complex form

    −F ln|w| + F/2 + (F̄/2) w/w̄ − ε² conj(F/w²),

the ε² term being the Hessian of ln r (a potential dipole).  With w = u + d_j,
d_j = c − z_j, every piece is a holomorphic function of u, the conjugate of one, or
u times the conjugate of one, so the far sum of a box is, per basis field, three
polynomials of degree p (the Goursat form of a 2D Stokes flow):

    V(u) = P(u) + conj(Q(u)) + u conj(R(u)),

    P_0 = Σ F_j (½ − ln|d_j|),   P_k = −½ c_k S_k,   R_k = ½ (−1)^k S_{k+1},
    Q_k = −½ c_k B_k + ½ (−1)^k W_{k+1} − ε² (k + 1) (−1)^k S_{k+2}        (k = 0..p)

with c_k = (−1)^(k+1)/k (c_0 = 0), v_j = 1/d_j and the moments S_k = Σ F_j v_j^k,
B_k = Σ F̄_j v_j^k and W_k = Σ F_j d̄_j v_j^k over the far sources.

Levels (``flow.local_levels`` = T).  With T = 1 each box's moments run over every far
source: O(N p) per box.  With T > 1 the boxes form a quadtree, level ℓ of side 2^ℓ L
(T − 1 the coarsest).  A box of the coarsest level sums every source outside its
(2m + 1)² near boxes; a box of a finer level takes its parent's polynomials moved to
its own centre (u → u + δ: a Taylor shift of P, Q and R, and δ̄ R added to Q, exact
on polynomials) and adds only the sources in its parent's near boxes that are not in
its own.  A box is built the first time a point needs it, its ancestors first.

Errors: the series' truncation, below ρ^(p+1)/(1 − ρ) of a source's term with
ρ = (L/√2)/((m + ½) L) = 0.707/(m + ½) (0.28 at m = 2) at every level; and the dropped
ε³/r³ terms, below 2 (ε/(m L))³ of a source's term (L the finest side).
``tests/fields/test_local.py`` measures both against the exact sum.

Boxes are filled lazily, so the kernels that read this evaluator run on one
thread (:func:`squidflow.fields.single_threaded`).  Outside the boxes' region
(the sources' box padded by ``flow.local_margin``) the exact sum is used.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .base import KIND_LOCAL, Evaluator, Packed, register
from .direct import N_DIRECT, DirectEvaluator, direct_basis, source_sum

__all__ = ["LocalEvaluator", "far_kernel_error", "local_basis", "local_settings"]

_INV4PI = 1.0 / (4.0 * math.pi)

# header entries after the direct sum's N_DIRECT in ``f``
_X0, _Y0, _L, _NBX, _NBY, _M, _P, _CAP, _T = range(N_DIRECT, N_DIRECT + 9)

_KEYS = ("local_box", "local_near", "local_order", "local_levels", "local_margin")

#: Most leaf boxes an evaluator may cut the plane into (its tables are O(boxes)).
MAX_BOXES = 4_000_000
#: Bytes of box series an evaluator reserves (never touched until built); once they are full,
#: the exact sum serves the boxes not built.
SERIES_BYTES = 2**30


def local_settings(cfg) -> dict:
    """The ``[flow]`` settings of the local evaluator: box side, near boxes, order, levels, margin."""
    fl = cfg.section("flow")
    return {k: fl[k] for k in _KEYS}


def n_coefficients(p: int) -> int:
    """Complex coefficients per box and field: the polynomials P, Q and R of degree p."""
    return 3 * (p + 1)


def level_sizes(nbx: int, nby: int, levels: int) -> list[tuple[int, int]]:
    """Boxes along x and y of each level (level ℓ of side 2^ℓ L covers the leaves' region)."""
    return [(-(-nbx // 2**lev), -(-nby // 2**lev)) for lev in range(levels)]


def far_kernel_error(r_over_eps: float) -> tuple[float, float]:
    """|A − A_far| and |B r² − (B r²)_far| at r/ε for the Cortez 2001 kernel (the far series keeps
    −ln r + ε²/r² and 1 − 2ε²/r²): about (4/3)(ε/r)³ and 2 (ε/r)³."""
    r = float(r_over_eps)
    s = math.sqrt(r * r + 1.0)
    se = s + 1.0
    A = -math.log(se) + (s + 2.0) / (se * s)
    B = (s + 2.0) / (se * se * s)
    return abs(A - (-math.log(r) + 1.0 / (r * r))), abs(B * r * r - (1.0 - 2.0 / (r * r)))


@nb.njit(inline="always", cache=True)
def _level(f, lev):
    """(offset of level ``lev``'s slot table in ``i[0]``, its boxes along x, along y)."""
    nbx = int(f[_NBX])
    nby = int(f[_NBY])
    base = 0
    for k in range(lev):
        base += ((nbx + (1 << k) - 1) >> k) * ((nby + (1 << k) - 1) >> k)
    return base, (nbx + (1 << lev) - 1) >> lev, (nby + (1 << lev) - 1) >> lev


@nb.njit(inline="always", cache=True)
def _source_moments(c, a, j, p, mom):
    """Add source j's far moments about centre ``c`` to ``mom`` (2, 4, p + 3): per field S_k, B_k and
    W_k at [q, 0..2, k], Σ F (½ − ln|d|) at [q, 3, 0]."""
    d = c - complex(a[j, 0], a[j, 1])
    v = 1.0 / d
    g0 = 0.5 - math.log(abs(d))
    dc = d.conjugate()
    F0 = complex(a[j, 2], a[j, 3])
    F1 = complex(a[j, 4], a[j, 5])
    B0 = F0.conjugate()
    B1 = F1.conjugate()
    W0 = F0 * dc
    W1 = F1 * dc
    mom[0, 3, 0] += F0 * g0
    mom[1, 3, 0] += F1 * g0
    vk = v
    for k in range(1, p + 3):
        mom[0, 0, k] += F0 * vk
        mom[1, 0, k] += F1 * vk
        if k <= p:
            mom[0, 1, k] += B0 * vk
            mom[1, 1, k] += B1 * vk
        if k <= p + 1:
            mom[0, 2, k] += W0 * vk
            mom[1, 2, k] += W1 * vk
        vk *= v


@nb.njit(inline="always", cache=True)
def _add_coefficients(mom, p, e2, g, slot):
    """Add the polynomials P, Q, R of the moments ``mom`` to box ``slot`` of ``g`` (module docstring)."""
    for q in range(2):
        P0 = mom[q, 3, 0]
        g[slot, q, 0, 0] += P0.real
        g[slot, q, 0, 1] += P0.imag
        sgn = 1.0  # (−1)^k
        for k in range(p + 1):
            Pk = 0.0j
            Qk = 0.5 * sgn * mom[q, 2, k + 1] - e2 * (k + 1.0) * sgn * mom[q, 0, k + 2]
            if k >= 1:
                ck = -sgn / k
                Pk = -0.5 * ck * mom[q, 0, k]
                Qk += -0.5 * ck * mom[q, 1, k]
            Rk = 0.5 * sgn * mom[q, 0, k + 1]
            g[slot, q, k, 0] += Pk.real
            g[slot, q, k, 1] += Pk.imag
            g[slot, q, p + 1 + k, 0] += Qk.real
            g[slot, q, p + 1 + k, 1] += Qk.imag
            g[slot, q, 2 * p + 2 + k, 0] += Rk.real
            g[slot, q, 2 * p + 2 + k, 1] += Rk.imag
            sgn = -sgn


@nb.njit(inline="always", cache=True)
def _shift(g, src, dst, p, delta):
    """Box ``dst``'s polynomials = box ``src``'s moved by ``delta`` (u_src = u_dst + delta)."""
    c = np.empty(p + 1, dtype=np.complex128)
    for q in range(2):
        for part in range(3):
            o = part * (p + 1)
            for k in range(p + 1):
                c[k] = complex(g[src, q, o + k, 0], g[src, q, o + k, 1])
            for s in range(p):  # Taylor shift by repeated synthetic division
                for k in range(p - 1, s - 1, -1):
                    c[k] += delta * c[k + 1]
            for k in range(p + 1):
                g[dst, q, o + k, 0] = c[k].real
                g[dst, q, o + k, 1] = c[k].imag
        # (u + δ) conj(R(u)) = u conj(R) + conj(δ̄ R): δ̄ R joins Q
        dbar = delta.conjugate()
        for k in range(p + 1):
            Rk = dbar * complex(g[dst, q, 2 * p + 2 + k, 0], g[dst, q, 2 * p + 2 + k, 1])
            g[dst, q, p + 1 + k, 0] += Rk.real
            g[dst, q, p + 1 + k, 1] += Rk.imag


@nb.njit(cache=True)
def _fill_box(bx, by, lev, slot, pslot, f, a, g, i):
    """The far polynomials of box (bx, by) of level ``lev`` into ``g[slot]``: from its parent's
    (``pslot``) and the sources in the parent's near boxes outside its own, or, at the coarsest
    level (``pslot`` < 0), from every source outside its near boxes."""
    x0 = f[_X0]
    y0 = f[_Y0]
    L = f[_L]
    nbx = int(f[_NBX])
    nby = int(f[_NBY])
    m = int(f[_M])
    p = int(f[_P])
    e2 = f[0] * f[0]
    side = L * (1 << lev)
    c = complex(x0 + (bx + 0.5) * side, y0 + (by + 0.5) * side)
    mom = np.zeros((2, 4, p + 3), dtype=np.complex128)
    # the region whose sources are not yet in the series, in leaf boxes [lo, hi) along each axis: the
    # whole plane at the coarsest level, else the parent's near boxes (the parent holds the rest)
    px0 = 0
    px1 = nbx
    py0 = 0
    py1 = nby
    if pslot < 0:
        g[slot] = 0.0
    else:
        pside = 2.0 * side
        cp = complex(x0 + ((bx >> 1) + 0.5) * pside, y0 + ((by >> 1) + 0.5) * pside)
        _shift(g, pslot, slot, p, c - cp)
        px0 = max(((bx >> 1) - m) << (lev + 1), 0)
        px1 = min(((bx >> 1) + m + 1) << (lev + 1), nbx)
        py0 = max(((by >> 1) - m) << (lev + 1), 0)
        py1 = min(((by >> 1) + m + 1) << (lev + 1), nby)
    # less this box's own near boxes
    ox0 = max((bx - m) << lev, 0)
    ox1 = min((bx + m + 1) << lev, nbx)
    oy0 = max((by - m) << lev, 0)
    oy1 = min((by + m + 1) << lev, nby)
    nbox = nbx * nby
    base = i.shape[1] - nbox - 2  # the leaves' source offsets
    for jy in range(py0, py1):
        row = base + jy * nbx
        cut = oy0 <= jy < oy1  # the row crosses the near boxes: the sources left and right of them
        for part in range(2 if cut else 1):
            lo = i[0, row + (ox1 if part == 1 else px0)]
            hi = i[0, row + (ox0 if cut and part == 0 else px1)]
            for j in range(lo, hi):
                _source_moments(c, a, j, p, mom)
    _add_coefficients(mom, p, e2, g, slot)


@nb.njit(inline="always", cache=True)
def _leaf_slot(bx, by, f, a, g, i):
    """The slot of leaf box (bx, by), building it and its missing ancestors first (−1: no room)."""
    T = int(f[_T])
    cap = int(f[_CAP])
    free = i.shape[1] - 1
    # the finest built level on the way up (every ancestor of a built box is built)
    top = T
    for lev in range(T):
        base, nx, _ny = _level(f, lev)
        if i[0, base + (by >> lev) * nx + (bx >> lev)] >= 0:
            top = lev
            break
    for lev in range(top - 1, -1, -1):
        base, nx, _ny = _level(f, lev)
        slot = i[0, free]
        if slot >= cap:
            return -1
        pslot = -1
        if lev < T - 1:
            pbase, pnx, _pny = _level(f, lev + 1)
            pslot = i[0, pbase + (by >> (lev + 1)) * pnx + (bx >> (lev + 1))]
        _fill_box(bx >> lev, by >> lev, lev, slot, pslot, f, a, g, i)
        i[0, base + (by >> lev) * nx + (bx >> lev)] = slot
        i[0, free] = slot + 1
    return i[0, by * int(f[_NBX]) + bx]


@nb.njit(cache=True)
def _horner(u, g, slot, q, o, p):
    s = complex(g[slot, q, o + p, 0], g[slot, q, o + p, 1])
    for k in range(p - 1, -1, -1):
        s = s * u + complex(g[slot, q, o + k, 0], g[slot, q, o + k, 1])
    return s


@nb.njit(cache=True)
def _far(u, g, slot, q, p):
    """The far series V(u) = P(u) + conj(Q(u)) + u conj(R(u)) of field q in box ``slot``."""
    return (_horner(u, g, slot, q, 0, p) + _horner(u, g, slot, q, p + 1, p).conjugate()
            + u * _horner(u, g, slot, q, 2 * p + 2, p).conjugate())


@nb.njit(cache=True)
def local_basis(x, y, f, a, g, i):
    """(v_c, v_b) at one point: the exact sum over the near boxes plus the far series of its box
    (built on first use), or the exact sum outside the boxes' region."""
    x0 = f[_X0]
    y0 = f[_Y0]
    L = f[_L]
    nbx = int(f[_NBX])
    nby = int(f[_NBY])
    bx = int(math.floor((x - x0) / L))
    by = int(math.floor((y - y0) / L))
    slot = -1
    if 0 <= bx < nbx and 0 <= by < nby:
        slot = i[0, by * nbx + bx]
        if slot < 0:
            slot = _leaf_slot(bx, by, f, a, g, i)
    if slot < 0:  # outside the boxes' region, or no room for the box's series
        return direct_basis(x, y, f, a)
    m = int(f[_M])
    p = int(f[_P])
    eps = f[0]
    blob = int(f[1])
    alpha = f[8]
    nbox = nbx * nby
    base = i.shape[1] - nbox - 2  # the box-sorted sources' offsets
    cx = 0.0
    cy = 0.0
    qx = 0.0
    qy = 0.0
    for jy in range(max(by - m, 0), min(by + m, nby - 1) + 1):
        lo = i[0, base + jy * nbx + max(bx - m, 0)]
        hi = i[0, base + jy * nbx + min(bx + m, nbx - 1) + 1]
        cx, cy, qx, qy = source_sum(x, y, a, lo, hi, eps, blob, alpha, cx, cy, qx, qy)
    u = complex(x - (x0 + (bx + 0.5) * L), y - (y0 + (by + 0.5) * L))
    Vc = _far(u, g, slot, 0, p)
    Vb = _far(u, g, slot, 1, p)
    cx = (cx + Vc.real) * _INV4PI - f[2] + f[4] * y
    cy = (cy + Vc.imag) * _INV4PI - f[3] - f[4] * x
    qx = (qx + Vb.real) * _INV4PI - f[5] + f[7] * y
    qy = (qy + Vb.imag) * _INV4PI - f[6] - f[7] * x
    return cx, cy, qx, qy


@register("local")
class LocalEvaluator(Evaluator):
    """Exact sum over the near boxes, far field by a series per box built on first use: O(p + near) per point.

    For flows that only a few sets use (a study's one-off flows, ``study.oneoff_evaluator``):
    nothing is precomputed, so a new flow costs nothing before its first point.  Only for
    the 2D Stokes kernel (``cortez2001``); other blobs and finite depth raise.

    Parameters
    ----------
    flow : CavityFlow
        The solved flow.
    cfg : Config
        The config whose ``flow.local_*`` settings it uses (:func:`local_settings`).

    Raises
    ------
    ValueError
        Without a config, or for a kernel the series does not describe (blob other than
        ``cortez2001``, finite ``flow.depth``).
    """

    kind = KIND_LOCAL

    @staticmethod
    def supports(flow) -> bool:
        """Whether the far series describes the flow's kernel.

        Parameters
        ----------
        flow : CavityFlow
            A solved flow.

        Returns
        -------
        bool
            True for the 2D Stokes kernel with blob ``cortez2001`` (``flow.depth = inf``).
        """
        return flow.cilia.blob == "cortez2001" and flow.cilia.alpha == 0.0

    def __init__(self, flow, cfg=None, **_options):
        super().__init__(flow)
        if cfg is None:
            raise ValueError("flow.evaluator = 'local' needs the config (its flow.local_* settings)")
        if not self.supports(flow):
            raise ValueError(f"flow.evaluator = 'local': only for the 2D Stokes kernel with blob 'cortez2001' "
                             f"and flow.depth = inf; got blob {flow.cilia.blob!r}, alpha {flow.cilia.alpha!r}")
        st = local_settings(cfg)
        direct = DirectEvaluator(flow)
        src = direct.a
        L = float(st["local_box"])
        pad = float(st["local_margin"])
        lo = src[:, :2].min(axis=0) - pad
        hi = src[:, :2].max(axis=0) + pad
        # floor + 1, not ceil: a source on the region's far edge still falls in a box
        nbx = int(math.floor((hi[0] - lo[0]) / L)) + 1
        nby = int(math.floor((hi[1] - lo[1]) / L)) + 1
        nbox = nbx * nby
        if nbox > MAX_BOXES:
            raise ValueError(f"flow.local_box = {L:g} µm with flow.local_margin = {pad:g} µm cuts the plane into "
                             f"{nbox:,} boxes; allowed: at most {MAX_BOXES:,} (a larger box side or a smaller margin)")
        bx = np.floor((src[:, 0] - lo[0]) / L).astype(np.int64)
        by = np.floor((src[:, 1] - lo[1]) / L).astype(np.int64)
        box = by * nbx + bx
        order = np.argsort(box, kind="stable")
        self.a = np.ascontiguousarray(src[order])
        p = int(st["local_order"])
        levels = int(st["local_levels"])
        n_slots = sum(nx * ny for nx, ny in level_sizes(nbx, nby, levels))
        capacity = max(1, min(n_slots, SERIES_BYTES // (2 * n_coefficients(p) * 2 * 8)))
        self.settings = st
        self.f = np.r_[direct.f, lo[0], lo[1], L, nbx, nby, int(st["local_near"]), p, capacity,
                       levels].astype(np.float64)
        # i[0]: the slot of each box of each level, finest first (−1: not built), the
        # box-sorted sources' offsets per leaf (nbox + 1), the next free slot
        i = np.full((1, n_slots + nbox + 2), -1, dtype=np.int64)
        i[0, n_slots:n_slots + nbox + 1] = np.searchsorted(box[order], np.arange(nbox + 1))
        i[0, -1] = 0
        self.i = i
        # one slot per box built, up to the capacity; pages a run never writes are never touched
        self.g = np.empty((capacity, 2, n_coefficients(p), 2))
        self.n_boxes = nbox

    @property
    def boxes_built(self) -> int:
        """How many boxes (of every level) have their far series."""
        return int(self.i[0, -1])

    @property
    def leaves_built(self) -> int:
        """How many boxes of the finest level (side ``flow.local_box``) have their far series."""
        return int((self.i[0, :self.n_boxes] >= 0).sum())

    def pack(self) -> Packed:
        """The record for :func:`squidflow.fields.dispatch.basis_at` (filled as it is used: one thread).

        Returns
        -------
        Packed
            ``kind`` ``KIND_LOCAL``; ``f`` the direct sum's entries then the boxes' header; ``a``
            the sources sorted by leaf box; ``g`` the boxes' polynomials; ``i`` the slot tables
            and the sources' offsets.
        """
        return Packed(self.kind, self.f, self.a, self.g, self.i)
