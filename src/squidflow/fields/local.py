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

the ε² term being the Hessian of ln r (a potential dipole): every piece is a
holomorphic function of z or the conjugate of one.  With v_j = 1/(c − z_j),
w = (1 + u v_j)/v_j and the geometric and logarithmic series of 1 + u v_j, the far
sum is, per basis field,

    V(u) = G₀ − ½ Σ_{k=1}^{p} (−1)^{k+1}/k [S_k u^k + B_k ū^k] + ½ [u conj(R(u)) + conj(W(u))] − ε² conj(D(u))

    R(u) = Σ_{k=0}^{p} (−u)^k S_{k+1},   W(u) = Σ_{k=0}^{p} (−u)^k W_{k+1},
    D(u) = Σ_{k=0}^{p} (k + 1) (−u)^k S_{k+2}

with the moments G₀ = Σ F_j (ln|v_j| + ½), S_k = Σ F_j v_j^k, B_k = Σ F_j v̄_j^k and
W_k = Σ F_j v_j^k / v̄_j over the far sources.  Errors: the series' truncation,
below ρ^(p+1)/(1 − ρ) of a source's term with ρ = (L/√2)/((m + ½) L) = 0.707/(m + ½)
(0.28 at m = 2); and the dropped ε³/r³ terms, below 2 (ε/(m L))³ of a source's term.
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
_X0, _Y0, _L, _NBX, _NBY, _M, _P, _CAP = range(N_DIRECT, N_DIRECT + 8)
N_LOCAL = N_DIRECT + 8


def local_settings(cfg) -> dict:
    """The ``[flow]`` settings of the local evaluator: box side, near boxes, order, margin."""
    fl = cfg.section("flow")
    return {k: fl[k] for k in ("local_box", "local_near", "local_order", "local_margin")}


def n_coefficients(p: int) -> int:
    """Complex moments per box and field: G₀, S_1..S_{p+2}, B_1..B_p, W_1..W_{p+1}."""
    return 3 * p + 4


def far_kernel_error(r_over_eps: float) -> tuple[float, float]:
    """|A − A_far| and |B r² − (B r²)_far| at r/ε for the Cortez 2001 kernel (the far series keeps
    −ln r + ε²/r² and 1 − 2ε²/r²): about (4/3)(ε/r)³ and 2 (ε/r)³."""
    r = float(r_over_eps)
    s = math.sqrt(r * r + 1.0)
    se = s + 1.0
    A = -math.log(se) + (s + 2.0) / (se * s)
    B = (s + 2.0) / (se * se * s)
    return abs(A - (-math.log(r) + 1.0 / (r * r))), abs(B * r * r - (1.0 - 2.0 / (r * r)))


@nb.njit(cache=True)
def _fill_box(b, slot, f, a, g):
    """The far moments of box ``b`` into ``g[slot]``: every source outside its (2m + 1)² near boxes."""
    x0 = f[_X0]
    y0 = f[_Y0]
    L = f[_L]
    nbx = int(f[_NBX])
    m = int(f[_M])
    p = int(f[_P])
    bx = b % nbx
    by = b // nbx
    cx = x0 + (bx + 0.5) * L
    cy = y0 + (by + 0.5) * L
    c = complex(cx, cy)
    nk = p + 2
    S = np.zeros((2, nk + 1), dtype=np.complex128)
    Bm = np.zeros((2, p + 1), dtype=np.complex128)
    W = np.zeros((2, p + 2), dtype=np.complex128)
    G0 = np.zeros(2, dtype=np.complex128)
    for j in range(a.shape[0]):
        sx = a[j, 0]
        sy = a[j, 1]
        jbx = int(math.floor((sx - x0) / L))
        jby = int(math.floor((sy - y0) / L))
        if abs(jbx - bx) <= m and abs(jby - by) <= m:
            continue  # a near source: summed exactly
        d = c - complex(sx, sy)
        v = 1.0 / d
        lnv = -math.log(abs(d))
        dc = d.conjugate()
        Fc = complex(a[j, 2], a[j, 3])
        Fb = complex(a[j, 4], a[j, 5])
        G0[0] += Fc * (lnv + 0.5)
        G0[1] += Fb * (lnv + 0.5)
        vk = v
        for k in range(1, nk + 1):
            S[0, k] += Fc * vk
            S[1, k] += Fb * vk
            if k <= p:
                vkc = vk.conjugate()
                Bm[0, k] += Fc * vkc
                Bm[1, k] += Fb * vkc
            if k <= p + 1:
                wk = vk * dc
                W[0, k] += Fc * wk
                W[1, k] += Fb * wk
            vk *= v
    for q in range(2):
        g[slot, q, 0, 0] = G0[q].real
        g[slot, q, 0, 1] = G0[q].imag
        for k in range(1, nk + 1):  # S_1..S_{p+2} at 1..p+2
            g[slot, q, k, 0] = S[q, k].real
            g[slot, q, k, 1] = S[q, k].imag
        for k in range(1, p + 1):  # B_1..B_p at p+2+k
            g[slot, q, nk + k, 0] = Bm[q, k].real
            g[slot, q, nk + k, 1] = Bm[q, k].imag
        for k in range(1, p + 2):  # W_1..W_{p+1} at 2p+2+k
            g[slot, q, nk + p + k, 0] = W[q, k].real
            g[slot, q, nk + p + k, 1] = W[q, k].imag


@nb.njit(cache=True)
def _far(u, g, slot, q, p, e2):
    """The far series V(u) of field q in box slot ``slot`` (see the module docstring)."""
    nk = p + 2
    G0 = complex(g[slot, q, 0, 0], g[slot, q, 0, 1])
    lg = 0.0j
    R = 0.0j
    Wt = 0.0j
    D = 0.0j
    mu = -u
    pw = 1.0 + 0.0j  # (−u)^k
    uk = 1.0 + 0.0j  # u^k
    for k in range(0, p + 1):
        Sk1 = complex(g[slot, q, k + 1, 0], g[slot, q, k + 1, 1])
        Sk2 = complex(g[slot, q, k + 2, 0], g[slot, q, k + 2, 1])
        Wk1 = complex(g[slot, q, nk + p + k + 1, 0], g[slot, q, nk + p + k + 1, 1])
        R += pw * Sk1
        Wt += pw * Wk1
        D += (k + 1.0) * pw * Sk2
        if k >= 1:
            Bk = complex(g[slot, q, nk + k, 0], g[slot, q, nk + k, 1])
            Sk = complex(g[slot, q, k, 0], g[slot, q, k, 1])
            ck = (1.0 if k % 2 == 1 else -1.0) / k
            lg += ck * (Sk * uk + Bk * uk.conjugate())
        pw *= mu
        uk *= u
    return G0 - 0.5 * lg + 0.5 * (u * R.conjugate() + Wt.conjugate()) - e2 * D.conjugate()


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
    if bx < 0 or by < 0 or bx >= nbx or by >= nby:
        return direct_basis(x, y, f, a)
    nbox = nbx * nby
    b = by * nbx + bx
    slot = i[0, b]
    if slot < 0:
        slot = i[0, 2 * nbox + 1]  # the next free slot
        if slot >= int(f[_CAP]):
            return direct_basis(x, y, f, a)
        _fill_box(b, slot, f, a, g)
        i[0, b] = slot
        i[0, 2 * nbox + 1] = slot + 1
    m = int(f[_M])
    p = int(f[_P])
    eps = f[0]
    blob = int(f[1])
    alpha = f[8]
    # near: the sources of the (2m + 1)² boxes, by the box-sorted source order (offsets at nbox..2 nbox)
    cx = 0.0
    cy = 0.0
    qx = 0.0
    qy = 0.0
    for jy in range(max(by - m, 0), min(by + m, nby - 1) + 1):
        lo = i[0, nbox + jy * nbx + max(bx - m, 0)]
        hi = i[0, nbox + jy * nbx + min(bx + m, nbx - 1) + 1]
        cx, cy, qx, qy = source_sum(x, y, a, lo, hi, eps, blob, alpha, cx, cy, qx, qy)
    u = complex(x - (x0 + (bx + 0.5) * L), y - (y0 + (by + 0.5) * L))
    e2 = eps * eps
    Vc = _far(u, g, slot, 0, p, e2)
    Vb = _far(u, g, slot, 1, p, e2)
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
        nbx = int(math.ceil((hi[0] - lo[0]) / L))
        nby = int(math.ceil((hi[1] - lo[1]) / L))
        nbox = nbx * nby
        bx = np.floor((src[:, 0] - lo[0]) / L).astype(np.int64)
        by = np.floor((src[:, 1] - lo[1]) / L).astype(np.int64)
        box = by * nbx + bx
        order = np.argsort(box, kind="stable")
        self.a = np.ascontiguousarray(src[order])
        p = int(st["local_order"])
        self.settings = st
        self.f = np.r_[direct.f, lo[0], lo[1], L, nbx, nby, int(st["local_near"]), p, nbox].astype(np.float64)
        # i[0]: slot of each box (−1: not built), the box-sorted sources' offsets (nbox + 1), the next free slot
        i = np.full((1, 2 * nbox + 2), -1, dtype=np.int64)
        i[0, nbox:2 * nbox + 1] = np.searchsorted(box[order], np.arange(nbox + 1))
        i[0, 2 * nbox + 1] = 0
        self.i = i
        # one slot per box; pages a run never writes are never touched
        self.g = np.empty((nbox, 2, n_coefficients(p), 2))
        self.n_boxes = nbox

    @property
    def boxes_built(self) -> int:
        """How many boxes have their far series."""
        return int(self.i[0, -1])

    def pack(self) -> Packed:
        """The record for :func:`squidflow.fields.dispatch.basis_at` (filled as it is used: one thread).

        Returns
        -------
        Packed
            ``kind`` ``KIND_LOCAL``; ``f`` the direct sum's entries then the boxes' header; ``a``
            the sources sorted by box; ``g`` the boxes' moments; ``i`` the slot table and offsets.
        """
        return Packed(self.kind, self.f, self.a, self.g, self.i)
